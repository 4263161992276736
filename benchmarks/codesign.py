"""The cost of a generation of different bodies against one of a single body (issue 25).

    python -m benchmarks.codesign [--encoding direct] [--grid 5x1x4] [--controller nonsensing] [--pop 31] [--sim fast]
    python -m benchmarks.codesign --checkpoint RUN/checkpoint.json   # a co-design run's population
    python -m benchmarks.codesign --generations 30                    # and an AFPO run's generations 1..30

The mixed generation is `--pop` random co-design genomes (`vsr_mj.codesign.CodesignProblem`), the
generation 0 of a run and its newcomers; or, with `--checkpoint`, the population of a co-design
run's checkpoint (its encoding, grid and controller read from the run's config.yaml beside it),
what the run's later generations evaluate. It is evaluated twice: the first call builds one
robot per distinct body, the second finds them all in the cache. The single-body reference is
the population's most common body, as many individuals of it as give the mixed generation's
total voxel count, on one Batch. Throughput is µs per
voxel-step: the wall time over sum(voxels) x n_sim of the simulated individuals, on `--nthread`
Batch threads. The ratio mixed (cached) / single is what issue 25 asks to keep within 1.5.

With `--generations G`, AFPO (`ea.n_pop` = `--pop` - 1) also evolves the random genomes for G
generations, and the row "AFPO generations 1..G" is the throughput of what those generations
simulated (their changed children and newcomers, robots built as needed), against the same
single-body reference.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

import numpy as np

from vsr_mj import records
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


def evolve(problem: CodesignProblem, generations: int, seed: int) -> tuple[dict, int]:
    """AFPO on `problem` for `generations`: (the row of what generations 1.. simulated, their mean voxels per generation)."""
    from vsr_mj.evolution import AFPO

    spent = {"s": 0.0, "voxel_steps": 0, "bodies": 0, "individuals": 0}

    def evaluate(genomes):
        t0 = time.perf_counter()
        r = problem.evaluate(genomes)
        spent["s"] += time.perf_counter() - t0
        spent["voxel_steps"] += sum(b.n for b, ok in zip(r.bodies, r.viable) if ok) * problem.n_sim
        spent["bodies"] += len({b.key for b, ok in zip(r.bodies, r.viable) if ok})
        spent["individuals"] += int(r.viable.sum())
        return r.fitness_mm, r.diverged

    rng = np.random.default_rng(seed)
    ea = AFPO(problem.n_params, problem._capacity - 1, None, 1.0, problem.bounds(), problem.random, evaluate)
    pop, _ = ea.initialise(rng)
    spent.update(s=0.0, voxel_steps=0, bodies=0, individuals=0)  # generation 0 is the random row's
    for g in range(1, generations + 1):
        pop, _ = ea.step(pop, g, rng)
    G = generations
    row = dict(
        generation=f"AFPO generations 1..{G} (mean)",
        bodies=round(spent["bodies"] / G),
        individuals=round(spent["individuals"] / G),
        seconds=spent["s"] / G,
        us_voxel_step=spent["s"] / max(spent["voxel_steps"], 1) * 1e6,
    )
    return row, spent["voxel_steps"] // problem.n_sim // G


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
    ap.add_argument("--generations", type=int, default=0, help="also time G generations of AFPO on the mixed population")
    ap.add_argument(
        "--checkpoint", type=Path, default=None, help="a co-design run's checkpoint.json: its population is the mixed generation"
    )
    args = ap.parse_args(argv)
    over = [f"sim={args.sim}"] + ([f"sim.n_sim={args.n_sim}"] if args.n_sim else [])
    if args.checkpoint is not None:
        run = records.read_yaml(args.checkpoint.parent / records.CONFIG)
        m = run["morph"]
        over += [f"morph={m['name']}", f"controller={run['controller']['name']}", f"morph.grid=[{','.join(map(str, m['grid']))}]"]
        genomes = np.array(records.read_json(args.checkpoint)["theta"], dtype=np.float64)
        what = f"{args.checkpoint} (generation {records.read_json(args.checkpoint)['generation']})"

        def make(capacity):
            return CodesignProblem(over, capacity=capacity, nthread=args.nthread)

    else:
        over.append(f"controller={args.controller}")
        what = f"{args.pop} random genomes, {args.encoding} {args.grid}, {args.controller}"

        def make(capacity):
            return CodesignProblem(over, encoding=args.encoding, grid=args.grid, capacity=capacity, nthread=args.nthread)

        genomes = make(1).random(np.random.default_rng(args.seed), args.pop)
    P = len(genomes)
    mixed = make(P)
    first_s, cached_s, vs = measure(mixed, genomes)
    bodies = mixed.evaluate(genomes).bodies
    viable = [i for i, b in enumerate(bodies) if b.viable]
    counts = collections.Counter(bodies[i].key for i in viable)
    common = counts.most_common(1)[0][0]
    one = genomes[next(i for i in viable if bodies[i].key == common)]
    n_one = bodies[next(i for i in viable if bodies[i].key == common)].n
    k = max(1, round(vs / mixed.n_sim / n_one))  # the same total voxel count
    single = make(k)
    s_first, s_cached, s_vs = measure(single, np.repeat(one[None], k, axis=0))
    rows = [
        dict(
            generation="mixed, robots built", bodies=len(counts), individuals=len(viable), seconds=first_s, us_voxel_step=first_s / vs * 1e6
        ),
        dict(
            generation="mixed, robots cached",
            bodies=len(counts),
            individuals=len(viable),
            seconds=cached_s,
            us_voxel_step=cached_s / vs * 1e6,
        ),
        dict(generation="single body", bodies=1, individuals=k, seconds=s_cached, us_voxel_step=s_cached / s_vs * 1e6),
    ]
    voxels = [vs // mixed.n_sim, vs // mixed.n_sim, s_vs // single.n_sim]
    if args.generations:
        row, n = evolve(make(P), args.generations, args.seed)
        rows.insert(2, row)
        voxels.insert(2, n)
    print(f"codesign {time.strftime('%Y-%m-%d')}: {what}, {args.sim}, {args.nthread} thread(s)\n")
    print("| generation | distinct bodies | individuals | voxels | s | µs per voxel-step | × single body |")
    print("|---|---|---|---|---|---|---|")
    for i, r in enumerate(rows):
        print(
            f"| {r['generation']} | {r['bodies']} | {r['individuals']} | {voxels[i]} | {r['seconds']:.2f} | {r['us_voxel_step']:.3f} | "
            f"{r['us_voxel_step'] / rows[-1]['us_voxel_step']:.2f} |"
        )
    return rows


if __name__ == "__main__":
    main()
    sys.exit(0)
