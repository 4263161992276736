"""Co-design runs end to end: `morph=direct|cppn` through the CLI, best.json's body, resume, replay,
render's replay, export, the Gymnasium env and the report, and the refusals of bad input."""

import csv
import json

import pytest
from conftest import SMALL, cli, compose_main, evolved_bodies, interrupted_run

from vsr_mj import main
from vsr_mj.config import FITS_ANY_BODY, ConfigError
from vsr_mj.system import records
from vsr_mj.system.records import fingerprint

GRID = "morph.grid=[3,1,2]"
RUN = [*SMALL, GRID, "ea.n_gen=3", "render.plot=false"]


@pytest.fixture(scope="module", params=[("direct", "nonsensing"), ("cppn", "distributed")], ids=["direct-ns", "cppn-distributed"])
def codesign_run(request, tmp_path_factory):
    morph, controller = request.param
    out = tmp_path_factory.mktemp(f"{morph}-{controller}") / "run"
    res = cli("vsr_mj.main", *RUN, f"morph={morph}", f"controller={controller}", f"hydra.run.dir={out}")
    assert res.returncode == 0, res.stderr
    return morph, controller, out


def test_a_codesign_run_records_its_best_body_as_a_fixed_one_that_replays_bit_for_bit(codesign_run):
    from vsr_mj.views.replay import replay

    morph, controller, out = codesign_run
    best = records.Best.read(out / records.BEST)
    result = records.Result.read(out / records.RESULT)
    body = best.body
    assert (
        body["encoding"] == morph
        and body["grid"] == [3, 1, 2]
        and len(body["genome"]) == body["n_body_genes"] + (0 if controller == "nonsensing" else best.n_params)
    )
    voxels = best.morph["voxels"]
    assert best.config["morph"]["voxels"] == voxels and best.config["morph"]["encoding"] is None
    assert 2 <= len(voxels) == body["voxels"] <= 6 and f"with {len(voxels)} voxels" in result.summary
    assert best.n_params == (2 * len(voxels) if controller == "nonsensing" else 97)
    rep = replay(out)  # what vsr_mj.render draws: the fixed body of best.json, rebuilt
    assert rep.fitness_mm == best.fitness_mm == result.fitness_mm and rep.parts.robot.n == len(voxels)
    cfg = records.read_yaml(out / records.CONFIG)  # the run's own config keeps the encoding (report, resume)
    assert cfg["morph"]["encoding"] == morph and cfg["morph"].get("voxels") is None


def test_a_codesign_runs_best_body_exports_and_makes_a_gym_env(codesign_run, tmp_path):
    import mujoco

    from vsr_mj.gym import VoxelRobotEnv, VoxelRobotVectorEnv

    _, _, out = codesign_run
    n = len(records.Best.read(out / records.BEST).morph["voxels"])
    xml = tmp_path / "best.xml"
    res = cli("vsr_mj.export", f"run={out}", f"out={xml}")
    assert res.returncode == 0, res.stderr
    assert mujoco.MjModel.from_xml_path(str(xml)).nbody == n + 1  # the world and each voxel
    env = VoxelRobotEnv.from_run(out)
    obs, _ = env.reset()
    assert env.robot.n == n and obs.shape == (3 * n + 1,) and env.action_space.shape == (n,)
    envs = VoxelRobotVectorEnv.from_run(out, 2)
    assert envs.reset()[0].shape == (2, 3 * n + 1)


def test_a_resumed_codesign_run_equals_an_uninterrupted_one(codesign_run, tmp_path, monkeypatch):
    morph, controller, whole = codesign_run
    over = [*RUN, f"morph={morph}", f"controller={controller}", "sim.nthread=2"]
    killed = tmp_path / "killed"
    interrupted_run(compose_main(over), killed, monkeypatch, after=1)
    resumed = main.run(compose_main([*over, "resume=true"]), killed)
    assert resumed.fitness_mm == records.Result.read(whole / records.RESULT).fitness_mm  # nthread 1 there (the smoke preset's)
    a, b = (records.read_json(d / records.BEST) for d in (whole, killed))
    assert a["theta"] == b["theta"] and a["body"] == b["body"] and a["morph"] == b["morph"]


def test_cmaes_evolves_a_body_too_and_resumes_to_the_same_end(tmp_path, monkeypatch):
    pytest.importorskip("cma")
    over = [*RUN, "morph=direct", "controller=nonsensing", "ea=cmaes"]
    whole = main.run(compose_main(over), tmp_path / "whole")
    interrupted_run(compose_main(over), tmp_path / "killed", monkeypatch, after=2)
    resumed = main.run(compose_main([*over, "resume=true"]), tmp_path / "killed")
    assert resumed.fitness_mm == whole.fitness_mm and resumed.evaluations == whole.evaluations == 4 + 3 * 5
    a, b = (records.read_json(tmp_path / d / records.BEST) for d in ("whole", "killed"))
    assert a["body"] == b["body"] and a["body"]["encoding"] == "direct"


