"""`python -m vsr_mj.report SWEEP_DIR [--out DIR]`: the paper's tables and figures from run records.

Reads every run folder under SWEEP_DIR (any mix of morphologies, controllers, environments and
seeds) and writes, into --out (default SWEEP_DIR/report):

* table2.md / table2.csv: even environment, per morphology, mean and sd of the best fitness for
  each controller and the two-sided Mann-Whitney U p-value;
* table3.md / table3.csv: uneven environment, per morphology and controller, fitness and the
  distance in each validation scenario (mean, sd), rho = mean distance / mean fitness, and the
  U-test p-value per row;
* fig2_<env>.png/.svg: mean best fitness vs generation, one panel per morphology, both
  controllers, shaded +- 1 sd across seeds;
* fig5.png/.svg (even) and fig6.png/.svg (uneven, one panel per morphology and validation
  scenario): behaviour maps, the DFT magnitudes of the best's CoM x and z trajectories embedded in
  2-D by metric MDS, coloured by controller; behaviour.csv quantifies them: the mean pairwise
  descriptor distance within each controller's cloud and the distance between the clouds' centres;
* report.md: all of it together, with the number of runs behind every cell, and the runs that
  were incomplete or failed (listed, never fatal).
"""

from __future__ import annotations

import vsr_mj  # noqa: F401

import argparse
import dataclasses
import io
import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from vsr_mj import records

CONTROLLERS = ("nonsensing", "sensing")  # column order, as in the paper; others follow
MORPHS = ("worm", "biped", "tripod")


@dataclasses.dataclass
class Run:
    path: Path
    morph: str
    controller: str
    env: str
    seed: int
    fitness: float
    validation: dict  # scenario -> distance (mm)
    history: list | None
    trajectories: dict


@dataclasses.dataclass
class Sweep:
    runs: list
    problems: list  # (path, why)


def load(folder: Path) -> Sweep:
    """Every run folder under `folder` (one with config.yaml, a checkpoint or a result)."""
    from omegaconf import OmegaConf

    folder = Path(folder)
    candidates = sorted({p.parent for pat in (records.CONFIG, records.CHECKPOINT, records.RESULT) for p in folder.rglob(pat)})
    runs, problems = [], []
    for d in candidates:
        if d.name == "report" or ".hydra" in d.parts:
            continue
        if not (d / records.RESULT).exists():
            ck = d / records.CHECKPOINT
            why = "incomplete: no result.json"
            if ck.exists():
                try:
                    why += f" (checkpoint after generation {records.read_json(ck)['generation']})"
                except (records.RecordError, KeyError, TypeError):
                    why += " (checkpoint unreadable)"
            problems.append((d, why))
            continue
        try:
            result = records.read_json(d / records.RESULT)
            cfg = OmegaConf.load(d / records.CONFIG)
            fitness = result["fitness_mm"]
            run = Run(
                path=d,
                morph=str(cfg.morph.name),
                controller=str(cfg.controller.name),
                env=str(cfg.env.name),
                seed=int(cfg.seed),
                fitness=-math.inf if fitness is None else float(fitness),
                validation={k: (math.nan if v["distance_mm"] is None else float(v["distance_mm"])) for k, v in result.get("validation", {}).items()},
                history=records.read_history(d / records.HISTORY) if (d / records.HISTORY).exists() else None,
                trajectories=records.read_npz(d / records.TRAJECTORIES) if (d / records.TRAJECTORIES).exists() else {},
            )
        except (records.RecordError, KeyError, TypeError, ValueError, OSError) as e:
            problems.append((d, f"failed to read: {e}"))
            continue
        runs.append(run)
    return Sweep(runs, problems)


