"""The non-sensing controller of eq. 1: a sinusoid per voxel with evolved phase and rest side."""

from __future__ import annotations

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.controllers import Controller, Policy, SearchSpace
from vsr_mj.physics import kernels


class NonSensing(Controller):
    """s_i(k) = s_i^0 + a sin(2 pi f k dt + phi_i).

    theta = (s_1^0, phi_1, ..., s_n^0, phi_n), |theta| = 2n. s_i^0 is drawn from and clipped to
    [s0 - delta_s, s0 + delta_s] (m); phi_i is drawn from U[0, 2 pi) (rad) and unbounded.

    Args:
        amplitude_m: a, the sinusoid's amplitude (m).
    """

    def __init__(self, n_voxels: int, *, amplitude_m: float = 0.001, **common):
        super().__init__(n_voxels, **common)
        if not (np.isfinite(amplitude_m) and amplitude_m >= 0):
            raise ConfigError(f"controller.params.amplitude_m: must be a finite number >= 0, got {amplitude_m}")
        self.amplitude = float(amplitude_m)

    @property
    def n_params(self) -> int:
        return 2 * self.n

    def bounds(self):
        lo, hi = np.full(self.n_params, -np.inf), np.full(self.n_params, np.inf)
        lo[0::2], hi[0::2] = self.s0 - self.delta_s, self.s0 + self.delta_s
        return lo, hi

    def search_space(self):
        """Rest sides on their range (scale delta_s), phases on [0, 2 pi] (scale pi, periodic)."""
        lo, hi = self.bounds()
        lo[1::2], hi[1::2] = 0.0, 2.0 * np.pi
        scale = np.empty(self.n_params)
        scale[0::2], scale[1::2] = self.delta_s, np.pi
        periodic = np.zeros(self.n_params, dtype=bool)
        periodic[1::2] = True
        return SearchSpace(lo, hi, scale, periodic)

    def random(self, rng, size):
        theta = np.empty((size, self.n_params))
        theta[:, 0::2] = rng.uniform(self.s0 - self.delta_s, self.s0 + self.delta_s, (size, self.n))
        theta[:, 1::2] = rng.uniform(0.0, 2.0 * np.pi, (size, self.n))
        return theta

    def side_limits(self):
        a = self.amplitude
        return self.s0 - self.delta_s - a, self.s0 + self.delta_s + a

    def bind(self, theta):
        theta = self.check(theta)
        return _SinePolicy(theta[:, 0::2].copy(), theta[:, 1::2].copy(), self.amplitude, 2.0 * np.pi * self.frequency_hz * self.dt)


class _SinePolicy(Policy):
    def __init__(self, rest: np.ndarray, phase: np.ndarray, amplitude: float, omega_dt: float):
        self.rest, self.phase, self.amplitude, self.omega_dt = rest, phase, amplitude, omega_dt

    def act(self, k, senses, out):
        return kernels.sines(self.rest, self.phase, self.amplitude, self.omega_dt * k, out)
