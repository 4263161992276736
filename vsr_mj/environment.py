"""Environments: gravity schedules g(k) for evolution and validation scenarios, as data.

A scenario is a list of terms whose sum is g_x(k); gravity is then
g(k) = (g_x(k), 0, -sqrt(|g|^2 - g_x(k)^2)), so its norm stays |g| (the paper's uneven surface).
Times are fractions of the evaluation (k / n_sim) and frequencies are cycles per evaluation, so a
schedule means the same at any timestep.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from vsr_mj.config import ConfigError

_TERMS = {
    "constant": {"value"},
    "sin": {"amplitude", "cycles", "phase"},
    "step": {"at", "value", "before"},
    "ramp": {"start", "end", "from", "to"},
}


def gx_schedule(terms: Sequence[Mapping[str, Any]], n_sim: int, *, key: str = "scenario") -> np.ndarray:
    """g_x(k) for k = 0 .. n_sim - 1, the sum of `terms`.

    Terms:
        constant: value.
        sin: amplitude * sin(2 pi cycles k / n_sim + phase).
        step: before (default 0) while k <= at * n_sim, value after.
        ramp: from (k <= start n_sim) linearly to `to` (k >= end n_sim).

    Raises:
        ConfigError: naming `key[i]` for an unknown type or key.
    """
    k = np.arange(n_sim, dtype=np.float64)
    u = k / n_sim
    gx = np.zeros(n_sim)
    if isinstance(terms, (str, bytes)) or not isinstance(terms, Sequence):
        raise ConfigError(f"{key}: a scenario is a list of terms, got {terms!r}")
    for i, term in enumerate(terms):
        term = dict(term)
        kind = term.pop("type", None)
        if kind not in _TERMS:
            raise ConfigError(f"{key}[{i}].type: unknown term type {kind!r}; choose one of {', '.join(_TERMS)}")
        extra = set(term) - _TERMS[kind]
        if extra:
            raise ConfigError(f"{key}[{i}]: unknown keys {sorted(extra)} for a {kind} term (allowed: {sorted(_TERMS[kind])})")
        try:
            t = {name: float(v) for name, v in term.items()}
        except (TypeError, ValueError):
            raise ConfigError(f"{key}[{i}]: term values must be numbers, got {term}") from None
        bad = [name for name, v in t.items() if not math.isfinite(v)]
        if bad:
            raise ConfigError(f"{key}[{i}].{bad[0]}: must be a finite number, got {t[bad[0]]!r}")
        if kind == "constant":
            gx += t.get("value", 0.0)
        elif kind == "sin":
            gx += t.get("amplitude", 1.0) * np.sin(2.0 * np.pi * t.get("cycles", 1.0) * u + t.get("phase", 0.0))
        elif kind == "step":
            gx += np.where(k > t.get("at", 0.5) * n_sim, t.get("value", 0.0), t.get("before", 0.0))
        else:
            start, end = t.get("start", 0.0), t.get("end", 1.0)
            if not end > start:
                raise ConfigError(f"{key}[{i}]: a ramp needs end > start, got start={start}, end={end}")
            frac = np.clip((u - start) / (end - start), 0.0, 1.0)
            gx += t.get("from", 0.0) + frac * (t.get("to", 0.0) - t.get("from", 0.0))
    return gx


def gravity_schedule(terms: Sequence[Mapping[str, Any]], n_sim: int, norm: float = 9.8, *, key: str = "scenario") -> np.ndarray:
    """The gravity vector per control step, (n_sim, 3) m/s^2, with |g(k)| = norm."""
    if not norm > 0:
        raise ConfigError(f"env.gravity_norm: must be > 0, got {norm}")
    gx = gx_schedule(terms, n_sim, key=key)
    if np.abs(gx).max() > norm:
        raise ConfigError(f"{key}: |g_x| reaches {np.abs(gx).max():.3g}, more than |g| = {norm}")
    g = np.zeros((n_sim, 3))
    g[:, 0] = gx
    g[:, 2] = -np.sqrt(norm**2 - gx**2)
    return g


def scenario(scenarios: Mapping[str, Any], name: str, n_sim: int, norm: float = 9.8, terrains: Mapping[str, Any] = ()) -> np.ndarray:
    """Look up scenario `name` in the `scenarios` config and return its (n_sim, 3) schedule."""
    if name not in scenarios:
        also = f", `env.terrains` {', '.join(sorted(terrains))}" if terrains else ""
        raise ConfigError(f"env: unknown scenario {name!r}; `scenarios` defines {', '.join(sorted(scenarios))}{also}")
    return gravity_schedule(scenarios[name], n_sim, norm, key=f"scenarios.{name}")
