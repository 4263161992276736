"""Closed-loop parity: the controllers evolved inside the paper's engine, evaluated in vsr_mj.

    python -m benchmarks.closed_loop [overrides ...] [--out FILE.csv]

Every row of `benchmarks/data/evolved_public.csv` (the final bests of Algorithm 1 run inside the
engine, 5 seeds per morph × controller, its distance `voxelyze_mm`) is evaluated with the
project's own evaluator at the reference's set-up (gravity 9.81 m/s^2, even surface, amplitude
1 mm for the sinusoid) and any overrides (e.g. `physics.bond_layout=beam`). Printed per morph ×
controller: the engine's and vsr_mj's mean distance (mm), the median ratio vsr_mj / engine, the
share of rows with the same sign, and the Spearman correlation of the distances (over 5 rows it
says little; the engines' own spread is in the reference's README). Targets: sensing
worm median ratio >= 0.5, biped >= 0.25, >= 80 % forward; non-sensing 0.5-2x, all forward. The
engine's update order (`physics.command_acts=next_step`, the default) is what makes the sensing
bests transfer: `physics.command_acts=same_step` measures the order before it.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats

from vsr_mj.config import compose
from vsr_mj.evaluation.build import build
from vsr_mj.system import records

DATA = Path(__file__).resolve().parent / "data" / "evolved_public.csv"
COLUMNS = ["morph", "controller", "n", "engine_mean_mm", "mj_mean_mm", "median_ratio", "same_sign", "spearman"]
REFERENCE_OVERRIDES = ["env=even", "env.gravity_norm=9.81"]


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the evaluated config, e.g. physics.bond_layout=beam")
    ap.add_argument("--out", type=Path, default=None, help="write the summary CSV here")
    args = ap.parse_args(argv)
    with open(DATA, newline="") as f:
        rows = list(csv.DictReader(f))
    print(f"closed-loop parity {time.strftime('%Y-%m-%d')}; overrides: {' '.join(args.overrides) or '(none)'}")
    print("| morph | controller | n | engine mean mm | vsr_mj mean mm | median ratio | same sign | Spearman |")
    print("|---|---|---|---|---|---|---|---|")
    out = []
    for morph, ctrl in dict.fromkeys((r["morph"], r["controller"]) for r in rows):
        sel = [r for r in rows if r["morph"] == morph and r["controller"] == ctrl]
        ref = np.array([float(r["voxelyze_mm"]) for r in sel])
        theta = np.array([json.loads(r["theta"]) for r in sel])
        over = [f"morph={morph}", f"controller={ctrl}", *REFERENCE_OVERRIDES]
        over += ["controller.params.amplitude_m=0.001"] if ctrl == "nonsensing" else []
        b = build(compose([*over, *args.overrides]), len(sel))
        d = b.evaluator.evaluate(theta).fitness_mm
        row = dict(
            morph=morph,
            controller=ctrl,
            n=len(sel),
            engine_mean_mm=float(ref.mean()),
            mj_mean_mm=float(d.mean()),
            median_ratio=float(np.median(d / ref)),
            same_sign=float(np.mean(np.sign(d) == np.sign(ref))),
            spearman=float(stats.spearmanr(ref, d)[0]) if len(sel) > 2 else float("nan"),
        )
        out.append(row)
        print(
            f"| {morph} | {ctrl} | {row['n']} | {row['engine_mean_mm']:.1f} | {row['mj_mean_mm']:.1f} | {row['median_ratio']:.2f} "
            f"| {row['same_sign']:.0%} | {row['spearman']:.2f} |",
            flush=True,
        )
    if args.out:
        records.write_csv(args.out, COLUMNS, out)
    return out


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
