"""An example of your own controller (README, "Controllers"): one module and one YAML file.

From the repository root, as the README's Quick start runs it:

    mkdir -p myconf/controller && printf 'name: mine\\ncls: examples.my_controller.Wave\\n' > myconf/controller/mine.yaml
    python -m vsr_mj.main --config-dir myconf controller=mine experiment=smoke
    python -m vsr_mj.render outputs/worm-even-mine/seed0 --allow-controller examples.my_controller.Wave

`python -m` puts the working folder on `sys.path`, so `examples.my_controller` imports from the
repository root; from another folder, put the one holding `examples/` on PYTHONPATH (or copy
this file into a package of yours and name that in `cls`). Keys under the YAML's `params:` come
in as keyword arguments (here `max_lag_rad`).
"""

from __future__ import annotations

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.controllers import Controller, Policy


class Wave(Controller):
    """A wave along the body: s_i(k) = s0 + a delta_s sin(2 pi f k dt - i lag) for the i-th voxel.

    theta = (a, lag), |theta| = 2 whatever the body: the amplitude a in [0, 1] (a fraction of
    delta_s) and the phase lag between consecutive voxels, lag in [-max_lag_rad, max_lag_rad].
    Open loop: it reads no senses (set `uses_sensing = True` to get them in `Policy.act`).

    Args:
        max_lag_rad: the largest phase lag between consecutive voxels (rad).
    """

    def __init__(self, n_voxels: int, *, max_lag_rad: float = np.pi, **common):
        super().__init__(n_voxels, **common)
        if not (np.isfinite(max_lag_rad) and max_lag_rad >= 0):  # an error names the key a user would change
            raise ConfigError(f"controller.params.max_lag_rad: must be a finite number >= 0, got {max_lag_rad!r}")
        self.max_lag = float(max_lag_rad)

    @property
    def n_params(self) -> int:
        return 2

    def bounds(self):
        return np.array([0.0, -self.max_lag]), np.array([1.0, self.max_lag])

    def random(self, rng, size):
        lo, hi = self.bounds()
        return rng.uniform(lo, hi, (size, self.n_params))

    def bind(self, theta):
        theta = self.check(theta)  # (P, 2), or InvalidParameters naming the bad one
        phase_lag = theta[:, 1:2] * np.arange(self.n)  # (P, n): voxel i lags i times lag
        return _WavePolicy(theta[:, 0:1] * self.delta_s, phase_lag, self.s0, 2.0 * np.pi * self.frequency_hz * self.dt)


class _WavePolicy(Policy):
    def __init__(self, amplitude_m: np.ndarray, phase_lag_rad: np.ndarray, s0: float, omega_dt: float):
        self.amplitude, self.phase_lag, self.s0, self.omega_dt = amplitude_m, phase_lag_rad, s0, omega_dt

    def act(self, k, senses, out):
        """Write the (P, n) target sides (m) of control step k into `out`."""
        np.sin(self.omega_dt * k - self.phase_lag, out=out)
        out *= self.amplitude
        out += self.s0
        return out
