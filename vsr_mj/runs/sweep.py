"""Sweeps (`python -m vsr_mj.main -m ...`): one sweep per folder, and a bad job fails alone.

`SweepCallback` (registered in conf/config.yaml's `hydra.callbacks`) runs in the process that
launches the sweep. At the start it locks the sweep folder (`records.FolderLock`: a second
sweep over the same `hydra.sweep.dir` is refused before anything is written). A job that fails
(a bad value, a busy or finished run folder, a run where every evaluation diverged, a bug) does
not stop the others: `vsr_mj.main` records it with `job_failed` and returns. At the end the
callback prints the failed jobs, writes them to `failed_jobs.json` in the sweep folder and exits
with status 1 (2 where every failed job was a config or input mistake, as a run's); a sweep in which every job succeeded removes a `failed_jobs.json` of an earlier
attempt. Jobs write their failure records into the sweep folder, so this works with every
launcher whose jobs share it (basic, joblib, submitit on a shared file system).
"""

from __future__ import annotations

import contextlib
import shutil
import signal
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import OmegaConf

from vsr_mj.config import ConfigError, ExportConfig, MainConfig, check_known, check_launcher
from vsr_mj.runs.cli import EXIT_CONFIG, EXIT_FAILED, highest_to_make, remove_empty
from vsr_mj.system import records

FAILURES = ".vsr_mj-failures"  # one JSON per failed job, while the sweep runs
FAILED_JOBS = "failed_jobs.json"  # the list of failed jobs, at the end of a sweep with failures

_lock: records.FolderLock | None = None  # module-level: the callback itself is pickled to workers
_made: tuple[Path, Path] | None = None  # (the sweep folder, the highest folder made for it) where the callback made it


def job_failed(hc: Any, code: int, message: str) -> None:
    """Record that this sweep job failed (`hc`: its HydraConfig) and say so on stderr."""
    overrides = list(hc.overrides.task)
    print(f"vsr_mj.main: error: job {hc.job.num} ({' '.join(overrides)}): {message}", file=sys.stderr, flush=True)
    record_failure(Path(hc.sweep.dir), int(hc.job.num), overrides, Path(hc.runtime.output_dir), code, message)


def record_failure(sweep_dir: Path, job: int, overrides: list[str], folder: Path, code: int, message: str) -> None:
    """One failed job's record in the sweep folder, for `failed_jobs.json` at the end."""
    entry = {"job": int(job), "overrides": list(overrides), "dir": str(folder), "exit": int(code), "error": message}
    records.write_json(Path(sweep_dir) / FAILURES / f"{int(job):06d}.json", entry)


def sweep_status(failed: list[dict]) -> int:
    """A sweep's exit status given its failed jobs: 2 where every one was a config or input mistake (as a
    run's), else 1."""
    return EXIT_CONFIG if failed and all(f["exit"] == EXIT_CONFIG for f in failed) else EXIT_FAILED


def release() -> None:
    """A sweep refused before any job (by the callback or a launcher): the sweep folder's lock
    released, and the folders made for it removed where they are still empty."""
    global _lock, _made
    if _lock is not None:
        _lock.release()
        _lock = None
    if _made is not None:
        (_made[0] / "multirun.yaml").unlink(missing_ok=True)  # the sweeper's copy of the config, in a folder made for it
        remove_empty(*_made)
        _made = None


def write_failures(sweep_dir: Path) -> list[dict]:
    """At a sweep's end: `failed_jobs.json` from the jobs' failure records (or none, if none
    failed), the failures said on stderr, the records and the sweep's lock removed; the failures."""
    global _lock, _made
    _made = None  # the sweep ran: its folder stays
    sweep_dir = Path(sweep_dir)
    failed = failures(sweep_dir)
    try:
        if not failed:
            (sweep_dir / FAILED_JOBS).unlink(missing_ok=True)
            return failed
        records.write_json(sweep_dir / FAILED_JOBS, failed)
        lines = [f"  job {f['job']} ({' '.join(f['overrides'])}), exit {f['exit']}: {f['error']}" for f in failed]
        print(
            f"vsr_mj.main: {len(failed)} job(s) of the sweep failed (listed in {sweep_dir / FAILED_JOBS}):\n" + "\n".join(lines),
            file=sys.stderr,
            flush=True,
        )
        return failed
    finally:
        shutil.rmtree(sweep_dir / FAILURES, ignore_errors=True)
        if _lock is not None:
            _lock.release()
            _lock = None


