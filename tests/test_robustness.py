"""Run records under concurrent runs, failing sweep jobs, untrusted folders, divergence and bad values.

Each test drives the real entry points (mostly real processes) and asserts the error, the exit
status and what is on disk afterwards: nothing lost, nothing half-written, nothing outside.
"""

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, cli, compose_main, run_cli

from vsr_mj import records, render, sweep
from vsr_mj.config import ConfigError

SMALL = ["experiment=smoke"]
LONG = ["experiment=smoke", "ea.n_gen=150", "sim.n_sim=400"]  # some seconds: time to collide with it
DIVERGING = ["experiment=smoke", "controller=nonsensing", "sim.timestep_s=0.003"]  # every evaluation blows up


def main(*overrides, cwd=None, env=None):
    return cli("vsr_mj.main", *overrides, cwd=cwd, env=env)


def start(*overrides, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "vsr_mj.main", *overrides], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw
    )


def wait_for_generation(folder: Path, proc, gen: int = 1, timeout: float = 120) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        try:
            if json.loads((folder / records.CHECKPOINT).read_text())["generation"] >= gen:
                return
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        time.sleep(0.02)
    raise AssertionError(f"no checkpoint of generation {gen} in {folder} (exit {proc.poll()})")


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def without_wall(d):
    """A record without its wall-clock fields (README: what a resume may change)."""
    if isinstance(d, dict):
        return {k: without_wall(v) for k, v in d.items() if k not in ("wall_s", "summary")}
    if isinstance(d, list):
        return [without_wall(v) for v in d]
    return d


