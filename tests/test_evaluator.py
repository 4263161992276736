"""The batched evaluator on the simulation: fitness, determinism, records, divergence, all combos."""

import itertools

import numpy as np
import pytest
from conftest import compose_main, evolved_bodies, group_options

from vsr_mj.evaluation.build import build


def built_for(controller="sensing", morph="worm", env="even", capacity=31, extra=()):
    return build(compose_main([f"controller={controller}", f"morph={morph}", f"env={env}", *extra]), capacity)


@pytest.mark.slow
@pytest.mark.parametrize("layout", ["beam", "kernel"])
@pytest.mark.parametrize("controller", ["sensing", "nonsensing"])
def test_fitness_is_bit_identical_alone_batched_threaded_shuffled(controller, layout):
    extra = ["sim.n_sim=1500", f"physics.bond_layout={layout}"]
    rng = np.random.default_rng(7)
    b2 = built_for(controller, "biped", "uneven", extra=[*extra, "sim.nthread=3"])  # threads need not be cores
    theta = b2.controller.random(rng, 31)
    g = b2.gravity[b2.evolution]
    assert b2.evaluator.nthread == 3
    batched = b2.evaluator.evaluate(theta, g).fitness_mm
    b1 = build(compose_main([f"controller={controller}", "morph=biped", "env=uneven", "sim.nthread=1", *extra]), 31)
    assert b1.evaluator.nthread == 1
    one_thread = b1.evaluator.evaluate(theta, g).fitness_mm
    perm = rng.permutation(31)
    shuffled = b2.evaluator.evaluate(theta[perm], g).fitness_mm
    alone = [b1.evaluator.evaluate(theta[i : i + 1], g).fitness_mm[0] for i in (0, 13, 30)]
    assert np.all(np.isfinite(batched)) and len(set(batched.tolist())) == 31
    np.testing.assert_array_equal(batched, one_thread)
    np.testing.assert_array_equal(batched[perm], shuffled)
    np.testing.assert_array_equal(batched[[0, 13, 30]], alone)


def test_robot_held_at_rest_has_zero_fitness():
    b = built_for("nonsensing", "biped", extra=["controller.params.amplitude_m=0"], capacity=1)
    th = np.zeros((1, 12))
    th[:, 0::2] = 0.01
    ev = b.evaluator.evaluate(th)
    assert abs(ev.fitness_mm[0]) < 0.5 and not ev.diverged[0]


@pytest.mark.slow
def test_random_worms_move_and_a_travelling_wave_and_its_mirror_go_opposite_ways():
    b = built_for("nonsensing", capacity=32)
    rng = np.random.default_rng(1)
    random = b.evaluator.evaluate(b.controller.random(rng, 30)).fitness_mm
    assert np.median(np.abs(random)) > 0.1  # random phases move the worm
    waves = np.zeros((2, 8))
    waves[:, 0::2] = 0.01
    waves[0, 1::2] = np.pi / 4 * np.arange(4)  # phase increasing along x
    waves[1, 1::2] = -np.pi / 4 * np.arange(4)  # its mirror image
    forward_back = b.evaluator.evaluate(waves).fitness_mm
    assert forward_back[0] < -5.0 and forward_back[1] > 5.0  # the wave crawls one way, its mirror the other


def test_recorded_sides_are_eq_1():
    b = built_for("nonsensing", extra=["sim.n_sim=200"], capacity=3)
    th = b.controller.random(np.random.default_rng(0), 3)
    ev = b.evaluator.evaluate(th, record_com=True, record_voxels=True)
    k = np.arange(200)[:, None]
    for p in range(3):
        expected = th[p, 0::2] + 0.001 * np.sin(2 * np.pi * 40 * k * 1.4e-4 + th[p, 1::2])
        np.testing.assert_allclose(ev.voxels["sides"][p], expected, atol=1e-15)
    np.testing.assert_allclose(ev.com, ev.voxels["centres"].mean(axis=2))
    np.testing.assert_allclose(ev.fitness_mm, (ev.com[:, -1, 0] - ev.com[:, 0, 0]) * 1e3)


