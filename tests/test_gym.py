"""The Gymnasium environments (vsr_mj/gym.py): the checker, the vector env, the physics they share."""

import warnings

import numpy as np
import pytest
from conftest import compose_main

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from vsr_mj import gym as vg  # noqa: E402
from vsr_mj.config import ConfigError  # noqa: E402
from vsr_mj.evaluation.build import build  # noqa: E402
from vsr_mj.physics import kernels  # noqa: E402

SHORT = ["morph=worm", "sim=fast", "sim.n_sim=200"]


@pytest.mark.parametrize("normalize_obs", [False, True])
def test_the_single_env_passes_gymnasiums_checker_without_a_warning(normalize_obs):
    env = gymnasium.make(vg.ENV_ID, overrides=SHORT, normalize_obs=normalize_obs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # float32 spaces, finite bounds: nothing to warn about
        check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    space = env.observation_space
    assert obs.shape == (3 * 4 + 1,) and env.action_space.shape == (4,)
    assert obs.dtype == space.dtype == env.action_space.dtype == np.float32
    assert np.isfinite(space.low).all() and np.isfinite(space.high).all()
    sides = obs[0:-1:3]
    assert obs[-1] == 0.0 and np.allclose(sides, 0.0 if normalize_obs else 0.01)  # drive sin(0); every side s0 at rest


def test_normalised_observations_are_the_raw_ones_centred_and_scaled_and_stay_in_bounds():
    raw, norm = (vg.VoxelRobotEnv(SHORT, normalize_obs=flag, observation_dtype=np.float64) for flag in (False, True))
    layout = norm.observations
    assert layout.names[:3] == ("side_0", "speed_0", "acceleration_0") and layout.names[-1] == "drive"
    raw.reset(), norm.reset()
    rng = np.random.default_rng(0)
    seen = []
    for _ in range(60):
        a = rng.uniform(-1, 1, 4)
        o_raw, o_norm = raw.step(a)[0], norm.step(a)[0]
        assert np.allclose(layout.centre + layout.scale * o_norm, o_raw, rtol=1e-12, atol=1e-15)
        assert norm.observation_space.contains(o_norm) and raw.observation_space.contains(o_raw)
        seen.append(o_norm)
    seen = np.abs(np.array(seen))
    assert 0.5 < seen[:, 1:-1:3].max() < 50 and 0.5 < seen[:, 2:-1:3].max() < 50  # speeds and accelerations of order 1


def test_it_renders_rgb_arrays(needs_gl):
    env = vg.VoxelRobotEnv(SHORT, render_mode="rgb_array", width=96, height=64)
    env.reset()
    first = env.render()
    for _ in range(20):
        env.step(np.ones(4))
    assert first.shape == (64, 96, 3) and first.dtype == np.uint8 and first.std() > 5
    assert not np.array_equal(first, env.render())  # the voxels changed colour
    env.close()


def test_an_episode_is_the_evaluators_simulation_of_the_same_controller():
    # The sensing controller's MLP applied to the observations: the same sides as the evaluator's.
    cfg = compose_main(["morph=worm", "controller=sensing", "sim=fast", "sim.n_sim=400"])
    b = build(cfg, 1, 1)
    theta = b.controller.random(np.random.default_rng(3), 1)
    ev = b.evaluator.evaluate(theta, record_com=True, record_voxels=True)
    w1, b1, w2, b2 = (np.ascontiguousarray(a) for a in b.controller.unpack(theta))
    env = vg.VoxelRobotEnv(cfg=cfg, observation_dtype=np.float64)  # the simulation's values exactly
    obs, _ = env.reset()
    total, n = 0.0, b.robot.n
    for k in range(400):
        senses, drive = obs[:-1].reshape(1, n, 3), obs[-1]
        action = kernels.mlp(w1, b1, w2, b2, senses, drive, 0.0, 1.0, np.empty((1, n)))[0]
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        assert not terminated and truncated == (k == 399)
        assert np.array_equal(env._world.sim.qpos[0], ev.voxels["qpos"][0, k + 1])  # bit for bit
    assert total == pytest.approx(ev.fitness_mm[0], rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("nthread", [1, 2])
def test_the_vector_env_is_the_single_env_bit_for_bit(nthread):
    P, T = 5, 120
    actions = np.random.default_rng(0).uniform(-1, 1, (T, P, 4))
    venv = vg.VoxelRobotVectorEnv(P, SHORT, action_repeat=2, nthread=nthread)
    obs, _ = venv.reset(seed=0)
    seen, rewards, ends = [obs], [], []
    for t in range(T):
        obs, r, term, trunc, _ = venv.step(actions[t])
        seen.append(obs)
        rewards.append(r)
        ends.append(term | trunc)
    assert np.flatnonzero(np.array(ends).any(axis=1)).tolist() == [99]  # 200 control steps / 2 per env step
    for i in range(P):
        env = vg.VoxelRobotEnv(SHORT, action_repeat=2)
        o, _ = env.reset()
        mine, rew = [o], []
        for t in range(T):
            if t == 100:  # the vector env's next-step autoreset: the action is ignored
                o, _ = env.reset()
                mine.append(o)
                rew.append(0.0)
                continue
            o, r, term, trunc, _ = env.step(actions[t, i])
            mine.append(o)
            rew.append(r)
        assert np.array_equal(np.array(mine), np.array(seen)[:, i])
        assert np.array_equal(np.array(rew), np.array(rewards)[:, i])


def test_make_vec_builds_the_batch_env_and_a_terrain_env_feels_its_ground():
    venv = gymnasium.make_vec(vg.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", overrides=SHORT)
    assert isinstance(venv.unwrapped, vg.VoxelRobotVectorEnv) and venv.observation_space.shape == (3, 13)
    hilly = vg.VoxelRobotEnv(["morph=worm", "sim=fast", "sim.n_sim=200", "env=slope", "env.terrain.start=-20", "env.terrain.angle=20"])
    hilly.reset()
    assert hilly.robot.terrain.kind == "slope"
    z0 = hilly._world.sim.qpos[0, 2]
    assert z0 > 0.05  # lifted onto the slope it starts on


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"action_repeat": 3}, "action_repeat: 3 does not divide sim.n_sim = 200"),
        ({"action_repeat": 0}, "action_repeat: must be an integer from 1 to 1000000"),
        (
            {"overrides": ["morph=worm", "sim.n_sim=200", "env.terrain.type=volcano"]},
            "env.terrain.type: 'volcano' is not one of flat, hilly, steppy, slope",
        ),
    ],
)
def test_bad_arguments_are_clear_errors(kwargs, message):
    kwargs = {"overrides": SHORT, **kwargs}
    with pytest.raises(ConfigError, match=message):
        vg.VoxelRobotEnv(**kwargs)
    with pytest.raises(ConfigError, match="num_envs: must be an integer from 1 to 1000000"):
        vg.VoxelRobotVectorEnv(0, SHORT)


