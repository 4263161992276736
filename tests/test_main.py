"""The application: run records, determinism, bad input and values, a run that diverged, experiments."""

import csv
from pathlib import Path

import numpy as np
import pytest
from conftest import SMALL, cli, compose_main, group_options

from vsr_mj.config import ConfigError
from vsr_mj.main import run
from vsr_mj.system import records

DIVERGING = ["experiment=smoke", "controller=nonsensing", "sim.timestep_s=0.003"]  # every evaluation blows up
COMPLETE = {records.CONFIG, records.HISTORY, records.BEST, records.CHECKPOINT, records.RESULT, records.TRAJECTORIES}


def history_without_wall(run_dir: Path):
    rows = records.read_history(run_dir / records.HISTORY)
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def main(*overrides, cwd=None):
    return cli("vsr_mj.main", *overrides, cwd=cwd)


def test_a_run_writes_complete_records(tmp_path):
    res = main(*SMALL, "env=uneven", "morph=biped", f"hydra.run.dir={tmp_path}")
    assert res.returncode == 0, res.stderr
    assert COMPLETE | {records.VALIDATION} <= {p.name for p in tmp_path.iterdir()}
    hist = list(csv.DictReader(open(tmp_path / records.HISTORY)))
    assert list(hist[0]) == records.HISTORY_COLUMNS and [int(h["generation"]) for h in hist] == [0, 1, 2]
    assert [int(h["evaluations"]) for h in hist] == [4, 9, 14]
    best_so_far = [float(h["best_fitness_mm"]) for h in hist]
    assert best_so_far == sorted(best_so_far)  # the best never gets worse
    best = records.read_json(tmp_path / records.BEST)
    assert len(best["theta"]) == best["n_params"] == 110 and best["config"]["morph"]["name"] == "biped"
    val = records.read_json(tmp_path / records.VALIDATION)
    assert set(val["scenarios"]) == {"flat", "step", "sin"}
    for v in val["scenarios"].values():
        assert v["rho"] == pytest.approx(v["distance_mm"] / best["fitness_mm"])
    traj = records.read_npz(tmp_path / records.TRAJECTORIES)
    assert set(traj) == {"com_uneven", "com_flat", "com_step", "com_sin"}
    assert traj["com_uneven"].shape == (201, 3)
    assert (traj["com_uneven"][-1, 0] - traj["com_uneven"][0, 0]) * 1e3 == best["fitness_mm"]
    assert "best" in res.stdout and "generations" in res.stdout  # the summary line in the log
    assert "rho: distance in a validation scenario / fitness" in res.stdout and "age: the generations" in res.stdout  # how to read it
    assert "main.log" in {p.name for p in tmp_path.iterdir()}


def test_the_best_replays_from_its_record(tmp_path):
    from omegaconf import OmegaConf

    from vsr_mj.evaluation.build import build

    assert main(*SMALL, f"hydra.run.dir={tmp_path}").returncode == 0
    best = records.read_json(tmp_path / records.BEST)
    parts = build(OmegaConf.create(best["config"]), 1)
    ev = parts.evaluator.evaluate(np.array([best["theta"]]), parts.gravity[best["evolution_scenario"]])
    assert ev.fitness_mm[0] == best["fitness_mm"]


