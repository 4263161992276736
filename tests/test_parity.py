"""benchmarks/parity.py: one summary row per morph x kind, in exactly the documented columns."""

from __future__ import annotations

import csv

import numpy as np
import pytest


def _parity():
    from benchmarks import parity

    return parity


def test_summary_csv_has_one_row_per_morph_and_kind(tmp_path, capsys):
    parity = _parity()
    out = tmp_path / "parity.csv"
    summary = parity.main(["sim=fast", "--morph", "worm", "--kind", "random_s0", "search", "--limit", "4", "--out", str(out)])
    with open(out, newline="") as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames == parity.COLUMNS
        rows = list(reader)
    assert [(r["morph"], r["kind"]) for r in rows] == [("worm", "random_s0"), ("worm", "search")]
    assert all(r["n"] == "4" for r in rows)
    assert rows[0]["best_ratio"] == "" and float(rows[1]["best_ratio"]) > 0
    for r, s in zip(rows, summary):
        assert float(r["ratio"]) == pytest.approx(float(r["median_abs_mj_mm"]) / float(r["median_abs_ref_mm"]), rel=1e-4)
        assert float(r["spearman"]) == pytest.approx(s["spearman"], rel=1e-4) and -1 <= s["spearman"] <= 1
        assert 0 <= float(r["same_sign"]) <= 1
    # The reference distances are read from the file, not made up.
    ref = [
        float(r["distance_mm"]) for r in csv.DictReader(open(parity.DEFAULT_REFERENCE)) if r["morph"] == "worm" and r["kind"] == "random_s0"
    ][:4]
    assert float(rows[0]["median_abs_ref_mm"]) == pytest.approx(np.median(np.abs(ref)), rel=1e-5)
    assert "| worm | search | 4 |" in capsys.readouterr().out


def test_a_corrupt_reference_names_the_file_and_line(tmp_path):
    parity = _parity()
    bad = tmp_path / "bad.csv"
    bad.write_text("morph,kind,cid,phases_rad,rest_mm,frequency_hz,distance_mm\nworm,search,0,0.1 x 0.3 0.4,10 10 10 10,40,5\n")
    with pytest.raises(SystemExit, match=r"bad\.csv, line 2"):
        parity.main(["--reference", str(bad)])
    missing = tmp_path / "missing.csv"
    missing.write_text("morph,kind\nworm,search\n")
    with pytest.raises(SystemExit, match=r"missing\.csv: missing column"):
        parity.main(["--reference", str(missing)])
