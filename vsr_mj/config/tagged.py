"""Tagged mappings: the config's `{type: ..., <params>}` values (terrains, gravity terms), each type's parameters and their ranges."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any, cast

from omegaconf import DictConfig, ListConfig, OmegaConf

from vsr_mj.config.checks import (
    ConfigError,
    Range,
    check_choice,
    is_finite_number,
    is_integer,
)


# ---------------------------------------------------------------- tagged mappings
@dataclasses.dataclass(frozen=True)
class Param:
    """One numeric key of a tagged mapping: its default (None: required), range and integrality."""

    default: float | None = None
    range: Range = Range()
    integer: bool = False


def param(default: float | None = None, *, integer: bool = False, gt=None, ge=None, lt=None, le=None) -> Param:
    """A `Param`, declared like `num`."""
    return Param(default, Range(gt, ge, lt, le), integer)


@dataclasses.dataclass(frozen=True)
class Tagged:
    """The schema of a mapping whose `type` picks its keys: terrains and gravity terms.

    Attributes:
        noun: what one mapping is, for errors ("terrain", "term").
        kinds: type -> {key: Param}.
        common: keys every kind takes besides its own (not `none`).
        none: the type that means "nothing" (checked to None, its keys ignored), or None.
        rules: type -> a check across keys, `values -> error text or None`.
    """

    noun: str
    kinds: dict[str, dict[str, Param]]
    common: dict[str, Param] = dataclasses.field(default_factory=dict)
    none: str | None = None
    rules: dict[str, Any] = dataclasses.field(default_factory=dict)

    def check(self, spec: Any, key: str) -> dict | None:
        """`spec` as a plain dict with its `type` first and every default filled in (None for `none`).

        Integer keys come back as ints, the others as floats.

        Raises:
            ConfigError: naming `key.<field>` for an unknown type or key, a missing or non-finite
                value, or one out of its range.
        """
        if isinstance(spec, DictConfig):
            spec = OmegaConf.to_container(spec, resolve=True)
        if not isinstance(spec, Mapping):
            raise ConfigError(f"{key}: a {self.noun} is a mapping with a `type` ({', '.join(self.kinds)}), got {spec!r}")
        spec = dict(spec)
        kind = check_choice(f"{key}.type", spec.pop("type", None), tuple(self.kinds))
        if kind == self.none:
            return None
        allowed = {**self.kinds[kind], **self.common}
        extra = sorted(set(spec) - set(allowed), key=str)
        if extra:
            raise ConfigError(f"{key}: unknown key {extra[0]!r} for a {kind} {self.noun} (allowed: {', '.join(sorted(allowed))})")
        out: dict[str, Any] = {"type": kind}
        for name, p in allowed.items():
            v = spec.get(name, p.default)
            if v is None:
                raise ConfigError(f"{key}.{name}: a {kind} {self.noun} needs it")
            if not is_finite_number(v):
                raise ConfigError(f"{key}.{name}: must be a finite number, got {v!r}")
            if p.integer and not is_integer(v, integral_float=True):
                raise ConfigError(f"{key}.{name}: must be an integer, got {v!r}")
            why = p.range.violated(v)
            if why:
                raise ConfigError(f"{key}.{name}: {why}, got {v!r}")
            out[name] = int(v) if p.integer else float(v)
        rule = self.rules.get(kind)
        why = rule(out) if rule else None
        if why:
            raise ConfigError(f"{key}: {why}")
        return out


# The ground (vsr_mj/physics/terrain.py): lengths in voxel sides.
TERRAIN = Tagged(
    noun="terrain",
    kinds={
        "flat": {},
        "hilly": {"height": param(ge=0.0), "wavelength": param(gt=0.0), "seed": param(0, integer=True, ge=0)},
        "steppy": {"height": param(ge=0.0), "width": param(gt=0.0), "seed": param(0, integer=True, ge=0)},
        "slope": {"angle": param(ge=-60.0, le=60.0)},
    },
    common={
        "start": param(2.0, ge=-1e3, le=1e3),
        "length": param(150.0, gt=0.0, le=1e4),
        "resolution": param(4, integer=True, ge=1, le=16),
    },
    none="flat",
)

# The terms of a gravity scenario (vsr_mj/physics/environment.py): times in fractions of the evaluation.
GRAVITY_TERM = Tagged(
    noun="term",
    kinds={
        "constant": {"value": param(0.0)},
        "sin": {"amplitude": param(1.0), "cycles": param(1.0), "phase": param(0.0)},
        "step": {"at": param(0.5), "value": param(0.0), "before": param(0.0)},
        "ramp": {"start": param(0.0), "end": param(1.0), "from": param(0.0), "to": param(0.0)},
    },
    rules={"ramp": lambda t: None if t["end"] > t["start"] else f"a ramp needs end > start, got start={t['start']}, end={t['end']}"},
)


def check_terrain(spec: Any, key: str) -> dict | None:
    """A terrain mapping with its defaults filled in, or None for none (`null` or `type: flat`)."""
    return None if spec is None else TERRAIN.check(spec, key)


def check_scenario(terms: Any, key: str) -> list[dict]:
    """A gravity scenario (a list of terms), each term with its defaults filled in."""
    if isinstance(terms, ListConfig):
        terms = OmegaConf.to_container(terms, resolve=True)
    if isinstance(terms, (str, bytes)) or not isinstance(terms, Sequence):
        raise ConfigError(f"{key}: a scenario is a list of terms, got {terms!r}")
    # GRAVITY_TERM has no `none` type, so check() never returns None here.
    return [cast(dict, GRAVITY_TERM.check(t, f"{key}[{i}]")) for i, t in enumerate(terms)]
