"""Throughput of the Gymnasium vector env next to the evaluator's, side by side in one run.

    python -m benchmarks.gym_env [--morph worm] [--sim paper fast] [--pop 31] [--steps 2000] [--repeat 3]

Per sim preset and morphology: `VoxelRobotVectorEnv` with P copies (one Batch, all usable
cores) stepped with random actions in [-1, 1] (action_repeat 1, and 10), against
`Evaluator.evaluate` of P random sensing controllers for the same number of control steps. Both
are reported as simulated control steps per second (all copies together) and as microseconds
per control step per copy per core; the fastest of --repeat counts, and the two are timed in
turn, repetition by repetition.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from vsr_mj.config import compose
from vsr_mj.evaluation.build import build
from vsr_mj.system.cores import usable_cores


def time_env(envs, steps: int, rng) -> float:
    envs.reset()
    actions = rng.uniform(-1.0, 1.0, (steps, *envs.action_space.shape))
    t = time.perf_counter()
    for a in actions:
        envs.step(a)
    return time.perf_counter() - t


def main(argv=None) -> list[dict]:
    from vsr_mj.gym import VoxelRobotVectorEnv

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--morph", nargs="+", default=["worm", "tripod"])
    ap.add_argument("--sim", nargs="+", default=["paper", "fast"])
    ap.add_argument("--pop", type=int, default=31)
    ap.add_argument("--steps", type=int, default=2000, help="control steps timed")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    cores = usable_cores()
    print(f"{cores} usable cores, P = {args.pop}, {args.steps} control steps; {time.strftime('%Y-%m-%d')}")
    print("| sim | morph | runner | control steps / s | us / step / copy / core | x evaluator |")
    print("|---|---|---|---|---|---|")
    rows = []
    rng = np.random.default_rng(0)
    for sim in args.sim:
        for morph in args.morph:
            over = [f"morph={morph}", "controller=sensing", f"sim={sim}", f"sim.n_sim={args.steps}"]
            cfg = compose(over)
            b = build(cfg, args.pop)
            theta = b.controller.random(rng, args.pop)
            b.evaluator.evaluate(theta[:1])
            envs = {r: VoxelRobotVectorEnv(args.pop, cfg=cfg, action_repeat=r) for r in (1, 10)}
            best = {"evaluator": np.inf, **{f"vector env, repeat {r}": np.inf for r in envs}}
            for _ in range(args.repeat):
                t = time.perf_counter()
                b.evaluator.evaluate(theta)
                best["evaluator"] = min(best["evaluator"], time.perf_counter() - t)
                for r, e in envs.items():
                    best[f"vector env, repeat {r}"] = min(best[f"vector env, repeat {r}"], time_env(e, args.steps // r, rng))
            nth = b.evaluator.nthread
            for name, sec in best.items():
                steps = args.steps * args.pop
                row = {"sim": sim, "morph": morph, "runner": name, "steps_s": steps / sec, "us": sec * nth / steps * 1e6}
                row["x"] = sec / best["evaluator"]
                rows.append(row)
                print(f"| {sim} | {morph} | {name} | {row['steps_s'] / 1e3:.1f} k | {row['us']:.2f} | {row['x']:.2f} |", flush=True)
    return rows


if __name__ == "__main__":
    main()
    sys.exit(0)
