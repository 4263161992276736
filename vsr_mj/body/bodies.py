"""Bodies from a genome inside a bounding grid: a direct and a CPPN encoding, on arrays. Knows no MuJoCo.

A genome is one real vector (`n_genes`,), so Algorithm 1's mutation and clipping to `bounds()`
apply unchanged (vsr_mj/search/evolution.py); populations of genomes are (P, n_genes). Decoding gives a
`Body`: the voxel cells, shifted so that their minimum corner is the origin and sorted by
(x, y, z) exactly as `vsr_mj.body.morphology` orders them, and per voxel an actuation for a
non-sensing controller: a phase in [0, 2 pi) (rad) and a rest-side offset in [-1, 1] (a fraction
of `delta_s` around `s0`).

The rule for bad bodies, the same for every encoding:

1. Only the largest face-connected part of the cells the genome switches on is kept; other parts
   are dropped (`Body.dropped` counts their voxels). Between parts of equal size the one holding
   the lowest cell in (x, y, z) order is kept, so decoding is deterministic.
2. A body with fewer than `min_voxels` voxels left (default 2: a single voxel has nothing to bond
   to) is refused: `decode` still returns it, with `Body.viable` False, and the evaluator is to
   give it the worst fitness (-inf) without building or simulating it. A viable body always
   passes `morphology.from_voxels`.

Grids are checked before anything of their size is allocated: the worst body a grid can give is
every cell a voxel, so a grid is refused when its cell count exceeds `morphology.MAX_VOXELS` or an
axis exceeds `morphology.MAX_EXTENT`, and when it has fewer than 2 cells (it cannot hold two
face-connected voxels; any grid of 2 or more cells can).
"""

from __future__ import annotations

import abc
import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, cast

import numpy as np

from vsr_mj.body import morphology
from vsr_mj.config import (
    ConfigError,
    MorphologyError,
    check_encoding_name,
    check_grid,
    check_min_voxels,
    check_n_hidden,
    parse_grid,
)

TWO_PI = 2.0 * np.pi


class GenomeError(ValueError):
    """A genome cannot be decoded (wrong shape, NaN or infinite genes)."""


@dataclasses.dataclass(frozen=True)
class Grid:
    """The bounding grid a body is drawn in: nx x ny x nz cells, checked on construction.

    Cells are ordered by (x, y, z), x slowest, like morphology's voxel order; cell i of every
    per-cell array below is the same cell.

    Args:
        nx, ny, nz: cells along x, y and z (each an integer >= 1 and <= MAX_EXTENT, and
            2 <= nx ny nz <= MAX_VOXELS).
        key: the config key named in errors.

    Raises:
        MorphologyError: naming `key`, for a grid that is malformed, too small or too large.
    """

    nx: int
    ny: int
    nz: int
    key: str = dataclasses.field(default="codesign.grid", compare=False, repr=False)

    def __post_init__(self):
        check_grid((self.nx, self.ny, self.nz), key=self.key)
        for name in ("nx", "ny", "nz"):
            object.__setattr__(self, name, int(getattr(self, name)))

    @classmethod
    def parse(cls, value: Any, *, key: str = "codesign.grid") -> Grid:
        """A grid from config: `[5, 1, 4]` or the string `"5x1x4"` (`config.parse_grid`)."""
        if isinstance(value, Grid):
            return value
        return cls(*parse_grid(value, key=key), key=key)

    @property
    def shape(self) -> tuple[int, int, int]:
        """(nx, ny, nz)."""
        return (self.nx, self.ny, self.nz)

    @property
    def n_cells(self) -> int:
        """nx ny nz, the most voxels a body in this grid can have."""
        return self.nx * self.ny * self.nz

    def cells(self) -> np.ndarray:
        """(n_cells, 3) int64 cell coordinates, sorted by (x, y, z)."""
        return np.indices(self.shape, dtype=np.int64).reshape(3, -1).T.copy()

    def normalised(self) -> np.ndarray:
        """(n_cells, 3) float64 cell coordinates mapped to [-1, 1] per axis (0 on an axis of one cell)."""
        ext = np.array(self.shape, dtype=np.float64)
        span = np.maximum(ext - 1.0, 1.0)
        return np.where(ext > 1, 2.0 * self.cells() / span - 1.0, 0.0)

    def distance(self) -> np.ndarray:
        """(n_cells,) float64 Euclidean distance of each normalised cell from the grid's centre, in [0, sqrt(3)]."""
        return np.linalg.norm(self.normalised(), axis=1)


