"""A study: a fixed set of runs that grows as data, one row per finished run.

    python -m vsr_mj.study paper [--jobs N] [--status] [--data DIR] [--runs DIR] [--commit] [--only KEY=VALUE ...]

A study (`vsr_mj/studies/NAME.yaml`) is seeds x cells (env, morph, controller) over common overrides.
Every run is `python -m vsr_mj.main` in a folder of its own under `--runs` (`resume=true`: a run
that was stopped continues from its last generation), one job per core. When a run finishes its
row is added to `--data`/NAME.csv and its curves over generations to NAME_curves.csv, each file rewritten
atomically; with `--commit` the two files are committed to git after every row, so that a machine
that goes away loses only the runs in progress. Started again, the study runs only what its data
lacks: the rows are keyed by (morph, controller, env, seed, config), `config` a digest of the rest
of the run's config, and a row counts only if it was made on the current `physics` fingerprint.

The physics fingerprint (`physics_fingerprint`) is what the simulation does, not what the config
says: the digest of the physics and sim configs and of the exact distances (their bits) of fixed
open-loop controllers on the three built-in bodies. Any change of the code that moves a robot
changes it, and tables (`vsr_mj.report.data`) refuse to pool rows of two fingerprints. Each row
also records the code version (`git describe`, or the package version outside a checkout).

While it runs it prints what finished and, every minute, the runs done / to do, each running run's
generation, and the time left from the measured cost per run of each cell (from the data's
`wall_s`, else from the running runs' pace). Ctrl-C stops the jobs; each resumes from its last
generation when the study is started again.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import hashlib
import importlib.metadata
import importlib.resources
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import cast

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.runs.cli import duration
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
POLL_S = 5.0
STATUS_EVERY_S = 60.0
ROOT = Path(__file__).resolve().parent.parent  # the checkout, when vsr_mj runs from one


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


class Study:
    """A study's jobs, its data files and its runs folder."""

    def __init__(self, spec: Spec, data: Path, runs: Path):
        self.spec, self.data, self.runs = spec, Path(data), Path(runs)
        self.rows_path = self.data / f"{spec.name}.csv"
        self.history_path = self.data / f"{spec.name}_curves.csv"
        self.jobs = plan(spec)
        self._digests: dict = {}
        self.physics = physics_fingerprint(spec.overrides)
        self.code = code_version()

    def folder(self, job: Job) -> Path:
        return self.runs / job.cell / f"seed{job.seed}"

    def digest(self, job: Job) -> str:
        return config_digest(job, self._digests)[0]

    def n_gen(self, job: Job) -> int:
        return config_digest(job, self._digests)[1]

    def done(self) -> dict:
        """key -> row of the rows made on the current physics."""
        return {row_key(r): r for r in read_rows(self.rows_path, COLUMNS) if r["physics"] == self.physics}

    def lacking(self) -> list[Job]:
        have = self.done()
        return [j for j in self.jobs if (j.morph, j.controller, j.env, j.seed, self.digest(j)) not in have]

    def add(self, row: dict, hist: list[dict]) -> None:
        """Rows in, atomically: a row of the same key and physics is replaced, others are kept."""
        rows = [r for r in read_rows(self.rows_path, COLUMNS) if not (row_key(r) == row_key(row) and r["physics"] == row["physics"])]
        old = read_rows(self.history_path, HISTORY_COLUMNS)
        old = [h for h in old if not (row_key(h) == row_key(row) and h["physics"] == row["physics"])]
        records.write_csv(self.history_path, HISTORY_COLUMNS, old + hist)
        records.write_csv(self.rows_path, COLUMNS, rows + [row])  # last: a row means its history is there

    def cost_s(self) -> dict:
        """Measured wall time per run by cell, from this physics's rows."""
        by: dict = {}
        for r in self.done().values():
            by.setdefault(f"{r['morph']}-{r['env']}-{r['controller']}", []).append(float(r["wall_s"]))
        return {k: float(np.mean(v)) for k, v in by.items()}


def _generation(folder: Path) -> int:
    """The last generation a running run's history.csv holds (0 before its first)."""
    try:
        with open(folder / records.HISTORY, "rb") as f:
            lines = f.read().splitlines()
        return max(len(lines) - 2, 0)
    except OSError:
        return 0


def _git_commit(study: Study, message: str) -> None:
    paths = [str(study.rows_path), str(study.history_path)]
    add = subprocess.run(["git", "-C", str(study.data), "add", "--", *paths], capture_output=True, text=True)
    done = add.returncode == 0 and subprocess.run(
        ["git", "-C", str(study.data), "commit", "-q", "-m", message, "--", *paths], capture_output=True, text=True
    )
    if not done or done.returncode != 0:
        print(f"vsr_mj.study: warning: could not commit the data ({(add.stderr or '').strip() or 'git commit failed'})", flush=True)


