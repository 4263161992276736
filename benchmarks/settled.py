"""The settled shape: each body's centre-of-mass height and floor contacts at rest, vsr_mj and the engine.

    python -m benchmarks.settled [--morph worm biped tripod block442] [--times 0 0.5 1.4]
                                 [--evolved] [--engine FILE.csv] [overrides ...]

Every voxel is held at its rest side s0 (the non-sensing controller with amplitude 0 and every
s_i^0 = s0: a constant command), on the even floor in the engine's gravity (9.81 m/s^2), at the
composed `sim` and `physics` presets (the paper's dt = 0.14 ms by default) and any overrides. The
body starts as built (the keyframe `rest`: the bottom layer's centres at 0.5 s0, at rest).
Printed per body and time (to the nearest step): the CoM height, the lowest and highest voxel
centre (mm) and the voxels touching the floor (centre z < 0.5 x the commanded side, as lattice
(x, y, z)), beside the engine's where `--engine` (default `benchmarks/data/settled_engine.csv`,
see `benchmarks/data/README.md`) has that body and step at this dt.

`--evolved` adds the engine's evolved non-sensing bests (`benchmarks/data/evolved_public.csv`,
amplitude 1 mm): per seed the CoM height at each time and its mean and minimum over
0.1 s <= t <= the last time, in both engines: how far a walking body sinks below its rest shape.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from pathlib import Path

import numpy as np

from vsr_mj.body import morphology
from vsr_mj.config import compose
from vsr_mj.evaluation.build import build

DATA = Path(__file__).resolve().parent / "data"
DEFAULT_ENGINE = DATA / "settled_engine.csv"
EVOLVED = DATA / "evolved_public.csv"
MORPHS = ("worm", "biped", "tripod", "block442")
REFERENCE_OVERRIDES = ["controller=nonsensing", "env=even", "env.gravity_norm=9.81"]
T_MEAN = 0.1  # s: the mean and minimum of the CoM height are over t >= this


def read_engine(path: Path) -> dict[tuple, dict]:
    """(case, morph, seed, step) -> the engine's row, or {} if there is no such file."""
    if not path.is_file():
        return {}
    with open(path, newline="") as f:
        return {(r["case"], r["morph"], r["seed"], int(r["step"])): r for r in csv.DictReader(f)}


def simulate(morph: str, theta: np.ndarray, amplitude_m: float, n_sim: int, overrides: list[str]):
    """(parts, evaluation with per-voxel records) of controllers `theta` (P, 2n) for n_sim steps."""
    cfg = compose(
        [*REFERENCE_OVERRIDES, f"morph={morph}", f"controller.params.amplitude_m={amplitude_m}", f"sim.n_sim={n_sim}", *overrides]
    )
    b = build(cfg, capacity=len(theta), nthread=1)
    if b.robot.sim.n_sim < n_sim:
        raise SystemExit(f"sim.n_sim = {b.robot.sim.n_sim} is shorter than --times asks ({n_sim} steps)")
    return b, b.evaluator.evaluate(theta, record_voxels=True)


def measure(centres: np.ndarray, sides: np.ndarray, voxels: np.ndarray, steps: list[int], k0: int) -> list[dict]:
    """Per step: CoM z, lowest and highest centre (mm), touching voxels, CoM z mean / min over k0..step.

    centres: (T + 1, n, 3) m; sides: (T, n) commanded sides (index k: commanded at step k).
    """
    com = centres[:, :, 2].mean(axis=1)
    out = []
    for k in steps:
        z = centres[k, :, 2]
        side = sides[max(k - 1, 0)]  # the latest command (the first one at k = 0)
        seg = com[k0 : k + 1]
        out.append(
            dict(
                com=com[k] * 1e3,
                lo=z.min() * 1e3,
                hi=z.max() * 1e3,
                touching={tuple(int(c) for c in voxels[i]) for i in np.flatnonzero(z < 0.5 * side)},
                mean=seg.mean() * 1e3 if len(seg) else math.nan,
                min=seg.min() * 1e3 if len(seg) else math.nan,
            )
        )
    return out


def from_engine(row: dict | None, dt: float) -> dict | None:
    """An engine row in `measure`'s form, or None if there is none at timestep dt."""
    if row is None or abs(float(row["dt_s"]) - dt) > 1e-12:
        return None
    num = lambda s: float(s) if s != "" else math.nan  # noqa: E731
    touching = {tuple(int(c) for c in v.split(",")) for v in row["touching"].split()}
    return dict(com=num(row["com_z_mm"]), lo=num(row["min_z_mm"]), hi=num(row["max_z_mm"]), touching=touching,
                mean=num(row["com_z_mean_mm"]), min=num(row["com_z_min_mm"]))  # fmt: skip


def describe(touching: set, voxels: np.ndarray) -> str:
    """The touching voxels: 'none', 'bottom layer (N)' when exactly the z = 0 layer, else '(x,y,z) ...'."""
    if not touching:
        return "none"
    bottom = {tuple(int(c) for c in v) for v in voxels if v[2] == 0}
    if touching == bottom and len(bottom) > 3:
        return f"bottom layer ({len(bottom)})"
    return " ".join("({},{},{})".format(*v) for v in sorted(touching))


