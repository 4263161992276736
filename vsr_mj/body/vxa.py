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

import base64
import binascii
import dataclasses
import math
import re
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, ParseError

import numpy as np
from defusedxml import DefusedXmlException  # type: ignore[import-untyped]  # no stubs; pyproject adds only the dependency
from defusedxml.ElementTree import fromstring  # type: ignore[import-untyped]

from vsr_mj.body import morphology
from vsr_mj.config import MAX_EXTENT, MAX_VOXELS, ConfigError, MorphologyError, PhysicsConfig
from vsr_mj.system import records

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


# ----------------------------------------------------------------------------------------- reading
class _Doc:
    """A parsed file with error messages that name it."""

    def __init__(self, path: Path, root: Element):
        self.path, self.root = path, root

    def fail(self, what: str) -> ConfigError:
        return ConfigError(f"{self.path}: {what}")

    def number(self, el: Element | None, tag: str, default: float | None = None) -> float | None:
        """The finite number in `el`'s child `tag` (`default` if there is none)."""
        child = None if el is None else el.find(tag)
        if child is None:
            return default
        return _number(self, (child.text or "").strip(), tag)


def _number(doc: _Doc, text: str, where: str) -> float:
    if not _NUMBER.fullmatch(text):
        raise doc.fail(f"{where}: {text[:40]!r} is not a number")
    value = float(text)
    if not math.isfinite(value):
        raise doc.fail(f"{where}: {text[:40]!r} is not a finite number")
    return value


def _parse(path: Path, data: bytes) -> Element:
    try:
        return fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except DefusedXmlException as e:
        raise ConfigError(f"{path}: refused: the file declares a DTD, an entity or an external reference ({type(e).__name__})") from None
    except ParseError as e:
        raise ConfigError(f"{path}: not well-formed XML ({str(e).splitlines()[0]})") from None


def _read_bytes(path: Path) -> bytes:
    try:
        return records.read_bytes(path, MAX_FILE_BYTES)
    except records.RecordError as e:
        raise ConfigError(str(e)) from None


def read(path: Path | str) -> VxaBody:
    """Read a `.vxa` or `.vxd` as untrusted input (module docstring: what is refused).

    Raises:
        ConfigError: one line naming the file and what is wrong.
    """
    path = Path(path)
    doc = _Doc(path, _parse(path, _read_bytes(path)))
    root = doc.root
    if root.tag not in ("VXA", "VXD", "VXC"):
        raise doc.fail(f"the root element is <{root.tag[:40]}>, not <VXA>, <VXD> or <VXC>")
    vxc = root if root.tag == "VXC" else root.find("VXC")
    if vxc is None:
        vxc = root  # a .vxd may hold <Lattice>, <Palette> and <Structure> at its top
    structure = vxc.find("Structure")
    if structure is None:
        raise doc.fail("no <Structure> (the voxels)")
    lattice = vxc.find("Lattice")
    L0 = doc.number(lattice, "Lattice_Dim", 0.001)  # the engine's default
    assert L0 is not None
    if not L0 > 0:
        raise doc.fail(f"Lattice_Dim: {L0!r} is not a positive side")
    for tag, want in (
        ("X_Dim_Adj", 1.0),
        ("Y_Dim_Adj", 1.0),
        ("Z_Dim_Adj", 1.0),
        ("X_Line_Offset", 0.0),
        ("Y_Line_Offset", 0.0),
        ("X_Layer_Offset", 0.0),
        ("Y_Layer_Offset", 0.0),
    ):
        if doc.number(lattice, tag, want) != want:
            raise doc.fail(f"Lattice: {tag} must be {want:g}: vsr_mj's lattice is cubic with no offsets")
    shape = []
    for tag in ("X_Voxels", "Y_Voxels", "Z_Voxels"):
        v = doc.number(structure, tag, 1.0)
        assert v is not None
        if not (v.is_integer() and 1 <= v <= MAX_EXTENT):
            raise doc.fail(f"Structure: {tag} = {v:g}: the lattice must be 1 to {MAX_EXTENT} voxels along each axis (MAX_EXTENT)")
        shape.append(int(v))
    nx, ny, nz = shape
    per_layer = nx * ny
    mats = _layer_bytes(doc, structure, per_layer, nz)
    cells = np.argwhere(mats.reshape(nz, ny, nx) > 0)[:, ::-1]  # (x, y, z) in the engine's (z, y, x) order
    if len(cells) > MAX_VOXELS:
        raise doc.fail(f"Structure: {len(cells)} voxels, more than the bound of {MAX_VOXELS} (MAX_VOXELS)")
    if len(cells) == 0:
        raise doc.fail("Structure: the lattice holds no voxel")
    flat = (cells[:, 2] * ny + cells[:, 1]) * nx + cells[:, 0]  # each voxel's position in the layers
    material = _material(doc, vxc, sorted({int(m) for m in mats[flat]}))
    _refuse_regions(doc, root.find("Environment"))
    try:  # the body layer's own validation: face-connected, at least 2 voxels
        morph = morphology.from_voxels(cells.tolist(), name=path.stem, key=f"{path}: Structure")
    except MorphologyError as e:
        raise ConfigError(str(e)) from None
    lo = cells.min(axis=0)
    order = [int(np.flatnonzero((cells == v + lo).all(axis=1))[0]) for v in morph.voxels]  # file voxel of each vsr_mj voxel
    values = {
        tag: _value_layers(doc, structure, tag, per_layer, nz, flat[order]) for tag in ("PhaseOffset", "InitialVoxelSize", "TempAmpDamp")
    }
    env = root.find("Environment")
    sim = root.find("Simulator")
    growth = doc.number(env, "GrowthAmplitude")
    min_fact = doc.number(sim, "MinTempFact", 0.1)  # the engine's default
    assert min_fact is not None
    rest = genes = None
    if values["InitialVoxelSize"] is not None:
        if growth is None:
            raise doc.fail("InitialVoxelSize is given but no GrowthAmplitude: the rest sides are undefined")
        genes = values["InitialVoxelSize"]
        rest = np.maximum(min_fact, 1.0 + growth * genes) * L0
    phases = None if values["PhaseOffset"] is None else values["PhaseOffset"] * TWO_PI
    body = VxaBody(path=path, voxels=np.array(morph.voxels), lattice_dim_m=L0, material=material, phases_rad=phases, rest_sides_m=rest)
    return _with_simulation(doc, body, env, sim, genes, values["TempAmpDamp"])


