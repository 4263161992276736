"""`hydra/launcher=processes`: a local sweep, each job a `python -m vsr_mj.main` process of its own.

Up to `n_jobs` jobs run at a time (default: one per usable core), each given its share of the
cores (`VSR_MJ_JOB_CORES`, read by `vsr_mj.system.cores.job_threads`). Because a job is a process of
its own and the launcher only watches them:

- a job that is killed (`kill -9`, the OOM killer) or fails fails alone: the others run on, the
  queued ones start, and the sweep ends with `failed_jobs.json` and exit 1 (`vsr_mj.runs.sweep`);
- SIGTERM or SIGINT to the sweep (Slurm's `scancel` and time limit, Ctrl-C) stops it: every
  running job is sent SIGTERM (and SIGKILL after `grace_s`), no queued job starts, the stopped
  and unstarted jobs are listed in `failed_jobs.json`, and the sweep exits 128 + the signal;
  the same command with `resume=true` finishes the rest;
- two jobs that would write one folder are refused before any starts (exit 2).

A job's stderr and stdout go to the sweep's line by line, each line whole and prefixed with its
job's number, `[job 3] ` (the number of Hydra's `#3 : overrides` line at the sweep's start), so the
progress and log lines of parallel jobs can be told apart; its last error line is its failure's
message. Jobs run in single-run mode (`hydra.mode=RUN`, `hydra.run.dir` = the job's sweep folder),
so a job's records are those of the same run started alone.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import JobReturn, JobStatus, configure_log, filter_overrides, setup_globals
from hydra.plugins.launcher import Launcher
from omegaconf import OmegaConf, open_dict

from vsr_mj.config import check_launcher
from vsr_mj.runs import sweep
from vsr_mj.runs.cli import EXIT_CONFIG, config_flags
from vsr_mj.system import records
from vsr_mj.system.cores import usable_cores

log = logging.getLogger(__name__)

CORES_ENV = "VSR_MJ_JOB_CORES"  # the cores one job of a `processes` sweep is given


@dataclasses.dataclass
class Job:
    num: int
    overrides: list[str]
    folder: Path
    process: subprocess.Popen | None = None
    tail: collections.deque = dataclasses.field(default_factory=lambda: collections.deque(maxlen=20))
    readers: list[threading.Thread] = dataclasses.field(default_factory=list)  # its stderr's and stdout's


def _config_args(argv: Sequence[str]) -> list[str]:
    """The config-location flags of this process's command line, for its jobs' command lines."""
    return [f"{flag}={value}" for flag, value in config_flags(list(argv))]


_WRITING = threading.Lock()  # one forwarded line at a time: the jobs' readers share our stdout and stderr


def _forward(job: Job, stream: str = "stderr") -> None:
    """Copy a job's `stream` ("stderr" or "stdout") to ours, line by line, each prefixed `[job N] `;
    of its stderr, keep its last lines (`_why`)."""
    assert job.process is not None
    source = getattr(job.process, stream)
    assert source is not None
    for line in source:
        line = line.rstrip("\n")
        if stream == "stderr":
            job.tail.append(line)
        with _WRITING:
            out = getattr(sys, stream)
            out.write(f"[job {job.num}] {line}\n")
            out.flush()


def _start(job: Job, cmd: list[str], env: dict) -> None:
    """Start `job` as `cmd`, its stdout and stderr forwarded by a thread each."""
    job.process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    job.readers = [threading.Thread(target=_forward, args=(job, s), daemon=True) for s in ("stderr", "stdout")]
    for r in job.readers:
        r.start()


def _join(job: Job) -> None:
    for r in job.readers:
        r.join()


def _why(job: Job, code: int) -> str:
    """A failed job's message: its last error line, or the signal that killed it."""
    if code < 0:
        name = signal.Signals(-code).name
        return f"killed by {name}" + (" (out of memory? the OOM killer sends SIGKILL)" if name == "SIGKILL" else "")
    errors = [x.split("error: ", 1)[1] for x in job.tail if "error: " in x]
    return (errors or list(job.tail) or [f"exit {code}"])[-1]


