"""The sensing controller of eq. 2-3: an MLP from every voxel's senses and a sinusoid to sides."""

from __future__ import annotations

import math

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.controllers import Controller, Policy, network_space, split_layers
from vsr_mj.physics import kernels


def hidden_units(n_voxels: int, ratio: float = 0.65) -> int:
    """h = round(ratio * n), rounding halves up (worm 3, biped 4, tripod 5 at 0.65)."""
    return max(1, int(np.floor(ratio * n_voxels + 0.5)))


class Sensing(Controller):
    """o = tanh(W2 relu(W1 x + b1) + b2), s_i(k) = s0 + delta_s o_i.

    x = (s_1, |v_1|, |v'_1|, ..., s_n, |v_n|, |v'_n|, sin(2 pi f k dt)) holds the senses of step
    k - 1 (raw SI values, as in the paper). theta is W1 (h, 3n+1), b1 (h), W2 (n, h), b2 (n),
    flattened in that order (row-major): |theta| = h(3n+1) + h + nh + n = h(4n+2) + n, i.e.
    58, 110, 178 for the worm, biped, tripod (the paper's 3(n+1)h + hn, without its rounding, is
    57, 108, 175). Weights and biases are drawn from U[-init, init] and unbounded.

    Args:
        hidden_ratio: h / n (the paper's 0.65).
        init_range: half-width of the uniform initial weights (1).
    """

    uses_sensing = True

    def __init__(self, n_voxels: int, *, hidden_ratio: float = 0.65, init_range: float = 1.0, **common):
        super().__init__(n_voxels, **common)
        if not (np.isfinite(hidden_ratio) and hidden_ratio > 0):
            raise ConfigError(f"controller.params.hidden_ratio: must be a finite number > 0, got {hidden_ratio}")
        if not (np.isfinite(init_range) and init_range > 0):
            raise ConfigError(f"controller.params.init_range: must be a finite number > 0, got {init_range}")
        self.h = hidden_units(self.n, hidden_ratio)
        self.n_inputs = 3 * self.n + 1
        self.init_range = float(init_range)

    @property
    def n_params(self) -> int:
        h, n = self.h, self.n
        return h * self.n_inputs + h + n * h + n

    def search_space(self):
        """Weights and biases on [-10, 10] x init_range, scale init_range (`controllers.network_space`)."""
        return network_space(self.n_params, self.init_range)

    def random(self, rng, size):
        return rng.uniform(-self.init_range, self.init_range, (size, self.n_params))

    def unpack(self, theta: np.ndarray):
        """Split (P, n_params) into W1 (P, h, 3n+1), b1 (P, h), W2 (P, n, h), b2 (P, n)."""
        return split_layers(theta, self.h, self.n_inputs, self.n)

    def bind(self, theta):
        w1, b1, w2, b2 = self.unpack(self.check(theta))
        return _MLPPolicy(w1, b1, w2, b2, self.s0, self.delta_s, 2.0 * np.pi * self.frequency_hz * self.dt)


class _MLPPolicy(Policy):
    def __init__(self, w1, b1, w2, b2, s0, delta_s, omega_dt):
        self.w1, self.b1, self.w2, self.b2 = w1, b1, w2, b2
        self.s0, self.delta_s, self.omega_dt = s0, delta_s, omega_dt

    def act(self, k, senses, out):
        drive = math.sin(self.omega_dt * k)
        return kernels.mlp(self.w1, self.b1, self.w2, self.b2, senses, drive, self.s0, self.delta_s, out)
