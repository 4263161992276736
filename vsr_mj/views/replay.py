"""Rebuilding a run's best individual from its record and re-simulating it, with the record's trust checks."""

from __future__ import annotations

import dataclasses
from collections.abc import Collection
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from vsr_mj.config import ConfigError, MainConfig, check_name
from vsr_mj.controllers import InvalidParameters
from vsr_mj.evaluation.build import Parts, build
from vsr_mj.system import records

REPLAY_MEMORY = 8 * 2**30  # bytes a replay may record (positions of every step)


@dataclasses.dataclass
class Replay:
    """The best individual of a run, re-simulated with full records.

    Attributes:
        run_dir: the run folder.
        scenario: the scenario replayed.
        parts: `build.build`'s parts of the run's experiment.
        fitness_mm: the replay's distance (mm).
        com: (n_sim + 1, 3) CoM positions (m).
        qpos: (n_sim + 1, nq) MuJoCo positions.
        sides: (n_sim, n) commanded sides (m).
        gravity: (n_sim, 3) gravity per control step (m/s^2).
        dt: control period (s).
    """

    run_dir: Path
    scenario: str
    parts: Parts
    fitness_mm: float
    com: np.ndarray
    qpos: np.ndarray
    sides: np.ndarray
    gravity: np.ndarray
    dt: float


def best_config(run_dir: Path):
    """(best.json's `records.Best`, its config as a `MainConfig`) of a run folder: the world its best
    lived in, with its body as fixed voxels (an evolved body too), values only (`records.Best.read`).

    Raises:
        records.RecordError: best.json is missing, corrupt or not a best-individual record.
    """
    path = Path(run_dir) / records.BEST
    best = records.Best.read(path)
    try:
        return best, OmegaConf.merge(OmegaConf.structured(MainConfig), best.config)
    except (KeyError, TypeError, ValueError, OmegaConfBaseException) as e:
        raise records.RecordError(f"{path}: not a best-individual record ({str(e).splitlines()[0]})") from None


def replay(run_dir: Path, scenario: str | None = None, allowed_controllers: Collection[str] = ()) -> Replay:
    """Re-simulate a run's best individual in `scenario` (default: its evolution scenario).

    The run folder may be someone else's: its config is checked like a command line's, and a
    controller class that is not built in is imported only if listed in `allowed_controllers`.

    Raises:
        records.RecordError: best.json is not a best-individual record (named with its field).
        ConfigError: its config, `scenario` or the replay's memory is impossible (named with the key).
    """
    run_dir = Path(run_dir)
    path = run_dir / records.BEST
    best, cfg = best_config(run_dir)
    try:
        theta = np.array([best.theta], dtype=np.float64)
        if theta.ndim != 2:
            raise ValueError("theta is not a list of numbers")
    except (TypeError, ValueError) as e:
        raise records.RecordError(f"{path}: not a best-individual record ({str(e).splitlines()[0]})") from None
    try:
        scenario = check_name(
            "--scenario" if scenario else f"{path.name}: evolution_scenario",
            scenario or best.evolution_scenario,
        )
        if scenario not in (cfg.env.evolution, *cfg.env.validation):
            cfg.env.validation = [*cfg.env.validation, scenario]
        parts = build(cfg, capacity=1, nthread=1, allowed_controllers=allowed_controllers)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None
    try:
        theta = parts.controller.check(theta)
    except InvalidParameters as e:
        raise records.RecordError(f"{path}: field theta: {e}") from None
    robot = parts.robot
    need = robot.sim.n_sim * (robot.model.nq + 10 * robot.n) * 8
    if need > REPLAY_MEMORY:
        raise ConfigError(
            f"{path}: sim.n_sim = {robot.sim.n_sim}: replaying it would record {need / 2**30:.0f} GiB (at most {REPLAY_MEMORY / 2**30:.0f})"
        )
    if scenario not in parts.gravity:
        raise ConfigError(f"--scenario: {scenario!r} is not a scenario of this run ({', '.join(parts.gravity)})")
    g = parts.gravity[scenario]
    ev = parts.evaluator_for(scenario).evaluate(theta, g, record_com=True, record_voxels=True)
    assert ev.com is not None and ev.voxels is not None  # both recorded, as asked
    dt = parts.robot.control_period_s
    return Replay(run_dir, scenario, parts, float(ev.fitness_mm[0]), ev.com[0], ev.voxels["qpos"][0], ev.voxels["sides"][0], g, dt)


def last_finite(rep: Replay) -> int:
    """The last control step whose state is finite (len(rep.sides) unless the replay diverged)."""
    ok = np.isfinite(rep.qpos).all(axis=1)
    return len(ok) - 1 if ok.all() else max(int(np.argmin(ok)) - 1, 0)
