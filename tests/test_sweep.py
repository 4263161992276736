"""Sweeps (`-m`): a complete record per job under every launcher, a bad job failing alone, composing up front."""

import os
import signal
import time
from pathlib import Path

import pytest
from conftest import NO_PLOT, SMALL, cli, start_main, wait_for_generation

from vsr_mj.runs import sweep
from vsr_mj.system import records

COMPLETE = {records.CONFIG, records.HISTORY, records.BEST, records.CHECKPOINT, records.RESULT, records.TRAJECTORIES}


def main(*overrides, cwd=None):
    """`python -m vsr_mj.main overrides` without the end-of-run plot (first, so that the messages end as
    the tests' own overrides do): every job here is a process of its own."""
    lead = [o for o in overrides[:1] if o == "-m"]
    rest = [o for o in overrides[len(lead) :] if o != NO_PLOT]
    return cli("vsr_mj.main", *lead, NO_PLOT, *rest, cwd=cwd)


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["basic", "joblib", "submitit_local", "processes"])
def test_sweeps_leave_a_complete_record_per_job(tmp_path, launcher):
    sweep_dir = tmp_path / "sweep"
    res = main(
        "-m",
        *SMALL,
        "morph=worm,biped",
        "controller=sensing,nonsensing",
        f"hydra.sweep.dir={sweep_dir}",
        f"hydra/launcher={launcher}",
    )  # 2 x 2 jobs: the other axes (seeds, envs) are swept by the tests below
    assert res.returncode == 0, res.stderr[-3000:]
    runs = sorted(p.parent for p in sweep_dir.rglob(records.RESULT))
    assert len(runs) == 4
    for r in runs:
        assert COMPLETE <= {p.name for p in r.iterdir()}
        assert records.read_json(r / records.RESULT)["status"] == "complete"


@pytest.mark.slow
@pytest.mark.robustness
@pytest.mark.parametrize("launcher", ["basic", "joblib", "processes"])
def test_a_bad_job_fails_alone_and_the_sweep_says_which(tmp_path, launcher):
    """A sweep's status: 2 where every failed job was a config mistake (this one), 1 where any other
    failure is among them (a killed job: `test_a_job_killed_by_sigkill_fails_alone_and_resume_finishes_it`)."""
    sweep_dir = tmp_path / "sweep"
    res = main("-m", *SMALL, "seed=0,-1,1", f"hydra.sweep.dir={sweep_dir}", f"hydra/launcher={launcher}")
    assert res.returncode == 2  # every failed job a config mistake: the sweep exits as such a run does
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
    sweep_dir = tmp_path / "deep" / "sweep"
    res = cli("vsr_mj.main", "-m", *SMALL, "morph=worm,snake", "seed=0,1", f"hydra.sweep.dir={sweep_dir}")  # no job runs
    assert res.returncode == 1
    assert "job 2 (experiment=smoke morph=snake seed=0) does not compose: In 'config': Could not find 'morph/snake'" in res.stderr
    assert "no job was run" in res.stderr and not (tmp_path / "deep").exists()  # nor the folders made for it
    (tmp_path / "mine").mkdir()  # a folder of the user's stays, empty as it was
    res = cli("vsr_mj.main", "-m", *SMALL, "morph=worm,snake", f"hydra.sweep.dir={tmp_path / 'mine'}")
    assert res.returncode == 1 and (tmp_path / "mine").is_dir() and not any((tmp_path / "mine").iterdir())


@pytest.mark.slow
@pytest.mark.robustness
def test_each_job_is_composed_once_and_those_that_differ_only_in_numbers_once_before_the_sweep(tmp_path, monkeypatch):
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    calls = []
    real = ConfigLoaderImpl.load_sweep_config
    monkeypatch.setattr(
        ConfigLoaderImpl,
        "load_sweep_config",
        lambda self, master_config, sweep_overrides: calls.append(sweep_overrides) or real(self, master_config, sweep_overrides),
    )
    res = main("-m", *SMALL, "ea.n_gen=0", "seed=0,1", "controller=sensing,nonsensing", f"hydra.sweep.dir={tmp_path / 's'}")
    assert res.returncode == 0, res.stderr
    assert len(list((tmp_path / "s").rglob(records.RESULT))) == 4
    assert sorted(c[-1] for c in calls[:2]) == ["controller=nonsensing", "controller=sensing"]  # before the sweep: the seeds compose alike
    assert len(calls) == len({tuple(c) for c in calls}) == 4  # checked, then launched: each job composed once in the sweep's process