@dataclasses.dataclass(frozen=True, eq=False)
class Body:
    """A decoded body.

    Attributes:
        voxels: (n, 3) int64 cells, sorted by (x, y, z), minimum corner at the origin (as in
            `morphology.Morphology`); (0, 3) when nothing was switched on.
        phase: (n,) float64 per-voxel phase in [0, 2 pi) (rad), in voxel order.
        offset: (n,) float64 per-voxel rest-side offset in [-1, 1], in voxel order.
        origin: the grid cell the voxels' minimum corner sits at (grid cells are voxels + origin).
        dropped: voxels switched on but dropped as not face-connected to the kept part.
        viable: whether the body has at least `min_voxels` voxels (see the module docstring).
    """

    voxels: np.ndarray
    phase: np.ndarray
    offset: np.ndarray
    origin: tuple[int, int, int]
    dropped: int
    viable: bool

    @property
    def n(self) -> int:
        """Number of voxels."""
        return len(self.voxels)

    @property
    def key(self) -> bytes:
        """A canonical key of the shape alone: equal for bodies of equal voxel sets (wherever they sat in the grid).

        The built robot depends only on this, so an evaluator can cache one robot per key.
        """
        return self.voxels.astype(np.uint8).tobytes()  # extents are <= MAX_EXTENT = 32

    def morphology(self, name: str = "codesign", *, key: str = "codesign") -> morphology.Morphology:
        """This body as a validated `morphology.Morphology` (same voxel order).

        Raises:
            MorphologyError: naming `key`, if the body is not viable.
        """
        if not self.viable:
            raise MorphologyError(f"{key}: the body has {self.n} voxel(s), too few to build; it is to get the worst fitness unsimulated")
        return morphology.from_voxels(self.voxels, name=name, key=key)


def keep_largest_part(present: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, int]:
    """The rule for disconnected bodies: the largest face-connected part of the present cells.

    Args:
        present: (n_cells,) bool, which cells are voxels.
        cells: (n_cells, 3) int cells sorted by (x, y, z).

    Returns:
        (kept: ascending int64 indices into cells, dropped: the count of present cells not kept).
        Between parts of equal size the one holding the lowest cell is kept.
    """
    on = np.flatnonzero(present)
    if len(on) == 0:
        return on.astype(np.int64), 0
    parts = morphology.face_components(cells[on])
    # max() keeps the first of equal sizes, and the parts come ordered by their lowest cell.
    best = max(parts, key=len)
    return on[best], len(on) - len(best)


