"""Sweeps on a real Slurm cluster (`hydra/launcher=slurm`, `vsr_mj/runs/slurm.py`).

The cluster is the single node that `bash .ci/slurm start` brings up (slurmctld, slurmd, and
slurmdbd on MariaDB, so that `sacct` answers); `.ci/run` starts it before the tests and stops it
after. Where no Slurm answers, these tests are skipped, saying why. Each sweep is the README's
Slurm recipe ("On a Slurm cluster") with this cluster's partition and a small budget.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import time
from pathlib import Path

import pytest
from conftest import NO_PLOT, ROOT, SMALL, cli, slurm_problem, start_main, wait_for_generation

from vsr_mj.config import compose
from vsr_mj.runs import launcher as launcher_
from vsr_mj.runs import sweep
from vsr_mj.system import records

pytestmark = [pytest.mark.slurm, pytest.mark.skipif(bool(slurm_problem()), reason=str(slurm_problem()))]


def _partition() -> str:
    out = subprocess.run(["sinfo", "--noheader", "--format=%P"], capture_output=True, text=True, timeout=20).stdout.split()
    return next((p.rstrip("*") for p in out if p.endswith("*")), out[0].rstrip("*"))


def readme_commands(heading: str) -> list[list[str]]:
    """The `python -m vsr_mj.main` commands of the README's first bash block under `heading`: their arguments."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text[text.index(heading) :].split("```bash\n", 1)[1].split("```", 1)[0].replace("\\\n", " ")
    return [shlex.split(line)[3:] for line in block.splitlines() if line.startswith("python -m vsr_mj.main ")]


def on_this_cluster(args: list[str]) -> list[str]:
    """A README command with this cluster's partition for the README's placeholder `debug`."""
    return [f"hydra.launcher.partition={_partition()}" if a == "hydra.launcher.partition=debug" else a for a in args]


def recipe(sweep_dir: Path, *, timeout_min: int = 10) -> list[str]:
    """The README's Slurm recipe's launcher options ("On a Slurm cluster"), on this cluster, into `sweep_dir`."""
    first = on_this_cluster(readme_commands("### On a Slurm cluster")[0])
    options = [a for a in first if a.startswith(("hydra/launcher=", "hydra.launcher."))]
    return [
        *(a for a in options if not a.startswith("hydra.launcher.timeout_min=")),
        f"hydra.launcher.timeout_min={timeout_min}",
        f"hydra.sweep.dir={sweep_dir}",
    ]


# Sweeps whose jobs must outlast a clock (a kill's delay, Slurm's time-limit tick) run a controller
# that waits instead of computing (tests/custom_controller.py): as long on any machine, no core busy.
PATIENT_ENV = {"PYTHONPATH": str(ROOT / "tests")}  # custom_controller, in the Slurm jobs too


def patient(wait_s: float) -> list[str]:
    """The overrides of `custom_controller.Patient`, each generation `wait_s` longer."""
    return [f"hydra.searchpath=[file://{ROOT / 'tests' / 'conf'}]", "controller=patient", f"controller.params.wait_s={wait_s}"]


def test_the_readmes_slurm_commands_compose_to_the_slurm_launcher_with_what_they_give():
    launcher_.register()  # what `python -m vsr_mj.main` does first: `hydra/launcher=slurm` among the options
    small, *paper = readme_commands("### On a Slurm cluster")
    assert small[0] == "-m" and "experiment=smoke" in small and len(paper) == 2
    for args in [small, *paper]:
        cfg = compose([a for a in args if a != "-m" and "," not in a], return_hydra_config=True)  # one job of it
        launcher = cfg.hydra.launcher
        assert launcher._target_ == "hydra_plugins.vsr_mj_launcher.SlurmLauncher" and launcher.max_num_timeout == 3
        given = {a.split("=", 1)[0].removeprefix("hydra.launcher."): a.split("=", 1)[1] for a in args if a.startswith("hydra.launcher.")}
        assert {k: str(launcher[k]) for k in given} == given  # the partition, cores, memory, time limit as written
    for args, experiment in zip(paper, ("paper_even", "paper_uneven")):
        cfg = compose(args, return_hydra_config=True)
        assert f"experiment={experiment}" in args and "range(30)" in str(cfg.hydra.sweeper.params.seed)  # the 30 seeds


def _bests(sweep_dir: Path) -> dict[str, tuple]:
    out = {}
    for p in sorted(sweep_dir.rglob(records.BEST)):
        b = records.Best.read(p)
        out[p.parent.name] = (b.fitness_mm, tuple(b.theta))
    return out


def test_the_readmes_slurm_sweep_gives_the_same_bests_bit_for_bit_as_under_processes(tmp_path):
    on_slurm, local = tmp_path / "slurm", tmp_path / "processes"
    res = cli("vsr_mj.main", *on_this_cluster(readme_commands("### On a Slurm cluster")[0]), f"hydra.sweep.dir={on_slurm}")
    assert res.returncode == 0, res.stderr
    res = cli("vsr_mj.main", "-m", *SMALL, "seed=0,1", "hydra/launcher=processes", f"hydra.sweep.dir={local}")
    assert res.returncode == 0, res.stderr
    a, b = _bests(on_slurm), _bests(local)
    assert sorted(a) == ["seed0", "seed1"] and a == b  # fitness and θ, bit for bit
    assert (on_slurm / "multirun.yaml").exists() and not (on_slurm / sweep.FAILED_JOBS).exists()


