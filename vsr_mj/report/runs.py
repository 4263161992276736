"""Which runs count, and which together: run folders read, the divergence rule and the grouping rule.

Diverged runs (the physics blew up) follow one rule, `measured` (and `kept_and_diverged`, which
groups by it): a run is left out of a measure (its evolution fitness, or a validation scenario's
distance) when that measure is not finite, or, for fitness, when result.json's status is not
"complete", or when the measure's CoM trajectory (com_<evolution scenario> for fitness,
com_<scenario> otherwise) holds a non-finite value; a trajectory with NaN and a non-finite distance
are one and the same. A run whose fitness is left out is left out of everything that uses it:
fitness cells, rho, fig2 and the fitness-based behaviour panel (fig5). rho = mean distance / mean
fitness over the runs kept in that distance cell (those of them whose fitness diverged too left out
of rho). Every table cell, fig2 curve and behaviour panel counts the runs it left out as diverged
(`<controller>_diverged`), with the same rule over the same runs, so the counts of a cell and of
its figure agree.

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
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from vsr_mj.config import check_name  # names from records go into tables: no odd characters
from vsr_mj.system import records

CONTROLLERS = ("nonsensing", "sensing")  # column order, as in the paper; others follow
MORPHS = ("worm", "biped", "tripod")
SCENARIOS = ("flat", "step", "sin")  # the paper's validation scenarios, in its order
CELL = ("env", "morph", "controller")  # the config subtrees of the tables' rows, columns and panels
ABSENT = object()  # the value of a key a run's config lacks


@dataclasses.dataclass
class Run:
    """One finished run folder, as the report reads it."""

    path: Path
    morph: str
    controller: str
    env: str
    seed: int
    status: str  # result.json's; anything but "complete" means the fitness diverged
    evolution: str  # the scenario the fitness is measured in
    fitness: float  # mm; nan where result.json has null
    validation: dict  # scenario -> distance (mm)
    history: list | None
    trajectories: dict
    config: dict = dataclasses.field(default_factory=dict)  # dotted key -> value: the fingerprint without seed, `records.LEGACY` filled in
    theta: list | None = None  # best.json's parameters; None where it has none
    evaluations: int | None = None  # result.json's: the budget the run spent (the paper's count)
    simulations: int | None = None  # of those, how many were simulated (AFPO's unchanged children are not)
    voxels: list | None = None  # best.json's body: its voxel cells (an evolved body's decoding)
    evolved: bool = False  # the body was evolved with the controller (`vsr_mj.search.codesign`)
    card: dict | None = None  # the best's robustness card (`vsr_mj.views.robustness.run_card`), where the report made one

    @property
    def n_voxels(self) -> int | None:
        """The best body's voxel count (None without best.json)."""
        return None if self.voxels is None else len(self.voxels)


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


def order(names, preferred) -> list:
    """`names` with those in `preferred` first, in its order, then the others sorted."""
    return [x for x in preferred if x in names] + sorted(set(names) - set(preferred))


def load(folder: Path) -> Sweep:
    """Every run folder under `folder` (one with config.yaml, a checkpoint or a result)."""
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
            best = records.Best.read(d / records.BEST) if (d / records.BEST).exists() else None
            cfg = records.read_yaml(d / records.CONFIG)  # data: no interpolation is resolved
            fitness = result.fitness_mm
            env = check_name("env.name", cfg["env"]["name"])
            run = Run(
                path=d,
                morph=check_name("morph.name", cfg["morph"]["name"]),
                controller=check_name("controller.name", cfg["controller"]["name"]),
                env=env,
                seed=int(cfg["seed"]),
                status=result.status,
                evolution=str(cfg["env"].get("evolution", "flat" if env == "even" else env)),  # as in conf/env/
                fitness=math.nan if fitness is None else float(fitness),
                validation={k: (math.nan if v["distance_mm"] is None else float(v["distance_mm"])) for k, v in result.validation.items()},
                history=records.read_history(d / records.HISTORY) if (d / records.HISTORY).exists() else None,
                trajectories=records.read_npz(d / records.TRAJECTORIES) if (d / records.TRAJECTORIES).exists() else {},
                config=records.LEGACY | flatten(records.fingerprint(cfg, drop=("seed",))),  # a key left out at its legacy value has it
                theta=None if best is None else best.theta,
                evaluations=result.evaluations,
                simulations=result.simulations,
                voxels=None if best is None else best.morph.get("voxels"),
                evolved=best is not None and best.body is not None,
            )
        except (records.RecordError, KeyError, TypeError, ValueError, OSError) as e:
            problems.append((d, f"failed to read: {e}"))
            continue
        runs.append(run)
    return Sweep(runs, problems)


def flatten(d: dict, prefix: str = "") -> dict:
    """A nested dict as {dotted key: leaf}; lists and empty dicts are leaves."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out |= flatten(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


# ---------------------------------------------------------------------------- groups
def _key_of(v) -> str:
    """A config value as a hashable key (ABSENT its own)."""
    return "absent" if v is ABSENT else json.dumps(v, sort_keys=True)


def format_value(v) -> str:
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
            if len({_key_of(r.config.get(k, ABSENT)) for r in runs}) > 1:
                keys.append(k)
            continue
        scope = (lambda r: (r.env, r.morph, r.controller)) if top == "controller" else (lambda r: (r.env, r.morph))
        values: dict[tuple[str, ...], set[str]] = {}
        for r in runs:
            values.setdefault(scope(r), set()).add(_key_of(r.config.get(k, ABSENT)))
        if mixed := ["/".join(c) for c, v in values.items() if len(v) > 1]:
            keys.append(k)
            where[k] = mixed
    return keys, where


def dedupe(runs: list) -> tuple[list, list]:
    """(kept, duplicates) of the runs of one group: the first run (path order) per cell and seed, and
    (kept run, other run) for every other run with the same cell and seed."""
    first: dict[tuple, Run] = {}
    kept, dups = [], []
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
    by: dict[tuple[str, ...], list[Run]] = {}
    for r in sorted(runs, key=lambda r: r.path):
        by.setdefault(tuple(_key_of(r.config.get(k, ABSENT)) for k in keys), []).append(r)
    out = []
    for i, members in enumerate(by.values()):
        kept, dups = dedupe(members)
        out.append(Group(f"g{i + 1}", {k: members[0].config.get(k, ABSENT) for k in keys}, kept, dups))
    return out or [Group("g1", {}, [], [])]


def label(g: Group) -> str:
    """`key=value, ...` of a group's splitting keys."""
    return ", ".join(f"{k}={format_value(v)}" for k, v in g.keys.items())


# ---------------------------------------------------------------------------- divergence
def measured(run: Run, measure: str = "fitness") -> float | None:
    """`run`'s `measure` ("fitness" or a validation scenario): the value (mm), nan if the run diverged in it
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


def kept_and_diverged(runs: list, measure: str = "fitness") -> tuple[list, list]:
    """(kept, diverged): the runs with a finite `measure` and those left out of it; runs without it in neither."""
    kept: list[Run] = []
    diverged: list[Run] = []
    for r in runs:
        v = measured(r, measure)
        if v is not None:
            (kept if np.isfinite(v) else diverged).append(r)
    return kept, diverged


def diverged_in(run: Run) -> list[str]:
    """The measures `run` diverged in, fitness first."""
    return [m for m in ("fitness", *run.validation) if (v := measured(run, m)) is not None and not np.isfinite(v)]
