"""The distributed sensing controller: one small MLP, the same in every voxel, talking to its face neighbours."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from vsr_mj.body.morphology import FACE_OFFSETS, face_neighbours
from vsr_mj.config import ConfigError, is_integer
from vsr_mj.controllers import Controller, Policy, network_space, split_layers
from vsr_mj.physics import kernels

# normalize: speeds in units of this, accelerations in units of it per control step; the same
# constant as the gym's `normalize_obs` (vsr_mj.gym.SPEED_SCALE_M_S), so both see alike values.
SPEED_SCALE_M_S = 0.1


class Distributed(Controller):
    """y_i(k) = tanh(W2 relu(W1 x_i(k) + b1) + b2), s_i(k) = s0 + delta_s y_i,0(k), in every voxel i.

    One network, the same in every voxel (Medvet et al., GECCO 2020, "Evolution of distributed
    neural controllers for voxel-based soft robots"), so |theta| does not depend on the body.
    Voxel i's input x_i(k) has m = 4 + 6 ns entries (ns = `n_signals`):

    - 0..2: its own senses of step k - 1, normalised (`normalize: true`, the default) as the
      gym's `normalize_obs`: ((s_i - s0) / delta_s, |v_i| / 0.1 m/s, |v'_i| dt / 0.1 m/s), all
      of order 1; with `normalize: false`, raw SI values as the sensing controller's (m, m/s,
      m/s^2: the acceleration alone then spans thousands);
    - 3: the drive sin(2 pi f k dt);
    - 4 + d ns + c (d = 0..5 for +x, -x, +y, -y, +z, -z; c < ns): signal c that the neighbour
      across face d emitted toward voxel i at step k - 1; 0 where there is no neighbour, and
      at k = 0.

    Its output y_i(k) has 1 + 6 ns entries in [-1, 1]: y_i,0 sets the voxel's side; y_i,1+d ns+c
    is signal c sent across face d, which that neighbour reads at step k + 1 (a signal toward an
    empty cell is lost). The signals are the policy's state between control steps: `bind` gives
    a fresh policy (all signals 0), and `act(0, ...)` starts it over.

    theta is W1 (h, m), b1 (h), W2 (1 + 6 ns, h), b2 (1 + 6 ns), flattened in that order
    (row-major): |theta| = h m + h + (1 + 6 ns) h + 1 + 6 ns = h (6 + 12 ns) + 1 + 6 ns; 97 for
    the defaults (h = 5, ns = 1) on every body (the sensing controller: 58 / 110 / 178 for the
    worm, biped, tripod), 31 with ns = 0 (no signals: each voxel reacts to itself alone).
    Weights and biases are drawn from U[-init, init] and unbounded.

    Args:
        voxels: the body's integer (x, y, z) lattice cells, voxel i at voxels[i] (the robot's
            voxel order; `controllers.load` passes `Morphology.voxels`).
        n_signals: ns, signals per face direction (an integer >= 0).
        hidden: h, the hidden ReLU units (an integer >= 1).
        init_range: half-width of the uniform initial weights (1).
        normalize: feed the senses normalised (true) or raw.
    """

    uses_sensing = True
    needs_body = True

    def __init__(
        self,
        n_voxels: int,
        *,
        voxels: Sequence[Sequence[int]],
        n_signals: int = 1,
        hidden: int = 5,
        init_range: float = 1.0,
        normalize: bool = True,
        **common,
    ):
        super().__init__(n_voxels, **common)
        if not is_integer(n_signals, integral_float=True) or n_signals < 0:
            raise ConfigError(f"controller.params.n_signals: must be an integer >= 0 (signals per face), got {n_signals!r}")
        if not is_integer(hidden, integral_float=True) or hidden < 1:
            raise ConfigError(f"controller.params.hidden: must be an integer >= 1 (hidden units), got {hidden!r}")
        if isinstance(init_range, bool) or not (isinstance(init_range, int | float) and math.isfinite(init_range) and init_range > 0):
            raise ConfigError(f"controller.params.init_range: must be a finite number > 0, got {init_range!r}")
        if not isinstance(normalize, bool):
            raise ConfigError(f"controller.params.normalize: must be true or false, got {normalize!r}")
        cells = np.asarray(voxels, dtype=np.int64)
        if cells.shape != (self.n, 3):
            raise ValueError(f"Distributed: voxels must be {self.n} (x, y, z) cells, got an array of shape {cells.shape}")
        if len({tuple(c) for c in cells.tolist()}) != self.n:
            raise ValueError("Distributed: voxels has duplicate cells")
        self.voxels = cells
        self.neighbours = face_neighbours(cells)  # (n, 6), -1 where no neighbour
        self.n_signals, self.h = int(n_signals), int(hidden)
        self.n_inputs = 4 + len(FACE_OFFSETS) * self.n_signals
        self.n_outputs = 1 + len(FACE_OFFSETS) * self.n_signals
        self.init_range, self.normalize = float(init_range), normalize
        if normalize:  # input = (sense - centre) / scale
            self.centre = np.array([self.s0, 0.0, 0.0])
            self.scale = np.array([self.delta_s, SPEED_SCALE_M_S, SPEED_SCALE_M_S / self.dt])
        else:
            self.centre, self.scale = np.zeros(3), np.ones(3)

    @property
    def n_params(self) -> int:
        h, m, o = self.h, self.n_inputs, self.n_outputs
        return h * m + h + o * h + o

    def search_space(self):
        """Weights and biases on [-10, 10] x init_range, scale init_range (`controllers.network_space`)."""
        return network_space(self.n_params, self.init_range)

    def random(self, rng, size):
        return rng.uniform(-self.init_range, self.init_range, (size, self.n_params))

    def unpack(self, theta: np.ndarray):
        """Split (P, n_params) into W1 (P, h, m), b1 (P, h), W2 (P, 1 + 6 ns, h), b2 (P, 1 + 6 ns)."""
        return split_layers(theta, self.h, self.n_inputs, self.n_outputs)

    def bind(self, theta):
        w1, b1, w2, b2 = self.unpack(self.check(theta))
        return _DistributedPolicy(self, w1, b1, w2, b2, self.neighbours[None], np.zeros(len(w1), dtype=np.int64))

    def bind_group(self, theta, tables, body):
        """Individual p in body body[p] of a group: its neighbours are that body's (`tables.neighbours`)."""
        w1, b1, w2, b2 = self.unpack(self.check(theta))
        if tables.neighbours.shape[1] != self.n:
            raise ValueError(f"Distributed: a group of {tables.neighbours.shape[1]}-voxel bodies for a controller of {self.n} voxels")
        return _DistributedPolicy(self, w1, b1, w2, b2, tables.neighbours, np.ascontiguousarray(body, dtype=np.int64))

    def describe(self) -> str:
        return f"Distributed(n={self.n}, ns={self.n_signals}, h={self.h}, |theta|={self.n_params})"


