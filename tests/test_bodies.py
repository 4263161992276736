"""Bodies from a genome: the direct and CPPN encodings, the rule for bad bodies, grid checks."""

import numpy as np
import pytest

from vsr_mj.body import bodies, morphology
from vsr_mj.body.bodies import CPPN, Direct, GenomeError, Grid
from vsr_mj.config import ConfigError

GRIDS = ("5x1x4", "4x4x3")


def direct_genome(enc, on, phase=None, offset=None):
    """A direct genome switching on exactly the grid cells `on` (x, y, z)."""
    g = np.zeros((enc.grid.n_cells, 3))
    g[:, 0] = -1.0
    index = {tuple(int(c) for c in cell): i for i, cell in enumerate(enc.grid.cells())}
    for k, cell in enumerate(on):
        i = index[cell]
        g[i, 0] = 1.0
        g[i, 1] = 0.0 if phase is None else phase[k]
        g[i, 2] = 0.0 if offset is None else offset[k]
    return g.ravel()


def cells_of(body):
    return {tuple(int(c) for c in v + np.array(body.origin)) for v in body.voxels}


def test_grid_cells_are_in_morphology_order_and_normalised():
    grid = Grid.parse("5x1x4")
    assert grid == Grid(5, 1, 4) == Grid.parse([5, 1, 4]) and grid.n_cells == 20
    cells = grid.cells()
    assert cells.shape == (20, 3)
    assert np.array_equal(cells, np.array(sorted(map(tuple, cells.tolist()))))
    assert np.array_equal(morphology.from_voxels(cells).voxels, cells)  # the full grid is a morphology, same order
    xyz = grid.normalised()
    assert xyz.min(axis=0).tolist() == [-1.0, 0.0, -1.0] and xyz.max(axis=0).tolist() == [1.0, 0.0, 1.0]
    assert np.allclose(grid.distance(), np.linalg.norm(xyz, axis=1))
    assert grid.distance().min() >= 0 and grid.distance().max() == pytest.approx(np.sqrt(2))


@pytest.mark.parametrize(
    "shape, words",
    [
        ([0, 1, 4], "nx must be >= 1"),
        ([5, -1, 4], "ny must be >= 1"),
        ([1, 1, 1], "at least 2 face-connected voxels"),
        ([33, 1, 1], "bound of 32 per axis"),
        ([10**9, 10**9, 10**9], "bound of 32 per axis"),
        ([16, 16, 16], "bound of 512 voxels"),
        ([2.5, 1, 1], "must be an integer"),
        ([True, 2, 1], "must be an integer"),
        ([5, 4], "three cell counts"),
        ("5by4", "expected NXxNYxNZ"),
    ],
)
def test_bad_grids_name_the_key(shape, words):
    with pytest.raises(ConfigError, match=words) as e:
        Grid.parse(shape, key="codesign.grid")
    assert str(e.value).startswith("codesign.grid:")
    with pytest.raises(ConfigError, match="^codesign.grid:"):
        Direct(shape)


def test_huge_grid_is_refused_before_any_allocation(monkeypatch):
    def no_arrays(*a, **k):
        raise AssertionError("an array was allocated for a grid that is refused")

    for name in ("indices", "zeros", "empty", "full", "ones"):
        monkeypatch.setattr(np, name, no_arrays)
    with pytest.raises(ConfigError, match="bound of 512 voxels"):
        bodies.check_grid((32, 32, 32))
    with pytest.raises(ConfigError, match="per axis"):
        Grid(10**12, 1, 1)


def test_direct_decodes_a_hand_set_genome_exactly():
    enc = Direct("5x1x4")
    on = [(0, 0, 0), (0, 0, 1), (1, 0, 1), (2, 0, 1), (3, 0, 1), (3, 0, 0)]  # the biped, one cell up
    on = [(x + 1, y, z + 1) for x, y, z in on]
    phase = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
    offset = [-1.0, -0.5, 0.0, 0.25, 0.5, 1.0]
    body = enc.decode(direct_genome(enc, on, phase, offset))
    assert body.viable and body.dropped == 0 and body.origin == (1, 0, 1)
    assert cells_of(body) == set(on)
    biped = morphology.builtin("biped")
    assert np.array_equal(body.voxels, biped.voxels)
    assert np.array_equal(body.morphology().voxels, body.voxels)
    by_cell = {c: (p, o) for c, p, o in zip(on, phase, offset)}
    for v, p, o in zip(body.voxels, body.phase, body.offset):
        assert (p, o) == by_cell[tuple(int(c) for c in v + np.array(body.origin))]  # actuation follows its voxel