@pytest.mark.slow
# ---------------------------------------------------------------------------- 1. one writer per folder
def test_a_second_run_on_a_busy_folder_is_refused_and_the_first_finishes_untouched(tmp_path):
    run = tmp_path / "run"
    first = start(*LONG, "seed=1", f"hydra.run.dir={run}")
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
def test_a_lock_left_by_a_killed_run_does_not_block_its_resume(tmp_path):
    run = tmp_path / "run"
    over = [*SMALL, "ea.n_gen=60", "sim.n_sim=400"]
    proc = start(*over, f"hydra.run.dir={run}")
    wait_for_generation(run, proc, 2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    assert (run / records.LOCK).exists()  # left behind, naming a dead process
    res = main(*over, "resume=true", f"hydra.run.dir={run}")
    assert res.returncode == 0, res.stderr
    assert f"took over the lock left by a process that no longer runs (pid {proc.pid} " in res.stdout
    assert records.read_json(run / records.RESULT)["status"] == "complete"


@pytest.mark.slow
def test_a_second_sweep_over_a_busy_sweep_folder_is_refused(tmp_path):
    sweep_dir = tmp_path / "sweep"
    first = start("-m", *LONG, "seed=0", f"hydra.sweep.dir={sweep_dir}")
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


@pytest.mark.slow
# ---------------------------------------------------------------------------- 2. a sweep survives a bad job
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


def test_a_sweep_with_a_job_that_does_not_compose_is_refused_before_any_job_runs(tmp_path):
    sweep_dir = tmp_path / "sweep"
    res = main("-m", *SMALL, "morph=worm,snake", "seed=0,1", f"hydra.sweep.dir={sweep_dir}")
    assert res.returncode == 1
    assert "job 2 (experiment=smoke morph=snake seed=0) does not compose: In 'config': Could not find 'morph/snake'" in res.stderr
    assert "no job was run" in res.stderr and list(sweep_dir.rglob("*")) == []


def test_jobs_that_differ_only_in_numbers_are_composed_once_before_the_sweep(tmp_path, monkeypatch):
    import hydra

    calls = []
    real = hydra.compose
    monkeypatch.setattr(hydra, "compose", lambda *a, **kw: calls.append(kw["overrides"]) or real(*a, **kw))
    res = main("-m", *SMALL, "ea.n_gen=0", "seed=0,1,2", "controller=sensing,nonsensing", f"hydra.sweep.dir={tmp_path / 's'}")
    assert res.returncode == 0, res.stderr
    assert len(list((tmp_path / "s").rglob(records.RESULT))) == 6
    assert sorted(c[-1] for c in calls) == ["controller=nonsensing", "controller=sensing"]  # seeds: one each


# ---------------------------------------------------------------------------- 3. untrusted folders
@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("finished") / "run"
    res = main(*SMALL, "controller=nonsensing", f"hydra.run.dir={d}")
    assert res.returncode == 0, res.stderr
    return d


def crafted(finished_run, tmp_path, **best_changes):
    run = tmp_path / "crafted"
    run.mkdir(parents=True)
    for name in (records.BEST, records.RESULT, records.CONFIG):
        (run / name).write_bytes((finished_run / name).read_bytes())
    best = records.read_json(run / records.BEST)
    for path, value in best_changes.items():
        node = best
        *parents, leaf = path.split(".")
        for p in parents:
            node = node[p]
        node[leaf] = value
    records.write_json(run / records.BEST, best)
    return run


EVIL = """
from pathlib import Path
Path(__file__).with_name("IMPORTED").write_text("code from a run folder ran")
from vsr_mj.controllers.nonsensing import NonSensing as Evil
"""


@pytest.mark.slow
def test_a_record_naming_foreign_code_runs_none_unless_allowed(finished_run, tmp_path):
    run = crafted(finished_run, tmp_path, **{"config.controller.cls": "evil_ctrl.Evil", "cls": "evil_ctrl.Evil"})
    (tmp_path / "evil_ctrl.py").write_text(EVIL)  # importable from the cwd
    env = {"PYTHONPATH": str(tmp_path)}
    res = run_cli("vsr_mj.render", str(run), "--no-video", cwd=tmp_path, env=env)
    assert res.returncode == 2
    assert "'evil_ctrl.Evil', which is not a built-in controller" in res.stderr and "--allow-controller evil_ctrl.Evil" in res.stderr
    assert not (tmp_path / "IMPORTED").exists()
    assert {p.name for p in run.iterdir()} == {records.BEST, records.RESULT, records.CONFIG}
    from conftest import gl_problem

    if gl_problem():
        pytest.skip(f"no off-screen OpenGL for the allowed render: {gl_problem()}")
    res = run_cli("vsr_mj.render", str(run), "--no-video", "--allow-controller", "evil_ctrl.Evil", cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "IMPORTED").exists() and (run / "strip.png").exists()


def test_names_from_a_record_never_reach_a_path(finished_run, tmp_path):
    run = crafted(finished_run, tmp_path, evolution_scenario="/../../x")
    before = snapshot(tmp_path)
    res = cli("vsr_mj.render", str(run), "--no-video")
    assert res.returncode == 2 and "evolution_scenario: '/../../x' is not a valid name" in res.stderr
    res = cli("vsr_mj.render", str(finished_run), "--no-video", "--scenario", "../../x")
    assert res.returncode == 2 and "--scenario: '../../x' is not a valid name" in res.stderr
    assert snapshot(tmp_path) == before
    # An output name that is a link out of the run folder is refused, not written through.
    run2 = crafted(finished_run, tmp_path / "b")
    target = tmp_path / "outside.png"
    target.write_bytes(b"precious")
    (run2 / "trajectory.png").symlink_to(target)
    with pytest.raises(records.RecordError, match="resolves outside the run folder"):
        render.render_run(run2, video=False, strip=False)
    assert target.read_bytes() == b"precious"


@pytest.mark.parametrize(
    "change, message",
    [
        ({"theta": [0.01] * 5}, "field theta: NonSensing: expected parameters of shape (P, 8), got (1, 5)"),
        ({"theta": "abc"}, "field theta: 'abc' is not a list"),
        ({"evolution_scenario": None}, "field evolution_scenario: None is not a str"),
        ({"config.sim.n_sim": 10**12}, "sim.n_sim: must be <= 1e+08"),
        ({"config.physics.side_m": -0.01}, "physics.side_m: must be > 0"),
        ({"config": [1, 2]}, "field config: [1, 2] is not a dict"),
        ({"config.sim": "fast"}, "not a best-individual record"),
    ],
)
def test_a_crafted_best_record_is_a_clear_error(finished_run, tmp_path, change, message, capsys):
    run = crafted(finished_run, tmp_path, **change)
    before = snapshot(run)
    assert render.main([str(run), "--no-video"]) == 2
    err = capsys.readouterr().err
    assert str(run / records.BEST) in err and message in err
    assert snapshot(run) == before


def test_report_refuses_odd_names_from_records(finished_run, tmp_path):
    from vsr_mj import report

    run = crafted(finished_run, tmp_path / "sweep")
    cfg = (run / records.CONFIG).read_text().replace("name: even", "name: ../../even", 1)
    (run / records.CONFIG).write_text(cfg)
    sw = report.load(tmp_path / "sweep")
    assert not sw.runs and "env.name: '../../even' is not a valid name" in sw.problems[0][1]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "sweep" / "report").symlink_to(elsewhere)
    assert report.main([str(tmp_path / "sweep")]) == 2
    assert list(elsewhere.iterdir()) == []


