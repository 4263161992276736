"""The linear stability limit: it predicts where the simulation itself starts to diverge."""

from __future__ import annotations

import copy
import logging
import types

import mujoco
import numpy as np
import pytest
from conftest import built, compose_main

from vsr_mj.evaluation.build import build
from vsr_mj.physics import stability
from vsr_mj.system.memo import Memo


def _floating_growth(robot, timestep_s: float, seconds: float = 0.8) -> float:
    """Bond deformation rate after `seconds` over its initial value, the robot floating from a kick.

    The deformation rate is the norm of the tendon velocities: zero for any rigid motion, so
    only the bond modes count.
    """
    m = mujoco.MjModel.from_xml_string(robot.xml)
    m.opt.timestep = timestep_s
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, robot.rest_key)
    d.qvel[:] = np.random.default_rng(0).normal(0.0, 1e-3, m.nv)
    mujoco.mj_forward(m, d)
    rate0 = np.linalg.norm(d.ten_velocity)
    mujoco.mj_step(m, d, nstep=int(round(seconds / timestep_s)))
    mujoco.mj_forward(m, d)
    rate = np.linalg.norm(d.ten_velocity)
    return float(rate / rate0) if np.isfinite(rate) else np.inf


@pytest.mark.parametrize("name", ["worm", "tripod"])
def test_limit_separates_decay_from_growth_on_the_simulation(name):
    robot = built(name)
    limit = stability.stable_timestep(robot)
    assert 0.5e-3 < limit < 2e-3  # about 1 ms for the built-ins with euler
    assert _floating_growth(robot, 0.9 * limit) < 1e-2  # the bond modes decay
    assert _floating_growth(robot, 1.1 * limit) > 10  # and a little above, they grow


def test_the_explicit_damping_is_what_limits_the_timestep():
    robot = built("worm")
    damped = stability.stable_timestep(robot)
    undamped = stability.stable_timestep(robot, damped=False)
    assert undamped > 2.5 * damped


def test_a_step_that_overflows_is_unstable_not_an_error():
    robot = built("worm")
    assert stability.spectral_radius(robot, 1e200) == np.inf  # numpy's eigvals refuses the infs of such a step map
    assert not stability.is_stable(robot, 1e200)


def test_analysis_does_not_alter_the_robot():
    robot = built("biped")
    before = (robot.model.opt.timestep, robot.model.opt.disableflags, robot.model.tendon_damping.copy())
    stability.stable_timestep(robot, damped=False)
    assert (robot.model.opt.timestep, robot.model.opt.disableflags) == before[:2]
    np.testing.assert_array_equal(robot.model.tendon_damping, before[2])


@pytest.mark.parametrize("layout, dt_ms", [("beam", 1.4), ("kernel", 2.0)])
def test_build_warns_and_the_warning_comes_true(caplog, layout, dt_ms):
    """Kernel bonds are checked on their tendon form, whose limit (1.0 ms) is below theirs (1.6-1.8 ms for the tripod)."""
    over = ["morph=tripod", "controller=nonsensing", f"sim.timestep_s={dt_ms * 1e-3}", "sim.n_sim=1000", f"physics.bond_layout={layout}"]
    with caplog.at_level(logging.WARNING, logger="vsr_mj.physics.stability"):
        parts = build(compose_main(over), 4)
    warned = [r.getMessage() for r in caplog.records if r.name == "vsr_mj.physics.stability"]
    assert len(warned) == 1 and f"sim.timestep_s = {dt_ms:g} ms" in warned[0]
    theta = parts.controller.random(np.random.default_rng(0), 4)
    with caplog.at_level(logging.ERROR, logger="vsr_mj.evaluation.evaluator"):
        assert parts.evaluator.evaluate(theta).diverged.all()


