"""A study's plan and its data: the spec (`vsr_mj/studies/NAME.yaml`), its jobs, the rows' columns
and keys, the physics fingerprint, and a finished run's row. `vsr_mj.study` runs them."""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import importlib.metadata
import importlib.resources
import json
import subprocess
from pathlib import Path
from typing import cast

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.system import records

KEY = ("morph", "controller", "env", "seed", "config")
COLUMNS = [
    *KEY, "physics", "code", "status", "fitness_mm", "age", "flat_mm", "step_mm", "sin_mm",
    "evaluations", "diverged", "wall_s", "theta",
]  # fmt: skip
# One row per run: its curves over generations 0..n, space-separated (mm, 3 decimals): a file that
# is rewritten at every finished run stays small (a long format is 200 rows per run).
HISTORY_COLUMNS = [*KEY, "physics", "generations", "best_fitness_mm", "median_fitness_mm"]
SPEC_KEYS = ("name", "about", "seeds", "cells", "overrides")
CELL_AXES = ("env", "morph", "controller")
POLL_S = 0.5  # how often a study looks for runs that ended (a free core starts its next run within this)
STATUS_EVERY_S = 60.0
ROOT = Path(__file__).resolve().parents[2]  # the checkout, when vsr_mj runs from one


@dataclasses.dataclass(frozen=True)
class Spec:
    """A study file: `seeds` seeds (0..seeds-1, outermost) x the product of `cells`, each run with `overrides`."""

    name: str
    about: str
    seeds: int
    cells: dict  # axis -> values, in sweep order (env, morph, controller)
    overrides: tuple


@dataclasses.dataclass(frozen=True)
class Job:
    morph: str
    controller: str
    env: str
    seed: int
    overrides: tuple  # the study's, then the cell's

    @property
    def cell(self) -> str:
        return f"{self.morph}-{self.env}-{self.controller}"

    @property
    def label(self) -> str:
        return f"{self.cell} seed {self.seed}"

    def argv(self, folder: Path) -> list[str]:
        return [
            *self.overrides, f"morph={self.morph}", f"controller={self.controller}", f"env={self.env}", f"seed={self.seed}",
            f"hydra.run.dir={folder}", "resume=true", "quiet=true", "sim.nthread=1", "render.plot=false",
        ]  # fmt: skip


def read_spec(name_or_path: str) -> Spec:
    """A study by name (`vsr_mj/studies/NAME.yaml`, shipped) or path; unknown keys refused, naming the nearest."""
    path = Path(name_or_path)
    if not path.suffix:
        path = Path(str(importlib.resources.files("vsr_mj"))) / "studies" / f"{name_or_path}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (Path(str(importlib.resources.files("vsr_mj"))) / "studies").glob("*.yaml"))
        raise ConfigError(f"study {name_or_path!r}: no such study file ({path}); shipped: {', '.join(known)}")
    d = records.read_yaml(path)
    if not isinstance(d, dict):
        raise ConfigError(f"{path}: a study is a mapping of {', '.join(SPEC_KEYS)}")
    for k in d:
        if k not in SPEC_KEYS:
            near = difflib.get_close_matches(str(k), SPEC_KEYS, n=1)
            raise ConfigError(f"{path}: unknown key {k!r}" + (f" (did you mean {near[0]!r}?)" if near else ""))
    cells = d.get("cells") or {}
    if not isinstance(cells, dict) or set(cells) != set(CELL_AXES):
        raise ConfigError(f"{path}: cells: expected lists for exactly {', '.join(CELL_AXES)}")
    for axis, values in cells.items():
        if not isinstance(values, list) or not values or not all(isinstance(v, str) for v in values):
            raise ConfigError(f"{path}: cells.{axis}: expected a non-empty list of names, got {values!r}")
    seeds = d.get("seeds")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= 10_000:
        raise ConfigError(f"{path}: seeds: expected an integer from 1 to 10000, got {seeds!r}")
    overrides = d.get("overrides") or []
    if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
        raise ConfigError(f"{path}: overrides: expected a list of Hydra overrides (strings)")
    name = d.get("name", path.stem)
    if not isinstance(name, str) or not name.replace("_", "").isalnum():
        raise ConfigError(f"{path}: name: expected letters, digits and _, got {name!r}")
    return Spec(name, str(d.get("about", "")), seeds, {a: list(cells[a]) for a in CELL_AXES}, tuple(overrides))


def plan(spec: Spec) -> list[Job]:
    """Every run of the study, seeds outermost: a study stopped early holds every cell at about the same seeds."""
    out = []
    for seed in range(spec.seeds):
        for env in spec.cells["env"]:
            for morph in spec.cells["morph"]:
                for controller in spec.cells["controller"]:
                    out.append(Job(morph, controller, env, seed, spec.overrides))
    return out


def config_digest(job: Job, cache: dict) -> tuple[str, int]:
    """(a digest of the run's config without its seed, morph, controller and env (and the volatile keys), its ea.n_gen)."""
    key = (job.morph, job.controller, job.env, job.overrides)
    if key not in cache:
        from vsr_mj.config import compose

        cfg = compose([*job.overrides, f"morph={job.morph}", f"controller={job.controller}", f"env={job.env}"])
        cache[key] = (records.digest(records.fingerprint(cfg, drop=("seed", "morph", "controller", "env"))), int(cfg.ea.n_gen))
    return cache[key]


