"""Hydra's entry to vsr_mj's launcher, shipped as the package `hydra_plugins.vsr_mj_launcher`:
Hydra takes launchers only from the `hydra_plugins` namespace. The launcher is `vsr_mj.runs.launcher`."""

from vsr_mj.runs.launcher import Processes


class ProcessLauncher(Processes):
    """`hydra/launcher=processes` (vsr_mj.runs.launcher.Processes)."""
