"""Controllers: the parameterised maps from time and senses to target voxel sides.

A controller is a subclass of `Controller` in any importable module, named by the `cls` key of its
`conf/controller/*.yaml`; adding one is one module and one YAML file. All methods work on a
population: parameter arrays are (P, n_params), senses (P, n, 3), sides (P, n). A controller that
wires itself to the body (`needs_body = True`, e.g. the distributed one) also gets the voxels'
lattice cells, in the robot's voxel order.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Collection, Sequence
from typing import Any, ClassVar, cast

import numpy as np

from vsr_mj.config import ConfigError


class InvalidParameters(ValueError):
    """A parameter vector is NaN, infinite or of the wrong shape."""


@dataclasses.dataclass(frozen=True)
class SearchSpace:
    """A finite box for outside optimisers, and a scale per parameter.

    Attributes:
        lower, upper: (n_params,) finite bounds, within the controller's `bounds()`.
        scale: (n_params,) > 0, a typical step of each parameter: an optimiser that works in
            theta / scale (CMA-ES's sigma, a mutation's spread) treats all parameters alike.
        periodic: (n_params,) bool, parameters whose effect repeats with the box's width
            (the sinusoid's phases): a value outside the box is the same as one inside it.
    """

    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray
    periodic: np.ndarray

    def contains(self, theta: np.ndarray) -> np.ndarray:
        """(P,) bool: which rows of (P, n_params) `theta` lie in the box."""
        theta = np.atleast_2d(theta)
        return cast(np.ndarray, ((theta >= self.lower) & (theta <= self.upper)).all(axis=1))  # axis=: an array


WEIGHT_BOX = 10.0  # the networks' search box: weights and biases on [-10, 10] x init_range (the engine's evolved ones reach 5.1)


def network_space(n_params: int, init_range: float) -> SearchSpace:
    """The search space of a network's weights and biases: [-WEIGHT_BOX, WEIGHT_BOX] x init_range, scale init_range."""
    box = WEIGHT_BOX * init_range
    return SearchSpace(np.full(n_params, -box), np.full(n_params, box), np.full(n_params, init_range), np.zeros(n_params, dtype=bool))


def split_layers(theta: np.ndarray, h: int, m: int, o: int) -> tuple[np.ndarray, ...]:
    """(P, n_params) of a one-hidden-layer network, row-major W1, b1, W2, b2, as W1 (P, h, m),
    b1 (P, h), W2 (P, o, h), b2 (P, o): m inputs, h hidden units, o outputs; contiguous arrays."""
    P = len(theta)
    w1, b1, w2, b2 = np.split(theta, np.cumsum([h * m, h, o * h]), axis=1)
    return tuple(np.ascontiguousarray(a) for a in (w1.reshape(P, h, m), b1, w2.reshape(P, o, h), b2))


class Policy:
    """A controller bound to a population's parameters; `act` is called once per control step."""

    def act(self, k: int, senses: np.ndarray | None, out: np.ndarray) -> np.ndarray:
        """Write the target sides of control step k.

        Args:
            k: control step, 0 .. n_sim - 1.
            senses: (P, n, 3) sensed (side m, speed m/s, acceleration m/s^2) per voxel at step
                k - 1, or None for a controller with `uses_sensing = False`.
            out: (P, n) array to write the target sides (m) into.

        Returns:
            `out`.
        """
        raise NotImplementedError


class Controller:
    """Base class: parameter count, random draw, bounds, side limits and a vectorised policy.

    Args:
        n_voxels: number of voxels n.
        s0_m: rest side s0.
        delta_s_m: the controller's side range +- delta_s around s0.
        frequency_hz: f, the frequency of the controller's sinusoid.
        control_period_s: dt, the time between control steps.
        **params: controller-specific values from the YAML's `params`.
    """

    uses_sensing: ClassVar[bool] = False
    # True: `load` also passes `voxels=`, the body's integer (x, y, z) cells in the robot's voxel
    # order (`Morphology.voxels`: voxel i is voxels[i]), for a controller wired to the body.
    needs_body: ClassVar[bool] = False

    def __init__(self, n_voxels: int, *, s0_m: float, delta_s_m: float, frequency_hz: float, control_period_s: float):
        self.n = int(n_voxels)
        self.s0 = float(s0_m)
        self.delta_s = float(delta_s_m)
        self.frequency_hz = float(frequency_hz)
        self.dt = float(control_period_s)
        if not self.delta_s > 0 or not self.delta_s < self.s0:
            raise ConfigError(f"controller.delta_s_m: must be in (0, s0 = {self.s0}), got {delta_s_m}")

    @property
    def n_params(self) -> int:
        """|theta|."""
        raise NotImplementedError

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-parameter (lower, upper), each (n_params,); +-inf where unbounded."""
        return np.full(self.n_params, -np.inf), np.full(self.n_params, np.inf)

    def search_space(self) -> SearchSpace:
        """A finite box and a scale per parameter, for optimisers that need them (`SearchSpace`).

        This default keeps the finite `bounds()` and, where a bound is infinite, takes the range
        of 256 draws of `random` (seeded, so always the same) widened three times about its
        centre; the scale is a quarter of the box. Built-in controllers state their own.
        """
        lo, hi = (b.astype(np.float64) for b in self.bounds())
        draws = self.random(np.random.default_rng(0), 256)
        centre, half = (draws.max(axis=0) + draws.min(axis=0)) / 2, 1.5 * (draws.max(axis=0) - draws.min(axis=0))
        half = np.where(half > 0, half, 1.0)
        lo = np.where(np.isfinite(lo), lo, centre - half)
        hi = np.where(np.isfinite(hi), hi, centre + half)
        return SearchSpace(lo, hi, (hi - lo) / 4, np.zeros(self.n_params, dtype=bool))

    def clip(self, theta: np.ndarray) -> np.ndarray:
        """Parameters clipped to `bounds`, (P, n_params) -> (P, n_params)."""
        lo, hi = self.bounds()
        return np.clip(theta, lo, hi)

    def random(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """Draw `size` random parameter vectors, (size, n_params)."""
        raise NotImplementedError

    def side_limits(self) -> tuple[float, float]:
        """Target sides are clipped to this range before they reach the robot (m)."""
        return self.s0 - self.delta_s, self.s0 + self.delta_s

    def bind(self, theta: np.ndarray) -> Policy:
        """A policy for the population `theta` (P, n_params)."""
        raise NotImplementedError

    def bind_group(self, theta: np.ndarray, tables, body: np.ndarray) -> Policy:
        """A policy for `theta` (P, n_params) where individual p drives body body[p] of a
        `vsr_mj.physics.group.BodyGroup` (its `tables`), all of this controller's n voxels.

        A controller that does not read the body (`needs_body` false) is the same on any of
        them: `bind`. One that does overrides this (the distributed one reads each body's
        neighbours); otherwise it cannot drive a group.
        """
        if self.needs_body:
            raise NotImplementedError(f"{type(self).__name__} reads its body and has no bind_group: it cannot drive a group of bodies")
        return self.bind(theta)

    def check(self, theta: np.ndarray) -> np.ndarray:
        """Return `theta` as a float (P, n_params) array, or raise InvalidParameters."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.ndim != 2 or theta.shape[1] != self.n_params:
            raise InvalidParameters(f"{type(self).__name__}: expected parameters of shape (P, {self.n_params}), got {theta.shape}")
        bad = ~np.isfinite(theta)
        if bad.any():
            p, j = np.argwhere(bad)[0]
            raise InvalidParameters(
                f"{type(self).__name__}: parameter {j} of individual {p} is {theta[p, j]}; "
                f"{int(bad.any(axis=1).sum())} of {len(theta)} individuals have NaN or infinite parameters"
            )
        limit = self._theta_limit()
        over = np.abs(theta) > limit
        if over.any():
            p, j = np.argwhere(over)[0]
            raise InvalidParameters(
                f"{type(self).__name__}: parameter {j} of individual {p} is {theta[p, j]:g}, beyond +-{limit[j]:g} "
                f"(a million times its search box, `search_space()`); {int(over.any(axis=1).sum())} of {len(theta)} individuals have such parameters"
            )
        return theta

    THETA_LIMIT = 1e6  # |theta_j| <= this x max(1, |lower_j|, |upper_j|) of the search space: no value near overflow

    def _theta_limit(self) -> np.ndarray:
        limit = getattr(self, "_limit", None)
        if limit is None:
            space = self.search_space()
            limit = self.THETA_LIMIT * np.maximum(1.0, np.maximum(np.abs(space.lower), np.abs(space.upper)))
            self._limit = limit
        return limit

    def describe(self) -> str:
        """A one-line summary for logs."""
        return f"{type(self).__name__}(n={self.n}, |theta|={self.n_params})"


# The built-in controllers, resolved without importing any module a record names.
BUILTIN = {
    "vsr_mj.controllers.nonsensing.NonSensing": "vsr_mj.controllers.nonsensing",
    "vsr_mj.controllers.sensing.Sensing": "vsr_mj.controllers.sensing",
    "vsr_mj.controllers.distributed.Distributed": "vsr_mj.controllers.distributed",
}


def resolve(path: str, allowed: Collection[str] | None = None) -> type[Controller]:
    """The Controller subclass that `path` ("package.module.Class") names.

    Args:
        path: the import path (`controller.cls`).
        allowed: None when `path` comes from the user's own config (any importable class);
            otherwise `path` comes from a record, which may be someone else's: only the
            built-in classes and those listed here are imported (importing runs the module's code).

    Raises:
        ConfigError: naming `controller.cls`.
    """
    path = str(path).replace(":", ".")
    module_name, _, cls_name = path.rpartition(".")
    if path in BUILTIN:
        module_name = BUILTIN[path]
    elif allowed is not None and path not in allowed:
        raise ConfigError(
            f"controller.cls: the record names {path!r}, which is not a built-in controller; importing it would run "
            f"code from outside vsr_mj. If you trust it, allow it: --allow-controller {path} (render, report, views.robustness), "
            f"allowed_controllers=[{path!r}] (the library)"
        )
    try:
        cls = getattr(importlib.import_module(module_name), cls_name)
    except (ImportError, AttributeError, ValueError) as e:
        raise ConfigError(f"controller.cls: cannot import {path!r} ({e})") from None
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ConfigError(f"controller.cls: {path!r} is not a vsr_mj.controllers.Controller subclass")
    return cls


def load(
    cfg: Any,
    n_voxels: int,
    control_period_s: float,
    allowed: Collection[str] | None = None,
    *,
    voxels: Sequence[Sequence[int]] | np.ndarray | None = None,
) -> Controller:
    """Instantiate the controller a `controller` config node names (`allowed`: see `resolve`).

    Args:
        voxels: the body's (n, 3) integer lattice cells in the robot's voxel order
            (`Morphology.voxels`); passed on, as a list of (x, y, z) tuples, only to a class with
            `needs_body = True`, which cannot be built without it.

    Raises:
        ConfigError: naming `controller.cls` or `controller.params.*` when the class cannot be
            found or rejects a parameter.
        ValueError: a class that needs the body and got no `voxels`, or not n of them.
    """
    cls = resolve(cfg.cls, allowed)
    cls_name = cls.__name__
    params = dict(cfg.params or {})
    body = {}
    if cls.needs_body:
        if voxels is None:
            raise ValueError(f"{cls_name} wires itself to the body: controllers.load needs voxels=, the body's lattice cells")
        cells = [tuple(int(c) for c in v) for v in voxels]
        if len(cells) != n_voxels or any(len(c) != 3 for c in cells):
            raise ValueError(f"{cls_name}: voxels= must be {n_voxels} (x, y, z) cells, got {len(cells)}")
        body["voxels"] = cells
    try:
        return cls(
            n_voxels,
            s0_m=cfg.s0_m,
            delta_s_m=cfg.delta_s_m,
            frequency_hz=cfg.frequency_hz,
            control_period_s=control_period_s,
            **body,
            **params,
        )
    except TypeError as e:
        raise ConfigError(f"controller.params: {cls_name} rejects {sorted(params)}: {e}") from None
