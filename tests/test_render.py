"""Headless rendering: videos, frame strips, backends, and sweeps."""

import shutil

import imageio.v3 as iio
import numpy as np
import pytest
from conftest import cli, run_cli
from PIL import Image

from vsr_mj import records, render

RUN = ["experiment=smoke", "morph=biped", "env=uneven", "controller=nonsensing", "sim=fast", "sim.n_sim=400", "ea.n_gen=3"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    res = cli("vsr_mj.main", *RUN, f"hydra.run.dir={d}")
    assert res.returncode == 0, res.stderr
    return d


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
    rep = render.replay(run_dir)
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
    # The image changes where the robot is far more than elsewhere (the floor only scrolls).
    assert change[robot].mean() > 20 and change[robot].mean() > 2 * change[~robot].mean()


def test_strip_is_a_png_of_the_asked_size_and_the_run_wrote_its_plot(run_dir, tmp_path, needs_gl):
    rep = render.replay(run_dir)
    strip = render.write_strip(rep, tmp_path / "strip.png", frames=4, width=100, height=80)
    assert Image.open(strip).size == (400, 80) and Image.open(strip).format == "PNG"
    assert (run_dir / "trajectory.png").exists()  # written at the end of the run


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
