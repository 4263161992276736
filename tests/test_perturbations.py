"""The perturbations of a controller's world (`sim.command_delay`, `sim.sensor_noise`) on the simulation
itself, and evolution under a perturbation per evaluation (`ea.robust`)."""

import csv

import numpy as np
import pytest
from conftest import compose_main, interrupted_run

from vsr_mj import main
from vsr_mj.config import ConfigError, check_main
from vsr_mj.evaluation import perturbations
from vsr_mj.evaluation.build import build
from vsr_mj.physics import kernels
from vsr_mj.search.problems import RobustSearch, search
from vsr_mj.system import records

WORM = ["experiment=smoke", "sim=paper", "sim.n_sim=300", "morph=worm"]


def _record(overrides, P=3, seed=0):
    parts = build(compose_main(overrides), P, 1)
    theta = parts.controller.random(np.random.default_rng(seed), P)
    return parts, parts.evaluator.evaluate(theta, record_voxels=True)


@pytest.mark.parametrize("delay", [1, 3])
def test_a_command_delay_of_d_steps_acts_each_command_d_steps_later(delay):
    parts, now = _record([*WORM, "controller=nonsensing"])
    _, late = _record([*WORM, "controller=nonsensing", f"sim.command_delay={delay}"])
    assert now.voxels is not None and late.voxels is not None
    # a sinusoid's command is a function of time only: the delayed one is the same, d steps on
    np.testing.assert_array_equal(late.voxels["sides"][:, delay:], now.voxels["sides"][:, :-delay])
    assert (late.voxels["sides"][:, :delay] == parts.robot.s0).all()  # the rest side until the first acts
    assert not np.array_equal(late.fitness_mm, now.fitness_mm)


def test_sensor_noise_is_a_pure_function_of_seed_simulation_step_voxel_and_sensor():
    ones = np.ones((4, 50, 3))
    a = kernels.sensor_noise(ones.copy(), 0.05, 7, 0, 12)
    np.testing.assert_array_equal(a, kernels.sensor_noise(ones.copy(), 0.05, 7, 0, 12))
    np.testing.assert_array_equal(a[2:], kernels.sensor_noise(ones[2:].copy(), 0.05, 7, 2, 12))  # rows by simulation index
    z = (a - 1.0) / 0.05
    assert abs(z.mean()) < 0.15 and abs(z.std() - 1.0) < 0.1  # standard normal draws (600 of them)
    for other in (kernels.sensor_noise(ones.copy(), 0.05, 8, 0, 12), kernels.sensor_noise(ones.copy(), 0.05, 7, 0, 13)):
        assert not np.isclose(a, other).any()  # another seed, another step: other draws


def test_sensor_noise_moves_a_sensing_controller_and_not_a_blind_one():
    _, quiet = _record([*WORM, "controller=sensing"])
    _, noisy = _record([*WORM, "controller=sensing", "sim.sensor_noise=0.05"])
    _, reseeded = _record([*WORM, "controller=sensing", "sim.sensor_noise=0.05", "sim.sensor_noise_seed=1"])
    assert quiet.voxels is not None and noisy.voxels is not None
    assert not np.array_equal(noisy.fitness_mm, quiet.fitness_mm) and not np.array_equal(noisy.fitness_mm, reseeded.fitness_mm)
    read, true = noisy.voxels["senses"][:, 0], quiet.voxels["senses"][:, 0]  # the first step: the same state, read noisily
    assert not np.array_equal(read, true) and (np.abs(read - true) <= 0.5 * np.abs(true)).all()
    _, blind = _record([*WORM, "controller=nonsensing"])
    _, blind_noisy = _record([*WORM, "controller=nonsensing", "sim.sensor_noise=0.05"])
    np.testing.assert_array_equal(blind.fitness_mm, blind_noisy.fitness_mm)


def test_the_perturbations_follow_the_configs_own_values_and_the_controller():
    cfg = compose_main([*WORM, "controller=sensing", "sim.command_delay=2"])
    got = perturbations.overrides(cfg, uses_sensing=True)
    assert got["command-late"] == ["sim.command_delay=3"] and got["sensor-noise"] == ["sim.sensor_noise=0.05"]
    assert "sensor-noise" not in perturbations.overrides(cfg, uses_sensing=False)
    assert list(perturbations.overrides(cfg, False)) == perturbations.names(False)


def _curve(run) -> list[str]:
    return [r["best_fitness_mm"] for r in csv.DictReader((run / records.HISTORY).open())]


ROBUST = [*WORM, "controller=sensing", "ea.robust=true", "ea.n_pop=6", "ea.n_gen=2"]


@pytest.mark.slow
def test_robust_evolution_draws_from_the_set_by_seed_and_theta_and_records_the_nominal_distance(tmp_path, monkeypatch):
    cfg = compose_main(ROBUST)
    problem = search(check_main(cfg), capacity=7, nthread=1)
    assert isinstance(problem, RobustSearch) and not problem.nominal
    assert list(problem.worlds) == perturbations.names(True)
    theta = problem.random(np.random.default_rng(0), 40)
    drawn = problem.draw(theta)
    np.testing.assert_array_equal(drawn, problem.draw(theta.copy()))  # a function of the individual alone
    np.testing.assert_array_equal(drawn[5:], problem.draw(theta[5:]))
    assert len(set(drawn.tolist())) >= 5  # 40 draws over 9 worlds
    fit, _ = problem.fitness(theta[:7])
    for i in range(7):  # each individual's fitness is its drawn world's plain evaluation
        p = problem._parts[drawn[i]]
        assert fit[i] == p.evaluator.evaluate(theta[i : i + 1], p.gravity[p.evolution]).fitness_mm[0]
    results = [main.run(compose_main(ROBUST), tmp_path / f"r{k}") for k in (0, 1)]
    assert results[0].fitness_mm == results[1].fitness_mm  # the same seed, the same run
    interrupted_run(compose_main(ROBUST), tmp_path / "cut", monkeypatch, after=1)
    resumed = main.run(compose_main([*ROBUST, "resume=true"]), tmp_path / "cut")
    assert resumed.fitness_mm == results[0].fitness_mm  # killed and resumed: the same run
    assert _curve(tmp_path / "cut") == _curve(tmp_path / "r0")
    best = records.read_json(tmp_path / "r0" / records.BEST)
    plain = build(compose_main(WORM + ["controller=sensing"]), 1, 1)
    assert best["fitness_mm"] == plain.evaluator.evaluate(np.array([best["theta"]])).fitness_mm[0]  # recorded at nominal


def test_robust_evolution_refuses_an_evolved_body():
    with pytest.raises(ConfigError, match="ea.robust"):
        check_main(compose_main(["experiment=smoke", "morph=direct", "controller=distributed", "ea.robust=true"]))
