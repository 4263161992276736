"""vsr_mj/physics/simulation.py on the simulation itself: the centre floor, its friction, the strain-rate damper, held sides, the step rule."""

from __future__ import annotations

import logging

import mujoco
import numpy as np
import pytest
from conftest import at_rest, built

from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot
from vsr_mj.config import PhysicsConfig, SimConfig
from vsr_mj.physics.simulation import Simulation, WarningLog

S0 = 0.01
G = 9.81
DELTA_S = 0.001


def _sim(robot: Robot) -> Simulation:
    sim = Simulation(robot, 1, 1)
    sim.reset(1)
    return sim


def _run(robot: Robot, sim: Simulation, seconds: float, sides=S0) -> None:
    target = np.full((1, robot.n), sides, dtype=float)
    for _ in range(int(round(seconds / robot.sim.timestep_s))):
        sim.set_sides(target)
        assert not sim.step()


def _bar(**physics) -> Robot:
    return Robot(morphology.from_voxels([[0, 0, 0], [1, 0, 0]], name="bar"), PhysicsConfig(**physics), gravity=(0.0, 0.0, -G))


# ---------------------------------------------------------------------------- the floor
def test_floor_depth_follows_the_commanded_side():
    """An expanding voxel lifts the body: its centre stays half its commanded side up."""
    lifted = {}
    for depth in ("commanded", "rest"):
        r = Robot(morphology.builtin("worm"), PhysicsConfig(floor_depth=depth), gravity=(0.0, 0.0, -G))
        sim = _sim(r)
        _run(r, sim, 0.3)
        z_rest = r.com(sim.qpos)[0, 2]
        _run(r, sim, 0.3, 1.1 * S0)
        lifted[depth] = r.com(sim.qpos)[0, 2] - z_rest
    assert lifted["commanded"] == pytest.approx(0.05 * S0, rel=0.02)  # half the 1 mm expansion
    assert abs(lifted["rest"]) < 0.002 * S0


@pytest.mark.parametrize("push", [0.9, 1.2])
def test_static_friction_holds_below_mu_s_and_slides_at_mu_d_above(push):
    r = _bar()
    sim = _sim(r)
    _run(r, sim, 0.2)  # settle on the floor
    x0 = r.com(sim.qpos)[0, 0]
    sim.external[:, :, 0] = push * 1.0 * G * r.physics.static_friction  # N = m g per voxel, m = 1 kg
    t = 0.1
    _run(r, sim, t)
    dx = r.com(sim.qpos)[0, 0] - x0
    if push < 1:
        assert dx == 0.0  # stuck: not a nanometre of creep
    else:  # slides against mu_d N and the global damper c_g = 2 zeta_g sqrt(m E s0), m = 1 kg
        force, c = (push * 1.0 - 0.5) * G, 2 * 0.01 * np.sqrt(5e6 * S0)
        assert dx == pytest.approx(force / c * (t - (1 - np.exp(-c * t)) / c), rel=0.01)


def test_a_sliding_voxel_stops_and_does_not_reverse():
    r = _bar()
    sim = _sim(r)
    _run(r, sim, 0.2)
    x0 = r.com(sim.qpos)[0, 0]
    v = 0.05  # m/s along +x
    sim.qvel[0, r.index.vel_cols[:, 0]] = v
    _run(r, sim, 0.05)
    x1 = r.com(sim.qpos)[0, 0]
    _run(r, sim, 0.05)
    assert r.com(sim.qpos)[0, 0] == x1  # stopped for good
    assert np.all(sim.qvel[0, r.index.vel_cols[:, :2]] == 0.0)
    assert x1 - x0 == pytest.approx(v**2 / (2 * 0.5 * G), rel=0.05)  # v^2 / (2 mu_d g)


def test_the_floor_force_acts_at_the_centre_with_no_moment():
    """A bar dragged along the floor stays level on the centre floor; MuJoCo's contact tips it."""
    pitch = {}
    for floor in ("centre", "mujoco"):
        r = _bar(floor=floor)
        sim = _sim(r)
        _run(r, sim, 0.2)
        sim.external[:, :, 0] = 1.5 * G  # slide both voxels along +x
        spin = 0.0
        for _ in range(10):
            _run(r, sim, 0.01)
            spin = max(spin, float(np.abs(sim.qvel[0, r.dof_adr[:, None] + np.arange(3, 6)]).max()))
        pitch[floor] = spin
    assert pitch["centre"] < 1e-9
    assert pitch["mujoco"] > 1e-3


