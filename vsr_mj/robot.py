"""The robot: a voxel morphology built as an MjModel, the sides-to-controls map, and sensing.

Physical model
--------------
Each voxel is one body with a free joint, a box geom of side s0 and mass rho*s0^3 (1 kg by
default). Each pair of face-adjacent voxels (a *bond*) is held by spatial tendons between sites
on the two voxels, each a spring (MuJoCo's tendon `stiffness` and `springlength`) whose rest
length is the control: `vsr_mj.simulation` writes it per simulation every control step (the
Batch's `tendon_lengthspring`), so there are no actuators (MuJoCo's actuation stage, a fifth of
a step, is skipped: `benchmarks/step_cost.py`). The sites sit at the 4 lateral corners (+-h, +-h) of each voxel's cross-section normal to
the bond axis (and, for the `beam` layout's axis tendon, at the centres).

A Voxelyze bond is an Euler-Bernoulli beam of length s0 and square section s0^2: stretch
EA/L = E s0, shear 12EI/L^3 = E s0, bending 4EI/L = E s0^3/3, coupling 6EI/L^2 = E s0^2/2,
torsion GJ/L with J = s0^4/6. A tendon of stiffness k and unit direction n contributes
k g g^T to the bond's 6x6 stiffness, g = (n, r x n), r its site on the far voxel
(`bond_stiffness` sums them; tests check the figures below).

- `bond_layout: beam` (default): h = s0/sqrt 3, which makes every offset tendon's bending
  stiffness a third of its stretch, as the beam's is. Four families: the 8 face diagonals (an X
  on each side face), the 4 space diagonals through the axis, the 4 straight edge tendons and
  one weak axis tendon between the centres; their stiffnesses solve stretch, shear and torsion
  exactly and give the beam's bending (95 %) and coupling. 17 tendons per bond.
- `bond_layout: beam13`: the `beam` without its edge tendons (13 per bond): the face and space
  diagonals and the axis tendon solve stretch, shear and torsion exactly at the offset h
  (0.54 s0) where the axis tendon keeps 0.05 E s0; bending is then 87 % of `beam`'s (83 % of the
  beam's), which no h fixes with these families. A MuJoCo step costs about 0.8x `beam`'s, but
  the legged robots miss the parity targets with it (`benchmarks/parity_levers.py`).
- `bond_layout: x8`: h = s0/2, the 8 face diagonals alone at 45 degrees, k = E s0/4 each:
  stretch and the cantilever compliance (tip deflection under a tip load) exactly, shear 50 %,
  bending 75 %, torsion 5x. Fewer tendons, but legs and overhangs sway too easily: the biped and
  tripod travel 0.55-0.8x Voxelyze's distances with it (`benchmarks/parity_levers.py`).

Damping: the bond's axial damper is Voxelyze's, c_axial = zeta sqrt(m E s0) (224 N s/m at
zeta = 1; Voxelyze's convention: 0.71 of critical for a bonded pair of reduced mass m/2), and so
is its shear damper. `x8` damps every tendon in proportion to its stiffness (c = tau k), so
every mode of the bond is damped like its stretch. Voxelyze damps each beam mode with
zeta sqrt(k_mode m) instead, so bending far less; `beam` follows it as far as tendons can: the
space diagonals carry the shear damping, the face diagonals the torsion's (zeta sqrt(GJ/L I)/2),
the axis tendon the rest of the axial damping, the edges none, which damps bending 1.6x
Voxelyze's (2x with c = tau k: a tendon at offset h damps bending h^2 times its axial share).
With `bond_damper: strain_rate` the damper resists the rate of (length - rest length), as
Voxelyze's does: MuJoCo damps the tendon's actual velocity, so the controls add
tau_t d(rest_t)/dt (tau_t = c_t / k_t) to each tendon's rest length (`kernels.rest_rate`), which
gives the force k (rest - length) - c (d length/dt - d rest/dt). A one-step side change then
kicks the neighbours by about c_axial * delta(rest distance) / m whatever the timestep.

The floor (`physics.floor: centre`, the default) is not a MuJoCo contact: it is Voxelyze's floor
rule written as a force at each voxel's centre, applied every step by `vsr_mj.simulation`; the
floor geom only draws. With `floor: mujoco` the voxel geoms collide with the floor, with
MuJoCo's solref (timeconst, dampratio): dampratio the floor damping ratio and
timeconst = 1 / (dampratio * omega_c), omega_c = sqrt(ratio * E s0 / m).

Global damping (Voxelyze's damping of each voxel against the world) is MuJoCo's viscosity:
a box moving in a medium of viscosity mu feels -3 pi mu s0 v (and -pi mu s0^3 omega), so
mu = 2 zeta_g sqrt(E s0 m) / (3 pi s0) gives each voxel Voxelyze's -zeta_g 2 sqrt(m E s0) v.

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
of its two voxels' sides; its tendons' rest lengths are sqrt(L^2 + l^2) for that distance L and
each tendon's fixed lateral site spacing l. The robot senses, per voxel: its side, measured as the mean
distance between its centre and the centres of its face neighbours (for uniform sides this is the
side itself; it is what the body's shape is, not what was commanded), and the linear velocity and
acceleration of its centre (the acceleration as the change of velocity over one control period).

Voxels touching in the lattice (sharing a face, an edge or a corner) are excluded from colliding
with each other: their boxes meet by construction and the bonds keep them apart. Any other two
voxels of a robot collide (MuJoCo contacts); with `floor: mujoco` every voxel also collides with
the floor.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import os
from pathlib import Path

import mujoco
import numpy as np

from vsr_mj import kernels
from vsr_mj.config import ConfigError, PhysicsConfig, SimConfig, to_object, validate
from vsr_mj.morphology import Morphology

MODELS_DIR = Path(str(importlib.resources.files("vsr_mj.models")))  # models/ in a checkout
ARENA_XML = MODELS_DIR / "arena.xml"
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
FLOORS = ("centre", "mujoco")
FLOOR_DEPTHS = ("commanded", "measured", "rest")
BOND_DAMPERS = ("strain_rate", "length_rate")
BOND_LAYOUTS = ("x8", "beam", "beam13")


@dataclasses.dataclass(frozen=True)
class BondParameters:
    """Per-tendon constants derived from the physics config (SI units)."""

    contact_solref: tuple[float, float]  # (timeconst s, dampratio) of MuJoCo voxel contacts
    viscosity_pa_s: float  # MuJoCo opt.viscosity for global damping
    voxel_mass_kg: float
    floor_stiffness_n_m: float  # centre floor: normal force per metre of penetration
    floor_damping_n_s_m: float  # centre floor: normal damper


def bond_parameters(physics: PhysicsConfig) -> BondParameters:
    """Derive tendon stiffness, damping and contact constants from E, s0, rho and the zetas.

    See the module docstring for the derivation.
    """
    physics = to_object(physics, PhysicsConfig)
    validate_physics(physics)
    s0 = physics.side_m
    mass = physics.density_kg_m3 * s0**3
    k_stretch = physics.youngs_modulus_pa * s0  # E A / L with A = s0^2, L = s0
    critical = math.sqrt(mass * k_stretch)  # Voxelyze's sqrt(m E s0)
    k_floor = physics.contact_stiffness_ratio * k_stretch
    omega_c = math.sqrt(k_floor / mass)
    timeconst = 1.0 / (physics.floor_damping_ratio * omega_c)
    viscosity = 2.0 * physics.global_damping_ratio * critical / (3.0 * math.pi * s0)
    return BondParameters(
        contact_solref=(timeconst, physics.floor_damping_ratio),
        viscosity_pa_s=viscosity,
        voxel_mass_kg=mass,
        floor_stiffness_n_m=k_floor,
        floor_damping_n_s_m=physics.floor_damping_ratio * 2.0 * critical,
    )


def validate_physics(physics: PhysicsConfig) -> None:
    """Raise ConfigError naming the `physics.*` key whose value is impossible."""
    validate(physics, PhysicsConfig, "physics.")
    for key, choices in (
        ("collision_shape", _SHAPES),
        ("bond_layout", BOND_LAYOUTS),
        ("floor", FLOORS),
        ("floor_depth", FLOOR_DEPTHS),
        ("bond_damper", BOND_DAMPERS),
    ):
        if getattr(physics, key) not in choices:
            raise ConfigError(f"physics.{key}: {getattr(physics, key)!r} is not one of {', '.join(choices)}")


def validate_sim(sim: SimConfig) -> None:
    """Raise ConfigError naming the `sim.*` key whose value is impossible."""
    validate(sim, SimConfig, "sim.")
    if sim.integrator not in _INTEGRATORS:
        raise ConfigError(f"sim.integrator: unknown integrator {sim.integrator!r}; choose one of {', '.join(_INTEGRATORS)}")
    for key, table in (("solver", _SOLVERS), ("cone", _CONES), ("jacobian", _JACOBIANS)):
        if getattr(sim, key) not in table:
            raise ConfigError(f"sim.{key}: {getattr(sim, key)!r} is not one of {', '.join(table)}")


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


_CORNERS = [(1, 1), (1, -1), (-1, 1), (-1, -1)]  # lateral signs (sb, sc) of corner q


def _bond_site_pairs(family: str = "face") -> list[tuple[int, int]]:
    """(site on i, site on j) pairs of a bond, as indices into `_edge_midpoints`' 4 corners.

    Corner q has lateral signs (sb, sc) = [(+,+), (+,-), (-,+), (-,-)][q].
    `face`: the 8 face diagonals: on the side face b = +h the X joins (+,+)-(+,-) both ways, and
    likewise on the faces b = -h, c = +h, c = -h. `space`: the 4 diagonals through the bond's
    axis, each corner to the opposite one. `edge`: the 4 straight tendons, each corner to itself.
    """
    idx = {s: q for q, s in enumerate(_CORNERS)}
    if family == "space":
        return [(q, idx[(-sb, -sc)]) for q, (sb, sc) in enumerate(_CORNERS)]
    if family == "edge":
        return [(q, q) for q in range(4)]
    pairs = []
    for sb in (1, -1):  # faces b = +-h: the diagonals change c
        pairs += [(idx[(sb, 1)], idx[(sb, -1)]), (idx[(sb, -1)], idx[(sb, 1)])]
    for sc in (1, -1):  # faces c = +-h: the diagonals change b
        pairs += [(idx[(1, sc)], idx[(-1, sc)]), (idx[(-1, sc)], idx[(1, sc)])]
    return pairs


def _family_stiffness(family: str, h: float, s0: float) -> np.ndarray:
    """(6, 6) stiffness of a rest bond along x from a family's tendons, each of stiffness 1.

    `axis` is the one tendon between the two voxels' centres (stretch only).
    """
    if family == "axis":
        k = np.zeros((6, 6))
        k[0, 0] = 1.0
        return k
    mids = _edge_midpoints(h)[0]
    k = np.zeros((6, 6))
    for qi, qj in _bond_site_pairs(family):
        a, r = mids[qi], mids[qj]
        b = r + np.array([s0, 0.0, 0.0])
        n = (b - a) / np.linalg.norm(b - a)
        g = np.concatenate([n, np.cross(r, n)])
        k += np.outer(g, g)
    return k


@dataclasses.dataclass(frozen=True)
class BondTendon:
    """One tendon of a bond's layout: its sites on the two voxels, in the bond frame."""

    family: str  # face, space, edge or axis
    qi: int  # corner index of its site on voxel i (`_edge_midpoints`); -1: the voxel's centre
    qj: int
    lateral2_m2: float  # squared lateral distance between its two sites
    stiffness_n_m: float
    damping_n_s_m: float


