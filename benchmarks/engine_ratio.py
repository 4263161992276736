"""Time per evaluation against the paper's engine, side by side in one run on one core, per stepping form.

    python -m benchmarks.engine_ratio [--engine BIN] [--rounds 2] [--n 31] [--morph worm biped tripod] [--forms stepwise compiled]

The same 31 controllers per morphology: the first `random_rest` rows of the reference
(`benchmarks/data/open_loop.csv`: non-sensing, eq. 1; random ones for a body it does
not hold, e.g. `block444`) and 31 random sensing ones.
vsr_mj evaluates them as one population on one thread at `sim=paper` (10,000 steps of
0.14 ms), once per form, after a warm-up; the CPU time of `evaluate` over 31 is the time per
evaluation. The forms: `compiled` (the default: the whole loop in compiled code, `vsr_mj.evaluation.rollout`),
`stepwise` (`sim.compiled=false`: one Batch call per control step), `before` (vsr_mj until
2026-12-23: `physics=voxelyze_1217`, stepwise), `beam` (the tendon bonds, `physics.bond_layout=beam`). With the engine (a `voxelyzeMain` built from the reference's
snapshot, outside this repository: `--engine` or `VOXELYZE_BIN`; the reference's harness writes
its input files), each non-sensing controller is one engine process, file I/O included, CPU time
of this process and the child. The stock engine has no sensing controller: a sensing cell is
compared with the engine's open-loop time times its closed loop's measured cost over it
(`SENSING_COST`, the ratio the paper's engine's reference runs measured: benchmarks/README.md). Everything
runs pinned to the first usable core, the forms and the engine interleaved round by round; the
median over rounds counts. Printed: ms per evaluation, and each form's ratio to the engine.
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

from vsr_mj.config import compose
from vsr_mj.evaluation.build import build

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT.parent / "shared" / "voxelyze-reference"  # the engine's harness (with --engine only)
CONTROLLERS = ROOT / "benchmarks" / "data" / "open_loop.csv"  # the reference's open-loop rows, shipped here
FORMS = {  # form -> overrides
    "before": ["physics=voxelyze_1217", "sim.compiled=false"],  # vsr_mj until 2026-12-23: its physics, one Batch call per step
    "compiled": ["sim.compiled=true"],
    "stepwise": ["sim.compiled=false"],
    "beam": ["physics.bond_layout=beam"],
}
# The engine's closed loop (the paper's sensing network added inside it) over its open loop, per
# body: the reference's measurement (2026-12-16), applied to this run's open-loop engine time.
SENSING_COST = {"worm": 1.27, "biped": 1.10, "tripod": 1.23}


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def reference_rows(morph: str, n: int) -> list[dict]:
    """The first `n` `random_rest` rows of the reference for `morph`."""
    with open(CONTROLLERS, newline="") as f:
        return [r for r in csv.DictReader(f) if r["morph"] == morph and r["kind"] == "random_rest"][:n]


def nonsensing_theta(rows: list[dict]) -> np.ndarray:
    """(n, 2 n_voxels) eq. 1's theta (rest side, phase per voxel) of reference rows."""
    out = []
    for r in rows:
        rest = np.array(r["rest_mm"].split(), dtype=float) * 1e-3
        phase = np.array(r["phases_rad"].split(), dtype=float)
        out.append(np.ravel(np.column_stack([rest, phase])))
    return np.array(out)


class Engine:
    """The paper's engine through the reference's harness: one process per evaluation."""

    def __init__(self, binary: str):
        sys.path.insert(0, str(REFERENCE / "harness"))
        import common  # the reference's harness (outside this repository)
        import vxa

        self.binary, self.common, self.vxa = binary, common, vxa

    def specs(self, morph: str, rows: list[dict]) -> list:
        c = self.common
        return [
            self.vxa.VxaSpec(
                np.array(c.MORPHS[morph]),
                np.array(r["phases_rad"].split(), float) / (2 * np.pi),
                rest_side_m=np.array(r["rest_mm"].split(), float) * 1e-3,
                frequency_hz=float(r["frequency_hz"]),
                amplitude_frac=c.A / c.S0,
                dt=c.DT,
                n_steps=c.N_SIM,
                init_cm_time=0.0,
            )
            for r in rows
        ]

    def ms_per_evaluation(self, specs: list) -> float:
        times = []
        for s in specs:
            p0, c0 = time.process_time(), _children_cpu()
            out = self.vxa.run(s, self.binary, timeout=60)
            times.append(time.process_time() - p0 + _children_cpu() - c0)
            assert not out["diverged"], out
        return float(np.median(times)) * 1e3


