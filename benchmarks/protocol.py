"""The paper's protocol in vsr_mj against the same protocol run inside the paper's engine.

    python -m benchmarks.protocol [docs/data/paper_protocol.csv] [--plot FILE.png] [--out FILE.csv]
    python -m benchmarks.protocol --cost RUNS_DIR [--n-gen 120]

Reads a runs table (the report's `runs.csv`; the committed one is docs/data/paper_protocol.csv,
one row per run with its best's θ) and prints, per env × physics × sim × morph × controller, the
runs' n and mean ± sd fitness (mm); where the engine ran the same cell (even surface, worm,
biped and tripod, n_pop 30, n_gen 200, dt 0.14 ms: docs/data/paper_reference.csv, with its sources)
also the engine's mean ± sd over its 10 seeds, the ratio of means vsr_mj / engine and the
two-sided Mann-Whitney U p-value of vsr_mj's runs against the engine's 5 public seeds
(benchmarks/data/evolved_public.csv, the only per-seed values the reference gives). Then RQ1 per
row of the paper's Table 2 (is sensing better?): the mean of each controller, the U-test between
them, and the engine's answer. With validation scenarios (uneven surface), their distances too.

`--cost RUNS_DIR` measures what a budget costs instead: from every run folder under RUNS_DIR,
the wall time its history.csv records at generation `--n-gen` (a run with n_gen = G is the first
G generations of a longer one with the same seed), per morph × env × controller, and what a
sweep of those cells takes two jobs at a time.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

from vsr_mj.report.tables import fmt_p, summary, u_test, write_rows_csv

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ROOT / "docs" / "data" / "paper_protocol.csv"
PUBLIC = Path(__file__).resolve().parent / "data" / "evolved_public.csv"
# The engine's own protocol over 10 seeds (mean, sd in mm), and its RQ1 U-test p (sensing against
# non-sensing), as docs/data/paper_reference.csv holds them.
ENGINE = {
    ("worm", "nonsensing"): (220.0, 0.9),
    ("worm", "sensing"): (174.6, 38.5),
    ("biped", "nonsensing"): (149.3, 0.5),
    ("biped", "sensing"): (83.6, 18.9),
    ("tripod", "nonsensing"): (116.6, 0.2),
    ("tripod", "sensing"): (27.2, 13.2),
}
ENGINE_RQ1_P = {"worm": 0.026, "biped": 1.8e-4, "tripod": 1.8e-4}
ENGINE_CELL = dict(env="even", sim="paper", n_pop="30", n_gen="200")  # the cell the engine ran (physics: ENGINE_PHYSICS)
ENGINE_PHYSICS = ("voxelyze", "voxelyze_1217")  # the preset, and its version of 2026-12-17 to 23
ORDER = {"worm": 0, "biped": 1, "tripod": 2, "nonsensing": 0, "sensing": 1}


def read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def public_seeds() -> dict[tuple[str, str], list[float]]:
    out: dict[tuple[str, str], list[float]] = {}
    for r in read(PUBLIC):
        out.setdefault((r["morph"], r["controller"]), []).append(float(r["voxelyze_mm"]))
    return out


def _engine_cell(setup: dict) -> bool:
    """Whether a cell's set-up is the one the engine ran (`ENGINE_CELL`, on `ENGINE_PHYSICS`)."""
    return setup["physics"] in ENGINE_PHYSICS and all(setup[k] == v for k, v in ENGINE_CELL.items())


def _values(rows: list[dict], column: str) -> list[float]:
    return [float(r[column]) if r.get(column, "") != "" else np.nan for r in rows]