# ---------------------------------------------------------------------------- the bond damper
@pytest.mark.parametrize("layout", ["kernel", "beam"])
@pytest.mark.parametrize("timestep_s", [1.4e-4, 5e-4])
def test_a_side_switch_kicks_the_neighbour_through_the_strain_rate_damper(timestep_s, layout):
    """9 -> 11 mm in one step: the neighbour gets c * delta(rest) / m = 0.224 m/s, at any dt."""
    kicks = {}
    for damper in ("strain_rate", "length_rate"):
        bar = morphology.from_voxels([[0, 0, 0], [1, 0, 0]], name="bar")
        physics = PhysicsConfig(bond_damper=damper, bond_layout=layout)
        r = Robot(bar, physics, SimConfig(timestep_s=timestep_s), gravity=(0.0, 0.0, 0.0))
        sim = _sim(r)
        sim.qpos[0, r.qpos_adr[:, None] + 2] += 0.1  # floating
        _run(r, sim, 0.05, [0.009, 0.010])
        for _ in range(2):  # the step it is set before, then the one it acts in (`next_step`)
            sim.set_sides(np.array([[0.011, 0.010]]))
            sim.step()
        kicks[damper] = sim.qvel[0, r.index.vel_cols[1, 0]]  # the neighbour, pushed along +x
    # The spring adds k delta dt / m: 0.007 m/s at 0.14 ms, 0.025 at 0.5 ms; the kernel's single
    # axial damper gives exactly the sum, the tendons' spread over 17 tendons within 10 % of the kick.
    kick, spring = np.sqrt(1.0 * 5e6 * S0) * 1e-3, 5e4 * 1e-3 * timestep_s
    if layout == "kernel":
        assert kicks["strain_rate"] == pytest.approx(kick + spring, rel=0.01)
    else:
        assert kicks["strain_rate"] == pytest.approx(kick, rel=0.1)
    assert abs(kicks["length_rate"]) < 1.1 * 5e4 * 1e-3 * timestep_s  # the spring alone


# ---------------------------------------------------------------------------- the update order
@pytest.mark.parametrize("layout", ["kernel", "beam"])
@pytest.mark.parametrize("damper", ["strain_rate", "length_rate"])
def test_a_side_commanded_before_step_k_acts_from_step_k_plus_1(layout, damper):
    """`next_step` (Voxelyze's order): step k moves two copies that differ only in the command
    set before it identically, bit for bit (bonds, damper term, floor depth); step k+1 does not.
    `same_step` moves them apart in step k itself."""
    for acts in ("next_step", "same_step"):
        phys = PhysicsConfig(bond_layout=layout, bond_damper=damper, command_acts=acts)
        r = Robot(morphology.builtin("biped"), phys, gravity=(0.0, 0.0, -G))
        sim = Simulation(r, 2, 1)
        sim.reset(2)
        sides = np.full((2, r.n), r.s0)
        for _ in range(200):  # settle on the floor, both copies alike
            sim.set_sides(sides)
            assert not sim.step()
        assert np.array_equal(sim.qpos[0], sim.qpos[1])
        sides[1] += DELTA_S * np.random.default_rng(1).uniform(-1.0, 1.0, r.n)  # copy 1 only
        moved = []
        for _ in range(2):  # step k, step k+1
            sim.set_sides(sides)
            assert not sim.step()
            moved.append(not (np.array_equal(sim.qpos[0], sim.qpos[1]) and np.array_equal(sim.qvel[0], sim.qvel[1])))
        assert moved == ([False, True] if acts == "next_step" else [True, True])


def test_the_command_of_the_last_step_still_acts_in_the_next_one_without_a_new_command():
    """A command set before step k acts in step k+1 even with no `set_sides` before it."""
    r = built("worm")
    held, again = at_rest(r), at_rest(r)
    sides = r.s0 + np.random.default_rng(2).uniform(-DELTA_S, DELTA_S, (1, r.n))
    for sim in (held, again):
        sim.set_sides(sides)
        sim.step()
    again.set_sides(sides)
    held.step(), again.step()
    assert np.array_equal(held.qpos, again.qpos) and np.array_equal(held.qvel, again.qvel)
    assert not np.array_equal(held.qpos, at_rest(r).qpos)


