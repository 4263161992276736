"""The robot model, tested on the simulation itself: structure, rest, scaling, robustness, sensing."""

import dataclasses

import mujoco
import numpy as np
import pytest
from conftest import BOND_FORMS, BUILTINS, SIM_PRESETS, at_rest, built

from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot, voxel_name
from vsr_mj.config import PhysicsConfig
from vsr_mj.physics.simulation import Simulation
from vsr_mj.system.memo import Memo

S0 = 0.01
DELTA_S = 0.001


def hold(robot: Robot, sim: Simulation, sides, seconds: float, record_every: int = 50):
    """Hold constant target sides for `seconds`; return CoM samples (k, 3) every `record_every` steps."""
    nstep = int(round(seconds / (robot.model.opt.timestep * robot.sim.substeps)))
    target = np.broadcast_to(np.asarray(sides, dtype=float), (1, robot.n)).copy()
    com = []
    for k in range(nstep):
        sim.set_sides(target)
        assert not sim.step()
        if (k + 1) % record_every == 0:
            com.append(robot.com(sim.qpos)[0])
    return np.array(com)


def bond_distances(robot: Robot, sim: Simulation) -> np.ndarray:
    c = robot.centres(sim.qpos)[0]
    return np.linalg.norm(c[robot.bonds[:, 1]] - c[robot.bonds[:, 0]], axis=1)


# ---------------------------------------------------------------------------- structure
@pytest.mark.parametrize("name", BUILTINS)
def test_model_matches_adjacency(name):
    r = built(name)
    m = r.model
    nb = len(r.morph.bonds())
    assert m.nbody == r.n + 1 and m.njnt == r.n  # world + one free body per voxel
    assert m.ntendon == r.tendons_per_bond * nb and m.nu == 0  # springs whose rest length is the control
    for v in r.morph.voxels:
        assert m.body(voxel_name(v)).id > 0
    for b, (i, j, _) in enumerate(r.bonds):
        for t in range(b * r.tendons_per_bond, (b + 1) * r.tendons_per_bond):
            adr = m.tendon_adr[t]
            sites = m.wrap_objid[adr : adr + m.tendon_num[t]]
            bodies = {int(m.site_bodyid[s]) for s in sites}
            assert bodies == {r.body_ids[i], r.body_ids[j]}
            assert m.tendon_stiffness[t] > 0 and m.tendon_damping[t] >= 0


def _contact_pairs(robot, qpos):
    d = mujoco.MjData(robot.model)
    d.qpos[:] = qpos
    mujoco.mj_forward(robot.model, d)
    geom_body = robot.model.geom_bodyid
    return {tuple(sorted((int(geom_body[c.geom[0]]), int(geom_body[c.geom[1]])))) for c in d.contact[: d.ncon]}


def test_collision_filtering_on_the_simulation():
    r = built("worm")
    b = r.body_ids
    q = r.rest_qpos()
    # Push voxel 1 into voxel 0 and voxel 2 into voxel 0 (lifted off the floor).
    q1 = q.copy()
    q1[r.qpos_adr[1]] = q[r.qpos_adr[0]] + 0.5 * S0
    q1[r.qpos_adr[2]] = q[r.qpos_adr[0]] - 0.5 * S0
    q1[r.qpos_adr[:, None] + 2] += 0.05
    pairs = _contact_pairs(r, q1)
    assert tuple(sorted((b[0], b[2]))) in pairs  # non-adjacent voxels collide
    assert tuple(sorted((b[0], b[1]))) not in pairs  # bonded voxels do not
    # The default floor is vsr_mj's force law, not a MuJoCo contact; at floor=mujoco it collides.
    assert not any(0 in pair for pair in _contact_pairs(r, q))
    rm = Robot(morphology.builtin("worm"), PhysicsConfig(floor="mujoco"))
    assert {(0, int(b[k])) for k in range(r.n)} <= _contact_pairs(rm, q)  # every voxel touches it


def test_stretch_stiffness_on_the_simulation():
    """A free 2-voxel bar pulled apart by +-F in zero gravity stretches by F / (E s0)."""
    bar = morphology.from_voxels([[0, 0, 0], [1, 0, 0]], name="bar")
    r = Robot(bar, gravity=(0.0, 0.0, 0.0))
    d = at_rest(r)
    d.qpos[0, r.qpos_adr[:, None] + 2] += 0.1  # off the floor
    force = 5.0  # 1 % strain: small enough for the linear stiffness to hold
    d.external[:, 0, 0] = -force
    d.external[:, 1, 0] = force
    hold(r, d, S0, 0.3)
    stretch = bond_distances(r, d)[0] - S0
    assert stretch == pytest.approx(force / (5e6 * S0), rel=0.01)


