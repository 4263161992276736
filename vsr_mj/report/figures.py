"""The report's figures: fitness curves (the paper's Figure 2), behaviour maps (Figures 5 and 6) and the best bodies, as PNG and SVG."""

from __future__ import annotations

import dataclasses
import math
import textwrap
from pathlib import Path

import numpy as np

from vsr_mj.report.behaviour import Panel
from vsr_mj.report.runs import CONTROLLERS, MORPHS, SCENARIOS, kept_and_diverged, order
from vsr_mj.views import plots

COLOURS = {"sensing": "tab:red", "nonsensing": "tab:blue"}
DPI = 110


def _save(fig, out: Path, stem: str) -> list[Path]:
    return plots.save_figure(fig, [out / f"{stem}.png", out / f"{stem}.svg"], dpi=DPI)


@dataclasses.dataclass
class Curve:
    """One (morph, controller) fitness curve.

    Attributes:
        mean, sd: (n_gen,) per generation, of best_fitness_mm (mm) over the runs behind the curve.
        n: the runs behind the curve; diverged: the runs left out.
    """

    morph: str
    controller: str
    mean: np.ndarray
    sd: np.ndarray
    n: int
    diverged: int


def fitness_curves(runs: list, env: str) -> list[Curve]:
    """Per (morph, controller) with histories: per generation, the mean and sd (ddof 1, 0 for one value)
    of best_fitness_mm over the runs kept in fitness (`kept_and_diverged`), non-finite entries left out
    (mean nan where none is finite); n = runs behind the curve, diverged = runs left out."""
    sel = [r for r in runs if r.env == env]
    curves = []
    for morph in order({r.morph for r in sel if r.history}, MORPHS):
        for c in order({r.controller for r in sel if r.morph == morph and r.history}, CONTROLLERS):
            kept, div = kept_and_diverged([r for r in sel if r.morph == morph and r.controller == c])
            hs = [r.history for r in kept if r.history]
            n = min((len(h) for h in hs), default=0)
            best = np.array([[row["best_fitness_mm"] for row in h[:n]] for h in hs], dtype=np.float64).reshape(len(hs), n)
            fin = np.isfinite(best)
            cnt = fin.sum(axis=0)
            mean = np.where(cnt > 0, np.where(fin, best, 0.0).sum(axis=0) / np.maximum(cnt, 1), math.nan)
            ss = np.where(fin, best - mean, 0.0) ** 2
            sd = np.where(cnt > 1, np.sqrt(ss.sum(axis=0) / np.maximum(cnt - 1, 1)), 0.0)
            curves.append(Curve(morph, c, mean, sd, len(hs), len(div)))
    return curves


def figure2(runs: list, env: str, out: Path, suffix: str = "") -> list[Path]:
    """fig2_<env><suffix>.png/.svg in `out`: the fitness curves, one panel per morphology; the paths ([] without curves)."""
    plt = plots.pyplot()
    curves = fitness_curves(runs, env)
    morphs = order({cv.morph for cv in curves}, MORPHS)
    if not morphs:
        return []
    fig, axes = plt.subplots(1, len(morphs), figsize=(4 * len(morphs), 3.2), squeeze=False, sharey=False)
    for ax, morph in zip(axes[0], morphs):
        for cv in (cv for cv in curves if cv.morph == morph):
            c, m, sd = cv.controller, cv.mean, cv.sd
            gen = np.arange(len(m))
            ax.plot(gen, m, color=COLOURS.get(c), label=f"{c} (n={cv.n}, {cv.diverged} diverged left out)")
            ax.fill_between(gen, m - sd, m + sd, color=COLOURS.get(c), alpha=0.2)
        ax.set_title(morph)
        ax.set_xlabel("generation")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("best fitness (mm)")
    fig.suptitle(
        f"Best fitness during evolution ({env} environment; mean, shaded +- 1 sd across seeds)\n"
        f"diverged runs and non-finite generations left out",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, out, f"fig2_{env}{suffix}")


