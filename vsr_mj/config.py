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
    """Material and contact parameters (defaults: Kriegman's Voxelyze set-up, DESIGN.md §3)."""

    side_m: float = 0.01  # rest side s0 of a voxel
    density_kg_m3: float = 1.0e6  # 1 kg per 1 cm voxel
    youngs_modulus_pa: float = 5.0e6
    friction: float = 1.0  # MuJoCo has one sliding coefficient; Voxelyze's static value
    link_damping_ratio: float = 1.0  # zeta of a bond's axial mode
    floor_damping_ratio: float = 0.8  # zeta of the voxel-floor contact
    global_damping_ratio: float = 0.01  # zeta of each voxel's motion against the world
    # The voxel-floor contact is as stiff, per voxel mass, as one bond in stretch, times this.
    contact_stiffness_ratio: float = 1.0
    # Collision geometry of a voxel: a box of side s0, or a sphere of diameter s0 (one floor
    # contact per voxel, as Voxelyze's point contact at the voxel's bottom).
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
