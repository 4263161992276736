"""The cost of a generation of different bodies against one of a single body (issue 25).

    python -m benchmarks.codesign [--encoding direct] [--grid 5x1x4] [--controller nonsensing] [--pop 31] [--sim fast]

A population of `--pop` random co-design genomes (`vsr_mj.codesign.CodesignProblem`) is
evaluated twice: the first call builds one robot per distinct body, the second finds them all in
the cache. The single-body reference is the same number of individuals of one body (the
population's first viable one) on one Batch. Throughput is µs per voxel-step: the wall time over
sum(voxels) x n_sim of the simulated individuals, on `--nthread` Batch threads. The ratio mixed /
single is what issue 25 asks to keep within 1.5.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from vsr_mj.codesign import CodesignProblem


def measure(problem: CodesignProblem, genomes: np.ndarray) -> tuple[float, float, int]:
    """(seconds of the first call, of the second, voxel-steps simulated per call)."""
    t0 = time.perf_counter()
    first = problem.evaluate(genomes)
    t1 = time.perf_counter()
    problem.evaluate(genomes)
    t2 = time.perf_counter()
    voxel_steps = sum(b.n for b, ok in zip(first.bodies, first.viable) if ok) * problem.n_sim
    return t1 - t0, t2 - t1, voxel_steps


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--encoding", default="direct")
    ap.add_argument("--grid", default="5x1x4")
    ap.add_argument("--controller", default="nonsensing")
    ap.add_argument("--pop", type=int, default=31)
    ap.add_argument("--sim", default="fast")
    ap.add_argument("--n-sim", type=int, default=None)
    ap.add_argument("--nthread", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    over = [f"controller={args.controller}", f"sim={args.sim}"] + ([f"sim.n_sim={args.n_sim}"] if args.n_sim else [])
    make = lambda: CodesignProblem(over, encoding=args.encoding, grid=args.grid, capacity=args.pop, nthread=args.nthread)  # noqa: E731
    mixed = make()
    genomes = mixed.random(np.random.default_rng(args.seed), args.pop)
    first_s, cached_s, vs = measure(mixed, genomes)
    bodies = mixed.evaluate(genomes).bodies
    distinct = len({b.key for b in bodies if b.viable})
    one = genomes[next(i for i, b in enumerate(bodies) if b.viable)]
    same = np.repeat(one[None], args.pop, axis=0)
    single = make()
    s_first, s_cached, s_vs = measure(single, same)
    rows = [
        dict(generation="mixed, robots built", bodies=distinct, seconds=first_s, us_voxel_step=first_s / vs * 1e6),
        dict(generation="mixed, robots cached", bodies=distinct, seconds=cached_s, us_voxel_step=cached_s / vs * 1e6),
        dict(generation="single body", bodies=1, seconds=s_cached, us_voxel_step=s_cached / s_vs * 1e6),
    ]
    print(
        f"codesign {time.strftime('%Y-%m-%d')}: {args.encoding} {args.grid}, {args.controller}, {args.pop} individuals, {args.sim}, {args.nthread} thread(s)\n"
    )
    print("| generation | distinct bodies | s | µs per voxel-step | × single body |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['generation']} | {r['bodies']} | {r['seconds']:.2f} | {r['us_voxel_step']:.3f} | {r['us_voxel_step'] / rows[-1]['us_voxel_step']:.2f} |"
        )
    return rows


if __name__ == "__main__":
    main()
    sys.exit(0)
