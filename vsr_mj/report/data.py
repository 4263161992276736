"""The paper's tables and figures from a study's data alone (`docs/data`), into `docs/reproduction.md`.

    python -m vsr_mj.report.data [--study paper] [--data docs/data] [--docs docs] [--readme README.md]
                                 [--physics FINGERPRINT] [--check]

Reads the study's rows (`NAME.csv`: one per finished run, with its best's θ), its curves
(`NAME_curves.csv`) and what the paper and its engine report (`paper_reference.csv`, with the
source of each value), and writes, between the markers of a generated block:

- in `docs/reproduction.md`: Table 2 (even surface) and Table 3 (uneven surface: fitness, the flat,
  step and sin distances and ρ), each cell beside the paper's value and, where the engine ran the
  same protocol, the engine's; RQ1 (is sensing better?) per body and surface with the U-test; RQ2
  (does the larger search space hurt?) from the curves (Figure 2) and the generations each run took
  to reach 90 % of its final best; RQ3 (does sensing exploit sensing?) from ρ; Figures 5 and 6,
  the behaviour maps, re-simulated from each best's θ, with how separable the two controllers'
  behaviours are (leave-one-out 1-nearest-neighbour accuracy on the descriptors);
- in the README: the short summary, from the same numbers.

Re-simulating each best also checks it: every best's fitness and validation distances must come
back bit for bit, or the command says which did not and exits 1 (a row made by other code).
Rows of two physics fingerprints are not pooled: the command refuses, naming them, unless told
which one (`--physics`). `--check` writes nothing and exits 1 if the committed text differs from
what the data gives (the test suite runs it).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import cast

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.report import robustness
from vsr_mj.report.behaviour import behaviour_panels
from vsr_mj.report.figures import behaviour_figure, figure2
from vsr_mj.report.measures import (
    ROOT,
    SMALL,
    one_physics,
    read_reference,
    resimulate,
    runs_of,
    separability,
    splice,
)
from vsr_mj.report.questions import (
    _ms,
    _ref,
    rq1,
    rq2,
    rq3,
    table2_text,
    table3_text,
)
from vsr_mj.report.runs import CONTROLLERS, MORPHS, SCENARIOS, Run, order
from vsr_mj.report.tables import fmt_p, summary, table2
from vsr_mj.system import records


def generate(data: Path, study: str, physics: str | None, images: Path, overrides=()) -> tuple[str, str, list[str], list[Path]]:
    """(the reproduction block, the README block, the bests that did not come back, the figures written)."""
    from vsr_mj.runs.studies import COLUMNS, HISTORY_COLUMNS, read_rows

    rows_path = data / f"{study}.csv"
    if not rows_path.exists():
        raise ConfigError(f"{rows_path}: no such data file (python -m vsr_mj.study {study} makes it)")
    rows, fp = one_physics(read_rows(rows_path, COLUMNS), physics, rows_path)
    curves = [c for c in read_rows(data / f"{study}_curves.csv", HISTORY_COLUMNS) if c["physics"] == fp]
    ref = read_reference(data)
    runs = runs_of(rows, curves)
    robustness.attach(runs, data / f"{study}_robustness.csv")  # the cards (`python -m vsr_mj.views.robustness`), where made
    wrong = resimulate(runs, overrides)
    figures: list[Path] = []
    images.mkdir(parents=True, exist_ok=True)
    for env in ("even", "uneven"):
        figures += [p for p in figure2(runs, env, images, f"_{study}") if p.suffix == ".png"]
    even = behaviour_panels(runs, "even", lambda rs: ["fitness"])
    uneven = behaviour_panels(runs, "uneven", lambda rs: order({s for r in rs for s in r.validation}, SCENARIOS))
    figures += [
        p
        for p in behaviour_figure(
            even, f"fig5_{study}", "Behaviours of the best controllers, even surface (MDS of CoM DFT descriptors)", images
        )
        if p.suffix == ".png"
    ]
    figures += [
        p
        for p in behaviour_figure(
            uneven, f"fig6_{study}", "Behaviours of the best controllers evolved on the uneven surface, per validation scenario", images
        )
        if p.suffix == ".png"
    ]
    for p in images.glob(f"*_{study}.svg"):
        p.unlink()  # PNGs only in the docs
    n_cells = {(r.env, r.morph, r.controller) for r in runs}
    core_h = sum(float(r["wall_s"]) for r in rows) / 3600
    costs: dict[tuple[str, str, str], list[float]] = {}
    for r in rows:
        costs.setdefault((r["env"], r["morph"], r["controller"]), []).append(float(r["wall_s"]))
    rq1_text, rq1_rows = rq1(runs, ref)
    rq2_text, _ = rq2(runs)
    rq3_text, rq3_d = rq3(runs)
    sep = {m: separability(runs, e, m) for e, m in [("even", "fitness"), ("uneven", "flat"), ("uneven", "step"), ("uneven", "sin")]}
    cost_lines = ["| surface | body | controller | runs | wall time per run (min, one core) |", "|---|---|---|---|---|"]
    for env in ("even", "uneven"):
        for morph in MORPHS:
            for c in CONTROLLERS:
                if (env, morph, c) in costs:
                    v = np.array(costs[env, morph, c]) / 60
                    cost_lines.append(f"| {env} | {morph} | {c} | {len(v)} | {v.mean():.1f} ({v.min():.1f}–{v.max():.1f}) |")
    small_text, small_h = repro_small(runs, rows)
    rel = lambda p: f"images/{p.name}"  # noqa: E731
    fig_names = {p.stem: p for p in figures}
    doc = [
        f"**{len(rows)} of 120 runs** of `python -m vsr_mj.study {study}` ({len(n_cells)} of 12 cells, physics fingerprint `{fp}`), "
        f"{core_h:.1f} core-hours in all. Every best was re-simulated from its θ"
        + (": all came back bit for bit." if not wrong else f": {len(wrong)} did not come back bit for bit ({'; '.join(wrong[:3])}).")
        + " The paper's values are from its 30 runs per cell; the engine's, from the paper's engine running the same protocol on the even surface (10 runs per cell); sources in `docs/data/paper_reference.csv`.",
        "",
        "**Table 2**, even surface (fitness: the best's distance along x in 1.4 s, mm, mean ± sd over the seeds"
        + (
            "; robust (dt/2): the bests robust by their robustness card over those carded, and their median distance ratio "
            "at half the timestep, [docs/robustness.md](robustness.md)"
            if any(r.card for r in runs)
            else ""
        )
        + "):",
        "",
        table2_text(runs, ref),
        "**Table 3**, uneven surface (evolved under eq. 4's varying gravity, validated in flat, step and sin; ρ = mean distance in the scenario / mean fitness):",
        "",
        table3_text(runs, ref),
        "**RQ1** (is sensing better?), per body and surface, two-sided Mann–Whitney U-test at α = 0.05:",
        "",
        rq1_text,
        "**RQ2** (does the larger search space hurt?): the generation at which each run first reached 90 % of its final best, and how much of its final best the sensing controller had at generation 100 (Figure 2: the mean best over the seeds per generation, shaded ± 1 sd):",
        "",
        rq2_text,
        *[
            f"![Figure 2, {env}]({rel(fig_names[f'fig2_{env}_{study}'])})"
            for env in ("even", "uneven")
            if f"fig2_{env}_{study}" in fig_names
        ],
        "",
        f"**RQ3** (does sensing exploit sensing?): {rq3_text}",
        "",
        "**Figures 5 and 6**: the bests' behaviours (|DFT| of the CoM's x and z trajectories, re-simulated from θ; metric MDS to 2-D). "
        "How separable the two controllers are, leave-one-out 1-nearest-neighbour accuracy on the descriptors, each body apart: "
        + "; ".join(
            f"{('even' if m == 'fitness' else 'uneven, ' + m)} {acc:.0%} of {n}"
            if np.isfinite(acc)
            else f"{('even' if m == 'fitness' else 'uneven, ' + m)}: too few runs"
            for m, (acc, n) in sep.items()
        )
        + " (50 % is chance).",
        "",
        *[f"![Figure {k}]({rel(fig_names[f'fig{k}_{study}'])})" for k in (5, 6) if f"fig{k}_{study}" in fig_names],
        "",
        "**Cost per run** (wall time of each run, one core per run, two at a time on the 2-core development machine):",
        "",
        "\n".join(cost_lines),
        "",
        f"**`experiment=repro_small`** (seeds 0–4, the first {SMALL['n_gen']} generations: a repro_small run is the first "
        f"{SMALL['n_gen']} generations of the study's run with the same seed), read from the curves: best fitness at generation "
        f"{SMALL['n_gen']}, mm, mean ± sd, and its cost estimated from the study's measured wall times × {SMALL['n_gen']}/200:",
        "",
        small_text,
    ]
    verdicts = "; ".join(f"{d['morph']} {d['env']}: {d['verdict']} (p {fmt_p(d['p'])})" for d in rq1_rows)
    t2 = {(row.morph, c): row.cells[c] for row in table2(runs) for c in row.cells}
    ratio_txt = ", ".join(
        f"{m} {c} {t2[m, c].mean / float(e['mean_mm']):.2f}×"
        for m in MORPHS
        for c in CONTROLLERS
        if (m, c) in t2 and (e := _ref(ref, "the paper's engine under", "even", "fitness", m, c)) and np.isfinite(t2[m, c].mean)
    )
    worm_s = t2.get(("worm", "sensing"))
    worm_note = (
        " No run reproduces the paper's 3 m sensing worm." if worm_s is not None and np.isfinite(worm_s.mean) and worm_s.mean < 1000 else ""
    )

    def carded(controller: str) -> str:
        cs = [r.card for r in runs if r.card and r.controller == controller]
        return f"{sum(c['verdict'] == 'robust' for c in cs)} of {len(cs)}"

    headline = [r.fitness for r in runs if (r.env, r.morph, r.controller) == ("uneven", "biped", "sensing") and np.isfinite(r.fitness)]
    readme = [
        f"The paper's protocol at its timestep, {len(rows)} of 120 runs{' so far' if len(rows) < 120 else ''} ({len(n_cells)} of 12 cells; `python -m vsr_mj.study paper`, "
        f"physics `{fp}`): on the even surface vsr_mj's evolved bests travel {ratio_txt or '—'} as far as the paper's engine's under the same protocol. "
        f"Is sensing better (RQ1, U-test)? {verdicts or '—'}.{worm_note} "
        + (
            f"Is the gait real? Of the bests with a robustness card, {carded('nonsensing')} non-sensing and {carded('sensing')} sensing "
            "ones keep at least half their distance under every perturbation ([docs/robustness.md](docs/robustness.md)). "
            if any(r.card for r in runs)
            else ""
        )
        + f"The headline command (`morph=biped env=uneven controller=sensing`) ended at {_ms(*summary(headline)[:2])} mm over {len(headline)} seeds in the study; "
        "ρ is the distance in a validation scenario over the fitness (above 1: it does better there than where it evolved), and age is how many "
        "generations the best's lineage has lived (Algorithm 1). "
        + (
            f"One 2-core machine runs `experiment=repro_small` (60 runs) in about {small_h:.1f} h (estimated from the study's times). "
            if np.isfinite(small_h)
            else ""
        )
        + "Tables, RQ1–RQ3 and figures: [docs/reproduction.md](docs/reproduction.md#the-papers-protocol-at-its-timestep).",
    ]
    return "\n".join(doc).rstrip() + "\n", "\n".join(readme) + "\n", wrong, figures


def repro_small(runs: list[Run], rows: list[dict]) -> tuple[str, float]:
    """repro_small's table from the study's curves (seeds 0-4, generation 120) and its hours on 2 cores (nan without rows)."""
    wall = {(r["env"], r["morph"], r["controller"], int(r["seed"])): float(r["wall_s"]) for r in rows}
    lines = ["| surface | body | non-sensing (mm) | sensing (mm) | runs (NS / S) |", "|---|---|---|---|---|"]
    cost, cells = [], 0
    for env in ("even", "uneven"):
        for morph in MORPHS:
            vals = {}
            for c in CONTROLLERS:
                mine = [r for r in runs if (r.env, r.morph, r.controller) == (env, morph, c) and r.seed < SMALL["seeds"] and r.history]
                mine = [r for r in mine if len(cast(list, r.history)) > SMALL["n_gen"]]  # r.history set: kept above
                vals[c] = [cast(list, r.history)[SMALL["n_gen"]]["best_fitness_mm"] for r in mine]
                cost += [wall[env, morph, c, r.seed] * SMALL["n_gen"] / 200 for r in mine]
            if any(vals.values()):
                cells += 1
                lines.append(
                    f"| {env} | {morph} | {_ms(*summary(vals['nonsensing'])[:2])} | {_ms(*summary(vals['sensing'])[:2])} | {len(vals['nonsensing'])} / {len(vals['sensing'])} |"
                )
    hours = float(np.mean(cost)) * 60 / 2 / 3600 if cost else math.nan
    tail = f"\nIts 60 runs: about {hours:.1f} h on 2 cores ({len(cost)} of them measured so far).\n" if cost else "\n"
    return "\n".join(lines) + "\n" + tail, hours


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vsr_mj.report.data", description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", default="paper")
    ap.add_argument("--data", type=Path, default=ROOT / "docs" / "data")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs", help="reproduction.md and images/ are here")
    ap.add_argument("--readme", type=Path, default=ROOT / "README.md")
    ap.add_argument("--physics", default=None, help="the fingerprint whose rows to use, where the data holds several")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if the committed text differs from what the data gives")
    args = ap.parse_args(argv)
    import tempfile

    try:
        repro_path, readme_path = args.docs / "reproduction.md", args.readme
        texts = {p: records.read_bytes(p).decode("utf-8") for p in (repro_path, readme_path)}
        for p, text in texts.items():  # both docs must hold the block before anything is simulated
            splice(text, args.study, "", p)
        with tempfile.TemporaryDirectory() as tmp:
            images = Path(tmp) if args.check else args.docs / "images"
            doc, readme, wrong, figures = generate(args.data, args.study, args.physics, images)
        new_repro = splice(texts[repro_path], args.study, doc, repro_path)
        new_readme = splice(texts[readme_path], args.study, readme, readme_path)
        if args.check:
            stale = [str(p) for p, new in ((repro_path, new_repro), (readme_path, new_readme)) if texts[p] != new]
            if stale:
                print(
                    f"vsr_mj.report.data: {', '.join(stale)} differ from what {args.data} gives: run python -m vsr_mj.report.data",
                    file=sys.stderr,
                )
                return 1
            print(f"vsr_mj.report.data: {repro_path} and {readme_path} are what {args.data} gives")
        else:
            records.write_text(repro_path, new_repro)
            records.write_text(readme_path, new_readme)
            print(f"vsr_mj.report.data: wrote {repro_path}, {readme_path} and {', '.join(str(p) for p in figures)}")
        for w in wrong:
            print(f"vsr_mj.report.data: not bit for bit: {w}", file=sys.stderr)
        return 1 if wrong else 0
    except (ConfigError, records.RecordError) as e:
        print(f"vsr_mj.report.data: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