def compare(rows: list[dict]) -> tuple[list[dict], list[dict]]:
    """(cells, rq1): one dict per cell and measure, one per row of Table 2 (controllers side by side)."""
    public = public_seeds()
    setup = ("env", "physics", "sim", "n_pop", "n_gen")
    by: dict[tuple, list[dict]] = {}
    for r in rows:
        by.setdefault((*(r[k] for k in setup), r["morph"], r["controller"]), []).append(r)
    keys = sorted(by, key=lambda k: (k[:5], ORDER.get(k[5], 9), k[5], ORDER.get(k[6], 9), k[6]))
    cells, rq1 = [], {}
    for key in keys:
        sel, (morph, ctrl) = by[key], key[5:]
        measures = ["fitness_mm"] + [c for c in sel[0] if c.endswith("_mm") and c != "fitness_mm" and any(r[c] != "" for r in sel)]
        for m in measures:
            v = _values(sel, m)
            mean, sd, n = summary(v)
            cell = dict(zip(setup, key[:5]), morph=morph, controller=ctrl, measure=m[: -len("_mm")], n=n, mean_mm=mean, sd_mm=sd,
                        engine_mean_mm=np.nan, engine_sd_mm=np.nan, ratio=np.nan, u_p=np.nan)  # fmt: skip
            if m == "fitness_mm" and _engine_cell(dict(zip(setup, key[:5]))) and (morph, ctrl) in ENGINE:
                e_mean, e_sd = ENGINE[morph, ctrl]
                cell |= dict(engine_mean_mm=e_mean, engine_sd_mm=e_sd, ratio=mean / e_mean, u_p=u_test(v, public[morph, ctrl]))
            cells.append(cell)
            if m == "fitness_mm":
                rq1.setdefault((*key[:5], morph), {})[ctrl] = v
    rows_rq1 = []
    for (*s, morph), got in rq1.items():
        if {"nonsensing", "sensing"} <= set(got):
            ns, se = summary(got["nonsensing"])[0], summary(got["sensing"])[0]
            engine = _engine_cell(dict(zip(setup, s))) and morph in ENGINE_RQ1_P
            rows_rq1.append(dict(zip(setup, s), morph=morph, nonsensing_mm=ns, sensing_mm=se, u_p=u_test(got["nonsensing"], got["sensing"]),
                                 engine_nonsensing_mm=ENGINE[morph, "nonsensing"][0] if engine else np.nan,
                                 engine_sensing_mm=ENGINE[morph, "sensing"][0] if engine else np.nan,
                                 engine_u_p=ENGINE_RQ1_P[morph] if engine else np.nan))  # fmt: skip
    return cells, rows_rq1


def answer(better: float, worse: float, p: float) -> str:
    """RQ1's answer from the two means and the U-test's p (at 0.05)."""
    if not (np.isfinite(better) and np.isfinite(worse)):
        return "n/a"
    word = "better" if better > worse else "worse"
    return f"sensing {word}" + ("" if p < 0.05 else " (not significant)")


def _f(x: float, d: int = 1) -> str:
    return "" if not np.isfinite(x) else f"{x:.{d}f}"