@pytest.mark.parametrize(
    "change, message",
    [
        ({"status": "great"}, "field status: 'great' is not complete or diverged"),
        ({"fitness_mm": "far"}, "field fitness_mm: 'far' is not a float | None"),
        ({"validation": {"flat": 3.0}}, "field validation.flat: not a {distance_mm, rho} record"),
    ],
)
def test_a_crafted_result_record_is_listed_not_used(finished_run, tmp_path, change, message):
    from vsr_mj import report

    run = crafted(finished_run, tmp_path / "sweep")
    result = records.read_json(run / records.RESULT)
    result.update(change)
    records.write_json(run / records.RESULT, result)
    sw = report.load(tmp_path / "sweep")
    assert not sw.runs and message in sw.problems[0][1] and str(run / records.RESULT) in sw.problems[0][1]


# ---------------------------------------------------------------------------- 4. divergence
def test_a_run_in_which_everything_diverged_ends_honestly(tmp_path):
    run = tmp_path / "run"
    res = main(*DIVERGING, f"hydra.run.dir={run}")
    assert res.returncode == 3
    assert "every one of the 14 evaluations diverged: no result" in res.stderr
    result = records.read_json(run / records.RESULT)
    assert result["status"] == "diverged" and result["fitness_mm"] is None
    com = records.read_npz(run / records.TRAJECTORIES)["com_flat"]
    finite = np.isfinite(com).all(axis=1)
    k = int(np.argmin(finite))
    assert 0 < k < len(com) and finite[:k].all() and np.isnan(com[k:]).all()  # NaN after the divergence
    simulated = com[:k]  # what was simulated up to the divergence: no uninitialised memory (4.7e-310, zero rows)
    assert np.all((simulated == 0) | (np.abs(simulated) > 1e-200)) and np.all(simulated[:, 2] != 0)
    res = main(*DIVERGING, "resume=true", f"hydra.run.dir={run}")
    assert res.returncode == 3 and "diverged" in res.stderr


def test_diverged_individuals_have_nan_after_the_step_and_the_others_are_untouched():
    from vsr_mj.build import build

    b = build(compose_main(["controller=sensing", "sim.n_sim=300"]), 3)
    th = b.controller.random(np.random.default_rng(2), 3)
    clean = b.evaluator.evaluate(th, record_com=True, record_voxels=True)
    b.evaluator.batch.expand("tendon_stiffness")[1] = 1e13  # simulation 1's bond springs blow it up
    ev = b.evaluator.evaluate(th, record_com=True, record_voxels=True)
    assert ev.diverged.tolist() == [False, True, False]
    k = int(ev.messages[1].split()[1].rstrip(":"))
    assert np.isfinite(ev.com[1, : k + 1]).all() and np.isnan(ev.com[1, k + 1 :]).all()
    assert np.isnan(ev.voxels["qpos"][1, k + 1 :]).all() and np.isnan(ev.voxels["sides"][1, k + 1 :]).all()
    for i in (0, 2):
        np.testing.assert_array_equal(ev.com[i], clean.com[i])


