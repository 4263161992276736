"""Shared fixtures: built robots (cached per session) and config composition."""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

import pytest

import vsr_mj  # noqa: F401  (chooses the GL backend before any test module imports mujoco)


@pytest.hookimpl(trylast=True)  # after -m and -k have deselected theirs
def pytest_collection_modifyitems(config, items):
    """The long tests first: those marked `slurm` (they wait on the cluster), then those marked
    `slow`, then the rest, each group in its own order.

    With workers (`-n`, `--dist worksteal` in pyproject.toml), xdist hands worker k the k-th of
    `workercount` contiguous chunks of this order and later moves tests from the end of the
    longest queue to a worker that ran out. So the order is built chunk by chunk: the first chunk
    is the Slurm tests and quick ones (its worker waits on the cluster for a minute or two; where
    no cluster answers they skip, and it is dealt slow tests too), the others start with the slow
    tests dealt out in turn, and the quick tests fill every chunk up. Each worker starts on its
    long tests, and none is left running one alone at the end."""
    rank = lambda item: 0 if item.get_closest_marker("slurm") else 1 if item.get_closest_marker("slow") else 2
    items.sort(key=rank)
    n = int(getattr(config, "workerinput", {}).get("workercount", 1))
    if n < 2:
        return
    slurm, slow, quick = ([i for i in items if rank(i) == r] for r in (0, 1, 2))
    sizes, left = [], len(items)
    for k in range(n):  # xdist's split: pending // workers left, in turn
        sizes.append(left // (n - k))
        left -= sizes[-1]
    if slurm and slurm_problem() is None:  # the Slurm tests will wait on the cluster: their worker gets no slow test
        chunks = [slurm] + [slow[k :: n - 1] for k in range(n - 1)]
    else:
        chunks = [(slurm + slow)[k::n] for k in range(n)]
    taken = 0
    for chunk, size in zip(chunks, sizes):
        fill = max(0, size - len(chunk))
        chunk.extend(quick[taken : taken + fill])
        taken += fill
    chunks[-1].extend(quick[taken:])  # where the long tests overfill their chunks: the order is kept, the split is not
    items[:] = [i for chunk in chunks for i in chunk]


def pytest_configure(config):
    """With workers (`-n auto`), the controller compiles the kernels once before they start, in two
    processes at once (`vsr_mj.evaluation.warm`): otherwise on a fresh checkout every worker and every
    process a test starts compiles them again until the cache is written."""
    if getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        import subprocess

        parts = [
            subprocess.Popen([sys.executable, "-m", "vsr_mj.evaluation.warm", "--part", part], stdout=subprocess.DEVNULL)
            for part in ("compiled", "stepwise")
        ]
        for w, part in zip(parts, ("compiled", "stepwise")):
            if w.wait() != 0:  # the command itself is tested here, in every session with workers
                raise pytest.UsageError(f"python -m vsr_mj.evaluation.warm --part {part} failed (exit {w.returncode})")


def pytest_xdist_auto_num_workers(config):
    """`-n auto`: a worker per usable core, and one more where the Slurm tests run. The worker that
    runs them (first, `pytest_collection_modifyitems`) spends a minute or two waiting on the
    cluster, whose jobs wait rather than compute (tests/test_slurm.py): the others keep every core
    busy meanwhile."""
    from vsr_mj.system.cores import usable_cores

    return usable_cores() + (slurm_problem() is None)


@functools.cache
def slurm_problem() -> str | None:
    """Why no Slurm test can run here, or None (asked once a process: where Slurm is installed but down, sinfo takes 9 s to say so)."""
    import shutil
    import subprocess

    if shutil.which("sinfo") is None:
        return "no Slurm here (bash .ci/slurm start installs and starts one)"
    try:
        res = subprocess.run(["sinfo", "--noheader", "--format=%P %T"], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"sinfo does not answer ({e})"
    if res.returncode != 0 or "idle" not in res.stdout and "mix" not in res.stdout and "alloc" not in res.stdout:
        return f"no Slurm node up (sinfo: {(res.stdout + res.stderr).strip()[:200]!r}; bash .ci/slurm start)"
    try:
        import hydra_plugins.vsr_mj_launcher as plugin
    except ImportError as e:
        return f"vsr_mj's launchers are not installed ({e})"
    if not hasattr(plugin, "SlurmLauncher"):
        return "submitit is not installed (pip install -e '.[sweep]')"
    return None


ROOT = Path(__file__).resolve().parent.parent
BUILTINS = ("worm", "biped", "tripod")

# Never let a test write Mesa caches (vsr_mj chooses headless EGL by itself).
os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")


SIM_PRESETS = ("paper", "fast")


BOND_FORMS = ("beam", "kernel")  # the tendon bonds (the default) and the compiled beam


@functools.cache
def built(name: str, sim: str = "paper", layout: str = "beam"):
    """A Robot for a built-in morphology at the default physics, a `conf/sim` preset and a bond layout (cached)."""
    from omegaconf import OmegaConf

    from vsr_mj.body import morphology
    from vsr_mj.body.robot import Robot
    from vsr_mj.config import PhysicsConfig, SimConfig

    preset = OmegaConf.merge(OmegaConf.structured(SimConfig), OmegaConf.load(ROOT / "conf" / "sim" / f"{sim}.yaml"))
    return Robot(morphology.builtin(name), PhysicsConfig(bond_layout=layout), sim=preset)


@functools.cache
def gl_problem() -> str | None:
    """Why off-screen OpenGL does not work in this process (None when it does)."""
    from vsr_mj.system import gl

    if gl.BACKEND is None:
        return gl.failure_message()
    try:
        import mujoco

        r = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16)
        r.close()
    except Exception as e:  # the library loads but gives no context (no device, no driver)
        return f"MUJOCO_GL={gl.BACKEND}: no context ({e})"
    return None


@pytest.fixture
def needs_gl():
    """Skip, saying why, where no GL backend can render off-screen."""
    why = gl_problem()
    if why:
        pytest.skip(f"no off-screen OpenGL here: {why}")


@pytest.fixture(params=BUILTINS)
def robot(request):
    return built(request.param)


def cli(module, *args, cwd=None, env=None):
    """Run `python -m module args` in this process; return a CompletedProcess (returncode, stdout, stderr).

    For the commands' behaviour (exit status, messages, files) without a new interpreter's
    start-up; tests that need a process of their own (signals, concurrency, the GL backend, the
    umask) use `run_cli`.
    """
    import contextlib
    import importlib
    import io
    import logging
    import subprocess

    from hydra.core.global_hydra import GlobalHydra

    mod = importlib.import_module(module)
    out, err = io.StringIO(), io.StringIO()
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level
    loggers = {
        n: (lg.disabled, lg.level, lg.propagate) for n, lg in logging.root.manager.loggerDict.items() if isinstance(lg, logging.Logger)
    }
    argv, old_cwd, old_env = sys.argv, os.getcwd(), dict(os.environ)
    sys.argv = [module, *args]
    code = 0
    try:
        os.chdir(cwd or ROOT)
        os.environ.update(env or {})
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = mod.main() or 0
            except SystemExit as e:
                code = e.code if isinstance(e.code, int) else int(e.code is not None)
    finally:
        sys.argv = argv
        os.chdir(old_cwd)
        os.environ.clear()
        os.environ.update(old_env)
        for h in root.handlers:
            if h not in handlers:
                h.close()
        root.handlers[:] = handlers
        root.setLevel(level)
        for n, (disabled, lvl, propagate) in loggers.items():  # Hydra's logging configs may disable loggers
            lg = logging.getLogger(n)
            lg.disabled, lg.propagate = disabled, propagate
            lg.setLevel(lvl)
        GlobalHydra.instance().clear()
    return subprocess.CompletedProcess([module, *args], code, out.getvalue(), err.getvalue())


def run_cli(*args, cwd=None, timeout=300, env=None):
    """Run `python -m ...` in a subprocess; return the CompletedProcess."""
    import subprocess

    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd or ROOT, capture_output=True, text=True, timeout=timeout, env=e)


