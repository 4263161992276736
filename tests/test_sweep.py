"""Sweeps (`-m`): a complete record per job under every launcher, a bad job failing alone, composing up front."""

import pytest
from conftest import SMALL, cli

from vsr_mj import records, sweep

COMPLETE = {records.CONFIG, records.HISTORY, records.BEST, records.CHECKPOINT, records.RESULT, records.TRAJECTORIES}


def main(*overrides, cwd=None):
    return cli("vsr_mj.main", *overrides, cwd=cwd)


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["basic", "joblib", "submitit_local"])
def test_sweeps_leave_a_complete_record_per_job(tmp_path, launcher):
    sweep_dir = tmp_path / "sweep"
    res = main(
        "-m",
        *SMALL,
        "morph=worm,biped",
        "controller=sensing,nonsensing",
        "seed=0,1",
        f"hydra.sweep.dir={sweep_dir}",
        f"hydra/launcher={launcher}",
    )
    assert res.returncode == 0, res.stderr[-3000:]
    runs = sorted(p.parent for p in sweep_dir.rglob(records.RESULT))
    assert len(runs) == 8
    for r in runs:
        assert COMPLETE <= {p.name for p in r.iterdir()}
        assert records.read_json(r / records.RESULT)["status"] == "complete"


@pytest.mark.slow
@pytest.mark.robustness
@pytest.mark.parametrize("launcher", ["basic", "joblib"])
def test_a_bad_job_fails_alone_and_the_sweep_says_which(tmp_path, launcher):
    sweep_dir = tmp_path / "sweep"
    res = main("-m", *SMALL, "seed=0,-1,1", f"hydra.sweep.dir={sweep_dir}", f"hydra/launcher={launcher}")
    assert res.returncode == 1
    assert "1 job(s) of the sweep failed" in res.stderr and "seed=-1), exit 2: seed: must be >= 0, got -1" in res.stderr
    done = sorted(p.parent.name for p in sweep_dir.rglob(records.RESULT))
    assert done == ["seed0", "seed1"]  # the others ran to completion
    failed = records.read_json(sweep_dir / sweep.FAILED_JOBS)
    assert [(f["job"], f["exit"], f["overrides"][-1]) for f in failed] == [(1, 2, "seed=-1")]
    assert not (sweep_dir / sweep.FAILURES).exists()
    # Fixed and resumed, the sweep is clean, and the old list of failures goes.
    res = main("-m", *SMALL, "seed=0,1", "resume=true", f"hydra.sweep.dir={sweep_dir}", f"hydra/launcher={launcher}")
    assert res.returncode == 0, res.stderr
    assert not (sweep_dir / sweep.FAILED_JOBS).exists()


@pytest.mark.robustness
def test_a_sweep_with_a_job_that_does_not_compose_is_refused_before_any_job_runs(tmp_path):
    sweep_dir = tmp_path / "sweep"
    res = main("-m", *SMALL, "morph=worm,snake", "seed=0,1", f"hydra.sweep.dir={sweep_dir}")
    assert res.returncode == 1
    assert "job 2 (experiment=smoke morph=snake seed=0) does not compose: In 'config': Could not find 'morph/snake'" in res.stderr
    assert "no job was run" in res.stderr and list(sweep_dir.rglob("*")) == []


@pytest.mark.robustness
def test_jobs_that_differ_only_in_numbers_are_composed_once_before_the_sweep(tmp_path, monkeypatch):
    import hydra

    calls = []
    real = hydra.compose
    monkeypatch.setattr(hydra, "compose", lambda *a, **kw: calls.append(kw["overrides"]) or real(*a, **kw))
    res = main("-m", *SMALL, "ea.n_gen=0", "seed=0,1,2", "controller=sensing,nonsensing", f"hydra.sweep.dir={tmp_path / 's'}")
    assert res.returncode == 0, res.stderr
    assert len(list((tmp_path / "s").rglob(records.RESULT))) == 6
    assert sorted(c[-1] for c in calls) == ["controller=nonsensing", "controller=sensing"]  # seeds: one each
