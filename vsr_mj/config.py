"""Config schemas: dataclasses registered in Hydra's ConfigStore so typos and wrong types fail early.

Each `conf/` group file is merged into the typed node of its schema, so a key the schema does not
declare (`physics.youngs_modulus=...` for `youngs_modulus_pa`) or a value of the wrong type is a
clear error naming the key before anything is built or simulated.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Dict, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import II, MISSING

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


class ConfigError(ValueError):
    """A config value is impossible; the message names the key, the value and what would be right."""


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

    side_m: float = 0.01  # rest side s0 of a voxel
    density_kg_m3: float = 1.0e6  # 1 kg per 1 cm voxel
    youngs_modulus_pa: float = 5.0e6
    poisson_ratio: float = 0.35  # sets the torsion of a `beam` bond (G = E / 2(1 + nu))
    # The tendons of a bond (vsr_mj/robot.py): `x8`, 8 face diagonals (stretch and cantilever
    # of the beam; shear 50 %, bending 75 %), or `beam`, 17 tendons matching Voxelyze's beam in
    # stretch, shear, bending and torsion (and damped mode by mode as Voxelyze damps it).
    bond_layout: str = "beam"
    # Voxelyze's convention: a bond's axial damper is zeta * sqrt(m E s0) (224 N s/m by default).
    link_damping_ratio: float = 1.0
    # What a bond's damper resists: `strain_rate`, the rate of (length - rest length), so a
    # change of a voxel's commanded side kicks its neighbours (Voxelyze), or `length_rate`, the
    # rate of the bond's actual length only (a physical dashpot).
    bond_damper: str = "strain_rate"
    global_damping_ratio: float = 0.01  # each voxel against the world: zeta * 2 sqrt(m E s0)
    # The floor: `centre`, Voxelyze's force law at each voxel's centre (a penalty on
    # 0.5 side - z, Coulomb friction with sticking, no moment), or `mujoco`, MuJoCo's contact.
    floor: str = "centre"
    # Which side sets a voxel's floor depth 0.5 side - z (centre floor): `commanded` (the
    # target side, Voxelyze), `measured` (from the bond lengths, as sensed) or `rest` (s0).
    floor_depth: str = "commanded"
    # Floor stiffness per voxel, relative to one bond's E s0 (Voxelyze: 2 E s0).
    contact_stiffness_ratio: float = 2.0
    floor_damping_ratio: float = 0.8  # the floor's normal damper: zeta * 2 sqrt(m E s0)
    static_friction: float = 1.0  # centre floor: a voxel at rest sticks below mu_s N
    dynamic_friction: float = 0.5  # centre floor: a sliding voxel feels mu_d N
    # MuJoCo's single sliding coefficient: voxel-voxel contacts, and the floor at floor=mujoco.
    friction: float = 1.0
    # Collision geometry of a voxel against other voxels (and the floor at floor=mujoco): a box
    # of side s0, or a sphere of diameter s0.
    collision_shape: str = "box"


@dataclasses.dataclass
class SimConfig:
    """How a simulation is stepped."""

    timestep_s: float = 1.4e-4  # MuJoCo timestep (the paper's dt)
    n_sim: int = 10_000  # control steps per evaluation
    substeps: int = 1  # MuJoCo steps per control step
    integrator: str = "euler"
    solver: str = "newton"  # newton, cg or pgs
    solver_iterations: int = 100
    solver_tolerance: float = 1e-8
    cone: str = "pyramidal"  # friction cone: pyramidal or elliptic
    jacobian: str = "auto"  # constraint Jacobian: auto, dense or sparse
    nthread: Optional[int] = None  # Batch threads; None: the cores this process may use


@dataclasses.dataclass
class ControllerConfig:
    """A controller: the class that implements it and its values (`conf/controller/*.yaml`)."""

    name: str = MISSING
    cls: str = MISSING  # import path of a vsr_mj.controllers.Controller subclass
    s0_m: float = II("physics.side_m")  # rest side the controller works around
    delta_s_m: float = 0.001
    frequency_hz: float = 40.0
    params: Dict[str, Any] = dataclasses.field(default_factory=dict)  # checked by the class


@dataclasses.dataclass
class EnvConfig:
    """An environment: the scenario of evolution and those of validation (`conf/env/*.yaml`)."""

    name: str = MISSING
    evolution: str = MISSING  # a key of `scenarios`
    validation: List[str] = dataclasses.field(default_factory=list)
    gravity_norm: float = 9.8  # m/s^2


@dataclasses.dataclass
class EAConfig:
    """Algorithm 1 (age-fitness Pareto, mutation only); defaults are the paper's Table 1."""

    n_pop: int = 30
    n_gen: int = 200
    p_mut: Optional[float] = None  # per-parameter mutation probability; null: 1 / |theta|
    sigma_mut: float = 1.0  # standard deviation of the Gaussian perturbation


@dataclasses.dataclass
class RenderConfig:
    """What a run renders at its end (`python -m vsr_mj.render` does the same afterwards)."""

    plot: bool = True  # trajectory.png: the best's CoM x and z over time (no OpenGL needed)
    video: bool = False  # video.mp4 and strip.png (off-screen OpenGL: EGL by default)
    width: int = 640
    height: int = 480
    fps: float = 30.0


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
    seed: int = 0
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
