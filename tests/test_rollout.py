"""The compiled evaluation (vsr_mj/evaluation/rollout.py) against the stepwise one: the same results, bit for bit."""

from pathlib import Path

import numpy as np
import pytest
from conftest import compose_main

from vsr_mj import controllers
from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot
from vsr_mj.evaluation import rollout
from vsr_mj.evaluation.build import build
from vsr_mj.evaluation.evaluator import Evaluator
from vsr_mj.physics.group import BodyGroup


def _both(overrides, P=6, seed=0, nthread=1, gravity=None, record_com=False):
    """(compiled, stepwise) evaluations of P random individuals of one config; their end states (and
    CoM trajectories, with `record_com`) equal, bit for bit."""
    out, states = [], []
    for compiled in ("true", "false"):
        cfg = compose_main([*overrides, f"sim.compiled={compiled}"])
        ev = build(cfg, P, nthread).evaluator
        assert (ev._runner is not None) == (compiled == "true")
        theta = ev.controller.random(np.random.default_rng(seed), P)
        out.append(ev.evaluate(theta, gravity(ev) if gravity else None, record_com=record_com))
        states.append(np.concatenate([ev.simulation.qpos[:P], ev.simulation.qvel[:P]], axis=1))
    finite = ~out[0].diverged
    np.testing.assert_array_equal(states[0][finite], states[1][finite])  # every coordinate, not only the distance
    if record_com:
        np.testing.assert_array_equal(out[0].com, out[1].com)  # nan after a divergence in both
    return out


CASES = [
    ["morph=worm", "controller=nonsensing"],
    ["morph=biped", "controller=sensing"],
    ["morph=tripod", "controller=sensing"],
    ["morph=tripod", "controller=nonsensing", "physics.command_acts=same_step"],
    ["morph=biped", "controller=sensing", "physics.floor_depth=measured", "physics.bond_damper=length_rate"],
    ["morph=worm", "controller=sensing", "physics.floor_depth=rest", "physics.bond_frame=small_angle"],
    ["morph=biped", "controller=nonsensing", "physics=physical", "physics.angular_damping_ratio=0"],
    ["morph=worm", "controller=sensing", "sim=fast"],  # several MuJoCo steps per control step
    ["morph=tripod", "controller=nonsensing", "env=hilly"],  # a terrain
    ["morph=biped", "controller=sensing", "sim.sensor_noise=0.05", "sim.command_delay=2"],  # the card's perturbations
    ["morph=worm", "controller=nonsensing", "sim.command_delay=1", "physics.command_acts=same_step"],
]


@pytest.mark.parametrize("overrides", CASES, ids=lambda o: " ".join(o))
def test_the_compiled_loop_gives_the_stepwise_result_bit_for_bit(overrides):
    fast, slow = _both(["sim=paper", "sim.n_sim=1500", *overrides], record_com=True)
    assert np.isfinite(fast.fitness_mm).all() and len(set(fast.fitness_mm.tolist())) == len(fast.fitness_mm)
    np.testing.assert_array_equal(fast.fitness_mm, slow.fitness_mm)


def test_uneven_gravity_compiled_is_the_stepwise_result():
    def schedule(ev):
        k = np.arange(ev.n_sim)
        return np.column_stack([2.0 * np.sin(k / 40.0), np.zeros_like(k, dtype=float), -9.8 + np.cos(k / 25.0)])

    fast, slow = _both(["sim=paper", "sim.n_sim=400", "morph=biped", "controller=sensing"], gravity=schedule, record_com=True)
    np.testing.assert_array_equal(fast.fitness_mm, slow.fitness_mm)


@pytest.mark.parametrize("nthread", [2, 3])
def test_any_thread_count_gives_the_one_thread_result(nthread):
    noisy = ["sim=paper", "sim.n_sim=300", "morph=tripod", "controller=sensing", "sim.sensor_noise=0.05"]
    one, _ = _both(noisy, P=7, nthread=1)
    many, _ = _both(noisy, P=7, nthread=nthread)
    np.testing.assert_array_equal(one.fitness_mm, many.fitness_mm)


