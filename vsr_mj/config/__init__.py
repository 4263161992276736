"""The configuration, at the ground of the package (it imports nothing else of vsr_mj).

`checks` (errors, vocabularies, one value's checks), `schemas` (the dataclasses Hydra types the
config with), `tagged` (terrains and gravity terms), and here the door: `compose`, and
`check_main` / `check_export`, which check a whole composed config once, before anything is built.
Every public name of the three is importable from `vsr_mj.config`.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import re
from typing import Any

from hydra import compose as hydra_compose
from hydra import initialize_config_module
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override

from vsr_mj.config.checks import (
    BOND_DAMPERS,
    BOND_FRAMES,
    BOND_LAYOUTS,
    COLLISION_SHAPES,
    COMMAND_ACTS,
    CONES,
    CONF_DIR,
    DEFAULT_GRID,
    EA_NAMES,
    ENCODINGS,
    FITS_ANY_BODY,
    FLOOR_DEPTHS,
    FLOORS,
    GLOBAL_DAMPING_MODELS,
    INTEGRATORS,
    JACOBIANS,
    MAX_EXTENT,
    MAX_HIDDEN,
    MAX_PIXELS,
    MAX_VOXEL_MASS_KG,
    MAX_VOXELS,
    MIN_VOXEL_INERTIA,
    MIN_VOXEL_MASS_KG,
    SOLVERS,
    ConfigError,
    MorphologyError,
    Range,
    _is_number,
    check_arguments,
    check_choice,
    check_known,
    check_launcher,
    check_name,
    choice,
    is_finite_number,
    is_integer,
    num,
    validate,
)
from vsr_mj.config.schemas import (
    ControllerConfig,
    EAConfig,
    EnvConfig,
    ExportConfig,
    MainConfig,
    MorphConfig,
    PhysicsConfig,
    ProcessesConf,
    RenderConfig,
    SimConfig,
    ea_suffix,
    register,
    to_object,
)
from vsr_mj.config.tagged import (
    GRAVITY_TERM,
    TERRAIN,
    Param,
    Tagged,
    check_scenario,
    check_terrain,
    param,
)


# ---------------------------------------------------------------- the door
@dataclasses.dataclass(frozen=True)
class Checked:
    """A `MainConfig` checked once, at the door, with its typed and filled-in parts.

    Attributes:
        cfg: the composed node itself (what records store and the EA reads).
        physics, sim: the typed `physics` and `sim`.
        terrain: `env.terrain` filled in (`TERRAIN`), None for the flat floor.
        terrains: `env.terrains`, each filled in (None: flat).
        scenarios: `scenarios`, each term filled in (`GRAVITY_TERM`).
    """

    cfg: Any
    physics: PhysicsConfig
    sim: SimConfig
    terrain: dict | None
    terrains: dict[str, dict | None]
    scenarios: dict[str, list[dict]]


def check_grid(shape: Any, *, key: str = "codesign.grid") -> int:
    """Check a grid's cell counts with Python integers only, before any array is built.

    Returns:
        The cell count nx ny nz.

    Raises:
        MorphologyError: naming `key`, for a non-integer or < 1 count, an axis over MAX_EXTENT,
            more than MAX_VOXELS cells, or fewer than 2 cells.
    """
    for axis, n in zip("xyz", shape):
        if not is_integer(n, integral_float=True):
            raise MorphologyError(f"{key}: n{axis} must be an integer number of cells, got {n!r}")
        if n < 1:
            raise MorphologyError(f"{key}: n{axis} must be >= 1 cell, got {n}")
        if n > MAX_EXTENT:
            raise MorphologyError(f"{key}: n{axis} = {int(n)} cells exceeds the bound of {MAX_EXTENT} per axis")
    nx, ny, nz = (int(n) for n in shape)
    n_cells = nx * ny * nz
    if n_cells > MAX_VOXELS:
        raise MorphologyError(f"{key}: {nx}x{ny}x{nz} = {n_cells} cells; a body filling it would exceed the bound of {MAX_VOXELS} voxels")
    if n_cells < 2:
        raise MorphologyError(f"{key}: {nx}x{ny}x{nz} has {n_cells} cell; a body needs at least 2 face-connected voxels")
    return n_cells


def parse_grid(value: Any, *, key: str = "codesign.grid") -> tuple[int, int, int]:
    """A grid's (nx, ny, nz) from config, `[5, 1, 4]` or the string `"5x1x4"`, checked (`check_grid`)."""
    if isinstance(value, str):
        parts = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*[xX×]\s*(\d+)\s*", value)
        if parts is None:
            raise MorphologyError(f"{key}: expected NXxNYxNZ such as '5x1x4' or a list [nx, ny, nz], got {value!r}")
        value = [int(p) for p in parts.groups()]
    try:
        shape = tuple(value)
    except TypeError:
        raise MorphologyError(f"{key}: expected [nx, ny, nz], got {value!r}") from None
    if len(shape) != 3:
        raise MorphologyError(f"{key}: expected three cell counts [nx, ny, nz], got {value!r}")
    check_grid(shape, key=key)
    return int(shape[0]), int(shape[1]), int(shape[2])


