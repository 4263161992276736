"""The Voxelyze file format: a body and its non-sensing controller as a `.vxa` for the paper's engine, and back.

The engine is Kriegman's Voxelyze fork that the paper used (`skriegman/how-devo-can-guide-evo`,
`evosoro/_voxcad`; `voxelyzeMain -f FILE.vxa` runs one file, VoxCAD opens it). A `.vxa` holds the
simulator's settings (`<Simulator>`), the world (`<Environment>`) and the body (`<VXC>`: the
lattice, the material palette and the `<Structure>`); a `.vxd` (VoxCAD's or voxcraft's data file)
holds the same `<VXC>` / `<Structure>` content, possibly without the rest. `write` writes a
`.vxa`; `read` reads either, as untrusted input.

How vsr_mj's quantities become the engine's, derived from its source (file and function named;
"the engine" below is that source, not a guess):

* Voxels. `<Structure Compression="ASCII_READABLE">`: one `<Layer>` per z (bottom first), each
  X_Voxels*Y_Voxels characters, x fastest, then y (`CVXC_Structure::ReadXML`); a character minus
  48 is the voxel's material, its position in `<Palette>` counted from 1, 0 empty. vsr_mj's
  lattice (x, y, z), z up, is the engine's; the engine numbers voxels in this layer order, vsr_mj
  sorts them by (x, y, z): values are matched by coordinates, never by position.
* Per-voxel values (`<PhaseOffset>`, `<InitialVoxelSize>`, `<TempAmpDamp>` in the `<Structure>`):
  one `<Layer>` per z, X_Voxels*Y_Voxels comma-separated numbers in the same order, read with
  `atof` where a voxel is (`CVXC_Structure::ReadXML`). Written as Python's `repr`, which C's
  `atof` and Python's `float` read back to the same double.
* Eq. 1, s_i(k) = s_i^0 + a sin(2 pi f k dt + phi_i). The engine sets each voxel's side every step
  (`CVXS_Voxel::EulerStep`) to
      L0 * CtrlTempFact + initialVoxelSize,
      CtrlTempFact = TempAmpDamp_i * TempAmplitude * sin(2 pi (t / TempPeriod + PhaseOffset_i)) * CTE * min(1, 1 + v_i),
  t = k dt (the simulator's time at the start of step k), `TempAmplitude` = `<TempAmp>` -
  `<TempBase>` (`CVX_Environment::ReadXML`), CTE the voxel's material's, L0 the lattice dimension.
  So: the phase is in cycles, PhaseOffset_i = phi_i / 2 pi (the engine's pi is 3.1415926 as a
  float, 5e-8 relatively short: a phase error below 3e-7 rad); f = 1 / TempPeriod; the amplitude
  a = TempAmplitude * CTE * L0 (`CTE` = 0.01, so TempAmplitude = a / (0.01 L0): 10 for the paper's
  1 mm on 1 cm).
* Rest sides. `<InitialVoxelSize>` holds a gene v_i: s_i^0 = max(MinTempFact, 1 + GrowthAmplitude
  v_i) * L0 (`CVX_Sim::ResetSimulation`), so v_i = (s_i^0 / L0 - 1) / GrowthAmplitude
  (GrowthAmplitude 0.75, Kriegman's). With a rest-size gene the engine scales a voxel's
  amplitude by min(1, 1 + v_i) (its "capped sigmoid", `EulerStep`): a shrunken voxel moves less.
  eq. 1 has one amplitude, so `write` cancels that factor with the per-voxel TempAmpDamp_i = 1 /
  min(1, 1 + v_i), and `read` refuses a file whose voxels' amplitudes differ.
* Side limits. The engine holds a side that would pass below MinTempFact L0 or above (1 +
  GrowthAmplitude) L0 (`EulerStep`): `write` refuses a controller whose sides s_i^0 +- a leave that range.
* Timing. A side chosen in step k acts on the bonds and the floor from step k + 1 (the engine's
  bonds are computed before its voxels move and take their new sides, `CVX_Sim::Integrate`):
  vsr_mj's `physics.command_acts=next_step`. The timestep is dt = DtFrac / (2 pi sqrt(k / m))
  with the engine's pi and k = E L0 the stiffest bond's axial stiffness, m = rho L0^3
  (`CVX_Sim::CalcMaxDt`; a body without bonds: k = E), so DtFrac = dt 2 pi sqrt(E L0 / m)
  (0.196696 for the paper's 0.14 ms).
* Stop condition. `<StopConditionType>` 1 stops when the step count exceeds
  `<StopConditionValue>` (`CVX_Sim::StopConditionMet`), after value + 1 steps: n steps are written
  as n - 1. `<InitCmTime>` 0: actuation from t = 0 and the CoM reference taken after the first
  step (`CVX_Sim::TimeStep`), which moves nothing along x (the bonds are at rest, gravity is
  vertical), so the distance is over the same n steps as vsr_mj's.
* Material and world from `vsr_mj.config.PhysicsConfig`: Lattice_Dim = side_m, Elastic_Mod,
  Density, Poissons_Ratio, uStatic / uDynamic (static / dynamic friction), BondDampingZ
  (link_damping_ratio), ColDampingZ (floor_damping_ratio), SlowDampingZ (global_damping_ratio);
  gravity -g and the floor on; self-collisions on (as evosoro writes them).
* Results. The stock engine's result file (`CVX_SimGA::WriteResultFile`, `<FitnessFileName>`)
  holds `FinalDist` (|CoM displacement in x, y| / L0) and `finalDistY`, not x with its sign; with
  `<SaveTraces>` and `<TimeBetweenTraces>` it also holds `<CMTrace>`, the CoM at the first step
  and then every TimeBetweenTraces. `write` sets it to (n - 1.5) dt, so the trace holds the CoM
  after the first and after the last step: `read_result` takes x from it and checks it against
  FinalDist. The engine prints numbers with 6 significant digits (0.1 um on a 0.1 m path).

What `read` refuses, each as one line naming the file (`ConfigError`): a file over
`MAX_FILE_BYTES` (before parsing), a DTD, an entity or an external reference (defusedxml), a
lattice beyond `MAX_EXTENT` per axis or `MAX_VOXELS` voxels, a malformed or missing layer, a
non-cubic lattice, a voxel of a material vsr_mj does not model (one material only: a second
with other properties, a passive one, CTE 0, a non-linear or compound one, named by ID and
Name), fixed or forced regions, and voxels whose amplitudes differ.
"""

from __future__ import annotations

from vsr_mj.body.vxa.format import (
    CTE,
    GROWTH_AMPLITUDE,
    MATERIAL_NAME,
    MAX_FILE_BYTES,
    MIN_TEMP_FACT,
    PI_ENGINE,
    TEMP_BASE,
    TWO_PI,
    EngineResult,
    Material,
    VxaBody,
)
from vsr_mj.body.vxa.reading import (
    read,
    read_result,
)
from vsr_mj.body.vxa.writing import (
    write,
)

__all__ = [
    "CTE",
    "EngineResult",
    "GROWTH_AMPLITUDE",
    "MATERIAL_NAME",
    "MAX_FILE_BYTES",
    "MIN_TEMP_FACT",
    "Material",
    "PI_ENGINE",
    "TEMP_BASE",
    "TWO_PI",
    "VxaBody",
    "read",
    "read_result",
    "write",
]
