"""Headless rendering: videos, frame strips, backends, and sweeps."""

import shutil

import imageio.v3 as iio
import numpy as np
import pytest
from conftest import cli, crafted, run_cli, snapshot
from PIL import Image

from vsr_mj import render
from vsr_mj.system import records
from vsr_mj.views import replay


@pytest.fixture
def run_dir(uneven_run):
    return uneven_run


@pytest.mark.slow
def test_video_has_the_frames_and_size_asked_and_shows_a_moving_robot(run_dir, tmp_path, needs_gl):
    out = tmp_path / "clip.mp4"
    res = cli("vsr_mj.render", str(run_dir), "--width", "160", "--height", "120", "--fps", "50", "--duration", "0.2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    frames = np.stack(list(iio.imiter(out)))
    assert frames.shape == (10, 120, 160, 3)  # 0.2 s at 50 fps
    assert frames.reshape(10, -1).std(axis=1).min() > 10  # not blank
    assert list(tmp_path.glob(".*")) == []  # no temporary file left


def test_the_robot_moves_where_it_is_drawn(run_dir, needs_gl):
    rep = replay.replay(run_dir)
    fr = render.FrameRenderer(rep, 160, 120)
    try:
        seg = render.mujoco.Renderer(rep.parts.robot.model, 120, 160)
        seg.enable_segmentation_rendering()
        masks = []
        for k in (0, len(rep.sides)):
            fr.data.qpos[:] = rep.qpos[k]
            render.mujoco.mj_forward(fr.model, fr.data)
            seg.update_scene(fr.data, camera="track")
            ids = seg.render()[:, :, 0]
            geom_body = rep.parts.robot.model.geom_bodyid
            masks.append(np.isin(ids, [g for g in range(len(geom_body)) if geom_body[g] > 0]))
        first, last = fr.frame(0, overlay=""), fr.frame(len(rep.sides), overlay="")
    finally:
        fr.close()
    robot = masks[0] | masks[1]
    assert masks[0].sum() > 200 and masks[1].sum() > 200  # the robot is in view at both ends
    change = np.abs(first.astype(int) - last.astype(int)).sum(axis=-1)
    # The image changes where the robot is more than elsewhere (the floor only scrolls).
    assert change[robot].mean() > 20 and change[robot].mean() > 1.5 * change[~robot].mean()


def test_strip_is_a_png_of_the_asked_size_and_the_run_wrote_its_plot(run_dir, tmp_path, needs_gl):
    rep = replay.replay(run_dir)
    strip = render.write_strip(rep, tmp_path / "strip.png", frames=4, width=100, height=80)
    assert Image.open(strip).size == (400, 80) and Image.open(strip).format == "PNG"
    assert (run_dir / "trajectory.png").exists()  # written at the end of the run


def test_a_render_never_replaces_the_runs_own_plot(finished_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    own = (run / "trajectory.png").read_bytes()
    assert render.render_run(run, video=False, strip=False) == {}  # the run's plot stays as the run drew it
    assert (run / "trajectory.png").read_bytes() == own
    (run / "trajectory.png").unlink()  # a run without one (render.plot=false) gets it, titled as the run titles it
    done = render.render_run(run, video=False, strip=False)
    assert done == {"trajectory": run / "trajectory.png"} and (run / "trajectory.png").read_bytes() == own
    done = render.render_run(run, scenario="step", video=False, strip=False)  # another scenario's plot is the render's own
    assert done == {"trajectory": run / "trajectory_step.png"} and (run / "trajectory.png").exists()


@pytest.mark.slow
@pytest.mark.parametrize("backend, fragment", [("osmesa", "libosmesa6"), ("bogus", "is not a backend MuJoCo knows")])
def test_an_unavailable_backend_is_a_clear_error(run_dir, tmp_path, backend, fragment):
    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("*.png", "*.mp4"))
    res = run_cli("vsr_mj.render", str(copy), "--no-video", env={"MUJOCO_GL": backend})
    assert res.returncode == 2
    assert f"MUJOCO_GL={backend}" in res.stderr and fragment in res.stderr and "Unset MUJOCO_GL" in res.stderr
    assert not (copy / "strip.png").exists()


@pytest.mark.slow
def test_a_run_with_video_but_no_backend_still_completes(tmp_path):
    res = run_cli("vsr_mj.main", "experiment=smoke", "render.video=true", f"hydra.run.dir={tmp_path}", env={"MUJOCO_GL": "osmesa"})
    assert res.returncode == 0, res.stderr
    assert (tmp_path / records.RESULT).exists() and (tmp_path / "trajectory.png").exists()
    assert not (tmp_path / "video.mp4").exists()
    assert "rendering skipped" in res.stdout


@pytest.mark.slow
def test_a_sweep_renders_in_parallel_and_skips_what_is_done(tmp_path, needs_gl):
    sweep = tmp_path / "sweep"
    res = cli("vsr_mj.main", "-m", "experiment=smoke", "seed=0,1", f"hydra.sweep.dir={sweep}", "hydra/launcher=joblib")
    assert res.returncode == 0, res.stderr
    args = ("vsr_mj.render", str(sweep), "--width", "96", "--height", "64", "--fps", "200", "--jobs", "2")
    res = cli(*args)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("rendered:") == 2 and len(list(sweep.rglob("video.mp4"))) == 2
    res = cli(*args)
    assert res.returncode == 0 and res.stdout.count("skip (rendered)") == 2


# ---------------------------------------------------------------------------- run folders from someone else, bad arguments
@pytest.mark.robustness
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


@pytest.mark.robustness
@pytest.mark.parametrize(
    "change, message",
    [
        ({"theta": [0.01] * 5}, "field theta: NonSensing: expected parameters of shape (P, 8), got (1, 5)"),
        ({"theta": "abc"}, "field theta: 'abc' is not a list"),
        ({"evolution_scenario": None}, "field evolution_scenario: None is not a str"),
        ({"config.sim.n_sim": 10**12}, "sim.n_sim: must be <= 1e+07"),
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


@pytest.mark.robustness
def test_a_finished_run_without_its_best_record_is_one_line_not_an_empty_sweep(finished_run, tmp_path, capsys):
    run = crafted(finished_run, tmp_path)
    (run / records.BEST).unlink()
    assert render.main([str(run), "--no-video"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and f"{run / records.BEST}: no such file" in err, err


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


@pytest.mark.robustness
@pytest.mark.parametrize("args, message", BAD_RENDER, ids=[" ".join(b[0]) for b in BAD_RENDER])
def test_bad_render_arguments_are_refused_before_anything_is_written(finished_run, args, message, capsys):
    before = snapshot(finished_run)
    assert render.main([str(finished_run), *args]) == 2
    assert message in capsys.readouterr().err
    assert snapshot(finished_run) == before


@pytest.mark.robustness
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
        render.write_video(replay.replay(finished_run), finished_run / "video.mp4", 64, 48, fps=1000)
    assert snapshot(finished_run) == before  # no video, no temporary file


@pytest.mark.slow
@pytest.mark.robustness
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
