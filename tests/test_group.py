"""Bodies of one voxel count on one Batch (vsr_mj/physics/group.py): each simulation runs its own body, bit for bit."""

import numpy as np
import pytest
from conftest import compose_main

from vsr_mj import controllers
from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot
from vsr_mj.evaluation.build import build
from vsr_mj.evaluation.evaluator import Evaluator
from vsr_mj.physics.group import BodyGroup, Tables

# Five-voxel bodies with 4, 4, 5 and 4 bonds: a line, an L, a square and a bump, a T.
SHAPES = {
    "line": [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 0, 0]],
    "ell": [[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 0, 1], [2, 0, 2]],
    "square": [[0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 1], [2, 0, 0]],
    "tee": [[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 0, 1], [1, 1, 0]],
}


def parts(controller, extra=()):
    cfg = compose_main([f"controller={controller}", "sim=fast", "sim.n_sim=250", *extra])
    built = build(cfg, 1, 1)
    robots = [Robot(morphology.from_voxels(v, name=k), built.robot.physics, built.robot.sim) for k, v in SHAPES.items()]
    made = [controllers.load(cfg.controller, 5, robots[0].control_period_s, voxels=r.morph.voxels) for r in robots]
    return cfg, robots, made


@pytest.mark.parametrize(
    "controller, extra",
    [
        ("distributed", ()),
        ("nonsensing", ()),
        ("sensing", ("physics.floor_depth=measured", "physics.bond_damper=length_rate")),
    ],
)
def test_bodies_on_one_batch_get_what_each_gets_alone_bit_for_bit(controller, extra):
    _, robots, made = parts(controller, extra)
    rng = np.random.default_rng(0)
    bodies = np.array([2, 0, 3, 1, 2, 0, 1, 3], dtype=np.int64)  # two individuals per body, shuffled
    theta = made[0].random(rng, len(bodies))
    ev = Evaluator(robots[1], made[1], len(bodies), 1)  # built on the L: any body of 5 voxels serves
    together = ev.evaluate(theta, group=BodyGroup(robots), bodies=bodies).fitness_mm
    alone = [Evaluator(robots[t], made[t], 1, 1).evaluate(theta[p : p + 1]).fitness_mm[0] for p, t in enumerate(bodies)]
    assert np.isfinite(together).all() and len(set(together.tolist())) == len(bodies)
    np.testing.assert_array_equal(together, alone)
    # and the evaluator runs its own robot again afterwards
    own = Evaluator(robots[1], made[1], 2, 1).evaluate(theta[:2]).fitness_mm
    np.testing.assert_array_equal(ev.evaluate(theta[:2]).fitness_mm, own)


def test_the_tables_stack_each_bodys_bonds_padded_to_the_most():
    _, robots, _ = parts("nonsensing")
    t = Tables.of(robots)
    assert t.bonds.shape == (4, 5, 3) and t.n_bonds.tolist() == [4, 4, 5, 4]
    for k, r in enumerate(robots):
        assert np.array_equal(t.bonds[k, : len(r.bonds)], r.bonds)
        assert np.array_equal(t.neighbours[k], r.morph.face_neighbours())
        own = r.index.incident
        assert ((t.incident[k] == t.width) | (t.incident[k] < t.n_bonds[k])).all()  # own bonds, or the zero column
        assert np.array_equal(np.sort(t.incident[k][:, : own.shape[1]], axis=1), np.sort(np.where(own == len(r.bonds), 5, own), axis=1))
    qpos = np.stack([r.rest_qpos() for r in robots])
    got = t.sensed_sides(qpos, np.arange(4), np.empty((4, 5)))
    np.testing.assert_array_equal(got, np.concatenate([r.sensed_sides(q[None]) for r, q in zip(robots, qpos)]))


def test_robots_that_cannot_share_a_batch_are_refused_saying_why():
    cfg, robots, made = parts("nonsensing")
    four = Robot(morphology.from_voxels(SHAPES["line"][:4], name="four"), robots[0].physics, robots[0].sim)
    with pytest.raises(ValueError, match="'four' cannot share a Batch with 'line': 4 voxels, not 5"):
        BodyGroup([robots[0], four])
    beam = build(compose_main(["controller=nonsensing", "physics.bond_layout=beam", "morph=worm"]), 1, 1).evaluator.robot
    with pytest.raises(ValueError, match="only kernel bonds"):
        BodyGroup([beam])
    ev = Evaluator(robots[0], made[0], 2, 1)
    with pytest.raises(ValueError, match="4 voxels, not 5"):
        ev.evaluate(made[0].random(np.random.default_rng(1), 1), group=BodyGroup([four]), bodies=[0])
    with pytest.raises(ValueError, match="bodies: expected 2 indices into a group of 4 robots"):
        ev.evaluate(made[0].random(np.random.default_rng(1), 2), group=BodyGroup(robots), bodies=[0, 4])


def test_a_controller_that_reads_its_body_without_bind_group_cannot_drive_a_group():
    class Wired(controllers.Controller):
        needs_body = True

    c = Wired(5, s0_m=0.01, delta_s_m=0.001, frequency_hz=2.0, control_period_s=0.01)
    with pytest.raises(NotImplementedError, match="Wired reads its body"):
        c.bind_group(np.zeros((1, 0)), None, np.zeros(1, dtype=np.int64))
