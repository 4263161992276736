"""The results committed as data re-evaluate: a best's θ from docs/data/paper_protocol.csv gives its distances back, bit for bit."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import compose_main

from vsr_mj.build import build

TABLE = Path(__file__).resolve().parent.parent / "docs" / "data" / "paper_protocol.csv"


def rows() -> list[dict]:
    with open(TABLE, newline="") as f:
        return list(csv.DictReader(f))


def first_of_each_cell() -> list[dict]:
    """The first run of every morph x controller x env x physics x sim (one evaluation each)."""
    seen = {}
    for r in rows():
        seen.setdefault((r["morph"], r["controller"], r["env"], r["physics"], r["sim"]), r)
    return list(seen.values())


def test_the_table_holds_the_papers_protocol():
    runs = rows()
    cells = {}
    for r in runs:
        assert r["status"] == "complete" and len(json.loads(r["theta"])) > 0 and r["physics"] != "custom" and r["sim"] != "custom"
        cells.setdefault((r["morph"], r["controller"], r["env"], r["physics"], r["sim"], r["n_pop"], r["n_gen"]), set()).add(r["seed"])
    for morph in ("worm", "biped"):
        for ctrl in ("nonsensing", "sensing"):
            assert len(cells[morph, ctrl, "even", "voxelyze", "paper", "30", "200"]) >= 10


@pytest.mark.parametrize("row", first_of_each_cell(), ids=lambda r: "-".join((r["morph"], r["controller"], r["env"], r["physics"])))
def test_a_best_re_evaluates_from_its_row(row):
    over = [f"morph={row['morph']}", f"controller={row['controller']}", f"env={row['env']}", f"physics={row['physics']}"]
    over += [f"sim={row['sim']}", f"seed={row['seed']}", f"ea.n_pop={row['n_pop']}", f"ea.n_gen={row['n_gen']}"]
    parts = build(compose_main(over), 1)
    theta = np.array([json.loads(row["theta"])])
    assert parts.evaluator.evaluate(theta, parts.gravity[parts.evolution]).fitness_mm[0] == float(row["fitness_mm"])
    for name in parts.validation:
        got = parts.evaluator_for(name).evaluate(theta, parts.gravity[name]).fitness_mm[0]
        assert got == float(row[f"{name}_mm"]), name
