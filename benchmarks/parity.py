"""Physics parity: the same open-loop controllers in vsr_mj and in the paper's engine (Voxelyze).

    python -m benchmarks.parity [--reference FILE] [--out FILE.csv] [--morph worm ...]
                                [--kind random_s0 ...] [--limit N] [overrides ...]

Every row of a reference CSV (`benchmarks/data/open_loop.csv` by default: distances measured in
Kriegman's Voxelyze fork, see `benchmarks/data/README.md`) is one non-sensing controller of eq. 1:
its phases and rest sides, in vsr_mj's voxel order, and its frequency. Each is evaluated with the
project's own evaluator (`vsr_mj.evaluation.build`, `controller=nonsensing`, the reference's set-up: gravity
9.81 m/s^2, amplitude 1 mm) at the composed `sim`/`physics` presets and any overrides, e.g.
`physics=physical sim=fast`. Printed per morphology x kind: n, median |d| in the reference and
in vsr_mj (mm), their ratio, the Spearman correlation of the signed distances, the share of rows
with the same sign, and for `search` rows the ratio of the best (largest signed) distances; for
`sine_frequency`, the worm's median |d| per frequency. `--out` writes one row per morph x kind.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats

from vsr_mj.config import compose

HERE = Path(__file__).resolve().parent
DEFAULT_REFERENCE = HERE / "data" / "open_loop.csv"
COLUMNS = ["morph", "kind", "n", "median_abs_ref_mm", "median_abs_mj_mm", "ratio", "spearman", "same_sign", "best_ratio"]
SEARCH_KINDS = ("search",)
# The reference engine's set-up (benchmarks/data/README.md) where it differs from the defaults.
REFERENCE_OVERRIDES = ["controller=nonsensing", "env=even", "env.gravity_norm=9.81", "controller.params.amplitude_m=0.001"]


def read_reference(path: Path) -> list[dict]:
    """The rows of a reference CSV, with `phases_rad`, `rest_mm` as arrays and numbers parsed."""
    need = {"morph", "kind", "cid", "phases_rad", "rest_mm", "frequency_hz", "distance_mm"}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = need - set(reader.fieldnames or [])
        if missing:
            raise SystemExit(f"{path}: missing column(s) {', '.join(sorted(missing))}")
        rows = []
        for line, r in enumerate(reader, start=2):
            try:
                phases = np.array(r["phases_rad"].split(), dtype=float)
                rest = np.array(r["rest_mm"].split(), dtype=float) * 1e-3
                row = dict(
                    morph=r["morph"],
                    kind=r["kind"],
                    cid=int(r["cid"]),
                    phases=phases,
                    rest=rest,
                    frequency_hz=float(r["frequency_hz"]),
                    ref_mm=float(r["distance_mm"]),
                )
            except ValueError as e:
                raise SystemExit(f"{path}, line {line}: {e}") from None
            if len(phases) != len(rest) or not (np.isfinite(phases).all() and np.isfinite(rest).all()):
                raise SystemExit(f"{path}, line {line}: phases_rad and rest_mm must be finite and of one length")
            rows.append(row)
    return rows


def select(rows: list[dict], morphs=None, kinds=None, limit: int | None = None) -> list[dict]:
    """The rows of these morphologies and kinds (all if None), at most `limit` per morph x kind (the first)."""
    rows = [r for r in rows if (morphs is None or r["morph"] in morphs) and (kinds is None or r["kind"] in kinds)]
    if limit is not None:
        seen: dict[tuple, int] = {}
        kept = []
        for r in rows:
            k = (r["morph"], r["kind"])
            seen[k] = seen.get(k, 0) + 1
            if seen[k] <= limit:
                kept.append(r)
        rows = kept
    return rows


def evaluate_rows(rows: list[dict], overrides: list[str]) -> np.ndarray:
    """vsr_mj's signed distance (mm) of each row, one Batch per (morph, frequency); NaN if diverged."""
    from vsr_mj.evaluation.build import build

    out = np.full(len(rows), np.nan)
    groups: dict[tuple[str, float], list[int]] = {}
    for i, r in enumerate(rows):
        groups.setdefault((r["morph"], r["frequency_hz"]), []).append(i)
    for (morph, freq), idx in groups.items():
        cfg = compose([*REFERENCE_OVERRIDES, f"morph={morph}", f"controller.frequency_hz={freq}", *overrides])
        b = build(cfg, capacity=len(idx))
        if b.robot.n != len(rows[idx[0]]["phases"]):
            raise SystemExit(f"{morph}: the reference has {len(rows[idx[0]]['phases'])} voxels, vsr_mj's has {b.robot.n}")
        theta = np.empty((len(idx), 2 * b.robot.n))
        theta[:, 0::2] = [rows[i]["rest"] for i in idx]
        theta[:, 1::2] = [rows[i]["phases"] for i in idx]
        t = time.perf_counter()
        ev = b.evaluator.evaluate(theta)
        d = np.where(ev.diverged, np.nan, ev.fitness_mm)
        out[idx] = d
        print(
            f"  {morph} f = {freq:g} Hz: {len(idx)} rows in {time.perf_counter() - t:.1f} s"
            f"{f', {int(ev.diverged.sum())} diverged' if ev.diverged.any() else ''}",
            file=sys.stderr,
        )
    return out