def measured(cfg, name: str = "paper", data: Path | None = None) -> tuple[float, float, int] | None:
    """(mean, sd, n) of the fitness the study `name` measured for `cfg`'s cell at the same config
    (its digest without seed), from the checkout's docs/data; None where it has no such row."""
    path = (data or ROOT / "docs" / "data") / f"{name}.csv"
    try:
        rows = read_rows(path, COLUMNS)
    except (OSError, records.RecordError, UnicodeDecodeError):
        return None
    digest = records.digest(records.fingerprint(cfg, drop=("seed", "morph", "controller", "env")))
    cell = (str(cfg.morph.name), str(cfg.controller.name), str(cfg.env.name), digest)
    values = [float(r["fitness_mm"]) for r in rows if (r["morph"], r["controller"], r["env"], r["config"]) == cell and r["fitness_mm"]]
    values = [v for v in values if np.isfinite(v)]
    if not values:
        return None
    return float(np.mean(values)), float(np.std(values, ddof=1)) if len(values) > 1 else float("nan"), len(values)


PROBE_STEPS = 400  # control steps of each probe evaluation (the fingerprint, not a result)
LATER = object()  # no LEGACY value


def physics_fingerprint(overrides=()) -> str:
    """16 hex digits: the physics and sim configs with `overrides`, and the bits of what fixed robots do under them.

    Four random open-loop controllers (seed 0) on each built-in body for PROBE_STEPS control
    steps, even ground: their distances, bit for bit, enter the digest with the configs.
    """
    from omegaconf import OmegaConf

    from vsr_mj.config import compose
    from vsr_mj.evaluation.build import build

    h = hashlib.sha256()
    for morph in ("worm", "biped", "tripod"):
        cfg = compose([*overrides, f"morph={morph}", "controller=nonsensing", "env=even"])
        if morph == "worm":
            sim = {
                k: v
                for k, v in cast(dict, OmegaConf.to_container(cfg.sim, resolve=True)).items()
                if k not in ("n_sim", "nthread", "compiled")
                and records.LEGACY.get(f"sim.{k}", LATER) != v  # a later key at its old value: as before it
            }
            h.update(json.dumps({"physics": OmegaConf.to_container(cfg.physics, resolve=True), "sim": sim}, sort_keys=True).encode())
        cfg.sim.n_sim = PROBE_STEPS
        parts = build(cfg, 4, 1)
        assert parts.evaluator is not None  # capacity 4: built with one
        theta = parts.controller.random(np.random.default_rng(0), 4)
        h.update(np.ascontiguousarray(parts.evaluator.evaluate(theta).fitness_mm).tobytes())
    return h.hexdigest()[:16]


def code_version() -> str:
    """`git describe --always --dirty` of the checkout vsr_mj runs from, or the package version."""
    try:
        out = subprocess.run(
            ["git", "-C", str(ROOT), "describe", "--always", "--dirty", "--abbrev=12"], capture_output=True, text=True, timeout=10
        )
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        return importlib.metadata.version("vsr_mj")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def read_rows(path: Path, columns: list[str]) -> list[dict]:
    """A data CSV's rows (strings), or [] where it does not exist; a file with other columns is refused."""
    if not path.exists():
        return []
    import csv
    import io

    text = records.read_bytes(path, limit=256 << 20).decode("utf-8")
    reader = csv.DictReader(io.StringIO(text, newline=""))
    if reader.fieldnames != columns:
        raise records.RecordError(f"{path}: columns {reader.fieldnames} are not a study's {columns}")
    return list(reader)


def row_key(row: dict) -> tuple:
    return (row["morph"], row["controller"], row["env"], int(row["seed"]), row["config"])


def _num(x) -> str:
    return "" if x is None else repr(float(x))


def harvest(job: Job, folder: Path, config: str, physics: str, code: str) -> tuple[dict, list[dict]]:
    """The row and the history rows of a finished run folder."""
    result = records.Result.read(folder / records.RESULT)
    best = records.Best.read(folder / records.BEST)
    history = records.read_history(folder / records.HISTORY)
    key = dict(morph=job.morph, controller=job.controller, env=job.env, seed=job.seed, config=config)
    val = result.validation
    row = dict(
        **key, physics=physics, code=code, status=result.status, fitness_mm=_num(result.fitness_mm), age=result.age,
        flat_mm=_num(val.get("flat", {}).get("distance_mm")), step_mm=_num(val.get("step", {}).get("distance_mm")),
        sin_mm=_num(val.get("sin", {}).get("distance_mm")), evaluations=result.evaluations, diverged=result.diverged,
        wall_s=f"{result.wall_s:.1f}", theta=json.dumps([float(x) for x in best.theta]),
    )  # fmt: skip

    def curve(column: str) -> str:
        return " ".join("nan" if h[column] is None else f"{float(h[column]):.3f}" for h in history)

    hist = [
        dict(
            **key,
            physics=physics,
            generations=len(history),
            best_fitness_mm=curve("best_fitness_mm"),
            median_fitness_mm=curve("median_fitness_mm"),
        )
    ]
    return row, hist
