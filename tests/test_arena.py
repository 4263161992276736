"""vsr_mj/physics/arena.py: MuJoCo's options from the `sim` words, the floor that draws or collides, the terrain in its place."""

from __future__ import annotations

import mujoco
import pytest

from vsr_mj import config
from vsr_mj.config import PhysicsConfig, SimConfig
from vsr_mj.physics import arena, terrain
from vsr_mj.physics.bonds import constants

ENUMS = {
    "integrator": (config.INTEGRATORS, mujoco.mjtIntegrator),
    "solver": (config.SOLVERS, mujoco.mjtSolver),
    "cone": (config.CONES, mujoco.mjtCone),
    "jacobian": (config.JACOBIANS, mujoco.mjtJacobian),
}


@pytest.mark.parametrize("key", list(ENUMS))
def test_every_sim_word_sets_the_mujoco_option_of_that_name(key):
    words, table = ENUMS[key]
    assert len(words) == len(table.__members__)  # the vocabulary is MuJoCo's, all of it
    for word in words:
        sim = SimConfig(**{key: word})
        model = arena.spec("t", sim, PhysicsConfig(), constants(PhysicsConfig())).compile()
        assert table(getattr(model.opt, key)).name.split("_", 1)[1] == word.upper()


def test_the_centre_floor_only_draws_and_the_mujoco_floor_collides():
    for floor, collides in (("centre", False), ("mujoco", True)):
        p = PhysicsConfig(floor=floor)
        m = arena.spec("t", SimConfig(), p, constants(p), gravity=(0.0, 0.0, -9.81)).compile()
        g = m.geom("floor")
        assert bool(g.contype or g.conaffinity) is collides
        assert tuple(m.opt.gravity) == (0.0, 0.0, -9.81) and m.opt.viscosity == pytest.approx(constants(p).viscosity_pa_s)


@pytest.mark.parametrize("floor", ["centre", "mujoco"])
def test_a_terrain_replaces_the_floor_plane_and_collides_only_at_the_mujoco_floor(floor):
    p = PhysicsConfig(floor=floor)
    ground = terrain.build({"type": "hilly", "height": 1, "wavelength": 6}, p.side_m, 4)
    m = arena.spec("t", SimConfig(), p, constants(p), terrain=ground).compile()
    plane, field = m.geom("floor"), m.geom("terrain")
    assert plane.contype == plane.conaffinity == 0 and plane.rgba[3] == 0  # hidden, felt by nothing
    assert bool(field.contype or field.conaffinity) is (floor == "mujoco")
    assert m.hfield_nrow[0] == ground.heights.shape[0] and m.hfield_ncol[0] == ground.heights.shape[1]
