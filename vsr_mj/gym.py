"""Gymnasium environments on vsr_mj's robots, for learning controllers (`pip install 'vsr_mj[gym]'`).

    import gymnasium
    import vsr_mj.gym  # registers vsr_mj/VoxelRobot-v0

    env = gymnasium.make("vsr_mj/VoxelRobot-v0", overrides=["morph=biped", "env=hilly"])
    envs = gymnasium.make_vec("vsr_mj/VoxelRobot-v0", num_envs=32, vectorization_mode="vector_entry_point")
    env = vsr_mj.gym.VoxelRobotEnv.from_run("outputs/direct-even-nonsensing/seed0")  # a run's best body

The world is the one `python -m vsr_mj.main` composes from the same Hydra overrides (morph,
physics, sim, env: its evolution scenario's gravity and its terrain), stepped by the evaluator's
`vsr_mj.physics.simulation.Simulation`, so a policy meets the same physics as an evolved controller.

- Observation (3n + 1,), float32 by default (`observation_dtype`): the sensing controller's
  inputs (eq. 3), voxel by voxel (side m, speed m/s, acceleration m/s^2 of voxel 0, then voxel
  1, ...), then the drive sin(2 pi f k dt) of the next control step (f:
  `controller.frequency_hz`). `Observations` (`env.observations`) holds the layout's names, its
  finite bounds and the scale it is normalised by: sides in [0, 2 s0] (a voxel past twice its
  rest side has torn), speeds in [0, 10 m/s] (15x the fastest voxel of evolved and random
  controllers, 0.67 m/s) and accelerations in [0, 2 x 10 m/s / dt] (a speed change of at most
  twice the bound per control step dt); values outside are clipped. `normalize_obs=True` gives
  (side - s0) / delta_s, speed / 0.1 m/s and acceleration dt / 0.1 m/s instead: values of
  order 1 (the raw ones span 1e-14 to 5,000) at every timestep.
- Action (n,) in [-1, 1]: the target sides s0 + delta_s a (eq. 2, `controller.delta_s_m`). As
  every command, it acts from the control step after the one it is given for
  (`physics.command_acts: next_step`, the paper's engine's order), so the first of an env step's
  `action_repeat` control steps still has the previous action's sides.
- Reward: the centre of mass's +x progress during the step, in mm (an episode's return is the
  evaluator's fitness of the same controls).
- Episode: `sim.n_sim` control steps; each env step holds its action for `action_repeat` of
  them (which must divide n_sim), so an episode is n_sim / action_repeat steps, then truncated. A
  copy whose simulation diverges (the evaluator's rule, `Simulation.diverged`: a MuJoCo error or
  warning, a non-finite state, here checked at every control step) terminates with reward 0, a
  zero observation and `info["diverged"]`.
- `render_mode="rgb_array"`: the run videos' off-screen camera and colours (`vsr_mj.render`).

`VoxelRobotVectorEnv` steps P copies on one `mujoco.batch.Batch` (next-step autoreset); copy i
is bit for bit the single env given the same actions, at any number of Batch threads.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from vsr_mj.config import ConfigError, check_arguments, compose
from vsr_mj.evaluation.build import build
from vsr_mj.physics.simulation import Simulation, route_mujoco_warnings
from vsr_mj.render import FrameRenderer
from vsr_mj.system import cores
from vsr_mj.system.cores import usable_cores

ENV_ID = "vsr_mj/VoxelRobot-v0"


class _World:
    """P copies of one robot's world, each with its own clock, on one Simulation."""

    def __init__(self, overrides: Sequence[str], cfg, P: int, action_repeat: int, nthread: int | None, allowed_controllers=None):
        check_arguments(overrides, nthread, action_repeat=(action_repeat, 1_000_000))
        cfg = cfg if cfg is not None else compose(list(overrides))
        n_sim = int(cfg.sim.n_sim)
        if n_sim % action_repeat:
            raise ConfigError(f"action_repeat: {action_repeat} does not divide sim.n_sim = {n_sim}")
        route_mujoco_warnings()
        nthread = min(nthread or cfg.sim.nthread or usable_cores(), P)
        parts = build(cfg, capacity=None, allowed_controllers=allowed_controllers)  # the world only: the gym steps its own Simulation
        self.cfg, self.robot, self.P = cfg, parts.robot, P
        m = self.robot.model  # before P copies are allocated (the Batch's check, `vsr_mj.evaluation.build`)
        cores.check_memory(P * 8 * 16 * (m.nq + m.nv + m.nbody), f"{P:,} copies of this {self.robot.n}-voxel robot", "lower num_envs")
        self.sim = Simulation(self.robot, P, nthread)
        self.sensor = self.robot.sensor(P)
        self.n_sim, self.repeat = n_sim, int(action_repeat)
        self.steps = n_sim // self.repeat
        c = cfg.controller
        self.s0, self.delta_s = float(cfg.physics.side_m), float(c.delta_s_m)
        self.omega_dt = 2.0 * np.pi * float(c.frequency_hz) * self.robot.control_period_s
        self.dg = self.sim.gravity_offsets(parts.gravity[parts.evolution])
        self._x_cols = self.robot.index.pos_cols[:, 0]  # qpos columns of the voxels' x: the CoM's x is their mean
        n = self.robot.n
        self.n_obs = 3 * n + 1
        self.k = np.zeros(P, dtype=np.int64)  # each copy's control step
        self.alive = np.ones(P, dtype=bool)
        self.senses = np.zeros((P, n, 3))
        self.sides = np.full((P, n), self.s0)
        self.sim.reset(P)

    def restart(self, ids: np.ndarray) -> None:
        self.sim.restart(ids)
        self.sensor.reset(ids)
        self.k[ids] = 0
        self.alive[ids] = True
        self.sides[ids] = self.s0
        self.senses[ids] = self.sensor.read(self.sim.qpos[: self.P], self.sim.qvel[: self.P])[ids]

    def observe(self) -> np.ndarray:
        obs = np.empty((self.P, self.n_obs))
        obs[:, :-1] = self.senses.reshape(self.P, -1)
        obs[:, -1] = np.sin(self.omega_dt * self.k)
        return obs  # raw: `_observe` clips, normalises and zeroes the diverged copies

    def step(self, actions: np.ndarray, ids) -> tuple[np.ndarray, np.ndarray]:
        """Hold `actions` (P, n) for `repeat` control steps on the live copies among `ids` (indices or a slice).

        Returns:
            (reward mm (P,), diverged now (P,) bool); copies outside `ids` get 0 and False.
        """
        P, sim, r = self.P, self.sim, self.robot
        qpos, qvel = sim.qpos[:P], sim.qvel[:P]
        run = np.zeros(P, dtype=bool)
        run[ids] = True
        run &= self.alive
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (P, r.n):
            raise ValueError(f"action: expected {r.n} numbers per copy, got shape {a.shape[1:] if a.ndim > 1 else a.shape}")
        if not np.isfinite(a[ids]).all():
            raise ValueError("action: NaN or infinite values; actions are target sides in [-1, 1]")
        everyone = bool(run.all())  # the common case: every copy steps, no index lists
        if everyone:
            self.sides[:] = self.s0 + self.delta_s * np.clip(a, -1.0, 1.0)
        else:
            self.sides[run] = self.s0 + self.delta_s * np.clip(a[run], -1.0, 1.0)  # idle copies hold still
        diverged = np.zeros(P, dtype=bool)
        x0 = qpos[:, self._x_cols].mean(axis=1)
        for _ in range(self.repeat):
            if not everyone:
                live = np.flatnonzero(run & ~diverged)
                if not len(live):
                    break
            sim.set_sides(self.sides)
            if self.dg is not None:
                sim.apply_gravity(self.dg[np.minimum(self.k, self.n_sim - 1)])  # each copy at its own clock
            bad = sim.diverged(sim.step(None if everyone else live), run)  # the state too, at every step
            senses = self.sensor.read(qpos, qvel)
            if everyone:
                self.k += 1
                self.senses[:] = senses
            else:
                self.k[live] += 1
                self.senses[live] = senses[live]
            if bad:
                diverged[list(bad)] = True
                everyone = False
        x1 = qpos[:, self._x_cols].mean(axis=1)
        ok = run & ~diverged
        reward = np.where(ok, (x1 - x0) * 1e3, 0.0)
        self.alive &= ~diverged
        return reward, diverged