def _squeue(*args: str) -> list[list[str]]:
    res = subprocess.run(["squeue", "--noheader", "--array", *args], capture_output=True, text=True, timeout=20)
    return [line.split() for line in res.stdout.splitlines() if line.strip()]


def _job_of(sweep_dir: Path, num: int, timeout: float = 60) -> str:
    """The Slurm job that runs sweep job `num` (submitit's folder for it, `ARRAY_num`), once running."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        for folder in (sweep_dir / ".submitit").glob(f"*_{num}"):
            if [folder.name, "RUNNING"] in _squeue("--format=%i %T"):
                return folder.name
        time.sleep(0.5)
    raise AssertionError(f"sweep job {num} of {sweep_dir} is not running on Slurm")


def test_scancel_of_a_running_job_fails_it_alone_even_where_sacct_cannot_answer_and_resume_completes_it(tmp_path):
    """sacct is made to fail (a cluster without accounting): the sweep still ends, by squeue."""
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "sacct").write_text("#!/bin/sh\necho 'sacct: error: Slurm accounting storage is disabled' >&2\nexit 1\n")
    (fake / "sacct").chmod(0o755)
    env = dict(os.environ, PATH=f"{fake}:{os.environ['PATH']}", **PATIENT_ENV)
    sweep_dir = tmp_path / "sweep"
    long = [*SMALL, *patient(0.05), "ea.n_gen=100", NO_PLOT]  # ~9 s: the kill comes KillWait (2 s, .ci/slurm) after scancel, while it runs
    proc = start_main("-m", *long, "seed=0,1", *recipe(sweep_dir), env=env)
    victim_dir = sweep_dir / "worm-even-patient" / "seed0"
    wait_for_generation(victim_dir, proc, 2)
    victim = _job_of(sweep_dir, 0)
    subprocess.run(["scancel", victim], check=True, timeout=20)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err[-3000:]
    failed = records.read_json(sweep_dir / sweep.FAILED_JOBS)
    assert [(f["job"], f["exit"]) for f in failed] == [(0, 1)] and f"Slurm job {victim} ended" in failed[0]["error"], failed
    assert sorted(p.parent.name for p in sweep_dir.rglob(records.RESULT)) == ["seed1"]  # the other ran on
    res = cli("vsr_mj.main", "-m", *long, "seed=0,1", "resume=true", *recipe(sweep_dir), env=PATIENT_ENV)
    assert res.returncode == 0, res.stderr
    assert sorted(p.parent.name for p in sweep_dir.rglob(records.RESULT)) == ["seed0", "seed1"]
    assert not (sweep_dir / sweep.FAILED_JOBS).exists()


def test_a_job_at_its_time_limit_is_requeued_and_resumes_from_its_last_generation(tmp_path):
    """Slurm signals the job `signal_delay_s` before its limit; submitit requeues it, with
    resume=true, and it continues its run folder. (Slurm holds a requeued job back for
    `AuthInfo=cred_expire` seconds before it may start again: 5 on the cluster of .ci/slurm, 120 by
    default. Started sooner, by `scontrol update StartTime=now`, slurmd kills it: "Job credential
    revoked".)

    Slurm looks at time limits every 30 s and signals a job whose time left is within
    `signal_delay_s` + 30 s (measured on .ci/slurm's cluster: `--signal=USR2@20` on a 1-minute job
    came 26 s after its start). So at 20 the job is signalled at the first look after it has run
    10 s of its minute (10-40 s), and again in each later run that lasts past a look. (At 50, the
    first look after the start, however soon: one came 0.4 s after it, before submitit's handler
    was in place, and USR2's default action ended the job.) The job lasts about 50 s on any
    machine, waiting rather than computing (`custom_controller.Patient`: `patient(0.25)`): past the
    first signal by 10 s, with no core kept busy meanwhile."""
    sweep_dir = tmp_path / "sweep"
    n_gen = 170
    overrides = [
        *SMALL,
        NO_PLOT,
        *patient(0.25),
        f"ea.n_gen={n_gen}",
        "seed=0",
        *recipe(sweep_dir, timeout_min=1),
        "hydra.launcher.signal_delay_s=20",
        "hydra.launcher.max_num_timeout=10",
    ]
    proc = start_main("-m", *overrides, env=dict(os.environ, **PATIENT_ENV))
    folder = sweep_dir / "worm-even-patient" / "seed0"
    _, err = proc.communicate(timeout=600)
    assert (folder / "main.log").exists(), f"exit {proc.returncode}: {err[-3000:]}"
    log = (folder / "main.log").read_text()
    resumed = [line for line in log.splitlines() if "resuming after generation" in line]
    assert resumed, log[-3000:]
    assert all(int(line.split("resuming after generation ")[1].split()[0]) > 0 for line in resumed)  # not from zero
    assert proc.returncode == 0, err[-3000:]
    assert records.Result.read(folder / records.RESULT).status == "complete"
    generations = [int(h["generation"]) for h in records.read_history(folder / records.HISTORY)]
    assert generations == list(range(n_gen + 1)) and not (sweep_dir / sweep.FAILED_JOBS).exists()  # each once, in order