def test_held_sides_step_like_sides_set_again():
    """Without a new `set_sides`, a step holds the last sides: the rest-rate term acts once."""
    r = built("biped")
    a, b = at_rest(r), at_rest(r)
    sides = S0 + np.random.default_rng(0).uniform(-DELTA_S, DELTA_S, (1, r.n))
    for sim in (a, b):
        sim.set_sides(sides)
        assert not sim.step()
    for _ in range(50):
        a.set_sides(sides)  # the same sides again: no rate term
        assert not a.step() and not b.step()
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
    c = at_rest(r)  # a step with the rate term every time moves differently
    for k in range(51):
        c.set_sides(sides + (k % 2) * 1e-4)
        c.step()
    assert not np.array_equal(c.qpos, a.qpos)


# ---------------------------------------------------------------------------- the step rule the evaluator and the gym share


# ---------------------------------------------------------------------------- the step rule it shares with the gym (vsr_mj.physics.simulation)
def test_the_divergence_rule_gives_the_first_reason_among_the_simulations_asked():
    r = built("worm")
    sim = Simulation(r, 4, 1)
    sim.reset(4)
    sim.set_sides(np.full((4, r.n), r.s0))
    assert sim.step() == {} and sim.diverged({}, np.ones(4, bool)) == {}
    bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
    sim.batch.warning[1, bad_qacc, 1] = 1
    sim.batch.warning[0, bad_qacc, 1] = 1  # 0 also failed: its error comes first
    sim.qpos[2, 0] = np.nan
    sim.qvel[3, 0] = np.inf
    everyone = np.ones(4, bool)
    why = sim.diverged({0: "mj_step failed"}, everyone)
    assert why == {0: "mj_step failed", 1: "MuJoCo warning mjWARN_BADQACC", 2: "non-finite state", 3: "non-finite state"}
    assert list(why) == [0, 1, 2, 3]
    assert sim.diverged({0: "mj_step failed"}, everyone, state=False) == {0: "mj_step failed", 1: "MuJoCo warning mjWARN_BADQACC"}
    assert sim.diverged({0: "mj_step failed"}, np.array([False, False, True, False])) == {2: "non-finite state"}
    sim.restart(np.array([1, 2, 3]))  # a restart forgets its warnings and its state
    assert sim.diverged({}, everyone) == {0: "MuJoCo warning mjWARN_BADQACC"}


def test_uneven_gravity_is_a_force_at_each_voxel_centre_shared_or_per_simulation():
    r = built("biped")
    sim = Simulation(r, 3, 1)
    sim.reset(3)
    g = np.array(r.model.opt.gravity)
    assert sim.gravity_offsets(np.tile(g, (5, 1))) is None  # the model's own gravity: nothing to add
    dg = sim.gravity_offsets(np.tile(g, (5, 1)) + np.array([[0.0, 0.0, 1.0]] * 4 + [[2.0, 0.0, 0.0]]))
    mass = r.model.body_mass[r.body_ids]
    sim.apply_gravity(dg[4])
    np.testing.assert_array_equal(sim.external, np.broadcast_to(mass[:, None] * [2.0, 0.0, 0.0], (3, r.n, 3)))
    sim.apply_gravity(dg[[0, 4, 1]])  # one row per simulation: each at its own clock
    np.testing.assert_array_equal(sim.external[1], mass[:, None] * dg[4])
    np.testing.assert_array_equal(sim.external[2], mass[:, None] * dg[1])


@pytest.mark.robustness
def test_a_warning_that_repeats_is_logged_once_with_a_count(caplog):
    w = WarningLog()
    with caplog.at_level(logging.WARNING, logger="vsr_mj.physics.simulation"):
        for step in range(500):
            w(f"Nan, Inf or huge value in QACC at DOF {step % 7}. The simulation is unstable. Time = {step * 1.4e-4:.4f}.")
        w("Too many contacts")
        w.flush()
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 3
    assert lines[0].startswith("MuJoCo: Nan, Inf or huge value in QACC at DOF 0") and lines[1] == "MuJoCo: Too many contacts"
    assert lines[2].startswith("MuJoCo: 499 more warnings like 'Nan, Inf")
