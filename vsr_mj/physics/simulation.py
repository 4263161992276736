"""Stepping P simulations of one robot: MuJoCo's step, what MuJoCo does not do for us, and the rule for "diverged".

MuJoCo integrates the voxels and their collisions with each other (and the bonds' tendons, where
a bond is its tendon form). Done here, every MuJoCo step:

- The bonds (`physics.bond_layout: kernel`, the default): each one Voxelyze's beam, its forces and
  moments from the two voxels' poses and velocities (`kernels.beam`), applied at their centres,
  in Voxelyze's small- or large-angle frame (`physics.bond_frame`), with each voxel's damping
  against the world (the global damping, and Voxelyze's angular momentum damping).
- The floor (`physics.floor: centre`): Voxelyze's rule, a force at each voxel's centre; its one
  description is `kernels.floor_before` (on a terrain, `kernels.floor_before_terrain`).
- The bond damper's rest-length term (`physics.bond_damper: strain_rate`): the kernel's axial
  damper resists d(length)/dt - d(rest)/dt; tendons' controls carry tau d(rest)/dt on top of their
  rest lengths (`kernels.rest_rate`).
- Uneven gravity, as a force at each voxel's centre (`Simulation.apply_gravity`).
- The engine's update order (`physics.command_acts: next_step`): sides commanded before step k
  (`Simulation.set_sides`) take effect when step k ends, so every effect of a command (the bonds'
  rest lengths, the damper's rest-length term, the floor depth) starts at step k+1, as in
  Voxelyze, whose step computes the bond forces before its controller runs.

The controls are the bonds' rest distances (beams) or the tendons' rest lengths (the Batch's
per-simulation `tendon_lengthspring`); the model has no actuators. The two forms are one interface,
`vsr_mj.physics.bond_forms`, which this class calls at the same points of its step whatever the form.

One `Simulation` owns one `mujoco.batch.Batch`; everything that steps a robot (the evaluator,
the gym, the tests, the benchmarks) steps it through this class, so the physics is the same
everywhere, and so is what counts as diverged (`Simulation.diverged`); the evaluator's compiled
loop (`vsr_mj.evaluation.rollout`) runs these same steps, kernel by kernel in this order, with no Python
between them, and leaves its end state in this class's rows. Its simulations run its
robot, or, after `reset(P, group, bodies)`, each its own body of a `vsr_mj.physics.group.BodyGroup` of
robots of that robot's layout (the kernels read each simulation's body tables).
"""

from __future__ import annotations

import logging
import re
from typing import Any

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from vsr_mj.physics import bond_forms, kernels
from vsr_mj.physics import group as group_

log = logging.getLogger(__name__)


class WarningLog:
    """MuJoCo's warnings, each kind logged the first time and counted after that.

    A kind is the message with its numbers blanked ("... at DOF #. Time = #."), so a warning
    that repeats every step or every individual is one log line; `flush` logs how many
    repeats each kind had since and starts counting anew.
    """

    def __init__(self) -> None:
        self.counts: dict[str, int] = {}
        self.first: dict[str, str] = {}

    def __call__(self, msg: str) -> None:
        msg = msg.strip()
        kind = re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", msg)
        if kind not in self.counts:
            self.counts[kind], self.first[kind] = 0, msg
            log.warning("MuJoCo: %s", msg)
        else:
            self.counts[kind] += 1

    def flush(self) -> None:
        for kind, n in self.counts.items():
            if n:
                log.warning("MuJoCo: %d more warnings like %r", n, self.first[kind])
        self.counts.clear()
        self.first.clear()


