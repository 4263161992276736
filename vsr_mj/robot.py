"""The robot: a voxel morphology built as an MjModel, the sides-to-controls map, and sensing.

Physical model
--------------
Each voxel is one body with a free joint, a box geom of side s0 and mass rho*s0^3 (1 kg by
default). Its 12 edge midpoints carry sites. Each pair of face-adjacent voxels (a *bond*) is held
by 8 spatial tendons: on each of the 4 side faces of the bond, the two diagonals of the rectangle
spanned by the two voxels' edge midpoints parallel to the bond axis (an X per side face). Each
tendon is driven by a `position` actuator whose control is the tendon's rest length.

Why this layout: for a bond of centre distance L = s0 with sites at lateral offsets +-s0/2, the
8 diagonals (45 degrees, unit vectors (1, 0, +-1)/sqrt 2 in the bond frame), each of stiffness k,
give the bond a 6x6 stiffness whose entries, in units of k, are: stretch 4, shear 2, bending 1
(times s0^2), the shear-bending coupling 1 (times s0), torsion 1 (times s0^2); by symmetry no other
couplings. A Voxelyze bond is an Euler-Bernoulli beam of length s0 and square section s0^2:
stretch EA/L = E s0, shear 12EI/L^3 = E s0, bending 4EI/L = E s0^3/3, coupling 6EI/L^2 = E s0^2/2.
Choosing k = E s0 / 4 matches the stretch exactly and the cantilever compliance (tip deflection
under a tip load, the mode a leg or an overhang loads) exactly; bending alone is 75 %, shear alone
50 % of the beam's and torsion is stiffer (`bond_stiffness` computes the matrix; a test checks it).

Damping is stiffness-proportional (Rayleigh): every tendon has damping c = tau * k with
tau = 2 zeta / omega, omega = sqrt(K_stretch / m_red) the stretch frequency of a bonded pair
(reduced mass m/2), so the bond's stretch mode has exactly the link damping ratio zeta (1 by
default) and stiffer modes are damped more.

The floor contact has MuJoCo's solref (timeconst, dampratio) with dampratio the floor damping
ratio and timeconst = 1 / (dampratio * omega_c), omega_c = sqrt(ratio * E s0 / m): a voxel rests on
the floor as on one bond (penetration about g / omega_c^2, 2 % of a side by default).

Global damping (Voxelyze's damping of each voxel against the world) is MuJoCo's viscosity:
a box moving in a medium of viscosity mu feels -3 pi mu s0 v (and -pi mu s0^3 omega), so
mu = 2 zeta_g sqrt(E s0 m) / (3 pi s0) gives each voxel's translation the ratio zeta_g against a
bond's stiffness.

Integrator
----------
The default is MuJoCo's `euler` (semi-implicit; the tendon damping is explicit). Its stability
limit is set by that explicit damping of the stiffest bond modes: about 1 ms for the built-ins
(0.9-1.1 ms from the linearised step, 1.0-1.4 ms in closed loop; 3.5-3.9 ms without damping),
7x the paper's 0.14 ms; `benchmarks/stability.py` measures it. `implicitfast` and `implicit` are
not used: they restrict the implicit damping matrix to the sparsity of the mass matrix (MuJoCo's
documentation says so), which keeps each voxel's own block of a bond's damping and drops the
coupling between the two voxels, since every voxel is its own kinematic tree. The bond then
damps each voxel's absolute motion, like a drag against the world: a falling 2-voxel bar
accelerates at 9.59 m/s^2 instead of g and spins, while `euler` and `discrete` give exactly g;
`test_sensed_speed_and_acceleration` checks.

Control and sensing
-------------------
The robot's input is one target side per voxel (m). A bond's rest centre distance is the mean
of its two voxels' sides; its tendons' rest lengths are sqrt(L^2 + s0^2) for that distance L
(the lateral site offset is fixed). The robot senses, per voxel: its side, measured as the mean
distance between its centre and the centres of its face neighbours (for uniform sides this is the
side itself; it is what the body's shape is, not what was commanded), and the linear velocity and
acceleration of its centre (the acceleration as the change of velocity over one control period).

Voxels touching in the lattice (sharing a face, an edge or a corner) are excluded from colliding
with each other: their boxes meet by construction and the bonds keep them apart. Any other two
voxels of a robot collide, and every voxel collides with the floor.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from vsr_mj import kernels
from vsr_mj.config import ConfigError, PhysicsConfig, SimConfig, to_object
from vsr_mj.morphology import Morphology

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
ARENA_XML = MODELS_DIR / "arena.xml"
TENDONS_PER_BOND = 8
DEFAULT_GRAVITY = (0.0, 0.0, -9.8)  # m/s^2, the paper's norm

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
if hasattr(mujoco.mjtIntegrator, "mjINT_DISCRETE"):
    _INTEGRATORS["discrete"] = mujoco.mjtIntegrator.mjINT_DISCRETE
_SOLVERS = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG, "pgs": mujoco.mjtSolver.mjSOL_PGS}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
_JACOBIANS = {"auto": mujoco.mjtJacobian.mjJAC_AUTO, "dense": mujoco.mjtJacobian.mjJAC_DENSE, "sparse": mujoco.mjtJacobian.mjJAC_SPARSE}
_SHAPES = ("box", "sphere")


@dataclasses.dataclass(frozen=True)
class BondParameters:
    """Per-tendon constants derived from the physics config (SI units)."""

    stiffness_n_m: float  # k of one tendon
    damping_n_s_m: float  # c = tau k of one tendon
    site_offset_m: float  # lateral offset of the sites from the bond axis (s0 / 2)
    contact_solref: tuple[float, float]  # (timeconst s, dampratio) of voxel contacts
    viscosity_pa_s: float  # MuJoCo opt.viscosity for global damping
    voxel_mass_kg: float


def bond_parameters(physics: PhysicsConfig) -> BondParameters:
    """Derive tendon stiffness, damping and contact constants from E, s0, rho and the zetas.

    See the module docstring for the derivation.
    """
    physics = to_object(physics, PhysicsConfig)
    validate_physics(physics)
    s0 = physics.side_m
    mass = physics.density_kg_m3 * s0**3
    k_stretch = physics.youngs_modulus_pa * s0  # E A / L with A = s0^2, L = s0
    k_tendon = k_stretch / 4.0  # 8 tendons at 45 degrees: stretch stiffness 8 k cos^2 45 = 4 k
    omega = math.sqrt(k_stretch / (mass / 2.0))
    tau = 2.0 * physics.link_damping_ratio / omega
    omega_c = math.sqrt(physics.contact_stiffness_ratio * k_stretch / mass)
    timeconst = 1.0 / (physics.floor_damping_ratio * omega_c)
    viscosity = 2.0 * physics.global_damping_ratio * math.sqrt(k_stretch * mass) / (3.0 * math.pi * s0)
    return BondParameters(
        stiffness_n_m=k_tendon,
        damping_n_s_m=tau * k_tendon,
        site_offset_m=s0 / 2.0,
        contact_solref=(timeconst, physics.floor_damping_ratio),
        viscosity_pa_s=viscosity,
        voxel_mass_kg=mass,
    )


def validate_physics(physics: PhysicsConfig) -> None:
    """Raise ConfigError naming the `physics.*` key whose value is impossible."""
    for key in ("side_m", "density_kg_m3", "youngs_modulus_pa", "floor_damping_ratio", "contact_stiffness_ratio"):
        _require(f"physics.{key}", getattr(physics, key), lambda v: v > 0, "must be > 0")
    for key in ("friction", "link_damping_ratio", "global_damping_ratio"):
        _require(f"physics.{key}", getattr(physics, key), lambda v: v >= 0, "must be >= 0")
    if physics.collision_shape not in _SHAPES:
        raise ConfigError(f"physics.collision_shape: {physics.collision_shape!r} is not one of {', '.join(_SHAPES)}")


def validate_sim(sim: SimConfig) -> None:
    """Raise ConfigError naming the `sim.*` key whose value is impossible."""
    _require("sim.timestep_s", sim.timestep_s, lambda v: v > 0, "must be > 0 (seconds)")
    _require("sim.n_sim", sim.n_sim, lambda v: v >= 1, "must be >= 1")
    _require("sim.substeps", sim.substeps, lambda v: v >= 1, "must be >= 1")
    _require("sim.solver_iterations", sim.solver_iterations, lambda v: v >= 1, "must be >= 1")
    if sim.integrator not in _INTEGRATORS:
        raise ConfigError(f"sim.integrator: unknown integrator {sim.integrator!r}; choose one of {', '.join(_INTEGRATORS)}")
    for key, table in (("solver", _SOLVERS), ("cone", _CONES), ("jacobian", _JACOBIANS)):
        if getattr(sim, key) not in table:
            raise ConfigError(f"sim.{key}: {getattr(sim, key)!r} is not one of {', '.join(table)}")
    _require("sim.solver_tolerance", sim.solver_tolerance, lambda v: v >= 0, "must be >= 0")
    if sim.nthread is not None and sim.nthread < 1:
        raise ConfigError(f"sim.nthread: must be >= 1 or null (all usable cores), got {sim.nthread}")


def _require(key: str, value, ok, what: str) -> None:
    if value is None or not math.isfinite(value) or not ok(value):
        raise ConfigError(f"{key}: {what}, got {value!r}")


def voxel_name(coord) -> str:
    """MJCF body name of the voxel at lattice coordinate (x, y, z)."""
    x, y, z = (int(c) for c in coord)
    return f"voxel_{x}_{y}_{z}"


def _edge_midpoints(h: float) -> np.ndarray:
    """(3, 4, 3): for each axis, the 4 midpoints of the cube edges parallel to it (offsets +-h)."""
    out = np.zeros((3, 4, 3))
    for axis in range(3):
        b, c = [a for a in range(3) if a != axis]
        for q, (sb, sc) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)]):
            out[axis, q, b] = sb * h
            out[axis, q, c] = sc * h
    return out


def _bond_site_pairs() -> list[tuple[int, int]]:
    """The 8 (site on i, site on j) pairs of a bond, as indices into `_edge_midpoints`' 4 corners.

    Corner q has lateral signs (sb, sc) = [(+,+), (+,-), (-,+), (-,-)][q]. On the side face
    b = +h the X joins (+,+)-(+,-) both ways, and likewise on the faces b = -h, c = +h, c = -h.
    """
    signs = [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    idx = {s: q for q, s in enumerate(signs)}
    pairs = []
    for sb in (1, -1):  # faces b = +-h: the diagonals change c
        pairs += [(idx[(sb, 1)], idx[(sb, -1)]), (idx[(sb, -1)], idx[(sb, 1)])]
    for sc in (1, -1):  # faces c = +-h: the diagonals change b
        pairs += [(idx[(1, sc)], idx[(-1, sc)]), (idx[(-1, sc)], idx[(1, sc)])]
    return pairs


def bond_stiffness(physics: PhysicsConfig) -> np.ndarray:
    """The 6x6 stiffness of a rest bond along x, for the far voxel's (u, omega) about its centre.

    Returns:
        (6, 6) array in SI units (N/m, N, N m/rad), rows/cols (ux, uy, uz, wx, wy, wz).
    """
    p = bond_parameters(physics)
    s0 = to_object(physics, PhysicsConfig).side_m
    mids = _edge_midpoints(p.site_offset_m)[0]
    k = np.zeros((6, 6))
    for qi, qj in _bond_site_pairs():
        a, r = mids[qi], mids[qj]
        b = r + np.array([s0, 0.0, 0.0])
        n = (b - a) / np.linalg.norm(b - a)
        g = np.concatenate([n, np.cross(r, n)])
        k += p.stiffness_n_m * np.outer(g, g)
    return k


class Robot:
    """A compiled robot: the MjModel, its MjSpec, index maps, controls map and sensing.

    Arrays over a batch of simulations are (P, ...). The voxel order is the morphology's.
    """

    def __init__(
        self,
        morph: Morphology,
        physics: PhysicsConfig | None = None,
        sim: SimConfig | None = None,
        gravity: tuple[float, float, float] = DEFAULT_GRAVITY,
    ):
        self.morph = morph
        self.physics = to_object(physics if physics is not None else PhysicsConfig(), PhysicsConfig)
        self.sim = to_object(sim if sim is not None else SimConfig(), SimConfig)
        validate_sim(self.sim)
        self.params = bond_parameters(self.physics)
        self.s0 = self.physics.side_m
        self._lateral2 = (2.0 * self.params.site_offset_m) ** 2  # squared lateral site spacing
        self.bonds = morph.bonds()  # (n_bond, 3): i, j, axis
        # Compile what the MJCF export writes (MuJoCo saves 6 significant digits), so that the
        # in-memory model and an exported file simulate bit for bit alike.
        self.xml = self._build_spec(gravity).to_xml()
        self.spec = mujoco.MjSpec.from_string(self.xml)
        self.model = self.spec.compile()
        self._index_maps()

    # ------------------------------------------------------------------ building
    def _build_spec(self, gravity) -> mujoco.MjSpec:
        s0, p = self.s0, self.params
        spec = mujoco.MjSpec.from_file(str(ARENA_XML))
        spec.modelname = f"vsr_{self.morph.name}"
        opt = spec.option
        opt.timestep = self.sim.timestep_s
        opt.integrator = _INTEGRATORS[self.sim.integrator]
        opt.iterations = self.sim.solver_iterations
        opt.tolerance = self.sim.solver_tolerance
        opt.solver = _SOLVERS[self.sim.solver]
        opt.cone = _CONES[self.sim.cone]
        opt.jacobian = _JACOBIANS[self.sim.jacobian]
        opt.gravity = list(gravity)
        opt.viscosity = p.viscosity_pa_s
        floor = spec.geom("floor")
        floor.friction = [self.physics.friction, 0.005, 0.0001]
        floor.solref = list(p.contact_solref)

        mids = _edge_midpoints(p.site_offset_m)
        ext = np.array(self.morph.extent)
        origin = -0.5 * (ext - 1) * s0  # centre the robot over x = 0, y = 0
        mass = p.voxel_mass_kg
        inertia = mass * s0**2 / 6.0  # a solid cube about its centre
        used_axes = [set() for _ in range(self.morph.n)]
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
            for axis in sorted(used_axes[idx]):  # only the sites its bonds use
                for q in range(4):
                    body.add_site(  # group 4: not drawn by default
                        name=f"{name}_e{axis}{q}", pos=mids[axis, q].tolist(), size=[s0 * 0.04], group=4
                    )
        for i, j in sorted(self.morph.touching_pairs()):
            spec.add_exclude(
                bodyname1=voxel_name(self.morph.voxels[i]), bodyname2=voxel_name(self.morph.voxels[j])
            )
        kp, kv = p.stiffness_n_m, p.damping_n_s_m
        rest = self._rest_length(np.full((1, len(self.bonds)), s0))[0]
        for b, (i, j, axis) in enumerate(self.bonds):
            ni, nj = voxel_name(self.morph.voxels[i]), voxel_name(self.morph.voxels[j])
            for t, (qi, qj) in enumerate(_bond_site_pairs()):
                tname = f"bond_{ni[6:]}__{nj[6:]}_{t}"
                tendon = spec.add_tendon(name=tname, damping=[kv, 0, 0], group=4, width=s0 * 0.02)
                tendon.wrap_site(f"{ni}_e{axis}{qi}")
                tendon.wrap_site(f"{nj}_e{axis}{qj}")
                act = spec.add_actuator(name=tname, target=tname, trntype=mujoco.mjtTrn.mjTRN_TENDON)
                act.set_to_position(kp=kp)
                act.ctrllimited = False
                act.ctrlrange = [0.0, 0.0]
        spec.add_key(
            name="rest",
            qpos=self._initial_qpos(spec).tolist(),
            ctrl=np.repeat(rest, TENDONS_PER_BOND).tolist(),
        )
        return spec

    def _initial_qpos(self, spec: mujoco.MjSpec) -> np.ndarray:
        qpos = []
        for v in self.morph.voxels:
            body = spec.body(voxel_name(v))
            qpos += list(body.pos) + [1.0, 0.0, 0.0, 0.0]
        return np.array(qpos)

    def _index_maps(self) -> None:
        m = self.model
        ids = [m.body(voxel_name(v)).id for v in self.morph.voxels]
        self.body_ids = np.array(ids)
        self.qpos_adr = np.array([m.jnt_qposadr[m.body_jntadr[b]] for b in ids])
        self.dof_adr = np.array([m.jnt_dofadr[m.body_jntadr[b]] for b in ids])
        # (n, 3) column indices of each voxel's centre in qpos and linear velocity in qvel
        self._pos_cols = self.qpos_adr[:, None] + np.arange(3)
        self._vel_cols = self.dof_adr[:, None] + np.arange(3)
        self._bond_cols_i = self._pos_cols[self.bonds[:, 0]]  # (nb, 3) qpos columns of bond ends
        self._bond_cols_j = self._pos_cols[self.bonds[:, 1]]
        n, nb = self.morph.n, len(self.bonds)
        # Per tendon, the two voxels whose mean side sets its bond's rest distance (the per-step
        # maps are loops in vsr_mj/kernels.py, in an order that does not depend on the batch).
        self._tendon_i = np.repeat(self.bonds[:, 0], TENDONS_PER_BOND)
        self._tendon_j = np.repeat(self.bonds[:, 1], TENDONS_PER_BOND)
        # Per voxel, its incident bonds, padded with a bond index `nb` that reads a zero column.
        incident = [np.flatnonzero((self.bonds[:, 0] == i) | (self.bonds[:, 1] == i)) for i in range(n)]
        width = max(len(x) for x in incident)
        self._incident = np.full((n, width), nb)
        for i, x in enumerate(incident):
            self._incident[i, : len(x)] = x
        self._inv_degree = 1.0 / np.array([len(x) for x in incident], dtype=np.float64)
        assert m.nu == nb * TENDONS_PER_BOND
        self.rest_key = m.key("rest").id

    # ------------------------------------------------------------------ control
    @property
    def n(self) -> int:
        """Number of voxels (the robot's control inputs)."""
        return self.morph.n

    def _rest_length(self, distance: np.ndarray) -> np.ndarray:
        """Tendon rest length for bond centre distances (P, nb) -> (P, nb)."""
        return np.sqrt(distance**2 + self._lateral2)

    def controls(self, sides: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Actuator controls (tendon rest lengths) for target voxel sides.

        Args:
            sides: (P, n) target sides, m.
            out: optional (P, nu) array to write into.

        Returns:
            (P, nu) controls; the 8 tendons of bond b are columns 8b..8b+7, each
            sqrt(L^2 + s0^2) for the bond's rest distance L = (s_i + s_j) / 2.
        """
        if out is None:
            out = np.empty((sides.shape[0], self.model.nu))
        return kernels.controls(np.asarray(sides, dtype=np.float64), self._tendon_i, self._tendon_j, self._lateral2, out)

    # ------------------------------------------------------------------ sensing
    def centres(self, qpos: np.ndarray) -> np.ndarray:
        """Voxel centre positions (P, nq) -> (P, n, 3), m (world frame)."""
        return qpos[:, self._pos_cols]

    def velocities(self, qvel: np.ndarray) -> np.ndarray:
        """Linear velocity of each voxel's centre (P, nv) -> (P, n, 3), m/s (world frame)."""
        return qvel[:, self._vel_cols]

    def com(self, qpos: np.ndarray) -> np.ndarray:
        """Centre of mass (voxels have equal mass): (P, nq) -> (P, 3), m."""
        return self.centres(qpos).mean(axis=1)

    def sensed_sides(self, qpos: np.ndarray) -> np.ndarray:
        """Each voxel's side measured from the state: mean distance to its face neighbours.

        Args:
            qpos: (P, nq).

        Returns:
            (P, n) sides, m.
        """
        out = np.empty((len(qpos), self.n))
        return kernels.sensed_sides(qpos, self._bond_cols_i, self._bond_cols_j, self._incident, self._inv_degree, out)

    def sensor(self, nsim: int, period_s: float | None = None) -> "VoxelSensor":
        """A stateful reader of (side, |v|, |a|) per voxel for `nsim` simulations."""
        if period_s is None:
            period_s = self.sim.timestep_s * self.sim.substeps
        return VoxelSensor(self, nsim, period_s)

    # ------------------------------------------------------------------ state
    def rest_qpos(self) -> np.ndarray:
        """The keyframe `rest`'s qpos, (nq,)."""
        return self.model.key_qpos[self.rest_key].copy()

    def rest_ctrl(self) -> np.ndarray:
        """The keyframe `rest`'s controls (every voxel at s0), (nu,)."""
        return self.model.key_ctrl[self.rest_key].copy()

    def lattice_offsets(self) -> np.ndarray:
        """Rest voxel positions relative to their mean, (n, 3), m."""
        c = self.morph.voxels * self.s0
        return c - c.mean(axis=0)

    # ------------------------------------------------------------------ export
    def to_xml(self) -> str:
        """The compiled robot and arena as an MJCF string (the text `self.model` was compiled from)."""
        return self.xml

    def export(self, path: str | os.PathLike) -> Path:
        """Write the MJCF atomically to `path` and return it."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        text = self.to_xml()
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path


class VoxelSensor:
    """Reads each voxel's (sensed side, |v|, |a|) from a batch's state, one control step at a time.

    The acceleration is the change of the centre's velocity since the previous read divided by
    the control period; it is 0 at the first read after `reset`.
    """

    def __init__(self, robot: Robot, nsim: int, period_s: float):
        self.robot = robot
        self.period_s = period_s
        self._prev = np.zeros((nsim, robot.n, 3))
        self._out = np.zeros((nsim, robot.n, 3))
        self._fresh = np.ones(nsim, dtype=bool)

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
        r = self.robot
        P = qpos.shape[0]
        return kernels.senses(
            qpos, qvel, r._bond_cols_i, r._bond_cols_j, r._incident, r._inv_degree, r._vel_cols,
            self._prev[:P], self._fresh[:P], 1.0 / self.period_s, self._out[:P],
        )
