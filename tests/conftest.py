"""Shared fixtures: built robots (cached per session) and config composition."""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

import pytest

import vsr_mj  # noqa: F401  (chooses the GL backend before any test module imports mujoco)

ROOT = Path(__file__).resolve().parent.parent
BUILTINS = ("worm", "biped", "tripod")

# Never let a test write Mesa caches (vsr_mj chooses headless EGL by itself).
os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")


SIM_PRESETS = ("paper", "fast")


@functools.lru_cache(maxsize=None)
def built(name: str, sim: str = "paper"):
    """A Robot for a built-in morphology at the default physics and a `conf/sim` preset (cached)."""
    from omegaconf import OmegaConf

    from vsr_mj import morphology
    from vsr_mj.config import SimConfig
    from vsr_mj.robot import Robot

    preset = OmegaConf.merge(OmegaConf.structured(SimConfig), OmegaConf.load(ROOT / "conf" / "sim" / f"{sim}.yaml"))
    return Robot(morphology.builtin(name), sim=preset)


@pytest.fixture(params=BUILTINS)
def robot(request):
    return built(request.param)


def run_cli(*args, cwd=None, timeout=300, env=None):
    """Run `python -m ...` in a subprocess; return the CompletedProcess."""
    import subprocess

    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=cwd or ROOT, capture_output=True, text=True, timeout=timeout, env=e
    )


def compose_main(overrides=(), config_name="config"):
    """Compose `conf/config.yaml` (or another primary config) with overrides, as the CLI would."""
    from hydra import compose, initialize_config_dir

    from vsr_mj import config

    config.register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name=config_name, overrides=list(overrides))


def group_options(group: str) -> list[str]:
    """The option names of a config group in conf/."""
    return sorted(p.stem for p in (ROOT / "conf" / group).glob("*.yaml"))
