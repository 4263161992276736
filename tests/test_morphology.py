"""Morphologies: built-ins, the two config formats, and validation errors."""

import numpy as np
import pytest
from conftest import compose_main
from omegaconf import OmegaConf

from vsr_mj.body import morphology
from vsr_mj.body.morphology import MorphologyError


def coords(m):
    return {tuple(int(c) for c in v) for v in m.voxels}


def test_builtins_are_the_papers_bodies():
    worm, biped, tripod = (morphology.builtin(n) for n in ("worm", "biped", "tripod"))
    assert worm.n == 4 and coords(worm) == {(x, 0, 0) for x in range(4)}
    assert biped.n == 6 and coords(biped) == {(x, 0, 1) for x in range(4)} | {(0, 0, 0), (3, 0, 0)}
    assert tripod.n == 8 and coords(tripod) == {(x, 0, 1) for x in range(5)} | {(0, 0, 0), (2, 0, 0), (4, 0, 0)}
    for m in (worm, biped, tripod):
        ex, ey, ez = m.extent
        assert ey == 1 and ex > ez  # one voxel deep in y, main dimension on x


def test_bonds_are_face_adjacent_pairs():
    biped = morphology.builtin("biped")
    bonds = {(tuple(biped.voxels[i]), tuple(biped.voxels[j]), a) for i, j, a in biped.bonds()}
    expected = {((x, 0, 1), (x + 1, 0, 1), 0) for x in range(3)} | {((0, 0, 0), (0, 0, 1), 2), ((3, 0, 0), (3, 0, 1), 2)}
    assert bonds == expected
    for m, nb in (("worm", 3), ("biped", 5), ("tripod", 7)):
        assert len(morphology.builtin(m).bonds()) == nb


def test_layers_and_voxels_agree_and_are_normalised():
    a = morphology.from_layers([["###", "#.#"], ["#..", "..."]])
    b = morphology.from_voxels([[10, 5, 4], [11, 5, 4], [12, 5, 4], [10, 5, 3], [12, 5, 3], [10, 6, 4]])
    assert np.array_equal(a.voxels, b.voxels)
    assert a.voxels.min() == 0
    assert a.ascii() == "###\n#.#\n\n#..\n..."


def test_touching_pairs_include_edge_neighbours():
    biped = morphology.builtin("biped")
    idx = biped.index()
    pairs = biped.touching_pairs()
    assert (idx[(0, 0, 0)], idx[(1, 0, 1)]) in pairs  # shares an edge
    assert (idx[(0, 0, 0)], idx[(2, 0, 1)]) not in pairs
    assert (idx[(0, 0, 0)], idx[(3, 0, 0)]) not in pairs


@pytest.mark.parametrize(
    "voxels, fragment",
    [
        ([], "no voxels"),
        ([[0, 0, 0], [1, 0, 0], [0, 0, 0]], "duplicate voxels: [0, 0, 0] (entries 0 and 2)"),
        ([[0, 0, 0], [1, 0, 0], [3, 0, 0]], "voxels [3, 0, 0] are not connected"),
        ([[0, 0, 0], [1, 1, 0]], "not face-connected"),  # edge contact is not a bond
        ([[0, 0, 0]], "single voxel"),
        ([[0, 0, 0], [1, 0]], "morph.voxels[1]: expected an [x, y, z] triple"),
        ([[0, 0, 0], [0.5, 0, 0]], "triple of integers"),
        ([[x, 0, 0] for x in range(40)], "exceeds the bound of 32"),
        # int64 would wrap around to a difference of -1 (one connected body) or overflow: Python integers do neither
        ([[-9223372036854775808, 0, 0], [9223372036854775807, 0, 0]], "extent more than 1000000 x 1 x 1 voxels exceeds"),
        ([[0, 0, 0], [99999999999999999999, 0, 0]], "extent more than 1000000 x 1 x 1 voxels exceeds"),
        ([[0, 0, 0], [float("inf"), 0, 0]], "triple of integers"),
        ([[0, 0, 0], [1e300, 0, 0]], "extent more than 1000000"),
        ([[0, 0, 0], ["1", 0, 0]], "triple of integers"),
    ],
)
def test_bad_voxel_lists_name_the_problem(voxels, fragment):
    with pytest.raises(MorphologyError, match="morph.voxels") as e:
        morphology.from_voxels(voxels)
    assert fragment in str(e.value)


def test_bad_layers_name_the_problem():
    with pytest.raises(MorphologyError, match=r"morph.layers\[0\]\[1\]: unexpected character 'x'"):
        morphology.from_layers([["##", "#x"]])
    with pytest.raises(MorphologyError, match="no voxels"):
        morphology.from_layers([["..", ".."]])
    with pytest.raises(MorphologyError, match="exactly one of morph.layers, morph.voxels and morph.vxa"):
        morphology.from_config(OmegaConf.create({"name": "x", "layers": [["##"]], "voxels": [[0, 0, 0], [1, 0, 0]]}))
    with pytest.raises(MorphologyError, match="unknown morphology 'snake'; built-ins are biped, .*tripod, .*worm"):
        morphology.builtin("snake")


def _compose(overrides):
    return compose_main(overrides, config_name="export")


def test_user_morphology_from_overrides():
    cfg = _compose(["morph.name=ell", "morph.layers=null", "morph.voxels=[[0,0,0],[1,0,0],[1,0,1]]"])
    m = morphology.from_config(cfg.morph)
    assert m.name == "ell" and m.n == 3


def test_typo_in_morph_key_is_an_error_naming_it():
    with pytest.raises(Exception, match="Could not override 'morph.voxel'"):
        _compose(["morph.voxel=[[0,0,0]]"])
    with pytest.raises(Exception, match="morph.voxels"):
        _compose(["morph.voxels=[[0,0,0.5]]"])  # a wrong type is caught by the schema
