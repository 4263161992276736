"""Bodies of one layout on one Batch: the per-simulation body tables that the kernels read.

Robots with the same number of voxels (kernel bonds, flat ground) give MuJoCo's data the same
layout whatever their shapes: a free body per voxel, in the morphology's order. MuJoCo's Batch
can then run each simulation on its own robot's model (`mujoco.batch.Batch.set_models`), and
what MuJoCo does not do for us (the bonds' beams, sensing, the distributed controller's
neighbours) reads the body's tables per simulation: `Tables` stacks them for T bodies, and
`body[p]` says which one simulation p runs. One robot is the case T = 1, body = 0, so a body
evaluated in a group computes what it computes alone, bit for bit (tests/test_group.py).

This is how `vsr_mj.search.codesign` evaluates a generation of different bodies: one Batch per voxel
count rather than one per body (`Evaluator.evaluate(..., group=, bodies=)`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from vsr_mj.physics import kernels


@dataclasses.dataclass(frozen=True, eq=False)
class Tables:
    """The body tables of T robots of n voxels, padded to the most bonds nb among them.

    Attributes:
        bonds: (T, nb, 3) each bond's voxels i, j and lattice axis; n_bonds: (T,) how many of
            the nb rows each body has (the rest are zeros, never read).
        cols_i, cols_j: (T, nb, 3) the qpos columns of each bond's two centres (`VoxelIndex`).
        incident: (T, n, w) each voxel's bonds, padded with nb (a zero distance in the kernels).
        inv_degree: (T, n) 1 / each voxel's number of bonds.
        neighbours: (T, n, 6) each voxel's neighbour across each face, -1 for none.
        rest: (T, nc) each body's controls with every voxel at s0 (`Robot.rest_lengths`),
            padded with s0.
    """

    bonds: np.ndarray
    n_bonds: np.ndarray
    cols_i: np.ndarray
    cols_j: np.ndarray
    incident: np.ndarray
    inv_degree: np.ndarray
    neighbours: np.ndarray
    rest: np.ndarray

    @classmethod
    def of(cls, robots: Sequence) -> Tables:
        """The tables of `robots` (`vsr_mj.body.robot.Robot`s of one voxel count), in that order."""
        T, n = len(robots), robots[0].n
        nb = max(len(r.bonds) for r in robots)
        nc = max(r.n_controls for r in robots)
        w = max(r.index.incident.shape[1] for r in robots)
        bonds = np.zeros((T, nb, 3), dtype=np.int64)
        cols_i, cols_j = np.zeros((T, nb, 3), dtype=np.int64), np.zeros((T, nb, 3), dtype=np.int64)
        incident = np.full((T, n, w), nb, dtype=np.int64)
        rest = np.empty((T, nc))
        for t, r in enumerate(robots):
            ix, k = r.index, len(r.bonds)
            bonds[t, :k], cols_i[t, :k], cols_j[t, :k] = r.bonds, ix.bond_cols_i, ix.bond_cols_j
            own = ix.incident  # padded with its own bond count: that is nb here
            incident[t, :, : own.shape[1]] = np.where(own == k, nb, own)
            rest[t] = r.s0
            rest[t, : r.n_controls] = r.rest_lengths()
        return cls(
            bonds=bonds,
            n_bonds=np.array([len(r.bonds) for r in robots], dtype=np.int64),
            cols_i=cols_i,
            cols_j=cols_j,
            incident=incident,
            inv_degree=np.stack([r.index.inv_degree for r in robots]),
            neighbours=np.stack([r.morph.face_neighbours() for r in robots]).astype(np.int64),
            rest=rest,
        )

    @property
    def width(self) -> int:
        """nb: the columns of a (P, nb) array of the bonds' controls."""
        return self.bonds.shape[1]

    def sensed_sides(self, qpos: np.ndarray, body: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Each voxel's side measured from the state, (P, n) into `out` (`kernels.sensed_sides`)."""
        return kernels.sensed_sides(qpos, self.cols_i, self.cols_j, self.n_bonds, self.incident, self.inv_degree, body, out)


class BodyGroup:
    """Robots of one layout, to be simulated on one Batch: their models and stacked `Tables`.

    Args:
        robots: `vsr_mj.body.robot.Robot`s with the same number of voxels, physics and sim, kernel
            bonds (`physics.bond_layout: kernel`) and no terrain.

    Raises:
        ValueError: robots that cannot share a Batch, saying why.
    """

    def __init__(self, robots: Sequence):
        robots = list(robots)
        if not robots:
            raise ValueError("BodyGroup: no robots")
        r0 = robots[0]
        for r in robots:
            why = layout_mismatch(r0, r)
            if why:
                raise ValueError(f"BodyGroup: {r.morph.name!r} cannot share a Batch with {r0.morph.name!r}: {why}")
        self.robots = robots
        self.n = r0.n
        self.models = [r.model for r in robots]
        self.tables = Tables.of(robots)

    def __len__(self) -> int:
        return len(self.robots)


def layout_mismatch(a, b) -> str | None:
    """Why robots `a` and `b` cannot run on one Batch with per-simulation models, or None."""
    if not (a.kernel and b.kernel):
        return "only kernel bonds (physics.bond_layout: kernel) run as a group: tendons change the layout"
    if a.terrain is not None or b.terrain is not None:
        return "a robot on a terrain has a height field of its own"
    if a.n != b.n:
        return f"{b.n} voxels, not {a.n}"
    if a.physics != b.physics or a.sim != b.sim:
        return "other physics or sim settings"
    ma, mb = a.model, b.model
    for f in ("nq", "nv", "nbody", "ngeom", "njnt", "nsite", "ntendon", "nu", "nkey"):
        if getattr(ma, f) != getattr(mb, f):
            return f"model {f} {getattr(mb, f)}, not {getattr(ma, f)}"
    for f in ("body_ids", "qpos_adr", "dof_adr"):
        if not np.array_equal(getattr(a, f), getattr(b, f)):
            return f"its voxels' {f} differ"
    if a.rest_key != b.rest_key or not np.array_equal(ma.body_mass, mb.body_mass):
        return "its rest keyframe or masses differ"
    return None
