"""The results committed as data re-evaluate: a best's θ from docs/data/*.csv gives its distances back, bit for bit."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import compose_main

from vsr_mj.evaluation.build import build
from vsr_mj.search.codesign import fixed_config

DATA = Path(__file__).resolve().parent.parent / "docs" / "data"
TABLE = DATA / "paper_protocol.csv"
OPTIMISERS = DATA / "optimisers.csv"  # benchmarks/optimisers.py: CMA-ES against AFPO
DISTRIBUTED = DATA / "distributed.csv"  # benchmarks/optimisers.py --by controller: distributed against centralised sensing
DISTRIBUTED_PAPER = DATA / "distributed_paper.csv"  # the same at the paper's timestep
CODESIGN = DATA / "codesign.csv"  # experiment=codesign (evolved bodies, with each best's body) and the fixed tripod it is compared with
CODESIGN_PAPER = DATA / "codesign_paper.csv"  # its distributed cells at the paper's timestep


def rows(table: Path = TABLE) -> list[dict]:
    with open(table, newline="") as f:
        return list(csv.DictReader(f))


def first_of_each_cell() -> list[dict]:
    """The first run of every morph x controller x env x physics x sim (x ea) of each table (one evaluation each)."""
    seen = {}
    for table in (TABLE, OPTIMISERS, DISTRIBUTED, DISTRIBUTED_PAPER, CODESIGN, CODESIGN_PAPER):
        for r in rows(table):
            seen.setdefault((table.name, r["morph"], r["controller"], r["env"], r["physics"], r["sim"], r.get("ea", "afpo")), r)
    return list(seen.values())


@pytest.mark.parametrize("table", [DISTRIBUTED, DISTRIBUTED_PAPER], ids=lambda t: t.stem)
def test_the_distributed_table_compares_both_sensing_controllers_on_every_body_at_one_budget(table):
    cells = {}
    for r in rows(table):
        assert r["status"] == "complete" and r["ea"] == "afpo"
        cells.setdefault(r["morph"], {}).setdefault(r["controller"], []).append(r)
    assert set(cells) == {"worm", "biped", "tripod"}
    for by_controller in cells.values():
        assert set(by_controller) == {"sensing", "distributed"} and all(len(v) >= 3 for v in by_controller.values())
        assert len({r["evaluations"] for v in by_controller.values() for r in v}) == 1


def test_the_codesign_table_holds_every_encoding_and_controller_at_the_fixed_bodies_budget():
    cells = {}
    for r in rows(CODESIGN):
        assert r["status"] == "complete" and r["ea"] == "afpo" and r["env"] == "even" and r["sim"] == "fast"
        assert (r["n_pop"], r["n_gen"], r["evaluations"]) == ("30", "100", "3130")  # those of optimisers.csv and distributed.csv
        cells.setdefault((r["morph"], r["controller"]), []).append(r)
        if r["morph"] in ("direct", "cppn"):
            assert len(json.loads(r["body"])) == int(r["voxels"]) >= 2
    for morph in ("direct", "cppn"):
        for controller in ("nonsensing", "distributed"):
            assert len({r["seed"] for r in cells[morph, controller]}) >= 3
    assert len(cells["tripod", "nonsensing"]) >= 3  # the fixed body the other tables lack


def test_the_codesign_check_at_the_papers_timestep_holds_both_encodings_with_the_distributed_controller():
    cells = {}
    for r in rows(CODESIGN_PAPER):
        assert r["status"] == "complete" and r["sim"] == "paper" and r["controller"] == "distributed" and r["evaluations"] == "3130"
        cells.setdefault(r["morph"], set()).add(r["seed"])
    assert set(cells) == {"direct", "cppn"} and all(len(seeds) >= 2 for seeds in cells.values())


def test_the_optimisers_table_compares_them_at_the_same_number_of_evaluations():
    cells = {}
    for r in rows(OPTIMISERS):
        assert r["status"] == "complete" and r["sim"] != "custom"
        cells.setdefault((r["morph"], r["controller"], r["n_pop"], r["n_gen"]), {}).setdefault(r["ea"], []).append(r)
    assert {(m, c) for m, c, *_ in cells} == {(m, c) for m in ("worm", "biped") for c in ("nonsensing", "sensing")}
    for by_ea in cells.values():
        assert set(by_ea) == {"afpo", "cmaes"} and len(by_ea["afpo"]) == len(by_ea["cmaes"]) >= 3
        assert len({r["evaluations"] for r in by_ea["afpo"] + by_ea["cmaes"]}) == 1  # the same budget


def test_the_table_holds_the_papers_protocol():
    runs = rows()
    cells = {}
    for r in runs:
        assert r["status"] == "complete" and len(json.loads(r["theta"])) > 0 and r["physics"] != "custom" and r["sim"] != "custom"
        cells.setdefault((r["morph"], r["controller"], r["env"], r["physics"], r["sim"], r["n_pop"], r["n_gen"]), set()).add(r["seed"])
    for morph in ("worm", "biped"):
        for ctrl in ("nonsensing", "sensing"):
            assert len(cells[morph, ctrl, "even", "voxelyze_1217", "paper", "30", "200"]) >= 10


@pytest.mark.parametrize(
    "row",
    first_of_each_cell(),
    ids=lambda r: "-".join((r["morph"], r["controller"], r["env"], r["physics"], r["sim"], r.get("ea", "afpo"))),
)
def test_a_best_re_evaluates_from_its_row(row):
    over = [f"morph={row['morph']}", f"controller={row['controller']}", f"env={row['env']}", f"physics={row['physics']}"]
    over += [f"ea={row.get('ea', 'afpo')}"]
    over += [f"sim={row['sim']}", f"seed={row['seed']}", f"ea.n_pop={row['n_pop']}", f"ea.n_gen={row['n_gen']}"]
    cfg = compose_main(over)
    if row.get("body"):  # an evolved body: the fixed one its best.json holds
        cfg = fixed_config(cfg, json.loads(row["body"]))
    parts = build(cfg, 1)
    theta = np.array([json.loads(row["theta"])])
    assert parts.evaluator.evaluate(theta, parts.gravity[parts.evolution]).fitness_mm[0] == float(row["fitness_mm"])
    for name in parts.validation:
        got = parts.evaluator_for(name).evaluate(theta, parts.gravity[name]).fitness_mm[0]
        assert got == float(row[f"{name}_mm"]), name
