"""Terrain (vsr_mj/physics/terrain.py): what robots do on it, its reproducibility, its drawing, its errors."""

import json

import mujoco
import numpy as np
import pytest
from conftest import cli, compose_main

from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot
from vsr_mj.config import PhysicsConfig, SimConfig
from vsr_mj.evaluation.build import build
from vsr_mj.physics import terrain
from vsr_mj.physics.simulation import Simulation
from vsr_mj.system import records
from vsr_mj.views import replay

S0 = 0.01
# A worm gait that walks +x on flat ground: the best hill-climbed row of the reference
# (benchmarks/data/open_loop.csv, worm search 62), rest sides (m) and phases of eq. 1.
GAIT_REST = np.array([10.7509, 9.2602, 9.0604, 11.0]) * 1e-3
GAIT_PHASE = np.array([2.383072, 2.561153, 2.238219, 5.801684])
GAIT = ["morph=worm", "controller=nonsensing", "controller.params.amplitude_m=0.001", "sim=fast"]


def walk(terrain_override: str | None = None) -> float:
    """The gait's distance (mm) at sim=fast, on flat ground or on the terrain given."""
    over = GAIT + ([f"++env.terrain={terrain_override}"] if terrain_override else [])
    b = build(compose_main(over), 1, 1)
    theta = np.empty((1, 8))
    theta[0, 0::2], theta[0, 1::2] = GAIT_REST, GAIT_PHASE
    return float(b.evaluator.evaluate(theta).fitness_mm[0])


def rest_drift(angle: float, mu_s: float, mu_d: float) -> float:
    """How far (m, along x) a worm at rest on a slope moves between 0.42 s and 0.84 s."""
    m = morphology.builtin("worm")
    ground = terrain.build({"type": "slope", "angle": angle, "start": -20}, S0, m.extent[0])
    r = Robot(m, PhysicsConfig(static_friction=mu_s, dynamic_friction=mu_d), SimConfig(timestep_s=5e-4), terrain=ground)
    sim = Simulation(r, 1, 1)
    sim.reset(1)
    assert r.centres(sim.qpos[:1])[0, :, 2].min() > ground.height(0.0, 0.0)  # lifted onto the slope
    sides = np.full((1, r.n), S0)
    for k in range(1680):
        if k == 840:
            x0 = r.com(sim.qpos[:1])[0, 0]
        sim.set_sides(sides)
        assert not sim.step()
    return float(r.com(sim.qpos[:1])[0, 0] - x0)


def test_a_robot_at_rest_on_a_slope_drifts_downhill_unless_friction_holds_it():
    # tan 20 deg = 0.36: above mu = 0.3 it slides downhill, under mu_s = 1, mu_d = 0.5 it stays
    assert rest_drift(20.0, 0.3, 0.25) < -0.02  # uphill along +x: drifts back
    assert rest_drift(-20.0, 0.3, 0.25) > 0.02  # downhill along +x: drifts forward
    assert abs(rest_drift(20.0, 1.0, 0.5)) < 1e-6


def test_a_step_taller_than_a_voxel_stops_a_gait_that_walks_on_flat_ground():
    flat = walk()
    assert flat > 100.0
    # one step 1.5 sides tall, 1 side ahead of the worm's front (the front is 20 mm ahead of the start)
    assert walk("{type: steppy, height: 1.5, width: 100, start: 1}") < 40.0
    assert walk("{type: steppy, height: 0.2, width: 100, start: 1}") > 0.5 * flat  # a low step: climbed
    # (the threshold is sharp: this gait climbs 0.2 sides, not 0.3, with kernel bonds; 0.3, not 0.5, with tendons)
    assert walk("{type: slope, angle: 5, start: 1}") < walk("{type: slope, angle: -5, start: 1}")


def test_terrain_seeds_reproduce_bit_for_bit_and_differ_between_seeds():
    spec = {"type": "hilly", "height": 1.0, "wavelength": 8, "seed": 3}
    a, b = terrain.build(spec, S0, 4), terrain.build(dict(spec), S0, 4)
    c = terrain.build({**spec, "seed": 4}, S0, 4)
    assert np.array_equal(a.heights, b.heights) and not np.array_equal(a.heights, c.heights)
    assert a.heights.max() == pytest.approx(1.0 * S0) and a.heights.min() == 0.0
    x_front = 0.5 * 4 * S0
    assert np.all(a.heights[:, a.x0 + a.dx * np.arange(a.heights.shape[1]) <= x_front + 2 * S0] == 0.0)  # flat start
    steps = terrain.build({"type": "steppy", "height": 0.5, "width": 4, "seed": 1}, S0, 4)
    assert np.array_equal(steps.heights, terrain.build({"type": "steppy", "height": 0.5, "width": 4, "seed": 1}, S0, 4).heights)
    assert len(np.unique(steps.heights)) > 10 and steps.heights.max() <= 0.5 * S0
    d1 = walk("{type: hilly, height: 0.5, wavelength: 8, seed: 1, start: 0.5}")
    assert d1 == walk("{type: hilly, height: 0.5, wavelength: 8, seed: 1, start: 0.5}")
    assert d1 != walk("{type: hilly, height: 0.5, wavelength: 8, seed: 2, start: 0.5}")