# ---------------------------------------------------------------------------- statistics
def summary(values) -> tuple[float, float, int]:
    """(mean, sd with ddof 1 (nan if n < 2), n) of the finite values."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=np.float64)
    if len(v) == 0:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else math.nan, len(v)


def u_test(a, b) -> float:
    """Two-sided Mann-Whitney U p-value; nan when either group has fewer than 2 values."""
    a = [x for x in a if np.isfinite(x)]
    b = [x for x in b if np.isfinite(x)]
    if len(a) < 2 or len(b) < 2:
        return math.nan
    return float(stats.mannwhitneyu(a, b, alternative="two-sided").pvalue)


def fmt(x: float, digits: int = 1) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def fmt_p(p: float) -> str:
    return "n/a" if not np.isfinite(p) else f"{p:.2g}"


def _order(names, preferred):
    return [x for x in preferred if x in names] + sorted(set(names) - set(preferred))


# ---------------------------------------------------------------------------- tables
def table2(runs: list) -> list[dict]:
    """Rows of Table 2 (env even): morph, per controller mean/sd/n, p-value."""
    even = [r for r in runs if r.env == "even"]
    ctrls = _order({r.controller for r in even}, CONTROLLERS)
    rows = []
    for morph in _order({r.morph for r in even}, MORPHS):
        row = {"morph": morph}
        groups = []
        for c in ctrls:
            vals = [r.fitness for r in even if r.morph == morph and r.controller == c]
            groups.append(vals)
            row[f"{c}_mean"], row[f"{c}_sd"], row[f"{c}_n"] = summary(vals)
        row["p_value"] = u_test(*groups[:2]) if len(groups) >= 2 else math.nan
        rows.append(row)
    return rows


def table3(runs: list) -> list[dict]:
    """Rows of Table 3 (env uneven): per (measure, morph), per controller mean/sd/n/rho, p-value."""
    uneven = [r for r in runs if r.env == "uneven"]
    ctrls = _order({r.controller for r in uneven}, CONTROLLERS)
    scenarios = _order({s for r in uneven for s in r.validation}, ("flat", "step", "sin"))
    rows = []
    for measure in ["fitness", *scenarios]:
        for morph in _order({r.morph for r in uneven}, MORPHS):
            row = {"measure": measure, "morph": morph}
            groups = []
            for c in ctrls:
                sel = [r for r in uneven if r.morph == morph and r.controller == c]
                vals = [r.fitness if measure == "fitness" else r.validation.get(measure, math.nan) for r in sel]
                groups.append(vals)
                m, s, n = summary(vals)
                row[f"{c}_mean"], row[f"{c}_sd"], row[f"{c}_n"] = m, s, n
                if measure != "fitness":
                    fm = summary([r.fitness for r in sel])[0]
                    row[f"{c}_rho"] = m / fm if np.isfinite(m) and np.isfinite(fm) and fm != 0 else math.nan
            row["p_value"] = u_test(*groups[:2]) if len(groups) >= 2 else math.nan
            rows.append(row)
    return rows


def _ctrls_of(rows, key_suffix="_mean"):
    return [k[: -len(key_suffix)] for k in rows[0] if k.endswith(key_suffix)] if rows else []


def _table_markdown(rows: list, keys: list[str], fields: list[tuple[str, object]], empty: str) -> str:
    """A Markdown table: the `keys` columns, then per controller the `fields` (label, cell(row, c)), then p."""
    if not rows:
        return f"_{empty}_\n"
    ctrls = _ctrls_of(rows)
    head = "| " + " | ".join(keys) + " | " + " | ".join(f"{c} {label}" for c in ctrls for label, _ in fields) + " | p-value |"
    lines = [head, "|" + "---|" * (len(keys) + len(ctrls) * len(fields) + 1)]
    for r in rows:
        cells = [str(r[k]) for k in keys] + [cell(r, c) for c in ctrls for _, cell in fields] + [fmt_p(r["p_value"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


_MEAN = ("mean (mm)", lambda r, c: fmt(r[f"{c}_mean"]))
_SD = ("sd", lambda r, c: fmt(r[f"{c}_sd"]))
_N = ("n", lambda r, c: str(r[f"{c}_n"]))
_RHO = ("rho", lambda r, c: fmt(r.get(f"{c}_rho"), 2) if r["measure"] != "fitness" else "")


def table2_markdown(rows: list) -> str:
    return _table_markdown(rows, ["morph"], [_MEAN, _SD, _N], "No even-environment runs.")


def table3_markdown(rows: list) -> str:
    return _table_markdown(rows, ["measure", "morph"], [_MEAN, _SD, _RHO, _N], "No uneven-environment runs.")


def write_table_csv(path: Path, rows: list) -> None:
    cols = list(dict.fromkeys(k for r in rows for k in r)) if rows else ["morph"]  # every row's keys
    records.write_csv(path, cols, [{k: ("" if isinstance(v, float) and not np.isfinite(v) else v) for k, v in ((k, r.get(k, "")) for k in cols)} for r in rows])


# ---------------------------------------------------------------------------- behaviours
def descriptor(com: np.ndarray) -> np.ndarray:
    """|DFT| of the CoM's x and of its z over the n_sim steps, concatenated: (2 n_sim,).

    Args:
        com: (n_sim + 1, 3) (the initial position first, which is dropped) or (n_sim, 3).
    """
    com = np.asarray(com, dtype=np.float64)
    x, z = com[1:, 0], com[1:, 2]
    return np.concatenate([np.abs(np.fft.fft(x)), np.abs(np.fft.fft(z))])


def embed(descriptors: np.ndarray, seed: int = 0) -> np.ndarray:
    """Metric MDS of (N, D) descriptors to (N, 2), deterministic for a seed."""
    from sklearn.manifold import MDS

    d = np.asarray(descriptors, dtype=np.float64)
    if len(d) == 1:
        return np.zeros((1, 2))
    import inspect

    params = inspect.signature(MDS).parameters
    kw = dict(n_components=2, random_state=seed, n_init=4, max_iter=300)
    if "metric_mds" in params:  # scikit-learn >= 1.8 names metric MDS so
        kw.update(metric_mds=True, init="random")
    else:
        kw.update(metric=True)
    return MDS(**kw).fit_transform(d)


def spread(descriptors: np.ndarray, labels: list) -> dict:
    """Mean pairwise distance within each label's cloud, and the distance between cloud centres."""
    d = np.asarray(descriptors, dtype=np.float64)
    labels = np.asarray(labels)
    out = {}
    centres = {}
    for lab in _order(set(labels.tolist()), CONTROLLERS):
        pts = d[labels == lab]
        if len(pts) > 1:
            diff = pts[:, None, :] - pts[None, :, :]
            dist = np.sqrt((diff**2).sum(-1))
            out[f"{lab}_within"] = float(dist[np.triu_indices(len(pts), 1)].mean())
        else:
            out[f"{lab}_within"] = math.nan
        out[f"{lab}_n"] = int(len(pts))
        centres[lab] = pts.mean(axis=0)
    labs = list(centres)
    out["between_centres"] = float(np.linalg.norm(centres[labs[0]] - centres[labs[1]])) if len(labs) >= 2 else math.nan
    return out


