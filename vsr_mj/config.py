"""Config schemas: dataclasses registered in Hydra's ConfigStore so typos and wrong types fail early.

Each `conf/` group file is merged into the typed node of its schema, so a key the schema does not
declare (`physics.youngs_modulus=...` for `youngs_modulus_pa`) or a value of the wrong type is a
clear error naming the key before anything is built or simulated.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import numbers
import re
import typing
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any, Dict, List, Optional, cast

from hydra import compose as hydra_compose
from hydra import initialize_config_module
from hydra.core.config_store import ConfigStore
from omegaconf import II, MISSING, DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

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


@dataclasses.dataclass
class MorphConfig:
    """A morphology: exactly one of `layers` (ASCII side views) or `voxels` (coordinates); or,
    with `encoding`, a body evolved with its controller (`vsr_mj.search.codesign`, conf/morph/direct.yaml
    and cppn.yaml): `encoding` direct or cppn (`vsr_mj.body.bodies`), inside the bounding `grid`
    [nx, ny, nz] cells, at least `min_voxels` voxels, `n_hidden` the CPPN's hidden units (null: 8)."""

    name: str = MISSING
    layers: Optional[List[List[str]]] = None
    voxels: Optional[List[List[int]]] = None
    encoding: Optional[str] = None
    grid: Optional[List[int]] = None
    min_voxels: int = num(2, ge=2)
    n_hidden: Optional[int] = num(None, ge=1)