# Stretch stiffness of the `beam` layout's axis tendon, per E s0: small, it carries damping.
_AXIS_STIFFNESS = 0.05


def _solve_families(fams, h: float, s0: float, targets) -> dict[str, float]:
    """Stiffness of each of three tendon families (each tendon alike) for (stretch, shear, torsion)."""
    unit = {f: _family_stiffness(f, h, s0) for f in fams}
    a = np.array([[unit[f][0, 0], unit[f][2, 2], unit[f][3, 3]] for f in fams]).T
    return dict(zip(fams, (float(k) for k in np.linalg.solve(a, targets))))


def _bisect(f, lo: float, hi: float, iterations: int = 60) -> float:
    """The root of f in [lo, hi] (f changes sign there), by bisection: deterministic to the bit."""
    flo = f(lo)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if (f(mid) > 0) == (flo > 0):
            lo, flo = mid, f(mid)
        else:
            hi = mid
    return 0.5 * (lo + hi)


def bond_layout(physics: PhysicsConfig) -> tuple[float, list[BondTendon]]:
    """The tendons of one bond: (lateral site offset h in m, the tendons).

    `x8`: the 8 face diagonals at h = s0/2, k = E s0/4 each, damping c = tau k with the axial
    damper zeta sqrt(m E s0) (module docstring).

    `beam`: sites at h = s0/sqrt 3, where every offset tendon's bending stiffness is a third of
    its stretch, as the beam's is. Stiffness: a weak axis tendon between the centres (0.05 E s0)
    and the face, space and edge families solve stretch = E s0, shear = 12 E I / L^3 = E s0 and
    torsion = G J / L (G = E / 2(1 + nu), J = s0^4/6, Voxelyze's); bending 4EI/L and the
    coupling 6EI/L^2 then match to 5 %. Damping follows Voxelyze's bond damper mode by mode
    (axial and shear zeta sqrt(m E s0), torsion zeta sqrt(G J/L I)/2) as far as tendons can: the
    space diagonals carry the shear damping, the face diagonals the torsion's, the axis tendon
    the rest of the axial damping, the edges none; bending is then damped 1.6x Voxelyze's
    (a tendon at offset h damps bending h^2 times its axial share), not 2x as with c = tau k.
    """
    physics = to_object(physics, PhysicsConfig)
    s0, e = physics.side_m, physics.youngs_modulus_pa
    mass = physics.density_kg_m3 * s0**3
    c_axial = physics.link_damping_ratio * math.sqrt(mass * e * s0)  # Voxelyze's sqrt(m E s0)
    if physics.bond_layout == "x8":
        h = s0 / 2.0
        stiff, damp = {"face": e * s0 / 4.0}, {"face": c_axial / 4.0}
    else:
        g_j_l = e / (2.0 * (1.0 + physics.poisson_ratio)) * s0**4 / 6.0 / s0
        k_axis = _AXIS_STIFFNESS * e * s0
        if physics.bond_layout == "beam":
            h = s0 / math.sqrt(3.0)
            fams = ("face", "space", "edge")
            stiff = _solve_families(fams, h, s0, [e * s0 - k_axis, e * s0, g_j_l])
        else:  # beam13: no edges; the offset h is where the axis tendon's share is k_axis
            fams = ("face", "space", "axis")
            targets = [e * s0, e * s0, g_j_l]
            h = s0 * _bisect(lambda x: _solve_families(fams, x * s0, s0, targets)["axis"] - k_axis, 0.4, 0.9)
            stiff = _solve_families(fams, h, s0, targets)
        unit = {f: _family_stiffness(f, h, s0) for f in ("face", "space", "edge", "axis")}
        stiff["axis"] = k_axis
        inertia = mass * s0**2 / 6.0
        c_torsion = 0.5 * physics.link_damping_ratio * math.sqrt(g_j_l * inertia)
        b = np.array([[unit[f][2, 2], unit[f][3, 3]] for f in ("face", "space")]).T
        c_face, c_space = np.linalg.solve(b, [c_axial, c_torsion])
        c_rest = c_axial - c_face * unit["face"][0, 0] - c_space * unit["space"][0, 0]
        damp = {"face": c_face, "space": c_space, "edge": 0.0, "axis": c_rest}
        damp = {f: damp[f] for f in stiff}
        if min(damp.values()) < 0:
            raise ConfigError(f"physics: the beam layout cannot realise this damping ({damp})")
    lateral2 = {"face": (2 * h) ** 2, "space": 2 * (2 * h) ** 2, "edge": 0.0, "axis": 0.0}
    tendons = []
    for f, k in stiff.items():
        pairs = [(-1, -1)] if f == "axis" else _bond_site_pairs(f)
        tendons += [BondTendon(f, qi, qj, lateral2[f], float(k), float(damp[f])) for qi, qj in pairs]
    return h, tendons


