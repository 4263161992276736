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
rule of `vsr_mj.simulation` at each voxel's centre, with the height and normal of the surface
under it (bilinear in the grid): the centre's distance from the local tangent plane replaces its
height above z = 0, the normal force acts along the normal, friction in the tangent plane. A
voxel feels only what is under its centre, so it sinks up to half a side into the side of a step
before the step pushes it back; a step taller than about half a side is a wall to a walking
robot, and nothing stops a config from asking for terrain no robot can climb.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from vsr_mj.config import ConfigError, is_finite_number

BEHIND_SIDES = 10  # the grid starts this far behind the robot's back face
HALF_WIDTH_SIDES = 20  # and spans this far to either side of its axis
N_WAVES = 16  # plane waves summed into hills

_COMMON = {"start": 2.0, "length": 150.0, "resolution": 4}
# kind -> {key: (default or None if required, (lower bound, inclusive?), upper bound or None)}
_KEYS: dict[str, dict[str, tuple[Any, tuple[float, bool], float | None]]] = {
    "flat": {},
    "hilly": {"height": (None, (0.0, True), None), "wavelength": (None, (0.0, False), None), "seed": (0, (0.0, True), None)},
    "steppy": {"height": (None, (0.0, True), None), "width": (None, (0.0, False), None), "seed": (0, (0.0, True), None)},
    "slope": {"angle": (None, (-60.0, True), 60.0)},
}
_COMMON_RANGES = {"start": ((-1e3, True), 1e3), "length": ((0.0, False), 1e4), "resolution": ((1.0, True), 16.0)}
KINDS = tuple(_KEYS)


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
        from vsr_mj import kernels

        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        out = np.empty(x.shape + (3,))
        for idx in np.ndindex(x.shape):
            out[idx] = kernels.terrain_at(self.heights, self.x0, self.y0, 1.0 / self.dx, 1.0 / self.dy, x[idx], y[idx])
        return out[..., 0]

    def describe(self) -> str:
        """One line for logs and overlays: 'hilly (height 0.5, wavelength 6, seed 0)'."""
        keys = list(_KEYS[self.kind])
        return f"{self.kind} (" + ", ".join(f"{k} {self.spec[k]:g}" for k in keys) + f", from {self.spec['start']:g} sides ahead)"


def check(spec: Any, key: str) -> dict | None:
    """A terrain config mapping with its defaults filled in, or None for no terrain.

    Raises:
        ConfigError: naming `key.<field>` for an unknown kind or key, a missing or non-finite
            value, or one out of its range.
    """
    from omegaconf import DictConfig, OmegaConf

    if spec is None:
        return None
    if isinstance(spec, DictConfig):
        spec = OmegaConf.to_container(spec, resolve=True)
    if not isinstance(spec, Mapping):
        raise ConfigError(f"{key}: a terrain is a mapping with a `type` ({', '.join(KINDS)}), got {spec!r}")
    spec = dict(spec)
    kind = spec.pop("type", None)
    if kind not in _KEYS:
        raise ConfigError(f"{key}.type: unknown terrain {kind!r}; choose one of {', '.join(KINDS)}")
    if kind == "flat":
        return None
    allowed = {**_KEYS[kind], **{k: (v, *_COMMON_RANGES[k]) for k, v in _COMMON.items()}}
    extra = sorted(set(spec) - set(allowed))
    if extra:
        raise ConfigError(f"{key}: unknown key {extra[0]!r} for a {kind} terrain (allowed: {', '.join(sorted(allowed))})")
    out: dict[str, Any] = {"type": kind}
    for name, (default, (lo, inclusive), hi) in allowed.items():
        v = spec.get(name, default)
        if v is None:
            raise ConfigError(f"{key}.{name}: a {kind} terrain needs it")
        if isinstance(v, bool) or not is_finite_number(v):
            raise ConfigError(f"{key}.{name}: must be a finite number, got {v!r}")
        if name in ("seed", "resolution") and float(v) != int(v):
            raise ConfigError(f"{key}.{name}: must be an integer, got {v!r}")
        if (v < lo) if inclusive else (v <= lo):
            raise ConfigError(f"{key}.{name}: must be {'>=' if inclusive else '>'} {lo:g}, got {v!r}")
        if hi is not None and v > hi:
            raise ConfigError(f"{key}.{name}: must be <= {hi:g}, got {v!r}")
        out[name] = int(v) if name in ("seed", "resolution") else float(v)
    return out


def build(spec: Any, s0: float, extent_x: int, key: str = "env.terrain") -> Terrain | None:
    """The terrain of `spec` (checked by `check`) for a robot `extent_x` voxels long centred on x = 0.

    Returns:
        A `Terrain`, or None for no terrain (`spec` None or `type: flat`).
    """
    spec = check(spec, key)
    if spec is None:
        return None
    kind = spec["type"]
    dx = s0 / spec["resolution"]
    front = 0.5 * extent_x * s0
    x_start = front + spec["start"] * s0
    x_end = x_start + spec["length"] * s0
    x_min = min(-front - BEHIND_SIDES * s0, x_start)
    ncol = int(math.ceil((x_end - x_min) / dx)) + 1
    nrow = 2 * HALF_WIDTH_SIDES * spec["resolution"] + 1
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