def behaviour_figure(panels: list[Panel], stem: str, title: str, out: Path) -> list[Path]:
    """<stem>.png/.svg in `out`: the panels, a row per scenario and a column per morphology; the paths ([] without panels)."""
    plt = plots.pyplot()
    if not panels:
        return []
    morphs = order({p.morph for p in panels}, MORPHS)
    scs = order({p.scenario for p in panels}, SCENARIOS)
    fig, axes = plt.subplots(len(scs), len(morphs), figsize=(3.6 * len(morphs), 3.2 * len(scs)), squeeze=False)
    used = set()
    for p in panels:
        i, j = scs.index(p.scenario), morphs.index(p.morph)
        ax, left = axes[i][j], 0
        used.add((i, j))
        for c, k in p.diverged.items():
            idx = [q for q, lab in enumerate(p.labels) if lab == c]
            left += k
            ax.scatter(
                p.xy[idx, 0], p.xy[idx, 1], s=18, color=COLOURS.get(c), label=f"{c} (n={len(idx)}, {k} diverged left out)", alpha=0.8
            )
        ax.set_title(f"{p.morph}, {p.scenario}" + (f" ({left} diverged left out)" if left else ""), fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.legend(fontsize=7)
    for i, row in enumerate(axes):
        for j, ax in enumerate(row):
            if (i, j) not in used:
                ax.axis("off")
    left = sum(sum(p.diverged.values()) for p in panels)
    fig.suptitle(
        textwrap.fill(title, int(14 * 3.6 * len(morphs))) + (f"\n{left} diverged trajectories left out" if left else ""), fontsize=10
    )
    fig.tight_layout()
    return _save(fig, out, stem)


def best_runs(runs: list) -> list:
    """Per (env, morph, controller) cell, the run of the highest fitness among those kept (`kept_and_diverged`), in table order."""
    out = []
    for env in sorted({r.env for r in runs}):
        sel = [r for r in runs if r.env == env and r.voxels]
        for morph in order({r.morph for r in sel}, MORPHS):
            for c in order({r.controller for r in sel if r.morph == morph}, CONTROLLERS):
                kept, _ = kept_and_diverged([r for r in sel if r.morph == morph and r.controller == c])
                if kept:
                    out.append(max(kept, key=lambda r: (r.fitness, -r.seed)))
    return out


def draw_body(ax, voxels, colour: str = "tab:blue") -> None:
    """A body's side view (x right, z up): a square per occupied (x, z) column, darker where more voxels stand behind it (y)."""
    v = np.asarray(voxels, dtype=int).reshape(-1, 3)
    xz, depth = np.unique(v[:, [0, 2]], axis=0, return_counts=True)
    ny = int(v[:, 1].max()) + 1 if len(v) else 1
    from matplotlib.patches import Rectangle

    for (x, z), k in zip(xz, depth):
        ax.add_patch(Rectangle((x, z), 1, 1, facecolor=colour, edgecolor="black", linewidth=0.8, alpha=0.35 + 0.65 * k / ny))
    ext = v.max(axis=0) + 1 if len(v) else np.ones(3, dtype=int)
    ax.set_xlim(-0.5, max(ext[0], ext[2]) + 0.5)
    ax.set_ylim(-0.5, max(ext[0], ext[2]) + 0.5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.axhline(0, color="0.4", linewidth=1.0)


def bodies_figure(runs: list, out: Path, suffix: str = "") -> list[Path]:
    """bodies<suffix>.png/.svg in `out`: the best body of every cell (`best_runs`), side view, with its
    distance and voxel count; the paths ([] when no run's body was evolved: a sweep of fixed bodies
    needs no picture of them)."""
    if not any(r.evolved for r in runs):
        return []
    best = best_runs(runs)
    if not best:
        return []
    plt = plots.pyplot()
    cols = min(len(best), 6)
    rows = -(-len(best) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.3 * cols, 2.6 * rows), squeeze=False)
    for ax, r in zip(axes.flat, best):
        draw_body(ax, r.voxels, COLOURS.get(r.controller, "tab:green"))
        kind = "evolved" if r.evolved else "fixed"
        ax.set_title(f"{r.morph} ({kind}), {r.controller}\n{r.fitness:.0f} mm, {r.n_voxels} voxels, seed {r.seed}", fontsize=7)
    for ax in list(axes.flat)[len(best) :]:
        ax.axis("off")
    envs = ", ".join(sorted({r.env for r in best}))
    fig.suptitle(f"The best body of each cell ({envs}; side view, x to the right; darker: more voxels along y)", fontsize=9)
    fig.tight_layout()
    return _save(fig, out, f"bodies{suffix}")