def compose_main(overrides=(), config_name="config", return_hydra_config=False):
    """Compose `conf/config.yaml` (or another primary config) with overrides, as the CLI would."""
    from vsr_mj.config import compose

    return compose(overrides, config_name, return_hydra_config)


def group_options(group: str) -> list[str]:
    """The option names of a config group in conf/."""
    return sorted(p.stem for p in (ROOT / "conf" / group).glob("*.yaml"))


def evolved_bodies() -> list[str]:
    """The `morph` options whose body is evolved (`encoding:`), not fixed."""
    import yaml

    return [m for m in group_options("morph") if yaml.safe_load((ROOT / "conf" / "morph" / f"{m}.yaml").read_text()).get("encoding")]


# ---------------------------------------------------------------------------- run folders, shared by the tests of records
SMALL = ["experiment=smoke"]
# For runs in processes of their own whose end-of-run plot no test looks at (tests/test_render.py
# tests it): matplotlib's import costs each such process about half a second of CPU.
NO_PLOT = "render.plot=false"


class Interrupt(BaseException):
    """What `interrupted_run` stops a run with (as a kill would: no handler catches it)."""


def interrupted_run(cfg, out, monkeypatch, after: int):
    """`vsr_mj.main.run` stopped once generation `after` is on disk, as by a kill."""
    from vsr_mj import main

    write = main._write_generation

    def stop_after(folder, ck):
        write(folder, ck)
        if ck.generation == after:
            raise Interrupt

    monkeypatch.setattr(main, "_write_generation", stop_after)
    with pytest.raises(Interrupt):
        main.run(cfg, out)
    monkeypatch.setattr(main, "_write_generation", write)