def _layer_bytes(doc: _Doc, structure: Element, per_layer: int, nz: int) -> np.ndarray:
    """Each cell's material index, layer after layer (`CVXC_Structure::ReadXML`'s compressions)."""
    data = structure.find("Data")
    layers = [] if data is None else data.findall("Layer")
    if len(layers) != nz:
        raise doc.fail(f"Structure/Data: {len(layers)} layers, Z_Voxels says {nz}")
    compression = structure.get("Compression", "BASE64")
    out = []
    for z, layer in enumerate(layers):
        raw = (layer.text or "").strip()
        try:
            if compression == "ASCII_READABLE":
                cells = bytes(b - 48 for b in raw.encode("latin-1"))
            elif compression == "ZLIB":
                inflater = zlib.decompressobj()
                cells = inflater.decompress(base64.b64decode(raw, validate=True), per_layer + 1)  # bounded: no decompression bomb
            elif compression == "BASE64":
                cells = base64.b64decode(raw, validate=True)
            else:
                raise doc.fail(f"Structure: Compression {compression[:40]!r} is not ASCII_READABLE, ZLIB or BASE64")
        except (ValueError, binascii.Error, zlib.error) as e:
            raise doc.fail(f"Structure/Data/Layer {z}: malformed ({str(e).splitlines()[0][:80]})") from None
        if len(cells) != per_layer:
            raise doc.fail(f"Structure/Data/Layer {z}: {len(cells)} cells, X_Voxels x Y_Voxels is {per_layer}")
        out.append(np.frombuffer(cells, dtype=np.uint8))
    return np.concatenate(out)


def _value_layers(doc: _Doc, structure: Element, tag: str, per_layer: int, nz: int, at: np.ndarray) -> np.ndarray | None:
    """A per-voxel value block (`<PhaseOffset>` ...) at the cells `at`, None if the file has none."""
    block = structure.find(tag)
    if block is None:
        return None
    layers = block.findall("Layer")
    if len(layers) != nz:
        raise doc.fail(f"Structure/{tag}: {len(layers)} layers, Z_Voxels says {nz}")
    values = np.empty(nz * per_layer)
    for z, layer in enumerate(layers):
        items = (layer.text or "").split(",")
        if len(items) == per_layer + 1 and not items[-1].strip():
            items = items[:-1]  # evosoro ends a layer with a comma
        if len(items) != per_layer:
            raise doc.fail(f"Structure/{tag}/Layer {z}: {len(items)} values, X_Voxels x Y_Voxels is {per_layer}")
        values[z * per_layer : (z + 1) * per_layer] = [_number(doc, s.strip(), f"Structure/{tag}/Layer {z}") for s in items]
    return values[at]


