"""The machine: how many cores this process may use, how many one job of a sweep is given, and
whether what a config sizes (a population, a vector env) fits in its memory."""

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
    share = os.environ.get("VSR_MJ_JOB_CORES")  # a job of `hydra/launcher=processes` (vsr_mj.runs.launcher)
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


def available_memory() -> int | None:
    """The memory this machine has available now (MemAvailable of /proc/meminfo, bytes); None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _size(n: float) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.0f} MiB"


def check_memory(need: int, what: str, change: str) -> None:
    """ConfigError, before anything is allocated, if `need` bytes (`what`) exceed 80 % of the available memory.

    Args:
        need: the estimated bytes.
        what: what needs them, e.g. "ea.n_pop = 1000000: 1,000,001 simulations of this 4-voxel robot".
        change: what to change, e.g. "lower ea.n_pop".
    """
    from vsr_mj.config import ConfigError

    avail = available_memory()
    if avail is not None and need > 0.8 * avail:
        raise ConfigError(f"{what} need about {_size(need)}, more than 80 % of the {_size(avail)} this machine has available: {change}")
