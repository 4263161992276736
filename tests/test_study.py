"""vsr_mj.study: a study is data that grows; started again it runs only what the data lacks."""

from __future__ import annotations

import csv
import json

import pytest

from vsr_mj import study as study_mod
from vsr_mj.runs import studies

SMOKE = """\
name: tiny
about: two seeds of the smoke budget
seeds: 2
cells:
  env: [even]
  morph: [worm]
  controller: [nonsensing]
overrides: [experiment=smoke]
"""


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture
def tiny(tmp_path):
    spec = tmp_path / "tiny.yaml"
    spec.write_text(SMOKE)
    return spec


@pytest.mark.slow
def test_a_study_adds_a_row_per_run_and_runs_only_what_its_data_lacks(tmp_path, tiny, capsys):
    data, runs = tmp_path / "data", tmp_path / "runs"
    argv = [str(tiny), "--jobs", "2", "--data", str(data), "--runs", str(runs)]
    assert study_mod.main(argv) == 0
    out = capsys.readouterr().out
    assert "0/2 runs" in out and "2 to run" in out and "2/2 runs in" in out
    got = rows(data / "tiny.csv")
    assert sorted(int(r["seed"]) for r in got) == [0, 1]
    for r in got:
        assert r["status"] == "complete" and len(r["physics"]) == 16 and r["code"]
        assert len(json.loads(r["theta"])) == 8  # the worm's eq. 1: a rest side and a phase per voxel
        assert float(r["fitness_mm"]) == pytest.approx(float(r["fitness_mm"]))  # a number
    curves = rows(data / "tiny_curves.csv")
    assert len(curves) == 2 and all(int(c["generations"]) == len(c["best_fitness_mm"].split()) == 3 for c in curves)
    # a finished run's best is its curve's last best
    by_seed = {c["seed"]: c for c in curves}
    for r in got:
        assert float(by_seed[r["seed"]]["best_fitness_mm"].split()[-1]) == pytest.approx(float(r["fitness_mm"]), abs=5e-4)

    # what a run of the same cell and budget is told the study measured (vsr_mj.main's last line)
    from vsr_mj.config import compose

    mean, sd, n = studies.measured(compose(["experiment=smoke", "morph=worm", "controller=nonsensing", "seed=7"]), "tiny", data)
    assert n == 2 and mean == pytest.approx(sum(float(r["fitness_mm"]) for r in got) / 2)
    assert studies.measured(compose(["experiment=smoke", "morph=worm", "controller=nonsensing", "ea.n_gen=3"]), "tiny", data) is None

    # again: nothing to run, nothing rewritten
    before = (data / "tiny.csv").read_bytes()
    assert study_mod.main(argv) == 0
    assert "2/2 runs" in capsys.readouterr().out and (data / "tiny.csv").read_bytes() == before

    # a row lost (or made on another physics) is run again, alone
    lines = before.decode().splitlines(keepends=True)
    (data / "tiny.csv").write_text(lines[0] + "".join(line.replace(got[0]["physics"], "0" * 16) for line in lines[1:2]) + lines[2])
    assert study_mod.main([*argv, "--status"]) == 0
    status = capsys.readouterr().out
    assert "1/2 runs" in status and f"to run: worm-even-nonsensing seed {got[0]['seed']}" in status
    assert study_mod.main(argv) == 0
    again = rows(data / "tiny.csv")
    current = [r for r in again if r["physics"] == got[0]["physics"]]
    assert len(current) == 2 and len(again) == 3  # the other physics's row is kept, not pooled
    assert {r["theta"] for r in current} == {r["theta"] for r in got}  # same seed, same run


def test_a_study_file_with_an_unknown_key_is_refused_naming_it(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SMOKE.replace("seeds: 2", "sedes: 2"))
    assert study_mod.main([str(bad), "--status", "--data", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'sedes'" in err and "did you mean 'seeds'" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "text, message",
    [
        (SMOKE.replace("seeds: 2", "seeds: 99999999999999999999"), "seeds: expected an integer from 1 to 10000"),
        (SMOKE.replace("morph: [worm]", "morph: []"), "cells.morph: expected a non-empty list"),
        (SMOKE.replace("  controller: [nonsensing]\n", ""), "cells: expected lists for exactly env, morph, controller"),
    ],
)
def test_a_study_file_out_of_range_is_one_line(tmp_path, capsys, text, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    assert study_mod.main([str(bad), "--status", "--data", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def test_the_paper_study_is_every_cell_at_ten_seeds():
    spec = studies.read_spec("paper")
    jobs = studies.plan(spec)
    assert len(jobs) == 120 and len(set(jobs)) == 120
    assert {(j.env, j.morph, j.controller) for j in jobs} == {
        (e, m, c) for e in ("even", "uneven") for m in ("worm", "biped", "tripod") for c in ("nonsensing", "sensing")
    }
    assert [j.seed for j in jobs[:12]] == [0] * 12  # seeds outermost: a study stopped early holds every cell


def test_an_unknown_study_name_lists_the_shipped_ones(capsys):
    assert study_mod.main(["papr", "--status"]) == 2
    assert "shipped: paper" in capsys.readouterr().err


def test_the_status_line_says_runs_done_each_runs_generation_and_the_time_left(tmp_path):
    import time

    spec = studies.Spec("tiny", "", 3, {"env": ["even"], "morph": ["worm"], "controller": ["nonsensing", "sensing"]}, ())
    st = study_mod.Study.__new__(study_mod.Study)  # no physics probe: the line needs the data and the folders only
    st.spec, st.data, st.runs, st.jobs, st._digests, st.physics = spec, tmp_path, tmp_path / "runs", studies.plan(spec), {}, "f" * 16
    st.rows_path, st.history_path = tmp_path / "tiny.csv", tmp_path / "tiny_curves.csv"
    st._digests = {(j.morph, j.controller, j.env, j.overrides): ("d" * 16, 200) for j in st.jobs}
    done = [dict.fromkeys(studies.COLUMNS, "") | {"morph": "worm", "controller": c, "env": "even", "seed": "0", "config": "d" * 16,
            "physics": "f" * 16, "wall_s": "600"} for c in ("nonsensing", "sensing")]  # fmt: skip
    from vsr_mj.system import records

    records.write_csv(st.rows_path, studies.COLUMNS, done)
    running_job = st.jobs[2]  # seed 1, non-sensing: 50 of 200 generations in 150 s
    folder = st.folder(running_job)
    folder.mkdir(parents=True)
    (folder / records.HISTORY).write_text("header\n" + "row\n" * 51)
    line = study_mod.status_line(st, st.jobs[3:], {running_job: (None, time.time() - 150, None)}, 2)
    assert line.startswith("study tiny: 2/6 done") and "worm-even-nonsensing seed 1 gen 50/200" in line and "3 to start" in line
    # left: the running run's 450 s at its pace, then 3 runs of 600 s measured, over 2 jobs: about 18 min
    assert "about 18m" in line or "about 17m" in line or "about 19m" in line, line