def _material(doc: _Doc, vxc: Element, used: list[int]) -> Material:
    """The one material the voxels use, or a refusal naming the one vsr_mj does not model."""
    palette = vxc.find("Palette")
    mats = [] if palette is None else palette.findall("Material")
    found: Material | None = None
    for index in used:
        if index > len(mats):
            raise doc.fail(f"Structure: a voxel of material {index}, but the palette has {len(mats)} materials")
        el = mats[index - 1]
        label = f"material ID {el.get('ID', str(index))[:20]!r} Name {((el.findtext('Name') or '').strip())[:40]!r}"
        kind = doc.number(el, "MatType", 0.0)
        mech = el.find("Mechanical")
        if kind != 0 or mech is None:
            raise doc.fail(f"{label}: a compound or external material (MatType {kind:g}); vsr_mj models one plain material")
        if doc.number(mech, "MatModel", 0.0) != 0:
            raise doc.fail(f"{label}: not linear elastic (MatModel {doc.number(mech, 'MatModel'):g}); vsr_mj models a linear one")
        vals = {
            k: doc.number(mech, tag, 0.0)
            for k, tag in (
                ("youngs_modulus_pa", "Elastic_Mod"),
                ("density_kg_m3", "Density"),
                ("poisson_ratio", "Poissons_Ratio"),
                ("cte", "CTE"),
                ("static_friction", "uStatic"),
                ("dynamic_friction", "uDynamic"),
            )
        }
        mat = Material(id=el.get("ID", str(index))[:20], name=(el.findtext("Name") or "").strip()[:40], **vals)  # type: ignore[arg-type]
        if not (mat.youngs_modulus_pa > 0 and mat.density_kg_m3 > 0):
            raise doc.fail(f"{label}: Elastic_Mod and Density must be positive")
        if mat.cte <= 0:
            raise doc.fail(f"{label}: CTE {mat.cte:g}: a passive material (it does not actuate); vsr_mj's voxels are all active")
        if doc.number(mech, "MaterialTempPhase", 0.0) != 0:
            raise doc.fail(f"{label}: a MaterialTempPhase; vsr_mj's phases are per voxel")
        if found is None:
            found = mat
        elif dataclasses.replace(mat, id=found.id, name=found.name) != found:
            raise doc.fail(f"{label}: a second material unlike {found.id!r} {found.name!r}; vsr_mj models one material")
    assert found is not None  # `used` is not empty
    return found


def _refuse_regions(doc: _Doc, env: Element | None) -> None:
    """Fixed or forced regions hold or push voxels: vsr_mj's robots are free."""
    if env is None:
        return
    for block, tag in (("Boundary_Conditions", "NumBCs"), ("Fixed_Regions", "NumFixed"), ("Forced_Regions", "NumForced")):
        el = env.find(block)
        if el is not None and (doc.number(el, tag, 0.0) or el.find("FRegion") is not None):
            raise doc.fail(f"Environment/{block}: fixed or forced regions; vsr_mj's robots are free (none may be held or pushed)")


