"""Evolved bodies against the fixed worm, biped and tripod at the same number of evaluations.

    python -m vsr_mj.main experiment=codesign                      # 20 runs into multirun/codesign
    python -m vsr_mj.report multirun/codesign                      # its runs.csv (with each best's body)
    python -m benchmarks.bodies docs/data/codesign.csv docs/data/optimisers.csv docs/data/distributed.csv
    python -m benchmarks.bodies ... --strips docs/images/codesign_strips.png --runs multirun/codesign

Reads runs tables (the report's runs.csv; several are joined, a run listed twice counted once)
and prints, for the runs of one setup (even surface, AFPO, the `--sim` preset, n_pop x n_gen), per
body (the fixed ones, then the encodings) and controller (`--controllers`): the runs, the
evaluations per run, the best distance (mean ± sd, mm), the best bodies' voxel count (mean, min
to max) and the two-sided Mann-Whitney U p-value against the best fixed body for that controller.
`--strips PNG --runs DIR` draws, for every cell of the evolved bodies under DIR, its best run
walking: `--frames` frames of its replay side by side, one row per cell.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

from vsr_mj.body import morphology
from vsr_mj.report.tables import fmt_p, summary, u_test

FIXED = ("worm", "biped", "tripod")
CONTROLLERS = ("nonsensing", "distributed")


def read(tables: list[Path]) -> list[dict]:
    """The rows of runs tables, each run once (by its run path and seed; the first table wins)."""
    rows, seen = [], set()
    for t in tables:
        with open(t, newline="") as f:
            for r in csv.DictReader(f):
                key = (r["run"], r["morph"], r["controller"], r["seed"], r.get("sim"), r.get("ea", "afpo"), r.get("n_gen"))
                if key not in seen:
                    seen.add(key)
                    rows.append(r)
    return rows


def voxels(r: dict) -> int:
    """A run's best body's voxel count: its `voxels` column, or the fixed body's."""
    return int(r["voxels"]) if r.get("voxels") else morphology.builtin(r["morph"]).n


def table(rows: list[dict], sim: str, n_pop: str, n_gen: str, controllers=CONTROLLERS) -> list[dict]:
    """One dict per (body, controller) cell of the setup, fixed bodies first (see the module docstring)."""
    sel = [
        r
        for r in rows
        if r["env"] == "even" and r.get("ea", "afpo") == "afpo" and r["sim"] == sim and r["n_pop"] == n_pop and r["n_gen"] == n_gen
        if r["status"] == "complete" and r["controller"] in controllers
    ]
    bodies = [m for m in FIXED if any(r["morph"] == m for r in sel)] + sorted({r["morph"] for r in sel} - set(FIXED))
    out = []
    for c in controllers:
        dist = {m: [float(r["fitness_mm"]) for r in sel if r["morph"] == m and r["controller"] == c] for m in bodies}
        fixed = [m for m in FIXED if dist.get(m)]
        best_fixed = max(fixed, key=lambda m: np.mean(dist[m]), default=None)
        for m in bodies:
            runs = [r for r in sel if r["morph"] == m and r["controller"] == c]
            if not runs:
                continue
            mean, sd, n = summary(dist[m])
            nv = [voxels(r) for r in runs]
            p = u_test(dist[m], dist[best_fixed]) if best_fixed and m not in FIXED else float("nan")
            out.append(
                dict(
                    body=m,
                    kind="fixed" if m in FIXED else "evolved",
                    controller=c,
                    runs=n,
                    evaluations=sorted({int(r["evaluations"]) for r in runs}),
                    mean_mm=mean,
                    sd_mm=sd,
                    voxels_mean=float(np.mean(nv)),
                    voxels_min=min(nv),
                    voxels_max=max(nv),
                    against=best_fixed if m not in FIXED else "",
                    p=p,
                )
            )
    return out


def markdown(cells: list[dict]) -> str:
    lines = [
        "| body | controller | runs | evaluations | distance (mm) | voxels: mean (min–max) | U p vs best fixed body |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        vox = f"{c['voxels_mean']:.1f} ({c['voxels_min']}–{c['voxels_max']})" if c["kind"] == "evolved" else f"{c['voxels_min']}"
        vs = f"{fmt_p(c['p'])} ({c['against']})" if c["against"] else ""
        ev = "/".join(str(e) for e in c["evaluations"])
        lines.append(
            f"| {c['body']} ({c['kind']}) | {c['controller']} | {c['runs']} | {ev} | {c['mean_mm']:.1f} ± {c['sd_mm']:.1f} | {vox} | {vs} |"
        )
    return "\n".join(lines)


def strips(runs_dir: Path, out: Path, frames: int = 6, width: int = 200, height: int = 150) -> Path:
    """The best run of every (morph, controller) cell of the evolved bodies under `runs_dir`, walking (module docstring)."""
    import io

    from PIL import Image, ImageDraw

    from vsr_mj.render import strip_frames
    from vsr_mj.report.figures import best_runs
    from vsr_mj.report.runs import load
    from vsr_mj.system import records
    from vsr_mj.views.replay import replay

    best = [r for r in best_runs(load(runs_dir).runs) if r.evolved]
    if not best:
        raise SystemExit(f"{runs_dir}: no finished run of an evolved body")
    rows = []
    for r in best:
        rep = replay(r.path)
        strip = strip_frames(rep, frames, width, height)
        label = Image.new("RGB", (strip.shape[1], 18), "white")
        ImageDraw.Draw(label).text(
            (4, 3), f"{r.morph} body, {r.controller} controller, seed {r.seed}: {rep.fitness_mm:.0f} mm, {r.n_voxels} voxels", fill="black"
        )
        rows += [np.asarray(label), strip]
    buf = io.BytesIO()
    Image.fromarray(np.concatenate(rows, axis=0)).save(buf, format="PNG")
    return records.write_bytes(out, buf.getvalue())


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("tables", nargs="+", type=Path, help="runs tables (the report's runs.csv)")
    ap.add_argument("--sim", default="fast")
    ap.add_argument("--n-pop", default="30")
    ap.add_argument("--n-gen", default="100")
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    ap.add_argument("--strips", type=Path, default=None, help="write the best evolved bodies walking to this PNG")
    ap.add_argument("--runs", type=Path, default=None, help="the sweep folder whose runs --strips replays")
    args = ap.parse_args(argv)
    cells = table(read(args.tables), args.sim, args.n_pop, args.n_gen, tuple(args.controllers))
    print(f"bodies {time.strftime('%Y-%m-%d')}: even surface, AFPO, sim={args.sim}, n_pop {args.n_pop} x n_gen {args.n_gen}\n")
    print(markdown(cells))
    if args.strips is not None:
        if args.runs is None:
            ap.error("--strips needs --runs DIR, the sweep folder of the evolved bodies' runs")
        print(f"\nstrips: {strips(args.runs, args.strips)}")
    return cells


if __name__ == "__main__":
    main()
    sys.exit(0)
