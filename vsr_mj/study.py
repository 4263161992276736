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
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.runs.cli import duration
from vsr_mj.runs.studies import (
    COLUMNS,
    HISTORY_COLUMNS,
    POLL_S,
    ROOT,
    STATUS_EVERY_S,
    Job,
    Spec,
    code_version,
    config_digest,
    harvest,
    physics_fingerprint,
    plan,
    read_rows,
    read_spec,
    row_key,
)
from vsr_mj.system import records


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