MUJOCO_WARNINGS = WarningLog()


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to `MUJOCO_WARNINGS` (the run's log) instead of MUJOCO_LOG.TXT in the cwd."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(MUJOCO_WARNINGS)


class Simulation:
    """P <= nsim simulations of `robot` on one Batch, with the floor and the damper term.

    Arrays over simulations are (P, ...), P the number of simulations in use since `reset`.

    Args:
        robot: a `vsr_mj.body.robot.Robot`.
        nsim: the Batch's size.
        nthread: Batch threads (>= 1).

    Attributes:
        qpos, qvel: live (nsim, ...) state arrays of the Batch.
        lengths: (nsim, ntendon) the controls in force: each tendon's rest length (m), or each
            kernel bond's rest distance (of a group's robots, the first n_bonds of each one's).
        external: (nsim, n, 3) force applied at every voxel's centre besides the floor's (N),
            per simulation (e.g. the uneven gravity's); zero after `reset`.
    """

    def __init__(self, robot, nsim: int, nthread: int):
        self.robot = robot
        self.nsim = int(nsim)
        self.batch = mjbatch.Batch(robot.model, self.nsim, int(nthread))
        b = self.batch
        self.qpos, self.qvel = b.bind("qpos"), b.bind("qvel")
        nc = robot.n_controls
        self.lengths = np.empty((self.nsim, nc))
        self._xfrc = b.bind("xfrc_applied")
        self._warning = b.warning  # (nsim, nwarning, 2) live: MuJoCo's warning counters
        phys, p = robot.physics, robot.constants
        self.floor = phys.floor == "centre"
        if self.floor:  # outputs must be bound before the first call
            self._qfrc = (b.bind("qfrc_passive"), b.bind("qfrc_constraint"))  # every joint force there is
        self.substeps = robot.sim.substeps
        self.timestep_s = robot.sim.timestep_s
        self.external = np.zeros((self.nsim, robot.n, 3))
        self._mass = np.ascontiguousarray(robot.model.body_mass[robot.body_ids])
        self._floor_k, self._floor_c = p.floor_stiffness_n_m, p.floor_damping_n_s_m
        self._mu_s, self._mu_d = phys.static_friction, phys.dynamic_friction
        self._depth = phys.floor_depth
        n, nu = robot.n, nc
        self._mode = np.zeros((self.nsim, n), dtype=np.int8)
        self._normal = np.zeros((self.nsim, n))
        self._held = np.zeros((self.nsim, n, 2))
        self._depth_sides = np.full((self.nsim, n), robot.s0)
        self._rest = np.empty((self.nsim, nu))
        self._prev_rest = np.empty((self.nsim, nu))
        self.strain_rate = phys.bond_damper == "strain_rate"
        # `next_step`: the sides of `set_sides`, held here until the step they were set for ends
        self._next_step = phys.command_acts == "next_step"
        self._queued = np.full((self.nsim, n), robot.s0)
        self._is_queued = False
        self._rest_pending = False  # the controls still hold a rest-rate term that has had its step
        self._inv_period = 1.0 / robot.control_period_s
        self.bonds = bond_forms.form(self, robot)  # the bonds' form: beams or tendons
        self.terrain = robot.terrain if self.floor else None  # with `floor: mujoco` the height field collides
        self._unit_normal = np.zeros((self.nsim, n, 3))
        self._gravity = np.array(robot.model.opt.gravity)
        self._lift = self._lift_onto_terrain(robot)
        self._pos_cols = np.ascontiguousarray(robot.index.pos_cols)
        self._vel_cols = np.ascontiguousarray(robot.index.vel_cols)
        self._P = 0
        # The body tables the kernels read and each simulation's body in them: the robot's
        # (T = 1, body 0), or a `vsr_mj.physics.group.BodyGroup`'s after `reset(P, group, bodies)`.
        self.tables, self.body = robot.tables, np.zeros(self.nsim, dtype=np.int64)
        self._grouped = False

    def reset(self, P: int, group=None, bodies: np.ndarray | None = None) -> None:
        """Put simulations 0..P-1 at the robot's rest keyframe (every voxel commanded s0).

        With a `vsr_mj.physics.group.BodyGroup` of robots of this robot's layout, simulation p runs
        robot `bodies[p]` of it (its model, via `Batch.set_models`, and its body tables) until
        the next `reset`; without, every simulation runs this robot.

        Raises:
            ValueError: a group whose robots do not share this robot's layout, or bodies
                that are not P indices into it.
        """
        self._use(P, group, bodies)
        self._P = P
        self._bind(P)
        self.restart(np.arange(P))
        self._rest_pending = False
        self._is_queued = False

    def restart(self, ids: np.ndarray) -> None:
        """Put simulations `ids` (among the P of `reset`) back at the rest keyframe; the others run on."""
        r = self.robot
        self.batch.reset(ids, keyframe=r.rest_key, stage=mujoco.mjtStage.mjSTAGE_NONE)
        if self._lift:
            self.qpos[np.ix_(ids, r.index.pos_cols[:, 2])] += self._lift
        self._xfrc[ids] = 0.0
        self._warning[ids] = 0
        self.external[ids] = 0.0
        rest = self.tables.rest[self.body[ids]]  # (len(ids), nc): each one's body at s0
        nc = rest.shape[1]  # the arrays may be wider, from a group with more bonds
        self._prev_rest[ids, :nc] = rest
        self._rest[ids, :nc] = rest
        self.lengths[ids, :nc] = rest
        self.bonds.restart(ids, rest)
        self._depth_sides[ids] = r.s0
        self._queued[ids] = r.s0

    def set_sides(self, sides: np.ndarray) -> None:
        """Command target sides (P, n) (m) until the next call: the controls of the bonds.

        With `physics.command_acts: next_step` (the default) they act from the step after the
        next `step`: that step still has the sides set before it (the sides are copied, so the
        caller may reuse the array). With `same_step` they act in the next `step`.
        With the `strain_rate` damper the change since the previous command acts during one
        step only (one control period), so call it every control step, as the evaluator does.
        """
        if self._next_step:
            np.copyto(self._queued[: self._P], sides)
            self._is_queued = True
        else:
            self._command(sides)

    def _command(self, sides: np.ndarray) -> None:
        """Sides (P, n) into the controls from the next step on: rest lengths, their rate, the floor depth."""
        self.bonds.command(sides)
        self._rest_pending = False
        if self._depth == "commanded":
            self._depth_sides_P[:] = sides

    def gravity_offsets(self, gravity: np.ndarray) -> np.ndarray | None:
        """What `apply_gravity` takes for a gravity schedule: g(k) - g_model at each control step.

        Args:
            gravity: (T, 3) gravity per control step (m/s^2).

        Returns:
            (T, 3) m/s^2, or None where the schedule is the model's own gravity throughout.
        """
        dg = np.asarray(gravity, dtype=np.float64) - self._gravity
        return dg if dg.any() else None

    def apply_gravity(self, dg: np.ndarray) -> None:
        """Gravity g_model + dg from now on: the force m dg at each voxel's centre (`external`).

        Rather than the model's gravity rewritten per simulation each step: the same physics
        (gravity acts at each body's centre of mass), at no per-step model copy.

        Args:
            dg: (3,) the same for all P simulations, or (P, 3) one row each (m/s^2), rows of
                `gravity_offsets`.
        """
        P = self._P
        if dg.ndim == 1:
            self.external[:P] = self._mass[:, None] * dg
        else:
            self.external[:P] = self._mass[None, :, None] * dg[:, None, :]

    def diverged(self, failed: dict[int, str], among: np.ndarray, *, state: bool = True) -> dict[int, str]:
        """The rule for "diverged", after a `step`: which of the simulations `among` diverged, and why.

        A simulation has diverged when MuJoCo failed on it in the step (`failed`: its error
        message), when MuJoCo flagged a warning for it since its reset ("MuJoCo warning
        mjWARN_..."), or, with `state`, when its position or velocity holds NaN or inf
        ("non-finite state"). A non-finite state stays so: the evaluator asks for it once, at
        the end, the gym at every step (an episode ends there).

        Args:
            failed: simulation -> MuJoCo's error message, what the last `step` returned.
            among: (P,) bool, the simulations to judge.
            state: also check the state.

        Returns:
            simulation -> the first reason that applies; failures first, then warnings, then
            states, each in ascending order.
        """
        P, w = self._P, self._warning
        warned = kernels.any_warning(w, P)
        if not (failed or warned or state):  # every control step of an evaluation: nothing to say
            return {}
        out = {int(i): why for i, why in failed.items() if among[i]}
        if warned:
            for i in np.flatnonzero(w[:P, :, 1].any(axis=1) & among):
                names = ", ".join(mujoco.mjtWarning(int(j)).name for j in np.flatnonzero(w[i, :, 1]))
                out.setdefault(int(i), f"MuJoCo warning {names}")
        if state:
            finite = np.isfinite(self.qpos[:P]).all(axis=1) & np.isfinite(self.qvel[:P]).all(axis=1)
            for i in np.flatnonzero(~finite & among):
                out.setdefault(int(i), "non-finite state")
        return out

    def step(self, ids: np.ndarray | None = None) -> dict[int, str]:
        """Advance one control period (`sim.substeps` MuJoCo steps) for simulations `ids`.

        Args:
            ids: the simulations to step, or None for all P.

        Returns:
            simulation -> MuJoCo's error message, for those that failed (they stop there).
        """
        P, b = self._P, self.batch
        if ids is None:
            ids = self._all
        failed: dict[int, str] = {}
        if self._rest_pending:  # sides held since the last step: the rest-rate term is over
            self.bonds.release(P)
            self._rest_pending = False
        for _ in range(self.substeps):
            self.bonds.before_step(P)  # beams: their forces at the centres (with `external`), their moments
            if self.floor:
                self._floor_before(P)
            try:
                b.step(ids, nstep=1)
            except mjbatch.SimulationError as e:
                for i in e.ids:
                    failed[int(i)] = b.error(int(i))
                ids = np.setdiff1d(np.arange(P) if ids is None else ids, list(failed))
                if not len(ids):
                    break
            if self.floor:
                self._floor_after(P)
        if self.strain_rate:  # the rest-rate term lasts one control period: sides held still have none
            self.bonds.after_period(P)
            self._rest_pending = True  # into the springs at the next step, unless a command comes first
        if self._is_queued:  # `next_step`: what was set before this step acts from the next one
            self._command(self._queued[:P])
            self._is_queued = False
        return failed

    def _use(self, P: int, group, bodies) -> None:
        """The robot of each simulation for `reset`: this one, or `group.robots[bodies[p]]`."""
        b = self.batch
        if group is None:
            if self._grouped:
                b.set_models(None)
                self.tables, self._grouped = self.robot.tables, False
            self.body[:] = 0
            return
        why = group_.layout_mismatch(self.robot, group.robots[0])
        if why:
            raise ValueError(f"Simulation of {self.robot.morph.name!r}: a group of {group.robots[0].morph.name!r}: {why}")
        bodies = np.asarray(bodies, dtype=np.int64)
        if bodies.shape != (P,) or (P and (bodies.min() < 0 or bodies.max() >= len(group))):
            raise ValueError(f"bodies: expected {P} indices into a group of {len(group)} robots, got {bodies!r}")
        b.set_models([group.models[t] for t in bodies] + [self.robot.model] * (self.nsim - P))
        self.tables, self._grouped = group.tables, True
        self.body[:P], self.body[P:] = bodies, 0
        nc = group.tables.width
        if nc > self.lengths.shape[1]:  # more bonds than this robot's: wider control arrays
            self.lengths, self._rest, self._prev_rest = (np.empty((self.nsim, nc)) for _ in range(3))
            self.bonds.widen(nc)

    def _bind(self, P: int) -> None:
        """The per-step kernels' arguments for simulations 0..P-1, sliced once per `reset`."""
        r, pas_con = self.robot, tuple(x[:P] for x in self._qfrc) if self.floor else ()
        q, v, cols = self.qpos[:P], self.qvel[:P], (self._pos_cols, self._vel_cols)
        mode, normal, held = self._mode[:P], self._normal[:P], self._held[:P]
        self._depth_sides_P = self._depth_sides[:P]  # what a command writes, the floor rule reads
        others = self.bonds.bind(P)  # the bonds' arguments; what the floor rule adds to
        self._before_args: tuple[Any, ...] = (  # the terrain's arguments may follow
            q, v, *cols, r.body_ids, self._depth_sides_P, others, self._mass,
            self._floor_k, self._floor_c, self._mu_d, self.timestep_s, mode, normal, held, self._xfrc[:P],
        )  # fmt: skip
        self._all = np.arange(P) if P < self.nsim else None  # the ids of `step`: None is all
        self._after_args = (q, v, *cols, *pas_con, others, self._mu_s, mode, normal, held)
        t = self.terrain
        if t is not None:
            self._before_args += (t.heights, t.x0, t.y0, 1.0 / t.dx, 1.0 / t.dy, self._unit_normal[:P])
            self._after_args += (self._gravity, self._mass, self._unit_normal[:P])

    def _floor_before(self, P: int) -> None:
        if self._depth == "measured":
            self.tables.sensed_sides(self.qpos[:P], self.body[:P], self._depth_sides_P)
        if self.terrain is None:
            kernels.floor_before(*self._before_args)
        else:
            kernels.floor_before_terrain(*self._before_args)

    def _floor_after(self, P: int) -> None:
        if self.terrain is None:
            kernels.floor_after(*self._after_args)
        else:
            kernels.floor_after_terrain(*self._after_args)

    def _lift_onto_terrain(self, robot) -> float:
        """How far to raise the rest pose so that the robot stands on the terrain under it (m).

        0 on flat ground (the default: a terrain starts ahead of the robot). Otherwise the
        highest terrain point under the bottom layer's footprint, so no voxel starts inside it.
        """
        t = robot.terrain
        if t is None:
            return 0.0
        q = robot.rest_qpos()
        c = q[robot.index.pos_cols]  # (n, 3)
        bottom = c[np.isclose(c[:, 2], c[:, 2].min())]
        u = np.linspace(-0.5, 0.5, 5) * robot.s0
        xs = (bottom[:, 0, None, None] + u[None, :, None]).repeat(5, axis=2)
        ys = (bottom[:, 1, None, None] + u[None, None, :]).repeat(5, axis=1)
        return float(t.height(xs, ys).max())
