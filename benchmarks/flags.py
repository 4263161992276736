"""MuJoCo's disable flags: which pipeline stages the model does not need, and what each saves.

    python -m benchmarks.flags [--morph worm biped tripod] [--rounds 3] [--n 31] [--flags SPRING,DAMPER ISLAND ...]

The same 31 non-sensing controllers per body as `benchmarks.engine_ratio` (the reference's first
`random_rest` rows), evaluated by the compiled loop at `sim=paper` on one pinned core, once with
the model's own flags and once per set of extra `mjDSBL_*` bits (set on the model every simulation
runs on). Printed per body and set: ms per evaluation (median of the rounds, interleaved), its
ratio to the model as built, and whether the 31 distances stay bit for bit the same (`same`) or
by how much they move (the largest |change| in mm): a flag that moves a distance removes
physics, not work.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import mujoco
import numpy as np

from benchmarks.engine_ratio import nonsensing_theta, reference_rows
from vsr_mj.config import compose
from vsr_mj.evaluation.build import build

DEFAULT_SETS = [
    "SPRING,DAMPER",  # passive joint springs and dampers: the model has none (the bonds are the kernel's)
    "ISLAND",  # constraint islands
    "MIDPHASE",  # the collision midphase (a BVH over few geoms)
    "FRICTIONLOSS,LIMIT,EQUALITY",  # constraint kinds the model has none of
    "ACTUATION,CLAMPCTRL,SENSOR",  # no actuators or sensors
    "WARMSTART",  # the solver's warm start
    "FILTERPARENT",
    "CONTACT",  # voxel-voxel contacts: the floor is the kernel's, the body's own contacts are physics
    "SPRING,DAMPER,ISLAND,MIDPHASE,FRICTIONLOSS,LIMIT,EQUALITY,ACTUATION,CLAMPCTRL,SENSOR",
]


def flag_bits(spec: str) -> int:
    bits = 0
    for name in spec.split(","):
        member = mujoco.mjtDisableBit.__members__.get(f"mjDSBL_{name.strip().upper()}")
        if member is None:
            raise SystemExit(
                f"--flags: unknown flag {name!r}: one of {', '.join(k[6:] for k in mujoco.mjtDisableBit.__members__ if k != 'mjNDISABLE')}"
            )
        bits |= int(member)
    return bits


def evaluate(b, theta: np.ndarray, built: int, bits: int) -> tuple[float, np.ndarray]:
    """(ms per evaluation, the distances) of `theta` with the model's flags `built | bits`."""
    model = b.evaluator.robot.model
    model.opt.disableflags = built | bits
    b.evaluator.simulation.batch.set_models(model)  # every simulation on the edited model
    t0 = time.process_time()
    f = b.evaluator.evaluate(theta).fitness_mm
    return (time.process_time() - t0) / len(theta) * 1e3, f


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--morph", nargs="+", default=["worm", "biped", "tripod"])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--n", type=int, default=31, help="controllers per body")
    ap.add_argument("--n-sim", type=int, default=None, help="control steps (default: sim=paper's 10,000)")
    ap.add_argument(
        "--flags", nargs="+", default=DEFAULT_SETS, help="comma-separated mjDSBL_ names without the prefix, one set per argument"
    )
    args = ap.parse_args(argv)
    sets = {s: flag_bits(s) for s in args.flags}
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})
    try:
        return _run(args, sets)
    finally:
        os.sched_setaffinity(0, cores)


def _run(args, sets: dict[str, int]) -> list[dict]:
    print(
        f"{time.strftime('%Y-%m-%d %H:%M')}, one core, {args.n} non-sensing controllers, {args.rounds} rounds (median), sim=paper, compiled"
    )
    print("| morph | flags | ms / evaluation | × as built | distances |")
    print("|---|---|---|---|---|")
    out = []
    for morph in args.morph:
        over = [f"morph={morph}", "controller=nonsensing", "sim=paper", "sim.nthread=1", "env.gravity_norm=9.81"]
        over += [f"sim.n_sim={args.n_sim}"] if args.n_sim else []
        b = build(compose(over), args.n, 1)
        theta = nonsensing_theta(reference_rows(morph, args.n))
        model, batch = b.evaluator.robot.model, b.evaluator.simulation.batch
        built = int(model.opt.disableflags)

        times: dict[str, list[float]] = {}
        results: dict[str, np.ndarray] = {}
        evaluate(b, theta, built, 0)  # warm-up
        for _ in range(args.rounds):
            for name, bits in {"as built": 0, **sets}.items():
                ms, f = evaluate(b, theta, built, bits)
                times.setdefault(name, []).append(ms)
                results[name] = f
        batch.set_models(None)
        model.opt.disableflags = built
        base = float(np.median(times["as built"]))
        for name in ["as built", *sets]:
            ms = float(np.median(times[name]))
            diff = np.abs(results[name] - results["as built"])
            same = "same" if np.array_equal(results[name], results["as built"]) else f"moved up to {np.nanmax(diff):.3g} mm"
            print(f"| {morph} | {name} | {ms:.1f} | {ms / base:.3f} | {same} |", flush=True)
            out.append(dict(morph=morph, flags=name, ms=ms, ratio=ms / base, same=same == "same"))
    return out


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
