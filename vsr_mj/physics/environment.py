"""Environments: gravity schedules g(k) for evolution and validation scenarios, as data.

A scenario is a list of terms whose sum is g_x(k); gravity is then
g(k) = (g_x(k), 0, -sqrt(|g|^2 - g_x(k)^2)), so its norm stays |g| (the paper's uneven surface).
Times are fractions of the evaluation (k / n_sim) and frequencies are cycles per evaluation, so a
schedule means the same at any timestep.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import Any

import numpy as np

from vsr_mj.config import ConfigError, check_scenario


def gx_schedule(terms: Sequence[Mapping[str, Any]], n_sim: int) -> np.ndarray:
    """g_x(k) for k = 0 .. n_sim - 1, the sum of `terms` (checked, every key filled: `config.GRAVITY_TERM`).

    Terms:
        constant: value.
        sin: amplitude * sin(2 pi cycles k / n_sim + phase).
        step: before while k <= at * n_sim, value after.
        ramp: from (k <= start n_sim) linearly to `to` (k >= end n_sim).
    """
    k = np.arange(n_sim, dtype=np.float64)
    u = k / n_sim
    gx = np.zeros(n_sim)
    for t in terms:
        kind = t["type"]
        if kind == "constant":
            gx += t["value"]
        elif kind == "sin":
            gx += t["amplitude"] * np.sin(2.0 * np.pi * t["cycles"] * u + t["phase"])
        elif kind == "step":
            gx += np.where(k > t["at"] * n_sim, t["value"], t["before"])
        else:  # ramp
            frac = np.clip((u - t["start"]) / (t["end"] - t["start"]), 0.0, 1.0)
            gx += t["from"] + frac * (t["to"] - t["from"])
    return gx


def gravity_schedule(terms: Sequence[Mapping[str, Any]], n_sim: int, norm: float = 9.8, *, key: str = "scenario") -> np.ndarray:
    """The gravity vector per control step, (n_sim, 3) m/s^2, with |g(k)| = norm.

    Args:
        terms: checked terms (`config.check_scenario`).

    Raises:
        ConfigError: naming `key` if |g_x| exceeds the norm.
    """
    if not norm > 0:
        raise ConfigError(f"env.gravity_norm: must be > 0, got {norm}")
    gx = gx_schedule(terms, n_sim)
    if np.abs(gx).max() > norm:
        raise ConfigError(f"{key}: |g_x| reaches {np.abs(gx).max():.3g}, more than |g| = {norm}")
    g = np.zeros((n_sim, 3))
    g[:, 0] = gx
    g[:, 2] = -np.sqrt(norm**2 - gx**2)
    return g


def scenario(
    scenarios: Mapping[str, Any], name: str, n_sim: int, norm: float = 9.8, terrains: Collection[str] = (), checked: bool = False
) -> np.ndarray:
    """Look up scenario `name` in the `scenarios` config and return its (n_sim, 3) schedule.

    The scenario's terms are checked here unless they come checked (`config.Checked.scenarios`).
    """
    if name not in scenarios:
        also = f", `env.terrains` {', '.join(sorted(terrains))}" if terrains else ""
        raise ConfigError(f"env: unknown scenario {name!r}; `scenarios` defines {', '.join(sorted(scenarios))}{also}")
    terms = scenarios[name] if checked else check_scenario(scenarios[name], f"scenarios.{name}")
    return gravity_schedule(terms, n_sim, norm, key=f"scenarios.{name}")
