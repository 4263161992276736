"""Learn a walking policy with Stable-Baselines3's PPO on vsr_mj's Gymnasium env.

    # CPU torch first: a plain `pip install stable-baselines3` pulls torch's CUDA stack (GBs)
    pip install torch --index-url https://download.pytorch.org/whl/cpu
    pip install stable-baselines3
    python examples/ppo.py [--morph worm] [--steps 300000] [--out outputs/ppo]

Four copies of the robot (`sim=fast`, each action held for 4 control steps, normalised
observations) feed PPO with SB3's defaults; `VecNormalize` scales the rewards (and, with its
running statistics, the observations). Every `--eval-every` steps the deterministic policy walks
one episode on a fresh copy, with the observation statistics frozen: its return is the distance
(mm) its centre of mass travelled along +x, the number an evolved controller is judged by.
Writes `curve.csv` (steps, distance mm, seconds), `curve.png` and the policy (`policy.zip`,
`vecnormalize.json`: SB3's own zip and the statistics as JSON, nothing pickled).

Patience: PPO looks like failure for its first 100k steps (a policy that stands still); on the
worm it walks from about 125k on. The measured curve is in docs/results.md ("Learning curves: PPO and CEM").
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from vsr_mj.gym import VoxelRobotEnv
from vsr_mj.system import records
from vsr_mj.views import plots


def make_env(overrides, action_repeat):
    return lambda: VoxelRobotEnv(overrides, action_repeat=action_repeat, normalize_obs=True)


def distance(model, env: VoxelRobotEnv, normalizer) -> float:
    """One episode of the deterministic policy: its return, the distance walked (mm)."""
    obs, _ = env.reset()
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(normalizer.normalize_obs(obs[None]), deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action[0])
        total += reward
        done = terminated or truncated
    return total


def main(argv=None) -> list[dict]:
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    except ImportError as e:
        raise SystemExit(f"examples/ppo.py needs Stable-Baselines3 ({e}); install CPU torch first, see this file's docstring") from None
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--morph", default="worm")
    ap.add_argument("--sim", default="fast", help="sim preset (conf/sim)")
    ap.add_argument("--n-sim", type=int, default=None, help="control steps per episode (default: the preset's)")
    ap.add_argument("--action-repeat", type=int, default=4)
    ap.add_argument("--envs", type=int, default=4, help="copies stepped together")
    ap.add_argument("--steps", type=int, default=300_000, help="env steps in all (each holds an action for --action-repeat control steps)")
    ap.add_argument("--n-steps", type=int, default=2048, help="PPO's rollout length per copy")
    ap.add_argument("--eval-every", type=int, default=25_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("outputs/ppo"))
    args = ap.parse_args(argv)

    overrides = [f"morph={args.morph}", f"sim={args.sim}"] + ([f"sim.n_sim={args.n_sim}"] if args.n_sim else [])
    venv = VecNormalize(DummyVecEnv([make_env(overrides, args.action_repeat)] * args.envs), gamma=0.99)
    venv.seed(args.seed)
    model = PPO("MlpPolicy", venv, n_steps=args.n_steps, batch_size=64, seed=args.seed, device="cpu", verbose=0)
    probe = make_env(overrides, args.action_repeat)()
    curve: list[dict] = []
    t0 = time.perf_counter()

    def evaluate(steps: int) -> None:
        venv.training = False  # freeze the observation statistics while the policy is measured
        d = distance(model, probe, venv)
        venv.training = True
        curve.append({"steps": steps, "distance_mm": d, "seconds": time.perf_counter() - t0})
        print(f"  {steps:8d} steps: deterministic policy walks {d:7.1f} mm ({curve[-1]['seconds']:.0f} s)", flush=True)

    class Every(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps // args.eval_every > (self.num_timesteps - args.envs) // args.eval_every:
                evaluate(self.num_timesteps)
            return True

    print(f"PPO on {args.morph}, {args.envs} copies, {args.steps:,} steps of {args.action_repeat} control steps ({args.sim})", flush=True)
    evaluate(0)
    model.learn(total_timesteps=args.steps, callback=Every())
    if curve[-1]["steps"] != model.num_timesteps:
        evaluate(model.num_timesteps)
    args.out.mkdir(parents=True, exist_ok=True)
    records.write_csv(args.out / "curve.csv", list(curve[0]), curve)
    model.save(args.out / "policy.zip")
    stats = {
        "obs_mean": venv.obs_rms.mean.tolist(),
        "obs_var": venv.obs_rms.var.tolist(),
        "clip_obs": venv.clip_obs,
        "epsilon": venv.epsilon,
    }
    records.write_text(args.out / "vecnormalize.json", json.dumps(stats, indent=1))
    _plot(curve, args.out / "curve.png", f"PPO (Stable-Baselines3), {args.morph}, {args.envs} copies, action repeat {args.action_repeat}")
    print(f"final deterministic policy: {curve[-1]['distance_mm']:.1f} mm; wrote {args.out}/curve.csv, curve.png, policy.zip")
    return curve


def _plot(curve, path: Path, title: str) -> None:
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot([r["steps"] for r in curve], [r["distance_mm"] for r in curve], marker="o")
    ax.set_xlabel("env steps")
    ax.set_ylabel("deterministic policy's distance (mm)")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    plots.save_figure(fig, path, dpi=110)


if __name__ == "__main__":
    main()
    sys.exit(0)
