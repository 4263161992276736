"""`python -m vsr_mj.render RUN_DIR|SWEEP_DIR`: videos, frame strips and trajectory plots, headless.

The best individual of a finished run is replayed from its record (`best.json` rebuilds the
robot, controller and scenario; the replay is deterministic, so its trajectory is the recorded
one bit for bit) and rendered off-screen (EGL by default, see vsr_mj/system/gl.py):

* `video.mp4` (H.264): a side camera that follows the centre of mass; a floor of 1 cm checks;
  voxels coloured by their commanded side (red expanded, blue contracted, grey at rest); for
  scenarios with tilted gravity, an arrow for the current gravity direction; and a text overlay
  with time, distance travelled and g_x;
* `strip.png`: a few frames side by side (the paper's Figure 3);
* `trajectory.png`: the CoM's x and z over time in two panels (the paper's Figure 4). It is the
  run's own record (every run draws it at its end, from the same trajectory): a render draws it
  only where the run folder has none (a run with `render.plot=false`, or the end of a run with
  `render.video=true`, which renders through here), never replacing it.

For another scenario than the evolution one (`--scenario sin`), the files are suffixed
`_<scenario>` (`trajectory_sin.png` is the render's own, redrawn with its video). Given a folder of runs (a sweep), every finished run under it is rendered, in
parallel processes, skipping those whose video exists (`--force` to redo them).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import io
import logging
import math
import multiprocessing
import sys
from collections.abc import Collection
from pathlib import Path

import mujoco
import numpy as np

from vsr_mj.config import MAX_PIXELS, ConfigError, check_name
from vsr_mj.runs.cli import AGAIN, EXIT_CONFIG, EXIT_FAILED, os_error
from vsr_mj.system import gl, records
from vsr_mj.system.cores import usable_cores
from vsr_mj.views.plots import write_trajectory_plot
from vsr_mj.views.replay import Replay, last_finite, replay

log = logging.getLogger("vsr_mj.render")

EXPANDED = np.array([0.86, 0.22, 0.18])  # rgb at s0 + delta_s
CONTRACTED = np.array([0.18, 0.38, 0.86])  # rgb at s0 - delta_s
REST = np.array([0.72, 0.72, 0.70])
CHECK_M = 0.01  # floor check size (models/arena.xml: 2x2 checks per tile, 50 tiles per metre)


def colour_voxels(model: mujoco.MjModel, geoms: np.ndarray, sides: np.ndarray, s0: float, delta: float) -> None:
    """Colour the voxels' geoms by their commanded sides: red expanded, blue contracted, grey at s0.

    Args:
        model: the robot's model, whose `geom_rgba` is changed.
        geoms: (n,) the voxels' geom ids.
        sides: (n,) commanded sides (m).
        s0: the rest side (m); delta: the side change (m) of full colour.
    """
    u = np.clip((sides - s0) / delta, -1.0, 1.0)[:, None]
    model.geom_rgba[geoms, :3] = np.where(u >= 0, REST + u * (EXPANDED - REST), REST - u * (CONTRACTED - REST))
    model.geom_rgba[geoms, 3] = 1.0


class FrameRenderer:
    """Off-screen frames of a robot, tracking camera and actuation colours: of a replay (`frame`, with the
    gravity arrow and the text overlay) or of a live state (`FrameRenderer.live`, then `draw`)."""

    def __init__(self, rep: Replay, width: int, height: int):
        backend = gl.require()
        robot = rep.parts.robot_for(rep.scenario)  # the case's terrain is in its model
        self._set_up(backend, robot, width, height, robot.s0, max(float(np.abs(rep.sides - robot.s0).max()), 1e-12))
        self.rep = rep
        self.last = last_finite(rep)
        self.tilted = bool(np.any(rep.gravity[:, 0] != 0))
        self.terrain = robot.terrain

    @classmethod
    def live(cls, robot, width: int, height: int, s0: float, delta: float) -> FrameRenderer:
        """A renderer of `robot`'s live states (the gym's): no replay, so `draw` only.

        Args:
            robot: a `vsr_mj.body.robot.Robot`; its model's colours are changed by `draw`.
            width, height: the frame size (px).
            s0: the rest side (m); delta: the side change (m) of full colour (`controller.delta_s_m`).
        """
        fr = cls.__new__(cls)
        fr._set_up(gl.require(), robot, width, height, s0, delta)
        fr.rep = None  # type: ignore[assignment]  # a live renderer has no replay: only frame() reads it, never called on one
        return fr

    def _set_up(self, backend: str, robot, width: int, height: int, s0: float, delta: float) -> None:
        self.model, self.data = robot.model, mujoco.MjData(robot.model)
        self.geoms = np.array([self.model.body_geomadr[b] for b in robot.body_ids])
        self.s0, self.delta = s0, delta
        vis = self.model.vis.global_
        vis.offwidth, vis.offheight = max(vis.offwidth, width), max(vis.offheight, height)
        try:
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as e:  # EGL or OSMesa present but no usable context
            raise gl.RenderBackendError(
                gl.failure_message(f"MUJOCO_GL={backend}: the library loads but creating a {width}x{height} context failed ({e})")
            ) from None
        self.width, self.height = width, height

    def close(self) -> None:
        self.renderer.close()

    def _scene(self, qpos: np.ndarray, sides: np.ndarray) -> None:
        self.data.qpos[:] = qpos
        mujoco.mj_forward(self.model, self.data)
        colour_voxels(self.model, self.geoms, sides, self.s0, self.delta)
        self.renderer.update_scene(self.data, camera="track")

    def draw(self, qpos: np.ndarray, sides: np.ndarray) -> np.ndarray:
        """The image of the robot at (nq,) `qpos` with (n,) commanded `sides` (m): (height, width, 3) uint8."""
        self._scene(qpos, sides)
        return self.renderer.render().copy()

    def frame(self, k: int, overlay: str = "full") -> np.ndarray:
        """The image after control step k of the replay (k = 0: the initial state), (height, width, 3) uint8."""
        rep = self.rep
        k = min(k, self.last)  # a diverged replay shows its last finite state from then on
        self._scene(rep.qpos[k], rep.sides[min(max(k - 1, 0), len(rep.sides) - 1)])
        g = rep.gravity[min(k, len(rep.gravity) - 1)]
        if self.tilted:
            self._arrow(rep.com[k] + np.array([0.0, 0.0, 0.045]), g)
        img = self.renderer.render().copy()
        if overlay:
            img = self._overlay(img, k, g, short=overlay == "short")
        return img

    def _arrow(self, origin: np.ndarray, g: np.ndarray) -> None:
        scene = self.renderer.scene
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        tip = origin + 0.03 * g / np.linalg.norm(g)
        mujoco.mjv_initGeom(
            geom,
            mujoco.mjtGeom.mjGEOM_ARROW,
            np.zeros(3),
            np.zeros(3),
            np.eye(3).ravel(),
            np.array([0.95, 0.6, 0.1, 1.0], dtype=np.float32),
        )
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.0015, origin, tip)
        scene.ngeom += 1

    def _overlay(self, img: np.ndarray, k: int, g: np.ndarray, short: bool = False) -> np.ndarray:
        from PIL import Image, ImageDraw  # lazy: only text overlays need PIL

        rep = self.rep
        t = k * rep.dt
        dx = (rep.com[k, 0] - rep.com[0, 0]) * 1e3
        lines = [f"t = {t:.2f} s   distance = {dx:+.1f} mm" + ("   DIVERGED" if k == self.last < len(rep.sides) else "")]
        if not short:
            lines.append(f"{rep.scenario}: g_x = {g[0]:+.2f} m/s^2   floor checks {CHECK_M * 100:.0f} cm")
            if self.terrain is not None:
                lines.append(f"terrain: {self.terrain.describe()}")
        im = Image.fromarray(img)
        draw = ImageDraw.Draw(im)
        y: float = 6
        for line in lines:
            box = draw.textbbox((8, y), line)
            draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(255, 255, 255))
            draw.text((8, y), line, fill=(0, 0, 0))
            y = box[3] + 6
        return np.asarray(im)


def frame_steps(rep: Replay, fps: float, duration: float | None) -> np.ndarray:
    """Control-step indices of the frames: one every 1/fps s over `duration` (default: all)."""
    total = len(rep.sides) * rep.dt
    duration = total if duration is None else min(duration, total)
    n = max(1, int(round(duration * fps)))
    return np.minimum(np.round(np.arange(n) / fps / rep.dt).astype(int), len(rep.sides))


def write_video(rep: Replay, path: Path, width: int = 640, height: int = 480, fps: float = 30.0, duration: float | None = None) -> Path:
    """Render the replay to an H.264 MP4 at `path` (atomically); return it."""
    import imageio.v2 as imageio  # lazy: only videos need imageio and its ffmpeg

    check_arguments(width=width, height=height, fps=fps, duration=duration)
    steps = frame_steps(rep, fps, duration)
    if len(steps) < 2:  # frame_steps rounds the shown time to frames: under 1.5 / fps it is one
        total_s = len(rep.sides) * rep.dt
        if duration is not None and duration < total_s:
            shown = f"--duration {duration:g} s"
        else:
            shown = f"{total_s * 1e3:.3g} ms of simulated time (sim.n_sim = {len(rep.sides)} steps of {rep.dt * 1e3:.3g} ms)"
        log.warning(
            "%s is a single frame: %s at %g frames/s (render.fps, --fps); a video needs %.3g ms or more at that rate, or a higher rate.",
            Path(path).name,
            shown,
            fps,
            1.5 / fps * 1e3,
        )
    fr = FrameRenderer(rep, width, height)
    try:
        with records.atomic_path(path) as tmp:
            with imageio.get_writer(
                tmp, format="FFMPEG", fps=fps, codec="libx264", macro_block_size=2, pixelformat="yuv420p", ffmpeg_log_level="error"
            ) as w:
                for k in steps:
                    w.append_data(fr.frame(int(k)))
    finally:
        fr.close()
    return Path(path)


def check_arguments(
    width: int = 640, height: int = 480, fps: float = 30.0, duration: float | None = None, jobs: int | None = None, out: Path | None = None
) -> None:
    """Raise ConfigError naming the render argument that is impossible, before anything is done."""
    for name, v in (("--width", width), ("--height", height)):
        if not isinstance(v, int) or not 2 <= v <= MAX_PIXELS or v % 2:
            raise ConfigError(f"{name}: must be an even number of pixels in [2, {MAX_PIXELS}] (H.264), got {v!r}")
    if not (math.isfinite(fps) and 0 < fps <= 1000):
        raise ConfigError(f"--fps: must be in (0, 1000] frames per second, got {fps!r}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"--duration: must be > 0 seconds, got {duration!r}")
    if jobs is not None and jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1, got {jobs}")
    if out is not None:
        out = Path(out)
        if out.suffix.lower() != ".mp4":
            raise ConfigError(f"--out: {out} must end in .mp4")
        if out.is_dir():
            raise ConfigError(f"--out: {out} is a folder")


def strip_frames(rep: Replay, frames: int = 5, width: int = 320, height: int = 240) -> np.ndarray:
    """`frames` frames evenly spaced over the replay, side by side: a (height, frames*width, 3) uint8 image."""
    fr = FrameRenderer(rep, width, height)
    try:
        ks = np.linspace(0, len(rep.sides), frames).round().astype(int)
        return np.concatenate([fr.frame(int(k), overlay="short") for k in ks], axis=1)
    finally:
        fr.close()


def write_strip(rep: Replay, path: Path, frames: int = 5, width: int = 320, height: int = 240) -> Path:
    """`strip_frames` as a (height, frames*width) PNG."""
    from PIL import Image  # lazy: only strips and overlays need PIL

    strip = strip_frames(rep, frames, width, height)
    buf = io.BytesIO()
    Image.fromarray(strip).save(buf, format="PNG")
    return records.write_bytes(Path(path), buf.getvalue())


def outputs(run_dir: Path, scenario: str | None, evolution: str | None) -> dict[str, Path]:
    """The files a render writes into `run_dir`; names are checked, and every path stays inside."""
    suffix = "" if scenario is None or scenario == evolution else f"_{check_name('scenario', scenario)}"
    run_dir = Path(run_dir)
    paths = {k: run_dir / f"{k}{suffix}.{ext}" for k, ext in (("video", "mp4"), ("strip", "png"), ("trajectory", "png"))}
    inside = run_dir.resolve()
    for p in paths.values():
        if p.resolve().parent != inside:  # e.g. a `video.mp4` that is a link to a folder elsewhere
            raise records.RecordError(f"{p}: resolves outside the run folder {run_dir}; refusing to write there")
    return paths


def render_run(
    run_dir: Path,
    scenario: str | None = None,
    width: int = 640,
    height: int = 480,
    fps: float = 30.0,
    duration: float | None = None,
    out: Path | None = None,
    video: bool = True,
    strip: bool = True,
    allowed_controllers: Collection[str] = (),
) -> dict[str, Path]:
    """Replay a run's best and write its video, strip and, where the run has none (or for another
    scenario), trajectory plot; return the paths written."""
    check_arguments(width=width, height=height, fps=fps, duration=duration, out=out)
    rep = replay(run_dir, scenario, allowed_controllers)
    paths = outputs(run_dir, rep.scenario, rep.parts.evolution)
    if out is not None:
        paths["video"] = Path(out)
    done = {}
    own = rep.scenario == rep.parts.evolution  # trajectory.png: the run's own record, drawn only where it is missing
    if not own or not (paths["trajectory"].exists() or paths["trajectory"].is_symlink()):
        # the title the run itself gives it (vsr_mj.main), and the distance for another scenario's
        title = f"{rep.parts.robot.morph.name}, {rep.scenario}" + ("" if own else f": {rep.fitness_mm:.1f} mm")
        done["trajectory"] = write_trajectory_plot(rep.com, rep.dt, paths["trajectory"], title=title)
    if video:
        done["video"] = write_video(rep, paths["video"], width, height, fps, duration)
    if strip:
        # strip panels at half the video's size (rounded down to even pixels)
        done["strip"] = write_strip(rep, paths["strip"], width=(width // 4) * 2, height=(height // 4) * 2)
    return done


def _runs_under(folder: Path) -> list[Path]:
    return sorted(p.parent for p in Path(folder).rglob(records.RESULT))


def _render_one(args: tuple) -> tuple[str, str]:
    run_dir, kw = args
    try:
        render_run(Path(run_dir), **kw)
        return str(run_dir), "ok"
    except (gl.RenderBackendError, records.RecordError, ConfigError) as e:
        return str(run_dir), f"failed: {e}"
    except OSError as e:
        return str(run_dir), f"failed: {os_error(e, AGAIN)}"
    except Exception as e:  # one bad run folder must not stop the others
        return str(run_dir), f"failed: {type(e).__name__}: {e}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vsr_mj.render", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("path", type=Path, help="a run folder (with best.json) or a folder of runs")
    ap.add_argument("--scenario", help="scenario to replay (default: the evolution scenario)")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--duration", type=float, default=None, help="seconds of the evaluation to show (default: all)")
    ap.add_argument("--out", type=Path, default=None, help="video path (one run only)")
    ap.add_argument("--no-video", action="store_true", help="only the strip (and the plot where the run has none)")
    ap.add_argument("--jobs", type=int, default=None, help="parallel processes for a folder of runs")
    ap.add_argument("--force", action="store_true", help="re-render runs whose video exists")
    ap.add_argument(
        "--allow-controller",
        action="append",
        default=[],
        metavar="CLS",
        help="import this custom controller class (package.module.Class) if a run names it: this runs that "
        "module's code, so allow only code you trust (built-in controllers need nothing)",
    )
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    kw = dict(
        scenario=a.scenario,
        width=a.width,
        height=a.height,
        fps=a.fps,
        duration=a.duration,
        video=not a.no_video,
        allowed_controllers=tuple(a.allow_controller),
    )
    try:
        check_arguments(width=a.width, height=a.height, fps=a.fps, duration=a.duration, jobs=a.jobs, out=a.out)
        if a.scenario is not None:
            check_name("--scenario", a.scenario)
        if not a.path.is_dir():
            raise records.RecordError(f"{a.path}: no such folder")
        if (a.path / records.BEST).exists() or (a.path / records.RESULT).exists():  # a run (its best.json read or refused)
            if not (a.path / records.RESULT).exists():
                log.warning("%s: the run is not finished; rendering its current best", a.path)
            done = render_run(a.path, out=a.out, **kw)
            for name, p in done.items():
                print(f"{name}: {p}")
            return 0
        runs = _runs_under(a.path)
        if not runs:
            raise records.RecordError(f"{a.path}: no finished runs (folders with {records.RESULT}) under it")
        todo, failed = [], []
        for r in runs:
            try:
                best = records.Best.read(r / records.BEST)
                if not a.force and outputs(r, a.scenario, best.evolution_scenario)["video"].exists():
                    print(f"skip (rendered): {r}")
                    continue
            except (records.RecordError, ConfigError) as e:
                print(f"failed: {r}: {e}", flush=True)
                failed.append((str(r), str(e)))
                continue
            todo.append((str(r), kw))
        jobs = a.jobs or usable_cores()
        ctx = multiprocessing.get_context("spawn")  # a GL context does not survive fork
        with concurrent.futures.ProcessPoolExecutor(max_workers=max(1, min(jobs, len(todo))), mp_context=ctx) as pool:
            for run, status in pool.map(_render_one, todo):
                print(f"{status}: {run}" if status != "ok" else f"rendered: {run}", flush=True)
                if status != "ok":
                    failed.append((run, status.removeprefix("failed: ")))
        if failed:
            print(f"vsr_mj.render: could not render {len(failed)} of {len(runs)} runs:", file=sys.stderr)
            for run, why in failed:
                print(f"  {run}: {why}", file=sys.stderr)
            return EXIT_FAILED
        return 0
    except (gl.RenderBackendError, records.RecordError, ConfigError) as e:
        print(f"vsr_mj.render: error: {e}", file=sys.stderr)
        return EXIT_CONFIG
    except OSError as e:  # a full disk, a folder it may not write
        print(f"vsr_mj.render: error: {os_error(e, AGAIN)}", file=sys.stderr)
        return EXIT_CONFIG


if __name__ == "__main__":
    sys.exit(main())
