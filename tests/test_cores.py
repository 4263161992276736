"""Cores: the usable ones, and those a job is given under each launcher."""

import pytest
from omegaconf import OmegaConf

from vsr_mj.system import cores


@pytest.fixture
def eight_cores(monkeypatch):
    monkeypatch.setattr(cores.os, "sched_getaffinity", lambda pid: set(range(8)), raising=False)
    monkeypatch.delenv("SLURM_CPUS_PER_TASK", raising=False)
    monkeypatch.delenv("VSR_MJ_JOB_CORES", raising=False)


def _under(monkeypatch, launcher: dict):
    class Hydra:
        @staticmethod
        def get():
            return OmegaConf.create({"launcher": launcher})

    monkeypatch.setattr(cores, "HydraConfig", Hydra)


UNSET = OmegaConf.create({"sim": {"nthread": None}})


def test_usable_cores_are_the_affinity(eight_cores):
    assert cores.usable_cores() == 8


def test_nthread_defaults_to_the_jobs_cores(eight_cores, monkeypatch):
    assert cores.job_threads(UNSET) == 8  # no Hydra app: every usable core
    assert cores.job_threads(OmegaConf.create({"sim": {"nthread": 3}})) == 3
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "2")
    assert cores.job_threads(UNSET) == 2
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "64")
    assert cores.job_threads(UNSET) == 8  # never more than this machine lets it use
    monkeypatch.delenv("SLURM_CPUS_PER_TASK")
    monkeypatch.setenv("VSR_MJ_JOB_CORES", "4")  # a job of hydra/launcher=processes
    assert cores.job_threads(UNSET) == 4
    monkeypatch.setenv("VSR_MJ_JOB_CORES", "16")
    assert cores.job_threads(UNSET) == 8


@pytest.mark.parametrize(
    "launcher, threads",
    [
        ({"_target_": "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher", "n_jobs": -1}, 1),
        ({"_target_": "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher", "n_jobs": 2}, 4),
        ({"_target_": "hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher", "cpus_per_task": 3}, 3),
        ({"_target_": "hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher", "cpus_per_task": None}, 1),
        ({"_target_": "hydra._internal.core_plugins.basic_launcher.BasicLauncher"}, 8),
    ],
)
def test_a_sweep_jobs_share_of_the_cores(eight_cores, monkeypatch, launcher, threads):
    _under(monkeypatch, launcher)
    assert cores.job_threads(UNSET) == threads
