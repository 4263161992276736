"""The bonds and constants of the physical model, derived from `physics` (plain numpy, no MuJoCo).

Each voxel is one rigid body of side s0 and mass rho s0^3 (1 kg by default). Each pair of
face-adjacent voxels (a *bond*) is Voxelyze's Euler-Bernoulli beam: by default (`bond_layout:
kernel`) the beam itself, computed each step by a compiled kernel; or its tendon form, spatial
tendons between sites on the two voxels, each a spring whose rest length is the control
(`vsr_mj.body.robot` builds them, `vsr_mj.physics.simulation` sets the rest lengths; MJCF export writes them).
The sites sit at the 4 lateral corners (+-h, +-h) of each voxel's cross-section normal to the bond
axis (and, for the axis tendon, at the centres).

A Voxelyze bond is an Euler-Bernoulli beam of length s0 and square section s0^2: stretch
EA/L = E s0, shear 12EI/L^3 = E s0, bending 4EI/L = E s0^3/3, coupling 6EI/L^2 = E s0^2/2,
torsion GJ/L with J = s0^4/6. A tendon of stiffness k and unit direction n contributes
k g g^T to the bond's 6x6 stiffness, g = (n, r x n), r its site on the far voxel
(`bond_matrices` sums them; tests/test_physics.py checks the figures below).

- `bond_layout: beam` (the tendon form of the default): h = s0/sqrt 3, which makes every offset tendon's bending
  stiffness a third of its stretch, as the beam's is. Four families: the 8 face diagonals (an X
  on each side face), the 4 space diagonals through the axis, the 4 straight edge tendons and
  one weak axis tendon between the centres; their stiffnesses solve stretch, shear and torsion
  exactly and give the beam's bending (95 %) and coupling. 17 tendons per bond.
- `bond_layout: beam13`: the `beam` without its edge tendons (13 per bond): the face and space
  diagonals and the axis tendon solve stretch, shear and torsion exactly at the offset h
  (0.54 s0) where the axis tendon keeps 0.05 E s0; bending is then 87 % of `beam`'s (83 % of the
  beam's), which no h fixes with these families (its speed and parity:
  docs/benchmarks-history.md, "Physics levers").
- `bond_layout: x8`: h = s0/2, the 8 face diagonals alone at 45 degrees, k = E s0/4 each:
  stretch and the cantilever compliance (tip deflection under a tip load) exactly, shear 50 %,
  bending 75 %, torsion 5x (legs and overhangs sway too easily: docs/benchmarks-history.md, "Physics levers").
- `bond_layout: kernel` (default): no tendons. Each bond is Voxelyze's beam itself (`beam_coefficients`),
  its forces and moments computed each MuJoCo step by `kernels.beam` from the two voxels' poses
  and velocities and applied at their centres, damped mode by mode as Voxelyze damps (forces
  zeta sqrt(k m), moments zeta sqrt(k I)/2). Its tendon form (MJCF export) is `beam`'s. Its
  frame is Voxelyze's (`bond_frame: switching`): the lower voxel's within about 1 degree of
  relative rotation, else the centre line's (`kernels.bond_frame_switch`).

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

`constants`: global damping (Voxelyze's damping of each voxel against the world) gives each voxel
Voxelyze's -zeta_g 2 sqrt(m E s0) v. With kernel bonds `kernels.beam` applies it, and damps each
voxel's angular momentum as Voxelyze's `EulerStep` does, by (1 - beta dt) per step with
beta = zeta_a 2 sqrt(I E s0^3) / I (`angular_damping_ratio` zeta_a; Voxelyze's is ten times its
global damping ratio, 0.1: beta = 109.5 /s); MuJoCo's viscosity is then 0. With tendon bonds it is
MuJoCo's viscosity: a box moving in a medium of viscosity mu feels -3 pi mu s0 v (and
-pi mu s0^3 omega, a rotation damped at 4 zeta_g sqrt(E s0 / m) = 8.9 /s, the `physical`
preset's zeta_a = 2 zeta_g / sqrt 6), so mu = 2 zeta_g sqrt(E s0 m) / (3 pi s0).
The centre floor's normal spring is ratio E s0 with damper zeta 2 sqrt(m E s0) (its force law:
`kernels.floor_before`); MuJoCo's contacts (`floor: mujoco`, and voxel against voxel) get the
solref (timeconst, dampratio) with dampratio the floor damping ratio and
timeconst = 1 / (dampratio * omega_c), omega_c = sqrt(ratio * E s0 / m).
"""