def jobs(config: Any, hydra_context: Any, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> list[Job]:
    """Each job's number, overrides and folder (the sweep folder / its `hydra.sweep.subdir`)."""
    sweep_dir = Path(str(config.hydra.sweep.dir))
    out = []
    for i, overrides in enumerate(job_overrides):
        num = initial_job_idx + i
        cfg = hydra_context.config_loader.load_sweep_config(config, list(overrides))
        with open_dict(cfg):
            cfg.hydra.job.id = num
            cfg.hydra.job.num = num
        HydraConfig.instance().set_config(cfg)
        out.append(Job(num, list(overrides), sweep_dir / str(cfg.hydra.sweep.subdir)))
    HydraConfig.instance().set_config(config)
    return out


def register() -> None:
    """Make `hydra/launcher=processes` launchable (its schema is `config.ProcessesConf`, stored by
    `config.register`), and `hydra/launcher=slurm` where submitit is installed (its schema is
    `vsr_mj.runs.slurm.SlurmConf`): Hydra's plugin scan does not see an editable install's packages."""
    from hydra.core.config_store import ConfigStore
    from hydra.core.plugins import Plugins
    from hydra_plugins import vsr_mj_launcher

    Plugins.instance().register(vsr_mj_launcher.ProcessLauncher)
    if hasattr(vsr_mj_launcher, "SlurmLauncher"):
        Plugins.instance().register(vsr_mj_launcher.SlurmLauncher)
        ConfigStore.instance().store(group="hydra/launcher", name="slurm", node=vsr_mj_launcher.SlurmConf, provider="vsr_mj")


class Processes(Launcher):
    """The launcher (Hydra takes it as `hydra_plugins.vsr_mj_launcher.ProcessLauncher`)."""

    def __init__(self, n_jobs: int = -1, grace_s: float = 60.0) -> None:
        check_launcher(n_jobs, grace_s)
        self.n_jobs, self.grace_s = int(n_jobs), float(grace_s)
        self.config: Any = None
        self.hydra_context: Any = None

    def setup(self, *, hydra_context: Any, task_function: Any, config: Any) -> None:
        self.config, self.hydra_context = config, hydra_context

    def jobs(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> list[Job]:
        return jobs(self.config, self.hydra_context, job_overrides, initial_job_idx)

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        setup_globals()
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        jobs = self.jobs(job_overrides, initial_job_idx)
        seen: dict[Path, Job] = {}
        for j in jobs:
            other = seen.setdefault(j.folder.resolve(), j)
            if other is not j:
                print(
                    f"vsr_mj.main: error: jobs {other.num} ({' '.join(other.overrides)}) and {j.num} ({' '.join(j.overrides)}) "
                    f"would both write {j.folder}; make hydra.sweep.subdir tell them apart (the default names morph, env, "
                    "controller and seed); no job was run",
                    file=sys.stderr,
                    flush=True,
                )
                sweep.release()
                raise SystemExit(EXIT_CONFIG)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        records.write_text(sweep_dir / "multirun.yaml", OmegaConf.to_yaml(self.config))
        cores = usable_cores()
        n = max(1, min(cores if self.n_jobs <= 0 else self.n_jobs, len(jobs)))
        env = dict(os.environ, **{CORES_ENV: str(max(1, cores // n))})
        prefix = [sys.executable, "-m", "vsr_mj.main", *_config_args(sys.argv[1:])]
        log.info("Launching %d jobs, %d at a time, each a process of its own", len(jobs), n)
        for j in jobs:
            log.info("\t#%d : %s", j.num, " ".join(filter_overrides(j.overrides)))
        stop: list[int] = []
        handlers = {s: signal.signal(s, lambda signum, frame: stop.append(signum)) for s in (signal.SIGTERM, signal.SIGINT)}
        running: list[Job] = []  # started jobs: each has its process
        pending, codes = collections.deque(jobs), {}
        try:
            while (pending or running) and not stop:
                while pending and len(running) < n and not stop:
                    j = pending.popleft()
                    cmd = [*prefix, *j.overrides, "hydra.mode=RUN", f"hydra.run.dir={j.folder}"]
                    _start(j, cmd, env)
                    running.append(j)
                for j in list(running):
                    assert j.process is not None  # started
                    if j.process.poll() is not None:
                        _join(j)
                        codes[j.num] = j.process.returncode
                        running.remove(j)
                        if j.process.returncode:
                            sweep.record_failure(
                                sweep_dir, j.num, j.overrides, j.folder, j.process.returncode, _why(j, j.process.returncode)
                            )
                time.sleep(0.05)
            if stop:
                self._stop(sweep_dir, running, pending, codes, signal.Signals(stop[0]))
        finally:
            for s, h in handlers.items():
                signal.signal(s, h)
        return [
            JobReturn(
                overrides=j.overrides, working_dir=str(j.folder), task_name="main", status=JobStatus.COMPLETED, _return_value=codes[j.num]
            )
            for j in jobs
        ]

    def _stop(self, sweep_dir: Path, running: list[Job], pending: collections.deque, codes: dict, sig: signal.Signals) -> None:
        """SIGTERM to every running job (SIGKILL after `grace_s`); list what did not finish; exit 128 + sig."""
        for j in running:
            assert j.process is not None  # started
            j.process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + self.grace_s
        for j in running:
            assert j.process is not None  # started
            try:
                j.process.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                j.process.kill()
                j.process.wait()
            _join(j)
            sweep.record_failure(sweep_dir, j.num, j.overrides, j.folder, 128 + sig, f"stopped by {sig.name}")
        for j in pending:
            sweep.record_failure(sweep_dir, j.num, j.overrides, j.folder, 128 + sig, f"not started: the sweep was stopped by {sig.name}")
        done = len(codes)
        print(
            f"vsr_mj.main: the sweep was stopped by {sig.name}: {done} job(s) ended, {len(running)} stopped, {len(pending)} not started; "
            "the same command with resume=true finishes them",
            file=sys.stderr,
            flush=True,
        )
        sweep.write_failures(sweep_dir)
        raise SystemExit(128 + sig)
