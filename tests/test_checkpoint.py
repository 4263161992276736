"""checkpoint.json: the record's fields, SIGKILL and resume, and corrupt or foreign checkpoints refused."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SMALL, cli, compose_main, snapshot, start_main, wait_for_generation

from vsr_mj.config import ConfigError
from vsr_mj.evaluation.build import build
from vsr_mj.runs import checkpoint
from vsr_mj.search.evolution import AFPO
from vsr_mj.system import records


def main(*overrides, cwd=None):
    return cli("vsr_mj.main", *overrides, cwd=cwd)


def history_without_wall(run_dir: Path):
    rows = records.read_history(run_dir / records.HISTORY)
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def without_wall(d):
    """A record without its wall-clock fields (README: what a resume may change)."""
    if isinstance(d, dict):
        return {k: without_wall(v) for k, v in d.items() if k not in ("wall_s", "summary")}
    if isinstance(d, list):
        return [without_wall(v) for v in d]
    return d


def _no_result(d: Path):
    names = {p.name for p in d.iterdir()} if d.exists() else set()
    return not names & {records.RESULT, records.BEST, records.HISTORY}


# ---------------------------------------------------------------------------- the record
def test_the_record_is_written_in_its_declared_order_and_restores_what_was_saved(tmp_path):
    cfg = compose_main([*SMALL, "controller=nonsensing"])
    parts = build(cfg, cfg.ea.n_pop + 1)
    ctrl = parts.controller
    g = parts.gravity[parts.evolution]

    def evaluate(theta):
        ev = parts.evaluator.evaluate(theta, g)
        return ev.fitness_mm, ev.diverged

    ea = AFPO(ctrl.n_params, cfg.ea.n_pop, cfg.ea.p_mut, cfg.ea.sigma_mut, ctrl.bounds(), ctrl.random, evaluate)
    rng = np.random.default_rng(4)
    pop, stats = ea.initialise(rng)
    history = [dict(vars(stats), wall_s=0.5)]
    fp = records.fingerprint(cfg)
    path = tmp_path / records.CHECKPOINT
    checkpoint.Checkpoint.now(fp, 0, rng, pop, history, ea).write(path)
    written = [f for f in checkpoint.FIELDS if f not in checkpoint.OPTIONAL]  # AFPO has no `optimiser` state
    assert list(json.loads(path.read_text())) == written  # key order: the dataclass's
    assert checkpoint.FIELDS == tuple(f.name for f in dataclasses.fields(checkpoint.Checkpoint))
    ck = checkpoint.read(path, fp)
    assert (ck.version, ck.generation, ck.evaluations) == (checkpoint.CHECKPOINT_VERSION, 0, ea.evaluations)
    rng2, pop2, history2 = ck.restore(path, cfg, ctrl)
    np.testing.assert_array_equal(pop2.theta, pop.theta)
    np.testing.assert_array_equal(pop2.fitness, pop.fitness)
    np.testing.assert_array_equal(pop2.age, pop.age)
    assert rng2.random() == rng.random() and history2 == history


def test_a_checkpoint_lacking_a_field_or_of_another_version_is_refused(tmp_path):
    path = tmp_path / records.CHECKPOINT
    full = {name: None for name in checkpoint.FIELDS} | {"version": checkpoint.CHECKPOINT_VERSION, "fingerprint": {"seed": 0}}
    records.write_json(path, {k: v for k, v in full.items() if k not in ("rng", "age")})
    with pytest.raises(ConfigError, match=r"lacks \['age', 'rng'\]; delete it to start over"):
        checkpoint.read(path, {"seed": 0})
    records.write_json(path, full | {"version": 7})
    with pytest.raises(ConfigError, match=f"checkpoint version 7, this vsr_mj writes {checkpoint.CHECKPOINT_VERSION}"):
        checkpoint.read(path, {"seed": 0})
    records.write_json(path, full | {"fingerprint": {"seed": 0, "ea": {"n_pop": 4}}})
    with pytest.raises(
        ConfigError, match=r"differs in: ea.n_pop \(4 in the checkpoint, 5 now\); seed \(0 in the checkpoint, '<absent>' now\)"
    ):
        checkpoint.read(path, {"ea": {"n_pop": 5}})


# ---------------------------------------------------------------------------- kill and resume
@pytest.mark.slow
@pytest.mark.robustness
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
    assert records.read_json(killed / records.BEST)["theta"] == records.read_json(whole / records.BEST)["theta"]
    w, k = (records.read_json(d / records.RESULT) for d in (whole, killed))
    assert (w["fitness_mm"], w["evaluations"], w["simulations"]) == (k["fitness_mm"], k["evaluations"], k["simulations"])


@pytest.mark.slow
@pytest.mark.robustness
def test_a_resumed_run_is_byte_identical_but_for_wall_clock_fields(tmp_path):
    over = [*SMALL, "ea.n_pop=6", "ea.n_gen=30", "sim.n_sim=600", "env=uneven", "seed=3"]
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert main(*over, f"hydra.run.dir={whole}").returncode == 0
    proc = start_main(*over, f"hydra.run.dir={killed}")
    wait_for_generation(killed, proc, 5)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    assert not (killed / records.RESULT).exists()
    res = main(*over, "resume=true", f"hydra.run.dir={killed}")
    assert res.returncode == 0, res.stderr
    for name in (records.CONFIG, records.BEST, records.VALIDATION, records.TRAJECTORIES):
        assert (whole / name).read_bytes() == (killed / name).read_bytes(), name
    for name in (records.CHECKPOINT, records.RESULT):
        assert without_wall(records.read_json(whole / name)) == without_wall(records.read_json(killed / name)), name
    strip = lambda d: [line.rsplit(",", 1)[0] for line in (d / records.HISTORY).read_text().splitlines()]  # noqa: E731
    assert strip(whole) == strip(killed) and records.HISTORY_COLUMNS[-1] == "wall_s"


# ---------------------------------------------------------------------------- bad checkpoints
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


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """An unfinished run folder: a finished smoke run without its result (as if killed)."""
    d = tmp_path_factory.mktemp("interrupted") / "run"
    assert main(*SMALL, "ea.n_gen=3", f"hydra.run.dir={d}").returncode == 0
    for name in (records.RESULT, records.BEST, records.TRAJECTORIES):
        (d / name).unlink()
    return d


def _set(ck, path, value):
    node = ck
    *parents, leaf = path
    for p in parents:
        node = node[p]
    if value is DELETE:
        del node[leaf]
    else:
        node[leaf] = value


DELETE = object()
BAD_CHECKPOINTS = [
    (("theta", 0, 3), None, "field theta[0][3]: must be a finite number, got None"),
    (("theta", 0), [0.01] * 7, "field theta: must be 4 lists (ea.n_pop) of 58 numbers"),
    (("theta",), [[0.0] * 58] * 3, "field theta: must be 4 lists"),
    (("fitness", 1), "fast", "field fitness[1]: must be a distance of at most 1e+06 mm or null, got 'fast'"),
    (("fitness",), [1.0], "field fitness: must be a list of 4 numbers"),
    (("age", 2), -1, "field age: must be a list of 4 integers in [0, generation = 3]"),
    (("rng", "state"), "seven", "field rng: not a random generator state"),
    (("rng", "bit_generator"), "MT19937", "field rng: not a random generator state"),
    (("generation",), 99, "field generation: must be an integer in [0, ea.n_gen = 3], got 99"),
    (("history", 2, "generation"), 7, "field history[2].generation: must be 2, got 7"),
    (("history", 1, "wall_s"), "soon", "field history[1].wall_s: must be a finite number"),
    (("history",), [], "field history: must hold one row per generation 0..3"),
    (("evaluations",), 30, "field history: its last row counts 19 evaluations, the checkpoint 30"),
    (("simulations",), -5, "field simulations: must be an integer >= 0, got -5"),
    (("history", 0, "front_size"), DELETE, "field history[0]: must have exactly the keys"),
]


@pytest.mark.robustness
@pytest.mark.parametrize("path, value, message", BAD_CHECKPOINTS, ids=["/".join(map(str, b[0])) for b in BAD_CHECKPOINTS])
def test_a_checkpoint_of_the_wrong_shape_is_refused_naming_the_field(interrupted, tmp_path, path, value, message):
    from vsr_mj.main import run

    folder = tmp_path / "run"
    folder.mkdir()
    for p in interrupted.iterdir():
        if p.is_file():
            (folder / p.name).write_bytes(p.read_bytes())
    ck = records.read_json(folder / records.CHECKPOINT)
    _set(ck, path, value)
    records.write_json(folder / records.CHECKPOINT, ck)
    before = snapshot(folder)
    with pytest.raises(ConfigError) as e:
        run(compose_main([*SMALL, "ea.n_gen=3", "resume=true"]), folder)
    assert f"corrupt checkpoint: {folder / records.CHECKPOINT}: {message}" in str(e.value)
    assert snapshot(folder) == before  # nothing written, nothing lost


@pytest.mark.robustness
def test_a_checkpoint_with_nan_or_of_another_shape_exits_2(tmp_path):
    cases = (
        ('{"version": 1, "theta": [NaN]}', "NaN is not JSON"),
        ("[1, 2]", "it is not a JSON object"),
        ('{"version": 1, "theta": [1e999]}', "the number 1e999 is not finite"),
        ('{"version": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested more than 32 levels deep"),  # no RecursionError
    )
    for text, message in cases:
        folder = tmp_path / str(len(text))
        folder.mkdir()
        (folder / records.CHECKPOINT).write_text(text)
        res = main(*SMALL, "resume=true", f"hydra.run.dir={folder}")
        assert res.returncode == 2 and message in res.stderr and "checkpoint.json" in res.stderr
        assert {p.name for p in folder.iterdir()} == {records.CHECKPOINT}


def test_a_checkpoint_of_another_optimiser_names_both_optimisers(tmp_path):
    run = tmp_path / "run"
    assert cli("vsr_mj.main", *SMALL, "ea=cmaes", f"hydra.run.dir={run}").returncode == 0
    (run / "result.json").unlink()
    res = cli("vsr_mj.main", *SMALL, "resume=true", f"hydra.run.dir={run}")
    assert res.returncode == 2 and "ea.name ('cmaes' in the checkpoint, 'afpo' now)" in res.stderr and "<absent>" not in res.stderr


CMAES = [*SMALL, "ea=cmaes", "ea.n_gen=3"]


@pytest.fixture(scope="module")
def cmaes_runs(tmp_path_factory):
    """Two CMA-ES runs (seeds 0 and 1) stopped after their last checkpoint, as if killed before the end."""
    runs = {}
    for seed in (0, 1):
        runs[seed] = tmp_path_factory.mktemp("cmaes") / f"seed{seed}"
        assert cli("vsr_mj.main", *CMAES, f"seed={seed}", f"hydra.run.dir={runs[seed]}").returncode == 0
        (runs[seed] / records.RESULT).unlink()
    return runs


@pytest.mark.robustness
@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda ck, other: ck["optimiser"].__setitem__("y0", [1e300] * len(ck["optimiser"]["y0"])), "y0 lies outside the search space"),
        (lambda ck, other: ck.__setitem__("optimiser", other["optimiser"]), "not the one of seed=0 (the state of another run)"),
        (lambda ck, other: ck["fitness"].__setitem__(0, 1e308), "fitness[0]: must be a distance of at most 1e+06 mm"),
    ],
    ids=["y0", "another_seed", "fitness"],
)
def test_a_tampered_cmaes_checkpoint_is_refused_in_one_line(cmaes_runs, tmp_path, edit, message):
    import shutil

    runs = {seed: shutil.copytree(folder, tmp_path / f"seed{seed}") for seed, folder in cmaes_runs.items()}
    ck = records.read_json(runs[0] / records.CHECKPOINT)
    edit(ck, records.read_json(runs[1] / records.CHECKPOINT))
    records.write_json(runs[0] / records.CHECKPOINT, ck)
    res = cli("vsr_mj.main", *CMAES, "seed=0", "resume=true", f"hydra.run.dir={runs[0]}")
    assert res.returncode == 2 and message in res.stderr, res.stderr[-800:]
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_an_untouched_cmaes_checkpoint_of_either_seed_resumes(cmaes_runs, tmp_path):
    import shutil

    run = shutil.copytree(cmaes_runs[1], tmp_path / "seed1")
    assert cli("vsr_mj.main", *CMAES, "seed=1", "resume=true", f"hydra.run.dir={run}").returncode == 0


def test_a_long_runs_checkpoint_is_read_past_the_records_limit_and_a_short_runs_is_not(tmp_path, monkeypatch):
    monkeypatch.setattr(records, "MAX_TEXT_BYTES", 1 << 20)  # 64 MiB in use: a 1 MiB one here
    short, long_run = {"ea": {"n_gen": 10, "n_pop": 4}}, {"ea": {"n_gen": 100_000, "n_pop": 30}}
    assert checkpoint.size_limit(short) == 1 << 20 and checkpoint.size_limit(long_run) > 100 * (1 << 20)
    path = tmp_path / "checkpoint.json"
    path.write_text('{"version": 0' + " " * (2 << 20) + "}")  # 2 MiB: what a long run's checkpoint grows to
    with pytest.raises(ConfigError, match="more than a record may hold"):
        checkpoint.read(path, short)
    with pytest.raises(ConfigError, match="lacks"):  # read, then judged on its fields
        checkpoint.read(path, long_run)
