"""The robot: a morphology built as an MjModel on the arena, its `VoxelIndex`, the sides-to-controls map, sensing.

Each voxel is one body with a free joint, a box (or sphere) geom of side s0 and mass rho s0^3;
each bond is `physics.bond_layout`'s tendons between sites on its two voxels, springs whose rest
lengths are the controls (the bonds' derivation: `vsr_mj.physics.bonds`; the model has no actuators).
The floor is `kernels.floor_before`'s force law (`physics.floor: centre`), so the floor geom only
draws, or MuJoCo's contact (`floor: mujoco`). The integrator's choice: docs/design.md, "Integrator".

Control and sensing: the robot's input is one target side per voxel (m). A bond's rest centre
distance is the mean of its two voxels' sides; its tendons' rest lengths are sqrt(L^2 + l^2) for
that distance L and each tendon's fixed lateral site spacing l. The robot senses, per voxel: its
side, measured as the mean distance between its centre and the centres of its face neighbours
(for uniform sides this is the side itself; it is what the body's shape is, not what was
commanded), and the linear velocity and acceleration of its centre (the acceleration as the
change of velocity over one control period).

Voxels touching in the lattice (sharing a face, an edge or a corner) are excluded from colliding
with each other: their boxes meet by construction and the bonds keep them apart. Any other two
voxels of a robot collide (MuJoCo contacts); with `floor: mujoco` every voxel also collides with
the floor.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path

import mujoco
import numpy as np

from vsr_mj.body.morphology import Morphology
from vsr_mj.config import PhysicsConfig, SimConfig, to_object
from vsr_mj.physics import arena, kernels
from vsr_mj.physics.arena import DEFAULT_GRAVITY
from vsr_mj.physics.bonds import BondTendon, beam_coefficients, bond_layout, constants, site_offsets
from vsr_mj.physics.group import Tables
from vsr_mj.system import records
from vsr_mj.system.memo import Memo

_XML: Memo[str] = Memo(64)  # `Robot._xml`: the MJCF text of the bodies built (a terrain's is about 1 MB)


def voxel_name(coord) -> str:
    """MJCF body name of the voxel at lattice coordinate (x, y, z)."""
    x, y, z = (int(c) for c in coord)
    return f"voxel_{x}_{y}_{z}"


@dataclasses.dataclass(frozen=True, eq=False)
class VoxelIndex:
    """Where each voxel and tendon of a compiled robot lives in MuJoCo's arrays (n voxels, nb bonds).

    Attributes:
        body_ids, qpos_adr, dof_adr: (n,) each voxel's body id and free joint's qpos / dof address.
        pos_cols, vel_cols: (n, 3) columns of each voxel's centre in qpos and linear velocity in qvel.
        bond_cols_i, bond_cols_j: (nb, 3) the qpos columns of each bond's two ends.
        tendon_i, tendon_j: (ncontrol,) the two voxels whose mean side sets each control's bond rest
            distance (a control per tendon, or per bond with `bond_layout: kernel`).
        lateral2: (ncontrol,) each tendon's squared lateral site spacing (m^2): its rest length is
            sqrt(L^2 + lateral2) for its bond's rest distance L (0 for a kernel bond: the control is L).
        incident: (n, width) each voxel's bonds, padded with `nb` (a zero column in the kernels).
        inv_degree: (n,) 1 / each voxel's number of bonds.
        rest_key: the id of the keyframe `rest`.
    """

    body_ids: np.ndarray
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    pos_cols: np.ndarray
    vel_cols: np.ndarray
    bond_cols_i: np.ndarray
    bond_cols_j: np.ndarray
    tendon_i: np.ndarray
    tendon_j: np.ndarray
    lateral2: np.ndarray
    incident: np.ndarray
    inv_degree: np.ndarray
    rest_key: int

    @classmethod
    def of(cls, robot: Robot) -> VoxelIndex:
        """The index of `robot`'s compiled model, looked up by name."""
        m, bonds, per_bond = robot.model, robot.bonds, robot.controls_per_bond
        ids = np.array([m.body(voxel_name(v)).id for v in robot.morph.voxels])
        qpos_adr = np.array([m.jnt_qposadr[m.body_jntadr[b]] for b in ids])
        dof_adr = np.array([m.jnt_dofadr[m.body_jntadr[b]] for b in ids])
        pos_cols = qpos_adr[:, None] + np.arange(3)
        n, nb = robot.morph.n, len(bonds)
        # Per voxel, its incident bonds (the per-step maps are loops in vsr_mj/physics/kernels/control.py, in an
        # order that does not depend on the batch).
        incident = [np.flatnonzero((bonds[:, 0] == i) | (bonds[:, 1] == i)) for i in range(n)]
        padded = np.full((n, max(len(x) for x in incident)), nb)
        for i, x in enumerate(incident):
            padded[i, : len(x)] = x
        assert m.ntendon == (0 if robot.kernel else nb * per_bond) and m.nu == 0
        return cls(
            body_ids=ids,
            qpos_adr=qpos_adr,
            dof_adr=dof_adr,
            pos_cols=pos_cols,
            vel_cols=dof_adr[:, None] + np.arange(3),
            bond_cols_i=pos_cols[bonds[:, 0]],
            bond_cols_j=pos_cols[bonds[:, 1]],
            tendon_i=np.repeat(bonds[:, 0], per_bond),
            tendon_j=np.repeat(bonds[:, 1], per_bond),
            lateral2=np.zeros(nb) if robot.kernel else np.tile([t.lateral2_m2 for t in robot.bond_tendons], nb),
            incident=padded,
            inv_degree=1.0 / np.array([len(x) for x in incident], dtype=np.float64),
            rest_key=m.key("rest").id,
        )


