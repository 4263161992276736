"""`hydra/launcher=slurm`: submitit's Slurm launcher, with a failed job failing alone.

Hydra's `submitit_slurm` waits for the jobs' results in turn and raises at the first job that has
none: a job cancelled with `scancel`, killed at its time limit or by the OOM killer ends the whole
sweep with a traceback and no record of which job failed; and where `sacct` cannot answer (a
cluster without accounting) a cancelled job's state is never known, so the sweep waits until it is
killed. This launcher takes the same options (`partition`, `cpus_per_task`, `mem_gb`,
`timeout_min`, `array_parallelism`, ...: `hydra_plugins.hydra_submitit_launcher.config`) and
changes three things:

- Each job's end is judged on its own: it has ended when its result file exists, or when Slurm
  says so (`sacct` through submitit, else `squeue`: a job `squeue` no longer lists, or lists in a
  final state, has ended). A job that ended without a result is recorded as failed
  (`failed_jobs.json`, with its Slurm state), the others run on, and the same command with
  `resume=true` completes it (`vsr_mj.runs.sweep`).
- A job that reaches its time limit is requeued by submitit (up to `max_num_timeout` times,
  3 here, 0 in submitit's own) with `resume=true` among its overrides: it continues from the last
  generation its run folder's checkpoint holds, not from zero.
- The sweep folder's `multirun.yaml` is written as the other launchers write it.
"""

from __future__ import annotations

import dataclasses
import logging
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus
from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf, SlurmQueueConf
from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher
from omegaconf import OmegaConf

from vsr_mj.runs import launcher, sweep
from vsr_mj.runs.cli import EXIT_FAILED
from vsr_mj.system import records

log = logging.getLogger(__name__)

POLL_S = 2.0  # how often the jobs' ends are looked for
RESULT_GRACE_S = 30.0  # how long a COMPLETED job's result file may take to appear
# Slurm's states in which a job has ended for good (`squeue --states`); a requeued job passes
# through PENDING again, so TIMEOUT alone is not final where submitit requeues it.
FINAL = {"COMPLETED", "CANCELLED", "FAILED", "NODE_FAIL", "OUT_OF_MEMORY", "BOOT_FAIL", "DEADLINE", "PREEMPTED", "SPECIAL_EXIT"}


@dataclasses.dataclass
class SlurmConf(SlurmQueueConf):
    """`hydra/launcher=slurm`: submitit's options; a job at its time limit is requeued up to 3 times."""

    _target_: str = "hydra_plugins.vsr_mj_launcher.SlurmLauncher"
    max_num_timeout: int = 3


def with_resume(overrides: Sequence[str]) -> list[str]:
    """A job's overrides with `resume=true` (what a requeued job runs: it continues its run folder)."""
    return [o for o in overrides if not o.startswith(("resume=", "+resume=", "++resume="))] + ["resume=true"]


def squeue_states(job_ids: Sequence[str]) -> dict[str, str] | None:
    """Each listed job's state as `squeue` has it (one line per array element), or None where
    squeue does not answer. A job that has ended long enough ago is not listed."""
    try:
        res = subprocess.run(
            ["squeue", "--noheader", "--array", "--states=all", "--format=%i %T", "--jobs", ",".join(job_ids)],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    if res.returncode != 0 and "Invalid job id" not in res.stderr:
        return None
    out = {}
    for line in res.stdout.splitlines():
        parts = line.split()
        if len(parts) == 2:
            out[parts[0]] = parts[1]
    return out


class Slurm(SlurmLauncher):
    """The launcher (Hydra takes it as `hydra_plugins.vsr_mj_launcher.SlurmLauncher`)."""

    def checkpoint(self, *args: Any, **kwargs: Any) -> Any:
        """At the time limit (submitit's signal): the same job again, with `resume=true`."""
        import submitit

        overrides, *rest = args
        return submitit.helpers.DelayedSubmission(self, with_resume(overrides), *rest, **kwargs)

    def _executor(self) -> Any:
        import submitit

        params = dict(self.params)
        folder, max_timeouts = params.pop("submitit_folder"), params.pop("max_num_timeout")
        executor = submitit.AutoExecutor(folder=folder, cluster="slurm", slurm_max_num_timeout=max_timeouts)
        common = set(OmegaConf.structured(BaseQueueConf).keys())  # the options without the "slurm_" prefix
        executor.update_parameters(**{k if k in common else f"slurm_{k}": v for k, v in params.items()})
        return executor

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        assert self.config is not None and self.hydra_context is not None
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        jobs = launcher.jobs(self.config, self.hydra_context, job_overrides, initial_job_idx)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        records.write_text(sweep_dir / "multirun.yaml", OmegaConf.to_yaml(self.config))
        executor = self._executor()
        state = Singleton.get_state()
        args = [(j.overrides, "hydra.sweep.dir", j.num, f"job_id_for_{j.num}", state) for j in jobs]
        submitted = executor.map_array(self, *zip(*args))
        log.info("Submitted %d jobs to Slurm (%s), sweep folder %s", len(jobs), submitted[0].job_id.split("_")[0], sweep_dir)
        for j, s in zip(jobs, submitted):
            log.info("\t#%d (Slurm job %s): %s", j.num, s.job_id, " ".join(j.overrides))
        ended = wait(submitted)
        out = []
        for j, s in zip(jobs, submitted):
            if s.paths.result_pickle.exists():
                try:
                    out.append(s.results()[0])
                    continue
                except Exception as e:  # noqa: BLE001  (the job's own error: recorded below)
                    why = f"Slurm job {s.job_id} failed: {str(e).strip().splitlines()[-1]}"
            else:
                why = f"Slurm job {s.job_id} ended {ended.get(s.job_id, 'UNKNOWN')} without a result (scancel, its time limit, or the OOM killer?)"
            log.error("job %d: %s", j.num, why)
            sweep.record_failure(sweep_dir, j.num, j.overrides, j.folder, EXIT_FAILED, why)
            out.append(JobReturn(overrides=j.overrides, working_dir=str(j.folder), task_name="main", status=JobStatus.COMPLETED))
        return out


def wait(submitted: Sequence[Any], poll_s: float = POLL_S) -> dict[str, str]:
    """Until every job has ended: its result file, or a final state from sacct (submitit) or squeue.
    A job squeue lists as pending or running has not ended, whatever sacct says (a requeued job).

    Returns:
        job id -> the state it ended in ("RESULT" where its result file was written).
    """
    ended: dict[str, str] = {}
    completed_at: dict[str, float] = {}  # a job Slurm calls COMPLETED whose result file is not visible yet
    while len(ended) < len(submitted):
        waiting = [s for s in submitted if s.job_id not in ended]
        listed = squeue_states([s.job_id for s in waiting])
        for s in waiting:
            if s.paths.result_pickle.exists():
                ended[s.job_id] = "RESULT"
                continue
            live = listed.get(s.job_id) if listed is not None else None
            if live is not None and live.split()[0] not in FINAL:
                continue  # squeue has it pending or running: a requeued job's sacct may still say how its last run ended
            state = str(s.state).split()[0] if s.state else "UNKNOWN"  # sacct's, through submitit
            if state not in FINAL and listed is not None:
                state = live.split()[0] if live is not None else "ENDED"  # squeue: no longer running
            if state == "COMPLETED" and time.monotonic() - completed_at.setdefault(s.job_id, time.monotonic()) < RESULT_GRACE_S:
                continue  # a shared file system may show the result file a little after Slurm's state
            if state in FINAL or state == "ENDED":
                ended[s.job_id] = state
        if len(ended) < len(submitted):
            time.sleep(poll_s)
    return ended
