"""A Hydra app on the shipped configs that keeps the config each run or job is given (tests/test_cli.py).

`python -m hydra_probe` is `python -m vsr_mj.main` with a task that only records: `ONCE` chooses
whether its command line composes a run's config once (`vsr_mj.runs.cli.composed_once`, as the
CLI does) or as Hydra alone would."""

import contextlib

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

from vsr_mj import config
from vsr_mj.runs import cli, launcher

ONCE = True
calls: list[tuple[str, str]] = []  # (the config, Hydra's node) as YAML, per run or job


@hydra.main(version_base="1.3", config_path="pkg://vsr_mj.conf", config_name="config")
def app(cfg) -> None:
    calls.append((OmegaConf.to_yaml(cfg), OmegaConf.to_yaml(HydraConfig.get())))


def main() -> None:
    config.register()
    launcher.register()
    with cli.composed_once() if ONCE else contextlib.nullcontext():
        app()
