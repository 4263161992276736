"""The batched evaluator: closed-loop simulation of a population on one `mujoco.batch.Batch`.

Every control step: read senses (state after step k-1) -> controller -> target sides (clipped)
-> bond rest lengths -> `Batch.step`. Fitness is the centre of mass's displacement along +x
over the n_sim control steps, in mm. A simulation that diverges (`Simulation.diverged`: a
MuJoCo error or warning at a step, a non-finite state at the end) gets fitness -inf and a flag,
stops being stepped, and never disturbs the others. Stepping, the floor, the damper term and
uneven gravity are `vsr_mj.physics.simulation`'s.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from vsr_mj.body.robot import Robot
from vsr_mj.controllers import Controller
from vsr_mj.evaluation import rollout
from vsr_mj.physics import kernels
from vsr_mj.physics.simulation import Simulation, route_mujoco_warnings
from vsr_mj.system import cores

log = logging.getLogger(__name__)

WORST_FITNESS = -np.inf


@dataclasses.dataclass
class Evaluation:
    """What `Evaluator.evaluate` returns for P individuals.

    Attributes:
        fitness_mm: (P,) CoM displacement along +x (mm); -inf where diverged.
        diverged: (P,) bool.
        com: (P, n_sim + 1, 3) CoM positions (m), the initial one first, if recorded. A
            diverged individual's rows after the step that diverged are NaN (its last finite
            row is the state before that step), as are those of its per-voxel records.
        voxels: per-voxel records if requested: `qpos` (P, n_sim + 1, nq) the whole state's
            positions (for rendering), `centres` (P, n_sim + 1, n, 3) m,
            `velocities` (P, n_sim + 1, n, 3) m/s (index 0 is the initial state, index k + 1 the
            state after control step k), `sides` (P, n_sim, n) commanded target sides (m),
            `senses` (P, n_sim, n, 3) the controller's inputs at each step (sensing controllers).
        messages: index -> reason, for diverged individuals.
    """

    fitness_mm: np.ndarray
    diverged: np.ndarray
    com: np.ndarray | None = None
    voxels: dict[str, np.ndarray] | None = None
    messages: dict[int, str] = dataclasses.field(default_factory=dict)


class Evaluator:
    """Evaluates populations of one controller on one robot, reusing a single Batch.

    Args:
        robot: the robot (its model's timestep and the sim config's substeps, n_sim are used).
        controller: the controller whose parameters are evaluated.
        capacity: the largest population evaluated at once (the Batch's nsim).
        nthread: Batch threads; None for the sim config's `nthread`, else all usable cores.
    """

    def __init__(self, robot: Robot, controller: Controller, capacity: int, nthread: int | None = None):
        if controller.n != robot.n:
            raise ValueError(f"controller is for {controller.n} voxels, robot has {robot.n}")
        route_mujoco_warnings()
        self.robot, self.controller = robot, controller
        self.capacity = int(capacity)
        self.n_sim = robot.sim.n_sim
        nthread = nthread or robot.sim.nthread or cores.usable_cores()
        self.nthread = min(int(nthread), self.capacity)
        self.simulation = Simulation(robot, self.capacity, self.nthread)
        self.batch = self.simulation.batch
        self._sides = np.empty((self.capacity, robot.n))
        self._lo, self._hi = controller.side_limits()
        self._sensor = robot.sensor(self.capacity)
        sim_cfg = robot.sim
        self.noise = (float(sim_cfg.sensor_noise), int(sim_cfg.sensor_noise_seed))  # (sigma, seed); sigma 0: none
        self.delay = int(sim_cfg.command_delay)  # control steps
        self._line = np.empty((self.capacity, self.delay, robot.n)) if self.delay else None
        self.n_diverged = 0  # over this evaluator's life, for the run log
        # The whole loop compiled (`vsr_mj.evaluation.rollout`) where it can be; voxel recordings take the stepwise path.
        self.compiled_why_not = rollout.supported(self) if robot.sim.compiled else "sim.compiled is false"
        self._runner = rollout.Runner(self) if self.compiled_why_not is None else None

    def evaluate(
        self,
        theta: np.ndarray,
        gravity: np.ndarray | None = None,
        *,
        record_com: bool = False,
        record_voxels: bool = False,
        group=None,
        bodies: np.ndarray | None = None,
    ) -> Evaluation:
        """Simulate individuals `theta` for n_sim control steps.

        With a `group` (`vsr_mj.physics.group.BodyGroup` of robots of this robot's layout: as many voxels,
        kernel bonds, flat ground), individual p runs on robot `bodies[p]` of it, all on this
        evaluator's one Batch; each gets what it would get on its own robot's evaluator, bit
        for bit.

        Args:
            theta: (P, n_params) parameters, P <= capacity. NaN or infinite values raise
                `InvalidParameters` before anything is simulated.
            gravity: (n_sim, 3) gravity per control step (m/s^2); None keeps the model's.
            record_com: also return the CoM trajectory.
            record_voxels: also return per-voxel records (memory: P * n_sim * n * 10 floats).
            group: robots of this robot's layout; bodies: (P,) each individual's index in it.

        Returns:
            An `Evaluation`.
        """
        r, c = self.robot, self.controller
        theta = c.check(theta)
        P = len(theta)
        if not 1 <= P <= self.capacity:
            raise ValueError(f"population of {P} does not fit this evaluator's capacity {self.capacity}")
        sim = self.simulation
        dg = None
        if gravity is not None:
            gravity = np.asarray(gravity, dtype=np.float64)
            if gravity.shape != (self.n_sim, 3):
                raise ValueError(f"gravity schedule must be ({self.n_sim}, 3), got {gravity.shape}")
            dg = sim.gravity_offsets(gravity)
        sim.reset(P, group, bodies)
        self._sensor.use(sim.tables, sim.body[:P])
        policy = c.bind(theta) if group is None else c.bind_group(theta, sim.tables, sim.body[:P])
        self._sensor.reset()
        qpos, qvel = sim.qpos[:P], sim.qvel[:P]
        sides = self._sides[:P]
        active = np.ones(P, dtype=bool)
        messages: dict[int, str] = {}
        com0 = r.com(qpos)
        if record_com or record_voxels:  # what the recordings cost, before they are allocated
            n, nq = r.n, r.model.nq
            per_step = 3 * record_com + record_voxels * (nq + 7 * n + 3 * n * self.controller.uses_sensing)
            what = f"recording {self.n_sim + 1:,} steps of {P} simulation(s) of this {n}-voxel robot"
            cores.check_memory(8 * P * (self.n_sim + 1) * per_step, what, "lower sim.n_sim")
        com = np.full((P, self.n_sim + 1, 3), np.nan) if record_com else None
        if com is not None:
            com[:, 0] = com0
        rec = self._records(P) if record_voxels else None
        if rec is not None:
            rec["qpos"][:, 0] = qpos
            rec["centres"][:, 0] = r.centres(qpos)
            rec["velocities"][:, 0] = r.velocities(qvel)
        step_ids = None  # None: all P, without an id list per call
        compiled = rollout.policy_args(policy) if self._runner is not None and rec is None else None
        if compiled is not None:  # the same steps as the loop below, compiled
            assert self._runner is not None  # compiled is None without a runner
            models = self._runner.models(P) if group is None else [group.models[b] for b in sim.body[:P]]
            stopped = self._runner.evaluate(P, dg, compiled, models, com)
            warned = stopped < self.n_sim
            for i, why in sim.diverged({}, warned, state=False).items():
                messages[i] = f"step {stopped[i]}: {why}"
            active[warned] = False
        line = self._line[:P] if self._line is not None else None
        if line is not None:
            line[:] = r.s0  # before the first command acts: the rest side
        sigma, seed = self.noise
        for k in range(self.n_sim if compiled is None else 0):
            senses = self._sensor.read(qpos, qvel) if c.uses_sensing else None
            if senses is not None and sigma:
                kernels.sensor_noise(senses, sigma, seed, 0, k)
            policy.act(k, senses, sides)
            kernels.clip(sides, self._lo, self._hi)
            if line is not None:
                kernels.delay_line(sides, line, k)
            sim.set_sides(sides)
            if dg is not None:
                sim.apply_gravity(dg[k])
            failed = sim.step(step_ids)
            for i, why in sim.diverged(failed, active, state=False).items():  # the state: once, at the end
                messages.setdefault(i, f"step {k}: {why}")
            if rec is not None:  # what was commanded at step k, diverged or not
                rec["sides"][active, k] = sides[active]
                if senses is not None:
                    rec["senses"][active, k] = senses[active]
            if len(messages) and active[list(messages)].any():
                active[list(messages)] = False
                step_ids = np.flatnonzero(active)
                if not len(step_ids):
                    break
            if com is not None:
                com[active, k + 1] = r.com(qpos)[active]
            if rec is not None:
                rec["qpos"][active, k + 1] = qpos[active]
                rec["centres"][active, k + 1] = r.centres(qpos)[active]
                rec["velocities"][active, k + 1] = r.velocities(qvel)[active]
        final = r.com(qpos)
        fitness = (final[:, 0] - com0[:, 0]) * 1e3
        for i, why in sim.diverged({}, active).items():
            messages[i] = f"{why} at the end"
        diverged = np.zeros(P, dtype=bool)
        diverged[list(messages)] = True
        fitness[diverged] = WORST_FITNESS
        if diverged.any():
            self.n_diverged += int(diverged.sum())
            i, why = min(messages.items())
            log.warning("%d of %d individuals diverged (fitness -inf); the first, %d: %s", len(messages), P, i, why)
        return Evaluation(fitness, diverged, com, rec, messages)

    def _records(self, P: int) -> dict[str, np.ndarray]:
        n, T = self.robot.n, self.n_sim
        rec = {
            "qpos": np.full((P, T + 1, self.robot.model.nq), np.nan),
            "centres": np.full((P, T + 1, n, 3), np.nan),
            "velocities": np.full((P, T + 1, n, 3), np.nan),
            "sides": np.full((P, T, n), np.nan),
        }
        if self.controller.uses_sensing:
            rec["senses"] = np.full((P, T, n, 3), np.nan)
        return rec
