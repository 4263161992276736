"""The two forms a bond takes in a `Simulation`: one interface, two implementations.

- `Beams` (`physics.bond_layout: kernel`, the default): each bond Voxelyze's beam, its forces
  and moments computed from the two voxels' poses and velocities by `kernels.beam` before every
  MuJoCo step and applied at their centres; the controls are the bonds' rest distances.
- `Tendons` (any other layout, the form MJCF export writes): each bond a set of MuJoCo spring
  tendons; the controls are the tendons' rest lengths, written into the Batch's per-simulation
  `tendon_lengthspring`.

A `Simulation` holds one and calls it at the same five points of its step whatever the form:
`restart` (rest pose), `command` (new sides), `release` (the rest-rate term is over),
`before_step` (each MuJoCo step) and `after_period` (after the control period's steps). What the
floor rule adds its force to is `others`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vsr_mj.physics import kernels


class Beams:
    """Voxelyze's beams, computed by `kernels.beam` (no tendons in the model)."""

    compiled = True  # the compiled rollout (`vsr_mj.evaluation.rollout`) knows this form

    def __init__(self, sim, robot) -> None:
        nsim, nc, p = sim.nsim, robot.n_controls, robot.constants
        self._sim = sim
        # The rest distance's rate (m/s) during the control period after a change; each bond's
        # frame (1: small-angle, `kernels.bond_frame_switch`); the voxels' forces besides the floor's.
        self.rate = np.zeros((nsim, nc))
        self.small = np.ones((nsim, nc), dtype=np.int8)
        self.force = np.zeros((nsim, robot.n, 3))
        # The world's damping, (c_g, beta, dt, I, switching) (`kernels.beam`; I as MuJoCo has it,
        # to its 6 digits, so that a spin keeps exactly 1 - beta dt per step).
        inertia = float(robot.model.body_inertia[robot.body_ids[0], 0])
        self.world = np.array(
            [p.global_damping_n_s_m, p.angular_damping_per_s, robot.model.opt.timestep, inertia, robot.physics.bond_frame == "switching"],
            dtype=np.float64,
        )
        self._inv_period = 1.0 / robot.control_period_s

    def widen(self, nc: int) -> None:
        """Room for `nc` bonds per simulation (a group with more bonds than the robot)."""
        self.rate = np.zeros((self._sim.nsim, nc))
        self.small = np.ones((self._sim.nsim, nc), dtype=np.int8)

    def restart(self, ids: np.ndarray, rest: np.ndarray) -> None:
        self.rate[ids] = 0.0
        self.small[ids] = 1

    def bind(self, P: int) -> np.ndarray:
        """Slice the kernels' arguments for simulations 0..P-1; returns what the floor adds to."""
        s, r = self._sim, self._sim.robot
        t, body = s.tables, s.body[:P]
        self._drive_args = (t.bonds, t.n_bonds, body, self._inv_period, s.strain_rate, s.lengths[:P], s._prev_rest[:P], self.rate[:P])
        self._beam_args: tuple[Any, ...] = (
            s.qpos[:P], s.qvel[:P], np.ascontiguousarray(r.qpos_adr), np.ascontiguousarray(r.dof_adr),
            np.ascontiguousarray(r.body_ids), t.bonds, t.n_bonds, body, s.lengths[:P], self.rate[:P], r.beam_k, r.beam_c,
            self.world, self.small[:P], s.external[:P], self.force[:P], s._xfrc[:P], not s.floor,
        )  # fmt: skip
        return self.force[:P]

    def command(self, sides: np.ndarray) -> None:
        kernels.beam_drive(sides, *self._drive_args)

    def release(self, P: int) -> None:
        self.rate[:P] = 0.0

    def before_step(self, P: int) -> None:
        """The bonds' forces at the centres (with `external`) and their moments."""
        kernels.beam(*self._beam_args)

    def after_period(self, P: int) -> None:
        """Nothing: a beam's rest rate is zeroed by `release` at the next step."""


class Tendons:
    """MuJoCo spring tendons, their rest lengths the controls (the MJCF export's form)."""

    compiled = False

    def __init__(self, sim, robot) -> None:
        self._sim = sim
        self.spring = sim.batch.expand("tendon_lengthspring")  # (nsim, ntendon, 2), live
        # The rest length's rate is spread over a control period, so the kick c * delta(rest)
        # is the same at any number of substeps: tau_t = c_t / k_t of each tendon, from the model.
        m = robot.model
        self._rate_gain = np.ascontiguousarray(m.tendon_damping / m.tendon_stiffness / robot.control_period_s)

    def widen(self, nc: int) -> None:
        """Tendon bonds do not run in groups (`vsr_mj.physics.group` refuses them)."""

    def restart(self, ids: np.ndarray, rest: np.ndarray) -> None:
        self.spring[ids] = rest[:, :, None]

    def bind(self, P: int) -> np.ndarray:
        s, r = self._sim, self._sim.robot
        self._drive_args = (
            r.index.tendon_i, r.index.tendon_j, r.index.lateral2, self._rate_gain, s.strain_rate,
            s._rest[:P], s._prev_rest[:P], s.lengths[:P], self.spring[:P],
        )  # fmt: skip
        return s.external[:P]

    def command(self, sides: np.ndarray) -> None:
        kernels.drive(sides, *self._drive_args)

    def release(self, P: int) -> None:
        """The controls into the springs (both ends of `springlength`)."""
        kernels.springs(self._sim.lengths[:P], self.spring[:P])

    def before_step(self, P: int) -> None:
        """`external` into MuJoCo's applied forces, where the floor rule does not write them."""
        s = self._sim
        if not s.floor:
            s._xfrc[:P, s.robot.body_ids, :3] = s.external[:P]

    def after_period(self, P: int) -> None:
        """With the `strain_rate` damper: its term lasted one control period; the controls back to the rest lengths."""
        s = self._sim
        s.lengths[:P] = s._rest[:P]


def form(sim, robot) -> Beams | Tendons:
    """The bond form of `robot`'s layout, for `sim`."""
    return Beams(sim, robot) if robot.kernel else Tendons(sim, robot)