def summarise(rows: list[dict], mj: np.ndarray) -> list[dict]:
    """One summary dict (COLUMNS) per (morph, kind), in the reference's order."""
    keys = list(dict.fromkeys((r["morph"], r["kind"]) for r in rows))
    out = []
    for morph, kind in keys:
        idx = [i for i, r in enumerate(rows) if (r["morph"], r["kind"]) == (morph, kind)]
        ref = np.array([rows[i]["ref_mm"] for i in idx])
        sim = mj[idx]
        ok = np.isfinite(sim)
        ref_ok, sim_ok = ref[ok], sim[ok]
        med_ref, med_mj = float(np.median(np.abs(ref))), float(np.median(np.abs(sim_ok))) if ok.any() else float("nan")
        rho = float(stats.spearmanr(ref_ok, sim_ok).statistic) if ok.sum() > 2 else float("nan")
        best = ""
        if kind in SEARCH_KINDS and ok.any():
            best = float(sim_ok.max() / ref.max())
        out.append(
            dict(
                morph=morph,
                kind=kind,
                n=len(idx),
                median_abs_ref_mm=med_ref,
                median_abs_mj_mm=med_mj,
                ratio=med_mj / med_ref,
                spearman=rho,
                same_sign=float(np.mean(np.sign(ref_ok) == np.sign(sim_ok))) if ok.any() else float("nan"),
                best_ratio=best,
                n_diverged=int((~ok).sum()),
            )
        )
    return out


def by_frequency(rows: list[dict], mj: np.ndarray) -> list[tuple]:
    """(frequency, n, median |d| reference, median |d| vsr_mj) of the `sine_frequency` rows."""
    out = []
    freqs = sorted({r["frequency_hz"] for r in rows if r["kind"] == "sine_frequency"})
    for f in freqs:
        idx = [i for i, r in enumerate(rows) if r["kind"] == "sine_frequency" and r["frequency_hz"] == f]
        ref = np.abs([rows[i]["ref_mm"] for i in idx])
        sim = np.abs(mj[idx])
        out.append((f, len(idx), float(np.median(ref)), float(np.nanmedian(sim))))
    return out


def _fmt(v, spec):
    return "" if v == "" else format(v, spec)


def print_table(summary, freqs, header: str) -> None:
    print(header)
    print()
    print("| morph | kind | n | median \\|d\\| ref (mm) | median \\|d\\| vsr_mj (mm) | ratio | Spearman | same sign | best ratio |")
    print("|---|---|---|---|---|---|---|---|---|")
    for s in summary:
        div = f" ({s['n_diverged']} diverged)" if s["n_diverged"] else ""
        print(
            f"| {s['morph']} | {s['kind']} | {s['n']}{div} | {s['median_abs_ref_mm']:.1f} | {s['median_abs_mj_mm']:.1f} | "
            f"{s['ratio']:.2f} | {s['spearman']:.2f} | {100 * s['same_sign']:.0f} % | {_fmt(s['best_ratio'], '.2f')} |"
        )
    if freqs:
        print()
        print("| worm, f (Hz) | n | median \\|d\\| ref (mm) | median \\|d\\| vsr_mj (mm) | ratio |")
        print("|---|---|---|---|---|")
        for f, n, ref, sim in freqs:
            print(f"| {f:g} | {n} | {ref:.1f} | {sim:.1f} | {sim / ref:.2f} |")


def write_csv(path: Path, summary) -> None:
    """Write the summary atomically (`records.atomic_path`), exactly COLUMNS, one row per morph x kind."""
    from vsr_mj.system import records

    with records.atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for s in summary:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in s.items()})


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the evaluated config, e.g. physics=physical sim=fast")
    ap.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE, help="reference CSV (default: %(default)s)")
    ap.add_argument("--out", type=Path, default=None, help="write the summary CSV here")
    ap.add_argument("--morph", nargs="*", default=None, help="only these morphologies")
    ap.add_argument("--kind", nargs="*", default=None, help="only these kinds")
    ap.add_argument("--limit", type=int, default=None, help="at most this many rows per morph x kind (the first ones)")
    args = ap.parse_args(argv)
    if not args.reference.is_file():
        raise SystemExit(f"--reference: no such file {args.reference}")
    rows = select(read_reference(args.reference), args.morph, args.kind, args.limit)
    if not rows:
        raise SystemExit("no reference rows selected")
    t = time.perf_counter()
    mj = evaluate_rows(rows, args.overrides)
    summary = summarise(rows, mj)
    header = (
        f"parity {time.strftime('%Y-%m-%d')}: {args.reference.name}, overrides: {' '.join(args.overrides) or '(none)'}; "
        f"{len(rows)} rows in {time.perf_counter() - t:.0f} s"
    )
    print_table(summary, by_frequency(rows, mj), header)
    if args.out is not None:
        write_csv(args.out, summary)
    return summary


if __name__ == "__main__":
    main()
