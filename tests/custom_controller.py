"""A user-written controller, as a plugin: one module and one YAML (tests/conf/controller/)."""

import numpy as np

from vsr_mj.controllers import Controller, Policy


class Constant(Controller):
    """Every voxel held at its own evolved side: theta = (s_1, ..., s_n)."""

    def __init__(self, n_voxels, *, spread=1.0, **common):
        super().__init__(n_voxels, **common)
        self.spread = spread

    @property
    def n_params(self):
        return self.n

    def bounds(self):
        lo, hi = self.side_limits()
        return np.full(self.n, lo), np.full(self.n, hi)

    def random(self, rng, size):
        lo, hi = self.side_limits()
        return rng.uniform(lo, hi, (size, self.n))

    def bind(self, theta):
        theta = self.check(theta)
        return _Hold(theta.copy())


class _Hold(Policy):
    def __init__(self, sides):
        self.sides = sides

    def act(self, k, senses, out):
        out[...] = self.sides[: len(out)]
        return out
