"""docs/reproduction.md and the README's summary are what docs/data gives; every best comes back from its θ."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest

from vsr_mj.report import data as report_data
from vsr_mj.report import measures
from vsr_mj.runs.studies import COLUMNS, read_rows

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "docs" / "data"


@pytest.mark.slow
def test_the_committed_docs_are_what_the_data_gives_and_every_best_comes_back_bit_for_bit(capsys):
    # --check re-simulates every row's best from its θ (fitness and validation distances, bit for bit)
    # and regenerates the text of docs/reproduction.md and the README; it writes nothing.
    rc = report_data.main(["--check"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert "are what" in out.out


def _copy(tmp_path: Path) -> tuple[Path, list[str]]:
    """docs/data's reference and the study's seed-0 worm rows (one per controller and surface: the error paths
    need no more, and re-simulating every row is the committed docs' test's job), and docs with the generated
    blocks, in tmp_path."""
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(DATA / measures.REFERENCE, data / measures.REFERENCE)
    for name in ("paper.csv", "paper_curves.csv"):
        with open(DATA / name, newline="") as f:
            reader = csv.DictReader(f)
            rows = [r for r in reader if r["seed"] == "0" and r["morph"] == "worm"]
            fields = reader.fieldnames
        with open(data / name, "w", newline="") as f:
            w = csv.DictWriter(f, fields)
            w.writeheader()
            w.writerows(rows)
    block = f"{measures.begin('paper')}\n{measures.end('paper')}\n"
    (tmp_path / "reproduction.md").write_text("# r\n\n" + block)
    (tmp_path / "README.md").write_text("# readme\n\n" + block)
    return data, ["--data", str(data), "--docs", str(tmp_path), "--readme", str(tmp_path / "README.md")]


def _rewrite(path: Path, edit) -> None:
    rows = read_rows(path, COLUMNS)
    edit(rows)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        w.writerows(rows)


def test_a_row_whose_best_does_not_come_back_is_named(tmp_path, capsys):
    data, argv = _copy(tmp_path)
    first = read_rows(data / "paper.csv", COLUMNS)[0]

    def nudge(rows):
        rows[0]["fitness_mm"] = repr(float(rows[0]["fitness_mm"]) * (1 + 1e-15) + 1e-12)

    _rewrite(data / "paper.csv", nudge)
    assert report_data.main(argv) == 1
    err = capsys.readouterr().err
    assert f"{first['morph']}-{first['env']}-{first['controller']}/seed{first['seed']}" in err and "not bit for bit" in err
    assert "paper: generated" in (tmp_path / "reproduction.md").read_text()  # the text is written, and says so
    assert "did not come back bit for bit" in (tmp_path / "reproduction.md").read_text()


def test_rows_of_two_physics_are_not_pooled(tmp_path, capsys):
    data, argv = _copy(tmp_path)
    before = (tmp_path / "reproduction.md").read_text()

    def other(rows):
        rows[0]["physics"] = "0123456789abcdef"

    _rewrite(data / "paper.csv", other)
    assert report_data.main(argv) == 2
    err = capsys.readouterr().err
    assert "2 physics fingerprints" in err and "0123456789abcdef: 1 rows" in err and "--physics" in err
    assert (tmp_path / "reproduction.md").read_text() == before  # nothing half-written
    assert report_data.main([*argv, "--physics", "0123456789abcdef"]) in (0, 1)  # one physics, chosen
    assert "**1 of 120 runs**" in (tmp_path / "reproduction.md").read_text()


def test_a_doc_without_the_markers_is_refused_naming_it(tmp_path, capsys):
    _, argv = _copy(tmp_path)
    (tmp_path / "README.md").write_text("# readme without a block\n")
    assert report_data.main(argv) == 2
    assert "README.md: no generated block 'paper'" in capsys.readouterr().err
    assert "paper: generated" not in (tmp_path / "reproduction.md").read_text().replace(measures.begin("paper"), "")  # nothing written


def test_reach_generation_and_separability_measures():
    hist = [{"best_fitness_mm": v} for v in (0.0, 50.0, 89.0, 91.0, 100.0)]
    assert measures.reach_generation(hist) == 3.0  # first >= 90 % of the final 100
    assert np.isnan(measures.reach_generation([{"best_fitness_mm": -3.0}]))
    a, b = np.zeros((3, 4)), np.ones((3, 4))
    a[:, 0], b[:, 0] = [0, 0.1, 0.2], [1, 1.1, 1.2]
    assert measures.loo_accuracy(np.vstack([a, b]), ["nonsensing"] * 3 + ["sensing"] * 3) == 1.0
    mixed = np.vstack([a, a + 1e-3])
    assert measures.loo_accuracy(mixed, ["nonsensing", "sensing"] * 3) < 0.5  # neighbours of the other label
    assert np.isnan(measures.loo_accuracy(a[:2], ["nonsensing", "sensing"]))


@pytest.mark.parametrize("missing", ["paper.csv"])
def test_no_data_file_is_one_line(tmp_path, capsys, missing):
    data, argv = _copy(tmp_path)
    (data / missing).unlink()
    assert report_data.main(argv) == 2
    assert "no such data file" in capsys.readouterr().err
