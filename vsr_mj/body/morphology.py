"""Voxel morphologies: integer voxel sets, the built-ins, validation and adjacency.

A morphology is a set of integer lattice coordinates (x, y, z), one per voxel. It knows nothing
of MuJoCo. Voxels are stored sorted by (x, y, z) after shifting the set so that its minimum
corner is the origin; that order is the voxel order everywhere else (controllers, sensing, the
MJCF bodies `voxel_X_Y_Z`).

Two ways to write one in config (`conf/morph/*.yaml`):

* `layers`: ASCII side views. `layers` is a list of slices along y (front to back, y = 0, 1, ...);
  each slice is a list of rows, the first row the *top* of the robot (highest z), each character
  one voxel along x: `#` is a voxel, `.` (or a space) is empty.
* `voxels`: a list of `[x, y, z]` integer triples.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from typing import cast

import numpy as np
from omegaconf import OmegaConf

from vsr_mj.config import CONF_DIR, MAX_EXTENT, MAX_VOXELS, MorphologyError, is_integer

# The six face directions of a cube, as lattice offsets.
FACE_OFFSETS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.int64)

_CONF_MORPH = CONF_DIR / "morph"


@dataclasses.dataclass(frozen=True)
class Morphology:
    """A validated voxel set.

    Attributes:
        name: a label (the config's `morph.name`).
        voxels: (n, 3) int64 lattice coordinates, sorted, minimum corner at the origin.
    """

    name: str
    voxels: np.ndarray

    @property
    def n(self) -> int:
        """Number of voxels."""
        return len(self.voxels)

    @property
    def extent(self) -> tuple[int, int, int]:
        """Voxels along x, y and z."""
        return cast("tuple[int, int, int]", tuple(int(e) for e in self.voxels.max(axis=0) + 1))  # voxels are (n, 3)

    def index(self) -> dict[tuple[int, int, int], int]:
        """Map from lattice coordinate to voxel index."""
        return {cast("tuple[int, int, int]", tuple(int(c) for c in v)): i for i, v in enumerate(self.voxels)}

    def bonds(self) -> np.ndarray:
        """Face-adjacent voxel pairs.

        Returns:
            (n_bond, 3) int64 rows (i, j, axis): voxel j sits at voxel i + e_axis, so i < j.
        """
        where = self.index()
        rows = []
        for i, v in enumerate(self.voxels):
            for axis in range(3):
                nb = list(int(c) for c in v)
                nb[axis] += 1
                j = where.get(cast("tuple[int, int, int]", tuple(nb)))
                if j is not None:
                    rows.append((i, j, axis))
        return np.array(rows, dtype=np.int64).reshape(-1, 3)

    def face_neighbours(self) -> np.ndarray:
        """(n, 6) int64: each voxel's neighbour across each face, -1 where there is none (`face_neighbours`)."""
        return face_neighbours(self.voxels)

    def touching_pairs(self) -> set[tuple[int, int]]:
        """Voxel pairs that share a face, an edge or a corner in the lattice (i < j).

        These touch by construction, so the robot model excludes them from collision.
        """
        pairs = set()
        v = self.voxels
        for i in range(self.n):
            d = np.abs(v[i + 1 :] - v[i]).max(axis=1)
            for j in np.flatnonzero(d <= 1):
                pairs.add((i, i + 1 + int(j)))
        return pairs

    def ascii(self) -> str:
        """Side views (one per y slice, top row first), as `layers` would be written."""
        ex, ey, ez = self.extent
        where = self.index()
        slices = []
        for y in range(ey):
            rows = ["".join("#" if (x, y, z) in where else "." for x in range(ex)) for z in reversed(range(ez))]
            slices.append("\n".join(rows))
        return "\n\n".join(slices)


def face_neighbours(voxels: Iterable[Sequence[int]]) -> np.ndarray:
    """Each voxel's neighbour across each of its six faces.

    Args:
        voxels: (n, 3) integer lattice cells; voxel i is voxels[i] (any order, no duplicates).

    Returns:
        (n, 6) int64: entry [i, d] is the index of the voxel at voxels[i] + FACE_OFFSETS[d]
        (directions +x, -x, +y, -y, +z, -z), or -1 where that cell is empty.
    """
    cells = [tuple(int(c) for c in v) for v in voxels]
    where = {c: i for i, c in enumerate(cells)}
    out = np.full((len(cells), len(FACE_OFFSETS)), -1, dtype=np.int64)
    for i, c in enumerate(cells):
        for d, off in enumerate(FACE_OFFSETS):
            out[i, d] = where.get((c[0] + int(off[0]), c[1] + int(off[1]), c[2] + int(off[2])), -1)
    return out


def from_layers(layers: Sequence[Sequence[str]], *, name: str = "custom", key: str = "morph.layers") -> Morphology:
    """Build a morphology from ASCII side views (see the module docstring).

    Args:
        layers: y slices, each a list of rows, top row first.
        name: the morphology's label.
        key: the config key named in errors.
    """
    if isinstance(layers, str):
        raise MorphologyError(f"{key}: expected a list of slices (each a list of rows), got a string")
    coords = []
    for y, rows in enumerate(layers):
        if isinstance(rows, str):
            rows = rows.splitlines()
        rows = list(rows)
        for r, row in enumerate(rows):
            if not isinstance(row, str):
                raise MorphologyError(f"{key}[{y}][{r}]: a row must be a string of '#' and '.', got {row!r}")
            z = len(rows) - 1 - r
            for x, ch in enumerate(row):
                if ch == "#":
                    coords.append((x, y, z))
                elif ch not in ". ":
                    raise MorphologyError(
                        f"{key}[{y}][{r}]: unexpected character {ch!r} at column {x} (use '#' for a voxel and '.' for empty)"
                    )
    return from_voxels(coords, name=name, key=key)


def from_voxels(voxels: Iterable[Sequence[int]], *, name: str = "custom", key: str = "morph.voxels") -> Morphology:
    """Build and validate a morphology from integer (x, y, z) triples.

    Raises:
        MorphologyError: naming `key`, if the set is empty, has duplicates, non-integer or
            malformed entries, is not face-connected, or exceeds the size bound.
    """
    rows: list[tuple[int, int, int]] = []
    for k, v in enumerate(voxels):
        try:
            t = tuple(v)
        except TypeError:
            raise MorphologyError(f"{key}[{k}]: expected an [x, y, z] triple, got {v!r}") from None
        if len(t) != 3 or not all(is_integer(c, integral_float=True) for c in t):
            raise MorphologyError(f"{key}[{k}]: expected an [x, y, z] triple of integers, got {v!r}")
        rows.append(cast("tuple[int, int, int]", tuple(int(c) for c in t)))  # len(t) == 3, checked above
    if not rows:
        raise MorphologyError(f"{key}: the morphology has no voxels")
    seen: dict[tuple[int, int, int], int] = {}
    dups = []
    for k, t in enumerate(rows):
        if t in seen:
            dups.append(f"{list(t)} (entries {seen[t]} and {k})")
        seen.setdefault(t, k)
    if dups:
        raise MorphologyError(f"{key}: duplicate voxels: {', '.join(dups)}")
    if len(rows) > MAX_VOXELS:
        raise MorphologyError(f"{key}: {len(rows)} voxels, more than the bound of {MAX_VOXELS}")
    # the extent in Python integers, before numpy sees a coordinate (no int64 wrap-around, no overflow)
    lo = [min(t[a] for t in rows) for a in range(3)]
    ext = tuple(max(t[a] for t in rows) - lo[a] + 1 for a in range(3))
    if max(ext) > MAX_EXTENT:
        shown = " x ".join(str(e) if e <= 10**6 else f"more than {10**6}" for e in ext)
        raise MorphologyError(f"{key}: extent {shown} voxels exceeds the bound of {MAX_EXTENT} per axis")
    arr = np.array([[t[a] - lo[a] for a in range(3)] for t in rows], dtype=np.int64)
    if len(arr) < 2:
        raise MorphologyError(
            f"{key}: a single voxel has no neighbour to bond to, so nothing it commands can move it; use at least 2 face-connected voxels"
        )
    order = np.lexsort((arr[:, 2], arr[:, 1], arr[:, 0]))
    arr = arr[order]
    comps = _components(arr)
    if len(comps) > 1:
        main = max(comps, key=len)
        stray = sorted(tuple(int(c) for c in arr[i]) for comp in comps if comp is not main for i in comp)
        raise MorphologyError(
            f"{key}: the voxels are not face-connected: {len(comps)} separate parts; "
            f"voxels {', '.join(str(list(s)) for s in stray)} are not connected by faces to "
            f"the largest part (which holds {list(int(c) for c in arr[main[0]])})"
        )
    arr.flags.writeable = False
    return Morphology(name=name, voxels=arr)


def from_config(cfg) -> Morphology:
    """Build a morphology from a `morph` config node (keys name, layers, voxels).

    Exactly one of `layers` and `voxels` must be given (a `vxa` file: `vsr_mj.body.morphology_of`). A node with `encoding` (an evolved body)
    has no voxels until its genome is decoded: `vsr_mj.search.codesign` builds it; this refuses it.
    """
    name = cfg.get("name") or "custom"
    if cfg.get("encoding") is not None:
        raise MorphologyError(
            f"morph: {name!r} is a body evolved with its controller (morph.encoding={cfg.get('encoding')}); "
            "it has no fixed voxels: `python -m vsr_mj.main` evolves it, and a run's best.json holds the best body "
            "(vsr_mj.render, vsr_mj.export run=DIR and VoxelRobotEnv.from_run read it)"
        )
    layers, voxels = cfg.get("layers"), cfg.get("voxels")
    if (layers is None) == (voxels is None):
        raise MorphologyError(
            f"morph: give exactly one of morph.layers, morph.voxels and morph.vxa (morphology {name!r} has "
            f"{'both' if layers is not None else 'neither'})"
        )
    if layers is not None:
        return from_layers([list(s) if not isinstance(s, str) else s for s in layers], name=name)
    return from_voxels([list(v) for v in voxels], name=name)


def is_builtin(name: str) -> bool:
    """Whether `name` is a shipped body's (`conf/morph/NAME.yaml`): a config folder's body of that name is not used."""
    return (_CONF_MORPH / f"{name}.yaml").is_file()


def builtin(name: str) -> Morphology:
    """Load a built-in morphology (`worm`, `biped`, `tripod`, ...) from `conf/morph/NAME.yaml`."""
    if not is_builtin(name):
        known = sorted(p.stem for p in _CONF_MORPH.glob("*.yaml"))
        raise MorphologyError(f"morph: unknown morphology {name!r}; built-ins are {', '.join(known)}")
    return from_config(OmegaConf.load(_CONF_MORPH / f"{name}.yaml"))


def _components(arr: np.ndarray) -> list[list[int]]:
    """Face-connected components of a voxel array, as lists of row indices."""
    where = {tuple(int(c) for c in v): i for i, v in enumerate(arr)}
    comp = [-1] * len(arr)
    comps: list[list[int]] = []
    for start in range(len(arr)):
        if comp[start] >= 0:
            continue
        comp[start] = len(comps)
        members, stack = [start], [start]
        while stack:
            i = stack.pop()
            for off in FACE_OFFSETS:
                j = where.get(tuple(int(c) for c in arr[i] + off))
                if j is not None and comp[j] < 0:
                    comp[j] = len(comps)
                    members.append(j)
                    stack.append(j)
        comps.append(members)
    return comps


def face_components(voxels: Iterable[Sequence[int]]) -> list[np.ndarray]:
    """Face-connected parts of a voxel set.

    Args:
        voxels: (n, 3) integer lattice cells, any order, no duplicates.

    Returns:
        One int64 array of row indices per part, ascending; the parts ordered by their lowest row
        index, so with sorted rows the first part holds the lowest cell.
    """
    arr = np.asarray(voxels, dtype=np.int64).reshape(-1, 3)
    return [np.sort(np.asarray(c, dtype=np.int64)) for c in _components(arr)]
