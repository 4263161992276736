"""The robustness cards of the studies' bests, in `docs/robustness.md`, from `docs/data` alone.

    python -m vsr_mj.report.robustness [--data docs/data] [--docs docs] [--check]

Reads the cards (`vsr_mj.views.robustness`, one CSV row per best) of the paper study
(`paper_robustness.csv`), of the 12-17 physics' protocol runs (`paper_protocol_robustness.csv`) and
of the `robust` study (`robust_robustness.csv`, evolved with `ea.robust=true`), and writes the
generated blocks of `docs/robustness.md`: the cards per cell, and the comparison of evolution with
and without `ea.robust` (the paper study's seeds of the same cells), with U-tests; and the figure
`docs/images/robustness_paper.png` (ratio per perturbation, per cell). `--check` writes nothing and
exits 1 where the committed text differs from what the data gives. A missing card file leaves its
block saying so.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.evaluation.perturbations import PERTURBATIONS
from vsr_mj.report.measures import ROOT, splice
from vsr_mj.report.runs import CONTROLLERS, MORPHS, order
from vsr_mj.report.tables import fmt, fmt_p, u_test
from vsr_mj.system import records
from vsr_mj.views import plots
from vsr_mj.views.robustness import COLUMNS

COMMAND = "vsr_mj.report.robustness"
FILES = {"cards": "paper_robustness.csv", "protocol": "paper_protocol_robustness.csv", "robust": "robust_robustness.csv"}
FIGURE = "robustness_paper"
TEXT = ("morph", "controller", "env", "verdict")


def read_cards(path: Path) -> list[dict]:
    """A card CSV's rows (numbers as floats, empty as nan), [] where there is none; other columns refused."""
    if not path.is_file():
        return []
    reader = csv.DictReader(io.StringIO(records.read_bytes(path, limit=64 << 20).decode("utf-8"), newline=""))
    if reader.fieldnames != COLUMNS:
        raise records.RecordError(f"{path}: columns {reader.fieldnames} are not a card file's ({', '.join(COLUMNS[:5])}, ...)")
    return read_rows(list(reader), path)


def read_rows(rows: list[dict], where: Path | str = "cards") -> list[dict]:
    """Card rows (`vsr_mj.views.robustness.row`, or a CSV's strings) with numbers as floats, missing ones nan."""
    out = []
    for i, r in enumerate(rows):
        try:
            out.append(
                {k: (v if k in TEXT else int(v) if k == "seed" else float(v) if v not in ("", None) else math.nan) for k, v in r.items()}
            )
        except (TypeError, ValueError) as e:
            raise records.RecordError(f"{where}: row {i + 1}: {e}") from None
    return out


def attach(runs: list, path: Path) -> None:
    """Each run's card from the card file `path` (by morph, controller, env and seed) into `run.card` (None where it has none)."""
    cards = {(c["morph"], c["controller"], c["env"], c["seed"]): c for c in read_cards(path)}
    for r in runs:
        r.card = cards.get((r.morph, r.controller, r.env, r.seed))


def robust_text(cell) -> str:
    """A table cell's robustness: robust bests / carded (median dt/2 ratio), or — without cards."""
    return "—" if cell is None or cell.robust is None else f"{cell.robust[0]}/{cell.robust[1]} ({fmt(cell.dt2, 2)})"


def by_cell(cards: list[dict]) -> dict[tuple[str, str, str], list[dict]]:
    """(env, morph, controller) -> its cards, in the report's order."""
    cells: dict = {}
    for c in cards:
        cells.setdefault((c["env"], c["morph"], c["controller"]), []).append(c)
    envs = order({k[0] for k in cells}, ("even", "uneven"))
    keys = sorted(cells, key=lambda k: (envs.index(k[0]), MORPHS.index(k[1]) if k[1] in MORPHS else len(MORPHS), k[2] != "nonsensing"))
    return {k: cells[k] for k in keys}


def _median(cards: list[dict], key: str) -> float:
    v = [c[key] for c in cards if math.isfinite(c[key])]
    return float(np.median(v)) if v else math.nan


def ratios(c: dict) -> dict[str, float]:
    """A card's ratio per perturbation that applies to it (those with a distance; nan for a nominal of 0)."""
    nom = c["nominal_mm"]
    return {n: c[f"{n}_mm"] / nom if nom else math.nan for n in PERTURBATIONS if not math.isnan(c[f"{n}_mm"])}


