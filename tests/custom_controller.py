"""A user-written controller, as a plugin: one module and one YAML (tests/conf/controller/)."""

import time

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


class Patient(Constant):
    """`Constant`, slow by the clock but not on the CPU: each batch of individuals waits `wait_s`
    before it is simulated (a batch a generation). For a run that must outlast a clock (Slurm's
    time-limit tick) without keeping a core busy all that while."""

    def __init__(self, n_voxels, *, wait_s=0.05, **common):
        super().__init__(n_voxels, **common)
        self.wait_s = wait_s

    def bind(self, theta):
        time.sleep(self.wait_s)
        return super().bind(theta)