def run(study: Study, jobs: int, commit: bool = False) -> int:
    """Run what the data lacks, `jobs` at a time; the number of runs that failed."""
    todo = study.lacking()
    total = len(study.jobs)
    print(
        f"study {study.spec.name}: {total - len(todo)}/{total} runs in {study.rows_path} on physics {study.physics}; {len(todo)} to run, {jobs} at a time",
        flush=True,
    )
    running: dict = {}  # job -> (process, started, log file)
    failed: list[str] = []
    last_status = 0.0

    def stop(*_):
        for p, *_ in running.values():
            p.terminate()
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, stop)
    try:
        while todo or running:
            while todo and len(running) < jobs:
                job = todo.pop(0)
                folder = study.folder(job)
                folder.mkdir(parents=True, exist_ok=True)
                log = open(folder.parent / f"seed{job.seed}.log", "ab")
                env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
                p = subprocess.Popen(
                    [sys.executable, "-m", "vsr_mj.main", *job.argv(folder)], stdout=log, stderr=subprocess.STDOUT, env=env
                )
                running[job] = (p, time.time(), log)
            time.sleep(POLL_S)
            for job in [j for j, (p, _, _) in running.items() if p.poll() is not None]:
                p, started, log = running.pop(job)
                log.close()
                folder = study.folder(job)
                if (folder / records.RESULT).exists():
                    row, hist = harvest(job, folder, study.digest(job), study.physics, study.code)
                    study.add(row, hist)
                    n = len(study.done())
                    print(
                        f"study {study.spec.name}: {job.label}: {row['status']}, {float(row['fitness_mm'] or 'nan'):.1f} mm in {duration(float(row['wall_s']))} ({n}/{total})",
                        flush=True,
                    )
                    if commit:
                        _git_commit(study, f"study {study.spec.name}: {job.label} ({n}/{total} runs, physics {study.physics})")
                else:
                    failed.append(f"{job.label} (exit {p.returncode}; its log: {folder.parent / f'seed{job.seed}.log'})")
                    print(f"study {study.spec.name}: {job.label} failed: exit {p.returncode}", flush=True)
            if time.time() - last_status >= STATUS_EVERY_S:
                last_status = time.time()
                print(status_line(study, todo, running, jobs), flush=True)
    except KeyboardInterrupt:
        for p, *_ in running.values():
            p.terminate()
        for p, _, log in running.values():
            p.wait()
            log.close()
        print(f"vsr_mj.study: stopped; the same command continues ({len(running)} runs resume from their last generation)", flush=True)
        return 130
    finally:
        signal.signal(signal.SIGTERM, old)
    for f in failed:
        print(f"vsr_mj.study: failed: {f}", file=sys.stderr, flush=True)
    print(f"study {study.spec.name}: {len(study.done())}/{total} runs in {study.rows_path}", flush=True)
    return len(failed)


def status_line(study: Study, todo: list[Job], running: dict, jobs: int) -> str:
    """Runs done / to do, each running run's generation, and the time left."""
    total, cost = len(study.jobs), study.cost_s()
    mean = float(np.mean(list(cost.values()))) if cost else None
    parts, left_running = [], 0.0
    for job, (_, started, _) in running.items():
        g, n_gen = _generation(study.folder(job)), study.n_gen(job)
        pace = (time.time() - started) / g * n_gen if g else cost.get(job.cell, mean or np.nan)
        left_running += max(pace - (time.time() - started), 0.0) if np.isfinite(pace) else np.nan
        parts.append(f"{job.label} gen {g}/{n_gen}")
        mean = mean or (pace if np.isfinite(pace) else None)
    left = sum(cost.get(j.cell, mean if mean else np.nan) for j in todo) + left_running
    eta = duration(left / max(jobs, 1)) if np.isfinite(left) else "?"
    done = total - len(todo) - len(running)
    return f"study {study.spec.name}: {done}/{total} done, running: {'; '.join(parts) or 'none'}; {len(todo)} to start; about {eta} left"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vsr_mj.study", description=__doc__.split("\n\n")[0])
    ap.add_argument("study", help="a shipped study (vsr_mj/studies/NAME.yaml: paper) or a study file")
    ap.add_argument("--jobs", type=int, default=None, help="runs at a time (default: the usable cores)")
    ap.add_argument("--data", type=Path, default=None, help="where the rows go (default: docs/data of the checkout, else ./study-data)")
    ap.add_argument("--runs", type=Path, default=None, help="the run folders (default: outputs/study/NAME)")
    ap.add_argument("--status", action="store_true", help="say what the data holds and lacks, and stop")
    ap.add_argument("--commit", action="store_true", help="git-commit the data files after every finished run")
    args = ap.parse_args(argv)
    from vsr_mj.system import cores

    try:
        spec = read_spec(args.study)
        data = args.data or (ROOT / "docs" / "data" if (ROOT / "docs" / "data").is_dir() else Path("study-data"))
        study = Study(spec, data, args.runs or Path("outputs") / "study" / spec.name)
        if args.status:
            lack = study.lacking()
            print(
                f"study {spec.name}: {len(study.jobs) - len(lack)}/{len(study.jobs)} runs on physics {study.physics} in {study.rows_path}"
            )
            for j in lack[:20]:
                print(f"  to run: {j.label}")
            if len(lack) > 20:
                print(f"  ... and {len(lack) - 20} more")
            return 0
        jobs = args.jobs or cores.usable_cores()
        if not 1 <= jobs <= 1024:
            raise ConfigError(f"--jobs: expected 1 to 1024, got {jobs}")
        return 1 if run(study, jobs, args.commit) else 0
    except (ConfigError, records.RecordError) as e:
        print(f"vsr_mj.study: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