SPEED_BOUND_M_S = 10.0  # the observation bound on a voxel's speed (module docstring)
SPEED_SCALE_M_S = 0.1  # normalize_obs: speeds in units of this, accelerations in units of it per control step


@dataclasses.dataclass(frozen=True)
class Observations:
    """The observation vector's layout, bounds and normalisation (the module docstring says why).

    Attributes:
        names: (3n + 1,) "side_0", "speed_0", "acceleration_0", ..., "drive".
        low, high: (3n + 1,) finite bounds of the raw values (SI units); observations are clipped to them.
        centre, scale: raw = centre + scale * normalised, for `normalize_obs=True`.
        normalized: whether the env returns normalised values (then its space's bounds are
            (low - centre) / scale and (high - centre) / scale).
    """

    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    centre: np.ndarray
    scale: np.ndarray
    normalized: bool

    @classmethod
    def of(cls, world: _World, normalized: bool) -> Observations:
        n, s0, dt = world.robot.n, world.s0, world.robot.control_period_s
        names = tuple(f"{q}_{i}" for i in range(n) for q in ("side", "speed", "acceleration")) + ("drive",)
        low = np.concatenate([np.zeros(3 * n), [-1.0]])
        high = np.concatenate([np.tile([2.0 * s0, SPEED_BOUND_M_S, 2.0 * SPEED_BOUND_M_S / dt], n), [1.0]])
        centre = np.concatenate([np.tile([s0, 0.0, 0.0], n), [0.0]])
        scale = np.concatenate([np.tile([world.delta_s, SPEED_SCALE_M_S, SPEED_SCALE_M_S / dt], n), [1.0]])
        return cls(names, low, high, centre, scale, bool(normalized))

    def __call__(self, raw: np.ndarray, dtype) -> np.ndarray:
        """Raw observations (..., 3n + 1) as the env returns them: clipped, normalised if asked, cast."""
        out = np.clip(raw, self.low, self.high)
        if self.normalized:
            out = (out - self.centre) / self.scale
        return out.astype(dtype, copy=False)

    def space(self, dtype) -> spaces.Box:
        low, high = (
            (self.low, self.high)
            if not self.normalized
            else ((self.low - self.centre) / self.scale, (self.high - self.centre) / self.scale)
        )
        return spaces.Box(low.astype(dtype), high.astype(dtype), (len(self.names),), dtype)