def _first_that_does_not_compose(config: Any, config_name: str) -> tuple[str | None, int]:
    """Compose every job of a basic sweep before any runs; say which job does not (or None), and the
    exit status it is (1: Hydra's composition error, 2: a key no schema declares), as a run's.

    A job whose overrides do not compose (`morph=worm,snake`) would otherwise stop the sweep
    where Hydra's launcher comes to it, after the jobs before it and before those after it.
    Other sweepers (search spaces) are left to themselves.
    """
    if "BasicSweeper" not in str(config.hydra.sweeper.get("_target_", "")):
        return None, 0
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser

    params = config.hydra.sweeper.get("params") or {}  # an experiment's sweep, as BasicSweeper reads it
    arguments = [f"{k}={v}" for k, v in params.items()] + list(config.hydra.overrides.task)
    # Each job as the sweeper composes it to check it (with the sweep's own Hydra overrides, such as
    # the config folders of `hydra.searchpath=[file:///my/conf]`): `cli.composed_once` keeps it
    loader = GlobalHydra.instance().config_loader()
    parsed = OverridesParser.create().parse_overrides(arguments)
    jobs = [job for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]
    seen = set()
    for i, job in enumerate(jobs):
        shape = tuple(_shape(o) for o in job)  # seed=0..29 compose alike: one of them is enough
        if shape in seen:
            continue
        seen.add(shape)
        try:
            cfg = loader.load_sweep_config(master_config=config, sweep_overrides=list(job))
        except Exception as e:
            return f"job {i} ({' '.join(job)}) does not compose: {str(e).splitlines()[0]}", EXIT_FAILED
        try:  # a key no schema declares fails every job
            check_known(
                OmegaConf.masked_copy(cfg, [str(k) for k in cfg if k != "hydra"]), ExportConfig if config_name == "export" else MainConfig
            )
        except ConfigError as e:
            return f"job {i} ({' '.join(job)}): {e}", EXIT_CONFIG
    return None, 0


def _shape(override: str) -> str:
    """An override with a number replaced by its type: `seed=7` -> `seed=<int>`."""
    key, _, value = override.partition("=")
    for kind in (int, float):
        try:
            kind(value)
            return f"{key}=<{kind.__name__}>"
        except ValueError:
            pass
    return override


def descendants(pid: int) -> list[int]:
    """The processes below `pid` (Linux /proc; [] elsewhere), children before grandchildren."""
    parent = {}
    try:
        for p in Path("/proc").iterdir():
            if p.name.isdigit():
                try:
                    parent[int(p.name)] = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
                except (OSError, ValueError, IndexError):
                    pass
    except OSError:
        return []
    out, frontier = [], [pid]
    while frontier:
        frontier = [c for c, pp in parent.items() if pp in frontier]
        out += frontier
    return out


def running(pid: int) -> bool:
    """Whether `pid` still runs (Linux /proc): a zombie, dead but not yet reaped, does not."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _ignores_sigterm(pid: int) -> bool:
    """Whether `pid` ignores SIGTERM (its SigIgn mask in /proc), as multiprocessing's and loky's
    resource trackers do: waiting for it to stop on one is waiting in vain."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigIgn:"):
                return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    except (OSError, ValueError, IndexError):
        pass
    return False


def _stop_workers(signum: int, frame: Any) -> None:
    """SIGTERM to a sweep under Hydra's other local launchers (joblib, basic): stop every process
    it started (SIGTERM; SIGKILL to those still running 10 s later, or at once to those that ignore
    SIGTERM), say so in one line and exit 143, so that no worker is left behind and
    `resume=true` finishes the runs from their last generation."""
    import os
    import time

    workers = descendants(os.getpid())
    for pid in workers:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + 10.0
    stopping = [p for p in workers if not _ignores_sigterm(p)]
    while time.monotonic() < deadline and any(running(p) for p in stopping):  # the workers it has not reaped are zombies
        time.sleep(0.1)
    for pid in workers:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    print(
        f"vsr_mj.main: the sweep was stopped by SIGTERM ({len(workers)} worker process(es) stopped); the same command with "
        "resume=true finishes its runs",
        file=sys.stderr,
        flush=True,
    )
    if _lock is not None:
        _lock.release()
    os._exit(128 + signal.SIGTERM)


def failures(sweep_dir: Path) -> list[dict]:
    """The failure records of a sweep's jobs so far, by job number."""
    folder = Path(sweep_dir) / FAILURES
    return [records.read_json(p) for p in sorted(folder.glob("*.json"))] if folder.is_dir() else []


class SweepCallback(Callback):
    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        global _lock, _made
        sweep_dir = Path(config.hydra.sweep.dir)
        top = highest_to_make(sweep_dir)  # a sweep refused before its jobs removes up to it
        try:
            _lock = records.FolderLock(sweep_dir).acquire()
        except records.FolderRefused as e:
            print(f"vsr_mj.main: error: {e}", file=sys.stderr, flush=True)
            raise SystemExit(EXIT_CONFIG) from None
        _made = None if top is None else (sweep_dir, top)
        shutil.rmtree(sweep_dir / FAILURES, ignore_errors=True)
        problem, status = _first_that_does_not_compose(config, kwargs.get("config_name") or "config")
        launcher = config.hydra.launcher
        if not problem and "vsr_mj" in str(launcher.get("_target_", "")):
            try:
                check_launcher(launcher.get("n_jobs", -1), launcher.get("grace_s", 60.0))
            except ConfigError as e:
                problem, status = str(e), EXIT_CONFIG
        if problem:
            print(f"vsr_mj.main: error: {problem}; no job was run", file=sys.stderr, flush=True)
            release()
            raise SystemExit(status)
        if "vsr_mj" not in str(config.hydra.launcher.get("_target_", "")):  # `processes` handles its own
            signal.signal(signal.SIGTERM, _stop_workers)

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        failed = write_failures(Path(config.hydra.sweep.dir))
        if failed:
            raise SystemExit(sweep_status(failed))