class Encoding(abc.ABC):
    """A genome-to-body map on a grid; the genome is one real vector of `n_genes`.

    Args:
        grid: the bounding grid (a `Grid`, `[nx, ny, nz]` or `"NXxNYxNZ"`).
        min_voxels: the fewest voxels of a viable body (>= 2 and <= the grid's cells).
        key: the config prefix named in errors (`{key}.grid`, `{key}.min_voxels`, ...).
    """

    name: ClassVar[str]

    def __init__(self, grid: Grid | Sequence[int] | str, *, min_voxels: int = 2, key: str = "codesign"):
        self.key = key
        self.grid = Grid.parse(grid, key=f"{key}.grid")
        self.min_voxels = check_min_voxels(min_voxels, self.grid.n_cells, key)
        self._cells = self.grid.cells()

    @property
    @abc.abstractmethod
    def n_genes(self) -> int:
        """|genome|."""

    @abc.abstractmethod
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) finite (n_genes,) arrays: the box AFPO clips mutants to and random genomes are drawn from."""

    def periodic(self) -> np.ndarray:
        """(n_genes,) bool: genes whose effect repeats with their box's width (none, unless an encoding says so)."""
        return np.zeros(self.n_genes, dtype=bool)

    def random(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """(size, n_genes) genomes drawn uniformly from `bounds()`."""
        lo, hi = self.bounds()
        return rng.uniform(lo, hi, (int(size), self.n_genes))

    def decode(self, genome: np.ndarray) -> Body:
        """The body of one (n_genes,) genome, under the module's rule for bad bodies.

        Genes outside `bounds()` are accepted (outside optimisers may not clip).

        Raises:
            GenomeError: for a genome of the wrong shape or with NaN or infinite genes.
        """
        g = self._check(genome)
        present, phase, offset = self._express(g)
        return self._body(present, phase, offset)

    def decode_all(self, genomes: np.ndarray) -> list[Body]:
        """The bodies of (P, n_genes) genomes, one per row."""
        g = np.asarray(genomes, dtype=np.float64)
        if g.ndim != 2:
            raise GenomeError(f"{self.name}: expected genomes of shape (P, {self.n_genes}), got shape {g.shape}")
        return [self.decode(row) for row in g]

    @abc.abstractmethod
    def _express(self, genome: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per cell: (present (n_cells,) bool, phase (n_cells,) rad, offset (n_cells,) in [-1, 1])."""

    def _check(self, genome: np.ndarray) -> np.ndarray:
        try:
            g = np.asarray(genome, dtype=np.float64)
        except (TypeError, ValueError):
            raise GenomeError(f"{self.name}: a genome must be {self.n_genes} real numbers, got {genome!r}") from None
        if g.shape != (self.n_genes,):
            raise GenomeError(f"{self.name}: expected a genome of shape ({self.n_genes},) on grid {self.grid.shape}, got shape {g.shape}")
        bad = np.flatnonzero(~np.isfinite(g))
        if len(bad):
            raise GenomeError(
                f"{self.name}: genes {bad[:10].tolist()}{' ...' if len(bad) > 10 else ''} are NaN or infinite "
                f"({len(bad)} of {self.n_genes}); a genome must be finite"
            )
        return g

    def _body(self, present: np.ndarray, phase: np.ndarray, offset: np.ndarray) -> Body:
        kept, dropped = keep_largest_part(present, self._cells)
        cells = self._cells[kept]
        origin = cells.min(axis=0) if len(cells) else np.zeros(3, dtype=np.int64)
        voxels = cells - origin  # shifting keeps the (x, y, z) order, so it is morphology's order
        ph = np.mod(phase[kept], TWO_PI)
        ph[ph >= TWO_PI] = 0.0  # mod of a tiny negative rounds up to 2 pi
        arrays = (voxels, ph, np.clip(offset[kept], -1.0, 1.0))
        for a in arrays:
            a.flags.writeable = False
        return Body(
            *arrays,
            origin=cast("tuple[int, int, int]", tuple(int(c) for c in origin)),
            dropped=int(dropped),
            viable=len(kept) >= self.min_voxels,
        )


class Direct(Encoding):
    """One set of genes per grid cell: genome (n_cells, 3) row-major, cells in grid order.

    Per cell: presence in [-1, 1] (a voxel where > 0), phase in [0, 2 pi] (rad, taken mod 2 pi),
    rest-side offset in [-1, 1]. |genome| = 3 nx ny nz.
    """

    name = "direct"
    GENES_PER_CELL = 3

    @property
    def n_genes(self) -> int:
        return self.GENES_PER_CELL * self.grid.n_cells

    def bounds(self):
        lo = np.tile([-1.0, 0.0, -1.0], self.grid.n_cells)
        hi = np.tile([1.0, TWO_PI, 1.0], self.grid.n_cells)
        return lo, hi

    def periodic(self):
        """The phase genes: a phase and that phase + 2 pi are one body."""
        return np.tile([False, True, False], self.grid.n_cells)

    def _express(self, genome):
        g = genome.reshape(self.grid.n_cells, self.GENES_PER_CELL)
        return g[:, 0] > 0.0, g[:, 1], g[:, 2]


def _gaussian(x: np.ndarray) -> np.ndarray:
    return np.exp(-(x**2))


# Hidden unit j applies ACTIVATIONS[j % 4]: a repeating pattern, a blob, a step and a mirror.
ACTIVATIONS: tuple[tuple[str, Callable[[np.ndarray], np.ndarray]], ...] = (
    ("sin", np.sin),
    ("gaussian", _gaussian),
    ("tanh", np.tanh),
    ("abs", np.abs),
)


class CPPN(Encoding):
    """A fixed-topology network of a cell's position decides the cell (compositional pattern-producing network).

    Inputs: the cell's normalised x, y, z in [-1, 1] (`Grid.normalised`), d its distance from the
    grid's centre (`Grid.distance`) and a bias 1. One hidden layer of `n_hidden` units, unit j
    applying sin, gaussian exp(-u^2), tanh, |u| for j mod 4 = 0, 1, 2, 3. Three linear outputs with
    biases: presence (a voxel where > 0), phase o mod 2 pi (rad; the phase is periodic, so no
    squashing that would saturate to one value at both ends) and rest-side offset tanh(o).

    Genome: W1 (n_hidden, 5) row-major (columns x, y, z, d, bias), then W2 (3, n_hidden)
    row-major, then b2 (3,); |genome| = 8 n_hidden + 3 whatever the grid. Every weight is bounded
    on [-WEIGHT_BOUND, WEIGHT_BOUND].

    Args:
        n_hidden: hidden units (1 to MAX_HIDDEN, default 8: |genome| = 67).
    """

    name = "cppn"
    N_INPUTS = 5
    N_OUTPUTS = 3
    WEIGHT_BOUND = 3.0

    def __init__(self, grid, *, n_hidden: int = 8, min_voxels: int = 2, key: str = "codesign"):
        super().__init__(grid, min_voxels=min_voxels, key=key)
        self.n_hidden = check_n_hidden(n_hidden, key)
        xyz = self.grid.normalised()
        self._inputs = np.column_stack([xyz, self.grid.distance(), np.ones(len(xyz))])  # (n_cells, 5)

    @property
    def n_genes(self) -> int:
        return self.n_hidden * self.N_INPUTS + self.N_OUTPUTS * self.n_hidden + self.N_OUTPUTS

    def bounds(self):
        b = self.WEIGHT_BOUND
        return np.full(self.n_genes, -b), np.full(self.n_genes, b)

    def outputs(self, genome: np.ndarray) -> np.ndarray:
        """(n_cells, 3) the network's raw outputs (presence, phase, offset) per cell for one genome."""
        g = self._check(genome)
        h, i = self.n_hidden, self.N_INPUTS
        w1 = g[: h * i].reshape(h, i)
        w2 = g[h * i : h * i + self.N_OUTPUTS * h].reshape(self.N_OUTPUTS, h)
        b2 = g[h * i + self.N_OUTPUTS * h :]
        pre = self._inputs @ w1.T  # (n_cells, h)
        hidden = np.empty_like(pre)
        for k, (_, f) in enumerate(ACTIVATIONS):
            hidden[:, k :: len(ACTIVATIONS)] = f(pre[:, k :: len(ACTIVATIONS)])
        return hidden @ w2.T + b2

    def _express(self, genome):
        out = self.outputs(genome)
        return out[:, 0] > 0.0, out[:, 1], np.tanh(out[:, 2])


CLASSES: dict[str, type[Encoding]] = {"direct": Direct, "cppn": CPPN}  # one per config.ENCODINGS


def encoding(name: str, grid: Grid | Sequence[int] | str, *, key: str = "codesign", **params) -> Encoding:
    """The encoding `name` (`direct` or `cppn`) on `grid`; `params` go to its constructor.

    Raises:
        ConfigError: naming `{key}.encoding` for an unknown name, or the key of a bad parameter.
    """
    check_encoding_name(name, key)
    cls = CLASSES[name]
    try:
        return cls(grid, key=key, **params)
    except TypeError as e:
        raise ConfigError(f"{key}: bad parameters for encoding {name!r}: {e}") from None


def viable_share(enc: Encoding, rng: np.random.Generator, size: int) -> float:
    """The share of `size` random genomes of `enc` that decode to viable bodies."""
    bodies = enc.decode_all(enc.random(rng, size))
    return float(np.mean([b.viable for b in bodies])) if bodies else math.nan