class Robot:
    """A compiled robot: the MjModel, its MjSpec, its `VoxelIndex`, controls map and sensing.

    Arrays over a batch of simulations are (P, ...). The voxel order is the morphology's.
    """

    def __init__(
        self,
        morph: Morphology,
        physics: PhysicsConfig | None = None,
        sim: SimConfig | None = None,
        gravity: tuple[float, float, float] = DEFAULT_GRAVITY,
        terrain=None,
    ):
        self.morph = morph
        self.terrain = terrain  # a vsr_mj.physics.terrain.Terrain, or None for the flat floor
        # The one conversion: a PhysicsConfig or SimConfig is checked when it is made.
        self.physics = to_object(physics if physics is not None else PhysicsConfig(), PhysicsConfig)
        self.sim = to_object(sim if sim is not None else SimConfig(), SimConfig)
        self.constants = constants(self.physics)
        self.s0 = self.physics.side_m
        self.kernel = self.physics.bond_layout == "kernel"  # bonds by `kernels.beam`, no tendons
        self.bond_tendons: list[BondTendon]
        if self.kernel:
            self.site_offset_m, self.bond_tendons = 0.0, []
            self.beam_k, self.beam_c = beam_coefficients(self.physics)
        else:
            self.site_offset_m, self.bond_tendons = bond_layout(self.physics)
        self.tendons_per_bond = len(self.bond_tendons)
        self.controls_per_bond = 1 if self.kernel else self.tendons_per_bond
        self.bonds = morph.bonds()  # (n_bond, 3): i, j, axis
        # Compile what the MJCF export writes (MuJoCo saves 6 significant digits), so that the
        # in-memory model and an exported file simulate bit for bit alike.
        self.xml = self._xml(gravity)
        self.spec = mujoco.MjSpec.from_string(self.xml)
        self.model = self.spec.compile()
        self.index = VoxelIndex.of(self)
        self.body_ids, self.qpos_adr, self.dof_adr = self.index.body_ids, self.index.qpos_adr, self.index.dof_adr
        self.rest_key = self.index.rest_key
        self._tendon_form: Robot | None = None
        self.tables = Tables.of([self])  # what the per-step kernels read of this body (T = 1, body 0)

    @property
    def n_controls(self) -> int:
        """The number of controls: tendon rest lengths, or (kernel bonds) bond rest distances."""
        return len(self.bonds) * self.controls_per_bond

    def tendon_form(self) -> Robot:
        """This robot with tendon bonds: itself, or for kernel bonds the same robot with `beam` tendons."""
        if not self.kernel:
            return self
        if self._tendon_form is None:
            physics = dataclasses.replace(self.physics, bond_layout="beam")
            self._tendon_form = Robot(self.morph, physics, self.sim, tuple(self.model.opt.gravity), self.terrain)
        return self._tendon_form

    # ------------------------------------------------------------------ building
    def _xml(self, gravity) -> str:
        """The MJCF text of `_build_spec(gravity)`, written once a process for each body, config,
        gravity and ground: MuJoCo compiles a spec to write it (5 ms on the flat floor, 50 ms with
        a terrain's height field), and a run, a replay or a test builds the same robot many times.
        The key holds everything the spec is made of (`_build_spec` reads nothing else)."""
        t = self.terrain
        key = hashlib.sha256(
            repr((self.morph.name, self.morph.voxels.shape, self.morph.voxels.dtype.str, self.physics, self.sim)).encode()
            + repr((tuple(float(g) for g in gravity), t)).encode()
            + self.morph.voxels.tobytes()
            + (b"" if t is None else repr((t.heights.shape, t.heights.dtype.str)).encode() + t.heights.tobytes())
        ).digest()
        return _XML.get(key, lambda: self._build_spec(gravity).to_xml())

    def _build_spec(self, gravity) -> mujoco.MjSpec:
        s0, p = self.s0, self.constants
        spec = arena.spec(f"vsr_{self.morph.name}", self.sim, self.physics, p, gravity, self.terrain)
        mids = site_offsets(self.site_offset_m)
        ext = np.array(self.morph.extent)
        origin = -0.5 * (ext - 1) * s0  # centre the robot over x = 0, y = 0
        mass = p.voxel_mass_kg
        inertia = mass * s0**2 / 6.0  # a solid cube about its centre
        used_axes: list[set[int]] = [set() for _ in range(self.morph.n)]
        for i, j, axis in self.bonds:
            used_axes[i].add(int(axis))
            used_axes[j].add(int(axis))
        for idx, v in enumerate(self.morph.voxels):
            name = voxel_name(v)
            pos = origin + v * s0
            pos[2] = (v[2] + 0.5) * s0  # bottom layer resting on the floor
            body = spec.worldbody.add_body(name=name, pos=pos.tolist())
            body.explicitinertial = True
            body.mass, body.inertia, body.ipos = mass, [inertia] * 3, [0.0, 0.0, 0.0]
            body.add_freejoint(name=f"{name}_free")
            shape = self.physics.collision_shape
            body.add_geom(
                name=f"{name}_{shape}",
                type=mujoco.mjtGeom.mjGEOM_BOX if shape == "box" else mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[s0 / 2] * 3 if shape == "box" else [s0 / 2, 0.0, 0.0],
                friction=[self.physics.friction, 0.005, 0.0001],
                solref=list(p.contact_solref),
                material="voxel",
            )
            if any(t.qi < 0 for t in self.bond_tendons):
                body.add_site(name=f"{name}_c", pos=[0.0, 0.0, 0.0], size=[s0 * 0.04], group=4)
            for axis in sorted(used_axes[idx]) if self.bond_tendons else ():  # only the sites its tendons use
                for q in range(4):
                    body.add_site(  # group 4: not drawn by default
                        name=f"{name}_e{axis}{q}", pos=mids[axis, q].tolist(), size=[s0 * 0.04], group=4
                    )
        for i, j in sorted(self.morph.touching_pairs()):
            spec.add_exclude(bodyname1=voxel_name(self.morph.voxels[i]), bodyname2=voxel_name(self.morph.voxels[j]))
        for i, j, axis in self.bonds:
            ni, nj = voxel_name(self.morph.voxels[i]), voxel_name(self.morph.voxels[j])
            for t, bt in enumerate(self.bond_tendons):
                tname = f"bond_{ni[6:]}__{nj[6:]}_{t}"
                rest = float(np.sqrt(s0**2 + bt.lateral2_m2))  # its bond at the rest distance s0
                tendon = spec.add_tendon(
                    name=tname,
                    stiffness=[bt.stiffness_n_m, 0.0, 0.0],  # a linear spring
                    springlength=[rest, rest],
                    damping=[bt.damping_n_s_m, 0, 0],
                    group=4,
                    width=s0 * 0.02,
                )
                tendon.wrap_site(f"{ni}_c" if bt.qi < 0 else f"{ni}_e{axis}{bt.qi}")
                tendon.wrap_site(f"{nj}_c" if bt.qj < 0 else f"{nj}_e{axis}{bt.qj}")
        spec.add_key(name="rest", qpos=self._initial_qpos(spec).tolist())
        return spec

    def _initial_qpos(self, spec: mujoco.MjSpec) -> np.ndarray:
        qpos = []
        for v in self.morph.voxels:
            body = spec.body(voxel_name(v))
            qpos += list(body.pos) + [1.0, 0.0, 0.0, 0.0]
        return np.array(qpos)

    # ------------------------------------------------------------------ control
    @property
    def n(self) -> int:
        """Number of voxels (the robot's control inputs)."""
        return self.morph.n

    def controls(self, sides: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The controls (tendon rest lengths, or kernel bonds' rest distances) for target voxel sides.

        Args:
            sides: (P, n) target sides, m.
            out: optional (P, n_controls) array to write into.

        Returns:
            (P, n_controls) rest lengths; the T controls of bond b (`controls_per_bond`) are
            columns Tb..Tb+T-1, each sqrt(L^2 + l^2) for the bond's rest distance L =
            (s_i + s_j) / 2 and the tendon's fixed lateral site spacing l (l = 0: a kernel bond's L).
        """
        if out is None:
            out = np.empty((sides.shape[0], self.n_controls))
        ix = self.index
        return kernels.controls(np.asarray(sides, dtype=np.float64), ix.tendon_i, ix.tendon_j, ix.lateral2, out)

    # ------------------------------------------------------------------ sensing
    def centres(self, qpos: np.ndarray) -> np.ndarray:
        """Voxel centre positions (P, nq) -> (P, n, 3), m (world frame)."""
        return qpos[:, self.index.pos_cols]

    def velocities(self, qvel: np.ndarray) -> np.ndarray:
        """Linear velocity of each voxel's centre (P, nv) -> (P, n, 3), m/s (world frame)."""
        return qvel[:, self.index.vel_cols]

    def com(self, qpos: np.ndarray) -> np.ndarray:
        """Centre of mass (voxels have equal mass): (P, nq) -> (P, 3), m."""
        return self.centres(qpos).mean(axis=1)

    def sensed_sides(self, qpos: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Each voxel's side measured from the state: mean distance to its face neighbours.

        Args:
            qpos: (P, nq).
            out: optional (P, n) array to write into.

        Returns:
            (P, n) sides, m.
        """
        if out is None:
            out = np.empty((len(qpos), self.n))
        return self.tables.sensed_sides(qpos, np.zeros(len(qpos), dtype=np.int64), out)

    @property
    def control_period_s(self) -> float:
        """The time between control steps: `sim.timestep_s` times `sim.substeps` (the one place)."""
        return self.sim.timestep_s * self.sim.substeps

    def sensor(self, nsim: int, period_s: float | None = None) -> VoxelSensor:
        """A stateful reader of (side, |v|, |a|) per voxel for `nsim` simulations."""
        return VoxelSensor(self, nsim, self.control_period_s if period_s is None else period_s)

    # ------------------------------------------------------------------ state
    def rest_qpos(self) -> np.ndarray:
        """The keyframe `rest`'s qpos, (nq,)."""
        return self.model.key_qpos[self.rest_key].copy()

    def rest_lengths(self) -> np.ndarray:
        """The controls with every voxel at s0 (the tendons' `springlength` as built), (n_controls,)."""
        return self.controls(np.full((1, self.n), self.s0))[0]

    def lattice_offsets(self) -> np.ndarray:
        """Rest voxel positions relative to their mean, (n, 3), m."""
        c = self.morph.voxels * self.s0
        return c - c.mean(axis=0)

    # ------------------------------------------------------------------ export
    def to_xml(self) -> str:
        """The robot and arena as an MJCF string: the text `self.model` was compiled from, with its
        tendon bonds (for kernel bonds, those of `tendon_form`: a file that runs in a bare MuJoCo)."""
        return self.tendon_form().xml

    def export(self, path: str | os.PathLike) -> Path:
        """Write the MJCF atomically to `path` and return it."""
        return records.write_text(Path(path), self.to_xml())


class VoxelSensor:
    """Reads each voxel's (sensed side, |v|, |a|) from a batch's state, one control step at a time.

    The acceleration is the change of the centre's velocity since the previous read divided by
    the control period; it is 0 at the first read after `reset`. It reads the robot's body, or
    after `use` each simulation's body of a `vsr_mj.physics.group.BodyGroup`.
    """

    def __init__(self, robot: Robot, nsim: int, period_s: float):
        self.robot = robot
        self.period_s = period_s
        self._prev = np.zeros((nsim, robot.n, 3))
        self._out = np.zeros((nsim, robot.n, 3))
        self._fresh = np.ones(nsim, dtype=bool)
        self.tables, self.body = robot.tables, np.zeros(nsim, dtype=np.int64)

    def use(self, tables: Tables, body: np.ndarray) -> None:
        """Read simulation p as body body[p] of `tables` (a `BodyGroup`'s) from now on, until `use(robot.tables, zeros)`."""
        self.tables = tables
        self.body[: len(body)] = body

    def reset(self, ids=None) -> None:
        """Forget the previous velocity of simulations `ids` (all by default)."""
        if ids is None:
            self._fresh[:] = True
        else:
            self._fresh[ids] = True

    def read(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Sense the current state of the first P simulations.

        Args:
            qpos: (P, nq); qvel: (P, nv), P <= nsim.

        Returns:
            (P, n, 3): sensed side (m), speed (m/s), acceleration norm (m/s^2) per voxel; a view
            of a buffer that the next call overwrites.
        """
        t = self.tables
        P = qpos.shape[0]
        return kernels.senses(
            qpos,
            qvel,
            t.cols_i,
            t.cols_j,
            t.n_bonds,
            t.incident,
            t.inv_degree,
            self.body[:P],
            self.robot.index.vel_cols,
            self._prev[:P],
            self._fresh[:P],
            1.0 / self.period_s,
            self._out[:P],
        )
