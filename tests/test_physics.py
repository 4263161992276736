"""The bonds and constants of vsr_mj/physics.py: the beam each bond layout realises, and the damping it carries."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vsr_mj import morphology
from vsr_mj.config import PhysicsConfig
from vsr_mj.physics import bond_matrices, bond_stiffness, constants
from vsr_mj.robot import Robot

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


def test_bond_stiffness_is_bond_matrices_by_its_earlier_name():
    k, c = bond_matrices(PhysicsConfig(bond_layout="beam13"))
    assert np.array_equal(bond_stiffness(PhysicsConfig(bond_layout="beam13")), k)
    assert np.array_equal(bond_stiffness(PhysicsConfig(bond_layout="beam13"), damping=True), c)


def test_global_damping_slows_a_free_body_as_voxelyzes_damping_of_each_voxel():
    """In free fall without gravity, MuJoCo's viscosity gives each voxel -zeta_g 2 sqrt(m E s0) v."""
    physics = PhysicsConfig(global_damping_ratio=0.05)
    r = Robot(morphology.from_voxels([[0, 0, 0], [1, 0, 0]], name="bar"), physics, gravity=(0.0, 0.0, 0.0))
    d = mujoco.MjData(r.model)
    mujoco.mj_resetDataKeyframe(r.model, d, r.rest_key)
    d.qpos[r.index.pos_cols[:, 2]] += 0.05  # well above the floor
    v0 = 0.1
    d.qvel[r.index.vel_cols[:, 0]] = v0  # the whole bar moves along x: the bonds stay at rest
    steps = 200
    for _ in range(steps):
        mujoco.mj_step(r.model, d)
    c = 0.05 * 2.0 * np.sqrt(constants(physics).voxel_mass_kg * 5e6 * S0)
    expected = v0 * (1.0 - c / constants(physics).voxel_mass_kg * r.model.opt.timestep) ** steps  # semi-implicit Euler
    assert d.qvel[r.index.vel_cols[:, 0]] == pytest.approx(np.full(2, expected), rel=1e-3)
    assert expected < 0.95 * v0  # the damping is felt


def test_the_floor_constants_are_voxelyzes():
    p = PhysicsConfig(contact_stiffness_ratio=2.0, floor_damping_ratio=0.8)
    k = constants(p)
    assert k.voxel_mass_kg == pytest.approx(1.0) and k.floor_stiffness_n_m == pytest.approx(2 * 5e6 * S0)
    assert k.floor_damping_n_s_m == pytest.approx(0.8 * 2 * np.sqrt(5e6 * S0))
    timeconst, dampratio = k.contact_solref
    assert dampratio == 0.8 and 1.0 / (dampratio * timeconst) == pytest.approx(np.sqrt(2 * 5e6 * S0 / 1.0))
