"""The cost of a generation of different bodies against one of a single body.

    python -m benchmarks.codesign [--encoding direct] [--grid 5x1x4] [--controller nonsensing] [--pop 31] [--sim fast]
    python -m benchmarks.codesign --checkpoint RUN/checkpoint.json   # a co-design run's population
    python -m benchmarks.codesign --generations 30                    # and an AFPO run's generations 1..30

The mixed generation is `--pop` random co-design genomes (`vsr_mj.search.codesign.CodesignProblem`), the
generation 0 of a run and its newcomers; or, with `--checkpoint`, the population of a co-design
run's checkpoint (its encoding, grid and controller read from the run's config.yaml beside it),
what the run's later generations evaluate. It is evaluated twice: the first call builds one
robot per distinct body, the second finds them all in the cache; then again with one Batch per
distinct body (`CodesignProblem(grouped=False)`, what vsr_mj did before the bodies of one voxel
count shared a Batch), robots cached, for the gain in the same run. Two single-body references,
each as many individuals of one body as give the mixed generation's total voxel count, on one
Batch: the population's most common body (in a random generation, where all differ, the first),
and the body nearest the population's mean voxel count (so about as many simulations as the
mixed generation's; a large body costs less per voxel-step than a small one, so the first
reference is the harder where it is large, as the CPPN's full grid). Throughput is µs per
voxel-step: the wall time over sum(voxels) x n_sim of the simulated individuals, on `--nthread`
Batch threads; a cached generation is timed `--repeat` times and the least kept. The ratio
mixed (cached) / single is the ratio to keep within 1.5.

With `--generations G`, AFPO (`ea.n_pop` = `--pop` - 1) also evolves the random genomes for G
generations, and the row "AFPO generations 1..G" is the throughput of what those generations
simulated (their changed children and newcomers, robots built as needed), against the same
single-body reference, grouped and one Batch per body (the same generations: a body's fitness
does not depend on its Batch).
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

import numpy as np

from vsr_mj.search.codesign import CodesignProblem
from vsr_mj.system import records


def measure(problem: CodesignProblem, genomes: np.ndarray, repeat: int = 1) -> tuple[float, float, int]:
    """(seconds of the first call, the least of `repeat` more, voxel-steps simulated per call)."""
    t0 = time.perf_counter()
    first = problem.evaluate(genomes)
    first_s = time.perf_counter() - t0
    again = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        problem.evaluate(genomes)
        again.append(time.perf_counter() - t0)
    voxel_steps = sum(b.n for b, ok in zip(first.bodies, first.viable) if ok) * problem.n_sim
    return first_s, min(again), voxel_steps


def evolve(problem: CodesignProblem, generations: int, seed: int, label: str = "") -> tuple[dict, int]:
    """AFPO on `problem` for `generations`: (the row of what generations 1.. simulated, their mean voxels per generation)."""
    from vsr_mj.search.evolution import AFPO

    spent = {"s": 0.0, "voxel_steps": 0, "bodies": 0, "sizes": 0, "individuals": 0}

    def evaluate(genomes):
        t0 = time.perf_counter()
        r = problem.evaluate(genomes)
        spent["s"] += time.perf_counter() - t0
        spent["voxel_steps"] += sum(b.n for b, ok in zip(r.bodies, r.viable) if ok) * problem.n_sim
        spent["bodies"] += len({b.key for b, ok in zip(r.bodies, r.viable) if ok})
        spent["sizes"] += len({b.n for b, ok in zip(r.bodies, r.viable) if ok})
        spent["individuals"] += int(r.viable.sum())
        return r.fitness_mm, r.diverged

    rng = np.random.default_rng(seed)
    ea = AFPO(problem.n_params, problem._capacity - 1, None, 1.0, problem.bounds(), problem.random, evaluate)
    pop, _ = ea.initialise(rng)
    spent.update(s=0.0, voxel_steps=0, bodies=0, sizes=0, individuals=0)  # generation 0 is the random row's
    for g in range(1, generations + 1):
        pop, _ = ea.step(pop, g, rng)
    G = generations
    row = dict(
        generation=f"AFPO generations 1..{G} (mean){label}",
        bodies=round(spent["bodies"] / G),
        sizes=round(spent["sizes"] / G),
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
    ap.add_argument("--repeat", type=int, default=3, help="cached generations timed this many times, the least kept (the machine is noisy)")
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

        def make(capacity, grouped=True):
            return CodesignProblem(over, capacity=capacity, nthread=args.nthread, grouped=grouped)

    else:
        over.append(f"controller={args.controller}")
        what = f"{args.pop} random genomes, {args.encoding} {args.grid}, {args.controller}"

        def make(capacity, grouped=True):
            return CodesignProblem(over, encoding=args.encoding, grid=args.grid, capacity=capacity, nthread=args.nthread, grouped=grouped)

        genomes = make(1).random(np.random.default_rng(args.seed), args.pop)
    P = len(genomes)
    mixed = make(P)
    first_s, cached_s, vs = measure(mixed, genomes, args.repeat)
    _, per_body_s, _ = measure(make(P, grouped=False), genomes, args.repeat)
    bodies = mixed.evaluate(genomes).bodies
    viable = [i for i, b in enumerate(bodies) if b.viable]
    counts = collections.Counter(bodies[i].key for i in viable)
    total = vs // mixed.n_sim  # the mixed generation's voxels

    def single_body(i: int) -> tuple[dict, int]:
        """Individual i's body, as many individuals of it as give the same total voxel count, on one Batch."""
        k = max(1, round(total / bodies[i].n))
        single = make(k)
        _, s, s_vs = measure(single, np.repeat(genomes[i][None], k, axis=0), args.repeat)
        return dict(bodies=1, sizes=1, individuals=k, seconds=s, us_voxel_step=s / s_vs * 1e6), s_vs // single.n_sim

    common = counts.most_common(1)[0][0]  # the first of the most common body (all distinct: the first body)
    mean_n = total / len(viable)  # and the body nearest the mean size, most common among those
    sized = min(viable, key=lambda i: (abs(bodies[i].n - mean_n), -counts[bodies[i].key], i))
    (ref, ref_voxels), (mean_ref, mean_voxels) = single_body(next(i for i in viable if bodies[i].key == common)), single_body(sized)
    sizes = len({bodies[i].n for i in viable})

    def row(generation, seconds):
        return dict(
            generation=generation,
            bodies=len(counts),
            sizes=sizes,
            individuals=len(viable),
            seconds=seconds,
            us_voxel_step=seconds / vs * 1e6,
        )

    rows = [
        row("mixed, robots built", first_s),
        row("mixed, robots cached", cached_s),
        row("mixed, robots cached, one Batch per body", per_body_s),
        dict(generation=f"single body of the mean size ({bodies[sized].n} voxels)", **mean_ref),
        dict(generation=f"single body, the most common ({bodies[next(i for i in viable if bodies[i].key == common)].n} voxels)", **ref),
    ]
    voxels = [total] * 3 + [mean_voxels, ref_voxels]
    if args.generations:
        for label, grouped in ((", one Batch per body", False), ("", True)):
            r, n = evolve(make(P, grouped), args.generations, args.seed, label)
            rows.insert(3, r)
            voxels.insert(3, n)
    print(f"codesign {time.strftime('%Y-%m-%d')}: {what}, {args.sim}, {args.nthread} thread(s)\n")
    print(
        "| generation | distinct bodies | voxel counts (Batches) | individuals | voxels | s | µs per voxel-step | × most common body | × mean-size body |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for i, r in enumerate(rows):
        print(
            f"| {r['generation']} | {r['bodies']} | {r['sizes']} | {r['individuals']} | {voxels[i]} | {r['seconds']:.2f} | {r['us_voxel_step']:.3f} | "
            f"{r['us_voxel_step'] / rows[-1]['us_voxel_step']:.2f} | {r['us_voxel_step'] / rows[-2]['us_voxel_step']:.2f} |"
        )
    return rows


if __name__ == "__main__":
    main()
    sys.exit(0)
