"""`.vxa` / `.vxd` files read as untrusted input (`read`), and the engine's result file (`read_result`)."""

from __future__ import annotations

import base64
import binascii
import dataclasses
import math
import zlib
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, ParseError

import numpy as np
from defusedxml import DefusedXmlException
from defusedxml.ElementTree import fromstring

from vsr_mj.body import morphology
from vsr_mj.body.vxa.format import (
    _NUMBER,
    MAX_FILE_BYTES,
    TEMP_BASE,
    TWO_PI,
    EngineResult,
    Material,
    VxaBody,
)
from vsr_mj.body.vxa.writing import (
    _dt_of,
)
from vsr_mj.config import MAX_EXTENT, MAX_VOXELS, ConfigError, MorphologyError
from vsr_mj.system import records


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