def check_encoding_name(name: Any, key: str) -> None:
    """`{key}.encoding` one of ENCODINGS, or a ConfigError naming it."""
    if name not in ENCODINGS:
        raise ConfigError(f"{key}.encoding: unknown encoding {name!r}; known are {', '.join(sorted(ENCODINGS))}")


def check_min_voxels(min_voxels: Any, n_cells: int, key: str) -> int:
    """`{key}.min_voxels` an integer in [2, n_cells] (the grid's cells), as an int."""
    if not is_integer(min_voxels, integral_float=True) or not 2 <= min_voxels <= n_cells:
        raise ConfigError(f"{key}.min_voxels: must be an integer in [2, {n_cells}] (2 up to the grid's cells), got {min_voxels!r}")
    return int(min_voxels)


def check_n_hidden(n_hidden: Any, key: str) -> int:
    """`{key}.n_hidden` (a CPPN's hidden units) an integer in [1, MAX_HIDDEN], as an int."""
    if not is_integer(n_hidden, integral_float=True) or not 1 <= n_hidden <= MAX_HIDDEN:
        raise ConfigError(f"{key}.n_hidden: must be an integer in [1, {MAX_HIDDEN}], got {n_hidden!r}")
    return int(n_hidden)


def check_codesign(cfg: Any, ground: Any, terrains: dict) -> None:
    """A config whose body comes from a genome (`morph.encoding`): no fixed body keys, a controller
    that fits any body (FITS_ANY_BODY), no terrain, and an encoding, grid, min_voxels and n_hidden
    that `vsr_mj.body.bodies` can build.

    Raises:
        ConfigError: naming the key.
    """
    m = cfg.morph
    if cfg.ea.get("robust"):
        raise ConfigError(
            f"ea.robust: evolves a controller for a fixed body; an evolved body (morph.encoding={m.encoding}) takes ea.robust=false"
        )
    for k in ("layers", "voxels", "vxa"):
        if m.get(k) is not None:
            raise ConfigError(f"morph.{k}: an evolved body (morph.encoding={m.encoding}) has no fixed {k}; remove morph.{k}")
    if cfg.controller.name not in FITS_ANY_BODY:
        raise ConfigError(
            f"controller: {cfg.controller.name!r} is for one body; an evolved body (morph.encoding={m.encoding}) "
            f"takes one of {', '.join(FITS_ANY_BODY)}"
        )
    if ground is not None or any(t is not None for t in terrains.values()):
        raise ConfigError(f"env: {cfg.env.name!r} has a terrain; an evolved body runs on the even or uneven surface")
    if m.get("n_hidden") is not None and m.encoding != "cppn":
        raise ConfigError(f"morph.n_hidden: only the cppn encoding has hidden units; remove it for {m.encoding!r}")
    check_encoding_name(m.encoding, "morph")
    nx, ny, nz = parse_grid(DEFAULT_GRID if m.get("grid") is None else list(m.grid), key="morph.grid")
    n_cells = nx * ny * nz
    check_min_voxels(m.get("min_voxels", 2), n_cells, "morph")
    if m.get("n_hidden") is not None:
        check_n_hidden(m.n_hidden, "morph")