def _observe(world: _World, layout: Observations, dtype) -> np.ndarray:
    """The env's observations of every copy: a diverged copy's is zero."""
    out = layout(world.observe(), dtype)
    out[~world.alive] = 0
    return out


def _spaces(world: _World, normalized: bool, dtype) -> tuple[Observations, spaces.Box, spaces.Box]:
    dtype = np.dtype(dtype)
    if dtype not in (np.float32, np.float64):
        raise ValueError(f"observation_dtype: must be float32 or float64, got {dtype}")
    layout = Observations.of(world, normalized)
    act = spaces.Box(-1.0, 1.0, (world.robot.n,), np.float32)
    return layout, layout.space(dtype), act


def _run_config(run_dir):
    """The world of a run's best (`vsr_mj.views.replay.best_config`): its body (an evolved one as fixed voxels), physics, sim, env."""
    from vsr_mj.views.replay import best_config

    return best_config(run_dir)[1]


class VoxelRobotEnv(gymnasium.Env):
    """One voxel robot (see the module docstring).

    Args:
        overrides: Hydra overrides of vsr_mj's config (`["morph=biped", "env=hilly"]`).
        cfg: a composed config instead of `overrides`.
        action_repeat: control steps per env step (divides sim.n_sim).
        normalize_obs: observations of order 1 (`Observations`) instead of SI values.
        observation_dtype: float32 (what RL libraries expect) or float64 (the simulation's
            values exactly, e.g. to compare with the evaluator).
        render_mode: None or "rgb_array"; width, height: its frame size.
        allowed_controllers: for a config read from a record (`from_run`), the controller classes
            that may be imported; None (the default) for a config of your own.

    Attributes:
        observations: the observation vector's names, bounds and scale (`Observations`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        overrides: Sequence[str] = (),
        *,
        cfg=None,
        action_repeat: int = 1,
        normalize_obs: bool = False,
        observation_dtype=np.float32,
        render_mode=None,
        width=320,
        height=240,
        allowed_controllers=None,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: {render_mode!r} is not one of None, 'rgb_array'")
        self._world = _World(overrides, cfg, 1, action_repeat, 1, allowed_controllers)
        self.observations, self.observation_space, self.action_space = _spaces(self._world, normalize_obs, observation_dtype)
        self.render_mode, self._size, self._renderer = render_mode, (width, height), None
        self.robot = self._world.robot

    @classmethod
    def from_run(cls, run_dir, allowed_controllers: Sequence[str] = (), **kwargs) -> VoxelRobotEnv:
        """The env of a run's best body, in the world it was evolved in (its best.json), e.g. a
        co-design run's evolved body; `kwargs` as the constructor's (not `overrides`, `cfg`).

        A record names its controller's class; one that is not built in is imported (its code
        runs) only if listed in `allowed_controllers`, as `python -m vsr_mj.render --allow-controller`."""
        return cls(cfg=_run_config(run_dir), allowed_controllers=tuple(allowed_controllers), **kwargs)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._world.restart(np.arange(1))
        return self._observe()[0], {"step": 0}

    def step(self, action):
        w = self._world
        if not w.alive[0] or w.k[0] >= w.n_sim:
            raise RuntimeError("step() after the episode ended: call reset()")
        reward, diverged = w.step(np.asarray(action, dtype=np.float64)[None], np.arange(1))
        info = {"step": int(w.k[0]) // w.repeat, "diverged": bool(diverged[0])}
        truncated = bool(w.k[0] >= w.n_sim) and not diverged[0]
        return self._observe()[0], float(reward[0]), bool(diverged[0]), truncated, info

    def _observe(self) -> np.ndarray:
        return _observe(self._world, self.observations, self.observation_space.dtype)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        w = self._world
        if self._renderer is None:
            self._renderer = FrameRenderer.live(w.robot, *self._size, w.s0, w.delta_s)
        return self._renderer.draw(w.sim.qpos[0], w.sides[0])

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class VoxelRobotVectorEnv(VectorEnv):
    """`num_envs` copies of one voxel robot on one Batch, next-step autoreset.

    Args: as `VoxelRobotEnv`, and num_envs; nthread: Batch threads (default: `sim.nthread`,
        else the usable cores, at most num_envs). Rewards are float64 (the mm the evaluator counts).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        overrides: Sequence[str] = (),
        *,
        cfg=None,
        action_repeat: int = 1,
        nthread: int | None = None,
        normalize_obs: bool = False,
        observation_dtype=np.float32,
        render_mode=None,
        width=320,
        height=240,
        allowed_controllers=None,
    ):
        check_arguments(overrides, nthread, num_envs=(num_envs, 1_000_000))
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: {render_mode!r} is not one of None, 'rgb_array'")
        self.num_envs = int(num_envs)
        self._world = _World(overrides, cfg, self.num_envs, action_repeat, nthread, allowed_controllers)
        self.observations, self.single_observation_space, self.single_action_space = _spaces(self._world, normalize_obs, observation_dtype)
        self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.render_mode, self._size, self._renderer = render_mode, (width, height), None
        self._done = np.zeros(self.num_envs, dtype=bool)
        self.robot = self._world.robot

    @classmethod
    def from_run(cls, run_dir, num_envs: int = 1, allowed_controllers: Sequence[str] = (), **kwargs) -> VoxelRobotVectorEnv:
        """`num_envs` copies of a run's best body in its world (`VoxelRobotEnv.from_run`, `allowed_controllers` too)."""
        return cls(num_envs, cfg=_run_config(run_dir), allowed_controllers=tuple(allowed_controllers), **kwargs)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._world.restart(np.arange(self.num_envs))
        self._done[:] = False
        return _observe(self._world, self.observations, self.single_observation_space.dtype), {}

    def step(self, actions):
        w, P = self._world, self.num_envs
        if self._done.any():
            restart = np.flatnonzero(self._done)
            w.restart(restart)
            running = np.flatnonzero(~self._done)
        else:
            restart, running = np.empty(0, dtype=np.int64), slice(None)
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (P, w.robot.n):  # never reshaped: a flat or transposed batch is a mistake
            raise ValueError(f"actions: expected shape ({P}, {w.robot.n}) (num_envs, voxels), got {a.shape}")
        reward, diverged = w.step(a, running)
        truncated = (w.k >= w.n_sim) & ~diverged
        truncated[restart] = False
        terminated = diverged.copy()
        self._done = terminated | truncated
        return _observe(w, self.observations, self.single_observation_space.dtype), reward, terminated, truncated, {"diverged": diverged}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        w = self._world
        if self._renderer is None:
            self._renderer = FrameRenderer.live(w.robot, *self._size, w.s0, w.delta_s)
        return tuple(self._renderer.draw(w.sim.qpos[i], w.sides[i]) for i in range(self.num_envs))

    def close_extras(self, **kwargs):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def register() -> None:
    """Register `vsr_mj/VoxelRobot-v0` with gymnasium (done on import; idempotent)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="vsr_mj.gym:VoxelRobotEnv", vector_entry_point="vsr_mj.gym:VoxelRobotVectorEnv")


register()