def test_the_drawn_height_field_is_the_ground_the_floor_feels():
    m = morphology.builtin("tripod")
    for spec in ({"type": "hilly", "height": 1.0, "wavelength": 6, "seed": 0, "start": -3}, {"type": "slope", "angle": -10}):
        t = terrain.build(spec, S0, m.extent[0])
        r = Robot(m, terrain=t)
        d = mujoco.MjData(r.model)
        mujoco.mj_forward(r.model, d)
        rng = np.random.default_rng(0)
        rows, cols = rng.integers(0, t.heights.shape[0], 30), rng.integers(0, t.heights.shape[1], 30)
        geom = np.zeros(1, np.int32)
        group = np.array([1, 0, 0, 0, 0, 0], np.uint8)  # geom group 0 (the ground); voxels are group 0 too
        for rr, cc in zip(rows, cols):
            x, y = t.x0 + cc * t.dx, t.y0 + rr * t.dy
            if abs(y) < 0.05 and abs(x) < 0.05:
                continue  # under the robot
            dist = mujoco.mj_ray(r.model, d, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]), group, 1, -1, geom)
            assert r.model.geom(int(geom[0])).name == "terrain"
            assert 1.0 - dist == pytest.approx(t.heights[rr, cc], abs=1e-6)  # MuJoCo keeps heights as float32
            assert t.height(x, y) == pytest.approx(t.heights[rr, cc], abs=1e-12)


@pytest.mark.slow
def test_terrain_runs_validate_on_other_terrains_and_their_records_rebuild_the_terrain(tmp_path):
    run = tmp_path / "run"
    over = ["experiment=smoke", "morph=worm", "env=steppy", "controller=nonsensing", "sim=fast", "sim.n_sim=1400", "ea.n_gen=2"]
    over += ["env.terrain.start=0", "env.terrains.steps1.start=0", "env.terrains.steps2.start=0", "env.terrain.height=0.5"]
    res = cli("vsr_mj.main", *over, f"hydra.run.dir={run}")
    assert res.returncode == 0, res.stderr
    val = json.loads((run / records.VALIDATION).read_text())["scenarios"]
    assert set(val) == {"steps1", "steps2", "flat_ground"}
    fitness = records.Result.read(run / records.RESULT).fitness_mm
    assert len({fitness, *(v["distance_mm"] for v in val.values())}) == 4  # each ground gives its own distance

    rep = replay.replay(run)  # best.json rebuilds the evolution terrain
    assert rep.fitness_mm == fitness
    assert rep.parts.robot.terrain.kind == "steppy"
    again = replay.replay(run, "steps2")
    assert again.fitness_mm == val["steps2"]["distance_mm"]
    assert not np.array_equal(rep.parts.robot_for("steps2").terrain.heights, rep.parts.robot.terrain.heights)


@pytest.mark.slow
def test_the_report_tabulates_terrain_environments_and_their_validation_grounds(tmp_path):
    from vsr_mj import report

    sweep = tmp_path / "sweep"
    base = ["experiment=smoke", "morph=worm", "env=hilly", "sim=fast", "ea.n_gen=1", "env.terrain.start=-2"]
    for ctrl in ("nonsensing", "sensing"):
        for seed in (0, 1):
            res = cli("vsr_mj.main", *base, f"controller={ctrl}", f"seed={seed}", f"hydra.run.dir={sweep / f'{ctrl}{seed}'}")
            assert res.returncode == 0, res.stderr
    files = report.write_report(sweep)
    rows = {(r.measure, r.morph): r for r in report.table3(report.load(sweep).runs, "hilly")}
    assert set(m for m, _ in rows) == {"fitness", "hills1", "hills2", "hills3", "flat_ground"}
    hills2 = rows[("hills2", "worm")].cells
    assert hills2["sensing"].n == 2 and np.isfinite(hills2["nonsensing"].rho)
    assert "table3_hilly.md" in files and "fig6_hilly.png" in files and "fig2_hilly.png" in files
    md = (sweep / "report" / "report.md").read_text()
    assert "Table 3: hilly environment" in md and "| hills1 | worm |" in md


def test_the_camera_sees_the_terrain_in_place_of_the_floor(needs_gl):
    """Segmentation of the tracking camera: a terrain robot's ground is the height field, drawn."""
    m = morphology.builtin("tripod")
    shares = {}
    for name, ground in (("flat", None), ("hilly", terrain.build({"type": "hilly", "height": 1, "wavelength": 6, "start": -5}, S0, 5))):
        r = Robot(m, terrain=ground)
        d = mujoco.MjData(r.model)
        mujoco.mj_resetDataKeyframe(r.model, d, r.rest_key)
        mujoco.mj_forward(r.model, d)
        seg = mujoco.Renderer(r.model, 90, 120)
        try:
            seg.enable_segmentation_rendering()
            seg.update_scene(d, camera="track")
            ids = seg.render()[:, :, 0]
        finally:
            seg.close()
        shares[name] = {g: float(np.mean(ids == r.model.geom(g).id)) for g in ("floor", "terrain") if _has_geom(r.model, g)}
    assert shares["flat"]["floor"] > 0.2 and "terrain" not in shares["flat"]
    assert shares["hilly"]["terrain"] > 0.2 and shares["hilly"]["floor"] == 0.0  # the plane is hidden


def _has_geom(model, name: str) -> bool:
    try:
        model.geom(name)
        return True
    except KeyError:
        return False
