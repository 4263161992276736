"""Terrain: ground that is not the flat floor, as a height field the floor rule feels and MuJoCo draws.

A terrain is a grid of heights h(x, y) (m) over the arena, built from a config mapping
(`env.terrain`, or a named entry of `env.terrains` for validation):

- `hilly`: smooth random hills: `height` (peak to valley, voxel sides), `wavelength` (voxel
  sides), `seed`. A sum of 16 plane waves of random direction and phase, wavelengths within
  +-30 % of `wavelength`, scaled to `height`, lowest point 0, faded in over one wavelength.
- `steppy`: random steps across the whole width: `height` (the tallest step, voxel sides),
  `width` (of each step along x, voxel sides), `seed`; each step's level is uniform in
  [0, height], the first step starts at the terrain's start.
- `slope`: a plane rising along +x at `angle` degrees (negative: downhill) from the start, level
  again after `length`.
- `flat`: no terrain (the default floor); a validation entry can name it.

Every kind takes `start`: where the terrain begins, in voxel sides ahead of the robot's front
face (default 2, so the robot starts on flat ground; negative puts the robot on the terrain: it is
then lifted to stand on it), and `length` along x (voxel sides, default 150). The grid spans from
10 sides behind the robot to the terrain's end, 20 sides to either side of the robot's axis, at
`resolution` points per voxel side (default 4); beyond it the edge heights continue. Everything
is drawn from `numpy.random.default_rng(seed)`: a seed gives the same terrain, bit for bit.

How the robot feels it (`kernels.floor_before_terrain`, `kernels.floor_after_terrain`): the floor
rule of `vsr_mj.physics.simulation` at each voxel's centre, with the height and normal of the surface
under it (bilinear in the grid): the centre's distance from the local tangent plane replaces its
height above z = 0, the normal force acts along the normal, friction in the tangent plane. A
voxel feels only what is under its centre, so it sinks up to half a side into the side of a step
before the step pushes it back; a step taller than about half a side is a wall to a walking
robot, and nothing stops a config from asking for terrain no robot can climb.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from typing import Any

import numpy as np

from vsr_mj.config import TERRAIN, ConfigError, check_terrain
from vsr_mj.physics import kernels

BEHIND_SIDES = 10  # the grid starts this far behind the robot's back face
HALF_WIDTH_SIDES = 20  # and spans this far to either side of its axis
MAX_POINTS = 4_000_000  # a height field's points: 32 MB a copy (the defaults: 161 x 641)
N_WAVES = 16  # plane waves summed into hills
# Faster than any gait vsr_mj has evolved (the best of experiment=paper_protocol: 234 mm in 1.4 s,
# 0.17 m/s): a terrain farther ahead than this speed times the simulated time is out of reach.
FASTEST_GAIT_M_S = 0.2

log = logging.getLogger(__name__)

KINDS = tuple(TERRAIN.kinds)  # the keys of each: `config.TERRAIN`


@dataclasses.dataclass(frozen=True, eq=False)
class Terrain:
    """A height field: heights[r, c] at x = x0 + c dx, y = y0 + r dy (m).

    Attributes:
        kind, spec: the config it was built from (`spec` with every default filled in).
    """

    kind: str
    spec: dict
    heights: np.ndarray = dataclasses.field(repr=False)
    x0: float
    y0: float
    dx: float
    dy: float

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grid, m."""
        nrow, ncol = self.heights.shape
        return self.x0, self.x0 + (ncol - 1) * self.dx, self.y0, self.y0 + (nrow - 1) * self.dy

    def height(self, x, y) -> np.ndarray:
        """h(x, y) (m), bilinear in the grid, for arrays of points (what the floor feels)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        out = np.empty(x.shape + (3,))
        for idx in np.ndindex(x.shape):
            out[idx] = kernels.terrain_at(self.heights, self.x0, self.y0, 1.0 / self.dx, 1.0 / self.dy, x[idx], y[idx])
        return out[..., 0]

    def describe(self) -> str:
        """One line for logs and overlays: 'hilly (height 0.5, wavelength 6, seed 0)'."""
        keys = list(TERRAIN.kinds[self.kind])
        return f"{self.kind} (" + ", ".join(f"{k} {self.spec[k]:g}" for k in keys) + f", from {self.spec['start']:g} sides ahead)"


def warn_if_out_of_reach(grounds: dict[str, Terrain | None], s0: float, n_sim: int, control_period_s: float) -> bool:
    """Warn, in one line, if the nearest terrain of `grounds` (config key -> terrain, None: flat)
    lies beyond what any robot walks in the simulated time, n_sim x control_period_s: every
    ground would then read as flat (`experiment=smoke`'s 28 ms on `env=hilly`). Return whether it warned.
    """
    terrains = {key: t for key, t in grounds.items() if t is not None}
    if not terrains or any(t.spec["start"] <= 0 for t in terrains.values()):  # none, or the robot starts on one
        return False
    key = min(terrains, key=lambda k: terrains[k].spec["start"])
    ahead_m, duration_s = terrains[key].spec["start"] * s0, n_sim * control_period_s
    if ahead_m <= FASTEST_GAIT_M_S * duration_s:
        return False
    log.warning(
        "%s (%s) starts %.0f mm ahead of the robot: out of reach in %.3g ms of simulated time (sim.n_sim = %d steps of "
        "%.3g ms), as no gait goes faster than about %g m/s, so every ground reads as flat. Raise sim.n_sim well above %d.",
        key,
        terrains[key].kind,
        ahead_m * 1e3,
        duration_s * 1e3,
        n_sim,
        control_period_s * 1e3,
        FASTEST_GAIT_M_S,
        math.ceil(ahead_m / FASTEST_GAIT_M_S / control_period_s),
    )
    return True


def build(spec: Any, s0: float, extent_x: int, key: str = "env.terrain") -> Terrain | None:
    """The terrain of a config mapping (checked here) for a robot `extent_x` voxels long centred on x = 0.

    Returns:
        A `Terrain`, or None for no terrain (`spec` None or `type: flat`).

    Raises:
        ConfigError: naming `key.<field>` of a bad value (`config.TERRAIN`).
    """
    spec = check_terrain(spec, key)
    return None if spec is None else generate(spec, s0, extent_x, key)


def _grid(spec: dict, s0: float, extent_x: int) -> tuple[int, int, float, float, float, float]:
    """(nrow, ncol, dx, x_min, x_start, x_end) of a checked terrain's height field."""
    dx = s0 / spec["resolution"]
    front = 0.5 * extent_x * s0
    x_start = front + spec["start"] * s0
    x_end = x_start + spec["length"] * s0
    x_min = min(-front - BEHIND_SIDES * s0, x_start)
    ncol = int(math.ceil((x_end - x_min) / dx)) + 1
    nrow = 2 * HALF_WIDTH_SIDES * spec["resolution"] + 1
    return nrow, ncol, dx, x_min, x_start, x_end


def generate(spec: dict, s0: float, extent_x: int, key: str = "env.terrain") -> Terrain:
    """The terrain of a checked mapping (`config.check_terrain`, not None), drawn from its seed.

    Raises:
        ConfigError: naming `key`, for a height field of more than `MAX_POINTS` points (before
            anything is allocated: its arrays, then MuJoCo's height field).
    """
    kind = spec["type"]
    nrow, ncol, dx, x_min, x_start, x_end = _grid(spec, s0, extent_x)
    if nrow * ncol > MAX_POINTS:
        raise ConfigError(
            f"{key}: a height field of {nrow} x {ncol} = {nrow * ncol:,} points ({key}.length {spec['length']:g} voxel sides at "
            f"{key}.resolution {spec['resolution']} points per side), more than {MAX_POINTS:,}: shorten {key}.length or lower "
            f"{key}.resolution"
        )
    x = x_min + dx * np.arange(ncol)
    y = -HALF_WIDTH_SIDES * s0 + dx * np.arange(nrow)
    if kind == "slope":
        h = math.tan(math.radians(spec["angle"])) * (np.clip(x, x_start, x_end) - x_start)
        heights = np.broadcast_to(h, (nrow, ncol)).copy()
    elif kind == "steppy":
        rng = np.random.default_rng(spec["seed"])
        n_steps = int(math.ceil(spec["length"] / spec["width"]))
        levels = rng.uniform(0.0, spec["height"] * s0, n_steps)
        step = np.floor((x - x_start) / (spec["width"] * s0)).astype(int)
        inside = (x >= x_start) & (x < x_end)
        h = np.where(inside, levels[np.clip(step, 0, n_steps - 1)], 0.0)
        heights = np.broadcast_to(h, (nrow, ncol)).copy()
    else:  # hilly
        rng = np.random.default_rng(spec["seed"])
        lam = spec["wavelength"] * s0
        k = 2.0 * np.pi / (lam * rng.uniform(0.7, 1.3, N_WAVES))
        theta = rng.uniform(0.0, 2.0 * np.pi, N_WAVES)
        phase = rng.uniform(0.0, 2.0 * np.pi, N_WAVES)
        X, Y = np.meshgrid(x, y)
        field = np.zeros_like(X)
        for i in range(N_WAVES):
            field += np.cos(k[i] * (np.cos(theta[i]) * X + np.sin(theta[i]) * Y) + phase[i])
        inside = (X >= x_start) & (X <= x_end)
        lo, hi = field[inside].min(), field[inside].max()
        field = (field - lo) / (hi - lo) * spec["height"] * s0 if hi > lo else np.zeros_like(field)
        fade = np.clip(np.minimum(X - x_start, x_end - X) / lam, 0.0, 1.0)
        fade = fade * fade * (3.0 - 2.0 * fade)  # smoothstep: flat ground blends into the hills and back
        heights = np.where(inside, field * fade, 0.0)
    return Terrain(kind, spec, np.ascontiguousarray(heights, dtype=np.float64), float(x[0]), float(y[0]), dx, dx)