def test_a_warning_that_repeats_is_logged_once_with_a_count(caplog):
    from vsr_mj.evaluator import WarningLog

    w = WarningLog()
    with caplog.at_level(logging.WARNING, logger="vsr_mj.evaluator"):
        for step in range(500):
            w(f"Nan, Inf or huge value in QACC at DOF {step % 7}. The simulation is unstable. Time = {step * 1.4e-4:.4f}.")
        w("Too many contacts")
        w.flush()
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 3
    assert lines[0].startswith("MuJoCo: Nan, Inf or huge value in QACC at DOF 0") and lines[1] == "MuJoCo: Too many contacts"
    assert lines[2].startswith("MuJoCo: 499 more warnings like 'Nan, Inf")


# ---------------------------------------------------------------------------- 5. every value checked
BAD_VALUES = [
    ("seed=-1", "seed: must be >= 0, got -1"),
    ("ea.sigma_mut=inf", "ea.sigma_mut: must be a finite number, got inf"),
    ("ea.p_mut=1.5", "ea.p_mut: must be <= 1, got 1.5"),
    ("ea.n_gen=-1", "ea.n_gen: must be >= 0, got -1"),
    ("controller.frequency_hz=inf", "controller.frequency_hz: must be a finite number, got inf"),
    ("controller.frequency_hz=nan", "controller.frequency_hz: must be a finite number, got nan"),
    ("controller.delta_s_m=-0.001", "controller.delta_s_m: must be > 0"),
    ("controller.params.init_range=nan", "controller.params.init_range: must be a finite number"),
    ("env.gravity_norm=inf", "env.gravity_norm: must be a finite number, got inf"),
    ("render.fps=-1", "render.fps: must be > 0, got -1.0"),
    ("render.width=0", "render.width: must be >= 2, got 0"),
    ("physics.youngs_modulus_pa=nan", "physics.youngs_modulus_pa: must be a finite number, got nan"),
    ("physics.poisson_ratio=0.5", "physics.poisson_ratio: must be < 0.5, got 0.5"),
    ("sim.timestep_s=inf", "sim.timestep_s: must be a finite number, got inf"),
    ("sim.nthread=0", "sim.nthread: must be >= 1, got 0"),
    ("morph.name=../x", "morph.name: '../x' is not a valid name"),
    ("scenarios.flat=[{type: constant, value: inf}]", "scenarios.flat[0].value: must be a finite number, got inf"),
]


@pytest.mark.parametrize("override, message", BAD_VALUES, ids=[b[0] for b in BAD_VALUES])
def test_every_bad_value_is_refused_before_anything_is_written(tmp_path, override, message):
    from vsr_mj.main import run

    cfg = compose_main([*SMALL, override])
    with pytest.raises(ConfigError) as e:
        run(cfg, tmp_path / "run")
    assert message in str(e.value)
    assert not (tmp_path / "run").exists()


def test_nonsensing_amplitude_and_the_cli_exit(tmp_path):
    res = main(*SMALL, "controller=nonsensing", "controller.params.amplitude_m=inf", f"hydra.run.dir={tmp_path / 'run'}")
    assert res.returncode == 2 and "controller.params.amplitude_m: must be a finite number, got inf" in res.stderr
    assert list((tmp_path / "run").iterdir()) == []  # not even main.log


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
    (("fitness", 1), "fast", "field fitness[1]: must be a finite number or null, got 'fast'"),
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


def test_a_checkpoint_with_nan_or_of_another_shape_exits_2(interrupted, tmp_path):
    for text, message in (('{"version": 1, "theta": [NaN]}', "NaN is not JSON"), ("[1, 2]", "it is not a JSON object")):
        folder = tmp_path / str(len(text))
        folder.mkdir()
        (folder / records.CHECKPOINT).write_text(text)
        res = main(*SMALL, "resume=true", f"hydra.run.dir={folder}")
        assert res.returncode == 2 and message in res.stderr and "checkpoint.json" in res.stderr
        assert {p.name for p in folder.iterdir()} == {records.CHECKPOINT}


