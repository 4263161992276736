"""Wiring: from a composed config to the robot, controller, evaluator and gravity schedules."""

from __future__ import annotations

import dataclasses
from collections.abc import Collection

import numpy as np

from vsr_mj import controllers, environment, morphology, stability
from vsr_mj.config import validate_main
from vsr_mj.evaluator import Evaluator
from vsr_mj.robot import Robot


@dataclasses.dataclass
class Built:
    """The parts of one experiment.

    Attributes:
        gravity: scenario name -> (n_sim, 3) schedule, for the evolution scenario and every
            validation scenario of the environment.
    """

    robot: Robot
    controller: controllers.Controller
    evaluator: Evaluator
    evolution: str
    validation: list[str]
    gravity: dict[str, np.ndarray]


def build(cfg, capacity: int, nthread: int | None = None, allowed_controllers: Collection[str] | None = None) -> Built:
    """Build everything a run needs from a `MainConfig`-shaped node; nothing is simulated.

    Every value is checked first (`config.validate_main`). `allowed_controllers`: None for a
    config of the user's own; for one read from a record, the custom controller classes the user
    allowed (`controllers.resolve`).

    Warns (`vsr_mj.stability`) if the timestep is above the robot's linear stability limit.

    Raises:
        ConfigError: naming the key of any impossible value.
    """
    validate_main(cfg)
    morph = morphology.from_config(cfg.morph)
    robot = Robot(morph, cfg.physics, cfg.sim, gravity=(0.0, 0.0, -float(cfg.env.gravity_norm)))
    stability.warn_if_unstable(robot)
    period = robot.control_period_s
    ctrl = controllers.load(cfg.controller, morph.n, period, allowed_controllers)
    env = cfg.env
    names = [env.evolution, *[v for v in env.validation if v != env.evolution]]
    n_sim = robot.sim.n_sim
    gravity = {name: environment.scenario(cfg.scenarios, name, n_sim, env.gravity_norm) for name in names}
    evaluator = Evaluator(robot, ctrl, capacity, nthread)
    return Built(robot, ctrl, evaluator, env.evolution, list(env.validation), gravity)
