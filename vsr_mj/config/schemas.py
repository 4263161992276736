"""Config schemas: dataclasses registered in Hydra's ConfigStore so typos and wrong types fail early.

Each `conf/` group file is merged into the typed node of its schema, so a key the schema does not
declare (`physics.youngs_modulus=...` for `youngs_modulus_pa`) or a value of the wrong type is a
clear error naming the key before anything is built or simulated.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, List, Optional, cast

from hydra.core.config_store import ConfigStore
from omegaconf import II, MISSING, DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from vsr_mj.config.checks import (
    BOND_DAMPERS,
    BOND_FRAMES,
    BOND_LAYOUTS,
    COLLISION_SHAPES,
    COMMAND_ACTS,
    CONES,
    EA_NAMES,
    FLOOR_DEPTHS,
    FLOORS,
    GLOBAL_DAMPING_MODELS,
    INTEGRATORS,
    JACOBIANS,
    MAX_PIXELS,
    MAX_VOXEL_MASS_KG,
    MIN_VOXEL_INERTIA,
    MIN_VOXEL_MASS_KG,
    SOLVERS,
    ConfigError,
    choice,
    num,
    validate,
)


@dataclasses.dataclass
class MorphConfig:
    """A morphology: exactly one of `layers` (ASCII side views), `voxels` (coordinates) or `vxa` (the
    path of a Voxelyze `.vxa` / `.vxd` file, `conf/morph/vxa.yaml`: its body, `vsr_mj.body.vxa`); or,
    with `encoding`, a body evolved with its controller (`vsr_mj.search.codesign`, conf/morph/direct.yaml
    and cppn.yaml): `encoding` direct or cppn (`vsr_mj.body.bodies`), inside the bounding `grid`
    [nx, ny, nz] cells, at least `min_voxels` voxels, `n_hidden` the CPPN's hidden units (null: 8)."""

    name: str = MISSING
    layers: Optional[List[List[str]]] = None
    voxels: Optional[List[List[int]]] = None
    vxa: Optional[str] = None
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
        try:
            mass = self.density_kg_m3 * self.side_m**3
            inertia = mass * self.side_m**2 / 6.0
        except OverflowError:  # a float's power past 1e308 raises rather than giving inf
            mass = inertia = math.inf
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

    timestep_s: float = num(1.4e-4, gt=0, le=1.0)  # MuJoCo timestep (the paper's dt; no body here is stable near 1 s)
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
    # Perturbations of the controller's world (the robustness card's, `vsr_mj.evaluation.perturbations`):
    # the sides a controller chooses at control step k act from step k + command_delay (before that,
    # the rest side); and each sensor reading is multiplied by 1 + sensor_noise z, z a standard normal
    # drawn from (sensor_noise_seed, the simulation, the step, the voxel, the sensor).
    command_delay: int = num(0, ge=0, le=10_000)
    sensor_noise: float = num(0.0, ge=0, le=10)
    sensor_noise_seed: int = num(0, ge=0, le=2**63 - 1)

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
    n_gen: int = num(200, ge=0, le=10**6)  # 1e6: 5,000 times the paper's 200 generations
    p_mut: Optional[float] = num(None, ge=0, le=1)  # afpo: per-parameter mutation probability; null: 1 / |theta|
    sigma_mut: float = num(1.0, ge=0)  # afpo: standard deviation of the Gaussian perturbation
    sigma0: Optional[float] = num(None, gt=0, le=1e6)  # cmaes: initial step size, in units of each parameter's scale
    # Each evaluation under one perturbation of `vsr_mj.evaluation.perturbations`, drawn from a generator
    # seeded with the run's seed and the individual's theta; the best is recorded at its nominal distance.
    robust: bool = False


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


def register() -> None:
    """Put the schemas in Hydra's ConfigStore (idempotent; 4 ms where they are missing, a look where not)."""
    cs = ConfigStore.instance()
    if {"export_schema.yaml", "main_schema.yaml"} <= cs.repo.keys() and "processes.yaml" in cs.repo.get("hydra", {}).get("launcher", {}):
        return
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