def test_a_checkpoint_with_genomes_of_the_wrong_length_is_refused_naming_it(tmp_path, monkeypatch):
    over = [*RUN, "morph=direct", "controller=nonsensing"]
    out = tmp_path / "run"
    interrupted_run(compose_main(over), out, monkeypatch, after=1)
    path = out / records.CHECKPOINT
    ck = json.loads(path.read_text())
    ck["theta"] = [t[:-1] for t in ck["theta"]]  # a genome for another grid
    path.write_text(json.dumps(ck))
    with pytest.raises(ConfigError, match=r"checkpoint.json: field theta: must be 4 lists \(ea.n_pop\) of 18 numbers"):
        main.run(compose_main([*over, "resume=true"]), out)
    assert not (out / records.RESULT).exists()


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["morph=direct", "controller=sensing"], "controller: 'sensing' is for one body"),
        (["morph=direct", "morph.grid=[1,1,1]"], "morph.grid: 1x1x1 has 1 cell"),
        (["morph=direct", "morph.grid=[40,40,40]"], "morph.grid: nx = 40 cells exceeds"),
        (["morph=direct", "morph.grid=[30,30,1]"], "morph.grid: 30x30x1 = 900 cells"),
        (["morph=cppn", "morph.n_hidden=0"], "morph.n_hidden"),
        (["morph=direct", "morph.n_hidden=4"], "morph.n_hidden: only the cppn encoding"),
        (["morph=direct", "morph.min_voxels=7", GRID], "morph.min_voxels: must be an integer in [2, 6]"),
        (["morph=direct", "morph.encoding=lsystem"], "morph.encoding: unknown encoding 'lsystem'"),
        (["morph=direct", "morph.layers=[['##']]"], "morph.layers: an evolved body"),
        (["morph=direct", "env=hilly"], "env: 'hilly' has a terrain"),
    ],
)
def test_bad_codesign_input_is_one_line_naming_the_key_and_leaves_nothing(tmp_path, overrides, message):
    out = tmp_path / "run"
    overrides = ["controller=nonsensing", *overrides]  # (the default, sensing, is the first line's mistake)
    res = cli("vsr_mj.main", *SMALL, *overrides, f"hydra.run.dir={out}")
    assert res.returncode == 2 and message in res.stderr, res.stderr
    assert not out.exists()
    shown = cli("vsr_mj.main", "--cfg", "job", *SMALL, *overrides)  # the config printed alone is refused alike
    assert shown.returncode == 2 and message in shown.stderr


def test_an_evolved_body_has_no_fixed_voxels_to_export_or_build(tmp_path):
    res = cli("vsr_mj.export", "morph=cppn", f"out={tmp_path / 'x.xml'}")
    assert res.returncode == 2 and "morph: 'cppn' is a body evolved with its controller" in res.stderr and "run=DIR" in res.stderr


def test_fixed_body_configs_keep_their_fingerprint():
    fp = fingerprint(compose_main(["morph=biped"]))
    assert set(fp["morph"]) == {"name", "layers", "voxels"}  # the co-design keys at their defaults are left out
    assert fingerprint(compose_main(["morph=direct"]))["morph"]["encoding"] == "direct"


def test_the_report_groups_codesign_runs_by_body_and_draws_their_best_bodies(codesign_run, tmp_path):
    import shutil

    from vsr_mj.report import write_report

    _, _, out = codesign_run
    sweep = tmp_path / "sweep"
    for seed in (0, 1):  # two seeds of one cell, each with its own evolved body
        res = cli("vsr_mj.main", *RUN, "morph=direct", "controller=nonsensing", f"seed={seed}", f"hydra.run.dir={sweep}/direct/seed{seed}")
        assert res.returncode == 0, res.stderr
    shutil.copytree(out.parent, sweep / "other")  # the fixture's run, of the same budget
    files = write_report(sweep)
    assert "bodies.png" in files and "groups.csv" not in files  # different bodies do not split a group
    rows = {r["run"]: r for r in csv.DictReader(files["runs.csv"].open())}
    for seed in (0, 1):
        row, best = rows[f"direct/seed{seed}"], records.Best.read(sweep / f"direct/seed{seed}" / records.BEST)
        assert json.loads(row["body"]) == best.morph["voxels"] and int(row["voxels"]) == len(best.morph["voxels"])
    table = {r["morph"]: r for r in csv.DictReader(files["table2.csv"].open())}
    assert table["direct"]["nonsensing_n"] == "2" and set(table) == {"direct", codesign_run[0]}


def test_the_throughput_benchmark_reads_a_codesign_runs_population(codesign_run, capsys):
    from benchmarks import codesign

    morph, _, out = codesign_run
    rows = codesign.main(["--checkpoint", str(out / records.CHECKPOINT), "--n-sim", "50"])
    assert rows[0]["individuals"] <= 4 and rows[-1]["generation"].startswith("single body, the most common")  # the run's n_pop 4
    assert f"{out / records.CHECKPOINT} (generation 3)" in capsys.readouterr().out


def test_the_best_evolved_bodies_walk_in_one_strip(codesign_run, tmp_path, needs_gl):
    from PIL import Image

    from benchmarks import bodies

    _, _, out = codesign_run
    png = bodies.strips(out.parent, tmp_path / "strips.png", frames=3, width=64, height=48)
    assert Image.open(png).size == (3 * 64, 18 + 48)  # a label row, then the frames


ENVS = ["even", "uneven"]  # the terrain envs are refused (above)


@pytest.mark.parametrize("env", ENVS)
@pytest.mark.parametrize("controller", FITS_ANY_BODY)
@pytest.mark.parametrize("morph", evolved_bodies())
def test_every_evolved_body_config_evaluates(morph, controller, env):
    import numpy as np

    from vsr_mj.search.codesign import CodesignProblem

    problem = CodesignProblem(cfg=compose_main([f"morph={morph}", f"controller={controller}", f"env={env}", "sim.n_sim=30"]), capacity=4)
    genomes = problem.random(np.random.default_rng(0), 4)
    result = problem.evaluate(genomes)
    assert problem.encoding.name == morph and problem.encoding.grid.shape == (5, 1, 4)  # conf/morph's grid
    assert result.viable.any() and np.isfinite(result.fitness_mm[result.viable]).all()
    assert (result.fitness_mm[~result.viable] == -np.inf).all()
