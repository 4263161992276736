"""Compile and cache the kernels once, before many processes need them.

    python -m vsr_mj.evaluation.warm [--part compiled|stepwise|all]

The kernels (`vsr_mj.physics.kernels`) are compiled on first use and cached beside their files;
a process that starts before the cache is written compiles them again (about 15 s of CPU). Where
many processes start at once on a fresh install (a sweep, a Slurm array, the test suite's
workers), warming first makes each of them load the cache instead. `compiled` runs the whole
evaluation of each built-in controller in compiled code, `stepwise` the per-step kernels of the
stepwise path (also on a terrain, and the distributed controller); the two parts can run in
parallel, one process each. Each is a few steps of a tiny robot: nothing is written but the cache.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
import warnings

PARTS = {
    "compiled": [["controller=sensing"], ["controller=nonsensing"], ["controller=sensing", "env=hilly"]],
    "stepwise": [
        ["controller=sensing", "sim.compiled=false"],
        ["controller=nonsensing", "sim.compiled=false"],
        ["controller=distributed"],
        ["controller=nonsensing", "env=hilly", "sim.compiled=false"],
        ["controller=sensing", "env=hilly", "sim.compiled=false"],
        ["controller=nonsensing", "physics.bond_layout=beam"],  # the tendon form (the export's)
    ],
}


def warm(part: str = "all") -> float:
    """Compile (or load) the kernels of `part` (`PARTS`, or all); the CPU seconds it took."""
    import numpy as np

    from vsr_mj.config import compose
    from vsr_mj.evaluation.build import build

    t0 = time.process_time()
    for overrides in PARTS[part] if part != "all" else [o for p in PARTS.values() for o in p]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a terrain out of reach in 3 steps: known, and beside the point
            parts = build(compose(["experiment=smoke", "sim.n_sim=3", "morph=worm", *overrides]), 2, 1)
        assert parts.evaluator is not None  # built with a capacity
        parts.evaluator.evaluate(parts.controller.random(np.random.default_rng(0), 2))
    return time.process_time() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vsr_mj.evaluation.warm", description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--part", choices=[*PARTS, "all"], default="all")
    a = ap.parse_args(argv)
    logging.getLogger("vsr_mj").setLevel(logging.ERROR)  # a terrain out of reach in 3 steps: beside the point here
    print(f"vsr_mj.evaluation.warm: {a.part} kernels ready in {warm(a.part):.1f} CPU-s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
