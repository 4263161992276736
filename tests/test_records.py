"""Run records: one writer per folder (the lock), ordinary file modes, and the config's fingerprint."""

import io
import os
import signal
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from conftest import NO_PLOT, ROOT, SMALL, cli, compose_main, snapshot, start_main, wait_for_generation
from omegaconf import OmegaConf

from vsr_mj.runs import sweep
from vsr_mj.system import records

LONG = ["experiment=smoke", "ea.n_gen=150", "sim.n_sim=400", NO_PLOT]  # some seconds: time to collide with it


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


def test_a_run_recorded_before_the_update_order_resumes_with_the_order_it_had(tmp_path):
    """A checkpoint without `physics.command_acts` (recorded before it existed) is the `same_step` order's."""
    run = tmp_path / "run"
    assert main(*SMALL, "ea.n_gen=3", f"hydra.run.dir={run}").returncode == 0
    (run / records.RESULT).unlink()  # as if killed before the end
    ck = records.read_json(run / records.CHECKPOINT)
    del ck["fingerprint"]["physics"]["command_acts"]  # what a checkpoint of before 2026-12-17 holds
    records.write_json(run / records.CHECKPOINT, ck)
    res = main(*SMALL, "ea.n_gen=3", "resume=true", f"hydra.run.dir={run}")
    assert res.returncode == 2 and "physics.command_acts" in res.stderr  # the new order is another physics
    res = main(*SMALL, "ea.n_gen=3", "resume=true", "physics.command_acts=same_step", f"hydra.run.dir={run}")
    assert res.returncode == 0, res.stderr
    assert "command_acts" not in records.fingerprint(compose_main([*SMALL, "physics.command_acts=same_step"]))["physics"]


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