def vsr_ms_per_evaluation(b, theta: np.ndarray) -> float:
    t0 = time.process_time()
    b.evaluator.evaluate(theta)
    return (time.process_time() - t0) / len(theta) * 1e3


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--engine", default=os.environ.get("VOXELYZE_BIN"), help="voxelyzeMain (default: $VOXELYZE_BIN; none: vsr_mj only)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--n", type=int, default=31, help="controllers per morphology and controller")
    ap.add_argument("--n-sim", type=int, default=None, help="control steps (default: sim=paper's 10,000; the engine always runs 10,000)")
    ap.add_argument("--morph", nargs="+", default=["worm", "biped", "tripod"])
    ap.add_argument("--forms", nargs="+", default=["before", "stepwise", "compiled"], choices=sorted(FORMS), help="vsr_mj forms to time")
    args = ap.parse_args(argv)
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})
    try:
        return _run(args)
    finally:
        os.sched_setaffinity(0, cores)


def _run(args) -> list[dict]:
    engine = Engine(args.engine) if args.engine else None
    forms = list(dict.fromkeys(args.forms))
    cases = []  # (morph, controller, parts per form, theta, engine specs)
    for morph in args.morph:
        rows = reference_rows(morph, args.n)  # none for the blocks: random controllers, no engine
        for ctrl in ("nonsensing", "sensing"):
            over = [f"morph={morph}", f"controller={ctrl}", "sim=paper", "sim.nthread=1", "env.gravity_norm=9.81"]
            over += [f"sim.n_sim={args.n_sim}"] if args.n_sim else []
            parts = {f: build(compose([*over, *FORMS[f]]), args.n, 1) for f in forms}
            if ctrl == "nonsensing" and rows:
                theta = nonsensing_theta(rows)
            else:
                theta = parts[forms[0]].controller.random(np.random.default_rng(0), args.n)
            for b in parts.values():
                b.evaluator.evaluate(theta[:1])  # warm-up: the kernels compile
            specs = engine.specs(morph, rows) if engine and rows and ctrl == "nonsensing" else None
            cases.append((morph, ctrl, parts, theta, specs))
    times: dict = {}
    for _ in range(args.rounds):
        for morph, ctrl, parts, theta, specs in cases:
            for f, b in parts.items():
                times.setdefault((morph, ctrl, f), []).append(vsr_ms_per_evaluation(b, theta))
            if specs:
                times.setdefault((morph, "nonsensing", "engine"), []).append(engine.ms_per_evaluation(specs))
    print(f"{time.strftime('%Y-%m-%d %H:%M')}, one core, {args.n} controllers, {args.rounds} rounds (median), sim=paper")
    print("| morph | controller | engine ms | " + " | ".join(f"{f} ms | x engine" for f in forms) + " |")
    print("|---|---|---|" + "---|---|" * len(forms))
    rows_out = []
    for morph, ctrl, *_ in cases:
        med = {k: float(np.median(times[(morph, ctrl, k)])) for k in forms if (morph, ctrl, k) in times}
        open_loop = times.get((morph, "nonsensing", "engine"))
        eng = float(np.median(open_loop)) * (SENSING_COST.get(morph, np.nan) if ctrl == "sensing" else 1.0) if open_loop else None
        cells = " | ".join(f"{med[f]:.1f} | {f'{med[f] / eng:.2f}' if eng else ''}" for f in forms)
        print(f"| {morph} | {ctrl} | {f'{eng:.1f}' if eng else ''} | {cells} |", flush=True)
        rows_out.append(dict(morph=morph, controller=ctrl, engine=eng, **med))
    return rows_out


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