def test_a_diverging_copy_terminates_and_restarts_while_the_others_run_on():
    # 5 ms is 4x the worm's stability limit: its bond modes blow up within a few steps
    venv = vg.VoxelRobotVectorEnv(3, ["morph=worm", "sim.timestep_s=0.005", "sim.n_sim=400"])
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(100):
        obs, reward, term, trunc, info = venv.step(rng.uniform(-1, 1, (3, 4)))
        if term.any():
            break
    assert term.any() and np.array_equal(info["diverged"], term) and not trunc.any()
    i = int(np.flatnonzero(term)[0])
    assert reward[i] == 0.0 and np.all(obs[i] == 0.0)
    obs, reward, term, trunc, _ = venv.step(np.zeros((3, 4)))  # next-step autoreset of copy i
    assert not term[i] and reward[i] == 0.0 and obs[i, -1] == 0.0 and np.allclose(obs[i, 0:-1:3], 0.01)


def test_non_finite_or_misshapen_actions_are_refused():
    env = vg.VoxelRobotEnv(SHORT)
    env.reset()
    with pytest.raises(ValueError, match="NaN or infinite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="expected 4 numbers"):
        env.step(np.zeros(3))
    venv = vg.VoxelRobotVectorEnv(2, SHORT)
    venv.reset()
    for bad in (np.zeros(8), np.zeros((4, 2)), np.zeros((2, 3))):  # flat, transposed, short: never reshaped
        with pytest.raises(ValueError, match=r"actions: expected shape \(2, 4\)"):
            venv.step(bad)


def test_a_mujoco_warning_ends_that_copys_episode_as_diverged():
    import mujoco

    venv = vg.VoxelRobotVectorEnv(3, SHORT)
    venv.reset()
    venv._world.sim.batch.warning[1, int(mujoco.mjtWarning.mjWARN_BADQACC), 1] = 1  # as if MuJoCo had flagged copy 1
    obs, reward, term, trunc, info = venv.step(np.zeros((3, 4)))
    assert term.tolist() == [False, True, False] and info["diverged"].tolist() == [False, True, False]
    assert reward[1] == 0.0 and np.all(obs[1] == 0.0) and np.any(obs[0] != 0.0)  # copy 0 senses on
    obs, reward, term, _, _ = venv.step(np.zeros((3, 4)))  # restarted: the warning is forgotten
    assert not term.any()