class _DistributedPolicy(Policy):
    """Holds the signals in flight: `inbox` (P, n, 6, ns), those emitted at the previous step."""

    def __init__(self, c: Distributed, w1, b1, w2, b2, neighbours, body):
        self.w1, self.b1, self.w2, self.b2 = w1, b1, w2, b2
        self.c = c
        self.neighbours, self.body = neighbours, body  # (T, n, 6) and each individual's body in it
        self.omega_dt = 2.0 * np.pi * c.frequency_hz * c.dt
        shape = (len(w1), c.n, len(FACE_OFFSETS), c.n_signals)
        self.inbox, self.outbox = np.zeros(shape), np.zeros(shape)

    def act(self, k, senses, out):
        c, P = self.c, len(self.w1)
        if senses.shape != (P, c.n, 3) or out.shape != (P, c.n):
            raise ValueError(f"Distributed: bound to {P} individuals of {c.n} voxels, got senses {senses.shape} and out {out.shape}")
        if k == 0:
            self.inbox[:] = 0.0
        drive = math.sin(self.omega_dt * k)
        kernels.distributed_mlp(
            self.w1,
            self.b1,
            self.w2,
            self.b2,
            senses,
            c.centre,
            c.scale,
            drive,
            self.neighbours,
            self.body,
            self.inbox,
            self.outbox,
            c.s0,
            c.delta_s,
            out,
        )
        self.inbox, self.outbox = self.outbox, self.inbox  # this step's signals are read at the next
        return out
