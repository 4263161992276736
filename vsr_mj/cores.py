"""Cores: how many this process may use, and how many one job of a sweep is given."""

from __future__ import annotations

import os

from hydra.core.hydra_config import HydraConfig


def usable_cores() -> int:
    """The number of cores this process may run on (its CPU affinity, else os.cpu_count())."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def job_threads(cfg) -> int:
    """Batch threads for one run: `sim.nthread` if set, else the cores given to this job.

    The cores given to a job: its Slurm allocation (SLURM_CPUS_PER_TASK, which
    `hydra/launcher=submitit_slurm` sets from `hydra.launcher.cpus_per_task`); under
    `hydra/launcher=processes`, its share of this machine's usable cores (VSR_MJ_JOB_CORES, which
    the launcher sets); under `hydra/launcher=joblib`, this machine's usable cores divided by
    `n_jobs` (all cores by default, so one thread per job); under `submitit_local`, which starts every job at once,
    `hydra.launcher.cpus_per_task` or 1; otherwise all usable cores.

    Args:
        cfg: the run's config (its `sim.nthread` is read).

    Returns:
        The number of threads, >= 1.
    """
    if cfg.sim.nthread:
        return int(cfg.sim.nthread)
    cores = usable_cores()
    slurm = os.environ.get("SLURM_CPUS_PER_TASK")
    if slurm and slurm.isdigit():
        return max(1, min(int(slurm), cores))
    share = os.environ.get("VSR_MJ_JOB_CORES")  # a job of `hydra/launcher=processes` (vsr_mj.launcher)
    if share and share.isdigit() and int(share) >= 1:
        return min(int(share), cores)
    try:
        launcher = HydraConfig.get().launcher
        target = str(launcher.get("_target_", ""))
    except ValueError:  # no Hydra app running (a library call)
        return cores
    if "joblib" in target:
        n_jobs = int(launcher.get("n_jobs", -1))
        n_jobs = cores if n_jobs <= 0 else min(n_jobs, cores)
        return max(1, cores // n_jobs)
    if "submitit" in target and "Local" in target:
        return max(1, min(int(launcher.get("cpus_per_task") or 1), cores))
    return cores