@dataclasses.dataclass
class PhysicsConfig:
    """Material, bond and floor parameters (defaults: the `voxelyze` preset, the paper's engine).

    How each value enters the model: `vsr_mj/physics/bonds.py` (bonds, constants), `vsr_mj/physics/arena.py`
    (MuJoCo's options and floor) and `kernels.floor_before` (the centre floor). An instance is
    checked when it is made: a `PhysicsConfig` always holds possible values.
    """

    side_m: float = num(0.01, gt=0)  # rest side s0 of a voxel
    density_kg_m3: float = num(1.0e6, gt=0)  # 1 kg per 1 cm voxel
    youngs_modulus_pa: float = num(5.0e6, gt=0)
    poisson_ratio: float = num(0.35, gt=-1.0, lt=0.5)  # sets the torsion of a `beam` bond (G = E / 2(1 + nu))
    # What holds two voxels together: `kernel`, Voxelyze's beam itself, exact and damped mode by
    # mode, computed by a compiled kernel each step (`kernels.beam`; MJCF export writes its `beam`
    # tendons); or MuJoCo tendon springs: `beam` (17, the same beam in all four modes, bending
    # 95 %), `beam13` (the beam without its edge tendons) or `x8` (8 face diagonals).
    # vsr_mj/physics/bonds.py derives each.
    bond_layout: str = choice("kernel", BOND_LAYOUTS)
    # Voxelyze's convention: a bond's axial damper is zeta * sqrt(m E s0) (224 N s/m by default).
    link_damping_ratio: float = num(1.0, ge=0)
    # What a bond's damper resists: `strain_rate`, the rate of (length - rest length), so a
    # change of a voxel's commanded side kicks its neighbours (Voxelyze), or `length_rate`, the
    # rate of the bond's actual length only (a physical dashpot).
    bond_damper: str = choice("strain_rate", BOND_DAMPERS)
    # When a commanded side starts to act (the bonds' rest lengths, the strain-rate damper term,
    # the floor depth): `next_step`, from the control step after the one whose controller chose
    # it, as in Voxelyze (a step's bond forces are computed before its controller runs), or
    # `same_step`, in the step it was chosen for (vsr_mj before 2026-12-17). Either way the
    # controller at step k reads the state after step k-1.
    command_acts: str = choice("next_step", COMMAND_ACTS)
    global_damping_ratio: float = num(0.01, ge=0)  # each voxel against the world: zeta * 2 sqrt(m E s0)
    # Kernel bonds: each voxel's angular momentum is damped by (1 - beta dt) every step, beta =
    # zeta_a 2 sqrt(I E s0^3) / I (Voxelyze's `EulerStep`: zeta_a = 10 x its global damping
    # ratio, 0.1, beta = 109.5 /s for 1 kg, 1 cm voxels); 0: no damping of rotation but the bonds'.
    angular_damping_ratio: float = num(0.1, ge=0, le=1e3)
    # Kernel bonds: the frame a bond's beam is computed in. `switching`: Voxelyze's, the lower
    # voxel's while the bond is within about 1 degree of relative rotation (a 5 % turn, 30 %
    # extension; with its 10 % hysteresis), else the frame along the line between the centres;
    # `small_angle`: the lower voxel's throughout (vsr_mj before 2026-12-24).
    bond_frame: str = choice("switching", BOND_FRAMES)
    # Kernel bonds: who applies the global damping. `kernel`: a force -c v at each centre (and
    # rotation damped by `angular_damping_ratio` alone, as in Voxelyze); `viscosity`: MuJoCo's
    # viscosity, the same force and a torque -pi mu s0^3 omega (vsr_mj before 2026-12-24).
    global_damping_model: str = choice("kernel", GLOBAL_DAMPING_MODELS)
    # The floor: `centre`, Voxelyze's force law at each voxel's centre (`kernels.floor_before`),
    # or `mujoco`, MuJoCo's contact.
    floor: str = choice("centre", FLOORS)
    # Which side sets a voxel's floor depth 0.5 side - z (centre floor): `commanded` (the
    # target side, Voxelyze), `measured` (from the bond lengths, as sensed) or `rest` (s0).
    floor_depth: str = choice("commanded", FLOOR_DEPTHS)
    # Floor stiffness per voxel, relative to one bond's E s0 (Voxelyze: 2 E s0).
    contact_stiffness_ratio: float = num(2.0, gt=0)
    floor_damping_ratio: float = num(0.8, gt=0)  # the floor's normal damper: zeta * 2 sqrt(m E s0)
    static_friction: float = num(1.0, ge=0)  # centre floor: a voxel at rest sticks below mu_s N
    dynamic_friction: float = num(0.5, ge=0)  # centre floor: a sliding voxel feels mu_d N
    # MuJoCo's single sliding coefficient: voxel-voxel contacts, and the floor at floor=mujoco.
    friction: float = num(1.0, ge=0)
    # Collision geometry of a voxel against other voxels (and the floor at floor=mujoco): a box
    # of side s0, or a sphere of diameter s0.
    collision_shape: str = choice("box", COLLISION_SHAPES)

    def __post_init__(self):
        validate(self, PhysicsConfig, "physics.")
        mass = self.density_kg_m3 * self.side_m**3
        inertia = mass * self.side_m**2 / 6.0
        if not (MIN_VOXEL_MASS_KG <= mass <= MAX_VOXEL_MASS_KG and inertia >= MIN_VOXEL_INERTIA):
            raise ConfigError(
                f"physics.side_m = {self.side_m!r} and physics.density_kg_m3 = {self.density_kg_m3!r} make a voxel of "
                f"{mass:.3g} kg (inertia {inertia:.3g} kg m^2); MuJoCo needs {MIN_VOXEL_MASS_KG:g} to {MAX_VOXEL_MASS_KG:g} kg "
                f"and at least {MIN_VOXEL_INERTIA:g} kg m^2: change the side or the density"
            )