def test_build_is_silent_at_the_presets_and_for_other_integrators(caplog):
    # (the worm's finite-difference linearisation under `discrete` exceeds 1 at 0.14 ms: noise)
    for morph, over in (
        ("tripod", "sim=paper"),
        ("tripod", "sim=fast"),
        ("worm", "sim.integrator=discrete"),
        ("worm", "sim.integrator=rk4"),
    ):
        with caplog.at_level(logging.WARNING, logger="vsr_mj.physics.stability"):
            build(compose_main([f"morph={morph}", over]), 2)
    assert not [r for r in caplog.records if r.name == "vsr_mj.physics.stability"]


def test_a_timestep_at_the_edge_of_stability_is_warned_about(caplog):
    """sim=coarse (1 ms) is stable for the tripod (limit 1.02 ms) by too little: warned; the worm's is 1.3 ms."""
    with caplog.at_level(logging.WARNING, logger="vsr_mj.physics.stability"):
        build(compose_main(["morph=worm", "sim=coarse"]), 2)
        assert not [r for r in caplog.records if r.name == "vsr_mj.physics.stability"]
        build(compose_main(["morph=tripod", "sim=coarse"]), 2)
    warned = [r.getMessage() for r in caplog.records if r.name == "vsr_mj.physics.stability"]
    assert len(warned) == 1 and "sim.timestep_s = 1 ms is within 10 % of this robot's stability limit" in warned[0]


def test_integrators_that_cannot_be_linearised_still_build_and_run():
    parts = build(compose_main(["morph=worm", "controller=nonsensing", "sim.integrator=rk4", "sim.n_sim=50"]), 2)
    ev = parts.evaluator.evaluate(parts.controller.random(np.random.default_rng(0), 2))
    assert np.isfinite(ev.fitness_mm).all() and not ev.diverged.any()


@pytest.mark.parametrize("given", [None, "2"])
def test_a_process_of_vsr_mj_runs_one_blas_thread_unless_told_otherwise(given):
    """The check's eigenvalues gain nothing from BLAS threads (vsr_mj/system/blas.py): one, unless
    OPENBLAS_NUM_THREADS says otherwise; then as many as numpy alone gets (OpenBLAS caps a count
    above the machine's cores)."""
    import json
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given

    def openblas_threads(imports: str) -> list[int]:
        code = f"import {imports}, json, threadpoolctl; print(json.dumps(threadpoolctl.threadpool_info()))"
        pools = json.loads(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout)
        return [p["num_threads"] for p in pools if p["internal_api"] == "openblas"]

    threads = openblas_threads("vsr_mj, numpy")
    if not threads:
        pytest.skip("numpy here is not linked to OpenBLAS")
    assert threads == ([1] if given is None else openblas_threads("numpy"))


def test_a_body_built_again_is_analysed_once_and_any_change_to_its_model_is_analysed_anew(monkeypatch):
    calls = []
    fd = mujoco.mjd_transitionFD
    monkeypatch.setattr(mujoco, "mjd_transitionFD", lambda *a: calls.append(1) or fd(*a))
    monkeypatch.setattr(stability, "_RADII", Memo(256))
    first = stability.spectral_radius(built("biped"), 1.3e-3)
    assert stability.spectral_radius(built.__wrapped__("biped"), 1.3e-3) == first and len(calls) == 1  # a Robot built again
    stability.forget()
    assert stability.spectral_radius(built("biped"), 1.3e-3) == first and len(calls) == 2  # the memo gives what an analysis gives
    assert stability.spectral_radius(built("biped"), 1.4e-3) != first and len(calls) == 3  # another timestep
    assert stability.spectral_radius(built("biped"), 1.3e-3, damped=False) != first and len(calls) == 4  # no damping
    stiffer = types.SimpleNamespace(model=copy.copy(built("biped").model), rest_key=built("biped").rest_key)
    stiffer.model.tendon_stiffness[:] *= 4
    assert stability.spectral_radius(stiffer, 1.3e-3) > first and len(calls) == 5  # stiffer bonds: analysed, a larger radius
