"""Gravity schedules (eq. 4-7), user-defined scenarios, and gravity acting on the simulation."""

import numpy as np
import pytest
from conftest import compose_main

from vsr_mj.evaluation.build import build
from vsr_mj.physics import environment

DT, N_SIM = 1.4e-4, 10_000


def schedules(env="uneven"):
    cfg = compose_main([f"env={env}"])
    return {name: environment.scenario(cfg.scenarios, name, N_SIM) for name in cfg.scenarios}


def test_uneven_schedule_is_eq_4():
    g = schedules()["uneven"]
    k = np.arange(N_SIM)
    f_g = 2.0 / (DT * N_SIM)  # 1.43 Hz
    assert f_g == pytest.approx(1.43, abs=0.005)
    np.testing.assert_allclose(g[:, 0], np.sin(2 * np.pi * f_g * k * DT), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 9.8, rtol=1e-14)
    assert np.all(g[:, 1] == 0) and np.all(g[:, 2] < 0)


def test_validation_schedules_are_eq_5_to_7():
    s = schedules()
    k = np.arange(N_SIM)
    f_g = 2.0 / (DT * N_SIM)
    np.testing.assert_array_equal(s["flat"], np.tile([0.0, 0.0, -9.8], (N_SIM, 1)))
    assert np.all(s["step"][k <= N_SIM // 2, 0] == 0) and np.all(s["step"][k > N_SIM // 2, 0] == 3.0)
    np.testing.assert_allclose(s["sin"][:, 0], np.sin(5 * np.pi * f_g * k * DT), atol=1e-12)  # 2.5x eq. 4
    for g in s.values():
        np.testing.assert_allclose(np.linalg.norm(g, axis=1), 9.8, rtol=1e-14)


def test_env_configs_name_their_scenarios():
    cfg = compose_main(["env=uneven"])
    assert cfg.env.evolution == "uneven" and list(cfg.env.validation) == ["flat", "step", "sin"]
    assert compose_main(["env=even"]).env.evolution == "flat"


def test_user_scenario_in_yaml_without_code():
    cfg = compose_main(["+scenarios.ramp=[{type: ramp, start: 0.25, end: 0.75, from: 0, to: 2}]"])
    g = environment.scenario(cfg.scenarios, "ramp", 100)
    assert g[0, 0] == 0 and g[-1, 0] == 2.0 and g[50, 0] == pytest.approx(1.0)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 9.8)


def _held_at_rest(b):
    """Non-sensing parameters with amplitude 0 at s0: the robot just stands."""
    th = np.zeros((1, b.controller.n_params))
    th[:, 0::2] = b.controller.s0
    return th


def test_tilted_gravity_acts_like_the_model_gravity():
    """A constant g_x through the evaluator equals building the model with that gravity."""
    over = ["controller=nonsensing", "controller.params.amplitude_m=0", "sim.n_sim=3000", "morph=biped"]
    cfg = compose_main(over + ["+scenarios.tilt=[{type: constant, value: 9.0}]", "env.evolution=tilt"])
    b = build(cfg, 1)
    moved = b.evaluator.evaluate(_held_at_rest(b), b.gravity["tilt"]).fitness_mm[0]
    assert moved > 5.0  # tan(theta) = 9 / 3.9 > friction 1: the robot slides towards +x

    from vsr_mj.body.robot import Robot
    from vsr_mj.evaluation.evaluator import Evaluator

    g = b.gravity["tilt"][0]
    tilted = Robot(b.robot.morph, cfg.physics, cfg.sim, gravity=tuple(g))
    same = Evaluator(tilted, b.controller, 1).evaluate(_held_at_rest(b)).fitness_mm[0]
    assert same == pytest.approx(moved, rel=1e-4)  # the same physics, up to rounding over a 0.4 s slide
