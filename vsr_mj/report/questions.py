"""The reproduction's text, one block per question: Tables 2 and 3 beside the paper's and the engine's
values, RQ1 (is sensing better?), RQ2 (does the larger search space hurt?) and RQ3 (does sensing
exploit sensing?), each with its test."""

from __future__ import annotations

import math

import numpy as np

from vsr_mj.report.measures import (
    ALPHA,
    REACH,
    reach_generation,
)
from vsr_mj.report.robustness import robust_text
from vsr_mj.report.runs import CONTROLLERS, MORPHS, Run, order
from vsr_mj.report.tables import fmt_p, summary, table2, table3, u_test


# ---------------------------------------------------------------------------- text
def _ms(mean: float, sd: float, digits: int = 1) -> str:
    if not np.isfinite(mean):
        return "—"
    return f"{mean:.{digits}f} ± {sd:.{digits}f}" if np.isfinite(sd) else f"{mean:.{digits}f}"


def _ref(ref: list[dict], source: str, env: str, measure: str | None, morph: str, controller: str) -> dict | None:
    for r in ref:
        if (
            r["source"].startswith(source)
            and r["seed"] == ""
            and (r["env"], r["measure"], r["morph"], r["controller"])
            == (
                env,
                measure,
                morph,
                controller,
            )
        ):
            return r
    return None


def _engine_bests(ref: list[dict], morph: str, controller: str) -> list[float]:
    return [float(r["mean_mm"]) for r in ref if r["seed"] != "" and r["morph"] == morph and r["controller"] == controller]


def _verdict(ns: list[float], s: list[float]) -> tuple[str, float]:
    """RQ1's answer for one cell: (better / worse / no difference at α, the U-test's p)."""
    p = u_test(ns, s)
    if not np.isfinite(p):
        return "too few runs", p
    if p >= ALPHA:
        return "no difference", p
    return ("better" if np.mean(s) > np.mean(ns) else "worse"), p


def table2_text(runs: list[Run], ref: list[dict]) -> str:
    rows = table2(runs)
    if not rows:
        return "_No run on the even surface yet._\n"
    carded = any(cell.robust is not None for row in rows for cell in row.cells.values())
    lines = [
        "| body | controller | n | vsr_mj (mm) | paper (mm, 30 runs) | engine (mm, 10 runs) | × engine | U vs engine's 5 bests, p |"
        + " robust (dt/2) |" * carded,
        "|---|---|---|---|---|---|---|---|" + "---|" * carded,
    ]
    for row in rows:
        for c in order(row.cells, CONTROLLERS):
            cell = row.cells[c]
            paper, engine = (
                _ref(ref, "paper", "even", "fitness", row.morph, c),
                _ref(ref, "the paper's engine under", "even", "fitness", row.morph, c),
            )
            mine = [r.fitness for r in runs if r.env == "even" and r.morph == row.morph and r.controller == c and np.isfinite(r.fitness)]
            ratio = cell.mean / float(engine["mean_mm"]) if engine and np.isfinite(cell.mean) else math.nan
            p_eng = u_test(mine, _engine_bests(ref, row.morph, c)) if engine else math.nan
            lines.append(
                f"| {row.morph} | {c} | {cell.n} | {_ms(cell.mean, cell.sd)} | {_ms(float(paper['mean_mm']), float(paper['sd_mm']), 0) if paper else '—'} "
                f"| {_ms(float(engine['mean_mm']), float(engine['sd_mm'])) if engine else '—'} | {f'{ratio:.2f}' if np.isfinite(ratio) else '—'} "
                f"| {fmt_p(p_eng) if engine else '—'} |" + f" {robust_text(cell)} |" * carded
            )
    return "\n".join(lines) + "\n"


def table3_text(runs: list[Run], ref: list[dict]) -> str:
    rows = table3(runs, "uneven")
    if not rows:
        return "_No run on the uneven surface yet._\n"
    carded = any(cell.robust is not None for row in rows for cell in row.cells.values())
    lines = [
        "| measure | body | non-sensing (mm) | ρ | paper | sensing (mm) | ρ | paper | n (NS / S) | U-test p |"
        + " robust (dt/2), NS / S |" * carded,
        "|---|---|---|---|---|---|---|---|---|---|" + "---|" * carded,
    ]
    for row in rows:
        cells = []
        for c in CONTROLLERS:
            cell = row.cells.get(c)
            paper = _ref(ref, "paper", "uneven", row.measure, row.morph, c)
            p_text = (
                _ms(float(paper["mean_mm"]), float(paper["sd_mm"]), 0) + (f" (ρ {paper['rho']})" if paper and paper["rho"] else "")
                if paper
                else "—"
            )
            rho = "" if cell is None or cell.rho is None or not np.isfinite(cell.rho) else f"{cell.rho:.2f}"
            cells.append((_ms(cell.mean, cell.sd) if cell else "—", rho, p_text, cell.n if cell else 0))
        (a, ra, pa, na), (b, rb, pb, nb) = cells
        robust = " / ".join(robust_text(row.cells.get(c)) for c in CONTROLLERS) if row.measure == "fitness" else ""
        lines.append(
            f"| {row.measure} | {row.morph} | {a} | {ra} | {pa} | {b} | {rb} | {pb} | {na} / {nb} | {fmt_p(row.p_value)} |"
            + f" {robust} |" * carded
        )
    return "\n".join(lines) + "\n"


