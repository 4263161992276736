"""The application: run records, determinism, SIGKILL and resume, bad input, sweeps, experiments."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, cli, compose_main, group_options

from vsr_mj import records

SMALL = ["experiment=smoke"]
COMPLETE = {records.CONFIG, records.HISTORY, records.BEST, records.CHECKPOINT, records.RESULT, records.TRAJECTORIES}


def history_without_wall(run_dir: Path):
    rows = records.read_history(run_dir / records.HISTORY)
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def best_theta(run_dir: Path):
    return records.read_json(run_dir / records.BEST)["theta"]


def main(*overrides, cwd=None):
    return cli("vsr_mj.main", *overrides, cwd=cwd)


def test_a_run_writes_complete_records(tmp_path):
    res = main(*SMALL, "env=uneven", "morph=biped", f"hydra.run.dir={tmp_path}")
    assert res.returncode == 0, res.stderr
    assert COMPLETE | {records.VALIDATION} <= {p.name for p in tmp_path.iterdir()}
    hist = list(csv.DictReader(open(tmp_path / records.HISTORY)))
    assert list(hist[0]) == records.HISTORY_COLUMNS and [int(h["generation"]) for h in hist] == [0, 1, 2]
    assert [int(h["evaluations"]) for h in hist] == [4, 9, 14]
    best_so_far = [float(h["best_fitness_mm"]) for h in hist]
    assert best_so_far == sorted(best_so_far)  # the best never gets worse
    best = records.read_json(tmp_path / records.BEST)
    assert len(best["theta"]) == best["n_params"] == 110 and best["config"]["morph"]["name"] == "biped"
    val = records.read_json(tmp_path / records.VALIDATION)
    assert set(val["scenarios"]) == {"flat", "step", "sin"}
    for v in val["scenarios"].values():
        assert v["rho"] == pytest.approx(v["distance_mm"] / best["fitness_mm"])
    traj = records.read_npz(tmp_path / records.TRAJECTORIES)
    assert set(traj) == {"com_uneven", "com_flat", "com_step", "com_sin"}
    assert traj["com_uneven"].shape == (201, 3)
    assert (traj["com_uneven"][-1, 0] - traj["com_uneven"][0, 0]) * 1e3 == best["fitness_mm"]
    assert "best" in res.stdout and "generations" in res.stdout  # the summary line in the log
    assert "main.log" in {p.name for p in tmp_path.iterdir()}


def test_the_best_replays_from_its_record(tmp_path):
    from omegaconf import OmegaConf

    from vsr_mj.build import build

    assert main(*SMALL, f"hydra.run.dir={tmp_path}").returncode == 0
    best = records.read_json(tmp_path / records.BEST)
    parts = build(OmegaConf.create(best["config"]), 1)
    ev = parts.evaluator.evaluate(np.array([best["theta"]]), parts.gravity[best["evolution_scenario"]])
    assert ev.fitness_mm[0] == best["fitness_mm"]


@pytest.mark.slow
def test_same_seed_same_result_at_one_and_two_threads(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    over = [*SMALL, "ea.n_gen=4", "controller=sensing", "seed=5"]
    assert main(*over, "sim.nthread=1", f"hydra.run.dir={a}").returncode == 0
    assert main(*over, "sim.nthread=2", f"hydra.run.dir={b}").returncode == 0
    assert history_without_wall(a) == history_without_wall(b)
    assert records.read_json(a / records.BEST)["theta"] == records.read_json(b / records.BEST)["theta"]
    c = tmp_path / "c"
    assert main(*[o for o in over if o != "seed=5"], "seed=6", f"hydra.run.dir={c}").returncode == 0
    assert history_without_wall(a) != history_without_wall(c)  # the seed matters


@pytest.mark.slow
def test_sigkill_and_resume_equals_an_uninterrupted_run(tmp_path):
    over = ["experiment=smoke", "ea.n_pop=6", "ea.n_gen=14", "sim.n_sim=600", "controller=sensing", "seed=2"]
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert main(*over, f"hydra.run.dir={whole}").returncode == 0
    proc = subprocess.Popen(
        [sys.executable, "-m", "vsr_mj.main", *over, f"hydra.run.dir={killed}"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    ck = killed / records.CHECKPOINT
    deadline = time.time() + 120
    gen = -1
    while time.time() < deadline and proc.poll() is None:
        try:
            gen = json.loads(ck.read_text())["generation"]
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        if gen >= 4:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the run finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (killed / records.RESULT).exists()
    res = main(*over, f"hydra.run.dir={killed}")
    assert res.returncode == 2 and "resume=true" in res.stderr  # no silent restart
    res = main(*over, "resume=true", f"hydra.run.dir={killed}")
    assert res.returncode == 0, res.stderr
    assert "resuming after generation" in res.stdout
    assert history_without_wall(killed) == history_without_wall(whole)
    best_so_far = [h["best_fitness_mm"] for h in history_without_wall(whole)]
    assert best_so_far == sorted(best_so_far) and len(best_so_far) == 15
    assert best_theta(killed) == best_theta(whole)
    w, k = (records.read_json(d / records.RESULT) for d in (whole, killed))
    assert (w["fitness_mm"], w["evaluations"], w["simulations"]) == (k["fitness_mm"], k["evaluations"], k["simulations"])


def _no_result(d: Path):
    names = {p.name for p in d.iterdir()} if d.exists() else set()
    return not names & {records.RESULT, records.BEST, records.HISTORY}


@pytest.mark.parametrize(
    "override, fragment",
    [
        ("morph=snake", "Could not find 'morph/snake'"),
        ("controller=smart", "Could not find 'controller/smart'"),
        ("ea.npop=5", "Could not override 'ea.npop'"),
        ("ea.n_pop=0", "ea.n_pop: must be >= 1, got 0"),
        ("sim.timestep_s=-0.001", "sim.timestep_s: must be > 0"),
        ("ea.n_gen=ten", "ea.n_gen"),
        ("morph.layers=[['#.#']]", "morph.layers: the voxels are not face-connected"),
    ],
)
def test_bad_input_fails_clearly_and_leaves_no_result(tmp_path, override, fragment):
    res = main(*SMALL, override, f"hydra.run.dir={tmp_path / 'run'}")
    assert res.returncode != 0
    assert fragment in res.stderr
    assert _no_result(tmp_path / "run")


def test_corrupt_and_mismatched_checkpoints_are_refused(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / records.CHECKPOINT).write_text('{"version": 1, "generation": ')
    res = main(*SMALL, "resume=true", f"hydra.run.dir={run}")
    assert res.returncode == 2 and "corrupt checkpoint" in res.stderr and "checkpoint.json" in res.stderr
    assert _no_result(run)

    other = tmp_path / "other"
    proc = main(*SMALL, "ea.n_gen=5", f"hydra.run.dir={other}")
    assert proc.returncode == 0
    (other / records.RESULT).unlink()  # as if killed before the end
    res = main(*SMALL, "ea.n_gen=6", "resume=true", f"hydra.run.dir={other}")
    assert res.returncode == 2
    assert "written by another config" in res.stderr and "ea.n_gen (5 in the checkpoint, 6 now)" in res.stderr
    assert not (other / records.RESULT).exists()


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["basic", "joblib", "submitit_local"])
def test_sweeps_leave_a_complete_record_per_job(tmp_path, launcher):
    sweep = tmp_path / "sweep"
    res = main(
        "-m",
        *SMALL,
        "morph=worm,biped",
        "controller=sensing,nonsensing",
        "seed=0,1",
        f"hydra.sweep.dir={sweep}",
        f"hydra/launcher={launcher}",
    )
    assert res.returncode == 0, res.stderr[-3000:]
    runs = sorted(p.parent for p in sweep.rglob(records.RESULT))
    assert len(runs) == 8
    for r in runs:
        assert COMPLETE <= {p.name for p in r.iterdir()}
        assert records.read_json(r / records.RESULT)["status"] == "complete"


@pytest.mark.parametrize("experiment", group_options("experiment"))
def test_every_experiment_file_composes(experiment):
    cfg = compose_main([f"experiment={experiment}"], return_hydra_config=True)
    assert cfg.ea.n_pop >= 1 and cfg.sim.n_sim >= 1
    if experiment.startswith("paper"):
        assert cfg.hydra.mode.name == "MULTIRUN"
        params = cfg.hydra.sweeper.params
        assert params.morph == "worm,biped,tripod" and params.controller == "nonsensing,sensing"
        assert params.seed == "range(30)"
        assert (cfg.ea.n_pop, cfg.ea.n_gen, cfg.sim.n_sim, cfg.sim.timestep_s) == (30, 200, 10000, 1.4e-4)
        assert cfg.env.name == experiment.removeprefix("paper_")


def test_nthread_defaults_to_the_jobs_cores(monkeypatch):
    from omegaconf import OmegaConf

    from vsr_mj.evaluator import usable_cores
    from vsr_mj.main import default_nthread

    cfg = OmegaConf.create({"sim": {"nthread": None}})
    monkeypatch.delenv("SLURM_CPUS_PER_TASK", raising=False)
    assert default_nthread(cfg) == usable_cores()
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "1")
    assert default_nthread(cfg) == 1
    assert default_nthread(OmegaConf.create({"sim": {"nthread": 3}})) == 3
