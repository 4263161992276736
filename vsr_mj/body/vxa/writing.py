"""A body and its non-sensing controller as a `.vxa` (`write`), with the numbers chosen to read back to θ."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from vsr_mj.body.vxa.format import (
    CTE,
    GROWTH_AMPLITUDE,
    MATERIAL_NAME,
    MIN_TEMP_FACT,
    PI_ENGINE,
    TEMP_BASE,
    TWO_PI,
)
from vsr_mj.config import MAX_EXTENT, MAX_VOXELS, ConfigError, PhysicsConfig
from vsr_mj.system import records


# ----------------------------------------------------------------------------------------- writing
def write(
    path: Path | str,
    voxels: np.ndarray | Sequence[Sequence[int]],
    phases_rad: np.ndarray | Sequence[float],
    rest_sides_m: np.ndarray | Sequence[float],
    *,
    physics: PhysicsConfig | None = None,
    dt_s: float = 1.4e-4,
    n_steps: int = 10_000,
    frequency_hz: float = 40.0,
    amplitude_m: float = 0.001,
    gravity_m_s2: float = 9.8,
    result_file: str | None = None,
) -> Path:
    """Write a body and its eq. 1 controller as a `.vxa` the engine and VoxCAD run; return the path.

    Args:
        path: the file (written atomically: the old one or the new one, never half).
        voxels: (n, 3) integer lattice cells; phases_rad, rest_sides_m: (n,) phi_i (rad) and s_i^0 (m), in that order.
        physics: material, damping and friction (default: vsr_mj's defaults, the paper's engine).
        dt_s, n_steps: the timestep and the number of steps the engine is to take.
        frequency_hz, amplitude_m: eq. 1's f and a.
        gravity_m_s2: g, downwards.
        result_file: where the engine writes its result (`<FitnessFileName>`; relative paths are the
            engine's working folder's); default: this file's name with `.result.xml`.

    Raises:
        ConfigError: a value the engine cannot run (named): sides outside its range, a
            non-positive timestep, frequency or step count, a lattice beyond the bounds.
    """
    path = Path(path)
    physics = physics or PhysicsConfig()
    vox = np.asarray(voxels, dtype=np.int64).reshape(-1, 3)
    n = len(vox)
    phases = np.asarray(phases_rad, dtype=np.float64).reshape(-1)
    rest = np.asarray(rest_sides_m, dtype=np.float64).reshape(-1)
    if len(phases) != n or len(rest) != n:
        raise ConfigError(f"{path}: {n} voxels but {len(phases)} phases and {len(rest)} rest sides")
    if not 1 <= n <= MAX_VOXELS or vox.min() < 0 or vox.max() >= MAX_EXTENT:
        raise ConfigError(f"{path}: the body must be 1 to {MAX_VOXELS} voxels at cells 0 to {MAX_EXTENT - 1}")
    if len({tuple(v) for v in vox.tolist()}) != n:
        raise ConfigError(f"{path}: duplicate voxels")
    for name, v, ok in (
        ("dt_s", dt_s, dt_s > 0),
        ("n_steps", n_steps, n_steps >= 1 and float(n_steps).is_integer()),
        ("frequency_hz", frequency_hz, frequency_hz > 0),
        ("amplitude_m", amplitude_m, amplitude_m >= 0),
        ("gravity_m_s2", gravity_m_s2, gravity_m_s2 >= 0),
    ):
        if not (math.isfinite(v) and ok):
            raise ConfigError(f"{path}: {name} = {v!r} is not a value the engine can run")
    if not (np.isfinite(phases).all() and np.isfinite(rest).all()):
        raise ConfigError(f"{path}: the phases and rest sides must be finite numbers")
    L0 = physics.side_m
    lo, hi = MIN_TEMP_FACT * L0, (1.0 + GROWTH_AMPLITUDE) * L0
    bad = np.flatnonzero((rest - amplitude_m < lo) | (rest + amplitude_m > hi))
    if len(bad):
        i = int(bad[0])
        raise ConfigError(
            f"{path}: voxel {vox[i].tolist()}: sides {rest[i]!r} +- {amplitude_m!r} m leave the engine's range "
            f"[{lo!r}, {hi!r}] m (MinTempFact {MIN_TEMP_FACT} and 1 + GrowthAmplitude {1 + GROWTH_AMPLITUDE} times the side)"
        )
    genes = np.array([_preimage(lambda v: _rest_of(v, L0), s, (s / L0 - 1.0) / GROWTH_AMPLITUDE) for s in rest])
    cycles = np.array([_preimage(lambda c: c * TWO_PI, p, p / TWO_PI) for p in phases])
    damp = 1.0 / np.minimum(1.0, 1.0 + genes)  # cancels the engine's amplitude scaling of a shrunken voxel
    temp_amplitude = _preimage(lambda t: t * CTE * L0, amplitude_m, amplitude_m / (CTE * L0))
    period = _preimage(lambda t: 1.0 / t, frequency_hz, 1.0 / frequency_hz)
    n_steps = int(n_steps)
    dt = _dt_of(1.0, physics.youngs_modulus_pa, L0, physics.density_kg_m3, n)
    frac = _preimage(lambda f: f * dt, dt_s, dt_s / dt)
    trace_every = max(n_steps - 1.5, 0.5) * dt_s  # the trace: the first step and the last (module docstring)
    ext = vox.max(axis=0) + 1
    where = {tuple(v): i for i, v in enumerate(vox.tolist())}
    cells = [(x, y, z) for z in range(ext[2]) for y in range(ext[1]) for x in range(ext[0])]

    def layers(values: np.ndarray | None) -> str:
        out = []
        for z in range(ext[2]):
            row = cells[z * ext[0] * ext[1] : (z + 1) * ext[0] * ext[1]]
            if values is None:
                text = "".join("1" if c in where else "0" for c in row)
            else:
                text = ",".join(repr(float(values[where[c]])) if c in where else "0" for c in row)
            out.append(f"      <Layer><![CDATA[{text}]]></Layer>\n")
        return "".join(out)

    result = result_file if result_file is not None else path.with_suffix(".result.xml").name
    if any(ch in result for ch in "<>&]\n\r"):
        raise ConfigError(f"{path}: result file name {result!r} cannot go into XML")
    p = physics
    text = f"""<?xml version="1.0" encoding="ISO-8859-1"?>
