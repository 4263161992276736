"""The arena: `models/arena.xml` with MuJoCo's options, the floor and any terrain set from config."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import mujoco

from vsr_mj.config import PhysicsConfig, SimConfig
from vsr_mj.physics.bonds import Constants
from vsr_mj.physics.terrain import Terrain

MODELS_DIR = Path(str(importlib.resources.files("vsr_mj.models")))  # models/ in a checkout
ARENA_XML = MODELS_DIR / "arena.xml"
DEFAULT_GRAVITY = (0.0, 0.0, -9.8)  # m/s^2, the paper's norm


def _enum(table, prefix: str, name: str):
    """MuJoCo's enum value of a config word: `_enum(mujoco.mjtIntegrator, "mjINT_", "rk4")` is mjINT_RK4."""
    return getattr(table, prefix + name.upper())


def spec(
    name: str, sim: SimConfig, physics: PhysicsConfig, constants: Constants, gravity=DEFAULT_GRAVITY, terrain: Terrain | None = None
) -> mujoco.MjSpec:
    """A new MjSpec of the arena, model `name`, with the options, floor and terrain of the config.

    Args:
        gravity: (3,) m/s^2.
        terrain: drawn as a height field in place of the floor plane, or None for the flat floor.
    """
    s = mujoco.MjSpec.from_file(str(ARENA_XML))
    s.modelname = name
    opt = s.option
    opt.timestep = sim.timestep_s
    opt.integrator = _enum(mujoco.mjtIntegrator, "mjINT_", sim.integrator)
    opt.iterations = sim.solver_iterations
    opt.tolerance = sim.solver_tolerance
    opt.solver = _enum(mujoco.mjtSolver, "mjSOL_", sim.solver)
    opt.cone = _enum(mujoco.mjtCone, "mjCONE_", sim.cone)
    opt.jacobian = _enum(mujoco.mjtJacobian, "mjJAC_", sim.jacobian)
    opt.gravity = list(gravity)
    opt.viscosity = constants.viscosity_pa_s
    floor = s.geom("floor")
    floor.friction = [physics.friction, 0.005, 0.0001]
    floor.solref = list(constants.contact_solref)
    if physics.floor == "centre":  # vsr_mj.physics.simulation applies the floor's force; the geom only draws
        floor.contype = floor.conaffinity = 0
    if terrain is not None:
        _add_terrain(s, floor, terrain, physics.side_m, physics.floor == "centre")
    return s


def _add_terrain(spec: mujoco.MjSpec, floor, t: Terrain, s0: float, centre_floor: bool) -> None:
    """The terrain as a MuJoCo height field in place of the floor plane (which stays, hidden).

    MuJoCo stores elevations normalised to [0, 1] times size[2] above the geom's z, so the
    geom sits at the lowest height and size[2] spans to the highest; rows run along +y.
    With `floor: mujoco` the voxels collide with it; with `centre` it only draws.
    """
    x_min, x_max, y_min, y_max = t.extent
    lo, hi = float(t.heights.min()), float(t.heights.max())
    span = max(hi - lo, 1e-6)
    nrow, ncol = t.heights.shape
    spec.add_hfield(
        name="terrain",
        size=[0.5 * (x_max - x_min), 0.5 * (y_max - y_min), span, 0.5 * s0],
        nrow=nrow,
        ncol=ncol,
        userdata=((t.heights - lo) / span).ravel().tolist(),
    )
    # The floor's 1 cm checks, stretched over the height field: one texture repeat is 2 x 2 checks.
    tile = 2.0 * 0.01
    spec.add_texture(
        name="terrain",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=64,
        height=64,
        rgb1=[0.80, 0.72, 0.56],
        rgb2=[0.52, 0.46, 0.36],
    )
    spec.add_material(name="terrain", textures=["", "terrain"], texrepeat=[(x_max - x_min) / tile, (y_max - y_min) / tile])
    ground = spec.worldbody.add_geom(
        name="terrain",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="terrain",
        pos=[0.5 * (x_min + x_max), 0.5 * (y_min + y_max), lo],
        material="terrain",
        friction=list(floor.friction),
        solref=list(floor.solref),
    )
    if centre_floor:
        ground.contype = ground.conaffinity = 0
    floor.contype = floor.conaffinity = 0
    floor.rgba = [0.0, 0.0, 0.0, 0.0]
    floor.material = ""
    camera = spec.camera("track")  # higher and steeper than on flat ground: hills in front hide less
    camera.pos = [0.0, -0.13, 0.08]
    camera.alt.xyaxes = [1.0, 0.0, 0.0, 0.0, 0.6, 1.0]