# ---------------------------------------------------------------------------- reading foreign records
def _npz_declaring(shape) -> bytes:
    """An .npz whose one array declares `shape` of float64 but holds 1 kB: a decompression bomb's header."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z, z.open("com_flat.npy", "w") as f:
        np.lib.format.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False, "shape": shape})
        f.write(b"\0" * 1000)
    return buf.getvalue()


FOREIGN = [
    (
        "big.json",
        lambda p: p.write_text("[" + "0," * (records.MAX_TEXT_BYTES // 2) + "0]"),
        records.read_json,
        "more than a record may hold",
    ),
    ("deep.json", lambda p: p.write_text("[" * 200_000 + "]" * 200_000), records.read_json, "nested more than 32 levels deep"),
    ("inf.json", lambda p: p.write_text('{"fitness_mm": 1e999}'), records.read_json, "1e999 is not finite"),
    ("fifo.json", lambda p: os.mkfifo(p), records.read_json, "not a regular file"),
    ("zero.json", lambda p: p.symlink_to("/dev/zero"), records.read_json, "not a regular file"),
    ("bomb.npz", lambda p: p.write_bytes(_npz_declaring((200_000_000,))), records.read_npz, "declare more than"),
    ("obj.npz", lambda p: np.savez(p, a=np.array([{}], dtype=object)), records.read_npz, "holds objects"),
    ("fifo.csv", lambda p: os.mkfifo(p), records.read_history, "not a regular file"),
    ("dir.json", lambda p: p.mkdir(), records.read_json, "a folder where a record (a regular file) should be"),
    ("dir.csv", lambda p: p.mkdir(), records.read_history, "a folder where a record (a regular file) should be"),
    ("alias.yaml", lambda p: p.write_text("a: &x [1, 2]\nb: [*x, *x]\n"), records.read_yaml, "alias or anchor"),
    ("tag.yaml", lambda p: p.write_text("seed: !!python/object/apply:os.getcwd []\n"), records.read_yaml, "a YAML tag"),
    ("env.yaml", lambda p: p.write_text("env:\n  name: ${oc.env:HOME}\n"), records.read_yaml, "env.name is an interpolation"),
    ("typo.yaml", lambda p: p.write_text("morph: {name: worm\n"), records.read_yaml, "not valid YAML"),
    ("deep.yaml", lambda p: p.write_text("a: " + "[" * 50 + "]" * 50 + "\n"), records.read_yaml, "nested more than 32 levels deep"),
]


@pytest.mark.parametrize("name, make, reader, message", FOREIGN, ids=[f[0] for f in FOREIGN])
def test_a_foreign_record_is_refused_naming_the_file_within_bounded_time_and_memory(tmp_path, name, make, reader, message):
    import resource
    import signal

    path = tmp_path / name
    make(path)
    signal.alarm(20)  # a reader that blocks (a FIFO) fails the test instead of hanging it
    try:
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        with pytest.raises(records.RecordError) as e:
            reader(path)
        grew_mib = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    finally:
        signal.alarm(0)
    assert str(path) in str(e.value) and message in str(e.value)
    assert grew_mib < 600  # the 1.6 GB the bomb declares is never allocated


def test_the_readers_take_what_vsr_mj_writes(tmp_path):
    records.write_json(tmp_path / "r.json", {"a": [1.5, float("inf")], "b": {"c": 1}})
    assert records.read_json(tmp_path / "r.json") == {"a": [1.5, None], "b": {"c": 1}}
    records.write_npz(tmp_path / "t.npz", com=np.arange(6.0).reshape(2, 3))
    assert records.read_npz(tmp_path / "t.npz")["com"].tolist() == [[0, 1, 2], [3, 4, 5]]
    (tmp_path / "c.yaml").write_text("sim:\n  timestep_s: 1.4e-4\nmorph:\n  layers: [['####']]\n")
    assert records.read_yaml(tmp_path / "c.yaml") == {"sim": {"timestep_s": 1.4e-4}, "morph": {"layers": [["####"]]}}


# ---------------------------------------------------------------------------- links planted in a folder
@pytest.mark.robustness
@pytest.mark.parametrize("name", ["main.log", records.LOCK, ".hydra", records.CHECKPOINT, ".hydra/config.yaml"])
def test_a_link_planted_in_a_run_folder_is_refused_and_its_target_untouched(tmp_path, name):
    run, target = tmp_path / "run", tmp_path / "theirs"
    target.mkdir()
    (target / "file.txt").write_text("precious\n")
    (run / ".hydra").mkdir(parents=True, exist_ok=name != ".hydra")
    if name == ".hydra":
        (run / ".hydra").rmdir()
    (run / name).symlink_to(target if name == ".hydra" else target / "file.txt")
    before, inside = snapshot(target), {p.relative_to(run) for p in run.rglob("*")}
    res = main(*SMALL, f"hydra.run.dir={run}")
    assert res.returncode == 2, res.stderr
    assert f"holds {name} (a link to" in res.stderr or "its lock file .vsr_mj.lock is a link" in res.stderr, res.stderr
    assert "remove it" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert snapshot(target) == before and {p.relative_to(run) for p in run.rglob("*")} == inside


@pytest.mark.robustness
def test_a_link_planted_in_a_sweep_folder_is_refused_before_any_job(tmp_path):
    sweep_dir, theirs = tmp_path / "sweep", tmp_path / "theirs.yaml"
    sweep_dir.mkdir()
    theirs.write_text("precious\n")
    (sweep_dir / "multirun.yaml").symlink_to(theirs)
    res = main("-m", *SMALL, "seed=0,1", f"hydra.sweep.dir={sweep_dir}")
    assert res.returncode == 2 and "holds multirun.yaml (a link to" in res.stderr
    assert theirs.read_text() == "precious\n" and [p.name for p in sweep_dir.iterdir()] == ["multirun.yaml"]


# ---------------------------------------------------------------------------- a folder that is not a run
@pytest.mark.robustness
def test_a_folder_holding_a_users_files_is_refused_naming_them_and_nothing_is_replaced(tmp_path):
    run = tmp_path / "u"
    run.mkdir()
    mine = {"config.yaml": "mine\n", "history.csv": "data\n", "trajectory.png": "not a picture", "notes.txt": "kept\n"}
    for name, text in mine.items():
        (run / name).write_text(text)
    (run / ".hydra").mkdir()
    (run / ".hydra" / "overrides.yaml").write_text("just: a mapping\n")  # Hydra writes a list
    res = main(*SMALL, f"hydra.run.dir={run}")
    assert res.returncode == 2
    assert "config.yaml, history.csv, trajectory.png, .hydra/overrides.yaml, which vsr_mj did not write" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert {p.name for p in run.iterdir()} == {*mine, ".hydra"} and all((run / n).read_text() == t for n, t in mine.items())
    assert (run / ".hydra" / "overrides.yaml").read_text() == "just: a mapping\n"


def test_a_run_killed_before_its_first_checkpoint_starts_again_over_its_own_records(tmp_path):
    run = tmp_path / "run"
    assert main(*SMALL, f"hydra.run.dir={run}").returncode == 0
    first = records.read_json(run / records.BEST)["theta"]
    (run / records.RESULT).unlink()
    (run / records.CHECKPOINT).unlink()  # vsr_mj's config.yaml, history.csv, best.json, .hydra/ stay
    assert records.not_ours(run) == []
    res = main(*SMALL, f"hydra.run.dir={run}")
    assert res.returncode == 0, res.stderr
    assert records.read_json(run / records.BEST)["theta"] == first  # the same run again


@pytest.mark.robustness
@pytest.mark.parametrize(
    "overrides, message",
    [
        (["ea=cmaes", "ea.sigma0=null"], "ea.sigma0: ea=cmaes needs an initial step size"),
        (["morph.name=../../x"], "morph.name: '../../x' is not a valid name"),
        (["+sead=1"], "sead: unknown key"),
    ],
)
def test_a_refused_run_leaves_nothing_behind(tmp_path, overrides, message):
    cwd = tmp_path / "a" / "b"
    cwd.mkdir(parents=True)
    before = {p for p in tmp_path.rglob("*")}
    res = main(*SMALL, *overrides, cwd=cwd)  # the default folder, outputs/<morph.name>-...: inside cwd, or not
    assert res.returncode == 2 and message in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert {p for p in tmp_path.rglob("*")} == before  # no .hydra/, no empty folder, here or above


def test_a_large_yaml_record_reads_in_bounded_time_and_as_omegaconf_reads_it(tmp_path):
    import time

    from omegaconf import OmegaConf

    text = "seed: 3\nsim: {timestep_s: 1.4e-4, n_sim: 1_000}\nwhen: 2001-12-14\nflag: yes\njunk: [" + ",".join(["1e-3"] * 100_000) + "]\n"
    (tmp_path / "big.yaml").write_text(text)
    t0 = time.process_time()
    d = records.read_yaml(tmp_path / "big.yaml")
    took = time.process_time() - t0
    assert len(d["junk"]) == 100_000 and d["junk"][0] == 1e-3
    small = text.split("junk:")[0]
    assert {k: v for k, v in d.items() if k != "junk"} == OmegaConf.to_container(OmegaConf.create(small))  # the same values
    assert took < 5.0  # OmegaConf's node per entry took 12-16 s; libyaml into plain values, well under one
    (tmp_path / "dup.yaml").write_text("seed: 1\nseed: 2\n")
    with pytest.raises(records.RecordError, match="duplicate key seed"):
        records.read_yaml(tmp_path / "dup.yaml")


def test_a_record_the_disk_cannot_take_names_the_record(tmp_path, monkeypatch):
    import errno

    def full(self, data):
        raise OSError(errno.ENOSPC, "No space left on device")  # what a write to a full disk raises: no file name

    monkeypatch.setattr(type(tmp_path), "write_bytes", full)
    with pytest.raises(OSError) as e:
        records.write_json(tmp_path / "best.json", {"a": 1})
    assert e.value.errno == errno.ENOSPC and e.value.filename == str(tmp_path / "best.json")
    assert list(tmp_path.iterdir()) == []  # nothing half-written, no temporary folder left
