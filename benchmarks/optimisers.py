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
folders' history.csv under DIR.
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


def compare(rows: list[dict]) -> list[dict]:
    """One dict per setup × morph × controller: AFPO's and CMA-ES's n, evaluations, mean, sd; ratio, U-test p."""
    by: dict[tuple, dict[str, list[dict]]] = {}
    for r in rows:
        by.setdefault((*(r[k] for k in SETUP), r["morph"], r["controller"]), {}).setdefault(r.get("ea") or "afpo", []).append(r)
    out = []
    for key in sorted(by, key=lambda k: (k[:5], ORDER.get(k[5], 9), k[5], ORDER.get(k[6], 9), k[6])):
        cell = dict(zip(SETUP, key[:5]), morph=key[5], controller=key[6])
        values = {}
        for ea in ("afpo", "cmaes"):
            sel = by[key].get(ea, [])
            values[ea] = _values(sel, "fitness_mm")
            mean, sd, n = summary(values[ea])
            evals = sorted({int(r["evaluations"]) for r in sel if r.get("evaluations", "") != ""})
            sims = [int(r["simulations"]) for r in sel if r.get("simulations", "") != ""]
            cell |= {f"{ea}_n": n, f"{ea}_evaluations": "/".join(map(str, evals)), f"{ea}_simulations": float(np.mean(sims)) if sims else np.nan,
                     f"{ea}_mean_mm": mean, f"{ea}_sd_mm": sd}  # fmt: skip
        cell["ratio"] = cell["cmaes_mean_mm"] / cell["afpo_mean_mm"] if cell["afpo_mean_mm"] else np.nan
        cell["u_p"] = u_test(values["afpo"], values["cmaes"])
        out.append(cell)
    return out


def print_table(cells: list[dict]) -> None:
    print(
        "| sim | n_pop × n_gen | morph | controller | evaluations per run (simulated: AFPO / CMA-ES) | AFPO mm (n) | CMA-ES mm (n) | CMA-ES / AFPO | U-test p |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for c in cells:
        evals = (
            c["afpo_evaluations"]
            if c["afpo_evaluations"] == c["cmaes_evaluations"]
            else f"{c['afpo_evaluations']} / {c['cmaes_evaluations']}"
        )
        evals += f" ({_f(c['afpo_simulations'], 0)} / {_f(c['cmaes_simulations'], 0)})"
        print(f"| {c['sim']} | {c['n_pop']} × {c['n_gen']} | {c['morph']} | {c['controller']} | {evals} "
              f"| {_f(c['afpo_mean_mm'])} ± {_f(c['afpo_sd_mm'])} ({c['afpo_n']}) | {_f(c['cmaes_mean_mm'])} ± {_f(c['cmaes_sd_mm'])} ({c['cmaes_n']}) "
              f"| {_f(c['ratio'], 2)} | {fmt_p(c['u_p'])} |")  # fmt: skip


def curves(folder: Path) -> dict[tuple[str, str, str], list[list[tuple[int, float]]]]:
    """(morph, controller, ea) -> per run, its (evaluations, best so far mm) per generation, from history.csv."""
    from vsr_mj import records

    out: dict = {}
    for hist in sorted(Path(folder).rglob(records.HISTORY)):
        cfg = records.read_yaml(hist.parent / records.CONFIG)
        key = (cfg["morph"]["name"], cfg["controller"]["name"], cfg["ea"].get("name", "afpo"))
        out.setdefault(key, []).append([(int(h["evaluations"]), float(h["best_fitness_mm"])) for h in records.read_history(hist)])
    return out


def plot(by: dict, path: Path) -> Path:
    """One panel per morph × controller: each optimiser's mean best-so-far (a band: min to max over seeds)."""
    from vsr_mj.plots import pyplot, save_figure

    plt = pyplot()
    cells = sorted({k[:2] for k in by}, key=lambda k: (ORDER.get(k[0], 9), ORDER.get(k[1], 9)))
    if not cells:
        raise SystemExit(f"--plot {path}: no history.csv under the --curves folder")
    fig, axes = plt.subplots(1, len(cells), figsize=(3.0 * len(cells), 3.0), squeeze=False)
    for ax, (morph, ctrl) in zip(axes[0], cells):
        for i, (ea, label) in enumerate((("afpo", "AFPO"), ("cmaes", "CMA-ES"))):
            runs = by.get((morph, ctrl, ea))
            if not runs:
                continue
            n = min(len(r) for r in runs)
            x = np.array([e for e, _ in runs[0][:n]])
            y = np.array([[b for _, b in r[:n]] for r in runs])
            ax.plot(x, y.mean(axis=0), color=f"C{i}", label=f"{label} ({len(runs)} seeds)")
            ax.fill_between(x, y.min(axis=0), y.max(axis=0), color=f"C{i}", alpha=0.2)
        ax.set_title(f"{morph}, {ctrl}", fontsize=9)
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
    args = ap.parse_args(argv)
    rows = read(args.table)
    print(f"optimisers {time.strftime('%Y-%m-%d')}: {args.table} ({len(rows)} runs)\n")
    cells = compare(rows)
    print_table(cells)
    if args.out:
        write_rows_csv(args.out, cells)
    if args.plot:
        if args.curves is None:
            raise SystemExit("--plot needs --curves SWEEP_DIR (the run folders' history.csv)")
        plot(curves(args.curves), args.plot)
    return 0 if rows else 1


if __name__ == "__main__":
    sys.exit(main())