def _with_simulation(
    doc: _Doc, body: VxaBody, env: Element | None, sim: Element | None, genes: np.ndarray | None, damp: np.ndarray | None
) -> VxaBody:
    """The simulation's part of the file: eq. 1's amplitude and frequency, dt, the step count, gravity."""
    out: dict[str, Any] = {}
    thermal = None if env is None else env.find("Thermal")
    if thermal is not None and doc.number(thermal, "TempEnabled", 0.0) and doc.number(thermal, "VaryTempEnabled", 0.0):
        base = doc.number(thermal, "TempBase", TEMP_BASE)
        amp = doc.number(thermal, "TempAmplitude")
        if amp is None:
            amp = (doc.number(thermal, "TempAmp", base) or 0.0) - (base or 0.0)  # the older tag, as the engine reads it
        period = doc.number(thermal, "TempPeriod", 0.1)
        assert period is not None
        if not period > 0:
            raise doc.fail(f"Environment/Thermal/TempPeriod: {period!r} is not a positive period")
        a = amp * body.material.cte * body.lattice_dim_m
        scale = np.ones(len(body.voxels)) if damp is None else damp.copy()
        if genes is not None:
            scale *= np.minimum(1.0, 1.0 + genes)
        if not np.allclose(scale, 1.0, rtol=0, atol=1e-9):
            i = int(np.argmax(np.abs(scale - 1.0)))
            raise doc.fail(
                f"voxel {body.voxels[i].tolist()} moves {scale[i]:.6g} times the others' amplitude (TempAmpDamp, InitialVoxelSize): "
                "eq. 1 has one amplitude for every voxel"
            )
        if a < 0:
            raise doc.fail("Environment/Thermal: a negative amplitude; write it as a positive one with every phase shifted by half a cycle")
        out.update(amplitude_m=a, frequency_hz=1.0 / period)
    if sim is not None:
        frac = doc.number(sim.find("Integration"), "DtFrac")
        m = body.material
        if frac is not None:
            if not frac > 0:
                raise doc.fail(f"Simulator/Integration/DtFrac: {frac!r} is not positive")
            out["dt_s"] = _dt_of(frac, m.youngs_modulus_pa, body.lattice_dim_m, m.density_kg_m3, len(body.voxels))
        stop = sim.find("StopCondition")
        if doc.number(stop, "StopConditionType") == 1:
            value = doc.number(stop, "StopConditionValue", 0.0)
            assert value is not None
            if not 0 <= value < 10**9:
                raise doc.fail(f"Simulator/StopCondition/StopConditionValue: {value!r} steps is not a step count")
            out["n_steps"] = int(value + 0.5) + 1  # the engine stops after value + 1 steps
        damping = sim.find("Damping")
        out["damping"] = {
            key: v
            for key, tag in (
                ("link_damping_ratio", "BondDampingZ"),
                ("floor_damping_ratio", "ColDampingZ"),
                ("global_damping_ratio", "SlowDampingZ"),
            )
            if (v := doc.number(damping, tag)) is not None
        }
    gravity = None if env is None else env.find("Gravity")
    if gravity is not None and doc.number(gravity, "GravEnabled", 0.0):
        out["gravity_m_s2"] = -(doc.number(gravity, "GravAcc", -9.81) or 0.0)
    return dataclasses.replace(body, **out)


def read_result(path: Path | str, lattice_dim_m: float) -> EngineResult:
    """The engine's result file (module docstring): the CoM displacement along x (signed) and y, from its trace.

    Args:
        lattice_dim_m: the file's L0, the unit of the result's FinalDist.

    Raises:
        ConfigError: the file is missing, too large, not the engine's result, or its trace has
            fewer than two points or disagrees with its own FinalDist.
    """
    path = Path(path)
    doc = _Doc(path, _parse(path, _read_bytes(path)))
    fitness = doc.root.find("Fitness")
    if doc.root.tag != "Voxelyze_Sim_Result" or fitness is None:
        raise doc.fail("not a Voxelyze result file (<Voxelyze_Sim_Result><Fitness>)")
    steps = doc.root.findall("CMTrace/TraceStep")
    if len(steps) < 2:
        raise doc.fail("the CoM trace has fewer than 2 points (SaveTraces, TimeBetweenTraces)")
    (t0, x0, y0), (t1, x1, y1) = ([_required(doc, s, t) for t in ("Time", "TraceX", "TraceY")] for s in (steps[0], steps[-1]))
    dx, dy = x1 - x0, y1 - y0
    final = _required(doc, fitness, "FinalDist") * lattice_dim_m  # |dxy| since the first step, in L0
    if abs(final - math.hypot(dx, dy)) > 1e-6 + 1e-4 * final:  # both printed with 6 significant digits
        raise doc.fail(f"the CoM trace ({math.hypot(dx, dy)!r} m) disagrees with FinalDist ({final!r} m)")
    if not t0 > 0:
        raise doc.fail(f"the CoM trace starts at time {t0!r}, not after the first step")
    return EngineResult(dx_m=dx, dy_m=dy, n_steps=int(round(t1 / t0)))  # the first point is after one step of dt


def _required(doc: _Doc, el: Element, tag: str) -> float:
    value = doc.number(el, tag)
    if value is None:
        raise doc.fail(f"<{el.tag}> has no <{tag}>")
    return value