def _pair(a: float, b: float | None, spec: str = ".3f") -> str:
    return f"{a:{spec}}" if b is None else f"{a:{spec}} / {b:{spec}}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the simulated config, e.g. physics=physical")
    ap.add_argument("--morph", nargs="*", default=list(MORPHS), help="bodies (default: %(default)s)")
    ap.add_argument("--times", nargs="*", type=float, default=[0.0, 0.5, 1.4], help="times in s (default: %(default)s)")
    ap.add_argument("--evolved", action="store_true", help="also the engine's evolved non-sensing bests, walking")
    ap.add_argument("--engine", type=Path, default=DEFAULT_ENGINE, help="the engine's numbers (default: %(default)s)")
    args = ap.parse_args(argv)
    if not args.times or min(args.times) < 0:
        raise SystemExit("--times: one or more times >= 0")
    engine = read_engine(args.engine)
    t_start = time.perf_counter()
    print(f"settled shape {time.strftime('%Y-%m-%d')}; overrides: {' '.join(args.overrides) or '(none)'}; engine: "
          f"{args.engine.name if engine else '(none)'}; values 'vsr_mj / engine' where the engine has them")  # fmt: skip
    print()
    print("Every side s0, no actuation. CoM z, lowest and highest voxel centre in mm; touching: centre z < 0.5 side.")
    print()
    print("| morph | t (s) | CoM z (mm) | Δ (µm) | lowest centre | highest centre | touching vsr_mj | touching engine |")
    print("|---|---|---|---|---|---|---|---|")
    evolved_rows = []
    if args.evolved:
        with open(EVOLVED, newline="") as f:
            evolved_rows = [r for r in csv.DictReader(f) if r["controller"] == "nonsensing"]
    later, header = [], []
    for morph in args.morph:
        cfg = compose([*REFERENCE_OVERRIDES, f"morph={morph}", *args.overrides])
        dt = float(cfg.sim.timestep_s) * int(cfg.sim.substeps)
        steps = sorted({round(t / dt) for t in args.times})
        k0 = math.ceil(T_MEAN / dt - 1e-9)
        voxels = morphology.from_config(cfg.morph).voxels
        theta = np.zeros((1, 2 * len(voxels)))
        theta[:, 0::2] = float(cfg.physics.side_m)  # every voxel at s0, phase 0, amplitude 0
        b, ev = simulate(morph, theta, 0.0, max(max(steps), 1), args.overrides)
        mine = measure(ev.voxels["centres"][0], ev.voxels["sides"][0], voxels, steps, k0)
        for k, m in zip(steps, mine):
            e = from_engine(engine.get(("rest", morph, "", k)), dt)
            delta = "" if e is None else f"{(m['com'] - e['com']) * 1e3:+.1f}"
            te = "" if e is None else ("same" if e["touching"] == m["touching"] else describe(e["touching"], voxels))
            print(f"| {morph} | {k * dt:.4g} | {_pair(m['com'], e and e['com'])} | {delta} | {_pair(m['lo'], e and e['lo'])} | "
                  f"{_pair(m['hi'], e and e['hi'])} | {describe(m['touching'], voxels)} | {te} |")  # fmt: skip
        sel = [r for r in evolved_rows if r["morph"] == morph]
        if sel:
            theta = np.array([json.loads(r["theta"]) for r in sel])
            b, ev = simulate(morph, theta, 0.001, max(max(steps), 1), args.overrides)
            for p, r in enumerate(sel):
                mine = measure(ev.voxels["centres"][p], ev.voxels["sides"][p], voxels, steps, k0)
                theirs = [from_engine(engine.get(("evolved_nonsensing", morph, r["seed"], k)), dt) for k in steps]
                later.append((morph, r["seed"], ev.fitness_mm[p], float(r["voxelyze_mm"]), mine, theirs))
            header = [k * dt for k in steps]
    if later:
        print()
        print("The engine's evolved non-sensing bests (1 mm, 40 Hz), walking: CoM z (mm) at each time, and its mean and minimum")
        print(f"over {T_MEAN:g} s <= t <= {max(args.times):g} s; distance (mm) vsr_mj / engine.")
        print()
        print("| morph | seed | distance | " + " | ".join(f"CoM z at {t:.4g} s" for t in header) + " | mean | min |")
        print("|---|---|---|" + "---|" * len(header) + "---|---|")
        for morph, seed, d_mj, d_eng, mine, theirs in later:
            cells = [_pair(m["com"], e and e["com"], ".2f") for m, e in zip(mine, theirs)]
            m, e = mine[-1], theirs[-1]
            cells += [_pair(m["mean"], e and e["mean"], ".2f"), _pair(m["min"], e and e["min"], ".2f")]
            print(f"| {morph} | {seed} | {d_mj:.1f} / {d_eng:.1f} | " + " | ".join(cells) + " |")
    print()
    print(f"({time.perf_counter() - t_start:.1f} s)")


if __name__ == "__main__":
    main()
