"""The report of a sweep: its files written group by group, report.md assembled, and the CLI."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import shutil
import sys
import tempfile
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from vsr_mj.report import runs as rules
from vsr_mj.report.behaviour import behaviour_panels
from vsr_mj.report.figures import behaviour_figure, bodies_figure, figure2
from vsr_mj.report.runs import ABSENT, SCENARIOS, Sweep, diverged_in, format_value, groups, label, load, order, split_keys
from vsr_mj.report.tables import (
    env_stem,
    fmt,
    preset_of,
    runs_table,
    table2,
    table2_markdown,
    table3,
    table3_markdown,
    validated_envs,
    write_rows_csv,
    write_table_csv,
)
from vsr_mj.runs.cli import AGAIN, EXIT_CONFIG, os_error
from vsr_mj.system import records

_FILES = """`python -m vsr_mj.report SWEEP_DIR [--out DIR]`: the paper's tables and figures from run records.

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
* bodies.png/.svg (where a run's body was evolved, `morph=direct` or `cppn`): the best body of
  every cell, side view, with its distance and voxel count;
* runs.csv: one row per finished run (all groups): morph, controller, env, the physics and sim
  presets it matches ("custom" where none), n_pop, n_gen, seed, status, fitness_mm, the best
  body's voxel count, the validation distances (<scenario>_mm), an evolved best body's cells
  (body, a JSON list; where the sweep has one) and its best's theta as a JSON list, enough to
  re-evaluate the best;
* robustness.csv and robustness.png (unless --no-cards): each best's robustness card
  (`python -m vsr_mj.views.robustness`; cached beside its records as robustness.json), and the
  ratio to nominal per perturbation per cell; Tables 2 and 3 then have a robustness column
  (robust bests / carded, and their median distance ratio under dt/2);
* report.md: all of it together, with the budget its runs had (ea.name, ea.n_pop, ea.n_gen and
  the sim preset, from each run's config.yaml), the number of runs behind every cell, the runs
  that were incomplete or failed (listed, never fatal) and the runs that diverged, with where.
"""
_GROUP_FILES = """With one group the files are those above. With more, report.md has a "Groups" table (the keys that
split, their values and the runs per group, also in groups.csv) and one section per group g1, g2,
... (in path order of their first run) headed by its keys; every other file is written per group
with the suffix _g<i> before the extension: table2_g1.md, table2_g1.csv, fig2_even_g1.png,
fig5_g1.svg, behaviour_g1.csv, ...
"""
# The --help text: the files, then the two rules as vsr_mj/report/runs.py writes them (its docstring
# after the first line), then the files of several groups.
HELP = "\n".join([_FILES, (rules.__doc__ or "").partition("\n\n")[2], _GROUP_FILES])


@dataclasses.dataclass
class GroupTables:
    """What one group's section of report.md shows: Table 2's rows, Table 3's per env, behaviour.csv's rows."""

    table2: list
    table3: dict  # env -> rows
    behaviour: list  # dicts: env, morph, scenario, measure and a panel's spread


def write_report(
    sweep_dir: Path, out: Path | None = None, cards: bool = False, jobs: int = 1, allowed_controllers: Sequence[str] = ()
) -> dict[str, Path]:
    """Write the report of the runs under `sweep_dir` into `out` (default sweep_dir/report).

    Returns:
        {file name: path} of every file written, report.md last.

    With `cards`, each finished best gets its robustness card first (`jobs` at a time, cached beside
    its records): a robustness column in the tables, robustness.csv and the figure; a run's controller
    class outside vsr_mj is imported for it only if in `allowed_controllers`.

    Raises:
        records.RecordError: no run folders, or a default `out` that links out of the sweep folder.
    """
    return _write_report(sweep_dir, out, cards, jobs, allowed_controllers)[0]


def _card_runs(sweep: Sweep, jobs: int, allowed_controllers: Sequence[str]) -> None:
    """Each finished best's robustness card into `run.card`; a run whose card fails goes into `sweep.problems`."""
    import time

    from vsr_mj.views import robustness

    todo = [r for r in sweep.runs if r.theta is not None and r.status == "complete"]
    started = time.monotonic()

    def progress(done: int, total: int) -> None:
        left = (time.monotonic() - started) / done * (total - done)
        print(f"vsr_mj.report: robustness cards {done}/{total}, ETA {left:.0f} s", file=sys.stderr, flush=True)

    errors: list = []
    cards = robustness.run_cards([r.path for r in todo], jobs, progress if len(todo) > 1 else None, errors, allowed_controllers)
    for r, c in zip(todo, cards):
        r.card = c
    sweep.problems += [(str(path), f"no robustness card: {why}") for path, why in errors]


def _write_report(
    sweep_dir: Path, out: Path | None, cards: bool = False, jobs: int = 1, allowed_controllers: Sequence[str] = ()
) -> tuple[dict[str, Path], Sweep]:
    """`write_report`, and the sweep it loaded (once)."""
    sweep_dir = Path(sweep_dir)
    if out is None:
        out = sweep_dir / "report"
        if out.is_symlink() or (out.exists() and not out.resolve().is_relative_to(sweep_dir.resolve())):
            raise records.RecordError(f"{out}: a link out of the sweep folder; refusing to write there (choose --out)")
    out = Path(out)
    sweep = load(sweep_dir)
    if not sweep.runs and not sweep.problems:
        raise records.RecordError(f"{sweep_dir}: no run folders under it")
    if cards:
        _card_runs(sweep, jobs, allowed_controllers)
    # Every file is written into a staging folder beside `out`, then renamed into `out`,
    # report.md last: a full disk or any failure leaves `out` as it was, never tables without
    # their report.md (renames need no space).
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        staged = _write_files(sweep_dir, sweep, staging)
        out.mkdir(exist_ok=True)
        files = {}
        for name, path in sorted(staged.items(), key=lambda kv: kv[0] == "report.md"):
            os.replace(path, out / path.name)
            files[name] = out / path.name
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return files, sweep


def _write_files(sweep_dir: Path, sweep: Sweep, out: Path) -> dict[str, Path]:
    """Every file of the report of `sweep` into `out`; {file name: path}, report.md last."""
    files: dict[str, Path] = {}
    tables: list[GroupTables] = []
    grouped = groups(sweep.runs)
    for g in grouped:
        suffix = f"_{g.name}" if len(grouped) > 1 else ""
        tables.append(_write_group(g.runs, out, suffix, files))
    if len(grouped) > 1:
        keys = list(grouped[0].keys)
        rows = [
            {"group": g.name, **{k: format_value(v) for k, v in g.keys.items()}, "runs": len(g.runs), "duplicates": len(g.duplicates)}
            for g in grouped
        ]
        files["groups.csv"] = records.write_csv(out / "groups.csv", ["group", *keys, "runs", "duplicates"], rows)
    files["runs.csv"] = write_rows_csv(out / "runs.csv", runs_table(sweep.runs, sweep_dir))
    files["report.md"] = records.write_text(out / "report.md", _markdown(sweep_dir, sweep, grouped, tables, files))
    return files


def _write_group(runs: list, out: Path, suffix: str, files: dict) -> GroupTables:
    """One group's tables, figures and behaviour.csv, file names with `suffix`, into `files`."""
    envs = validated_envs(runs)
    rows2, rows3 = table2(runs), {env: table3(runs, env) for env in envs}
    tables = [("table2", rows2, table2_markdown(rows2))] + [(env_stem("table3", e), rows3[e], table3_markdown(rows3[e], e)) for e in envs]
    for name, rows, md in tables:
        files[f"{name}{suffix}.md"] = records.write_text(out / f"{name}{suffix}.md", md)
        files[f"{name}{suffix}.csv"] = write_table_csv(out / f"{name}{suffix}.csv", rows)
    for env in ("even", *envs):
        for p in figure2(runs, env, out, suffix):
            files[p.name] = p
    for p in bodies_figure(runs, out, suffix):
        files[p.name] = p
    carded = [r.card for r in runs if r.card]
    if carded:
        from vsr_mj.report import robustness as report_robustness
        from vsr_mj.views import robustness

        card_rows = [robustness.row(c) for c in carded]
        files[f"robustness{suffix}.csv"] = records.write_csv(out / f"robustness{suffix}.csv", robustness.COLUMNS, card_rows)
        for p in report_robustness.figure(
            report_robustness.read_rows(card_rows), out / f"robustness{suffix}", "Ratio to the nominal distance per perturbation"
        ):
            files[p.name] = p
    panels_of = {"even": behaviour_panels(runs, "even", lambda rs: ["fitness"])}
    for p in behaviour_figure(
        panels_of["even"], f"fig5{suffix}", "Behaviours of the best controllers, even environment (MDS of CoM DFT descriptors)", out
    ):
        files[p.name] = p
    for env in envs:
        panels_of[env] = behaviour_panels(runs, env, lambda rs: order({s for r in rs for s in r.validation}, SCENARIOS))
        ground = "uneven ground" if env == "uneven" else f"the {env} environment"
        for p in behaviour_figure(
            panels_of[env],
            f"{env_stem('fig6', env)}{suffix}",
            f"Behaviours of the best controllers evolved on {ground}, per validation case",
            out,
        ):
            files[p.name] = p
    behaviour_rows = []
    for env, panels in panels_of.items():
        for panel in panels:  # not `p`, the figures' paths above
            behaviour_rows.append({"env": env, "morph": panel.morph, "scenario": panel.scenario, "measure": panel.measure, **panel.spread})
    head = ("env", "morph", "scenario", "measure")
    cols = sorted({k for r in behaviour_rows for k in r}, key=lambda k: (head.index(k) if k in head else len(head), k))
    # non-finite: empty
    files[f"behaviour{suffix}.csv"] = write_rows_csv(
        out / f"behaviour{suffix}.csv", [{k: r.get(k, "") for k in cols} for r in behaviour_rows]
    )
    return GroupTables(rows2, rows3, behaviour_rows)


def _md(x) -> str:
    return str(x).replace("|", "\\|")


BUDGET_KEYS = ("ea.name", "ea.n_pop", "ea.n_gen")  # with the sim preset: what a run was given


def budget(runs: list) -> str:
    """report.md's line of the budget the runs had, from their config.yaml: the optimiser, n_pop, n_gen
    and the sim preset (with its timestep and steps), and how many runs had each, most first."""

    def of(r) -> str:
        sim = ", ".join(f"{k}={format_value(r.config.get(k, ABSENT))}" for k in ("sim.timestep_s", "sim.n_sim"))
        return " ".join(f"{k}={format_value(r.config.get(k, ABSENT))}" for k in BUDGET_KEYS) + f" sim={preset_of(r.config, 'sim')} ({sim})"

    counts = Counter(of(r) for r in runs)
    if not counts:
        return "Budget: no runs."
    head = "Budget" if len(counts) == 1 else "Budgets"
    return f"{head} (each run's config.yaml): " + "; ".join(f"`{b}`: {n} run{'s' * (n != 1)}" for b, n in counts.most_common()) + "."


def _markdown(sweep_dir: Path, sweep: Sweep, grouped: list, tables: list[GroupTables], files: dict) -> str:
    runs = [r for g in grouped for r in g.runs]
    dups = [d for g in grouped for d in g.duplicates]
    div = [(r, ms) for r in runs if (ms := diverged_in(r))]
    lines = [
        f"# Report: {sweep_dir}",
        "",
        f"{len(runs) - len(div)} complete runs; {len(div)} diverged (finished, left out of the measures they diverged in); "
        f"{len(sweep.problems)} incomplete or failed" + (f"; {len(dups)} duplicate seeds counted once." if dups else "."),
        "",
        budget(runs),
        "",
    ]
    many = len(grouped) > 1
    if many:
        keys, where = split_keys(sweep.runs)
        lines += [
            "## Groups",
            "",
            "Runs are averaged and compared only within a group: the groups differ in the keys below "
            "(see the module docstring of vsr_mj.report for the rule).",
            "",
        ]
        lines += ["| group | " + " | ".join(keys) + " | runs | diverged | duplicates |", "|---|" + "---|" * (len(keys) + 3)]
        for g in grouped:
            ndiv = sum(bool(diverged_in(r)) for r in g.runs)
            lines.append(
                f"| {g.name} | "
                + " | ".join(_md(format_value(v)) for v in g.keys.values())
                + f" | {len(g.runs)} | {ndiv} | {len(g.duplicates)} |"
            )
        lines.append("")
        if where:
            lines += [
                "Keys of the morph, env and controller settings that split groups because runs of one row or cell differ in them:",
                "",
            ]
            lines += [f"- `{k}`: within {', '.join(w)}" for k, w in where.items()] + [""]
    for g, t in zip(grouped, tables):
        h, suffix = ("###", f"_{g.name}") if many else ("##", "")
        if many:
            lines += [f"## Group {g.name}: {_md(label(g))}", ""]
        lines += _group_markdown(g.runs, t, files, h, suffix)
    if dups:
        lines += [
            "## Duplicate seeds",
            "",
            "Runs of one cell with the same seed and config are the same run: the first is counted, the other left out.",
            "",
        ]
        lines += [f"- `{d.path}`: the same as `{r.path}`" + (f" ({g.name})" if many else "") for g in grouped for r, d in g.duplicates] + [
            ""
        ]
    if div:
        name = {id(r): g.name for g in grouped for r in g.runs}
        lines += [
            "## Diverged runs",
            "",
            "Each is left out of the measures listed (see the module docstring of vsr_mj.report for the rule).",
            "",
        ]
        lines += [
            f"- `{r.path}`: {', '.join(ms)}"
            + (f" (status: {r.status})" if r.status != "complete" else "")
            + (f" ({name[id(r)]})" if many else "")
            for r, ms in div
        ] + [""]
    if sweep.problems:
        lines += ["## Incomplete or failed runs", ""] + [f"- `{p}`: {why}" for p, why in sweep.problems] + [""]
    return "\n".join(lines)


def _group_markdown(runs: list, t: GroupTables, files: dict, h: str, suffix: str) -> list[str]:
    """One group's run counts, tables, figures and behaviour spread, headings at level `h`."""
    counts = Counter((r.env, r.morph, r.controller) for r in runs)
    dcounts = Counter((r.env, r.morph, r.controller) for r in runs if diverged_in(r))
    lines = ["| env | morph | controller | runs | diverged |", "|---|---|---|---|---|"]
    lines += [f"| {e} | {m} | {c} | {n} | {dcounts[(e, m, c)]} |" for (e, m, c), n in sorted(counts.items())]
    lines += [
        "",
        f"{h} Table 2: even environment (fitness, mm; n = runs behind each cell, (diverged) = runs left out as diverged)",
        "",
        table2_markdown(t.table2),
    ]
    for env, rows in t.table3.items():
        if env != "uneven" and not rows:
            continue
        lines += [
            f"{h} Table 3: {env} environment (mm; rho = mean distance / mean fitness over the cell's runs; n (diverged) as in Table 2)",
            "",
            table3_markdown(rows, env),
        ]
    figures = [("fig2_even", "Figure 2 (even)")] + [(f"fig2_{e}", f"Figure 2 ({e})") for e in t.table3] + [("fig5", "Figure 5")]
    figures += [(env_stem("fig6", e), "Figure 6" if e == "uneven" else f"Figure 6 ({e})") for e in t.table3]
    figures += [("bodies", "The best body of each cell"), ("robustness", "Robustness: distance / nominal per perturbation")]
    for stem, caption in figures:
        if f"{stem}{suffix}.png" in files:
            lines += [f"{h} {caption}", "", f"![{caption}]({stem}{suffix}.png)", ""]
    if t.behaviour:
        lines += [
            f"{h} Behaviour spread (descriptor space: mean pairwise distance within each cloud, distance between cloud centres; diverged runs left out)",
            "",
        ]
        keys = sorted({k for r in t.behaviour for k in r if k not in ("env", "morph", "scenario", "measure")})
        lines += ["| env | morph | scenario | " + " | ".join(keys) + " |", "|---|---|---|" + "---|" * len(keys)]
        for r in t.behaviour:
            lines.append(
                f"| {r['env']} | {r['morph']} | {r['scenario']} | "
                + " | ".join(str(r.get(k, "")) if k.endswith(("_n", "_diverged")) else fmt(r.get(k, math.nan), 1) for k in keys)
                + " |"
            )
        lines.append("")
    return lines


def main(argv=None) -> int:
    """`python -m vsr_mj.report`: 0 when the report is written, 2 for a folder with no runs or an impossible --out."""
    ap = argparse.ArgumentParser(prog="python -m vsr_mj.report", description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", type=Path, help="a folder of run folders (a Hydra multirun folder)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default SWEEP/report)")
    ap.add_argument("--no-cards", action="store_true", help="no robustness cards (each costs about a second of CPU per best, once)")
    ap.add_argument("--jobs", type=int, default=None, help="robustness cards in parallel (default: the usable cores)")
    ap.add_argument(
        "--allow-controller", action="append", default=[], metavar="CLS", help="card a run of this controller class (not vsr_mj's)"
    )
    a = ap.parse_args(argv)
    try:
        if not a.sweep.is_dir():
            raise records.RecordError(f"{a.sweep}: no such folder")
        if a.jobs is not None and a.jobs < 1:
            raise records.RecordError(f"--jobs {a.jobs}: at least 1")
        from vsr_mj.system import cores

        files, sweep = _write_report(a.sweep, a.out, not a.no_cards, a.jobs or cores.usable_cores(), a.allow_controller)
    except records.RecordError as e:
        print(f"vsr_mj.report: error: {e}", file=sys.stderr)
        return EXIT_CONFIG
    except OSError as e:
        print(f"vsr_mj.report: error: {os_error(e, AGAIN)}; the report folder was left as it was", file=sys.stderr)
        return EXIT_CONFIG
    for p in sweep.problems:
        print(f"skipped {p[0]}: {p[1]}", file=sys.stderr)
    print(files["report.md"])
    return 0
