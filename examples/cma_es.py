"""Drive vsr_mj's evaluator with an outside optimiser: CMA-ES from the `cma` package.

    pip install cma          # or: pip install -e '.[cmaes]'
    python examples/cma_es.py [--morph worm] [--controller nonsensing] [--evaluations 600]

`vsr_mj.Problem` turns Hydra overrides into a function of a batch of parameter vectors; cma
works on theta / scale (every parameter's typical step 1) inside the problem's finite box, and
minimises `problem.loss` (-distance in mm, a finite penalty where a simulation diverged). For
CMA-ES inside a run, with records, resume and the report, use `python -m vsr_mj.main ea=cmaes`.
"""

from __future__ import annotations

import argparse
import sys

import cma
import numpy as np

from vsr_mj import Problem


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--morph", default="worm")
    ap.add_argument("--controller", default="nonsensing")
    ap.add_argument("--sim", default="fast", help="sim preset (conf/sim)")
    ap.add_argument("--evaluations", type=int, default=600)
    ap.add_argument("--popsize", type=int, default=12)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("overrides", nargs="*", help="more Hydra overrides, e.g. sim.n_sim=1400")
    args = ap.parse_args(argv)

    problem = Problem([f"morph={args.morph}", f"controller={args.controller}", f"sim={args.sim}", *args.overrides], batch_size=args.popsize)
    scale = problem.scale
    x0 = (problem.lower + problem.upper) / 2 / scale  # the box's centre
    opts = {"bounds": [list(problem.lower / scale), list(problem.upper / scale)], "popsize": args.popsize, "seed": args.seed, "verbose": -9}
    es = cma.CMAEvolutionStrategy(list(x0), 0.5, opts)
    best = {"distance_mm": -np.inf, "theta": None, "evaluations": 0}
    print(f"CMA-ES on {problem.describe()}, {args.evaluations} evaluations")
    while best["evaluations"] + args.popsize <= args.evaluations:
        y = np.array(es.ask())
        theta = np.clip(y * scale, problem.lower, problem.upper)
        loss = problem.loss(theta)
        es.tell(list(y), loss.tolist())
        best["evaluations"] += len(theta)
        i = int(np.argmin(loss))
        if -loss[i] > best["distance_mm"]:
            best.update(distance_mm=float(-loss[i]), theta=theta[i])
        print(f"  {best['evaluations']:5d} evaluations: best {best['distance_mm']:7.1f} mm", flush=True)
    return best


if __name__ == "__main__":
    main()
    sys.exit(0)