# ---------------------------------------------------------------------------- 6. no empty artefacts
BAD_RENDER = [
    (["--width", "0"], "--width: must be an even number of pixels"),
    (["--width", "641"], "--width: must be an even number of pixels"),
    (["--height", "100000"], "--height: must be an even number of pixels in [2, 8192]"),
    (["--fps", "-1"], "--fps: must be in (0, 1000]"),
    (["--fps", "nan"], "--fps: must be in (0, 1000]"),
    (["--duration", "0"], "--duration: must be > 0 seconds"),
    (["--duration", "inf"], "--duration: must be > 0 seconds"),
    (["--jobs", "0"], "--jobs: must be >= 1"),
    (["--out", "clip.txt"], "--out: clip.txt must end in .mp4"),
    (["--scenario", "a/b"], "--scenario: 'a/b' is not a valid name"),
]


@pytest.mark.parametrize("args, message", BAD_RENDER, ids=[" ".join(b[0]) for b in BAD_RENDER])
def test_bad_render_arguments_are_refused_before_anything_is_written(finished_run, args, message, capsys):
    before = snapshot(finished_run)
    assert render.main([str(finished_run), *args]) == 2
    assert message in capsys.readouterr().err
    assert snapshot(finished_run) == before


def test_a_video_that_fails_midway_leaves_nothing(finished_run, monkeypatch, needs_gl):
    calls = []

    def frame(self, k, overlay="full"):
        calls.append(k)
        if len(calls) > 3:
            raise RuntimeError("the GPU went away")
        return np.zeros((self.height, self.width, 3), np.uint8)

    monkeypatch.setattr(render.FrameRenderer, "frame", frame)
    before = snapshot(finished_run)
    with pytest.raises(RuntimeError, match="GPU went away"):
        render.write_video(render.replay(finished_run), finished_run / "video.mp4", 64, 48, fps=1000)
    assert snapshot(finished_run) == before  # no video, no temporary file


@pytest.mark.slow
def test_a_sweep_render_renders_what_it_can_and_lists_the_rest(finished_run, tmp_path):
    good, bad = tmp_path / "sweep" / "good", tmp_path / "sweep" / "bad"
    for d in (good, bad):
        d.mkdir(parents=True)
        for name in (records.BEST, records.RESULT, records.CONFIG):
            (d / name).write_bytes((finished_run / name).read_bytes())
    (bad / records.BEST).write_text('{"theta": ')
    res = cli("vsr_mj.render", str(tmp_path / "sweep"), "--no-video", "--jobs", "1")
    assert res.returncode == 1
    assert "could not render 1 of 2 runs" in res.stderr and f"{bad}: {bad / records.BEST}: not valid JSON" in res.stderr
    assert (good / "strip.png").exists() or "no OpenGL backend" in res.stderr  # strips need GL
    assert (good / "trajectory.png").exists() and not (bad / "trajectory.png").exists()


@pytest.mark.parametrize(
    "override, message",
    [
        ("out=robot.txt", "out: 'robot.txt' must be the path of an .xml file"),
        ("physics.side_m=inf", "physics.side_m: must be a finite number, got inf"),
        ("sim.timestep_s=0", "sim.timestep_s: must be > 0, got 0.0"),
    ],
)
def test_bad_export_arguments_write_nothing(tmp_path, override, message):
    res = cli("vsr_mj.export", override, cwd=tmp_path)
    assert res.returncode == 2 and message in res.stderr
    assert list(tmp_path.rglob("*")) == []


@pytest.mark.slow
# ---------------------------------------------------------------------------- 7. ordinary files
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


@pytest.mark.slow
def test_a_resumed_run_is_byte_identical_but_for_wall_clock_fields(tmp_path):
    over = [*SMALL, "ea.n_pop=6", "ea.n_gen=30", "sim.n_sim=600", "env=uneven", "seed=3"]
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert main(*over, f"hydra.run.dir={whole}").returncode == 0
    proc = start(*over, f"hydra.run.dir={killed}")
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