@dataclasses.dataclass
class SimConfig:
    """How a simulation is stepped (the integrator's choice: docs/design.md, "Integrator").

    An instance is checked when it is made, like `PhysicsConfig`.
    """

    timestep_s: float = num(1.4e-4, gt=0)  # MuJoCo timestep (the paper's dt)
    n_sim: int = num(10_000, ge=1, le=10**7)  # control steps per evaluation (1e7: 23 min of simulated time at dt)
    substeps: int = num(1, ge=1)  # MuJoCo steps per control step
    integrator: str = choice("euler", INTEGRATORS)
    solver: str = choice("newton", SOLVERS)
    solver_iterations: int = num(100, ge=1)
    solver_tolerance: float = num(1e-8, ge=0)
    cone: str = choice("pyramidal", CONES)  # friction cone
    jacobian: str = choice("auto", JACOBIANS)  # constraint Jacobian
    nthread: Optional[int] = num(None, ge=1)  # Batch threads; None: the cores this process may use
    # Evaluations of the built-in controllers on kernel bonds run whole in compiled code, MuJoCo's
    # step called from it (`vsr_mj.evaluation.rollout`); false: one Batch call per control step (the same
    # results, bit for bit; it reports a MuJoCo error per simulation where compiled code cannot).
    compiled: bool = True

    def __post_init__(self):
        validate(self, SimConfig, "sim.")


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
    gravity_norm: float = num(9.8, gt=0, le=1000.0)  # m/s^2 (up to 100 g; 1e4 still steps, 1e300 overflows)
    # The ground of evolution (vsr_mj/physics/terrain.py): a mapping with a `type` (flat, hilly, steppy,
    # slope) and its parameters in voxel sides; `flat` (or null) is the paper's floor.
    terrain: Optional[Dict[str, Any]] = dataclasses.field(default_factory=lambda: {"type": "flat"})
    # Validation terrains by name: a `validation` entry naming one replays the best on it, in the
    # evolution's gravity scenario (an entry naming a scenario keeps the evolution's terrain).
    terrains: Dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class EAConfig:
    """The optimiser: Algorithm 1 (`afpo`, age-fitness Pareto, mutation only; defaults are the
    paper's Table 1) or CMA-ES (`cmaes`, vsr_mj/search/cmaes.py) on the same budget: n_pop + n_gen
    (n_pop + 1) evaluations either way."""

    name: str = choice("afpo", EA_NAMES)
    n_pop: int = num(30, ge=1)
    n_gen: int = num(200, ge=0)
    p_mut: Optional[float] = num(None, ge=0, le=1)  # afpo: per-parameter mutation probability; null: 1 / |theta|
    sigma_mut: float = num(1.0, ge=0)  # afpo: standard deviation of the Gaussian perturbation
    sigma0: Optional[float] = num(None, gt=0, le=1e6)  # cmaes: initial step size, in units of each parameter's scale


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
    scenarios: Dict[str, Any] = MISSING  # name -> list of gravity terms (vsr_mj/physics/environment.py)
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
    run: Optional[str] = None  # a run folder: export its best body (best.json) instead of `morph`


def ea_suffix(name: str) -> str:
    """`${vsr_mj.ea_suffix:${ea.name}}` in conf/config.yaml's run folders: "" for AFPO (the
    folders of earlier releases), "-<name>" for another optimiser, so that `-m ea=afpo,cmaes`
    gives each its own folder."""
    return "" if name == "afpo" else f"-{name}"


OmegaConf.register_new_resolver("vsr_mj.ea_suffix", ea_suffix, replace=True)


@dataclasses.dataclass
class ProcessesConf:
    """`hydra/launcher=processes`, vsr_mj's local launcher (`vsr_mj.runs.launcher`)."""

    _target_: str = "hydra_plugins.vsr_mj_launcher.ProcessLauncher"
    n_jobs: int = -1  # jobs at a time; <= 0: one per usable core
    grace_s: float = 60.0  # after SIGTERM, how long a job may take to stop before SIGKILL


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


def register() -> None:
    """Put the schemas in Hydra's ConfigStore (idempotent)."""
    cs = ConfigStore.instance()
    # Only whole-app schemas: a schema stored inside a group would show up in `group=glob(*)`.
    cs.store(name="export_schema", node=ExportConfig)
    cs.store(name="main_schema", node=MainConfig)
    # vsr_mj's local launcher's schema; `vsr_mj.runs.launcher.register` makes it launchable.
    cs.store(group="hydra/launcher", name="processes", node=ProcessesConf, provider="vsr_mj")


def to_object(node: Any, schema: type):
    """Turn a composed config node into its dataclass (a plain object passes through)."""
    if isinstance(node, schema):
        return node
    if isinstance(node, DictConfig):
        try:
            obj = OmegaConf.to_object(node)
        except OmegaConfBaseException as e:  # an interpolation that does not resolve
            raise ConfigError(str(e).splitlines()[0]) from None
        if isinstance(obj, schema):
            return obj
        return schema(**cast(dict, obj))  # not a structured `schema`: a DictConfig converts to a dict
    if isinstance(node, dict):
        return schema(**node)
    raise TypeError(f"expected a {schema.__name__} or a config node, got {type(node).__name__}")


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
    for k in ("layers", "voxels"):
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
    as on the command line (`hydra.searchpath=[file:///my/conf]`).
    """
    register()
    with initialize_config_module(config_module="vsr_mj.conf", version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides), return_hydra_config=return_hydra_config)
