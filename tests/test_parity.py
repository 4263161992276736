"""Physics parity: benchmarks/parity.py's summary, and the best reference gaits travelling as in Voxelyze.

The reference gaits are rows of `benchmarks/data/open_loop.csv` (and its damping-on-length twin),
distances measured in Kriegman's Voxelyze fork for the same controllers.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from conftest import BOND_FORMS, BUILTINS, ROOT, SIM_PRESETS, compose_main

from vsr_mj.body import morphology
from vsr_mj.evaluation.build import build

DATA = ROOT / "benchmarks" / "data"
PRESETS = {"voxelyze": DATA / "open_loop.csv", "physical": DATA / "open_loop_damping_on_length.csv"}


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


# ---------------------------------------------------------------------------- reference gaits
def _reference_rows(path: Path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _theta(row) -> np.ndarray:
    rest = np.array(row["rest_mm"].split(), dtype=float) * 1e-3
    phases = np.array(row["phases_rad"].split(), dtype=float)
    th = np.empty(2 * len(rest))
    th[0::2], th[1::2] = rest, phases
    return th


def _mirrored(morph: morphology.Morphology, theta: np.ndarray) -> np.ndarray:
    """The same controller on the body mirrored x -> -x (the built-ins are symmetric)."""
    v = morph.voxels
    mirror = v.copy()
    mirror[:, 0] = v[:, 0].max() - v[:, 0]
    where = {tuple(c): i for i, c in enumerate(v.tolist())}
    order = [where[tuple(c)] for c in mirror.tolist()]  # voxel i takes the values of its mirror
    pairs = theta.reshape(-1, 2)
    return pairs[order].ravel()


@pytest.mark.slow
@pytest.mark.parametrize("layout", BOND_FORMS)
@pytest.mark.parametrize("sim", SIM_PRESETS)
@pytest.mark.parametrize("preset", list(PRESETS))
def test_the_best_reference_gaits_travel_as_in_voxelyze(preset, sim, layout):
    """Each body's best `search` gait, and its mirror image, go the reference's way, within 2x."""
    rows = _reference_rows(PRESETS[preset])
    for morph in BUILTINS:
        best = max((r for r in rows if r["morph"] == morph and r["kind"] == "search"), key=lambda r: float(r["distance_mm"]))
        ref = float(best["distance_mm"])
        b = build(
            compose_main(
                [
                    "controller=nonsensing",
                    f"morph={morph}",
                    f"physics={preset}",
                    f"sim={sim}",
                    "env.gravity_norm=9.81",
                    f"physics.bond_layout={layout}",
                ]
            ),
            capacity=2,
        )
        th = _theta(best)
        d = b.evaluator.evaluate(np.stack([th, _mirrored(b.robot.morph, th)])).fitness_mm
        assert ref / 2 < d[0] < 2 * ref, (morph, ref, d[0])
        assert -2 * ref < d[1] < -ref / 2, (morph, -ref, d[1])


def test_mirroring_maps_the_voxels_onto_their_mirror_images():
    m = morphology.builtin("tripod")
    th = np.arange(2.0 * m.n)
    back = _mirrored(m, _mirrored(m, th))
    np.testing.assert_array_equal(back, th)
    assert not np.array_equal(_mirrored(m, th), th)
