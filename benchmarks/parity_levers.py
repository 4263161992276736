"""The physics levers of the parity work, one by one: parity figures and cost per step for each.

    python -m benchmarks.parity_levers [--only NAME ...] [--skip-timing | --timing-only]
                                       [--morph worm ...] [--limit N] [--steps 2000] [--repeat 3]

Each lever is a set of `physics` overrides; its parity is `benchmarks/parity.py`'s on the
`random_s0`, `random_rest` and `search` rows of the reference it is matched against (at the
default `sim=paper`), summarised per morphology as the range over the three kinds (--morph: only
these morphologies; --limit: at most N rows per morph x kind, the first). Its cost is microseconds
per MuJoCo step per simulation of `Simulation.step` (the floor and damper kernels included), one
thread, 31 tripods jiggled by random target sides for 2,000 steps (--steps), best of 3 (--repeat).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from benchmarks import parity
from vsr_mj.config import compose

C316, X8, LENGTH_RATE = "physics.link_damping_ratio=1.414", "physics.bond_layout=x8", "physics.bond_damper=length_rate"
OLD = ["physics.floor=mujoco", "physics.contact_stiffness_ratio=1.0", C316, X8, LENGTH_RATE]
VOXELYZE, LENGTH = "open_loop.csv", "open_loop_damping_on_length.csv"
# (name, what it shows, overrides, reference file): first cumulative, then one at a time.
LEVERS = [
    ("before", "the previous model: MuJoCo floor contact, x8 bonds, damper on length, c = 316 N s/m", OLD, VOXELYZE),
    (
        "centre floor",
        "+ Voxelyze's floor force at the centres (2 E s0, mu_s 1 / mu_d 0.5, no moment), depth from s0",
        [C316, X8, LENGTH_RATE, "physics.floor_depth=rest"],
        VOXELYZE,
    ),
    ("+ depth commanded", "+ the floor depth follows the commanded side", [C316, X8, LENGTH_RATE], VOXELYZE),
    ("+ strain-rate damper", "+ the damper resists d(length - rest)/dt", [C316, X8], VOXELYZE),
    ("+ c = 224 N s/m", "+ Voxelyze's damper coefficient sqrt(m E s0) (the parity work's first prototype)", [X8], VOXELYZE),
    ("+ beam bonds = voxelyze", "+ 17 tendons per bond: the beam's stiffness, its damping mode by mode", [], VOXELYZE),
    ("voxelyze, depth measured", "the preset with the depth from the measured side", ["physics.floor_depth=measured"], VOXELYZE),
    ("voxelyze, MuJoCo floor", "the preset with MuJoCo's floor contact instead", ["physics.floor=mujoco"], VOXELYZE),
    ("voxelyze, mu_s = mu_d = 1", "the preset without stick-slip (one friction coefficient)", ["physics.dynamic_friction=1.0"], VOXELYZE),
    ("voxelyze, c = 316 N s/m", "the preset with the previous damper coefficient", [C316], VOXELYZE),
    (
        "voxelyze, beam13 bonds",
        "the preset with 13 tendons per bond (the beam without its edges)",
        ["physics.bond_layout=beam13"],
        VOXELYZE,
    ),
    ("voxelyze, sim=coarse", "the preset at dt = 1 ms (euler, 1,400 steps)", ["sim=coarse"], VOXELYZE),
    (
        "voxelyze, discrete 1 ms",
        "the preset at dt = 1 ms with MuJoCo's implicit `discrete` integrator",
        ["sim=coarse", "sim.integrator=discrete"],
        VOXELYZE,
    ),
    (
        "voxelyze, discrete 2 ms",
        "the preset at dt = 2 ms with `discrete` (700 steps)",
        ["sim.integrator=discrete", "sim.timestep_s=0.002", "sim.n_sim=700"],
        VOXELYZE,
    ),
    ("physical, x8 bonds", "the physical preset with the 8-tendon bond", ["physics=physical", X8], LENGTH),
    ("physical", "the preset: damper on the actual length change only", ["physics=physical"], LENGTH),
]
# The study of the tendon bonds: every lever on the tendon form (`beam`) unless it names another
# layout (later overrides win), and the compiled beam, the default since, as one more row.
LEVERS = [(name, what, ["physics.bond_layout=beam", *over], ref) for name, what, over, ref in LEVERS]
LEVERS.append(
    ("kernel bonds = voxelyze", "the preset: Voxelyze's beam itself, by a compiled kernel", ["physics.bond_layout=kernel"], VOXELYZE)
)
KINDS = ("random_s0", "random_rest", "search")


def parity_of(overrides, reference, morphs=None, limit=None) -> dict[str, dict[str, tuple[float, float]]]:
    """morph -> figure -> (min, max) over the kinds."""
    rows = parity.select(parity.read_reference(parity.HERE / "data" / reference), morphs, KINDS, limit)
    mj = parity.evaluate_rows(rows, overrides)
    out: dict[str, dict[str, tuple[float, float]]] = {}
    for s in parity.summarise(rows, mj):
        fig = out.setdefault(s["morph"], {})
        for key in ("ratio", "spearman", "same_sign"):
            lo, hi = fig.get(key, (np.inf, -np.inf))
            fig[key] = (min(lo, s[key]), max(hi, s[key]))
        if s["best_ratio"] != "":
            fig["best_ratio"] = (s["best_ratio"], s["best_ratio"])
    return out


def us_per_step(overrides, P: int = 31, nstep: int = 2000, repeat: int = 3) -> float:
    """Microseconds per MuJoCo step per simulation of `Simulation.step`, one thread, tripods."""
    from vsr_mj.evaluation.build import build

    b = build(compose([*parity.REFERENCE_OVERRIDES, "morph=tripod", *overrides]), capacity=P, nthread=1)
    sim, r = b.evaluator.simulation, b.robot
    rng = np.random.default_rng(0)
    best = np.inf
    for _ in range(repeat):
        sim.reset(P)
        t = time.perf_counter()
        for k in range(nstep):
            if k % 36 == 0:  # a new random target every 5 ms, as benchmarks/levers.py
                sim.set_sides(r.s0 * rng.uniform(0.9, 1.1, (P, r.n)))
            sim.step()
        best = min(best, time.perf_counter() - t)
    return best / (P * nstep * r.sim.substeps) * 1e6


def _range(fig, key, fmt="{:.2f}") -> str:
    lo, hi = fig[key]
    return fmt.format(lo) if lo == hi else f"{fmt.format(lo)}–{fmt.format(hi)}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", default=None, help="only the levers with these names")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--skip-timing", action="store_true", help="parity figures only")
    g.add_argument("--timing-only", action="store_true", help="microseconds per step only")
    ap.add_argument("--morph", nargs="*", default=None, help="parity of these morphologies only")
    ap.add_argument("--limit", type=int, default=None, help="at most this many rows per morph x kind (the first ones)")
    ap.add_argument("--steps", type=int, default=2000, help="timed steps per lever")
    ap.add_argument("--repeat", type=int, default=3, help="timings per lever; the fastest counts")
    args = ap.parse_args(argv)
    levers = [lv for lv in LEVERS if args.only is None or lv[0] in args.only]
    print(f"parity levers {time.strftime('%Y-%m-%d')}: kinds {', '.join(KINDS)}, sim=paper; ranges over the kinds")
    print()
    print("| lever | reference | morph | ratio | Spearman | same sign | best ratio | µs / step (tripod) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, _what, overrides, reference in levers:
        us = "" if args.skip_timing else f"{us_per_step(overrides, nstep=args.steps, repeat=args.repeat):.1f}"
        if args.timing_only:
            print(f"| {name} | {reference} | | | | | | {us} |", flush=True)
            continue
        figs = parity_of(overrides, reference, args.morph, args.limit)
        for i, (morph, fig) in enumerate(figs.items()):
            print(
                f"| {name if i == 0 else ''} | {reference if i == 0 else ''} | {morph} | {_range(fig, 'ratio')} | "
                f"{_range(fig, 'spearman')} | {_range(fig, 'same_sign', '{:.0%}')} | {_range(fig, 'best_ratio')} | "
                f"{us if i == 0 else ''} |",
                flush=True,
            )
    print()
    for name, what, overrides, _reference in levers:
        print(f"- {name}: {what} (`{' '.join(overrides) or 'physics=voxelyze'}`)")


if __name__ == "__main__":
    sys.exit(main())
