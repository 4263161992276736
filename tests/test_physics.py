"""The bonds and constants of vsr_mj/physics/bonds.py: the beam each bond layout realises, and the damping it carries."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import at_rest

from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot
from vsr_mj.config import PhysicsConfig
from vsr_mj.physics import kernels
from vsr_mj.physics.bonds import beam_matrices, bond_matrices, constants

S0 = 0.01


def _no_other_couplings(k, scale):
    off = k - np.diag(np.diag(k))
    off[2, 4] = off[4, 2] = off[1, 5] = off[5, 1] = 0.0
    return np.abs(off).max() < 1e-9 * scale


def test_beam_bond_matches_voxelyzes_beam():
    k = bond_matrices(PhysicsConfig())[0]  # the default layout, `beam`
    e, e_s0 = 5e6, 5e6 * S0
    assert k[0, 0] == pytest.approx(e_s0)  # stretch: E A / L
    assert k[2, 2] == pytest.approx(e_s0) and k[1, 1] == pytest.approx(e_s0)  # shear 12 E I / L^3
    assert k[2, 4] == pytest.approx(e * S0**2 / 2)  # coupling 6 E I / L^2
    assert k[4, 4] == pytest.approx(e * S0**3 / 3, rel=0.05)  # bending 4 E I / L
    assert k[3, 3] == pytest.approx(e / 2.7 * S0**3 / 6)  # torsion G J / L, nu = 0.35
    assert _no_other_couplings(k, e_s0) and np.all(np.linalg.eigvalsh(k) > 0)
    # Damped as Voxelyze's bond: axial and shear sqrt(m E s0); bending less than c = tau k would.
    c = bond_matrices(PhysicsConfig())[1]
    critical = np.sqrt(1.0 * e_s0)
    assert c[0, 0] == pytest.approx(critical) and c[2, 2] == pytest.approx(critical)
    assert c[4, 4] < 0.85 * critical / e_s0 * k[4, 4]
    assert _no_other_couplings(c, critical) and np.all(np.linalg.eigvalsh(c) > 0)


def test_beam13_bond_drops_the_edges_and_keeps_all_but_bending():
    beam, k = bond_matrices(PhysicsConfig())[0], bond_matrices(PhysicsConfig(bond_layout="beam13"))[0]
    r = Robot(morphology.builtin("worm"), PhysicsConfig(bond_layout="beam13"))
    assert r.tendons_per_bond == 13 and {t.family for t in r.bond_tendons} == {"face", "space", "axis"}
    for i in (0, 1, 2, 3):  # stretch, shear, torsion exactly as the beam's
        assert k[i, i] == pytest.approx(beam[i, i], rel=1e-9)
    assert k[2, 4] == pytest.approx(beam[2, 4], rel=1e-9)  # the coupling too
    assert k[4, 4] == pytest.approx(0.873 * beam[4, 4], rel=0.01)  # bending: what 13 tendons leave
    assert _no_other_couplings(k, 5e6 * S0) and np.all(np.linalg.eigvalsh(k) > 0)
    c = bond_matrices(PhysicsConfig(bond_layout="beam13"))[1]
    assert c[0, 0] == pytest.approx(np.sqrt(5e6 * S0)) and np.all(np.linalg.eigvalsh(c) > 0)


def test_x8_bond_matches_the_beams_stretch_and_cantilever():
    k = bond_matrices(PhysicsConfig(bond_layout="x8"))[0]
    e_s0 = 5e6 * S0
    assert k[0, 0] == pytest.approx(e_s0)  # stretch: E A / L
    sub = k[np.ix_([2, 4], [2, 4])]  # (shear z, rotation about y) of the far voxel
    cantilever = np.linalg.inv(sub)[0, 0]
    assert cantilever == pytest.approx(4.0 / e_s0)  # L^3 / (3 E I) for a square section
    assert _no_other_couplings(k, e_s0)
    assert np.all(np.diag(k) > 0)  # every relative motion is resisted


def _bar_above_the_floor(**physics):
    """A two-voxel bar along x, 5 cm up in zero gravity, stepped through `Simulation` (its sides held at s0)."""
    r = Robot(morphology.from_voxels([[0, 0, 0], [1, 0, 0]], name="bar"), PhysicsConfig(**physics), gravity=(0.0, 0.0, 0.0))
    sim = at_rest(r)
    sim.qpos[0, r.index.pos_cols[:, 2]] += 0.05
    return r, sim


def _step(r, sim, steps: int) -> None:
    for _ in range(steps):
        sim.set_sides(np.full((1, r.n), r.s0))
        sim.step()


@pytest.mark.parametrize("layout", ["kernel", "beam"])
def test_global_damping_slows_a_free_body_as_voxelyzes_damping_of_each_voxel(layout):
    """In free fall without gravity each voxel feels -zeta_g 2 sqrt(m E s0) v: the kernel's drag, or MuJoCo's viscosity."""
    r, sim = _bar_above_the_floor(global_damping_ratio=0.05, bond_layout=layout)
    v0 = 0.1
    sim.qvel[0, r.index.vel_cols[:, 0]] = v0  # the whole bar moves along x: the bonds stay at rest
    steps = 200
    _step(r, sim, steps)
    k = constants(r.physics)
    c = 0.05 * 2.0 * np.sqrt(k.voxel_mass_kg * 5e6 * S0)
    expected = v0 * (1.0 - c / k.voxel_mass_kg * r.model.opt.timestep) ** steps  # semi-implicit Euler
    assert sim.qvel[0, r.index.vel_cols[:, 0]] == pytest.approx(np.full(2, expected), rel=1e-3)
    assert expected < 0.95 * v0  # the damping is felt
    assert r.model.opt.viscosity == (0.0 if layout == "kernel" else pytest.approx(k.viscosity_pa_s))


def test_the_angular_damping_is_voxelyzes_109_per_second():
    """Voxelyze's EulerStep keeps 1 - 10 zeta_g (2 sqrt(I E L^3) / I) dt of a voxel's angular momentum per step."""
    p = PhysicsConfig()
    inertia = 1.0 * S0**2 / 6.0  # 1 kg, 1 cm: Voxelyze's m L^2 / 6
    engine = 10 * 0.01 * 2.0 * np.sqrt(inertia * 5e6 * S0**3) / inertia  # 10 * SlowDampZ * _inertiaInv * _2xSqIxExSxSxS
    assert constants(p).angular_damping_per_s == pytest.approx(engine, rel=1e-12) and engine == pytest.approx(109.54, abs=0.01)
    assert p.angular_damping_ratio == 10 * p.global_damping_ratio


@pytest.mark.parametrize("zeta", [0.1, 0.5, 0.0])
def test_a_lone_spinning_voxel_loses_angular_momentum_at_the_engines_rate_and_no_faster(zeta):
    """Each voxel of a bar spinning about its own axis (no bond strained) keeps exactly 1 - beta dt per step."""
    r, sim = _bar_above_the_floor(angular_damping_ratio=zeta)
    w = r.dof_adr + 3  # each voxel's angular velocity about x (its body frame is the world's at rest)
    sim.qvel[0, w] = 5.0
    beta = constants(r.physics).angular_damping_per_s
    keep = 1.0 - beta * r.model.opt.timestep
    prev = sim.qvel[0, w].copy()
    for _ in range(50):
        _step(r, sim, 1)
        now = sim.qvel[0, w].copy()
        assert now / prev == pytest.approx(np.full(2, keep), rel=1e-12, abs=0)
        prev = now
    assert prev[0] == pytest.approx(5.0 * keep**50, rel=1e-10)
    if zeta:
        assert prev[0] < 0.99 * 5.0
    assert np.abs(sim.qvel[0, r.index.vel_cols]).max() < 1e-12  # a spin in place: no drift


def _bent_bar_wrench(bond_frame: str, tip: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's (force on the far voxel, moments on both) for a bar whose far voxel sits at `tip` x s0, turned by `rotation`."""
    r = _bar_kernel(bond_frame=bond_frame)
    q = r.rest_qpos()[None].copy()
    a0, a = r.qpos_adr[0], r.qpos_adr[1]
    q[0, a : a + 3] = q[0, a0 : a0 + 3] + S0 * tip
    angle = np.linalg.norm(rotation)
    if angle > 0:
        mujoco.mju_axisAngle2Quat(q[0, a + 3 : a + 7], rotation / angle, angle)
    v = np.zeros((1, r.model.nv))
    force, xfrc = np.zeros((1, r.n, 3)), np.zeros((1, r.model.nbody, 6))
    world = np.array([0.0, 0.0, 1.4e-4, S0**2 / 6, bond_frame == "switching"])
    t = r.tables
    kernels.beam(
        q, v, r.qpos_adr, r.dof_adr, r.body_ids, t.bonds, t.n_bonds, np.zeros(1, dtype=np.int64), np.full((1, 1), S0), np.zeros((1, 1)),
        r.beam_k, r.beam_c, world, np.ones((1, 1), dtype=np.int8), np.zeros_like(force), force, xfrc, True,
    )  # fmt: skip
    return force[0, 1], xfrc[0, r.body_ids[0], 3:], xfrc[0, r.body_ids[1], 3:]