# ---------------------------------------------------------------------------- rest and scaling
@pytest.mark.parametrize("layout", BOND_FORMS)
@pytest.mark.parametrize("sim", SIM_PRESETS)
@pytest.mark.parametrize("name", BUILTINS)
def test_rest_settles_and_holds_its_shape(name, sim, layout):
    r = built(name, sim, layout)
    d = at_rest(r)
    com = hold(r, d, S0, 1.4)
    last = com[-int(0.5 / (r.model.opt.timestep * 50)) :]
    drift = np.linalg.norm(last[-1, :2] - last[0, :2])
    assert drift < 0.5e-3
    c = r.centres(d.qpos)[0]
    sag = np.linalg.norm((c - c.mean(axis=0)) - r.lattice_offsets(), axis=1).max()
    assert sag < 0.10 * S0
    sink = (S0 / 2 - c[:, 2]).max()  # a bottom voxel's centre under half a side
    assert sink < 0.05 * S0
    assert d.batch.warning[..., 1].sum() == 0


@pytest.mark.parametrize("layout", BOND_FORMS)
@pytest.mark.parametrize("sim", SIM_PRESETS)
@pytest.mark.parametrize("factor", [1.1, 0.9])
@pytest.mark.parametrize("name", BUILTINS)
def test_scaling_sets_bond_lengths(name, factor, sim, layout):
    # Floating (no gravity, no floor): every bond reaches the commanded factor * s0.
    free = Robot(morphology.builtin(name), built(name, sim, layout).physics, built(name, sim).sim, gravity=(0.0, 0.0, 0.0))
    d = at_rest(free)
    d.qpos[0, free.qpos_adr[:, None] + 2] += 0.1
    hold(free, d, factor * S0, 0.7)
    np.testing.assert_allclose(bond_distances(free, d), factor * S0, rtol=0.002)
    # On the floor, relative to the loaded rest shape: feet that stick (static friction) hold
    # the body back a little, as in Voxelyze, but no bond misses the factor by more than 3 %.
    r = built(name, sim, layout)
    rest = at_rest(r)
    hold(r, rest, S0, 0.7)
    d = at_rest(r)
    hold(r, d, factor * S0, 0.7)
    np.testing.assert_allclose(bond_distances(r, d) / bond_distances(r, rest), factor, rtol=0.03)


@pytest.mark.parametrize("layout", BOND_FORMS)
@pytest.mark.parametrize("sim", SIM_PRESETS)
@pytest.mark.parametrize("name", BUILTINS)
def test_random_targets_are_stable(name, sim, layout):
    r = built(name, sim, layout)
    d = at_rest(r)
    rng = np.random.default_rng(1)
    vmax = 0.0
    for _ in range(int(round(1.4 / r.model.opt.timestep))):
        sides = S0 + rng.uniform(-DELTA_S, DELTA_S, size=(1, r.n))
        d.set_sides(sides)
        assert not d.step()
        vmax = max(vmax, float(np.abs(d.qvel[0, r.index.vel_cols]).max()))
    assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
    assert d.batch.warning[..., 1].sum() == 0
    assert vmax < 2.0 / np.sqrt(3)  # every component, so every speed under 2 m/s


# ---------------------------------------------------------------------------- sensing
def test_sensed_side_follows_the_body_not_the_command():
    """Command s0 everywhere but pull the worm's ends apart: the sensed sides grow."""
    r = Robot(morphology.builtin("worm"), gravity=(0.0, 0.0, 0.0))
    d = at_rest(r)
    d.qpos[0, r.qpos_adr[:, None] + 2] += 0.1
    force = 5.0
    d.external[:, 0, 0] = -force
    d.external[:, -1, 0] = force
    hold(r, d, S0, 0.3)
    sensed = r.sensed_sides(d.qpos)[0]
    expected = S0 + force / (5e6 * S0)  # each bond carries the whole pull
    np.testing.assert_allclose(sensed, expected, rtol=2e-3)
    assert sensed.min() > S0 * 1.009  # a 1 % stretch the command knows nothing of
    assert np.all(r.controls(np.full((1, r.n), S0)) == d.lengths[:1])  # the command stayed at s0


def test_sensed_side_tracks_commanded_expansion_when_free():
    r = built("worm")
    d = at_rest(r)
    hold(r, d, 1.1 * S0, 0.5)
    np.testing.assert_allclose(r.sensed_sides(d.qpos)[0], 1.1 * S0, rtol=0.01)


