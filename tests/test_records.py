"""Run records: one writer per folder (the lock), ordinary file modes, and the config's fingerprint."""

import os
import signal
import subprocess
import sys

import pytest
from conftest import ROOT, SMALL, cli, compose_main, snapshot, start_main, wait_for_generation
from omegaconf import OmegaConf

from vsr_mj import records, sweep

LONG = ["experiment=smoke", "ea.n_gen=150", "sim.n_sim=400"]  # some seconds: time to collide with it


def main(*overrides, cwd=None, env=None):
    return cli("vsr_mj.main", *overrides, cwd=cwd, env=env)


# ---------------------------------------------------------------------------- the fingerprint
def test_the_fingerprint_leaves_out_the_volatile_keys_and_its_digest_is_stable():
    cfg = compose_main([*SMALL, "quiet=true", "sim.nthread=3"])
    fp = records.fingerprint(cfg)
    assert fp == records.fingerprint(OmegaConf.to_container(cfg, resolve=True))  # a DictConfig or its dict alike
    assert "resume" not in fp and "quiet" not in fp and "render" not in fp and "nthread" not in fp["sim"]
    assert fp["ea"]["n_pop"] == cfg.ea.n_pop and "seed" not in records.fingerprint(cfg, drop=("seed",))
    assert records.digest(fp) == records.digest(records.fingerprint(compose_main(SMALL)))  # volatile keys change nothing
    assert records.digest(fp) != records.digest(records.fingerprint(compose_main([*SMALL, "ea.n_pop=5"])))
    assert len(records.digest(fp)) == 16 and records.digest({"a": 1, "b": 2}) == records.digest({"b": 2, "a": 1})


# ---------------------------------------------------------------------------- one writer per folder
@pytest.mark.slow
@pytest.mark.robustness
def test_a_second_run_on_a_busy_folder_is_refused_and_the_first_finishes_untouched(tmp_path):
    run = tmp_path / "run"
    first = start_main(*LONG, "seed=1", f"hydra.run.dir={run}")
    try:
        wait_for_generation(run, first)
        hydra_before = snapshot(run / ".hydra")
        res = main(*SMALL, "seed=2", f"hydra.run.dir={run}")
        assert res.returncode == 2
        assert f"{run} is being written by another process (pid {first.pid} " in res.stderr
        assert snapshot(run / ".hydra") == hydra_before  # the refused run wrote nothing
        out, err = first.communicate(timeout=300)
    finally:
        first.kill()
    assert first.returncode == 0, err
    for name in (records.BEST, records.CHECKPOINT):
        assert records.read_json(run / name)["config" if name == records.BEST else "fingerprint"]["seed"] == 1
    assert "seed: 1" in (run / records.CONFIG).read_text()
    assert len(records.read_history(run / records.HISTORY)) == 151
    assert "seed=2" not in (run / "main.log").read_text() and not (run / records.LOCK).exists()


@pytest.mark.slow
@pytest.mark.robustness
def test_a_lock_left_by_a_killed_run_does_not_block_its_resume(tmp_path):
    run = tmp_path / "run"
    over = [*SMALL, "ea.n_gen=60", "sim.n_sim=400"]
    proc = start_main(*over, f"hydra.run.dir={run}")
    wait_for_generation(run, proc, 2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    assert (run / records.LOCK).exists()  # left behind, naming a dead process
    res = main(*over, "resume=true", f"hydra.run.dir={run}")
    assert res.returncode == 0, res.stderr
    assert f"took over the lock left by a process that no longer runs (pid {proc.pid} " in res.stdout
    assert records.read_json(run / records.RESULT)["status"] == "complete"


@pytest.mark.slow
@pytest.mark.robustness
def test_a_second_sweep_over_a_busy_sweep_folder_is_refused(tmp_path):
    sweep_dir = tmp_path / "sweep"
    first = start_main("-m", *LONG, "seed=0", f"hydra.sweep.dir={sweep_dir}")
    try:
        wait_for_generation(sweep_dir / "worm-even-sensing" / "seed0", first)
        res = main("-m", *SMALL, "seed=0,1", f"hydra.sweep.dir={sweep_dir}")
        assert res.returncode == 2 and f"{sweep_dir} is being written by another process (pid {first.pid} " in res.stderr
        _, err = first.communicate(timeout=300)
    finally:
        first.kill()
    assert first.returncode == 0, err
    assert len(list(sweep_dir.rglob(records.RESULT))) == 1 and not (sweep_dir / sweep.FAILED_JOBS).exists()
    assert not (sweep_dir / "worm-even-sensing" / "seed1").exists()  # the refused sweep started no job


# ---------------------------------------------------------------------------- ordinary files
@pytest.mark.slow
@pytest.mark.robustness
def test_records_honour_the_umask(tmp_path):
    run = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "vsr_mj.main", *SMALL, f"hydra.run.dir={run}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        preexec_fn=lambda: os.umask(0o027),
    )
    assert proc.returncode == 0, proc.stderr
    modes = {p.name: p.stat().st_mode & 0o777 for p in run.iterdir() if p.is_file()}
    assert modes[records.RESULT] == modes[records.CHECKPOINT] == modes[records.TRAJECTORIES] == 0o640
    assert set(modes.values()) == {0o640}, modes  # main.log, written by logging, alike