def test_direct_phase_wraps_and_offset_clips():
    enc = Direct("2x1x1")
    g = np.array([1.0, 2 * np.pi, 3.0, 1.0, -1e-20, -2.0])  # outside bounds: an outside optimiser's genome
    body = enc.decode(g)
    assert body.phase.tolist() == [0.0, 0.0] and body.offset.tolist() == [1.0, -1.0]
    assert body.phase.max() < 2 * np.pi


def test_disconnected_body_keeps_the_largest_part():
    enc = Direct("5x1x4")
    big = [(2, 0, 0), (2, 0, 1), (3, 0, 1), (4, 0, 1)]
    small = [(0, 0, 3), (1, 0, 3)]
    body = enc.decode(direct_genome(enc, small + big))
    assert body.viable and body.dropped == 2 and cells_of(body) == set(big)
    diagonal = [(0, 0, 0), (1, 0, 1)]  # touching by an edge only is not connected
    body = enc.decode(direct_genome(enc, diagonal))
    assert not body.viable and body.n == 1 and body.dropped == 1 and cells_of(body) == {(0, 0, 0)}


def test_equal_parts_keep_the_one_with_the_lowest_cell():
    enc = Direct("5x1x4")
    a = [(0, 0, 2), (0, 0, 3)]  # holds (0, 0, 2), lower in (x, y, z) order than any cell of b
    b = [(3, 0, 0), (4, 0, 0)]
    for order in (a + b, b + a):
        body = enc.decode(direct_genome(enc, order))
        assert cells_of(body) == set(a) and body.dropped == 2
    c = [(2, 0, 0), (2, 0, 1), (2, 0, 2)]  # larger beats lower
    assert cells_of(enc.decode(direct_genome(enc, a + c))) == set(c)


def test_tiny_bodies_are_flagged_not_viable():
    enc = Direct("5x1x4")
    empty = enc.decode(direct_genome(enc, []))
    assert not empty.viable and empty.n == 0 and empty.voxels.shape == (0, 3) and empty.key == b""
    one = enc.decode(direct_genome(enc, [(2, 0, 2)]))
    assert not one.viable and one.n == 1
    with pytest.raises(ConfigError, match="too few to build"):
        one.morphology()
    two = enc.decode(direct_genome(enc, [(2, 0, 2), (2, 0, 3)]))
    assert two.viable
    strict = Direct("5x1x4", min_voxels=3)
    assert not strict.decode(direct_genome(strict, [(2, 0, 2), (2, 0, 3)])).viable
    for bad in (1, 21, 2.5):
        with pytest.raises(ConfigError, match="^codesign.min_voxels:"):
            Direct("5x1x4", min_voxels=bad)


@pytest.mark.parametrize("grid", GRIDS)
@pytest.mark.parametrize("cls", [Direct, CPPN])
def test_random_bodies_are_connected_morphologies_inside_the_grid(cls, grid):
    enc = cls(grid)
    rng = np.random.default_rng(1)
    genomes = enc.random(rng, 200)
    lo, hi = enc.bounds()
    assert genomes.shape == (200, enc.n_genes) and np.isfinite(lo).all() and np.isfinite(hi).all()
    assert (genomes >= lo).all() and (genomes <= hi).all()
    shape = np.array(enc.grid.shape)
    viable = 0
    for body in enc.decode_all(genomes):
        cells = body.voxels + np.array(body.origin)
        assert (cells >= 0).all() and (cells < shape).all()
        assert body.n + body.dropped <= enc.grid.n_cells
        assert body.phase.shape == body.offset.shape == (body.n,)
        assert ((body.phase >= 0) & (body.phase < 2 * np.pi)).all() and (np.abs(body.offset) <= 1).all()
        assert body.viable == (body.n >= 2)
        if body.viable:
            viable += 1
            m = morphology.from_voxels(body.voxels)  # raises unless face-connected and in bounds
            assert np.array_equal(m.voxels, body.voxels)
            assert len(morphology.face_components(body.voxels)) == 1
    assert viable > 0


@pytest.mark.parametrize("cls", [Direct, CPPN])
def test_most_random_side_view_genomes_are_viable(cls):
    # Measured with seed 0 and 2000 genomes: direct 0.99, cppn 0.75 (the rest mostly empty bodies).
    share = bodies.viable_share(cls("5x1x4"), np.random.default_rng(0), 400)
    assert share > 0.5, f"{cls.name}: only {share:.0%} of random genomes give viable bodies on 5x1x4"