def rq1(runs: list[Run], ref: list[dict]) -> tuple[str, list[dict]]:
    """RQ1 per body and surface: vsr_mj's answer, its p, and the engine's and the paper's answers."""
    out, lines = (
        [],
        [
            "| surface | body | non-sensing (mm) | sensing (mm) | sensing is | p | the engine: sensing is (p) | the paper |",
            "|---|---|---|---|---|---|---|---|",
        ],
    )
    for env in ("even", "uneven"):
        for morph in MORPHS:
            ns = [r.fitness for r in runs if (r.env, r.morph, r.controller) == (env, morph, "nonsensing") and np.isfinite(r.fitness)]
            s = [r.fitness for r in runs if (r.env, r.morph, r.controller) == (env, morph, "sensing") and np.isfinite(r.fitness)]
            if not ns and not s:
                continue
            verdict, p = _verdict(ns, s)
            e_ns, e_s = (
                _ref(ref, "the paper's engine under", env, "fitness", morph, "nonsensing"),
                _ref(ref, "the paper's engine under", env, "fitness", morph, "sensing"),
            )
            engine = "—"
            if e_ns and e_s:
                e_p = float(e_ns["p_value"])
                engine = f"{'no difference' if e_p >= ALPHA else ('better' if float(e_s['mean_mm']) > float(e_ns['mean_mm']) else 'worse')} ({fmt_p(e_p)})"
            paper_s, paper_ns = (
                _ref(ref, "paper", env, "fitness", morph, "sensing"),
                _ref(ref, "paper", env, "fitness", morph, "nonsensing"),
            )
            paper = "—"
            if paper_s and paper_ns:
                better = "better" if float(paper_s["mean_mm"]) > float(paper_ns["mean_mm"]) else "worse"
                paper = f"{better} ({fmt_p(float(paper_s['p_value']))})" if paper_s["p_value"] else f"{better} (p < 0.05)"
            out.append(dict(env=env, morph=morph, verdict=verdict, p=p, engine=engine, n=(len(ns), len(s))))
            lines.append(
                f"| {env} | {morph} | {_ms(*summary(ns)[:2])} (n {len(ns)}) | {_ms(*summary(s)[:2])} (n {len(s)}) | {verdict} | {fmt_p(p)} | {engine} | {paper} |"
            )
    return "\n".join(lines) + "\n", out


def rq2(runs: list[Run]) -> tuple[str, list[dict]]:
    """RQ2: per cell the generations to 90 % of the final best, both controllers, and the U-test between them."""
    lines = [
        f"| surface | body | non-sensing: generation to {REACH:.0%} of final (mean ± sd) | sensing | U-test p | sensing's final best at generation 100 / 200 |",
        "|---|---|---|---|---|---|",
    ]
    out = []
    for env in ("even", "uneven"):
        for morph in MORPHS:
            g = {
                c: [reach_generation(r.history) for r in runs if (r.env, r.morph, r.controller) == (env, morph, c) and r.history]
                for c in CONTROLLERS
            }
            g = {c: [x for x in v if np.isfinite(x)] for c, v in g.items()}
            if not any(g.values()):
                continue
            half = [
                r.history[min(100, len(r.history) - 1)]["best_fitness_mm"] / r.history[-1]["best_fitness_mm"]
                for r in runs
                if (r.env, r.morph, r.controller) == (env, morph, "sensing") and r.history and r.history[-1]["best_fitness_mm"] > 0
            ]
            p = u_test(g["nonsensing"], g["sensing"])
            out.append(dict(env=env, morph=morph, ns=summary(g["nonsensing"])[0], s=summary(g["sensing"])[0], p=p))
            lines.append(
                f"| {env} | {morph} | {_ms(*summary(g['nonsensing'])[:2], 0)} (n {len(g['nonsensing'])}) | {_ms(*summary(g['sensing'])[:2], 0)} (n {len(g['sensing'])}) "
                f"| {fmt_p(p)} | {f'{np.mean(half):.0%}' if half else '—'} |"
            )
    return "\n".join(lines) + "\n", out


def rq3(runs: list[Run]) -> tuple[str, dict]:
    """RQ3: ρ per validation cell (uneven), how many of them exceed 1 per controller, and a paired test between controllers."""
    from scipy.stats import wilcoxon

    rows = table3(runs, "uneven")
    rhos: dict[str, list[float]] = {c: [] for c in CONTROLLERS}
    for row in rows:
        if row.measure == "fitness" or not all(
            c in row.cells and row.cells[c].rho is not None and np.isfinite(row.cells[c].rho) for c in CONTROLLERS
        ):
            continue
        for c in CONTROLLERS:
            rhos[c].append(row.cells[c].rho)
    n = len(rhos["sensing"])
    above = {c: sum(x > 1 for x in rhos[c]) for c in CONTROLLERS}
    p = math.nan
    if n >= 3:
        diff = np.array(rhos["sensing"]) - np.array(rhos["nonsensing"])
        p = float(wilcoxon(diff).pvalue) if np.any(diff != 0) else 1.0
    return (
        f"ρ > 1 in {above['nonsensing']} of {n} validation cells for non-sensing and in {above['sensing']} of {n} for sensing "
        f"(the paper: 1 of 9 and 7 of 9); Wilcoxon signed-rank test of sensing's ρ against non-sensing's, paired by cell: p = {fmt_p(p)}.",
        dict(n=n, above=above, p=p),
    )