def test_a_bond_bent_past_the_threshold_gives_the_forces_of_the_centre_line_frame():
    """A worked case of Voxelyze's large-angle bond (`CalcLinForce`), derived by hand from its equations.

    The far voxel at (1, 0.1, 0) s0, not turned: the turn (|y| + |z|) / x = 0.1 is past 1.1 x 0.05,
    so the bond is in the frame along the centre line, turned by theta = atan(0.1) from the
    lower voxel's. There Pos2 = (|d| - L, 0, 0), Angle1 = Angle2 = (0, 0, -theta), so
    Force1 = (a1 (|d| - L), 2 b2 theta, 0) on the lower voxel, -Force1 on the far one, and the
    moments (applied negated, `CalcTotalMoment`) are 3 b3 theta about z on both; all turned back
    by theta about z. The small-angle frame instead has no axial force, b1 d2 across and b2 d2
    moments: the same to first order in theta.
    """
    e, L = 5e6, S0
    a1, b2, b3, b1 = e * L, 6 * e * (L**4 / 12) / L**2, 2 * e * (L**4 / 12) / L, 12 * e * (L**4 / 12) / L**3
    theta = np.arctan(0.1)
    length = L * np.hypot(1.0, 0.1)
    c, s = np.cos(theta), np.sin(theta)
    f1 = np.array([a1 * (length - L), 2 * b2 * theta, 0.0])
    f1 = np.array([c * f1[0] - s * f1[1], s * f1[0] + c * f1[1], 0.0])  # back into the lower voxel's frame
    force_j, m_i, m_j = _bent_bar_wrench("switching", np.array([1.0, 0.1, 0.0]), np.zeros(3))
    np.testing.assert_allclose(force_j, -f1, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(m_i, [0.0, 0.0, 3 * b3 * theta], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(m_j, [0.0, 0.0, 3 * b3 * theta], rtol=1e-9, atol=1e-12)
    assert abs(force_j[0]) > 2.0  # the axial force the centre line sees: 2.5 N, none in the small frame
    force_j, m_i, m_j = _bent_bar_wrench("small_angle", np.array([1.0, 0.1, 0.0]), np.zeros(3))
    np.testing.assert_allclose(force_j, [0.0, -b1 * 0.1 * L, 0.0], atol=1e-9)
    np.testing.assert_allclose(m_i, [0.0, 0.0, b2 * 0.1 * L], rtol=1e-9)


@pytest.mark.parametrize("tip, rotation", [([1.0, 0.01, 0.0], [0.0, 0.0, 0.01]), ([1.02, 0.0, 0.003], [0.004, 0.002, 0.0])])
def test_a_bond_within_the_threshold_keeps_the_small_angle_frame(tip, rotation):
    """Below 1 degree and a 5 % turn both settings give the same wrench, bit for bit."""
    a = _bent_bar_wrench("switching", np.array(tip), np.array(rotation))
    b = _bent_bar_wrench("small_angle", np.array(tip), np.array(rotation))
    for x, y in zip(a, b):
        assert np.array_equal(x, y)


def test_the_bond_frame_switch_has_voxelyzes_hysteresis():
    """Leave the small frame past 1.1x each threshold, come back below 1x: a turn of 0.052 keeps either frame."""
    w0 = 1.0  # no relative rotation
    assert kernels.bond_frame_switch(True, w0, 1.0, 0.052, 0.0, 1.0) == (True, False)
    assert kernels.bond_frame_switch(False, w0, 1.0, 0.052, 0.0, 1.0) == (False, False)
    assert kernels.bond_frame_switch(True, w0, 1.0, 0.056, 0.0, 1.0) == (False, True)
    assert kernels.bond_frame_switch(False, w0, 1.0, 0.049, 0.0, 1.0) == (True, True)
    turned = np.cos(0.5 * 0.018)  # 0.018 rad: past 1 degree, not past 1.1 degrees
    assert kernels.bond_frame_switch(True, turned, 1.0, 0.0, 0.0, 1.0) == (True, False)
    assert kernels.bond_frame_switch(False, turned, 1.0, 0.0, 0.0, 1.0) == (False, False)
    assert kernels.bond_frame_switch(True, np.cos(0.5 * 0.0195), 1.0, 0.0, 0.0, 1.0) == (False, True)
    assert kernels.bond_frame_switch(True, w0, 1.44, 0.0, 0.0, 1.0) == (False, True)  # stretched 44 %


def test_the_floor_constants_are_voxelyzes():
    p = PhysicsConfig(contact_stiffness_ratio=2.0, floor_damping_ratio=0.8)
    k = constants(p)
    assert k.voxel_mass_kg == pytest.approx(1.0) and k.floor_stiffness_n_m == pytest.approx(2 * 5e6 * S0)
    assert k.floor_damping_n_s_m == pytest.approx(0.8 * 2 * np.sqrt(5e6 * S0))
    timeconst, dampratio = k.contact_solref
    assert dampratio == 0.8 and 1.0 / (dampratio * timeconst) == pytest.approx(np.sqrt(2 * 5e6 * S0 / 1.0))


# ---------------------------------------------------------------------------- the kernel beam
def _bar_kernel(**physics) -> Robot:
    p = PhysicsConfig(bond_layout="kernel", floor="mujoco", **physics)
    return Robot(morphology.from_voxels([[0, 0, 0], [1, 0, 0]], name="bar"), p, gravity=(0.0, 0.0, 0.0))


def _kernel_wrench(r: Robot, dq: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """The kernel's (force, torque) on the far voxel of a bar displaced by dq and moving at dv (its (u, w))."""
    q = r.rest_qpos()[None].copy()
    v = np.zeros((1, r.model.nv))
    a, d = r.qpos_adr[1], r.dof_adr[1]
    q[0, a : a + 3] += dq[:3]
    angle = np.linalg.norm(dq[3:])
    if angle > 0:
        mujoco.mju_axisAngle2Quat(q[0, a + 3 : a + 7], dq[3:] / angle, angle)
    v[0, d : d + 3] = dv[:3]
    v[0, d + 3 : d + 6] = dv[3:]  # the body frame is the world's at rest
    force, xfrc = np.zeros((1, r.n, 3)), np.zeros((1, r.model.nbody, 6))
    rest, rate = np.full((1, 1), S0), np.zeros((1, 1))
    world = np.zeros(5)  # the bond alone: no damping against the world, the small-angle frame
    kernels.beam(
        q,
        v,
        r.qpos_adr,
        r.dof_adr,
        r.body_ids,
        r.tables.bonds,
        r.tables.n_bonds,
        np.zeros(1, dtype=np.int64),
        rest,
        rate,
        r.beam_k,
        r.beam_c,
        world,
        np.ones((1, 1), dtype=np.int8),
        np.zeros_like(force),
        force,
        xfrc,
        True,
    )
    return np.concatenate([force[0, 1], xfrc[0, r.body_ids[1], 3:]])


@pytest.mark.parametrize("layout_kwargs", [{}, {"poisson_ratio": 0.2, "youngs_modulus_pa": 2e7}])
def test_the_kernel_bond_is_the_beams_closed_form_in_every_mode(layout_kwargs):
    """Its stiffness and damping matrices (finite differences about rest) against `beam_matrices`."""
    r = _bar_kernel(**layout_kwargs)
    k_closed, c_closed = beam_matrices(r.physics)
    eps = 1e-7
    k = np.empty((6, 6))
    c = np.empty((6, 6))
    for col in range(6):
        e = np.zeros(6)
        e[col] = eps
        k[:, col] = -(_kernel_wrench(r, e, 0 * e) - _kernel_wrench(r, -e, 0 * e)) / (2 * eps)
        c[:, col] = -(_kernel_wrench(r, 0 * e, e) - _kernel_wrench(r, 0 * e, -e)) / (2 * eps)
    np.testing.assert_allclose(k, k_closed, rtol=1e-9, atol=1e-9 * np.abs(k_closed).max())
    np.testing.assert_allclose(c, c_closed, rtol=1e-9, atol=1e-9 * np.abs(c_closed).max())
    e, s0 = r.physics.youngs_modulus_pa, S0
    g = e / (2 * (1 + r.physics.poisson_ratio))
    assert np.diag(k_closed) == pytest.approx([e * s0, e * s0, e * s0, g * s0**3 / 6, e * s0**3 / 3, e * s0**3 / 3])
    assert k_closed[2, 4] == pytest.approx(e * s0**2 / 2)  # coupling 6 E I / L^2
    critical = np.sqrt(1.0 * e * s0)  # Voxelyze: zeta sqrt(m E s0) on stretch and shear
    assert c_closed[0, 0] == pytest.approx(critical) and c_closed[1, 1] == pytest.approx(critical)


def test_the_tendon_form_matches_the_kernel_beam_to_its_bending_error():
    """The `beam` tendons and the kernel are one beam: equal in stretch, shear, torsion, coupling; bending 95 %."""
    tendons, _ = bond_matrices(PhysicsConfig(bond_layout="beam"))
    kernel, _ = beam_matrices(PhysicsConfig(bond_layout="kernel"))
    for i in (0, 1, 2, 3):
        assert tendons[i, i] == pytest.approx(kernel[i, i], rel=1e-9)
    assert tendons[2, 4] == pytest.approx(kernel[2, 4], rel=1e-9)
    assert tendons[4, 4] == pytest.approx(0.95 * kernel[4, 4], rel=0.01)
    assert np.array_equal(bond_matrices(PhysicsConfig(bond_layout="kernel"))[0], tendons)  # its tendon form


def test_an_undamped_kernel_bar_keeps_its_energy_and_momentum():
    """No damping, no gravity, no floor: a stretched and bent bar rings for 10,000 steps without drift."""
    r = _bar_kernel(link_damping_ratio=0.0, global_damping_ratio=0.0, angular_damping_ratio=0.0)
    sim = at_rest(r)
    sim.qpos[0, r.qpos_adr[:, None] + 2] += 0.05  # in the air
    sim.qpos[0, r.qpos_adr[1]] += 2e-4  # stretched
    sim.qpos[0, r.qpos_adr[1] + 2] += 1e-4  # and sheared
    sim.qvel[0, r.dof_adr[0] + 1] = 0.05  # and moving
    k, _ = beam_matrices(r.physics)
    mass, inertia = 1.0, S0**2 / 6

    def energy():
        """Kinetic energy plus the beam's, from j's pose in i's frame (the beam's own coordinates)."""
        c = r.centres(sim.qpos)[0]
        qi, qj = (sim.qpos[0, a + 3 : a + 7] for a in r.qpos_adr)
        x, conj, rel = np.zeros(6), np.zeros(4), np.zeros(4)
        mujoco.mju_negQuat(conj, qi)
        mujoco.mju_rotVecQuat(x[:3], c[1] - c[0], conj)
        x[0] -= S0
        mujoco.mju_mulQuat(rel, conj, qj)
        mujoco.mju_quat2Vel(x[3:], rel, 1.0)
        v = sim.qvel[0].reshape(2, 6)
        return 0.5 * x @ k @ x + 0.5 * mass * (v[:, :3] ** 2).sum() + 0.5 * inertia * (v[:, 3:] ** 2).sum()

    p0 = sim.qvel[0, r.index.vel_cols].sum(axis=0)
    e0 = energy()
    energies = []
    sim.set_sides(np.full((1, 2), S0))
    for _ in range(10_000):
        assert not sim.step()
        energies.append(energy())
    energies = np.array(energies)
    np.testing.assert_allclose(sim.qvel[0, r.index.vel_cols].sum(axis=0), p0, atol=1e-12)  # equal and opposite forces
    # semi-implicit Euler keeps a nearby energy: it oscillates within a step's worth, with no drift
    assert abs(energies[-1000:].mean() - energies[:1000].mean()) < 2e-3 * e0
    assert energies.max() < 1.02 * e0 and energies.min() > 0.98 * e0


def test_a_kernel_cantilever_sags_under_its_own_weight_as_the_beam_formula_says():
    """The near voxel held, the far one hangs: its centre sinks m g L^3 / (3 E I) (a tip load's deflection)."""
    e = 5e7  # stiff enough to stay linear
    r = Robot(
        morphology.from_voxels([[0, 0, 0], [1, 0, 0]], name="bar"),
        PhysicsConfig(bond_layout="kernel", floor="mujoco", youngs_modulus_pa=e),
        gravity=(0.0, 0.0, -9.81),
    )
    sim = at_rest(r)
    sim.qpos[0, r.qpos_adr[:, None] + 2] += 0.05
    held_q = sim.qpos[0, r.qpos_adr[0] : r.qpos_adr[0] + 7].copy()
    sim.set_sides(np.full((1, 2), S0))
    for _ in range(20_000):
        sim.step()
        sim.qpos[0, r.qpos_adr[0] : r.qpos_adr[0] + 7] = held_q
        sim.qvel[0, r.dof_adr[0] : r.dof_adr[0] + 6] = 0.0
    sag = held_q[2] - sim.qpos[0, r.qpos_adr[1] + 2]
    tip_load = 1.0 * 9.81
    assert sag == pytest.approx(tip_load * S0**3 / (3 * e * S0**4 / 12), rel=0.01)