def print_tables(cells: list[dict], rq1: list[dict]) -> None:
    print("| env | physics | sim | n_pop × n_gen | morph | controller | measure | n | vsr_mj mm | engine mm | ratio | U-test p |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c in cells:
        eng = f"{c['engine_mean_mm']:.1f} ± {c['engine_sd_mm']:.1f}" if np.isfinite(c["engine_mean_mm"]) else ""
        print(f"| {c['env']} | {c['physics']} | {c['sim']} | {c['n_pop']} × {c['n_gen']} | {c['morph']} | {c['controller']} | {c['measure']} "
              f"| {c['n']} | {_f(c['mean_mm'])} ± {_f(c['sd_mm'])} | {eng} | {_f(c['ratio'], 2)} | {fmt_p(c['u_p']) if np.isfinite(c['u_p']) else ''} |")  # fmt: skip
    print()
    print(
        "| env | physics | sim | n_pop × n_gen | morph | vsr_mj NS / S mm | U-test p | RQ1 in vsr_mj | engine NS / S mm | engine p | RQ1 in the engine |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rq1:
        eng = np.isfinite(r["engine_u_p"])
        print(f"| {r['env']} | {r['physics']} | {r['sim']} | {r['n_pop']} × {r['n_gen']} | {r['morph']} | {_f(r['nonsensing_mm'])} / {_f(r['sensing_mm'])} "
              f"| {fmt_p(r['u_p'])} | {answer(r['sensing_mm'], r['nonsensing_mm'], r['u_p'])} "
              f"| {(_f(r['engine_nonsensing_mm']) + ' / ' + _f(r['engine_sensing_mm'])) if eng else ''} | {fmt_p(r['engine_u_p']) if eng else ''} "
              f"| {answer(r['engine_sensing_mm'], r['engine_nonsensing_mm'], r['engine_u_p']) if eng else ''} |")  # fmt: skip


def plot(rows: list[dict], path: Path) -> Path:
    """Each even-surface cell's runs as points, the engine's mean ± sd beside them, one panel per morph."""
    from vsr_mj.views.plots import pyplot, save_figure

    plt = pyplot()

    public = public_seeds()
    even = [r for r in rows if r["env"] == "even" and r["physics"] in ENGINE_PHYSICS and r["sim"] == "paper"]
    morphs = sorted({r["morph"] for r in even}, key=lambda m: ORDER.get(m, 9))
    if not morphs:
        raise SystemExit(f"--plot {path}: no runs on the even surface at physics voxelyze and sim paper")
    fig, axes = plt.subplots(1, len(morphs), figsize=(3.2 * len(morphs), 3.4), squeeze=False)
    for ax, morph in zip(axes[0], morphs):
        for i, ctrl in enumerate(("nonsensing", "sensing")):
            v = [float(r["fitness_mm"]) for r in even if r["morph"] == morph and r["controller"] == ctrl and r["fitness_mm"] != ""]
            x = i * 2 + np.linspace(-0.15, 0.15, len(v)) if v else []
            ax.plot(x, v, "o", color=f"C{i}", alpha=0.7, label="vsr_mj" if i == 0 else None)
            if (morph, ctrl) in ENGINE:
                m, sd = ENGINE[morph, ctrl]
                ax.errorbar(i * 2 + 0.6, m, yerr=sd, fmt="s", color="k", capsize=4, label="engine, 10 seeds" if i == 0 else None)
                pub = public[morph, ctrl]
                ax.plot(np.full(len(pub), i * 2 + 0.6), pub, "x", color="0.5", label="engine, public seeds" if i == 0 else None)
        ax.set_xticks([0.3, 2.3], ["non-sensing", "sensing"])
        ax.set_title(morph)
        ax.set_ylabel("best distance (mm)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.suptitle("even surface, n_pop 30, n_gen 200, dt 0.14 ms", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)[0]


def cost(folder: Path, n_gen: int) -> list[dict]:
    """Per morph × env × controller: the runs under `folder` that reached generation `n_gen`, and
    their mean and total wall time to it (s), from their history.csv and config.yaml."""
    from vsr_mj.system import records

    by: dict[tuple, list[float]] = {}
    for hist in sorted(Path(folder).rglob(records.HISTORY)):
        rows = records.read_history(hist)
        if len(rows) <= n_gen:
            continue
        cfg = records.read_yaml(hist.parent / records.CONFIG)
        key = (cfg["morph"]["name"], cfg["env"]["name"], cfg["controller"]["name"])
        by.setdefault(key, []).append(rows[n_gen]["wall_s"])
    keys = sorted(by, key=lambda k: (ORDER.get(k[0], 9), k[1], ORDER.get(k[2], 9)))
    return [
        dict(morph=m, env=e, controller=c, n=len(by[m, e, c]), mean_s=float(np.mean(by[m, e, c])), total_s=float(np.sum(by[m, e, c])))
        for m, e, c in keys
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("table", nargs="?", type=Path, default=DEFAULT, help="a runs table (the report's runs.csv)")
    ap.add_argument(
        "--cost", type=Path, default=None, metavar="RUNS_DIR", help="measure the wall time of a budget from these runs' histories"
    )
    ap.add_argument("--n-gen", type=int, default=200, help="the budget's generations (--cost)")
    ap.add_argument("--plot", type=Path, default=None, help="write the even-surface figure here (its suffix names the format)")
    ap.add_argument("--out", type=Path, default=None, help="write the cells as CSV here")
    args = ap.parse_args(argv)
    if args.cost is not None:
        cells = cost(args.cost, args.n_gen)
        print(f"wall time to generation {args.n_gen} {time.strftime('%Y-%m-%d')}: {args.cost}\n")
        print("| morph | env | controller | runs | mean min per run |")
        print("|---|---|---|---|---|")
        for c in cells:
            print(f"| {c['morph']} | {c['env']} | {c['controller']} | {c['n']} | {c['mean_s'] / 60:.1f} |")
        per_seed = sum(c["mean_s"] for c in cells)
        print(f"\none seed of every cell: {per_seed / 60:.1f} core-minutes, {per_seed / 120:.1f} minutes two jobs at a time")
        return 0 if cells else 1
    rows = read(args.table)
    print(f"paper protocol {time.strftime('%Y-%m-%d')}: {args.table} ({len(rows)} runs)\n")
    cells, rq1 = compare(rows)
    print_tables(cells, rq1)
    if args.out:
        write_rows_csv(args.out, cells)
    if args.plot:
        plot(rows, args.plot)
    return 0 if rows else 1


if __name__ == "__main__":
    sys.exit(main())