def start_main(*overrides, **kw):
    """`python -m vsr_mj.main overrides` as a process of its own (to be killed, or run beside another)."""
    import subprocess

    kw.setdefault("preexec_fn", _default_signals)
    return subprocess.Popen(
        [sys.executable, "-m", "vsr_mj.main", *overrides], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw
    )


def _default_signals() -> None:
    """In a child before exec: SIGINT and SIGTERM at their defaults, whatever the suite was started with
    (`nohup pytest &` ignores SIGINT, which children inherit): the tests that send them set them up."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def wait_for_generation(folder: Path, proc, gen: int = 1, timeout: float = 120) -> None:
    """Wait until `folder`'s checkpoint holds generation `gen` (AssertionError if `proc` ends first)."""
    import json
    import time

    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        try:
            if json.loads((folder / "checkpoint.json").read_text())["generation"] >= gen:
                return
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        time.sleep(0.02)
    raise AssertionError(f"no checkpoint of generation {gen} in {folder} (exit {proc.poll()})")


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under `folder`: relative path -> bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="session")
def finished_run(tmp_path_factory):
    """A finished smoke run (nonsensing controller), shared: tests copy it, never change it."""
    d = tmp_path_factory.mktemp("finished") / "run"
    res = cli("vsr_mj.main", *SMALL, "controller=nonsensing", f"hydra.run.dir={d}")
    assert res.returncode == 0, res.stderr
    return d


# An uneven biped run whose best replays on every validation scenario: the render and replay tests share it.
UNEVEN_RUN = ["experiment=smoke", "morph=biped", "env=uneven", "controller=nonsensing", "sim=fast", "sim.n_sim=400", "ea.n_gen=3"]


@pytest.fixture(scope="session")
def uneven_run(tmp_path_factory):
    """A finished `UNEVEN_RUN`, shared: tests may add renders to it, never change its records."""
    d = tmp_path_factory.mktemp("uneven") / "run"
    res = cli("vsr_mj.main", *UNEVEN_RUN, f"hydra.run.dir={d}")
    assert res.returncode == 0, res.stderr
    return d


def at_rest(robot, nsim: int = 1):
    """A `Simulation` of `robot` with `nsim` simulations at its rest keyframe."""
    from vsr_mj.physics.simulation import Simulation

    sim = Simulation(robot, nsim, 1)
    sim.reset(nsim)
    return sim


def crafted(finished_run: Path, folder: Path, **best_changes) -> Path:
    """A copy of `finished_run`'s best, result and config in `folder`/crafted, best.json changed at dotted keys."""
    from vsr_mj.system import records

    run = folder / "crafted"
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