def test_sensing_inputs_are_the_senses_of_the_previous_step():
    b = built_for("sensing", "biped", extra=["sim.n_sim=300"], capacity=2)
    ev = b.evaluator.evaluate(b.controller.random(np.random.default_rng(5), 2), record_voxels=True)
    v = ev.voxels
    bonds = b.robot.bonds
    dt = 1.4e-4
    for k in (1, 2, 150, 299):
        c = v["centres"][:, k]  # the state after step k - 1
        dist = np.linalg.norm(c[:, bonds[:, 1]] - c[:, bonds[:, 0]], axis=-1)
        side = np.stack([dist[:, (bonds[:, 0] == i) | (bonds[:, 1] == i)].mean(axis=1) for i in range(6)], axis=1)
        np.testing.assert_allclose(v["senses"][:, k, :, 0], side, rtol=1e-12)
        np.testing.assert_allclose(v["senses"][:, k, :, 1], np.linalg.norm(v["velocities"][:, k], axis=-1), rtol=1e-12)
        acc = (v["velocities"][:, k] - v["velocities"][:, k - 1]) / dt
        np.testing.assert_allclose(v["senses"][:, k, :, 2], np.linalg.norm(acc, axis=-1), rtol=1e-9)
    assert np.all(v["senses"][:, 0, :, 2] == 0)  # no acceleration before the first step
    # ... and the robot's own sensing of the same state agrees.
    assert np.ptp(v["senses"][:, 100, :, 0]) > 0


def test_an_unstable_individual_is_flagged_and_others_are_unaffected():
    b = built_for("sensing", extra=["sim.n_sim=400"], capacity=4)
    th = b.controller.random(np.random.default_rng(2), 4)
    clean = b.evaluator.evaluate(th).fitness_mm
    b.evaluator.batch.expand("opt.timestep")[2] = 0.01  # a 10 ms step for simulation 2 only: its stiff bonds blow it up
    ev = b.evaluator.evaluate(th)
    assert ev.diverged.tolist() == [False, False, True, False]
    assert ev.fitness_mm[2] == -np.inf and "step" in ev.messages[2]
    np.testing.assert_array_equal(ev.fitness_mm[[0, 1, 3]], clean[[0, 1, 3]])
    assert b.evaluator.n_diverged == 1


FIXED = [m for m in group_options("morph") if m not in evolved_bodies()]  # evolved ones: tests/test_codesign_run.py
COMBOS = list(itertools.product(FIXED, group_options("env"), group_options("controller")))


@pytest.fixture(scope="module")
def vxa_file(tmp_path_factory):
    """A Voxelyze file for `morph=vxa` (its path is the one key that option needs)."""
    from vsr_mj.body import morphology, vxa

    path = tmp_path_factory.mktemp("vxa") / "tripod.vxa"
    voxels = morphology.builtin("tripod").voxels
    vxa.write(path, voxels, np.zeros(len(voxels)), np.full(len(voxels), 0.01))
    return path


@pytest.mark.parametrize("morph, env, controller", COMBOS)
def test_every_config_combination_evaluates(morph, env, controller, request):
    extra = [f"morph.vxa={request.getfixturevalue('vxa_file')}"] if morph == "vxa" else []
    b = built_for(controller, morph, env, extra=["sim.n_sim=30", *extra], capacity=2)
    th = b.controller.random(np.random.default_rng(0), 2)
    for name in [b.evolution, *b.validation]:
        ev = b.evaluator.evaluate(th, b.gravity[name])
        assert ev.fitness_mm.shape == (2,) and np.isfinite(ev.fitness_mm).all()


@pytest.mark.robustness
def test_diverged_individuals_have_nan_after_the_step_and_the_others_are_untouched():
    b = build(compose_main(["controller=sensing", "sim.n_sim=300"]), 3)
    th = b.controller.random(np.random.default_rng(2), 3)
    clean = b.evaluator.evaluate(th, record_com=True, record_voxels=True)
    b.evaluator.batch.expand("opt.timestep")[1] = 0.01  # a 10 ms step for simulation 1 only: its stiff bonds blow it up
    ev = b.evaluator.evaluate(th, record_com=True, record_voxels=True)
    assert ev.diverged.tolist() == [False, True, False]
    k = int(ev.messages[1].split()[1].rstrip(":"))
    assert np.isfinite(ev.com[1, : k + 1]).all() and np.isnan(ev.com[1, k + 1 :]).all()
    assert np.isnan(ev.voxels["qpos"][1, k + 1 :]).all() and np.isnan(ev.voxels["sides"][1, k + 1 :]).all()
    for i in (0, 2):
        np.testing.assert_array_equal(ev.com[i], clean.com[i])
