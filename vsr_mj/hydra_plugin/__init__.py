"""Hydra's entry to vsr_mj's launchers, shipped as the package `hydra_plugins.vsr_mj_launcher`:
Hydra takes launchers only from the `hydra_plugins` namespace. The launchers are
`vsr_mj.runs.launcher` (`processes`) and `vsr_mj.runs.slurm` (`slurm`, where submitit is installed)."""

from vsr_mj.runs.launcher import Processes


class ProcessLauncher(Processes):
    """`hydra/launcher=processes` (vsr_mj.runs.launcher.Processes)."""


try:
    from vsr_mj.runs.slurm import Slurm, SlurmConf
except ImportError:  # the `sweep` extra (submitit) is not installed: no `slurm` launcher
    pass
else:

    class SlurmLauncher(Slurm):
        """`hydra/launcher=slurm` (vsr_mj.runs.slurm.Slurm; its schema `SlurmConf`)."""

    __all__ = ["ProcessLauncher", "SlurmConf", "SlurmLauncher"]