def check_main(cfg: Any) -> Checked:
    """Check a composed `MainConfig` before anything is built: every number, name and vocabulary.

    A `Checked` passes through, so a caller may check once and hand the result on.

    Raises:
        ConfigError: naming the first bad key.
    """
    if isinstance(cfg, Checked):
        return cfg
    check_known(cfg, MainConfig)
    physics, sim = to_object(cfg.physics, PhysicsConfig), to_object(cfg.sim, SimConfig)  # check themselves
    validate(cfg, MainConfig, skip=("physics", "sim"))
    check_name("env.evolution", cfg.env.evolution)
    for i, v in enumerate(cfg.env.validation):
        check_name(f"env.validation[{i}]", v)
    scenarios = {}
    for k in cfg.scenarios or {}:
        check_name(f"scenarios.{k}", k)
        scenarios[k] = check_scenario(cfg.scenarios[k], f"scenarios.{k}")
    ground = check_terrain(cfg.env.terrain, "env.terrain")
    terrains = {}
    for k, spec in (cfg.env.terrains or {}).items():
        check_name(f"env.terrains.{k}", k)
        terrains[k] = check_terrain(spec, f"env.terrains.{k}")
        if k in scenarios:
            raise ConfigError(f"env.terrains.{k}: {k!r} also names a gravity scenario; give the terrain another name")
    for k, v in (cfg.controller.params or {}).items():
        if _is_number(v) and not is_finite_number(v):
            raise ConfigError(f"controller.params.{k}: must be a finite number, got {v!r}")
    if cfg.morph.get("encoding") is not None:
        check_codesign(cfg, ground, terrains)  # a body from a genome: checked here, before anything is built
    return Checked(cfg, physics, sim, ground, terrains, scenarios)


def check_export(cfg: Any) -> tuple[PhysicsConfig, SimConfig]:
    """Check a composed `ExportConfig`; return its typed `physics` and `sim`.

    Raises:
        ConfigError: naming the first bad key.
    """
    check_known(cfg, ExportConfig)
    physics, sim = to_object(cfg.physics, PhysicsConfig), to_object(cfg.sim, SimConfig)
    validate(cfg, ExportConfig, skip=("physics", "sim"))
    return physics, sim


def compose(overrides=(), config_name: str = "config", return_hydra_config: bool = False):
    """Compose a shipped primary config (`config`, `export`) with overrides, as the CLI would.

    The one compose helper of tests, benchmarks and library users; user config folders come in
    as on the command line (`hydra.searchpath=[file:///my/conf]`). Each call returns a config of
    its own. The shipped configs are composed once a process for each choice of their groups;
    the values a command line sets are then set on a copy, by Hydra's own code, as Hydra sets
    them after it composes (`_split`).
    """
    overrides = tuple(str(o) for o in overrides)
    if return_hydra_config or any(o.lstrip("+~").startswith("hydra.searchpath") for o in overrides):
        # Hydra's node holds this moment's working folder; a user's folder holds files that may change
        return _compose(config_name, overrides, return_hydra_config)
    choices, settings = _split(overrides)
    cfg = copy.deepcopy(_composed(config_name, choices))
    ConfigLoaderImpl._apply_overrides_to_config(settings, cfg)
    return cfg