@pytest.mark.slow
def test_same_seed_same_result_at_one_and_two_threads(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    over = [*SMALL, "ea.n_gen=4", "controller=sensing", "seed=5"]
    assert main(*over, "sim.nthread=1", f"hydra.run.dir={a}").returncode == 0
    assert main(*over, "sim.nthread=2", f"hydra.run.dir={b}").returncode == 0
    assert history_without_wall(a) == history_without_wall(b)
    assert records.read_json(a / records.BEST)["theta"] == records.read_json(b / records.BEST)["theta"]
    c = tmp_path / "c"
    assert main(*[o for o in over if o != "seed=5"], "seed=6", f"hydra.run.dir={c}").returncode == 0
    assert history_without_wall(a) != history_without_wall(c)  # the seed matters


def _no_result(d: Path):
    names = {p.name for p in d.iterdir()} if d.exists() else set()
    return not names & {records.RESULT, records.BEST, records.HISTORY}


@pytest.mark.parametrize(
    "override, code, fragment",
    [
        ("morph=snake", 1, "Could not find 'morph/snake'"),  # 1: Hydra's composition errors
        ("controller=smart", 1, "Could not find 'controller/smart'"),
        ("ea.npop=5", 1, "Could not override 'ea.npop'"),
        ("ea.n_gen=ten", 1, "Value 'ten' of type 'str' could not be converted to Integer\n    full_key: ea.n_gen"),
        ("ea.n_pop=0", 2, "ea.n_pop: must be >= 1, got 0"),  # 2: vsr_mj's own checks (cli.EXIT_CONFIG)
        ("sim.timestep_s=-0.001", 2, "sim.timestep_s: must be > 0"),
        ("morph.layers=[['#.#']]", 2, "morph.layers: the voxels are not face-connected"),
    ],
)
def test_bad_input_fails_clearly_and_leaves_no_result(tmp_path, override, code, fragment):
    res = main(*SMALL, override, f"hydra.run.dir={tmp_path / 'run'}")
    assert res.returncode == code, res.stderr
    assert fragment in res.stderr
    assert _no_result(tmp_path / "run")


BAD_VALUES = [
    ("seed=-1", "seed: must be >= 0, got -1"),
    ("ea.sigma_mut=inf", "ea.sigma_mut: must be a finite number, got inf"),
    ("ea.p_mut=1.5", "ea.p_mut: must be <= 1, got 1.5"),
    ("ea.n_gen=-1", "ea.n_gen: must be >= 0, got -1"),
    ("controller.frequency_hz=inf", "controller.frequency_hz: must be a finite number, got inf"),
    ("controller.frequency_hz=nan", "controller.frequency_hz: must be a finite number, got nan"),
    ("controller.delta_s_m=-0.001", "controller.delta_s_m: must be > 0"),
    ("controller.params.init_range=nan", "controller.params.init_range: must be a finite number"),
    ("env.gravity_norm=inf", "env.gravity_norm: must be a finite number, got inf"),
    ("render.fps=-1", "render.fps: must be > 0, got -1.0"),
    ("render.width=0", "render.width: must be >= 2, got 0"),
    ("physics.youngs_modulus_pa=nan", "physics.youngs_modulus_pa: must be a finite number, got nan"),
    ("physics.poisson_ratio=0.5", "physics.poisson_ratio: must be < 0.5, got 0.5"),
    ("sim.timestep_s=inf", "sim.timestep_s: must be a finite number, got inf"),
    ("sim.nthread=0", "sim.nthread: must be >= 1, got 0"),
    ("morph.name=../x", "morph.name: '../x' is not a valid name"),
    ("scenarios.flat=[{type: constant, value: inf}]", "scenarios.flat[0].value: must be a finite number, got inf"),
    # values the schema took that crashed or exploded: ranges that work, costs checked before allocating
    ("env.gravity_norm=1e300", "env.gravity_norm: must be <= 1000, got 1e+300"),
    ("physics.side_m=1e-9", "physics.side_m = 1e-09 and physics.density_kg_m3 = 1000000.0 make a voxel of 1e-21 kg"),
    ("physics.density_kg_m3=1e300", "make a voxel of 1e+294 kg"),
    ("sim.n_sim=100000000", "sim.n_sim: must be <= 1e+07, got 100000000"),
    ("sim.timestep_s=1e300", "sim.timestep_s: must be <= 1, got 1e+300"),
    ("physics.side_m=1e300", "make a voxel of inf kg"),  # its cube overflowed before the range was checked
    ("ea.n_gen=100000000000000000000", "ea.n_gen: must be <= 1e+06, got 100000000000000000000"),
    ("ea.n_pop=100000000", "100,000,001 simulations (ea.n_pop + 1, or num_envs) of this 4-voxel robot"),
    (
        ("env=hilly", "env.terrain.length=10000", "+env.terrain.resolution=16"),
        "env.terrain: a height field of 641 x 160257 = 102,724,737 points",
    ),
]


@pytest.mark.robustness
@pytest.mark.parametrize("override, message", BAD_VALUES, ids=[b[0] if isinstance(b[0], str) else " ".join(b[0]) for b in BAD_VALUES])
def test_every_bad_value_is_refused_before_anything_is_written(tmp_path, override, message):
    cfg = compose_main([*SMALL, *([override] if isinstance(override, str) else override)])
    with pytest.raises(ConfigError) as e:
        run(cfg, tmp_path / "run")
    assert message in str(e.value)
    assert not (tmp_path / "run").exists()


@pytest.mark.robustness
def test_a_bug_before_the_first_write_leaves_no_folder_either(tmp_path, monkeypatch):
    from vsr_mj.physics import stability

    def broken(robot):
        raise RuntimeError("a bug in the start-of-run check")

    monkeypatch.setattr(stability, "warn_if_unstable", broken)  # reached with the folder made and locked
    with pytest.raises(RuntimeError):
        run(compose_main(SMALL), tmp_path / "run")
    assert not (tmp_path / "run").exists()
    res = main(*SMALL, f"hydra.run.dir={tmp_path / 'deep' / 'run'}")
    assert res.returncode == 1 and "RuntimeError: a bug in the start-of-run check" in res.stderr, res.stderr
    assert not (tmp_path / "deep").exists()  # nor the parents Hydra made for it


@pytest.mark.robustness
def test_nonsensing_amplitude_and_the_cli_exit(tmp_path):
    res = main(*SMALL, "controller=nonsensing", "controller.params.amplitude_m=inf", f"hydra.run.dir={tmp_path / 'run'}")
    assert res.returncode == 2 and "controller.params.amplitude_m: must be a finite number, got inf" in res.stderr
    assert not (tmp_path / "run").exists()  # not even main.log, nor the folder Hydra would have left empty


@pytest.mark.robustness
def test_a_run_in_which_everything_diverged_ends_honestly(tmp_path):
    run_dir = tmp_path / "run"
    res = main(*DIVERGING, f"hydra.run.dir={run_dir}")
    assert res.returncode == 3
    assert "every one of the 14 evaluations diverged: no result" in res.stderr
    result = records.read_json(run_dir / records.RESULT)
    assert result["status"] == "diverged" and result["fitness_mm"] is None
    com = records.read_npz(run_dir / records.TRAJECTORIES)["com_flat"]
    finite = np.isfinite(com).all(axis=1)
    k = int(np.argmin(finite))
    assert 0 < k < len(com) and finite[:k].all() and np.isnan(com[k:]).all()  # NaN after the divergence
    simulated = com[:k]  # what was simulated up to the divergence: no uninitialised memory (4.7e-310, zero rows)
    assert np.all((simulated == 0) | (np.abs(simulated) > 1e-200)) and np.all(simulated[:, 2] != 0)
    res = main(*DIVERGING, "resume=true", f"hydra.run.dir={run_dir}")
    assert res.returncode == 3 and "diverged" in res.stderr


def test_a_shorter_run_is_the_first_generations_of_a_longer_one(tmp_path):
    """What `experiment=repro_small` relies on: nothing in a generation depends on `ea.n_gen`."""
    short, long = tmp_path / "short", tmp_path / "long"
    assert main(*SMALL, "ea.n_gen=2", f"hydra.run.dir={short}").returncode == 0
    assert main(*SMALL, "ea.n_gen=4", f"hydra.run.dir={long}").returncode == 0
    assert history_without_wall(short) == history_without_wall(long)[:3]


@pytest.mark.parametrize("experiment", group_options("experiment"))
def test_every_experiment_file_composes(experiment):
    cfg = compose_main([f"experiment={experiment}"], return_hydra_config=True)
    assert cfg.ea.n_pop >= 1 and cfg.sim.n_sim >= 1
    assert cfg.sim.timestep_s == 1.4e-4  # every preset's sensing results are at the paper's timestep
    if experiment.startswith("paper"):
        assert cfg.hydra.mode.name == "MULTIRUN"
        params = cfg.hydra.sweeper.params
        assert (cfg.ea.n_pop, cfg.ea.n_gen, cfg.sim.n_sim, cfg.sim.timestep_s) == (30, 200, 10000, 1.4e-4)
        if experiment == "paper_protocol":  # the cells the engine ran, seeds outermost
            assert list(params) == ["seed", "morph", "controller"] and params.morph == "worm,biped"
            assert params.seed == "range(10)" and cfg.env.name == "even"
            return
        assert params.morph == "worm,biped,tripod" and params.controller == "nonsensing,sensing"
        assert params.seed == "range(30)"
        assert cfg.env.name == experiment.removeprefix("paper_")


def test_resume_of_a_finished_run_completes_a_plot_the_disk_did_not_take(tmp_path):
    run = tmp_path / "run"
    assert cli("vsr_mj.main", *SMALL, f"hydra.run.dir={run}").returncode == 0
    (run / "trajectory.png").unlink()  # as if the disk filled after result.json
    res = cli("vsr_mj.main", *SMALL, "resume=true", f"hydra.run.dir={run}")
    assert res.returncode == 0 and "already finished" in res.stdout and (run / "trajectory.png").read_bytes()[:4] == b"\x89PNG"