def test_cppn_genome_length_does_not_depend_on_the_grid():
    lengths = {CPPN(g).n_genes for g in ("2x1x1", "5x1x4", "4x4x3", "8x8x8", "32x4x4")}
    assert lengths == {8 * 8 + 3}
    assert CPPN("5x1x4", n_hidden=4).n_genes == 8 * 4 + 3
    with pytest.raises(ConfigError, match="^codesign.n_hidden:"):
        CPPN("5x1x4", n_hidden=0)


def test_cppn_is_deterministic_and_weights_change_bodies():
    enc = CPPN("4x4x3")
    rng = np.random.default_rng(2)
    genomes = enc.random(rng, 50)
    first = [b.key for b in enc.decode_all(genomes)]
    again = [b.key for b in CPPN("4x4x3").decode_all(genomes.copy())]
    assert first == again
    assert len(set(first)) > 10  # different genomes give different bodies
    changed = 0
    for g in genomes:
        a = enc.decode(g)
        for i in range(enc.n_genes):
            h = g.copy()
            h[i] = -h[i] if abs(h[i]) > 0.5 else 3.0
            if enc.decode(h).key != a.key:
                changed += 1
                break
    assert changed > 40  # almost every genome has a weight whose change alters its body
    # The phase output's bias moves the phases and leaves the shape alone.
    g = next(g for g in genomes if enc.decode(g).viable).copy()
    before = enc.decode(g)
    g[-2] += 1.0
    after = enc.decode(g)
    assert after.key == before.key and not np.allclose(after.phase, before.phase)
    assert np.array_equal(after.offset, before.offset)


def test_canonical_key_is_equal_for_equal_bodies_only():
    enc = Direct("5x1x4")
    shape = [(0, 0, 0), (1, 0, 0), (1, 0, 1)]
    a = enc.decode(direct_genome(enc, shape))
    b = enc.decode(direct_genome(enc, [(x + 2, 0, z + 2) for x, _, z in shape], phase=[1, 2, 3]))  # moved, other phases
    c = enc.decode(direct_genome(enc, [(0, 0, 0), (1, 0, 0), (0, 0, 1)]))  # mirrored
    d = enc.decode(direct_genome(enc, shape + [(2, 0, 0)]))
    assert isinstance(a.key, bytes) and a.key == b.key
    assert len({a.key, c.key, d.key}) == 3
    keys = {}
    for body in enc.decode_all(enc.random(np.random.default_rng(3), 300)):
        keys.setdefault(body.key, set()).add(body.voxels.tobytes())
    assert all(len(v) == 1 for v in keys.values())  # one key, one voxel set


@pytest.mark.parametrize("cls", [Direct, CPPN])
def test_bad_genomes_raise_a_clear_error(cls):
    enc = cls("5x1x4")
    g = enc.random(np.random.default_rng(4), 1)[0]
    for bad_value in (np.nan, np.inf):
        h = g.copy()
        h[3] = bad_value
        with pytest.raises(GenomeError, match=r"genes \[3\] are NaN or infinite"):
            enc.decode(h)
    with pytest.raises(GenomeError, match=rf"shape \({enc.n_genes},\)"):
        enc.decode(g[:-1])
    with pytest.raises(GenomeError, match="real numbers"):
        enc.decode(["a"] * enc.n_genes)
    with pytest.raises(GenomeError, match="shape \\(P,"):
        enc.decode_all(g)


def test_encoding_factory():
    assert isinstance(bodies.encoding("cppn", [4, 4, 3], n_hidden=4), CPPN)
    assert bodies.encoding("direct", "5x1x4").n_genes == 60
    with pytest.raises(ConfigError, match="^codesign.encoding: unknown encoding 'grn'"):
        bodies.encoding("grn", "5x1x4")
    with pytest.raises(ConfigError, match="^codesign: bad parameters"):
        bodies.encoding("direct", "5x1x4", n_hidden=4)


def test_cppn_actuation_spreads_over_its_range():
    # A squashed phase output (pi (1 + tanh)) saturates to 0 = 2 pi at both ends; this catches that.
    enc = CPPN("4x4x3")
    bodies_ = [b for b in enc.decode_all(enc.random(np.random.default_rng(5), 200)) if b.viable]
    phase = np.concatenate([b.phase for b in bodies_])
    offset = np.concatenate([b.offset for b in bodies_])
    counts = np.histogram(phase, bins=4, range=(0, 2 * np.pi))[0]
    assert counts.min() > 0.1 * len(phase), f"phases bunch up: {counts.tolist()} per quarter turn"
    assert (offset < -0.5).mean() > 0.1 and (offset > 0.5).mean() > 0.1