from __future__ import annotations

import dataclasses
import math
from typing import cast

import numpy as np

from vsr_mj.config import ConfigError, PhysicsConfig


@dataclasses.dataclass(frozen=True)
class Constants:
    """The voxel, global-damping and floor constants of a physics config (SI units); the bonds: `bond_layout`."""

    contact_solref: tuple[float, float]  # (timeconst s, dampratio) of MuJoCo voxel contacts
    viscosity_pa_s: float  # MuJoCo opt.viscosity for global damping (tendon bonds; 0 with kernel bonds)
    global_damping_n_s_m: float  # kernel bonds (`global_damping_model: kernel`): each voxel's drag against the world, -c v
    angular_damping_per_s: float  # kernel bonds: beta, each voxel's angular momentum kept (1 - beta dt) per step
    voxel_inertia_kg_m2: float  # m s0^2 / 6
    voxel_mass_kg: float
    floor_stiffness_n_m: float  # centre floor: normal force per metre of penetration
    floor_damping_n_s_m: float  # centre floor: normal damper


def constants(physics: PhysicsConfig) -> Constants:
    """The mass, viscosity and floor constants from E, s0, rho and the zetas (module docstring)."""
    s0 = physics.side_m
    mass = physics.density_kg_m3 * s0**3
    k_stretch = physics.youngs_modulus_pa * s0  # E A / L with A = s0^2, L = s0
    critical = math.sqrt(mass * k_stretch)  # Voxelyze's sqrt(m E s0)
    k_floor = physics.contact_stiffness_ratio * k_stretch
    omega_c = math.sqrt(k_floor / mass)
    timeconst = 1.0 / (physics.floor_damping_ratio * omega_c)
    viscosity = 2.0 * physics.global_damping_ratio * critical / (3.0 * math.pi * s0)
    inertia = mass * s0**2 / 6.0
    drag = physics.bond_layout == "kernel" and physics.global_damping_model == "kernel"  # the kernel damps against the world
    return Constants(
        contact_solref=(timeconst, physics.floor_damping_ratio),
        viscosity_pa_s=0.0 if drag else viscosity,
        global_damping_n_s_m=2.0 * physics.global_damping_ratio * critical if drag else 0.0,
        angular_damping_per_s=physics.angular_damping_ratio * 2.0 * math.sqrt(inertia * physics.youngs_modulus_pa * s0**3) / inertia,
        voxel_inertia_kg_m2=inertia,
        voxel_mass_kg=mass,
        floor_stiffness_n_m=k_floor,
        floor_damping_n_s_m=physics.floor_damping_ratio * 2.0 * critical,
    )


def site_offsets(h: float) -> np.ndarray:
    """(3, 4, 3): for each bond axis, the 4 lateral site offsets (+-h, +-h) across it, m.

    Corner q has lateral signs `_CORNERS[q]`; at `beam`'s h = s0/sqrt 3 > s0/2 they lie outside the cube.
    """
    out = np.zeros((3, 4, 3))
    for axis in range(3):
        b, c = [a for a in range(3) if a != axis]
        for q, (sb, sc) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)]):
            out[axis, q, b] = sb * h
            out[axis, q, c] = sc * h
    return out


_CORNERS = [(1, 1), (1, -1), (-1, 1), (-1, -1)]  # lateral signs (sb, sc) of corner q