def behaviour_panels(runs: list, env: str, scenario_of) -> list[dict]:
    """Per panel: runs with a trajectory for the panel's scenario, descriptors, MDS and spread."""
    sel = [r for r in runs if r.env == env]
    panels = []
    scenarios = scenario_of(sel)
    for morph in _order({r.morph for r in sel}, MORPHS):
        for sc in scenarios:
            group = [r for r in sel if r.morph == morph and f"com_{sc}" in r.trajectories]
            if not group:
                continue
            lengths = {len(r.trajectories[f"com_{sc}"]) for r in group}
            n = max(lengths, key=lambda L: sum(len(r.trajectories[f"com_{sc}"]) == L for r in group))
            group = [r for r in group if len(r.trajectories[f"com_{sc}"]) == n]
            desc = np.stack([descriptor(r.trajectories[f"com_{sc}"]) for r in group])
            labels = [r.controller for r in group]
            panels.append({"morph": morph, "scenario": sc, "labels": labels, "xy": embed(desc), "spread": spread(desc, labels)})
    return panels


# ---------------------------------------------------------------------------- figures
COLOURS = {"sensing": "tab:red", "nonsensing": "tab:blue"}


def _save(fig, out: Path, stem: str) -> list[Path]:
    import matplotlib.pyplot as plt

    paths = []
    for ext in ("png", "svg"):
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, dpi=110)
        paths.append(records.write_bytes(out / f"{stem}.{ext}", buf.getvalue()))
    plt.close(fig)
    return paths


