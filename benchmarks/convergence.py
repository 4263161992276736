"""Convergence study: do the `fast` and `paper` sim presets give the same distances?

    python -m benchmarks.convergence [--fast fast | --fast sim.timestep_s=3.5e-4,sim.n_sim=4000]
                                     [--paper paper] [--random 30] [--evolved 5] [--gens 15]
                                     [--pop 10] [--morph worm ...] [--controller nonsensing ...]

Per morphology and controller: 30 random controllers and 5 evolved ones (the bests of 5 short
evolutions run at the fast preset, n_pop 10) are evaluated at `paper`, at the fast preset, and at
`paper` with |g| perturbed by one part in 10^7 (the simulation's own sensitivity: how much a
distance moves under a change far below any physical meaning). Printed: the mean distance at
paper, the mean absolute difference fast - paper and perturbed - paper, Spearman's rank
correlation of each with paper, and for the evolved controllers the relative difference and the
spread of the 5 evolved bests (the noise of evolution). `--paper` replaces the reference preset
(e.g. `sim.n_sim=300` for a quick check of the script itself).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from scipy import stats

from vsr_mj.config import compose
from vsr_mj.evaluation.build import build
from vsr_mj.search.evolution import AFPO


def evolved(parts, seeds: int, n_pop: int, n_gen: int) -> np.ndarray:
    c, ev = parts.controller, parts.evaluator

    def evaluate(theta):
        e = ev.evaluate(theta)
        return e.fitness_mm, e.diverged

    bests = []
    for seed in range(seeds):
        rng = np.random.default_rng(1000 + seed)
        ea = AFPO(c.n_params, n_pop, None, 1.0, c.bounds(), c.random, evaluate)
        pop, _ = ea.initialise(rng)
        for g in range(1, n_gen + 1):
            pop, _ = ea.step(pop, g, rng)
        bests.append(pop.theta[ea.best(pop, rng)])
    return np.array(bests)


def distances(overrides, theta) -> np.ndarray:
    parts = build(compose(overrides), len(theta))
    return parts.evaluator.evaluate(theta).fitness_mm


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--fast",
        default="fast",
        help="the sim preset compared with paper, or comma-separated overrides (e.g. sim.timestep_s=3.5e-4,sim.n_sim=4000)",
    )
    ap.add_argument("--paper", default="paper", help="the reference sim preset, or comma-separated overrides (e.g. sim.n_sim=300)")
    ap.add_argument("--random", type=int, default=30)
    ap.add_argument("--evolved", type=int, default=5)
    ap.add_argument("--gens", type=int, default=15)
    ap.add_argument("--pop", type=int, default=10)
    ap.add_argument("--morph", nargs="+", default=["worm", "biped", "tripod"])
    ap.add_argument("--controller", nargs="+", default=["nonsensing", "sensing"])
    args = ap.parse_args(argv)
    fast_over = args.fast.split(",") if "=" in args.fast else [f"sim={args.fast}"]
    paper_over = args.paper.split(",") if "=" in args.paper else [f"sim={args.paper}"]
    label = " ".join(fast_over)
    reference = "" if args.paper == "paper" else f" (paper: {' '.join(paper_over)})"
    print(
        f"fast preset: {label}{reference}; {args.random} random + {args.evolved} evolved controllers "
        f"({args.gens} generations of {args.pop} at {label}) per row; distances in mm"
    )
    print(
        "| morph | controller | set | mean at paper | mean abs(fast - paper) | Spearman fast vs paper "
        "| mean abs(perturbed - paper) | Spearman perturbed vs paper | evolved: mean rel. diff. fast | evolved: sd across seeds |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    t0 = time.perf_counter()
    for morph in args.morph:
        for ctrl in args.controller:
            base = [f"morph={morph}", f"controller={ctrl}"]
            fast_parts = build(compose(base + fast_over), max(args.pop + 1, args.random))
            rand = fast_parts.controller.random(np.random.default_rng(7), args.random)
            evo = evolved(fast_parts, args.evolved, args.pop, args.gens)
            theta = np.vstack([rand, evo])
            paper = distances(base + paper_over, theta)
            fast = distances(base + fast_over, theta)
            perturbed = distances(base + paper_over + ["env.gravity_norm=9.80000098"], theta)
            for name, sl in (("random", slice(0, args.random)), ("evolved", slice(args.random, None))):
                p, f, q = paper[sl], fast[sl], perturbed[sl]
                rho_f = stats.spearmanr(p, f).statistic if len(p) > 2 else float("nan")
                rho_q = stats.spearmanr(p, q).statistic if len(p) > 2 else float("nan")
                extra = ""
                if name == "evolved":
                    rel = np.mean(np.abs(f - p) / np.maximum(np.abs(p), 1e-9))
                    extra = f" {rel:.2f} | {np.std(p, ddof=1):.2f} |"
                else:
                    extra = " | |"
                print(
                    f"| {morph} | {ctrl} | {name} | {np.mean(p):.2f} | {np.mean(np.abs(f - p)):.2f} | {rho_f:.2f} "
                    f"| {np.mean(np.abs(q - p)):.3f} | {rho_q:.3f} |{extra}",
                    flush=True,
                )
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    sys.exit(main())
