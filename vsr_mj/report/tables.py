"""The paper's Tables 2 and 3: statistics per controller as typed cells, flattened to CSV and Markdown at the edge."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from vsr_mj.report.runs import CONTROLLERS, MORPHS, SCENARIOS, flatten, kept_and_diverged, measured, order
from vsr_mj.system import records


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
    from scipy.stats import mannwhitneyu  # lazy: scipy.stats costs ~1 s to import, and only the tables' tests need it

    return float(mannwhitneyu(a, b, alternative="two-sided").pvalue)


def fmt(x: float | None, digits: int = 1) -> str:
    """A number as the Markdown tables write it: `digits` decimals, n/a when missing or not finite."""
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def fmt_p(p: float) -> str:
    """A p-value to 2 significant digits, n/a when not finite."""
    return "n/a" if not np.isfinite(p) else f"{p:.2g}"


# ---------------------------------------------------------------------------- cells and rows
@dataclasses.dataclass(frozen=True)
class Cell:
    """One controller's runs in one table row.

    Attributes:
        mean, sd: of the kept runs' measure (mm); sd with ddof 1, nan below 2 runs.
        n: the runs kept; diverged: the runs left out (the divergence rule, `runs.measured`).
        rho: mean distance / mean fitness (Table 3's validation rows); None where a row has none.
        robust: (robust bests, carded bests) of the fitness rows' kept runs with a robustness card
            (`vsr_mj.views.robustness`); dt2: their median distance ratio under dt/2. None without cards.
    """

    mean: float
    sd: float
    n: int
    diverged: int
    rho: float | None = None
    robust: tuple[int, int] | None = None
    dt2: float | None = None

    def flat(self, controller: str) -> dict:
        """Today's CSV columns of the cell: `<controller>_mean`, `_sd`, `_n`, `_diverged` (and `_rho`)."""
        out: dict[str, Any] = {
            f"{controller}_mean": self.mean,
            f"{controller}_sd": self.sd,
            f"{controller}_n": self.n,
            f"{controller}_diverged": self.diverged,
        }
        if self.rho is not None:
            out[f"{controller}_rho"] = self.rho
        if self.robust is not None:
            out[f"{controller}_robust"], out[f"{controller}_carded"] = self.robust
            out[f"{controller}_dt2_ratio_median"] = self.dt2
        return out


@dataclasses.dataclass(frozen=True)
class Row:
    """One row of Table 2 (`measure` None) or Table 3: a cell per controller, in column order, and the U test."""

    morph: str
    cells: dict  # controller -> Cell
    p_value: float  # nonsensing vs sensing (the first two columns); nan with fewer
    measure: str | None = None  # Table 3: "fitness" or a validation scenario

    def labels(self) -> dict:
        """The row's key columns: {measure (Table 3), morph}."""
        return ({} if self.measure is None else {"measure": self.measure}) | {"morph": self.morph}

    def flat(self) -> dict:
        """The row as today's CSV columns: measure, morph, per controller its cell's columns, p_value."""
        out = self.labels()
        for c, cell in self.cells.items():
            out |= cell.flat(c)
        return out | {"p_value": self.p_value}


def _cells(runs: list, ctrls: list, measure: str, rho: bool) -> tuple[dict, float]:
    """({controller: Cell}, p-value) of `runs` (one row's) in `measure`."""
    cells, values = {}, []
    for c in ctrls:
        kept, diverged = kept_and_diverged([r for r in runs if r.controller == c], measure)
        vals = [measured(r, measure) for r in kept]
        values.append(vals)
        ratio = None
        if rho:
            both = kept_and_diverged(kept)[0]
            dm, fm = summary([measured(r, measure) for r in both])[0], summary([measured(r) for r in both])[0]
            ratio = dm / fm if np.isfinite(dm) and np.isfinite(fm) and fm != 0 else math.nan
        cards = [r.card for r in kept if getattr(r, "card", None)] if measure == "fitness" else []
        robust = (sum(k["verdict"] == "robust" for k in cards), len(cards)) if cards else None
        dt2 = [k["dt2_ratio"] for k in cards if math.isfinite(k["dt2_ratio"])]
        cells[c] = Cell(*summary(vals), len(diverged), ratio, robust, float(np.median(dt2)) if dt2 else (math.nan if cards else None))
    return cells, (u_test(*values[:2]) if len(values) >= 2 else math.nan)


def table2(runs: list) -> list[Row]:
    """Rows of Table 2 (env even): per morph, per controller mean/sd/n/diverged (left out), p-value."""
    even = [r for r in runs if r.env == "even"]
    ctrls = order({r.controller for r in even}, CONTROLLERS)
    rows = []
    for morph in order({r.morph for r in even}, MORPHS):
        cells, p = _cells([r for r in even if r.morph == morph], ctrls, "fitness", rho=False)
        rows.append(Row(morph, cells, p))
    return rows


def table3(runs: list, env: str = "uneven") -> list[Row]:
    """Rows of Table 3 (env uneven, or any env with validation cases: a terrain's, e.g. `hilly`):
    per (measure, morph), per controller mean/sd/n/diverged/rho, p-value.

    rho = mean distance / mean fitness over the runs kept in the distance cell whose fitness is kept too.
    """
    uneven = [r for r in runs if r.env == env]
    ctrls = order({r.controller for r in uneven}, CONTROLLERS)
    scenarios = order({s for r in uneven for s in r.validation}, SCENARIOS)
    rows = []
    for measure in ["fitness", *scenarios]:
        for morph in order({r.morph for r in uneven}, MORPHS):
            cells, p = _cells([r for r in uneven if r.morph == morph], ctrls, measure, rho=measure != "fitness")
            rows.append(Row(morph, cells, p, measure))
    return rows


# ---------------------------------------------------------------------------- Markdown and CSV
_MEAN = ("mean (mm)", lambda cell: fmt(cell.mean))
_SD = ("sd", lambda cell: fmt(cell.sd))
_N = ("n (diverged)", lambda cell: f"{cell.n} ({cell.diverged})")
_RHO = ("rho", lambda cell: "" if cell.rho is None else fmt(cell.rho, 2))
_ROBUST = ("robust (dt/2)", lambda cell: "" if cell.robust is None else f"{cell.robust[0]}/{cell.robust[1]} ({fmt(cell.dt2, 2)})")


def _has_cards(rows: list[Row]) -> bool:
    return any(cell.robust is not None for r in rows for cell in r.cells.values())


def _table_markdown(rows: list[Row], fields: list[tuple[str, Callable[[Any], str]]], empty: str) -> str:
    """A Markdown table: the rows' key columns, then per controller the `fields` (label, text(cell)), then p."""
    if not rows:
        return f"_{empty}_\n"
    keys, ctrls = list(rows[0].labels()), list(rows[0].cells)
    head = "| " + " | ".join(keys) + " | " + " | ".join(f"{c} {label}" for c in ctrls for label, _ in fields) + " | p-value |"
    lines = [head, "|" + "---|" * (len(keys) + len(ctrls) * len(fields) + 1)]
    for r in rows:
        cells = [str(v) for v in r.labels().values()] + [text(r.cells[c]) for c in ctrls for _, text in fields] + [fmt_p(r.p_value)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def table2_markdown(rows: list[Row]) -> str:
    """Table 2; with a robustness column (robust bests / carded, median dt/2 ratio) where the runs have cards."""
    return _table_markdown(rows, [_MEAN, _SD, _N] + [_ROBUST] * _has_cards(rows), "No even-environment runs.")


def table3_markdown(rows: list[Row], env: str = "uneven") -> str:
    """Table 3; with a robustness column in the fitness rows where the runs have cards."""
    return _table_markdown(rows, [_MEAN, _SD, _RHO, _N] + [_ROBUST] * _has_cards(rows), f"No {env}-environment runs.")


def validated_envs(runs: list) -> list[str]:
    """The environments of Table 3 and Figure 6: `uneven` (always, as the paper's) and every other
    environment but `even` that some run has (terrain environments validate on other terrains)."""
    return order({"uneven"} | {r.env for r in runs if r.env != "even"}, ("uneven",))


def env_stem(stem: str, env: str) -> str:
    """table3, fig6 for the paper's uneven environment; table3_hilly, fig6_hilly for the others."""
    return stem if env == "uneven" else f"{stem}_{env}"


def write_rows_csv(path: Path, rows: list[dict]) -> Path:
    """Dict rows as a CSV: every row's keys as columns, in first-seen order; non-finite numbers empty."""
    cols = list(dict.fromkeys(k for r in rows for k in r)) if rows else ["morph"]
    records.write_csv(
        path,
        cols,
        [{k: ("" if isinstance(v, float) and not np.isfinite(v) else v) for k, v in ((k, r.get(k, "")) for k in cols)} for r in rows],
    )
    return Path(path)


def write_table_csv(path: Path, rows: list[Row]) -> Path:
    """Table rows as today's CSV columns (`Row.flat`)."""
    return write_rows_csv(path, [r.flat() for r in rows])


# ---------------------------------------------------------------------------- runs.csv


@functools.cache
def presets(group: str) -> dict[str, dict]:
    """The shipped presets of a config group (`conf/<group>/*.yaml`): name -> its dotted keys and values."""
    from vsr_mj.config import compose  # Hydra's compose, only where a preset is named

    names = sorted(f.name[: -len(".yaml")] for f in resources.files("vsr_mj.conf").joinpath(group).iterdir() if f.name.endswith(".yaml"))
    out = {}
    for name in names:
        fp = records.LEGACY | flatten(records.fingerprint(compose([f"{group}={name}"])))  # as `Run.config` has it
        out[name] = {k: v for k, v in fp.items() if k.startswith(f"{group}.")}
    return out


def preset_of(config: dict, group: str) -> str:
    """The shipped preset of `group` whose every value a run's config (dotted keys) has, else "custom"."""
    mine = {k: v for k, v in config.items() if k.startswith(f"{group}.")}
    return next((name for name, values in presets(group).items() if values == mine), "custom")


def runs_table(runs: list, root: Path) -> list[dict]:
    """One row per run: its cell, presets, budget, seed, fitness (mm, as result.json has it), the
    validation distances (`<scenario>_mm`) and its best's θ as a JSON list, so that a best can be
    re-evaluated from the row alone. Sorted by env, morph, controller, physics, sim, ea, seed."""
    scenarios = order({s for r in runs for s in r.validation}, SCENARIOS)
    rank = {name: i for i, name in enumerate((*MORPHS, *CONTROLLERS))}
    out = []
    for r in runs:
        row = dict(
            run=r.path.relative_to(root).as_posix(),
            morph=r.morph,
            controller=r.controller,
            env=r.env,
            physics=preset_of(r.config, "physics"),
            sim=preset_of(r.config, "sim"),
            ea=r.config.get("ea.name", "afpo"),
            n_pop=r.config.get("ea.n_pop"),
            n_gen=r.config.get("ea.n_gen"),
            seed=r.seed,
            status=r.status,
            fitness_mm=r.fitness,
            evaluations=r.evaluations,
            simulations=r.simulations,
            voxels=r.n_voxels,
        )
        row |= {f"{s}_mm": r.validation.get(s, math.nan) for s in scenarios}
        if any(x.evolved for x in runs):  # an evolved body: its cells, with theta enough to re-evaluate the best
            row["body"] = json.dumps(r.voxels) if r.evolved else ""
        row["theta"] = "" if r.theta is None else json.dumps(r.theta)
        out.append(row)
    key = lambda x: (
        x["env"],
        rank.get(x["morph"], 99),
        x["morph"],
        rank.get(x["controller"], 99),
        x["controller"],
        x["physics"],
        x["sim"],
        x["ea"],
        x["seed"],
    )
    return sorted(out, key=key)