def figure2(runs: list, env: str, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sel = [r for r in runs if r.env == env and r.history]
    morphs = _order({r.morph for r in sel}, MORPHS)
    if not morphs:
        return []
    fig, axes = plt.subplots(1, len(morphs), figsize=(4 * len(morphs), 3.2), squeeze=False, sharey=False)
    for ax, morph in zip(axes[0], morphs):
        for c in _order({r.controller for r in sel if r.morph == morph}, CONTROLLERS):
            hs = [r.history for r in sel if r.morph == morph and r.controller == c]
            n = min(len(h) for h in hs)
            best = np.array([[row["best_fitness_mm"] for row in h[:n]] for h in hs])
            gen = np.arange(n)
            m = best.mean(axis=0)
            sd = best.std(axis=0, ddof=1) if len(hs) > 1 else np.zeros(n)
            ax.plot(gen, m, color=COLOURS.get(c), label=f"{c} (n={len(hs)})")
            ax.fill_between(gen, m - sd, m + sd, color=COLOURS.get(c), alpha=0.2)
        ax.set_title(morph)
        ax.set_xlabel("generation")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel("best fitness (mm)")
    fig.suptitle(f"Best fitness during evolution ({env} environment; mean, shaded +- 1 sd across seeds)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out, f"fig2_{env}")


def behaviour_figure(panels: list, stem: str, title: str, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not panels:
        return []
    morphs = _order({p["morph"] for p in panels}, MORPHS)
    scs = _order({p["scenario"] for p in panels}, ("flat", "step", "sin"))
    fig, axes = plt.subplots(len(scs), len(morphs), figsize=(3.6 * len(morphs), 3.2 * len(scs)), squeeze=False)
    for p in panels:
        ax = axes[scs.index(p["scenario"])][morphs.index(p["morph"])]
        for c in _order(set(p["labels"]), CONTROLLERS):
            idx = [i for i, lab in enumerate(p["labels"]) if lab == c]
            ax.scatter(p["xy"][idx, 0], p["xy"][idx, 1], s=18, color=COLOURS.get(c), label=f"{c} (n={len(idx)})", alpha=0.8)
        ax.set_title(f"{p['morph']}, {p['scenario']}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.legend(fontsize=7)
    for row in axes:
        for ax in row:
            if not ax.has_data():
                ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, out, stem)


# ---------------------------------------------------------------------------- the report
def write_report(sweep_dir: Path, out: Path | None = None) -> dict[str, Path]:
    sweep_dir = Path(sweep_dir)
    out = Path(out) if out else sweep_dir / "report"
    sw = load(sweep_dir)
    if not sw.runs and not sw.problems:
        raise records.RecordError(f"{sweep_dir}: no run folders under it")
    files = {}
    t2, t3 = table2(sw.runs), table3(sw.runs)
    for name, rows, md in (("table2", t2, table2_markdown), ("table3", t3, table3_markdown)):
        files[f"{name}.md"] = records.write_text(out / f"{name}.md", md(rows))
        write_table_csv(out / f"{name}.csv", rows)
        files[f"{name}.csv"] = out / f"{name}.csv"
    for env in ("even", "uneven"):
        for p in figure2(sw.runs, env, out):
            files[p.name] = p
    even_panels = behaviour_panels(sw.runs, "even", lambda rs: ["flat"])
    uneven_panels = behaviour_panels(sw.runs, "uneven", lambda rs: _order({s for r in rs for s in r.validation}, ("flat", "step", "sin")))
    for p in behaviour_figure(even_panels, "fig5", "Behaviours of the best controllers, even environment (MDS of CoM DFT descriptors)", out):
        files[p.name] = p
    for p in behaviour_figure(uneven_panels, "fig6", "Behaviours of the best controllers evolved on uneven ground, per validation scenario", out):
        files[p.name] = p
    brows = []
    for env, panels in (("even", even_panels), ("uneven", uneven_panels)):
        for p in panels:
            brows.append({"env": env, "morph": p["morph"], "scenario": p["scenario"], **p["spread"]})
    cols = sorted({k for r in brows for k in r}, key=lambda k: (k not in ("env", "morph", "scenario"), k))
    records.write_csv(out / "behaviour.csv", cols or ["env"], [{k: r.get(k, "") for k in cols} for r in brows])
    files["behaviour.csv"] = out / "behaviour.csv"
    files["report.md"] = records.write_text(out / "report.md", _markdown(sweep_dir, sw, t2, t3, brows, files))
    return files


def _markdown(sweep_dir, sw, t2, t3, brows, files) -> str:
    from collections import Counter

    counts = Counter((r.env, r.morph, r.controller) for r in sw.runs)
    lines = [f"# Report: {sweep_dir}", "", f"{len(sw.runs)} complete runs; {len(sw.problems)} incomplete or failed.", ""]
    lines += ["| env | morph | controller | runs |", "|---|---|---|---|"]
    lines += [f"| {e} | {m} | {c} | {n} |" for (e, m, c), n in sorted(counts.items())]
    lines += ["", "## Table 2: even environment (fitness, mm; n = runs behind each cell)", "", table2_markdown(t2)]
    lines += ["## Table 3: uneven environment (mm; rho = mean distance / mean fitness; n = runs)", "", table3_markdown(t3)]
    for stem, caption in (("fig2_even", "Figure 2 (even)"), ("fig2_uneven", "Figure 2 (uneven)"), ("fig5", "Figure 5"), ("fig6", "Figure 6")):
        if f"{stem}.png" in files:
            lines += [f"## {caption}", "", f"![{caption}]({stem}.png)", ""]
    if brows:
        lines += ["## Behaviour spread (descriptor space: mean pairwise distance within each cloud, distance between cloud centres)", ""]
        keys = [k for k in brows[0] if k not in ("env", "morph", "scenario")]
        keys = sorted({k for r in brows for k in r if k not in ("env", "morph", "scenario")})
        lines += ["| env | morph | scenario | " + " | ".join(keys) + " |", "|---|---|---|" + "---|" * len(keys)]
        for r in brows:
            lines.append(f"| {r['env']} | {r['morph']} | {r['scenario']} | " + " | ".join(fmt(r.get(k, math.nan), 1) if not k.endswith("_n") else str(r.get(k, "")) for k in keys) + " |")
        lines.append("")
    if sw.problems:
        lines += ["## Incomplete or failed runs", ""] + [f"- `{p}`: {why}" for p, why in sw.problems] + [""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vsr_mj.report", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", type=Path, help="a folder of run folders (a Hydra multirun folder)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default SWEEP/report)")
    a = ap.parse_args(argv)
    try:
        if not a.sweep.is_dir():
            raise records.RecordError(f"{a.sweep}: no such folder")
        files = write_report(a.sweep, a.out)
    except records.RecordError as e:
        print(f"vsr_mj.report: error: {e}", file=sys.stderr)
        return 2
    sw = load(a.sweep)
    for p in sw.problems:
        print(f"skipped {p[0]}: {p[1]}", file=sys.stderr)
    print(files["report.md"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
