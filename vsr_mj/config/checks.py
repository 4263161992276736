"""The ground of the config: its errors, the vocabularies and limits, and the checks of one value (a number's range, a choice, a name), with the one error format that names the key."""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import numbers
import re
import typing
from collections.abc import Collection
from pathlib import Path
from typing import Any

CONF_DIR = Path(str(importlib.resources.files("vsr_mj.conf")))  # conf/ in a checkout; inside the wheel


class ConfigError(ValueError):
    """A config value is impossible; the message names the key, the value and what would be right."""


class MorphologyError(ConfigError):
    """A morphology is impossible; the message names the config key and what is wrong."""


MAX_PIXELS = 8192  # the largest render width or height

# The vocabularies of the string keys (`choice` fields); vsr_mj/physics/arena.py maps the `sim` ones to
# MuJoCo's enums by name (`integrator: rk4` -> mjINT_RK4).
BOND_LAYOUTS = ("x8", "beam", "beam13", "kernel")
BOND_DAMPERS = ("strain_rate", "length_rate")
BOND_FRAMES = ("switching", "small_angle")
GLOBAL_DAMPING_MODELS = ("kernel", "viscosity")
FLOORS = ("centre", "mujoco")
FLOOR_DEPTHS = ("commanded", "measured", "rest")
EA_NAMES = ("afpo", "cmaes")  # ea.name: conf/ea/<name>.yaml
COMMAND_ACTS = ("next_step", "same_step")
# A voxel's least mass and inertia: MuJoCo refuses bodies below mjMINVAL (1e-15); these keep 1000x clear of it.
MIN_VOXEL_MASS_KG = 1e-9
MIN_VOXEL_INERTIA = 1e-12
MAX_VOXEL_MASS_KG = 1e12  # and no more than this (a 10 m voxel of this density is 1e9 kg)
COLLISION_SHAPES = ("box", "sphere")
# Bodies: their bounds, and bodies from a genome (`vsr_mj.body.bodies`, `vsr_mj.search.codesign`).
MAX_VOXELS = 512  # a robot bigger than this is almost surely a config mistake
MAX_EXTENT = 32  # voxels along any axis
ENCODINGS = ("direct", "cppn")  # morph.encoding
FITS_ANY_BODY = ("nonsensing", "distributed")  # the controllers an evolved body takes
DEFAULT_GRID = (5, 1, 4)  # morph.grid when not given: side-view bodies like the paper's, up to 20 voxels
MAX_HIDDEN = 64  # CPPN hidden units; more is almost surely a config mistake
INTEGRATORS = ("euler", "implicit", "implicitfast", "rk4", "discrete")
SOLVERS = ("newton", "cg", "pgs")
CONES = ("pyramidal", "elliptic")
JACOBIANS = ("auto", "dense", "sparse")