def bond_stiffness(physics: PhysicsConfig, damping: bool = False) -> np.ndarray:
    """The 6x6 stiffness of a rest bond along x, for the far voxel's (u, omega) about its centre.

    Args:
        damping: return the damping matrix instead (N s/m, ...).

    Returns:
        (6, 6) array in SI units (N/m, N, N m/rad), rows/cols (ux, uy, uz, wx, wy, wz).
    """
    physics = to_object(physics, PhysicsConfig)
    h, tendons = bond_layout(physics)
    by_family: dict[str, float] = {}
    for t in tendons:  # a family's tendons share one value
        by_family[t.family] = t.damping_n_s_m if damping else t.stiffness_n_m
    return sum(v * _family_stiffness(f, h, physics.side_m) for f, v in by_family.items())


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
        terrain=None,
    ):
        self.morph = morph
        self.terrain = terrain  # a vsr_mj.terrain.Terrain, or None for the flat floor
        self.physics = to_object(physics if physics is not None else PhysicsConfig(), PhysicsConfig)
        self.sim = to_object(sim if sim is not None else SimConfig(), SimConfig)
        validate_sim(self.sim)
        self.params = bond_parameters(self.physics)
        self.s0 = self.physics.side_m
        self.site_offset_m, self.bond_tendons = bond_layout(self.physics)
        self.tendons_per_bond = len(self.bond_tendons)
        self.bonds = morph.bonds()  # (n_bond, 3): i, j, axis
        # (nu,) squared lateral site spacing of each tendon: its rest length is sqrt(L^2 + this)
        self._lateral2 = np.tile([t.lateral2_m2 for t in self.bond_tendons], len(self.bonds))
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
        if self.physics.floor == "centre":  # vsr_mj.simulation applies the floor's force
            floor.contype = floor.conaffinity = 0
        if self.terrain is not None:
            self._add_terrain(spec, floor)

        mids = _edge_midpoints(self.site_offset_m)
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
            if any(t.qi < 0 for t in self.bond_tendons):
                body.add_site(name=f"{name}_c", pos=[0.0, 0.0, 0.0], size=[s0 * 0.04], group=4)
            for axis in sorted(used_axes[idx]):  # only the sites its bonds use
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

    def _add_terrain(self, spec: mujoco.MjSpec, floor) -> None:
        """The terrain as a MuJoCo height field in place of the floor plane (which stays, hidden).

        MuJoCo stores elevations normalised to [0, 1] times size[2] above the geom's z, so the
        geom sits at the lowest height and size[2] spans to the highest; rows run along +y.
        With `floor: mujoco` the voxels collide with it; with `centre` it only draws.
        """
        t = self.terrain
        x_min, x_max, y_min, y_max = t.extent
        lo, hi = float(t.heights.min()), float(t.heights.max())
        span = max(hi - lo, 1e-6)
        nrow, ncol = t.heights.shape
        spec.add_hfield(
            name="terrain",
            size=[0.5 * (x_max - x_min), 0.5 * (y_max - y_min), span, 0.5 * self.s0],
            nrow=nrow,
            ncol=ncol,
            userdata=((t.heights - lo) / span).ravel().tolist(),
        )
        # The floor's 1 cm checks, stretched over the height field: one texture repeat is 2 x 2 checks.
        tile = 2.0 * 0.01
        spec.add_texture(
            name="terrain",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            width=64,
            height=64,
            rgb1=[0.80, 0.72, 0.56],
            rgb2=[0.52, 0.46, 0.36],
        )
        spec.add_material(name="terrain", textures=["", "terrain"], texrepeat=[(x_max - x_min) / tile, (y_max - y_min) / tile])
        ground = spec.worldbody.add_geom(
            name="terrain",
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname="terrain",
            pos=[0.5 * (x_min + x_max), 0.5 * (y_min + y_max), lo],
            material="terrain",
            friction=list(floor.friction),
            solref=list(floor.solref),
        )
        if self.physics.floor == "centre":
            ground.contype = ground.conaffinity = 0
        floor.contype = floor.conaffinity = 0
        floor.rgba = [0.0, 0.0, 0.0, 0.0]
        floor.material = ""
        camera = spec.camera("track")  # higher and steeper than on flat ground: hills in front hide less
        camera.pos = [0.0, -0.13, 0.08]
        camera.alt.xyaxes = [1.0, 0.0, 0.0, 0.0, 0.6, 1.0]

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
        self._tendon_i = np.repeat(self.bonds[:, 0], self.tendons_per_bond)
        self._tendon_j = np.repeat(self.bonds[:, 1], self.tendons_per_bond)
        # Per voxel, its incident bonds, padded with a bond index `nb` that reads a zero column.
        incident = [np.flatnonzero((self.bonds[:, 0] == i) | (self.bonds[:, 1] == i)) for i in range(n)]
        width = max(len(x) for x in incident)
        self._incident = np.full((n, width), nb)
        for i, x in enumerate(incident):
            self._incident[i, : len(x)] = x
        self._inv_degree = 1.0 / np.array([len(x) for x in incident], dtype=np.float64)
        assert m.ntendon == nb * self.tendons_per_bond and m.nu == 0
        self.rest_key = m.key("rest").id

    # ------------------------------------------------------------------ control
    @property
    def n(self) -> int:
        """Number of voxels (the robot's control inputs)."""
        return self.morph.n

    def controls(self, sides: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The controls (tendon rest lengths) for target voxel sides.

        Args:
            sides: (P, n) target sides, m.
            out: optional (P, ntendon) array to write into.

        Returns:
            (P, ntendon) rest lengths; the T tendons of bond b (`tendons_per_bond`) are columns
            Tb..Tb+T-1, each sqrt(L^2 + l^2) for the bond's rest distance L = (s_i + s_j) / 2
            and the tendon's fixed lateral site spacing l.
        """
        if out is None:
            out = np.empty((sides.shape[0], self.model.ntendon))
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
        return kernels.sensed_sides(qpos, self._bond_cols_i, self._bond_cols_j, self._incident, self._inv_degree, out)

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
        """The tendons' rest lengths with every voxel at s0 (the model's `springlength` as built), (ntendon,)."""
        return self.controls(np.full((1, self.n), self.s0))[0]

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
        from vsr_mj import records

        return records.write_text(Path(path), self.to_xml())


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
            qpos,
            qvel,
            r._bond_cols_i,
            r._bond_cols_j,
            r._incident,
            r._inv_degree,
            r._vel_cols,
            self._prev[:P],
            self._fresh[:P],
            1.0 / self.period_s,
            self._out[:P],
        )
