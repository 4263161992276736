"""Config schemas: dataclasses registered in Hydra's ConfigStore so typos and wrong types fail early.

Each `conf/` group file is merged into the typed node of its schema, so a key the schema does not
declare (`physics.youngs_modulus=...` for `youngs_modulus_pa`) or a value of the wrong type is a
clear error naming the key before anything is built or simulated.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import re
import typing
from pathlib import Path
from typing import Any, Dict, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import II, MISSING

CONF_DIR = Path(str(importlib.resources.files("vsr_mj.conf")))  # conf/ in a checkout; inside the wheel


class ConfigError(ValueError):
    """A config value is impossible; the message names the key, the value and what would be right."""


MAX_PIXELS = 8192  # the largest render width or height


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
    if isinstance(v, int) and not isinstance(v, bool):
        return True
    return integral_float and isinstance(v, float) and math.isfinite(v) and v == int(v)


def validate(cfg: Any, schema: type, prefix: str = "") -> None:
    """Check every numeric key of `cfg` against `schema`: a finite number in the field's `Range`.

    Recurses into nested schemas; names (`name` keys) must be safe names. Works on a composed
    DictConfig or a dataclass instance.

    Raises:
        ConfigError: naming the first bad key and its value.
    """
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        key, kind = f"{prefix}{f.name}", hints[f.name]
        nested, is_name = dataclasses.is_dataclass(kind), f.name == "name" and kind is str
        if not (nested or is_name or {int, float} & set(typing.get_args(kind) or (kind,))):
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
        if value is None:
            continue
        if not is_finite_number(value):
            raise ConfigError(f"{key}: must be a finite number, got {value!r}")
        rng = f.metadata.get("range")
        why = rng.violated(value) if rng else None
        if why:
            raise ConfigError(f"{key}: {why}, got {value!r}")


@dataclasses.dataclass
class MorphConfig:
    """A morphology: exactly one of `layers` (ASCII side views) or `voxels` (coordinates)."""

    name: str = MISSING
    layers: Optional[List[List[str]]] = None
    voxels: Optional[List[List[int]]] = None


@dataclasses.dataclass
class PhysicsConfig:
    """Material, bond and floor parameters (defaults: the `voxelyze` preset, the paper's engine).

    How each value enters the model: `vsr_mj/robot.py` (bonds) and `vsr_mj/simulation.py` (floor).
    """

    side_m: float = num(0.01, gt=0)  # rest side s0 of a voxel
    density_kg_m3: float = num(1.0e6, gt=0)  # 1 kg per 1 cm voxel
    youngs_modulus_pa: float = num(5.0e6, gt=0)
    poisson_ratio: float = num(0.35, gt=-1.0, lt=0.5)  # sets the torsion of a `beam` bond (G = E / 2(1 + nu))
    # The tendons of a bond (vsr_mj/robot.py): `x8`, 8 face diagonals (stretch and cantilever
    # of the beam; shear 50 %, bending 75 %), `beam`, 17 tendons matching Voxelyze's beam in
    # stretch, shear, bending and torsion (and damped mode by mode as Voxelyze damps it), or
    # `beam13`, the beam without its 4 edge tendons (bending 83 %; 0.8x the step, but the biped
    # and tripod miss the parity targets: benchmarks/README.md, "Physics levers").
    bond_layout: str = "beam"
    # Voxelyze's convention: a bond's axial damper is zeta * sqrt(m E s0) (224 N s/m by default).
    link_damping_ratio: float = num(1.0, ge=0)
    # What a bond's damper resists: `strain_rate`, the rate of (length - rest length), so a
    # change of a voxel's commanded side kicks its neighbours (Voxelyze), or `length_rate`, the
    # rate of the bond's actual length only (a physical dashpot).
    bond_damper: str = "strain_rate"
    global_damping_ratio: float = num(0.01, ge=0)  # each voxel against the world: zeta * 2 sqrt(m E s0)
    # The floor: `centre`, Voxelyze's force law at each voxel's centre (a penalty on
    # 0.5 side - z, Coulomb friction with sticking, no moment), or `mujoco`, MuJoCo's contact.
    floor: str = "centre"
    # Which side sets a voxel's floor depth 0.5 side - z (centre floor): `commanded` (the
    # target side, Voxelyze), `measured` (from the bond lengths, as sensed) or `rest` (s0).
    floor_depth: str = "commanded"
    # Floor stiffness per voxel, relative to one bond's E s0 (Voxelyze: 2 E s0).
    contact_stiffness_ratio: float = num(2.0, gt=0)
    floor_damping_ratio: float = num(0.8, gt=0)  # the floor's normal damper: zeta * 2 sqrt(m E s0)
    static_friction: float = num(1.0, ge=0)  # centre floor: a voxel at rest sticks below mu_s N
    dynamic_friction: float = num(0.5, ge=0)  # centre floor: a sliding voxel feels mu_d N
    # MuJoCo's single sliding coefficient: voxel-voxel contacts, and the floor at floor=mujoco.
    friction: float = num(1.0, ge=0)
    # Collision geometry of a voxel against other voxels (and the floor at floor=mujoco): a box
    # of side s0, or a sphere of diameter s0.
    collision_shape: str = "box"


@dataclasses.dataclass
class SimConfig:
    """How a simulation is stepped."""

    timestep_s: float = num(1.4e-4, gt=0)  # MuJoCo timestep (the paper's dt)
    n_sim: int = num(10_000, ge=1, le=10**8)  # control steps per evaluation
    substeps: int = num(1, ge=1)  # MuJoCo steps per control step
    integrator: str = "euler"
    solver: str = "newton"  # newton, cg or pgs
    solver_iterations: int = num(100, ge=1)
    solver_tolerance: float = num(1e-8, ge=0)
    cone: str = "pyramidal"  # friction cone: pyramidal or elliptic
    jacobian: str = "auto"  # constraint Jacobian: auto, dense or sparse
    nthread: Optional[int] = num(None, ge=1)  # Batch threads; None: the cores this process may use


@dataclasses.dataclass
class ControllerConfig:
    """A controller: the class that implements it and its values (`conf/controller/*.yaml`)."""

    name: str = MISSING
    cls: str = MISSING  # import path of a vsr_mj.controllers.Controller subclass
    s0_m: float = num(II("physics.side_m"), gt=0)  # rest side the controller works around
    delta_s_m: float = num(0.001, gt=0)
    frequency_hz: float = num(40.0, ge=0)
    params: Dict[str, Any] = dataclasses.field(default_factory=dict)  # checked by the class


@dataclasses.dataclass
class EnvConfig:
    """An environment: the scenario of evolution and those of validation (`conf/env/*.yaml`)."""

    name: str = MISSING
    evolution: str = MISSING  # a key of `scenarios`
    validation: List[str] = dataclasses.field(default_factory=list)  # keys of `scenarios` or of `terrains`
    gravity_norm: float = num(9.8, gt=0)  # m/s^2
    # The ground of evolution (vsr_mj/terrain.py): a mapping with a `type` (flat, hilly, steppy,
    # slope) and its parameters in voxel sides; `flat` (or null) is the paper's floor.
    terrain: Optional[Dict[str, Any]] = dataclasses.field(default_factory=lambda: {"type": "flat"})
    # Validation terrains by name: a `validation` entry naming one replays the best on it, in the
    # evolution's gravity scenario (an entry naming a scenario keeps the evolution's terrain).
    terrains: Dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class EAConfig:
    """Algorithm 1 (age-fitness Pareto, mutation only); defaults are the paper's Table 1."""

    n_pop: int = num(30, ge=1)
    n_gen: int = num(200, ge=0)
    p_mut: Optional[float] = num(None, ge=0, le=1)  # per-parameter mutation probability; null: 1 / |theta|
    sigma_mut: float = num(1.0, ge=0)  # standard deviation of the Gaussian perturbation


@dataclasses.dataclass
class RenderConfig:
    """What a run renders at its end (`python -m vsr_mj.render` does the same afterwards)."""

    plot: bool = True  # trajectory.png: the best's CoM x and z over time (no OpenGL needed)
    video: bool = False  # video.mp4 and strip.png (off-screen OpenGL: EGL by default)
    width: int = num(640, ge=2, le=MAX_PIXELS)
    height: int = num(480, ge=2, le=MAX_PIXELS)
    fps: float = num(30.0, gt=0, le=1000)


@dataclasses.dataclass
class MainConfig:
    """`python -m vsr_mj.main`: one evolutionary run (or, with -m, a sweep of them)."""

    morph: MorphConfig = MISSING
    physics: PhysicsConfig = MISSING
    sim: SimConfig = MISSING
    controller: ControllerConfig = MISSING
    env: EnvConfig = MISSING
    ea: EAConfig = MISSING
    scenarios: Dict[str, Any] = MISSING  # name -> list of gravity terms (vsr_mj/environment.py)
    seed: int = num(0, ge=0)  # numpy seeds are non-negative
    resume: bool = False  # continue from the run folder's checkpoint
    quiet: bool = False  # no progress bar (batch jobs)
    record_trajectories: bool = True  # keep the best's CoM trajectories in the run record
    render: RenderConfig = dataclasses.field(default_factory=RenderConfig)


@dataclasses.dataclass
class ExportConfig:
    """`python -m vsr_mj.export`: write a robot and its arena as MJCF."""

    morph: MorphConfig = MISSING
    physics: PhysicsConfig = MISSING
    sim: SimConfig = MISSING
    out: Optional[str] = None  # XML path; default outputs/export/<morph.name>.xml


def register() -> None:
    """Put the schemas in Hydra's ConfigStore (idempotent)."""
    cs = ConfigStore.instance()
    # Only whole-app schemas: a schema stored inside a group would show up in `group=glob(*)`.
    cs.store(name="export_schema", node=ExportConfig)
    cs.store(name="main_schema", node=MainConfig)


def to_object(node: Any, schema: type):
    """Turn a composed config node into its dataclass (a plain object passes through)."""
    from omegaconf import DictConfig, OmegaConf

    if isinstance(node, schema):
        return node
    if isinstance(node, DictConfig):
        obj = OmegaConf.to_object(node)
        if isinstance(obj, schema):
            return obj
        return schema(**obj)
    if isinstance(node, dict):
        return schema(**node)
    raise TypeError(f"expected a {schema.__name__} or a config node, got {type(node).__name__}")


def validate_main(cfg: Any) -> None:
    """Check a composed `MainConfig` before anything is built: every number, every name.

    Raises:
        ConfigError: naming the first bad key.
    """
    validate(cfg, MainConfig)
    check_name("env.evolution", cfg.env.evolution)
    for i, v in enumerate(cfg.env.validation):
        check_name(f"env.validation[{i}]", v)
    for k in cfg.scenarios or {}:
        check_name(f"scenarios.{k}", k)
        _finite_numbers(f"scenarios.{k}", cfg.scenarios[k])
    from vsr_mj import terrain

    terrain.check(cfg.env.terrain, "env.terrain")
    for k, spec in (cfg.env.terrains or {}).items():
        check_name(f"env.terrains.{k}", k)
        terrain.check(spec, f"env.terrains.{k}")
        if k in (cfg.scenarios or {}):
            raise ConfigError(f"env.terrains.{k}: {k!r} also names a gravity scenario; give the terrain another name")
    for k, v in (cfg.controller.params or {}).items():
        if _is_number(v) and not is_finite_number(v):
            raise ConfigError(f"controller.params.{k}: must be a finite number, got {v!r}")


def _finite_numbers(key: str, node: Any) -> None:
    """Every number anywhere under `node` is finite (lists and mappings are searched)."""
    from omegaconf import DictConfig, ListConfig

    if isinstance(node, (dict, DictConfig)):
        for k, v in node.items():
            _finite_numbers(f"{key}.{k}", v)
    elif isinstance(node, (list, tuple, ListConfig)):
        for i, v in enumerate(node):
            _finite_numbers(f"{key}[{i}]", v)
    elif _is_number(node) and not is_finite_number(node):
        raise ConfigError(f"{key}: must be a finite number, got {node!r}")


def compose(overrides=(), config_name: str = "config", return_hydra_config: bool = False):
    """Compose a shipped primary config (`config`, `export`) with overrides, as the CLI would.

    The one compose helper of tests, benchmarks and library users; user config folders come in
    as on the command line (`hydra.searchpath=[file:///my/conf]`).
    """
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    register()
    with initialize_config_module(config_module="vsr_mj.conf", version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides), return_hydra_config=return_hydra_config)