def test_sensed_speed_and_acceleration():
    r = Robot(morphology.builtin("biped"))
    sensor = r.sensor(1)
    d = at_rest(r)
    hold(r, d, S0, 1.0)
    s = sensor.read(d.qpos, d.qvel)
    d.step()
    s = sensor.read(d.qpos, d.qvel)
    assert s[0, :, 1].max() < 1e-3 and s[0, :, 2].max() < 0.5  # at rest: ~0 speed, ~0 acceleration

    # Pushed at a known velocity in the air (no viscous drag): every voxel senses that speed,
    # then the velocity of free fall, and the acceleration g.
    r = Robot(morphology.builtin("biped"), PhysicsConfig(global_damping_ratio=0.0))
    d = at_rest(r)
    d.qpos[0, r.qpos_adr[:, None] + 2] += 0.1
    push = np.array([0.3, 0.0, 0.4])  # 0.5 m/s
    d.qvel[0, r.index.vel_cols] = push
    sensor.reset()
    s0 = sensor.read(d.qpos, d.qvel)
    np.testing.assert_allclose(s0[0, :, 1], 0.5, rtol=1e-9)
    for _ in range(5):
        d.step()
    s1 = sensor.read(d.qpos, d.qvel)
    falling = push - [0.0, 0.0, 9.8 * 5 * r.model.opt.timestep]
    np.testing.assert_allclose(s1[0, :, 1], np.linalg.norm(falling), rtol=1e-3)
    sensor.period_s = 5 * r.model.opt.timestep
    for _ in range(5):
        d.step()
    s2 = sensor.read(d.qpos, d.qvel)
    np.testing.assert_allclose(s2[0, :, 2], 9.8, rtol=1e-3)


def test_sensing_is_vectorised_over_a_batch():
    r = built("tripod")
    rng = np.random.default_rng(0)
    qpos = np.stack([r.rest_qpos() + rng.normal(0, 1e-4, r.model.nq) for _ in range(5)])
    qvel = rng.normal(0, 0.1, (5, r.model.nv))
    sensor = r.sensor(5)
    batched = sensor.read(qpos, qvel)
    for p in range(5):
        one = r.sensor(1).read(qpos[p : p + 1], qvel[p : p + 1])
        np.testing.assert_array_equal(one[0], batched[p])


def test_controls_map_sides_to_bond_rest_lengths():
    r = built("biped")
    sides = np.linspace(0.009, 0.011, r.n)[None]
    ctrl = r.controls(sides)[0].reshape(len(r.bonds), r.tendons_per_bond)
    mean = 0.5 * (sides[0, r.bonds[:, 0]] + sides[0, r.bonds[:, 1]])
    # Each tendon joins sites a fixed lateral distance l apart: its rest length is sqrt(L^2 + l^2).
    lateral2 = np.array([t.lateral2_m2 for t in r.bond_tendons])
    np.testing.assert_allclose(ctrl, np.sqrt(mean[:, None] ** 2 + lateral2[None, :]))
    # ... which is each tendon's actual length in the rest lattice (bonds at L = s0).
    d = mujoco.MjData(r.model)
    mujoco.mj_resetDataKeyframe(r.model, d, r.rest_key)
    mujoco.mj_forward(r.model, d)
    np.testing.assert_allclose(r.controls(np.full((1, r.n), S0))[0], d.ten_length, rtol=1e-5)
    np.testing.assert_allclose(r.rest_lengths(), d.ten_length, rtol=1e-5)
    out = np.empty((1, r.model.ntendon))
    assert r.controls(sides, out=out) is out and np.array_equal(out[0], ctrl.ravel())


def test_a_body_built_again_is_the_same_model_and_any_change_of_its_inputs_a_new_one(monkeypatch):
    """`Robot._xml`: the text MuJoCo writes is kept once a process for each body, config, gravity and
    ground; what differs in any of them is written anew."""
    from vsr_mj.body import robot as robot_module
    from vsr_mj.physics import terrain

    writes = []
    real = mujoco.MjSpec.to_xml
    monkeypatch.setattr(mujoco.MjSpec, "to_xml", lambda spec: writes.append(1) or real(spec))
    monkeypatch.setattr(robot_module, "_XML", Memo(64))
    worm = morphology.builtin("worm")
    first = Robot(worm)
    assert len(writes) == 1
    again = Robot(worm)
    assert again.xml == first.xml and len(writes) == 1  # the same text, not written again
    assert np.array_equal(again.model.body_pos, first.model.body_pos) and again.model is not first.model
    hills = terrain.build({"type": "hilly", "height": 1.0, "wavelength": 8, "seed": 0, "start": 2, "length": 20}, 0.01, 10)
    assert hills is not None
    bumpier = dataclasses.replace(hills, heights=hills.heights * 2)
    others = [
        Robot(morphology.builtin("biped")),
        Robot(worm, PhysicsConfig(friction=0.5)),
        Robot(worm, gravity=(0.0, 0.0, -9.0)),
        Robot(worm, terrain=hills),
        Robot(worm, terrain=bumpier),  # the same config, other heights
    ]
    assert len(writes) == 6 and len({r.xml for r in [first, *others]}) == 6
    Robot(worm, terrain=bumpier)
    assert len(writes) == 6
