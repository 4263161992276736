"""The examples run and do what they say."""

import csv
import importlib.util

import pytest
from conftest import ROOT

pytest.importorskip("gymnasium")


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_cem_learns_to_walk_and_writes_its_curve(tmp_path):
    curve = load("cem").main(["--iterations", "6", "--pop", "12", "--n-sim", "1400", "--out", str(tmp_path)])
    rows = list(csv.DictReader((tmp_path / "curve.csv").open()))
    assert [int(r["iteration"]) for r in rows] == list(range(6))
    assert (tmp_path / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert curve[-1]["elite_mean_mm"] > curve[0]["elite_mean_mm"] + 10  # it improves