@dataclasses.dataclass(frozen=True)
class Range:
    """The values a numeric key may take; every numeric key must also be finite."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None

    def violated(self, v: float) -> str | None:
        """What `v` breaks ("must be > 0"), or None."""
        for bound, op, ok in (
            (self.gt, ">", lambda b: v > b),
            (self.ge, ">=", lambda b: v >= b),
            (self.lt, "<", lambda b: v < b),
            (self.le, "<=", lambda b: v <= b),
        ):
            if bound is not None and not ok(bound):
                return f"must be {op} {bound:g}"
        return None


def num(default: Any, *, gt=None, ge=None, lt=None, le=None):
    """A numeric schema field with its range (checked by `validate`, with finiteness)."""
    return dataclasses.field(default=default, metadata={"range": Range(gt, ge, lt, le)})


def choice(default: str, options: tuple[str, ...]):
    """A string schema field that takes one of `options` (checked by `validate`)."""
    return dataclasses.field(default=default, metadata={"choices": tuple(options)})


def check_choice(key: str, value: Any, options: tuple[str, ...]) -> str:
    """`value` if it is one of `options`; the one error format of every vocabulary."""
    if value not in options:
        raise ConfigError(f"{key}: {value!r} is not one of {', '.join(options)}")
    return value


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")


def check_name(key: str, value: Any) -> str:
    """`value` if it is a safe name (letters, digits, `_.+-`, no path separators, no `..`).

    Names become file names (`video_<scenario>.mp4`) and report cells, and records may come
    from someone else: a name like `../../x` must never reach a path.
    """
    if not isinstance(value, str) or not _NAME.fullmatch(value) or ".." in value:
        raise ConfigError(f"{key}: {value!r} is not a valid name (letters, digits and _.+- only, starting with a letter or digit)")
    return value


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def is_finite_number(v: Any) -> bool:
    """A finite int or float (not a bool, not None, not a string)."""
    return _is_number(v) and math.isfinite(v)


def is_integer(v: Any, *, integral_float: bool = False) -> bool:
    """An int (not a bool); with `integral_float`, a finite float without a fractional part (2.0) too.

    The one spelling of "is an integer": records ask for ints, configs and bodies written by hand
    may say 2.0.
    """
    if isinstance(v, numbers.Integral) and not isinstance(v, bool):  # int, numpy's integers
        return True
    return integral_float and isinstance(v, float) and math.isfinite(v) and v == int(v)


def validate(cfg: Any, schema: type, prefix: str = "", skip: Collection[str] = ()) -> None:
    """Check every numeric key of `cfg` against `schema`: a finite number in the field's `Range`.

    Recurses into nested schemas; names (`name` keys) must be safe names; `choice` fields one of
    their options. Works on a composed DictConfig or a dataclass instance.

    Args:
        skip: fields not to check (parts already checked, e.g. converted to their dataclass).

    Raises:
        ConfigError: naming the first bad key and its value.
    """
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        if f.name in skip:
            continue
        key, kind = f"{prefix}{f.name}", hints[f.name]
        nested, is_name = dataclasses.is_dataclass(kind), f.name == "name" and kind is str
        options = f.metadata.get("choices")
        if not (nested or is_name or options or {int, float} & set(typing.get_args(kind) or (kind,))):
            continue
        try:
            value = getattr(cfg, f.name, None)  # absent (an older record): left to its user
        except Exception as e:  # an interpolation that does not resolve
            raise ConfigError(f"{key}: {e}") from None
        if nested:
            if value is not None:
                validate(value, kind, f"{key}.")
            continue
        if is_name:
            check_name(key, value)
            continue
        if options:
            check_choice(key, value, options)
            continue
        if value is None:
            continue
        if not is_finite_number(value):
            raise ConfigError(f"{key}: must be a finite number, got {value!r}")
        rng = f.metadata.get("range")
        why = rng.violated(value) if rng else None
        if why:
            raise ConfigError(f"{key}: {why}, got {value!r}")


def check_known(cfg: Any, schema: type, prefix: str = "") -> None:
    """Refuse a key `schema` does not declare (added with `+`, `++` or a config file), recursing into
    nested schemas, naming the key and the nearest declared one.

    Raises:
        ConfigError: the first unknown key.
    """
    import difflib

    if cfg is None or not hasattr(cfg, "keys"):
        return
    fields = {f.name: f for f in dataclasses.fields(schema)}
    hints = typing.get_type_hints(schema)
    for k in cfg.keys():
        if k not in fields:
            near = difflib.get_close_matches(str(k), list(fields), n=1, cutoff=0.6)
            hint = f"did you mean {prefix}{near[0]}?" if near else f"the keys of {prefix[:-1] or 'the config'}: {', '.join(sorted(fields))}"
            raise ConfigError(f"{prefix}{k}: unknown key ({hint})")
        if dataclasses.is_dataclass(hints[k]):
            try:
                value = cfg[k]
            except Exception:  # noqa: BLE001  (an unresolved interpolation: `validate` names it)
                continue
            check_known(value, hints[k], f"{prefix}{k}.")


def check_arguments(overrides: Any = (), nthread: Any = None, **counts: tuple[Any, int]) -> None:
    """The library's arguments (`Problem`, `CodesignProblem`, the Gymnasium environments): a list
    of overrides (not one string), `nthread` None or 1 to 4096, each of `counts` (name=(value,
    most)) an integer from 1 to most.

    Raises:
        ConfigError: naming the argument and its range.
    """
    if isinstance(overrides, str | bytes):
        raise ConfigError(f"overrides: expected a list of overrides such as [{str(overrides)!r}], got a single string")
    if nthread is not None and (not is_integer(nthread) or not 1 <= nthread <= 4096):
        raise ConfigError(f"nthread: must be an integer from 1 to 4096 (or None: sim.nthread, else the usable cores), got {nthread!r}")
    for key, (v, most) in counts.items():
        if not is_integer(v) or not 1 <= v <= most:
            raise ConfigError(f"{key}: must be an integer from 1 to {most}, got {v!r}")


def check_launcher(n_jobs, grace_s) -> None:
    """`hydra.launcher.n_jobs` and `grace_s` in range, or a ConfigError naming the key."""
    if not is_integer(n_jobs) or not -1 <= int(n_jobs) <= 4096:
        raise ConfigError(f"hydra.launcher.n_jobs: expected an integer from -1 (every core) to 4096, got {n_jobs!r}")
    if not is_finite_number(grace_s) or not 0 <= grace_s <= 86400:
        raise ConfigError(f"hydra.launcher.grace_s: expected seconds from 0 to 86400, got {grace_s!r}")