def test_a_sweep_over_the_options_of_a_users_config_folder_composes_them_from_it(tmp_path):
    """`hydra.searchpath` (the README's way to add a config folder) counts in the composition of
    every job before the sweep, as it does in the jobs themselves."""
    conf = Path(__file__).parent / "conf"  # tests/conf/controller/constant.yaml
    sweep_dir = tmp_path / "s"
    res = main(
        "-m", *SMALL, "ea.n_gen=0", f"hydra.searchpath=[file://{conf}]", "controller=constant,sensing", "hydra/launcher=basic",
        f"hydra.sweep.dir={sweep_dir}",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert sorted(p.parent.parent.name for p in sweep_dir.rglob(records.RESULT)) == ["worm-even-constant", "worm-even-sensing"]


# ---------------------------------------------------------------------------- hydra/launcher=processes under signals
LONG = ["experiment=smoke", "ea.n_gen=60", "sim.n_sim=400", NO_PLOT, "hydra/launcher=processes", "hydra.launcher.n_jobs=2"]


def _pids_writing(folder) -> list[int]:
    """The processes whose command line names `folder` (Linux /proc)."""
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                if str(folder) in (p / "cmdline").read_bytes().decode(errors="replace"):
                    out.append(int(p.name))
            except OSError:
                pass
    return out


def _history(run):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in records.read_history(run / records.HISTORY)]


@pytest.mark.slow
@pytest.mark.robustness
def test_a_job_killed_by_sigkill_fails_alone_and_resume_finishes_it(tmp_path):
    sweep_dir = tmp_path / "sweep"
    proc = start_main("-m", *LONG, "seed=0,1", f"hydra.sweep.dir={sweep_dir}")
    seed0 = sweep_dir / "worm-even-sensing" / "seed0"
    wait_for_generation(seed0, proc, 2)
    (victim,) = [p for p in _pids_writing(f"hydra.run.dir={seed0}") if p != proc.pid]
    os.kill(victim, signal.SIGKILL)  # what the OOM killer does
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err
    assert "job 0 (" in err and "exit -9: killed by SIGKILL" in err
    assert sorted(p.parent.name for p in sweep_dir.rglob(records.RESULT)) == ["seed1"]  # the other ran on
    assert [(f["job"], f["exit"]) for f in records.read_json(sweep_dir / sweep.FAILED_JOBS)] == [(0, -9)]
    res = main("-m", *LONG, "seed=0,1", "resume=true", f"hydra.sweep.dir={sweep_dir}")
    assert res.returncode == 0, res.stderr[-2000:]
    alone = tmp_path / "alone"
    assert main(*LONG[:3], "seed=0", f"hydra.run.dir={alone}").returncode == 0
    assert _history(seed0) == _history(alone) and not (sweep_dir / sweep.FAILED_JOBS).exists()


@pytest.mark.slow
@pytest.mark.robustness
def test_sigterm_to_a_sweep_stops_its_jobs_and_resume_finishes_the_rest(tmp_path):
    sweep_dir = tmp_path / "sweep"
    proc = start_main("-m", *LONG, "seed=0,1,2", f"hydra.sweep.dir={sweep_dir}")
    for s in (0, 1):
        wait_for_generation(sweep_dir / "worm-even-sensing" / f"seed{s}", proc, 2)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)  # what scancel and a time limit send
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM and time.monotonic() - t0 < 60, err
    assert "stopped by SIGTERM: 0 job(s) ended, 2 stopped, 1 not started" in err
    assert _pids_writing(sweep_dir) == []  # no job left behind
    failed = records.read_json(sweep_dir / sweep.FAILED_JOBS)
    assert [(f["job"], f["exit"]) for f in failed] == [(0, 143), (1, 143), (2, 143)]
    assert not list(sweep_dir.rglob(records.RESULT))
    res = main("-m", *LONG, "seed=0,1,2", "resume=true", f"hydra.sweep.dir={sweep_dir}")
    assert res.returncode == 0, res.stderr[-2000:]
    assert len(list(sweep_dir.rglob(records.RESULT))) == 3


