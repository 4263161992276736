"""Drive vsr_mj's evaluator with SciPy's differential evolution (no extra package).

    python examples/differential_evolution.py [--morph worm] [--controller nonsensing] [--generations 20]

`scipy.optimize.differential_evolution` needs finite bounds: `vsr_mj.Problem.lower/upper`.
With `vectorized=True` it hands over a whole population at once, which `problem.loss` simulates
`batch_size` at a time on one MuJoCo Batch.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy.optimize import differential_evolution

from vsr_mj import Problem


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--morph", default="worm")
    ap.add_argument("--controller", default="nonsensing")
    ap.add_argument("--sim", default="fast", help="sim preset (conf/sim)")
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--popsize", type=int, default=3, help="SciPy's multiplier: popsize x |theta| individuals")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("overrides", nargs="*", help="more Hydra overrides, e.g. sim.n_sim=1400")
    args = ap.parse_args(argv)

    problem = Problem([f"morph={args.morph}", f"controller={args.controller}", f"sim={args.sim}", *args.overrides])
    evaluations = [0]

    def loss(x: np.ndarray) -> np.ndarray:  # x: (n_params, S), SciPy's vectorised layout
        evaluations[0] += x.shape[1]
        return problem.loss(x.T)

    def report(intermediate_result):
        print(f"  {evaluations[0]:5d} evaluations: best {-intermediate_result.fun:7.1f} mm", flush=True)

    print(f"differential evolution on {problem.describe()}, {args.generations} generations")
    res = differential_evolution(
        loss,
        list(zip(problem.lower, problem.upper)),
        maxiter=args.generations,
        popsize=args.popsize,
        seed=args.seed,
        vectorized=True,
        updating="deferred",
        polish=False,
        tol=0,
        callback=report,
    )
    return {"distance_mm": float(-res.fun), "theta": res.x, "evaluations": evaluations[0]}


if __name__ == "__main__":
    main()
    sys.exit(0)