def weakest(c: dict) -> str:
    """The perturbation of a card's smallest ratio."""
    r = ratios(c)
    return min(r, key=lambda n: r[n] if math.isfinite(r[n]) else -math.inf)


def cards_table(cards: list[dict]) -> str:
    """Per cell: the verdicts, the medians the verdict rests on, the gait's frequency and contact, the weakest perturbation."""
    if not cards:
        return "_No cards in the data yet._\n"
    lines = [
        "| surface | body | controller | robust | fragile | artefact | median dt/2 ratio | median min ratio | median frequency (Hz) "
        "| median contact share | weakest most often |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (env, morph, ctrl), cs in by_cell(cards).items():
        v = Counter(c["verdict"] for c in cs)
        weak, k = Counter(weakest(c) for c in cs).most_common(1)[0]
        lines.append(
            f"| {env} | {morph} | {ctrl} | {v['robust']}/{len(cs)} | {v['fragile']} | {v['artefact']} | {fmt(_median(cs, 'dt2_ratio'), 2)} "
            f"| {fmt(_median(cs, 'min_ratio'), 2)} | {fmt(_median(cs, 'frequency_hz'), 1)} | {fmt(_median(cs, 'contact_share'), 2)} "
            f"| {weak} ({k}/{len(cs)}) |"
        )
    n, robust = len(cards), sum(c["verdict"] == "robust" for c in cards)
    cpu = [c["cpu_s"] for c in cards if math.isfinite(c["cpu_s"])]
    lines += ["", f"{robust} of {n} bests are robust; a card cost {fmt(float(np.median(cpu)), 2)} CPU-s per robot (median)." if cpu else ""]
    return "\n".join(lines).rstrip() + "\n"


def comparison_table(robust: list[dict], plain: list[dict], walls: dict | None = None) -> str:
    """`ea.robust` against plain evolution, per (body, controller), on the plain study's cards of the same seeds;
    `walls`: (study, morph, controller, env, seed) -> a run's wall time (s), for the cost columns."""
    walls = walls or {}
    if not robust:
        return "_The `robust` study has no cards in the data yet._\n"
    lines = [
        "| body | controller | n | robust, plain | robust, ea.robust | median min ratio, plain | ea.robust | U p | "
        "nominal mm, plain | ea.robust | U p | min / run, plain | ea.robust |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def cost(study: str, cs: list[dict]) -> str:
        w = [walls[k] for k in ((study, c["morph"], c["controller"], c["env"], c["seed"]) for c in cs) if k in walls]
        return fmt(float(np.mean(w)) / 60, 1) if w else "n/a"

    for (env, morph, ctrl), rs in by_cell(robust).items():
        seeds = {c["seed"] for c in rs}
        ps = [c for c in plain if (c["env"], c["morph"], c["controller"]) == (env, morph, ctrl) and c["seed"] in seeds]
        share = [f"{sum(c['verdict'] == 'robust' for c in cs)}/{len(cs)}" for cs in (ps, rs)]
        p_min, r_min = [c["min_ratio"] for c in ps], [c["min_ratio"] for c in rs]
        p_nom, r_nom = [c["nominal_mm"] for c in ps], [c["nominal_mm"] for c in rs]
        lines.append(
            f"| {morph} | {ctrl} | {len(ps)} / {len(rs)} | {share[0]} | {share[1]} | {fmt(_median(ps, 'min_ratio'), 2)} "
            f"| {fmt(_median(rs, 'min_ratio'), 2)} | {fmt_p(u_test(p_min, r_min))} | {fmt(float(np.mean(p_nom)) if p_nom else math.nan)} "
            f"| {fmt(float(np.mean(r_nom)))} | {fmt_p(u_test(p_nom, r_nom))} | {cost('paper', ps)} | {cost('robust', rs)} |"
        )
    return "\n".join(lines) + "\n"


def figure(cards: list[dict], path: Path, title: str) -> list[Path]:
    """Boxes of the ratio to nominal per perturbation, the controllers side by side, one panel per (surface, body)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = by_cell(cards)
    envs = order({k[0] for k in cells}, ("even", "uneven"))
    morphs = order({k[1] for k in cells}, MORPHS)
    names = list(PERTURBATIONS)
    fig, axes = plt.subplots(len(envs), len(morphs), figsize=(4.2 * len(morphs), 3.2 * len(envs)), squeeze=False, sharey=True)
    colours = {"nonsensing": "tab:blue", "sensing": "tab:red"}
    for i, env in enumerate(envs):
        for j, morph in enumerate(morphs):
            ax = axes[i][j]
            ctrls = order({k[2] for k in cells if k[:2] == (env, morph)}, CONTROLLERS)
            for k, ctrl in enumerate(ctrls):
                cs = cells.get((env, morph, ctrl), [])
                data = [[float(np.clip(ratios(c).get(n, math.nan), -0.5, 2.0)) for c in cs] for n in names]
                data = [[x for x in d if math.isfinite(x)] for d in data]
                pos = np.arange(len(names)) + (k - (len(ctrls) - 1) / 2) * 0.36
                keep = [m for m, d in enumerate(data) if d]
                if keep:
                    b = ax.boxplot([data[m] for m in keep], positions=pos[keep], widths=0.3, patch_artist=True, showfliers=True)
                    for patch in b["boxes"]:
                        patch.set_facecolor(colours.get(ctrl, "tab:grey"))
                        patch.set_alpha(0.5)
                ax.plot([], [], "s", color=colours.get(ctrl, "tab:grey"), alpha=0.5, label=f"{ctrl} ({len(cs)})")
            ax.axhline(1.0, color="k", lw=0.6)
            ax.axhline(0.5, color="k", lw=0.6, ls="--")
            ax.set_xticks(range(len(names)), names, rotation=60, fontsize=7)
            ax.set_title(f"{morph}, {env}", fontsize=9)
            ax.set_ylim(-0.55, 2.05)
            ax.legend(fontsize=7, loc="lower left")
            if j == 0:
                ax.set_ylabel("distance / nominal (clipped to [-0.5, 2])", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return plots.save_figure(fig, [path.with_suffix(".png")], dpi=100)


def _worst(c: dict) -> float:
    """A card's distance under its worst perturbation (mm)."""
    return c["min_ratio"] * c["nominal_mm"]


def conclusions(cards: list[dict], rows: list[dict]) -> str:
    """docs/reproduction.md's paragraph: which of the reproduction's conclusions rest on robust gaits."""
    if not cards:
        return "_No cards of the study's bests in the data yet._\n"
    cells = by_cell(cards)
    n = Counter((c["controller"], c["verdict"]) for c in cards)
    total = Counter(c["controller"] for c in cards)
    ahead, parts = 0, []
    for env in order({k[0] for k in cells}, ("even", "uneven")):
        bodies = []
        for morph in order({k[1] for k in cells if k[0] == env}, MORPHS):
            ns, s_ = (cells.get((env, morph, c), []) for c in ("nonsensing", "sensing"))
            a, b = (float(np.median([_worst(c) for c in cs])) if cs else math.nan for cs in (ns, s_))
            ahead += a > b
            bodies.append(f"{morph} {fmt(a, 0)} vs {fmt(b, 0)} mm")
        parts.append(f"{', '.join(bodies)} ({env})")
    robust_s = [c for c in cards if c["controller"] == "sensing" and c["verdict"] == "robust"]
    ns_mean = {k: float(np.mean([c["nominal_mm"] for c in cs])) for k, cs in cells.items() if k[2] == "nonsensing"}
    below = sum(c["nominal_mm"] < ns_mean.get((c["env"], c["morph"], "nonsensing"), math.inf) for c in robust_s)
    rq1 = (
        "holds on robust gaits"
        if ahead == len(parts) * 3 and below == len(robust_s)
        else f"holds in {ahead} of the cells on the worst perturbation"
    )
    by = {(r["morph"], r["controller"], r["env"], int(r["seed"])): r for r in rows}
    uneven_s = [c for c in cards if c["controller"] == "sensing" and c["env"] == "uneven"]
    rob_u = [c for c in uneven_s if c["verdict"] == "robust"]

    def rho(cs: list[dict], scenario: str) -> str:
        got = [
            (float(by[k][f"{scenario}_mm"]), float(by[k]["fitness_mm"]))
            for k in ((c["morph"], c["controller"], c["env"], c["seed"]) for c in cs)
            if k in by
        ]
        return fmt(float(np.mean([d for d, _ in got]) / np.mean([f for _, f in got])), 2) if got else "n/a"

    ns_all = total["nonsensing"] and n[("nonsensing", "robust")] == total["nonsensing"]
    lines = [
        "**Which conclusions rest on robust gaits.** The robustness cards of the study's bests "
        "(`docs/data/paper_robustness.csv`, [docs/robustness.md](robustness.md)) find "
        f"{n[('nonsensing', 'robust')]} of {total['nonsensing']} non-sensing and {n[('sensing', 'robust')]} of {total['sensing']} "
        f"sensing bests robust, and {n[('sensing', 'artefact')]} sensing bests artefacts of the timestep.",
        "",
        f"- **RQ1** (sensing is worse) {rq1}: under each best's worst perturbation the median distance, non-sensing vs "
        f"sensing, is {'; '.join(parts)}: non-sensing is ahead in {ahead} of {len(parts) * 3} cells; the {len(robust_s)} robust "
        f"sensing bests are behind their cell's non-sensing mean in {below}.",
        "- **RQ2** (sensing learns slower) compares learning curves over all runs, not gaits: the cards do not bear on it.",
        f"- **RQ3** (does sensing exploit sensing): the non-sensing side (ρ about 1) rests on "
        f"{'robust gaits only' if ns_all else 'gaits not all robust'}; the sensing side does not: {len(rob_u)} of "
        f"{len(uneven_s)} uneven sensing bests are robust. Their ρ is flat {rho(rob_u, 'flat')}, step {rho(rob_u, 'step')}, "
        f"sin {rho(rob_u, 'sin')} pooled over the bodies (all {len(uneven_s)}: {rho(uneven_s, 'flat')}, {rho(uneven_s, 'step')}, "
        f"{rho(uneven_s, 'sin')}): the sensing side of RQ3 rests mostly on fragile gaits, whose distances depend on the "
        "command's latency and the sensors' noise (the weakest perturbations, docs/robustness.md).",
    ]
    return "\n".join(lines) + "\n"


def blocks(data: Path) -> dict[tuple[str, str], str]:
    """The generated blocks of docs/robustness.md and docs/reproduction.md: (doc, name) -> text."""
    from vsr_mj.runs.studies import COLUMNS as STUDY
    from vsr_mj.runs.studies import read_rows as study_rows

    cards, protocol, robust = (read_cards(data / f) for f in FILES.values())
    paper = study_rows(data / "paper.csv", STUDY)
    walls = {
        (study, r["morph"], r["controller"], r["env"], int(r["seed"])): float(r["wall_s"])
        for study, rows in (("paper", paper), ("robust", study_rows(data / "robust.csv", STUDY)))
        for r in rows
        if r["wall_s"]
    }
    return {
        ("robustness.md", "cards"): cards_table(cards),
        ("robustness.md", "protocol"): cards_table(protocol),
        ("robustness.md", "robust"): comparison_table(robust, cards, walls),
        ("reproduction.md", "robustness"): conclusions(cards, paper),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog=f"python -m {COMMAND}", description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=ROOT / "docs" / "data")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs", help="robustness.md and images/ are here")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if the committed text differs from what the data gives")
    a = ap.parse_args(argv)
    try:
        texts = {name: records.read_bytes(a.docs / name).decode("utf-8") for name in ("robustness.md", "reproduction.md")}
        new = dict(texts)
        for (name, block_name), block in blocks(a.data).items():
            new[name] = splice(new[name], block_name, block, a.docs / name, COMMAND)
        if a.check:
            stale = [str(a.docs / name) for name in texts if new[name] != texts[name]]
            if stale:
                print(f"{COMMAND}: {', '.join(stale)} differ from what {a.data} gives: run python -m {COMMAND}", file=sys.stderr)
                return 1
            print(f"{COMMAND}: {', '.join(str(a.docs / n) for n in texts)} are what {a.data} gives")
            return 0
        cards = read_cards(a.data / FILES["cards"])
        title = "Ratio to the nominal distance per perturbation (the paper study's bests)"
        written = figure(cards, a.docs / "images" / FIGURE, title) if cards else []
        for name, text in new.items():
            records.write_text(a.docs / name, text)
        print(f"{COMMAND}: wrote {', '.join(str(a.docs / n) for n in new)}" + "".join(f", {p}" for p in written))
        return 0
    except (ConfigError, records.RecordError, OSError) as e:
        print(f"{COMMAND}: error: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