@pytest.mark.robustness
def test_jobs_that_would_write_one_folder_are_refused_before_any_starts(tmp_path):
    sweep_dir = tmp_path / "sweep"
    res = main("-m", *SMALL, "seed=0,1", "hydra/launcher=processes", "hydra.sweep.subdir=same", f"hydra.sweep.dir={sweep_dir}")
    assert res.returncode == 2 and "would both write" in res.stderr and "no job was run" in res.stderr
    assert not sweep_dir.exists()  # refused: no folder, no stale lock left behind


@pytest.mark.slow
@pytest.mark.robustness
def test_sigterm_to_a_joblib_sweep_leaves_no_worker_behind_and_resume_finishes_it(tmp_path):
    sweep_dir = tmp_path / "sweep"
    over = [*LONG[:4], "hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]
    proc = start_main("-m", *over, "seed=0,1,2", f"hydra.sweep.dir={sweep_dir}")
    wait_for_generation(sweep_dir / "worm-even-sensing" / "seed0", proc, 2)
    workers = sweep.descendants(proc.pid)
    assert workers
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM and "the sweep was stopped by SIGTERM" in err, err[-2000:]
    assert time.monotonic() - t0 < 8  # at once: its workers stop on SIGTERM, and it does not wait out the 10 s before SIGKILL
    time.sleep(1.0)
    assert not [p for p in workers if sweep.running(p)]
    res = main("-m", *over, "seed=0,1,2", "resume=true", f"hydra.sweep.dir={sweep_dir}")
    assert res.returncode == 0, res.stderr[-2000:]
    assert len(list(sweep_dir.rglob(records.RESULT))) == 3


def test_the_processes_launcher_forwards_each_jobs_lines_whole_and_named(capsys):
    """Parallel jobs' progress and log lines reach the sweep's stderr and stdout one whole line at a time, each `[job N] `."""
    import sys

    from vsr_mj.runs import launcher

    talk = "import sys\nfor i in range(300): print(f'worm-even-sensing seed {sys.argv[1]} [####....] gen {i}/300', file=sys.stderr)\n"
    talk += "print('vsr_mj.main: error: seed: must be >= 0, got -1', file=sys.stderr)\nprint(f'summary of seed {sys.argv[1]}')"
    jobs = [launcher.Job(num, [f"seed={num}"], Path("unused")) for num in (3, 4)]
    for j in jobs:
        launcher._start(j, [sys.executable, "-c", talk, str(j.num)], dict(os.environ))
    for j in jobs:
        j.process.wait(timeout=60)
        launcher._join(j)
    got = capsys.readouterr()
    err, out = got.err.splitlines(), got.out.splitlines()
    for j in jobs:
        mine = [x.removeprefix(f"[job {j.num}] ") for x in err if x.startswith(f"[job {j.num}] ")]
        want = [f"worm-even-sensing seed {j.num} [####....] gen {i}/300" for i in range(300)]
        assert mine == [*want, "vsr_mj.main: error: seed: must be >= 0, got -1"]  # whole, in order, none lost
        assert launcher._why(j, 2) == "seed: must be >= 0, got -1"  # the failure's message: the job's own line
        assert f"[job {j.num}] summary of seed {j.num}" in out
    assert len(err) == 2 * 301 and len(out) == 2  # nothing else: no line without its job


def test_a_sweeps_status_is_a_config_mistakes_only_where_every_failed_job_was_one():
    config, killed = {"exit": 2}, {"exit": -9}
    assert sweep.sweep_status([config, config]) == 2
    assert sweep.sweep_status([config, killed]) == 1 and sweep.sweep_status([killed]) == 1
