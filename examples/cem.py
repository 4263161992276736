"""Learn a walking policy with the cross-entropy method on vsr_mj's Gymnasium vector env (numpy only).

    python examples/cem.py [--morph worm] [--iterations 20] [--pop 32] [--out outputs/cem]

The policy is linear in the normalised observation, a = tanh(W x + b): x (`normalize_obs=True`,
`vsr_mj.gym.Observations`) holds each voxel's sensed side as (s - s0) / delta_s, its speed in
units of 0.1 m/s and its acceleration in units of 0.1 m/s per control step, and the drive
sin(2 pi f t). Each iteration evaluates `--pop` policies at once, one per copy of
`VoxelRobotVectorEnv` (one Batch), keeps the best quarter and refits a diagonal Gaussian to it.
Writes `curve.csv` (per iteration: mean, best and elite-mean return, mm) and `curve.png`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from vsr_mj.gym import VoxelRobotVectorEnv
from vsr_mj.system import records
from vsr_mj.views import plots


def episode_returns(envs: VoxelRobotVectorEnv, W: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The return (mm, = distance walked) of policy i in copy i, for (P, n, m) W and (P, n) b."""
    obs, _ = envs.reset()
    total = np.zeros(envs.num_envs)
    done = np.zeros(envs.num_envs, dtype=bool)
    while not done.all():
        actions = np.tanh(np.einsum("pnm,pm->pn", W, obs) + b)
        obs, reward, terminated, truncated, _ = envs.step(actions)
        total += np.where(done, 0.0, reward)
        done |= terminated | truncated
    return total


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--morph", default="worm")
    ap.add_argument("--sim", default="fast", help="sim preset (conf/sim)")
    ap.add_argument("--n-sim", type=int, default=None, help="control steps per episode (default: the preset's)")
    ap.add_argument("--action-repeat", type=int, default=4)
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--pop", type=int, default=32)
    ap.add_argument("--elite", type=float, default=0.25, help="share of the population refitted to")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("outputs/cem"))
    args = ap.parse_args(argv)

    overrides = [f"morph={args.morph}", f"sim={args.sim}"] + ([f"sim.n_sim={args.n_sim}"] if args.n_sim else [])
    envs = VoxelRobotVectorEnv(args.pop, overrides, action_repeat=args.action_repeat, normalize_obs=True, observation_dtype=np.float64)
    n, m = envs.robot.n, len(envs.observations.names)
    rng = np.random.default_rng(args.seed)
    dim = n * m + n
    mean, std = np.zeros(dim), np.ones(dim)
    n_elite = max(2, int(round(args.elite * args.pop)))
    curve = []
    steps = int(envs.robot.sim.n_sim) // args.action_repeat
    print(f"CEM on {args.morph} ({n} voxels), {dim} parameters, population {args.pop}, {steps} steps per episode")
    for it in range(args.iterations):
        t = time.perf_counter()
        pop = mean + std * rng.standard_normal((args.pop, dim))
        returns = episode_returns(envs, pop[:, : n * m].reshape(args.pop, n, m), pop[:, n * m :])
        order = np.argsort(-returns, kind="stable")
        elite = pop[order[:n_elite]]
        mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.02
        row = {
            "iteration": it,
            "mean_mm": float(returns.mean()),
            "best_mm": float(returns[order[0]]),
            "elite_mean_mm": float(returns[order[:n_elite]].mean()),
            "seconds": time.perf_counter() - t,
        }
        curve.append(row)
        print(
            f"  {it:3d}: mean {row['mean_mm']:7.1f} mm, elite {row['elite_mean_mm']:7.1f}, best {row['best_mm']:7.1f} ({row['seconds']:.1f} s)"
        )
    envs.close()
    args.out.mkdir(parents=True, exist_ok=True)
    records.write_csv(args.out / "curve.csv", list(curve[0]), curve)
    _plot(curve, args.out / "curve.png", f"CEM, {args.morph}, {args.pop} policies per iteration")
    print(f"wrote {args.out / 'curve.csv'} and {args.out / 'curve.png'}")
    return curve


def _plot(curve, path: Path, title: str) -> None:
    plt = plots.pyplot()
    it = [r["iteration"] for r in curve]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot(it, [r["best_mm"] for r in curve], label="best")
    ax.plot(it, [r["elite_mean_mm"] for r in curve], label="elite mean")
    ax.plot(it, [r["mean_mm"] for r in curve], label="population mean")
    ax.set_xlabel("iteration")
    ax.set_ylabel("return = distance (mm)")
    ax.set_title(title, fontsize=10)
    ax.legend()
    fig.tight_layout()
    plots.save_figure(fig, path, dpi=110)


if __name__ == "__main__":
    main()
    sys.exit(0)
