"""Wiring: from a composed config to the robot, controller, evaluator and gravity schedules."""

from __future__ import annotations

import dataclasses
from collections.abc import Collection

import numpy as np

from vsr_mj import controllers, environment, morphology, stability, terrain
from vsr_mj.config import validate_main
from vsr_mj.evaluator import Evaluator
from vsr_mj.robot import Robot


@dataclasses.dataclass
class Built:
    """The parts of one experiment.

    Attributes:
        gravity: case name -> (n_sim, 3) schedule, for the evolution scenario and every
            validation case of the environment (a validation terrain: the evolution's schedule).
        terrain: case name -> its ground (`vsr_mj.terrain.Terrain`, None: flat): the
            evolution's `env.terrain` for scenarios, its own for `env.terrains` entries.
    """

    robot: Robot
    controller: controllers.Controller
    evaluator: Evaluator
    evolution: str
    validation: list[str]
    gravity: dict[str, np.ndarray]
    terrain: dict[str, terrain.Terrain | None] = dataclasses.field(default_factory=dict)
    _evaluators: dict = dataclasses.field(default_factory=dict, repr=False)

    def robot_for(self, name: str) -> Robot:
        """The robot in the world of evolution or validation case `name` (its terrain drawn)."""
        return self.evaluator_for(name).robot

    def evaluator_for(self, name: str) -> Evaluator:
        """The evaluator of case `name`: the evolution's, or one of capacity 1 on another terrain."""
        t = self.terrain.get(name, self.robot.terrain)
        if t is self.robot.terrain:
            return self.evaluator
        if name not in self._evaluators:
            r = self.robot
            robot = Robot(r.morph, r.physics, r.sim, gravity=tuple(r.model.opt.gravity), terrain=t)
            self._evaluators[name] = Evaluator(robot, self.controller, 1, 1)
        return self._evaluators[name]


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
    env = cfg.env
    s0, length = float(cfg.physics.side_m), morph.extent[0]
    ground = terrain.build(env.terrain, s0, length, "env.terrain")
    robot = Robot(morph, cfg.physics, cfg.sim, gravity=(0.0, 0.0, -float(env.gravity_norm)), terrain=ground)
    stability.warn_if_unstable(robot)
    period = robot.control_period_s
    ctrl = controllers.load(cfg.controller, morph.n, period, allowed_controllers)
    names = [env.evolution, *[v for v in env.validation if v != env.evolution]]
    n_sim = robot.sim.n_sim
    terrains = env.terrains or {}
    grounds = {name: ground for name in names}
    gravity = {}
    for name in names:
        if name in terrains and name != env.evolution:  # a validation terrain, in the evolution's gravity
            grounds[name] = terrain.build(terrains[name], s0, length, f"env.terrains.{name}")
            gravity[name] = gravity[env.evolution]  # names[0] is the evolution's, computed first
        else:
            gravity[name] = environment.scenario(cfg.scenarios, name, n_sim, env.gravity_norm, terrains=terrains)
    evaluator = Evaluator(robot, ctrl, capacity, nthread)
    return Built(robot, ctrl, evaluator, env.evolution, list(env.validation), gravity, grounds)