def test_a_group_of_bodies_compiled_is_the_stepwise_result():
    cfg = compose_main(["controller=nonsensing", "sim=fast", "sim.n_sim=250"])
    base = build(cfg, 1, 1).robot
    shapes = [[[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 0, 0], [1, 0, 0], [1, 0, 1]], [[0, 0, 0], [0, 0, 1], [1, 0, 1]]]
    robots = [Robot(morphology.from_voxels(v, name=f"b{i}"), base.physics, base.sim) for i, v in enumerate(shapes)]
    ctrl = controllers.load(cfg.controller, 3, robots[0].control_period_s, voxels=robots[0].morph.voxels)
    bodies = np.array([2, 0, 1, 1, 0, 2], dtype=np.int64)
    theta = ctrl.random(np.random.default_rng(1), len(bodies))
    got = []
    for compiled in (True, False):
        ev = Evaluator(robots[0], ctrl, len(bodies), 1)
        if not compiled:
            ev._runner = None
        got.append(ev.evaluate(theta, group=BodyGroup(robots), bodies=bodies).fitness_mm)
    np.testing.assert_array_equal(got[0], got[1])
    assert len(set(got[0].tolist())) == len(bodies)


def test_a_simulation_that_diverges_stops_with_the_stepwise_message():
    """A timestep far past the stability limit: MuJoCo warns, both paths name the same step and warning."""
    overrides = [
        "sim=paper",
        "sim.timestep_s=0.004",
        "sim.n_sim=300",
        "morph=worm",
        "controller=nonsensing",
        "physics.youngs_modulus_pa=5e8",
    ]
    fast, slow = _both(overrides, P=3, record_com=True)
    assert fast.diverged.any() and np.isnan(fast.com[fast.diverged, -1]).all()
    np.testing.assert_array_equal(fast.diverged, slow.diverged)
    np.testing.assert_array_equal(fast.fitness_mm, slow.fitness_mm)
    assert fast.messages == slow.messages


def test_voxel_recordings_and_other_controllers_take_the_stepwise_path():
    cfg = compose_main(["sim=paper", "sim.n_sim=200", "morph=worm", "controller=distributed"])
    ev = build(cfg, 2, 1).evaluator
    policy = ev.controller.bind(ev.controller.random(np.random.default_rng(0), 2))
    assert rollout.policy_args(policy) is None  # the distributed controller: stepwise
    cfg = compose_main(["sim=paper", "sim.n_sim=200", "morph=worm", "controller=sensing"])
    ev = build(cfg, 2, 1).evaluator
    theta = ev.controller.random(np.random.default_rng(0), 2)
    recorded = ev.evaluate(theta, record_voxels=True)
    np.testing.assert_array_equal(recorded.fitness_mm, ev.evaluate(theta).fitness_mm)
    assert recorded.voxels is not None and np.isfinite(recorded.voxels["centres"]).all()


def test_the_tendon_form_and_mujocos_floor_say_why_they_are_not_compiled():
    for overrides, why in (("physics.bond_layout=beam", "tendon bonds"), ("physics.floor=mujoco", "MuJoCo's floor")):
        ev = build(compose_main(["sim=paper", "sim.n_sim=50", overrides]), 1, 1).evaluator
        assert ev._runner is None and why in ev.compiled_why_not


def test_the_kernels_caches_are_dropped_together_when_any_kernel_file_changes(tmp_path):
    """numba checks a cached function against its own file: `run` compiles in the kernels of other
    files, so every kernel's cache goes whenever any kernel source changes (and only then)."""
    import shutil
    from types import SimpleNamespace

    from vsr_mj.physics import kernels

    class Cache:
        cache_path, flushed = str(tmp_path / "cache"), 0

        def flush(self):
            self.flushed += 1

    functions = [SimpleNamespace(_cache=Cache()) for _ in range(3)]
    assert kernels.fresh_caches(functions, "a") == 3  # no stamp: made from sources unknown
    assert kernels.fresh_caches(functions, "a") == 0  # the same sources: kept
    assert kernels.fresh_caches(functions, "b") == 3 and [f._cache.flushed for f in functions] == [2, 2, 2]
    names = {f.__name__ for f in kernels.dispatchers()}
    assert {"run", "beam", "_contact", "floor_before", "mlp", "sines"} <= names  # the loop and what it compiles in
    folder = tmp_path / "src"
    shutil.copytree(Path(kernels.__file__).parent, folder, ignore=shutil.ignore_patterns("__pycache__"))
    before = kernels.sources_digest(folder)
    assert before == kernels.sources_digest()
    (folder / "beam.py").write_text((folder / "beam.py").read_text() + "\n# a change\n")
    assert kernels.sources_digest(folder) != before