<!-- Written by vsr_mj (vsr_mj.body.vxa): a voxel-based soft robot and its non-sensing controller (eq. 1). -->
<VXA Version="1.0">
<Simulator>
  <Integration><Integrator>0</Integrator><DtFrac>{frac!r}</DtFrac></Integration>
  <Damping><BondDampingZ>{p.link_damping_ratio!r}</BondDampingZ><ColDampingZ>{p.floor_damping_ratio!r}</ColDampingZ><SlowDampingZ>{p.global_damping_ratio!r}</SlowDampingZ></Damping>
  <Collisions><SelfColEnabled>1</SelfColEnabled><ColSystem>3</ColSystem><CollisionHorizon>2</CollisionHorizon></Collisions>
  <Features><FluidDampEnabled>0</FluidDampEnabled><PoissonKickBackEnabled>0</PoissonKickBackEnabled><EnforceLatticeEnabled>0</EnforceLatticeEnabled><VolumeEffectsEnabled>0</VolumeEffectsEnabled></Features>
  <StopCondition>
    <StopConditionType>1</StopConditionType>
    <StopConditionValue>{n_steps - 1}</StopConditionValue>
    <AfterlifeTime>0</AfterlifeTime>
    <MidLifeFreezeTime>0</MidLifeFreezeTime>
    <InitCmTime>0</InitCmTime>
  </StopCondition>
  <EquilibriumMode><EquilibriumModeEnabled>0</EquilibriumModeEnabled></EquilibriumMode>
  <GA><WriteFitnessFile>1</WriteFitnessFile><FitnessFileName>{result}</FitnessFileName></GA>
  <MinTempFact>{MIN_TEMP_FACT!r}</MinTempFact>
