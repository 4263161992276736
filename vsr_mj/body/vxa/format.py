"""The engine's constants and what a file holds (`Material`, `VxaBody`, `EngineResult`)."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np

MAX_FILE_BYTES = 16 * 2**20  # a .vxa, .vxd or result file (a 32^3 lattice with four value layers: ~2 MB)
GROWTH_AMPLITUDE = 0.75  # the rest-size gene's scale (Kriegman's); the largest side is (1 + it) L0
MIN_TEMP_FACT = 0.25  # the smallest side the engine lets a voxel take, in L0
CTE = 0.01  # the active material's thermal expansion (evosoro's): TempAmplitude = a / (CTE L0)
TEMP_BASE = 25.0  # the engine's base temperature (its default)
PI_ENGINE = 3.1415926  # the pi of the engine's CalcMaxDt
TWO_PI = 2.0 * math.pi
MATERIAL_NAME = "vsr_mj_active"
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


@dataclasses.dataclass(frozen=True)
class Material:
    """The one material of a body's voxels, as the file gives it (SI units)."""

    id: str
    name: str
    youngs_modulus_pa: float
    density_kg_m3: float
    poisson_ratio: float
    cte: float
    static_friction: float
    dynamic_friction: float


@dataclasses.dataclass(frozen=True)
class VxaBody:
    """What `read` found in a `.vxa` / `.vxd`.

    Attributes:
        path: the file.
        voxels: (n, 3) int64 lattice cells in vsr_mj's voxel order (sorted by x, y, z; minimum corner at the origin).
        lattice_dim_m: the voxel side L0 (m).
        material: the voxels' material.
        phases_rad: (n,) phi_i (rad) in voxel order, None if the file has no `<PhaseOffset>`.
        rest_sides_m: (n,) s_i^0 (m) in voxel order, None if it has no `<InitialVoxelSize>`.
        amplitude_m, frequency_hz: eq. 1's a and f (None without a thermal drive: a `.vxd`).
        dt_s, n_steps, gravity_m_s2: the simulation's timestep, length and gravity (None where absent).
        damping: `PhysicsConfig` field -> ratio, for those the file sets (BondDampingZ, ColDampingZ, SlowDampingZ).
    """

    path: Path
    voxels: np.ndarray
    lattice_dim_m: float
    material: Material
    phases_rad: np.ndarray | None = None
    rest_sides_m: np.ndarray | None = None
    amplitude_m: float | None = None
    frequency_hz: float | None = None
    dt_s: float | None = None
    n_steps: int | None = None
    gravity_m_s2: float | None = None
    damping: dict[str, float] = dataclasses.field(default_factory=dict)

    def theta(self) -> np.ndarray:
        """eq. 1's theta (s_1^0, phi_1, ..., s_n^0, phi_n): rest sides L0 and phases 0 where the file has none."""
        n = len(self.voxels)
        theta = np.empty(2 * n)
        theta[0::2] = self.lattice_dim_m if self.rest_sides_m is None else self.rest_sides_m
        theta[1::2] = 0.0 if self.phases_rad is None else self.phases_rad
        return theta


@dataclasses.dataclass(frozen=True)
class EngineResult:
    """The engine's result file: the CoM displacement along x and y (m) and the steps it covers."""

    dx_m: float
    dy_m: float
    n_steps: int