def _bond_site_pairs(family: str = "face") -> list[tuple[int, int]]:
    """(site on i, site on j) pairs of a bond, as indices into `site_offsets`' 4 corners.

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
    mids = site_offsets(h)[0]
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
    qi: int  # corner index of its site on voxel i (`site_offsets`); -1: the voxel's centre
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
    layout = "beam" if physics.bond_layout == "kernel" else physics.bond_layout  # a kernel's tendon form
    s0, e = physics.side_m, physics.youngs_modulus_pa
    mass = physics.density_kg_m3 * s0**3
    c_axial = physics.link_damping_ratio * math.sqrt(mass * e * s0)  # Voxelyze's sqrt(m E s0)
    if layout == "x8":
        h = s0 / 2.0
        stiff, damp = {"face": e * s0 / 4.0}, {"face": c_axial / 4.0}
    else:
        g_j_l = e / (2.0 * (1.0 + physics.poisson_ratio)) * s0**4 / 6.0 / s0
        k_axis = _AXIS_STIFFNESS * e * s0
        if layout == "beam":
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


def bond_matrices(physics: PhysicsConfig) -> tuple[np.ndarray, np.ndarray]:
    """The 6x6 stiffness and damping of a rest bond along x, for the far voxel's (u, omega) about its centre.

    Returns:
        (stiffness, damping): (6, 6) arrays in SI units (N/m, N, N m/rad; N s/m, ...), rows and
        columns (ux, uy, uz, wx, wy, wz).
    """
    h, tendons = bond_layout(physics)
    stiff: dict[str, float] = {}
    damp: dict[str, float] = {}
    for t in tendons:  # a family's tendons share one value
        stiff[t.family], damp[t.family] = t.stiffness_n_m, t.damping_n_s_m
    unit = {f: _family_stiffness(f, h, physics.side_m) for f in stiff}
    stiffness = cast(np.ndarray, sum(v * unit[f] for f, v in stiff.items()))  # sum() of arrays: an array
    damping = cast(np.ndarray, sum(v * unit[f] for f, v in damp.items()))
    return stiffness, damping


def beam_coefficients(physics: PhysicsConfig) -> tuple[np.ndarray, np.ndarray]:
    """The constants of `bond_layout: kernel` (`kernels.beam`): Voxelyze's beam and its damping.

    A square section s0^2 of length s0: I = s0^4/12, J = s0^4/6, G = E / 2(1 + nu). Damping as
    Voxelyze's bond (`CVX_Bond::UpdateConstants`, `AddDampForces`): each force term
    zeta sqrt(k m) (sqrt(b2 m s0/2) for the coupling, m s0/2 the voxel's first moment), each
    moment term zeta sqrt(k I)/2 (I = m s0^2/6).

    Returns:
        k: (5,) (a1, a2, b1, b2, b3) = (EA/L, GJ/L, 12EI/L^3, 6EI/L^2, 2EI/L).
        c: (6,) (ca1, ca2, cb1, cb2 in forces, cb2 in moments, cb3).
    """
    s0, e, zeta = physics.side_m, physics.youngs_modulus_pa, physics.link_damping_ratio
    g = e / (2.0 * (1.0 + physics.poisson_ratio))
    i_sec, j_sec = s0**4 / 12.0, s0**4 / 6.0
    a1, a2 = e * s0**2 / s0, g * j_sec / s0
    b1, b2, b3 = 12.0 * e * i_sec / s0**3, 6.0 * e * i_sec / s0**2, 2.0 * e * i_sec / s0
    m = physics.density_kg_m3 * s0**3
    first, inertia = m * s0 / 2.0, m * s0**2 / 6.0
    k = np.array([a1, a2, b1, b2, b3])
    c = zeta * np.array(
        [
            math.sqrt(a1 * m),
            0.5 * math.sqrt(a2 * inertia),
            math.sqrt(b1 * m),
            math.sqrt(b2 * first),
            0.5 * math.sqrt(b2 * first),
            0.5 * math.sqrt(b3 * inertia),
        ]
    )
    return k, c


def beam_matrices(physics: PhysicsConfig) -> tuple[np.ndarray, np.ndarray]:
    """The 6x6 stiffness and damping of a rest `beam` bond along x for the far voxel (near voxel fixed).

    The closed form of `beam_coefficients`, in `bond_matrices`' layout (ux, uy, uz, wx, wy, wz).
    """
    k, c = beam_coefficients(physics)

    def matrix(a1, a2, b1, b2f, b2m, b3):
        out = np.diag([a1, b1, b1, a2, 2.0 * b3, 2.0 * b3])
        out[1, 5], out[5, 1] = -b2f, -b2m  # uy with wz: the force's and the moment's coupling
        out[2, 4], out[4, 2] = b2f, b2m
        return out

    return matrix(k[0], k[1], k[2], k[3], k[3], k[4]), matrix(*c)