</Simulator>
<Environment>
  <Boundary_Conditions><NumBCs>0</NumBCs></Boundary_Conditions>
  <Gravity><GravEnabled>1</GravEnabled><GravAcc>{-gravity_m_s2!r}</GravAcc><FloorEnabled>1</FloorEnabled></Gravity>
  <Thermal><TempEnabled>1</TempEnabled><TempAmplitude>{temp_amplitude!r}</TempAmplitude><TempBase>{TEMP_BASE!r}</TempBase><VaryTempEnabled>1</VaryTempEnabled><TempPeriod>{period!r}</TempPeriod></Thermal>
  <GrowthAmplitude>{GROWTH_AMPLITUDE!r}</GrowthAmplitude>
  <SaveTraces>1</SaveTraces>
  <TimeBetweenTraces>{trace_every!r}</TimeBetweenTraces>
</Environment>
<VXC Version="0.94">
  <Lattice><Lattice_Dim>{L0!r}</Lattice_Dim><X_Dim_Adj>1</X_Dim_Adj><Y_Dim_Adj>1</Y_Dim_Adj><Z_Dim_Adj>1</Z_Dim_Adj><X_Line_Offset>0</X_Line_Offset><Y_Line_Offset>0</Y_Line_Offset><X_Layer_Offset>0</X_Layer_Offset><Y_Layer_Offset>0</Y_Layer_Offset></Lattice>
  <Voxel><Vox_Name>BOX</Vox_Name><X_Squeeze>1</X_Squeeze><Y_Squeeze>1</Y_Squeeze><Z_Squeeze>1</Z_Squeeze></Voxel>
  <Palette>
    <Material ID="1">
      <MatType>0</MatType>
      <Name>{MATERIAL_NAME}</Name>
      <Display><Red>1</Red><Green>0</Green><Blue>0</Blue><Alpha>1</Alpha></Display>
      <Mechanical><MatModel>0</MatModel><Elastic_Mod>{p.youngs_modulus_pa!r}</Elastic_Mod><Plastic_Mod>0</Plastic_Mod><Yield_Stress>0</Yield_Stress><FailModel>0</FailModel><Fail_Stress>0</Fail_Stress><Fail_Strain>0</Fail_Strain><Density>{p.density_kg_m3!r}</Density><Poissons_Ratio>{p.poisson_ratio!r}</Poissons_Ratio><CTE>{CTE!r}</CTE><uStatic>{p.static_friction!r}</uStatic><uDynamic>{p.dynamic_friction!r}</uDynamic></Mechanical>
    </Material>
  </Palette>
  <Structure Compression="ASCII_READABLE">
    <X_Voxels>{ext[0]}</X_Voxels>
    <Y_Voxels>{ext[1]}</Y_Voxels>
    <Z_Voxels>{ext[2]}</Z_Voxels>
    <Data>
{layers(None)}    </Data>
    <PhaseOffset>
{layers(cycles)}    </PhaseOffset>
    <InitialVoxelSize>
{layers(genes)}    </InitialVoxelSize>
    <TempAmpDamp>
{layers(damp)}    </TempAmpDamp>
  </Structure>
</VXC>
</VXA>
"""
    return records.write_text(path, text)


def _dt_of(frac: float, E: float, L0: float, rho: float, n_voxels: int) -> float:
    """The engine's timestep for `frac` = DtFrac (`CVX_Sim::CalcMaxDt`, in its order of operations)."""
    k = E * L0 if n_voxels > 1 else E  # a face-connected body of 2 or more voxels has bonds
    return frac * (1.0 / (math.sqrt(k / (rho * L0**3)) * 2 * PI_ENGINE))


def _rest_of(gene: float, L0: float) -> float:
    """The engine's rest side for a rest-size gene (`CVX_Sim::ResetSimulation`; MinTempFact applied by the caller)."""
    return (1.0 + GROWTH_AMPLITUDE * gene) * L0


def _preimage(f: Callable[[float], float], target: float, guess: float, width: int = 256) -> float:
    """A double x near `guess` with f(x) == target exactly, where one lies within `width` ulps; else `guess`.

    So that what the file stores reads back (`read`) to the very double that was written: theta
    survives vsr_mj -> .vxa -> vsr_mj bit for bit wherever a stored value can give it.
    """
    if not math.isfinite(guess) or f(guess) == target:
        return guess
    lo = hi = guess
    for _ in range(width):
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        if f(lo) == target:
            return lo
        if f(hi) == target:
            return hi
    return guess
