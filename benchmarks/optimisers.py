"""CMA-ES against AFPO at the same number of evaluations (`ea=afpo,cmaes` in one sweep).

    python -m vsr_mj.main -m morph=worm,biped controller=nonsensing,sensing ea=afpo,cmaes \\
        'seed=range(3)' sim=fast ea.n_gen=100 hydra/launcher=processes hydra.sweep.dir=multirun/optimisers
    python -m vsr_mj.report multirun/optimisers --out multirun/optimisers/report   # its runs.csv
    python -m benchmarks.optimisers [docs/data/optimisers.csv] [--curves multirun/optimisers --plot FILE.png]

Reads a runs table (the report's `runs.csv`; the committed one is docs/data/optimisers.csv, one row
per run with its best's θ) and prints, per setup (env, physics, sim, n_pop × n_gen) × morph ×
controller, each optimiser's runs, evaluations per run (and how many of them were simulated: AFPO
does not simulate a child equal to its parent) and mean ± sd best distance (mm), the ratio
of means CMA-ES / AFPO and the two-sided Mann-Whitney U p-value between them. `--curves DIR` with
`--plot` draws every cell's best-so-far against evaluations (mean over seeds) from the run
folders' history.csv under DIR. `--by controller sensing distributed` compares two controllers
the same way (cells: setup × morph × ea).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.protocol import ORDER, _f, _values, read
from vsr_mj.report.tables import fmt_p, summary, u_test, write_rows_csv

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ROOT / "docs" / "data" / "optimisers.csv"
SETUP = ("env", "physics", "sim", "n_pop", "n_gen")


LABELS = {"afpo": "AFPO", "cmaes": "CMA-ES"}
OTHER = {"ea": "controller", "controller": "ea"}  # the column that, with morph, makes a cell


def _value(r: dict, column: str) -> str:
    return r.get(column) or ("afpo" if column == "ea" else "")


def compare(rows: list[dict], by: str = "ea", a: str = "afpo", b: str = "cmaes") -> list[dict]:
    """One dict per setup × morph × the other column (`OTHER[by]`): for `by` = a and = b, the runs'
    n, evaluations, mean simulations, mean and sd (keys `<a>_n`, ...); the ratio b / a, U-test p."""
    other = OTHER[by]
    cells: dict[tuple, dict[str, list[dict]]] = {}
    for r in rows:
        cells.setdefault((*(r[k] for k in SETUP), r["morph"], _value(r, other)), {}).setdefault(_value(r, by), []).append(r)
    out = []
    for key in sorted(cells, key=lambda k: (k[:5], ORDER.get(k[5], 9), k[5], ORDER.get(k[6], 9), k[6])):
        cell = dict(zip(SETUP, key[:5]), morph=key[5]) | {other: key[6]}
        values = {}
        for v in (a, b):
            sel = cells[key].get(v, [])
            values[v] = _values(sel, "fitness_mm")
            mean, sd, n = summary(values[v])
            evals = sorted({int(r["evaluations"]) for r in sel if r.get("evaluations", "") != ""})
            sims = [int(r["simulations"]) for r in sel if r.get("simulations", "") != ""]
            cell |= {f"{v}_n": n, f"{v}_evaluations": "/".join(map(str, evals)), f"{v}_simulations": float(np.mean(sims)) if sims else np.nan,
                     f"{v}_mean_mm": mean, f"{v}_sd_mm": sd}  # fmt: skip
        cell["ratio"] = cell[f"{b}_mean_mm"] / cell[f"{a}_mean_mm"] if cell[f"{a}_mean_mm"] else np.nan
        cell["u_p"] = u_test(values[a], values[b])
        out.append(cell)
    return out


def print_table(cells: list[dict], by: str = "ea", a: str = "afpo", b: str = "cmaes") -> None:
    other, (la, lb) = OTHER[by], (LABELS.get(a, a), LABELS.get(b, b))
    print(
        f"| sim | n_pop × n_gen | morph | {other} | evaluations per run (simulated: {la} / {lb}) | {la} mm (n) | {lb} mm (n) | {lb} / {la} | U-test p |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for c in cells:
        evals = (
            c[f"{a}_evaluations"]
            if c[f"{a}_evaluations"] == c[f"{b}_evaluations"]
            else f"{c[f'{a}_evaluations']} / {c[f'{b}_evaluations']}"
        )
        evals += f" ({_f(c[f'{a}_simulations'], 0)} / {_f(c[f'{b}_simulations'], 0)})"
        print(f"| {c['sim']} | {c['n_pop']} × {c['n_gen']} | {c['morph']} | {c[other]} | {evals} "
              f"| {_f(c[f'{a}_mean_mm'])} ± {_f(c[f'{a}_sd_mm'])} ({c[f'{a}_n']}) | {_f(c[f'{b}_mean_mm'])} ± {_f(c[f'{b}_sd_mm'])} ({c[f'{b}_n']}) "
              f"| {_f(c['ratio'], 2)} | {fmt_p(c['u_p'])} |")  # fmt: skip


def curves(folder: Path) -> dict[tuple[str, str, str], list[list[tuple[int, float]]]]:
    """(morph, controller, ea) -> per run, its (evaluations, best so far mm) per generation, from history.csv."""
    from vsr_mj.system import records

    out: dict = {}
    for hist in sorted(Path(folder).rglob(records.HISTORY)):
        cfg = records.read_yaml(hist.parent / records.CONFIG)
        key = (cfg["morph"]["name"], cfg["controller"]["name"], cfg["ea"].get("name", "afpo"))
        out.setdefault(key, []).append([(int(h["evaluations"]), float(h["best_fitness_mm"])) for h in records.read_history(hist)])
    return out


def plot(runs: dict, path: Path, by: str = "ea", a: str = "afpo", b: str = "cmaes") -> Path:
    """One panel per morph × the other column: the mean best-so-far of `by` = a and = b (a band: min to max over seeds)."""
    from vsr_mj.views.plots import pyplot, save_figure

    plt = pyplot()
    column = {"controller": 1, "ea": 2}
    of = lambda k, c: k[column[c]]  # noqa: E731
    cells = sorted({(k[0], of(k, OTHER[by])) for k in runs if of(k, by) in (a, b)}, key=lambda k: (ORDER.get(k[0], 9), ORDER.get(k[1], 9)))
    if not cells:
        raise SystemExit(f"--plot {path}: no history.csv of {by}={a} or {b} under the --curves folder")
    fig, axes = plt.subplots(1, len(cells), figsize=(3.0 * len(cells), 3.0), squeeze=False)
    for ax, (morph, rest) in zip(axes[0], cells):
        for i, v in enumerate((a, b)):
            sel = [r for k, rs in runs.items() if k[0] == morph and of(k, OTHER[by]) == rest and of(k, by) == v for r in rs]
            if not sel:
                continue
            n = min(len(r) for r in sel)
            x = np.array([e for e, _ in sel[0][:n]])
            y = np.array([[f for _, f in r[:n]] for r in sel])
            ax.plot(x, y.mean(axis=0), color=f"C{i}", label=f"{LABELS.get(v, v)} ({len(sel)} seeds)")
            ax.fill_between(x, y.min(axis=0), y.max(axis=0), color=f"C{i}", alpha=0.2)
        ax.set_title(f"{morph}, {rest}", fontsize=9)
        ax.set_xlabel("evaluations")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("best distance so far (mm)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("table", nargs="?", type=Path, default=DEFAULT, help="a runs table (the report's runs.csv)")
    ap.add_argument("--curves", type=Path, default=None, metavar="SWEEP_DIR", help="the sweep's run folders, for --plot")
    ap.add_argument("--plot", type=Path, default=None, help="write the best-so-far figure here (needs --curves)")
    ap.add_argument("--out", type=Path, default=None, help="write the cells as CSV here")
    ap.add_argument("--by", nargs=3, default=["ea", "afpo", "cmaes"], metavar=("COLUMN", "A", "B"),
                    help="compare B against A in COLUMN: ea (default: afpo cmaes) or controller (e.g. sensing distributed)")  # fmt: skip
    args = ap.parse_args(argv)
    by, a, b = args.by
    if by not in OTHER:
        raise SystemExit(f"--by: COLUMN must be one of {', '.join(OTHER)}, got {by!r}")
    rows = read(args.table)
    print(f"{by}: {b} against {a}, {time.strftime('%Y-%m-%d')}: {args.table} ({len(rows)} runs)\n")
    cells = compare(rows, by, a, b)
    print_table(cells, by, a, b)
    if args.out:
        write_rows_csv(args.out, cells)
    if args.plot:
        if args.curves is None:
            raise SystemExit("--plot needs --curves SWEEP_DIR (the run folders' history.csv)")
        plot(curves(args.curves), args.plot, by, a, b)
    return 0 if rows else 1


if __name__ == "__main__":
    sys.exit(main())
