"""Wiring: from a composed config to the robot, controller, evaluator and gravity schedules."""

from __future__ import annotations

import dataclasses
from collections.abc import Collection

import numpy as np

from vsr_mj import controllers
from vsr_mj.body import morphology_of
from vsr_mj.body.robot import Robot
from vsr_mj.config import Checked, check_main
from vsr_mj.evaluation.evaluator import Evaluator
from vsr_mj.physics import environment, stability, terrain
from vsr_mj.system import cores


@dataclasses.dataclass
class Parts:
    """The parts of one experiment.

    Attributes:
        evaluator: the evolution's, None where `build` was asked for the world only.
        gravity: case name -> (n_sim, 3) schedule, for the evolution scenario and every
            validation case of the environment (a validation terrain: the evolution's schedule).
        terrain: case name -> its ground (`vsr_mj.physics.terrain.Terrain`, None: flat): the
            evolution's `env.terrain` for scenarios, its own for `env.terrains` entries.
    """

    robot: Robot
    controller: controllers.Controller
    evaluator: Evaluator | None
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
        if t is self.robot.terrain and self.evaluator is not None:
            return self.evaluator
        if name not in self._evaluators:
            r = self.robot
            robot = Robot(r.morph, r.physics, r.sim, gravity=tuple(r.model.opt.gravity), terrain=t)
            self._evaluators[name] = Evaluator(robot, self.controller, 1, 1)
        return self._evaluators[name]


def build(cfg, capacity: int | None, nthread: int | None = None, allowed_controllers: Collection[str] | None = None) -> Parts:
    """Build everything a run needs from a `MainConfig`-shaped node; nothing is simulated.

    Args:
        cfg: a composed config, checked here (`config.check_main`), or one checked already
            (`config.Checked`), which is not checked again.
        capacity: the evaluator's population size; None builds the world only (no evaluator).
        allowed_controllers: None for a config of the user's own; for one read from a record,
            the custom controller classes the user allowed (`controllers.resolve`).

    Warns (`vsr_mj.physics.stability`) if the timestep is above the robot's linear stability limit, and
    (`vsr_mj.physics.terrain`, with an evaluator) if the simulated time is too short to reach the terrain.

    Raises:
        ConfigError: naming the key of any impossible value.
    """
    checked: Checked = check_main(cfg)
    cfg, env = checked.cfg, checked.cfg.env
    morph = morphology_of(cfg.morph)
    s0, length = checked.physics.side_m, morph.extent[0]

    def ground_of(spec, key):
        return None if spec is None else terrain.generate(spec, s0, length, key)

    ground = ground_of(checked.terrain, "env.terrain")
    robot = Robot(morph, checked.physics, checked.sim, gravity=(0.0, 0.0, -float(env.gravity_norm)), terrain=ground)
    stability.warn_if_unstable(robot)
    ctrl = controllers.load(cfg.controller, morph.n, robot.control_period_s, allowed_controllers, voxels=morph.voxels)
    names = [env.evolution, *[v for v in env.validation if v != env.evolution]]
    n_sim = robot.sim.n_sim
    grounds = {name: ground for name in names}
    gravity: dict[str, np.ndarray] = {}
    for name in names:
        if name in checked.terrains and name != env.evolution:  # a validation terrain, in the evolution's gravity
            grounds[name] = ground_of(checked.terrains[name], f"env.terrains.{name}")
            gravity[name] = gravity[env.evolution]  # names[0] is the evolution's, computed first
        else:
            gravity[name] = environment.scenario(checked.scenarios, name, n_sim, env.gravity_norm, checked.terrains, checked=True)
    if capacity is not None:
        # An evaluator simulates n_sim steps: can the robot reach its terrain in them?
        used = {f"env.terrains.{n}": grounds[n] for n in names if n in checked.terrains and n != env.evolution}
        terrain.warn_if_out_of_reach({"env.terrain": ground, **used}, s0, n_sim, robot.control_period_s)
        # Before the Batch is allocated: its rows, the evaluator's arrays, the population's parameters.
        m = robot.model
        need = capacity * (8 * 16 * (m.nq + m.nv + m.nbody) + 4 * 8 * ctrl.n_params)
        what = f"{capacity:,} simulations (ea.n_pop + 1, or num_envs) of this {morph.n}-voxel robot and {ctrl.n_params} parameters each"
        cores.check_memory(need, what, "lower ea.n_pop (or num_envs)")
    evaluator = Evaluator(robot, ctrl, capacity, nthread) if capacity is not None else None
    return Parts(robot, ctrl, evaluator, env.evolution, list(env.validation), gravity, grounds)