def _split(overrides: tuple[str, ...]) -> tuple[tuple[str, ...], list[Override]]:
    """The overrides to compose with, and the settings (parsed) to set on a copy of the result.

    Hydra composes the configs that the groups choose, then sets every other override's value
    in command-line order (`ConfigLoaderImpl._load_configuration_impl`): those may be set on a
    copy afterwards, in the same order, by the same code. Kept in the composition: the groups'
    choices (a dict for a group is a setting of its node, as Hydra tells them), the settings of
    Hydra's node, which `compose` removes, and sweeps, which Hydra refuses before anything."""
    groups = _groups()
    choices: list[str] = []
    settings: list[Override] = []
    for line, override in zip(overrides, OverridesParser.create().parse_overrides(list(overrides))):
        key = override.key_or_group
        if key in groups and not isinstance(override.value(), dict):
            choices.append(line)
        elif key == "hydra" or override.is_hydra_override() or override.is_sweep_override():
            choices.append(line)
        else:
            settings.append(override)
    return tuple(choices), settings


@functools.cache
def _groups() -> frozenset[str]:
    """Every config group of the shipped configs (`morph`, `hydra/launcher`, ...), once a process."""
    with initialize_config_module(config_module="vsr_mj.conf", version_base="1.3"):
        hydra = GlobalHydra.instance().hydra
        assert hydra is not None  # initialised by the block
        found: set[str] = set()
        todo = [""]
        while todo:
            parent = todo.pop()
            for name in hydra.config_loader.list_groups(parent):
                group = f"{parent}/{name}" if parent else name
                found.add(group)
                todo.append(group)
    return frozenset(found)


@functools.lru_cache(maxsize=128)
def _composed(config_name: str, overrides: tuple[str, ...]):
    """`_compose`, once a process: the shipped configs do not change while it runs (each
    composition costs about 0.1 s; `compose` hands out copies, 4 ms). One that fails is not kept."""
    return _compose(config_name, overrides, False)


def _compose(config_name: str, overrides: tuple[str, ...], return_hydra_config: bool):
    register()
    with initialize_config_module(config_module="vsr_mj.conf", version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides), return_hydra_config=return_hydra_config)


__all__ = [
    "CONF_DIR",
    "BOND_DAMPERS",
    "BOND_FRAMES",
    "BOND_LAYOUTS",
    "COLLISION_SHAPES",
    "COMMAND_ACTS",
    "CONES",
    "Checked",
    "ConfigError",
    "ControllerConfig",
    "DEFAULT_GRID",
    "EAConfig",
    "EA_NAMES",
    "ENCODINGS",
    "EnvConfig",
    "ExportConfig",
    "FITS_ANY_BODY",
    "FLOORS",
    "FLOOR_DEPTHS",
    "GLOBAL_DAMPING_MODELS",
    "GRAVITY_TERM",
    "INTEGRATORS",
    "JACOBIANS",
    "MAX_EXTENT",
    "MAX_HIDDEN",
    "MAX_PIXELS",
    "MAX_VOXELS",
    "MAX_VOXEL_MASS_KG",
    "MIN_VOXEL_INERTIA",
    "MIN_VOXEL_MASS_KG",
    "MainConfig",
    "MorphConfig",
    "MorphologyError",
    "Param",
    "PhysicsConfig",
    "ProcessesConf",
    "Range",
    "RenderConfig",
    "SOLVERS",
    "SimConfig",
    "TERRAIN",
    "Tagged",
    "check_arguments",
    "check_choice",
    "check_codesign",
    "check_encoding_name",
    "check_export",
    "check_grid",
    "check_known",
    "check_launcher",
    "check_main",
    "check_min_voxels",
    "check_n_hidden",
    "check_name",
    "check_scenario",
    "check_terrain",
    "choice",
    "compose",
    "ea_suffix",
    "is_finite_number",
    "is_integer",
    "num",
    "param",
    "parse_grid",
    "register",
    "to_object",
    "validate",
]
