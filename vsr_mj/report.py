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
* report.md: all of it together, with the number of runs behind every cell, the runs that
  were incomplete or failed (listed, never fatal) and the runs that diverged, with where.

Diverged runs (the physics blew up) follow one rule, `outcome` (and `split`, which groups by it):
a run is left out of a measure (its evolution fitness, or a validation scenario's distance) when
that measure is not finite, or, for fitness, when result.json's status is not "complete", or when
the measure's CoM trajectory (com_<evolution scenario> for fitness, com_<scenario> otherwise) holds
a non-finite value; a trajectory with NaN and a non-finite distance are one and the same. A run
whose fitness is left out is left out of everything that uses it: fitness cells, rho, fig2 and the
fitness-based behaviour panel (fig5). rho = mean distance / mean fitness over the runs kept in
that distance cell (those of them whose fitness diverged too left out of rho). Every table cell,
fig2 curve and behaviour panel counts the runs it left out as diverged (`<controller>_diverged`),
with the same rule over the same runs, so the counts of a cell and of its figure agree.

Groups: runs are only averaged, compared or put in one figure when they agree on every config key
that changes results, i.e. on `records.fingerprint(config, drop=("seed",))` (the config without
`seed` and `records.VOLATILE`). The `morph`, `env` and `controller` subtrees are the tables' rows,
columns and panels, so their differences across rows and columns do not split groups (the paper's
sensing and nonsensing runs differ in `controller.cls`, `controller.params`, ... and stay side by
side). A config key splits the folder into groups, each with its own tables and figures, when
* it lies outside those subtrees and any two runs differ in it (`sim.timestep_s`, `ea.n_gen`, ...);
* it lies in `controller` and two runs of one cell (env, morph, controller name) differ in it;
* it lies in `morph` or `env` and two runs of one row (env, morph name) differ in it, so the
  controllers compared in a row ran the same body in the same environment.
A group is the runs with the same values of all those keys (a key a run lacks counts as a value,
"(absent)"), so the runs of one cell of a group agree on their whole fingerprint. Within a cell, runs
with the same seed are the same run (deterministic): the first by path order is counted, the others
are listed under "Duplicate seeds"; n counts distinct seeds.

With one group the files are those above. With more, report.md has a "Groups" table (the keys that
split, their values and the runs per group, also in groups.csv) and one section per group g1, g2,
... (in path order of their first run) headed by its keys; every other file is written per group
with the suffix _g<i> before the extension: table2_g1.md, table2_g1.csv, fig2_even_g1.png,
fig5_g1.svg, behaviour_g1.csv, ...
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats

import vsr_mj  # noqa: F401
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
    status: str  # result.json's; anything but "complete" means the fitness diverged
    evolution: str  # the scenario the fitness is measured in
    fitness: float  # nan where result.json has null
    validation: dict  # scenario -> distance (mm)
    history: list | None
    trajectories: dict
    config: dict = dataclasses.field(default_factory=dict)  # dotted key -> value: the fingerprint without seed


@dataclasses.dataclass
class Sweep:
    runs: list
    problems: list  # (path, why)


@dataclasses.dataclass
class Group:
    name: str  # g1, g2, ...
    keys: dict  # the keys that split the folder -> this group's values
    runs: list  # one per seed and cell
    duplicates: list  # (counted run, run with the same cell and seed, left out)


def load(folder: Path) -> Sweep:
    """Every run folder under `folder` (one with config.yaml, a checkpoint or a result)."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from vsr_mj.config import check_name  # names from records go into tables: no odd characters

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
            result = records.Result.read(d / records.RESULT)
            cfg = OmegaConf.load(d / records.CONFIG)
            fitness = result.fitness_mm
            env = check_name("env.name", cfg.env.name)
            run = Run(
                path=d,
                morph=check_name("morph.name", cfg.morph.name),
                controller=check_name("controller.name", cfg.controller.name),
                env=env,
                seed=int(cfg.seed),
                status=result.status,
                evolution=str(cfg.env.get("evolution", "flat" if env == "even" else env)),  # as in conf/env/
                fitness=math.nan if fitness is None else float(fitness),
                validation={k: (math.nan if v["distance_mm"] is None else float(v["distance_mm"])) for k, v in result.validation.items()},
                history=records.read_history(d / records.HISTORY) if (d / records.HISTORY).exists() else None,
                trajectories=records.read_npz(d / records.TRAJECTORIES) if (d / records.TRAJECTORIES).exists() else {},
                config=flat(records.fingerprint(_container(cfg), drop=("seed",))),
            )
        except (records.RecordError, KeyError, TypeError, ValueError, OSError, OmegaConfBaseException) as e:
            problems.append((d, f"failed to read: {e}"))
            continue
        runs.append(run)
    return Sweep(runs, problems)


def _container(cfg) -> dict:
    """`cfg` as a plain dict, interpolations resolved where they resolve."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    try:
        return OmegaConf.to_container(cfg, resolve=True)
    except OmegaConfBaseException:
        return OmegaConf.to_container(cfg, resolve=False)


def flat(d: dict, prefix: str = "") -> dict:
    """A nested dict as {dotted key: leaf}; lists and empty dicts are leaves."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out |= flat(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


# ---------------------------------------------------------------------------- groups
CELL = ("env", "morph", "controller")  # the config subtrees of the tables' rows, columns and panels
ABSENT = object()  # the value of a key a run's config lacks


def _h(v) -> str:
    return "absent" if v is ABSENT else json.dumps(v, sort_keys=True)


def show(v) -> str:
    """A config value as report.md and groups.csv write it."""
    return "(absent)" if v is ABSENT else v if isinstance(v, str) else json.dumps(v, separators=(",", ":"))


def split_keys(runs: list) -> tuple[list[str], dict[str, list]]:
    """(keys, where): the dotted config keys that split `runs` into groups (the rule of the module
    docstring), in config order, and for those in the `CELL` subtrees the rows or cells, as
    "env/morph[/controller]", whose runs differ in them."""
    keys, where = [], {}
    for k in dict.fromkeys(k for r in runs for k in r.config):
        top = k.split(".")[0]
        if top not in CELL:
            if len({_h(r.config.get(k, ABSENT)) for r in runs}) > 1:
                keys.append(k)
            continue
        scope = (lambda r: (r.env, r.morph, r.controller)) if top == "controller" else (lambda r: (r.env, r.morph))
        values = {}
        for r in runs:
            values.setdefault(scope(r), set()).add(_h(r.config.get(k, ABSENT)))
        if mixed := ["/".join(c) for c, v in values.items() if len(v) > 1]:
            keys.append(k)
            where[k] = mixed
    return keys, where


def dedupe(runs: list) -> tuple[list, list]:
    """(kept, duplicates) of the runs of one group: the first run (path order) per cell and seed, and
    (kept run, other run) for every other run with the same cell and seed."""
    first, kept, dups = {}, [], []
    for r in runs:
        cell = (r.env, r.morph, r.controller, r.seed)
        if cell in first:
            dups.append((first[cell], r))
        else:
            first[cell] = r
            kept.append(r)
    return kept, dups


def groups(runs: list) -> list[Group]:
    """`runs` in groups (the rule of the module docstring), in path order of their first run; one
    empty group when there are no runs."""
    keys, _ = split_keys(runs)
    by = {}
    for r in sorted(runs, key=lambda r: r.path):
        by.setdefault(tuple(_h(r.config.get(k, ABSENT)) for k in keys), []).append(r)
    out = []
    for i, members in enumerate(by.values()):
        kept, dups = dedupe(members)
        out.append(Group(f"g{i + 1}", {k: members[0].config.get(k, ABSENT) for k in keys}, kept, dups))
    return out or [Group("g1", {}, [], [])]


def label(g: Group) -> str:
    """`key=value, ...` of a group's splitting keys."""
    return ", ".join(f"{k}={show(v)}" for k, v in g.keys.items())


# ---------------------------------------------------------------------------- divergence
def outcome(run: Run, measure: str = "fitness") -> float | None:
    """`run`'s `measure` ("fitness" or a validation scenario): the value, nan if the run diverged in it
    (the rule of the module docstring), None if the run has no such measure."""
    if measure == "fitness":
        v, key = (run.fitness if run.status == "complete" else math.nan), f"com_{run.evolution}"
    elif measure in run.validation:
        v, key = run.validation[measure], f"com_{measure}"
    else:
        return None
    com = run.trajectories.get(key)
    if not np.isfinite(v) or (com is not None and not np.isfinite(com).all()):
        return math.nan
    return float(v)


def split(runs: list, measure: str = "fitness") -> tuple[list, list]:
    """(kept, diverged): the runs with a finite `measure` and those left out of it; runs without it in neither."""
    kept, diverged = [], []
    for r in runs:
        v = outcome(r, measure)
        if v is not None:
            (kept if np.isfinite(v) else diverged).append(r)
    return kept, diverged


def diverged_in(run: Run) -> list[str]:
    """The measures `run` diverged in, fitness first."""
    return [m for m in ("fitness", *run.validation) if (v := outcome(run, m)) is not None and not np.isfinite(v)]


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
    """Rows of Table 2 (env even): morph, per controller mean/sd/n/diverged (left out), p-value."""
    even = [r for r in runs if r.env == "even"]
    ctrls = _order({r.controller for r in even}, CONTROLLERS)
    rows = []
    for morph in _order({r.morph for r in even}, MORPHS):
        row = {"morph": morph}
        groups = []
        for c in ctrls:
            kept, div = split([r for r in even if r.morph == morph and r.controller == c])
            vals = [outcome(r) for r in kept]
            groups.append(vals)
            row[f"{c}_mean"], row[f"{c}_sd"], row[f"{c}_n"] = summary(vals)
            row[f"{c}_diverged"] = len(div)
        row["p_value"] = u_test(*groups[:2]) if len(groups) >= 2 else math.nan
        rows.append(row)
    return rows


def table3(runs: list, env: str = "uneven") -> list[dict]:
    """Rows of Table 3 (env uneven, or any env with validation cases: a terrain's, e.g. `hilly`):
    per (measure, morph), per controller mean/sd/n/diverged/rho, p-value.

    rho = mean distance / mean fitness over the runs kept in the distance cell whose fitness is kept too.
    """
    uneven = [r for r in runs if r.env == env]
    ctrls = _order({r.controller for r in uneven}, CONTROLLERS)
    scenarios = _order({s for r in uneven for s in r.validation}, ("flat", "step", "sin"))
    rows = []
    for measure in ["fitness", *scenarios]:
        for morph in _order({r.morph for r in uneven}, MORPHS):
            row = {"measure": measure, "morph": morph}
            groups = []
            for c in ctrls:
                kept, div = split([r for r in uneven if r.morph == morph and r.controller == c], measure)
                vals = [outcome(r, measure) for r in kept]
                groups.append(vals)
                row[f"{c}_mean"], row[f"{c}_sd"], row[f"{c}_n"] = summary(vals)
                row[f"{c}_diverged"] = len(div)
                if measure != "fitness":
                    both = split(kept)[0]
                    dm, fm = summary([outcome(r, measure) for r in both])[0], summary([outcome(r) for r in both])[0]
                    row[f"{c}_rho"] = dm / fm if np.isfinite(dm) and np.isfinite(fm) and fm != 0 else math.nan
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
_N = ("n (diverged)", lambda r, c: f"{r[f'{c}_n']} ({r[f'{c}_diverged']})")
_RHO = ("rho", lambda r, c: fmt(r.get(f"{c}_rho"), 2) if r["measure"] != "fitness" else "")


def table2_markdown(rows: list) -> str:
    return _table_markdown(rows, ["morph"], [_MEAN, _SD, _N], "No even-environment runs.")


def table3_markdown(rows: list, env: str = "uneven") -> str:
    return _table_markdown(rows, ["measure", "morph"], [_MEAN, _SD, _RHO, _N], f"No {env}-environment runs.")


def validated_envs(runs: list) -> list[str]:
    """The environments of Table 3 and Figure 6: `uneven` (always, as the paper's) and every other
    environment but `even` that some run has (terrain environments validate on other terrains)."""
    return _order({"uneven"} | {r.env for r in runs if r.env != "even"}, ("uneven",))


def env_stem(stem: str, env: str) -> str:
    """table3, fig6 for the paper's uneven environment; table3_hilly, fig6_hilly for the others."""
    return stem if env == "uneven" else f"{stem}_{env}"


def write_table_csv(path: Path, rows: list) -> None:
    cols = list(dict.fromkeys(k for r in rows for k in r)) if rows else ["morph"]  # every row's keys
    records.write_csv(
        path,
        cols,
        [{k: ("" if isinstance(v, float) and not np.isfinite(v) else v) for k, v in ((k, r.get(k, "")) for k in cols)} for r in rows],
    )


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
    if len(d) <= 1:
        return np.zeros((len(d), 2))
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


def behaviour_panels(runs: list, env: str, measures_of) -> list[dict]:
    """Per (morph, measure) panel, measure "fitness" (the evolution scenario's trajectory) or a validation
    scenario: the runs kept in the measure (`split`, so those of its table cell) that have its trajectory,
    descriptors, MDS, spread, and per controller the runs left out as diverged."""
    sel = [r for r in runs if r.env == env]
    panels = []
    for morph in _order({r.morph for r in sel}, MORPHS):
        mine = [r for r in sel if r.morph == morph]
        for m in measures_of(sel):
            key = (lambda r: f"com_{r.evolution}") if m == "fitness" else (lambda r, m=m: f"com_{m}")
            if not any(key(r) in r.trajectories for r in mine):
                continue
            ctrls = _order({r.controller for r in mine}, CONTROLLERS)
            kept, div = split(mine, m)
            group = [r for r in kept if key(r) in r.trajectories]
            if group:
                lengths = [len(r.trajectories[key(r)]) for r in group]
                n = max(set(lengths), key=lengths.count)
                group = [r for r in group if len(r.trajectories[key(r)]) == n]
            desc = np.stack([descriptor(r.trajectories[key(r)]) for r in group]) if group else np.zeros((0, 0))
            labels = [r.controller for r in group]
            sp = {f"{c}_{k}": v for c in ctrls for k, v in (("within", math.nan), ("n", 0))} | spread(desc, labels)
            sp |= {f"{c}_diverged": sum(r.controller == c for r in div) for c in ctrls}
            scenario = mine[0].evolution if m == "fitness" else m
            panels.append({"morph": morph, "scenario": scenario, "measure": m, "labels": labels, "xy": embed(desc), "spread": sp})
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


def fitness_curves(runs: list, env: str) -> list[dict]:
    """Per (morph, controller) with histories: per generation, the mean and sd (ddof 1, 0 for one value)
    of best_fitness_mm over the runs kept in fitness (`split`), non-finite entries left out (mean nan
    where none is finite); n = runs behind the curve, diverged = runs left out."""
    sel = [r for r in runs if r.env == env]
    curves = []
    for morph in _order({r.morph for r in sel if r.history}, MORPHS):
        for c in _order({r.controller for r in sel if r.morph == morph and r.history}, CONTROLLERS):
            kept, div = split([r for r in sel if r.morph == morph and r.controller == c])
            hs = [r.history for r in kept if r.history]
            n = min((len(h) for h in hs), default=0)
            best = np.array([[row["best_fitness_mm"] for row in h[:n]] for h in hs], dtype=np.float64).reshape(len(hs), n)
            fin = np.isfinite(best)
            cnt = fin.sum(axis=0)
            mean = np.where(cnt > 0, np.where(fin, best, 0.0).sum(axis=0) / np.maximum(cnt, 1), math.nan)
            ss = np.where(fin, best - mean, 0.0) ** 2
            sd = np.where(cnt > 1, np.sqrt(ss.sum(axis=0) / np.maximum(cnt - 1, 1)), 0.0)
            curves.append({"morph": morph, "controller": c, "mean": mean, "sd": sd, "n": len(hs), "diverged": len(div)})
    return curves


def figure2(runs: list, env: str, out: Path, suffix: str = "") -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = fitness_curves(runs, env)
    morphs = _order({cv["morph"] for cv in curves}, MORPHS)
    if not morphs:
        return []
    fig, axes = plt.subplots(1, len(morphs), figsize=(4 * len(morphs), 3.2), squeeze=False, sharey=False)
    for ax, morph in zip(axes[0], morphs):
        for cv in (cv for cv in curves if cv["morph"] == morph):
            c, m, sd = cv["controller"], cv["mean"], cv["sd"]
            gen = np.arange(len(m))
            ax.plot(gen, m, color=COLOURS.get(c), label=f"{c} (n={cv['n']}, {cv['diverged']} diverged left out)")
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


def behaviour_figure(panels: list, stem: str, title: str, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not panels:
        return []
    morphs = _order({p["morph"] for p in panels}, MORPHS)
    scs = _order({p["scenario"] for p in panels}, ("flat", "step", "sin"))
    fig, axes = plt.subplots(len(scs), len(morphs), figsize=(3.6 * len(morphs), 3.2 * len(scs)), squeeze=False)
    used = set()
    for p in panels:
        i, j = scs.index(p["scenario"]), morphs.index(p["morph"])
        ax, left = axes[i][j], 0
        used.add((i, j))
        for c in _order({k[: -len("_diverged")] for k in p["spread"] if k.endswith("_diverged")}, CONTROLLERS):
            idx = [q for q, lab in enumerate(p["labels"]) if lab == c]
            k = p["spread"][f"{c}_diverged"]
            left += k
            ax.scatter(
                p["xy"][idx, 0], p["xy"][idx, 1], s=18, color=COLOURS.get(c), label=f"{c} (n={len(idx)}, {k} diverged left out)", alpha=0.8
            )
        ax.set_title(f"{p['morph']}, {p['scenario']}" + (f" ({left} diverged left out)" if left else ""), fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.legend(fontsize=7)
    for i, row in enumerate(axes):
        for j, ax in enumerate(row):
            if (i, j) not in used:
                ax.axis("off")
    left = sum(v for p in panels for k, v in p["spread"].items() if k.endswith("_diverged"))
    import textwrap

    fig.suptitle(
        textwrap.fill(title, int(14 * 3.6 * len(morphs))) + (f"\n{left} diverged trajectories left out" if left else ""), fontsize=10
    )
    fig.tight_layout()
    return _save(fig, out, stem)


# ---------------------------------------------------------------------------- the report
def write_report(sweep_dir: Path, out: Path | None = None) -> dict[str, Path]:
    sweep_dir = Path(sweep_dir)
    if out is None:
        out = sweep_dir / "report"
        if out.is_symlink() or (out.exists() and not out.resolve().is_relative_to(sweep_dir.resolve())):
            raise records.RecordError(f"{out}: a link out of the sweep folder; refusing to write there (choose --out)")
    out = Path(out)
    sw = load(sweep_dir)
    if not sw.runs and not sw.problems:
        raise records.RecordError(f"{sweep_dir}: no run folders under it")
    files, parts = {}, []
    gs = groups(sw.runs)
    for g in gs:
        suffix = f"_{g.name}" if len(gs) > 1 else ""
        parts.append(_write_group(g.runs, out, suffix, files))
    if len(gs) > 1:
        keys = list(gs[0].keys)
        rows = [
            {"group": g.name, **{k: show(v) for k, v in g.keys.items()}, "runs": len(g.runs), "duplicates": len(g.duplicates)} for g in gs
        ]
        files["groups.csv"] = records.write_csv(out / "groups.csv", ["group", *keys, "runs", "duplicates"], rows)
    files["report.md"] = records.write_text(out / "report.md", _markdown(sweep_dir, sw, gs, parts, files))
    return files


def _write_group(runs: list, out: Path, suffix: str, files: dict) -> tuple:
    """One group's tables, figures and behaviour.csv, file names with `suffix`, into `files`;
    (t2, {env: t3}, brows)."""
    envs = validated_envs(runs)
    t2, t3 = table2(runs), {env: table3(runs, env) for env in envs}
    tables = [("table2", t2, table2_markdown(t2))] + [(env_stem("table3", e), t3[e], table3_markdown(t3[e], e)) for e in envs]
    for name, rows, md in tables:
        files[f"{name}{suffix}.md"] = records.write_text(out / f"{name}{suffix}.md", md)
        write_table_csv(out / f"{name}{suffix}.csv", rows)
        files[f"{name}{suffix}.csv"] = out / f"{name}{suffix}.csv"
    for env in ("even", *envs):
        for p in figure2(runs, env, out, suffix):
            files[p.name] = p
    panels_of = {"even": behaviour_panels(runs, "even", lambda rs: ["fitness"])}
    for p in behaviour_figure(
        panels_of["even"], f"fig5{suffix}", "Behaviours of the best controllers, even environment (MDS of CoM DFT descriptors)", out
    ):
        files[p.name] = p
    for env in envs:
        panels_of[env] = behaviour_panels(runs, env, lambda rs: _order({s for r in rs for s in r.validation}, ("flat", "step", "sin")))
        ground = "uneven ground" if env == "uneven" else f"the {env} environment"
        for p in behaviour_figure(
            panels_of[env],
            f"{env_stem('fig6', env)}{suffix}",
            f"Behaviours of the best controllers evolved on {ground}, per validation case",
            out,
        ):
            files[p.name] = p
    brows = []
    for env, panels in panels_of.items():
        for p in panels:
            brows.append({"env": env, "morph": p["morph"], "scenario": p["scenario"], "measure": p["measure"], **p["spread"]})
    head = ("env", "morph", "scenario", "measure")
    cols = sorted({k for r in brows for k in r}, key=lambda k: (head.index(k) if k in head else len(head), k))
    write_table_csv(out / f"behaviour{suffix}.csv", [{k: r.get(k, "") for k in cols} for r in brows])  # non-finite: empty
    files[f"behaviour{suffix}.csv"] = out / f"behaviour{suffix}.csv"
    return t2, t3, brows


def _md(x) -> str:
    return str(x).replace("|", "\\|")


def _markdown(sweep_dir, sw, gs, parts, files) -> str:
    runs = [r for g in gs for r in g.runs]
    dups = [d for g in gs for d in g.duplicates]
    div = [(r, diverged_in(r)) for r in runs]
    div = [(r, ms) for r, ms in div if ms]
    lines = [
        f"# Report: {sweep_dir}",
        "",
        f"{len(runs) - len(div)} complete runs; {len(div)} diverged (finished, left out of the measures they diverged in); "
        f"{len(sw.problems)} incomplete or failed" + (f"; {len(dups)} duplicate seeds counted once." if dups else "."),
        "",
    ]
    many = len(gs) > 1
    if many:
        keys, where = split_keys(sw.runs)
        lines += [
            "## Groups",
            "",
            "Runs are averaged and compared only within a group: the groups differ in the keys below "
            "(see the module docstring of vsr_mj.report for the rule).",
            "",
        ]
        lines += ["| group | " + " | ".join(keys) + " | runs | diverged | duplicates |", "|---|" + "---|" * (len(keys) + 3)]
        for g in gs:
            ndiv = sum(bool(diverged_in(r)) for r in g.runs)
            lines.append(
                f"| {g.name} | " + " | ".join(_md(show(v)) for v in g.keys.values()) + f" | {len(g.runs)} | {ndiv} | {len(g.duplicates)} |"
            )
        lines.append("")
        if where:
            lines += [
                "Keys of the morph, env and controller settings that split groups because runs of one row or cell differ in them:",
                "",
            ]
            lines += [f"- `{k}`: within {', '.join(w)}" for k, w in where.items()] + [""]
    for g, (t2, t3, brows) in zip(gs, parts):
        h, suffix = ("###", f"_{g.name}") if many else ("##", "")
        if many:
            lines += [f"## Group {g.name}: {_md(label(g))}", ""]
        lines += _group_markdown(g.runs, t2, t3, brows, files, h, suffix)
    if dups:
        lines += [
            "## Duplicate seeds",
            "",
            "Runs of one cell with the same seed and config are the same run: the first is counted, the other left out.",
            "",
        ]
        lines += [f"- `{d.path}`: the same as `{r.path}`" + (f" ({g.name})" if many else "") for g in gs for r, d in g.duplicates] + [""]
    if div:
        name = {id(r): g.name for g in gs for r in g.runs}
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
    if sw.problems:
        lines += ["## Incomplete or failed runs", ""] + [f"- `{p}`: {why}" for p, why in sw.problems] + [""]
    return "\n".join(lines)


def _group_markdown(runs, t2, t3, brows, files, h, suffix) -> list[str]:
    """One group's run counts, tables, figures and behaviour spread, headings at level `h`."""
    from collections import Counter

    counts = Counter((r.env, r.morph, r.controller) for r in runs)
    dcounts = Counter((r.env, r.morph, r.controller) for r in runs if diverged_in(r))
    lines = ["| env | morph | controller | runs | diverged |", "|---|---|---|---|---|"]
    lines += [f"| {e} | {m} | {c} | {n} | {dcounts[(e, m, c)]} |" for (e, m, c), n in sorted(counts.items())]
    lines += [
        "",
        f"{h} Table 2: even environment (fitness, mm; n = runs behind each cell, (diverged) = runs left out as diverged)",
        "",
        table2_markdown(t2),
    ]
    for env, rows in t3.items():
        if env != "uneven" and not rows:
            continue
        lines += [
            f"{h} Table 3: {env} environment (mm; rho = mean distance / mean fitness over the cell's runs; n (diverged) as in Table 2)",
            "",
            table3_markdown(rows, env),
        ]
    figures = [("fig2_even", "Figure 2 (even)")] + [(f"fig2_{e}", f"Figure 2 ({e})") for e in t3] + [("fig5", "Figure 5")]
    figures += [(env_stem("fig6", e), "Figure 6" if e == "uneven" else f"Figure 6 ({e})") for e in t3]
    for stem, caption in figures:
        if f"{stem}{suffix}.png" in files:
            lines += [f"{h} {caption}", "", f"![{caption}]({stem}{suffix}.png)", ""]
    if brows:
        lines += [
            f"{h} Behaviour spread (descriptor space: mean pairwise distance within each cloud, distance between cloud centres; diverged runs left out)",
            "",
        ]
        keys = sorted({k for r in brows for k in r if k not in ("env", "morph", "scenario", "measure")})
        lines += ["| env | morph | scenario | " + " | ".join(keys) + " |", "|---|---|---|" + "---|" * len(keys)]
        for r in brows:
            lines.append(
                f"| {r['env']} | {r['morph']} | {r['scenario']} | "
                + " | ".join(str(r.get(k, "")) if k.endswith(("_n", "_diverged")) else fmt(r.get(k, math.nan), 1) for k in keys)
                + " |"
            )
        lines.append("")
    return lines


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
