"""vsr_mj/config/: the schemas, every vocabulary, one error format, and the config checked once at the door."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from conftest import cli, compose_main, group_options
from omegaconf import OmegaConf

from vsr_mj import config
from vsr_mj.config import ConfigError, PhysicsConfig, SimConfig
from vsr_mj.evaluation.build import build
from vsr_mj.physics import environment
from vsr_mj.runs.cli import EXIT_CONFIG


# ---------------------------------------------------------------------------- integers
@pytest.mark.parametrize(
    "value, strict, loose",
    [
        (3, True, True),
        (np.int64(3), True, True),
        (2.0, False, True),
        (2.5, False, False),
        (True, False, False),
        (float("inf"), False, False),
        ("2", False, False),
        (None, False, False),
    ],
)
def test_is_integer_is_the_one_spelling_of_an_integer(value, strict, loose):
    assert config.is_integer(value) is strict
    assert config.is_integer(value, integral_float=True) is loose


# ---------------------------------------------------------------------------- vocabularies
CHOICES = [(PhysicsConfig, "physics"), (SimConfig, "sim")]


@pytest.mark.parametrize("schema, prefix", CHOICES)
def test_every_string_key_names_its_vocabulary_in_one_error_format(schema, prefix):
    fields = [f for f in dataclasses.fields(schema) if "choices" in f.metadata]
    assert fields, schema
    for f in fields:
        options = f.metadata["choices"]
        assert f.default in options
        for word in options:  # every word of the vocabulary makes a config
            assert getattr(schema(**{f.name: word}), f.name) == word
        with pytest.raises(ConfigError) as e:
            schema(**{f.name: "nonsense"})
        assert str(e.value) == f"{prefix}.{f.name}: 'nonsense' is not one of {', '.join(options)}"


def test_a_bad_word_on_the_command_line_is_refused_before_anything_is_written(tmp_path):
    run = tmp_path / "run"
    res = cli("vsr_mj.main", "experiment=smoke", "sim.integrator=leapfrog", f"hydra.run.dir={run}")
    assert res.returncode == EXIT_CONFIG
    assert "sim.integrator: 'leapfrog' is not one of euler, implicit, implicitfast, rk4, discrete" in res.stderr
    assert not run.exists() or not any(run.iterdir())  # (Hydra makes the folder; vsr_mj writes nothing)


# ---------------------------------------------------------------------------- tagged mappings
def test_a_terrain_comes_back_with_every_default_and_integer_keys_as_ints():
    spec = config.check_terrain({"type": "hilly", "height": 1, "wavelength": 6, "seed": 2.0}, "env.terrain")
    assert spec == {"type": "hilly", "height": 1.0, "wavelength": 6.0, "seed": 2, "start": 2.0, "length": 150.0, "resolution": 4}
    assert type(spec["seed"]) is int and type(spec["height"]) is float
    assert list(spec) == ["type", "height", "wavelength", "seed", "start", "length", "resolution"]
    assert config.check_terrain(None, "env.terrain") is None and config.check_terrain({"type": "flat"}, "k") is None


def test_a_scenario_comes_back_with_every_term_filled_in():
    terms = config.check_scenario([{"type": "sin", "cycles": 2}, {"type": "step"}], "scenarios.s")
    assert terms == [
        {"type": "sin", "amplitude": 1.0, "cycles": 2.0, "phase": 0.0},
        {"type": "step", "at": 0.5, "value": 0.0, "before": 0.0},
    ]
    g = environment.scenario({"s": terms}, "s", 100, checked=True)
    assert np.array_equal(g, environment.scenario({"s": [{"type": "sin", "cycles": 2}, {"type": "step"}]}, "s", 100))


# ---------------------------------------------------------------------------- the door
def test_a_config_is_checked_once_and_a_checked_one_not_again(monkeypatch):
    """`build` checks a composed config once (each schema once); handed a `Checked`, not at all."""
    calls = []
    validate = config.validate

    def counted(cfg, schema, prefix="", skip=()):
        calls.append(schema)
        return validate(cfg, schema, prefix, skip)

    for where in (config, config.checks, config.schemas):  # every module that calls it by name
        monkeypatch.setattr(where, "validate", counted)
    cfg = compose_main(["env=hilly", "experiment=smoke"])
    checked = config.check_main(cfg)
    once = {"MainConfig", "PhysicsConfig", "SimConfig", "MorphConfig", "ControllerConfig", "EnvConfig", "EAConfig", "RenderConfig"}
    assert sorted(s.__name__ for s in calls) == sorted(once)
    assert checked.terrain["type"] == "hilly" and checked.physics == PhysicsConfig() and config.check_main(checked) is checked
    calls.clear()
    parts = build(checked, capacity=1)
    # (kernel bonds, the default, also make their tendon form for the stability check: a physics of its own)
    assert all(s is PhysicsConfig for s in calls) and parts.robot.physics is checked.physics
    assert parts.robot.tendon_form().physics.bond_layout == "beam" and len(calls) == (parts.robot.physics.bond_layout == "kernel")
    assert parts.robot.terrain.spec == checked.terrain
    calls.clear()
    build(cfg, capacity=None)
    assert sorted(s.__name__ for s in calls if s is not PhysicsConfig) == sorted(once - {"PhysicsConfig"})


def test_a_world_only_build_has_no_evaluator():
    parts = build(compose_main(["experiment=smoke"]), capacity=None)
    assert parts.evaluator is None and parts.robot.n == 4
    assert parts.evaluator_for(parts.evolution).robot.n == 4  # built when asked for


# ---------------------------------------------------------------------------- bad physics
@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"youngs_modulus_pa": -1.0}, "physics.youngs_modulus_pa"),
        ({"side_m": float("nan")}, "physics.side_m"),
        ({"floor": "moon"}, "physics.floor"),
        ({"floor_depth": "deep"}, "physics.floor_depth"),
        ({"bond_layout": "x9"}, "physics.bond_layout"),
        ({"bond_damper": "magic"}, "physics.bond_damper"),
        ({"static_friction": -0.1}, "physics.static_friction"),
        ({"poisson_ratio": 0.6}, "physics.poisson_ratio"),
    ],
)
def test_bad_physics_names_the_key(kwargs, key):
    """A PhysicsConfig checks itself when it is made, naming the key."""
    with pytest.raises(ConfigError, match=key):
        PhysicsConfig(**kwargs)


def test_bad_timestep_names_the_key():
    with pytest.raises(ConfigError, match="sim.timestep_s: must be > 0"):
        SimConfig(timestep_s=-1e-4)


@pytest.mark.parametrize(
    "override, key",
    [
        ("env.terrain.height=-1", "env.terrain.height: must be >= 0"),
        ("env.terrain.wavelength=0", "env.terrain.wavelength: must be > 0"),
        ("env.terrain.seed=1.5", "env.terrain.seed: must be an integer"),
        ("env.terrain.type=mountains", "env.terrain.type: 'mountains' is not one of flat, hilly, steppy, slope"),
        (
            "+env.terrain.angle=3",
            "env.terrain: unknown key 'angle' for a hilly terrain (allowed: height, length, resolution, seed, start, wavelength)",
        ),
        ("env.terrains.hills1.height=nan", "env.terrains.hills1.height: must be a finite number"),
        ("env.validation=[hills9]", "unknown scenario 'hills9'"),
        ("+env.terrains.flat={type: flat}", "env.terrains.flat: 'flat' also names a gravity scenario"),
    ],
)
def test_bad_terrain_parameters_are_clear_errors(tmp_path, override, key):
    res = cli("vsr_mj.main", "experiment=smoke", "env=hilly", override, f"hydra.run.dir={tmp_path / 'run'}")
    assert res.returncode == EXIT_CONFIG, res.stderr
    assert key in res.stderr
    assert not (tmp_path / "run" / "best.json").exists()


def test_a_slope_steeper_than_allowed_and_a_missing_key_are_refused():
    with pytest.raises(ConfigError, match="env.terrain.angle: must be <= 60"):
        config.check_terrain({"type": "slope", "angle": 75}, "env.terrain")
    with pytest.raises(ConfigError, match="env.terrain.angle: a slope terrain needs it"):
        config.check_terrain({"type": "slope"}, "env.terrain")
    assert config.check_terrain({"type": "flat"}, "env.terrain") is None


@pytest.mark.parametrize(
    "terms, fragment",
    [
        ([{"type": "sine"}], "scenarios.bad[0].type: 'sine' is not one of constant, sin, step, ramp"),
        ([{"type": "sin", "freq": 2}], "scenarios.bad[0]: unknown key 'freq' for a sin term (allowed: amplitude, cycles, phase)"),
        ([{"type": "ramp", "start": 0.5, "end": 0.5}], "scenarios.bad[0]: a ramp needs end > start, got start=0.5, end=0.5"),
        ([{"type": "step", "at": "half"}], "scenarios.bad[0].at: must be a finite number, got 'half'"),
        ([{"type": "constant", "value": 12.0}], "more than |g| = 9.8"),
        ("sin", "a scenario is a list of terms"),
    ],
)
def test_bad_scenarios_name_the_problem(terms, fragment):
    with pytest.raises(ConfigError) as e:
        environment.scenario({"bad": terms}, "bad", 10)
    assert fragment in str(e.value)
    with pytest.raises(ConfigError, match="unknown scenario 'bumpy'"):
        environment.scenario({"flat": []}, "bumpy", 10)


# ---------------------------------------------------------------------------- keys nobody declared
UNDECLARED = [
    ("+morph.voxelz=1", "morph.voxelz: unknown key (did you mean morph.voxels?)"),
    ("++morph.voxelz=1", "morph.voxelz: unknown key (did you mean morph.voxels?)"),
    ("+controller.foo=1", "controller.foo: unknown key"),
    ("+env.bar=1", "env.bar: unknown key"),
    ("+sim.baz=1", "sim.baz: unknown key"),
    ("+ea.qux=1", "ea.qux: unknown key"),
    ("+physics.youngs=1", "physics.youngs: unknown key"),
    ("+sead=3", "sead: unknown key (did you mean seed?)"),
    ("+render.fpss=3", "render.fpss: unknown key (did you mean render.fps?)"),
]


@pytest.mark.parametrize("override, message", UNDECLARED)
def test_a_key_no_schema_declares_is_refused_naming_the_nearest(override, message):
    from vsr_mj import Problem

    with pytest.raises(config.ConfigError, match=re.escape(message)):
        config.check_main(config.compose(["experiment=smoke", override]))
    with pytest.raises(config.ConfigError, match=re.escape(message)):
        Problem(["experiment=smoke", override])


@pytest.mark.slow
def test_every_shipped_config_declares_every_key():
    for group in ("morph", "controller", "env", "physics", "sim", "ea", "experiment"):
        for option in group_options(group):
            try:
                config.check_main(config.compose([f"{group}={option}"]))
            except config.ConfigError as e:
                assert "unknown key" not in str(e), (group, option, e)
    config.check_export(config.compose(["morph=tripod"], config_name="export"))


@pytest.mark.robustness
def test_undeclared_keys_are_refused_by_every_entry_point(tmp_path):
    from vsr_mj.gym import VoxelRobotEnv, VoxelRobotVectorEnv
    from vsr_mj.search.codesign import CodesignProblem

    with pytest.raises(config.ConfigError, match="morph.gridd: unknown key"):
        CodesignProblem(["morph=direct", "controller=nonsensing", "+morph.gridd=1"])
    for env in (lambda: VoxelRobotEnv(["+sim.baz=1"]), lambda: VoxelRobotVectorEnv(2, ["+sim.baz=1"])):
        with pytest.raises(config.ConfigError, match="sim.baz: unknown key"):
            env()
    run = cli("vsr_mj.main", "experiment=smoke", "+morph.voxelz=1", f"hydra.run.dir={tmp_path / 'run'}")
    assert run.returncode == 2 and "morph.voxelz: unknown key" in run.stderr and not (tmp_path / "run").exists()
    out = tmp_path / "x.xml"
    exp = cli("vsr_mj.export", "morph=tripod", "+morph.voxelz=1", f"out={out}")
    assert exp.returncode == 2 and "morph.voxelz: unknown key" in exp.stderr and not out.exists()
    sweep = cli(
        "vsr_mj.main", "-m", "experiment=smoke", "+ea.qux=1", "seed=0,1", "hydra/launcher=processes", f"hydra.sweep.dir={tmp_path / 'sw'}"
    )
    assert sweep.returncode != 0 and "ea.qux: unknown key" in sweep.stderr and "no job was run" in sweep.stderr
    assert not any((tmp_path / "sw").rglob("*.json"))  # no job started
    user = tmp_path / "conf" / "morph"
    user.mkdir(parents=True)
    (user / "mine.yaml").write_text("name: mine\nvoxels: [[0, 0, 0], [1, 0, 0]]\nvoxelz: 3\n")
    own = cli("vsr_mj.main", "--config-dir", str(tmp_path / "conf"), "experiment=smoke", "morph=mine", f"hydra.run.dir={tmp_path / 'r2'}")
    assert own.returncode != 0 and "voxelz" in own.stderr


def _door(name):
    """Each library class that takes overrides, nthread and a count, as a user calls it."""
    if name == "Problem":
        from vsr_mj import Problem

        return Problem, {}, "batch_size"
    if name == "CodesignProblem":
        from vsr_mj.search.codesign import CodesignProblem

        return CodesignProblem, {}, "capacity"
    from vsr_mj.gym import VoxelRobotEnv, VoxelRobotVectorEnv

    if name == "VoxelRobotEnv":
        return VoxelRobotEnv, {}, "action_repeat"
    return (lambda overrides=(), **kw: VoxelRobotVectorEnv(kw.pop("num_envs", 2), overrides, **kw)), {}, "num_envs"


DOORS = ["Problem", "CodesignProblem", "VoxelRobotEnv", "VoxelRobotVectorEnv"]


CASES = [
    (dict(overrides="morph=worm"), "overrides: expected a list of overrides such as ['morph=worm'], got a single string"),
    (dict(nthread=-1), "nthread: must be an integer from 1 to 4096"),
    (dict(nthread=2.5), "nthread: must be an integer from 1 to 4096"),
    (dict(nthread="2"), "nthread: must be an integer from 1 to 4096"),
    (dict(count=10**9), "{count}: must be an integer from 1 to"),
    (dict(count=0), "{count}: must be an integer from 1 to"),
    (dict(count=float("nan")), "{count}: must be an integer from 1 to"),
]


@pytest.mark.parametrize(
    "door, kwargs, message",
    [(d, k, m) for d in DOORS for k, m in CASES if not (d == "VoxelRobotEnv" and "nthread" in k)],  # one env: one thread
)
def test_library_arguments_out_of_range_are_refused_naming_them(door, kwargs, message):
    make, base, count = _door(door)
    kwargs = {**base, **kwargs}
    kwargs.setdefault("overrides", ["experiment=smoke"] if door != "CodesignProblem" else ["experiment=smoke", "morph=direct"])
    if "count" in kwargs:
        kwargs[count] = kwargs.pop("count")
    with pytest.raises(config.ConfigError, match=re.escape(message.format(count=count))):
        make(**kwargs)


@pytest.mark.parametrize("setting", ["hydra.launcher.grace_s=nan", "hydra.launcher.grace_s=-1", "hydra.launcher.n_jobs=99999999999"])
def test_launcher_settings_out_of_range_are_one_line_and_no_job_runs(tmp_path, setting):
    res = cli(
        "vsr_mj.main", "-m", "experiment=smoke", "seed=0,1", "hydra/launcher=processes", setting, f"hydra.sweep.dir={tmp_path / 'sw'}"
    )
    assert res.returncode != 0 and f"error: {setting.split('=')[0]}: expected" in res.stderr and "no job was run" in res.stderr
    assert not any((tmp_path / "sw").rglob("*.json"))


def test_gym_arguments_out_of_range_are_refused_naming_them():
    from vsr_mj.gym import VoxelRobotEnv, VoxelRobotVectorEnv

    with pytest.raises(config.ConfigError, match=r"num_envs: must be an integer from 1 to 1000000, got 1000000000"):
        VoxelRobotVectorEnv(10**9, ["morph=worm"])
    with pytest.raises(config.ConfigError, match=r"overrides: expected a list of overrides such as \['morph=worm'\]"):
        VoxelRobotEnv("morph=worm")


def test_sweeps_run_under_processes_unless_told_otherwise():
    # a killed job then fails alone (tests/test_sweep.py); joblib ends the whole sweep on a kill -9
    hc = config.compose(["experiment=smoke"], return_hydra_config=True).hydra
    assert hc.launcher._target_.endswith("ProcessLauncher")
    hc = config.compose(["experiment=smoke", "hydra/launcher=joblib"], return_hydra_config=True).hydra
    assert "joblib" in hc.launcher._target_.lower()


def test_a_composition_again_is_a_config_of_its_own_and_a_users_folder_is_read_anew(tmp_path, monkeypatch):
    calls = []
    real = config._compose
    monkeypatch.setattr(config, "_compose", lambda *a: calls.append(a) or real(*a))
    config._composed.cache_clear()
    overrides = ["experiment=smoke", "seed=71"]
    first = config.compose(overrides)
    first.seed = 5
    again = config.compose(overrides)
    assert again.seed == 71 and len(calls) == 1  # composed once, each call its own copy
    # settings of values share the composition of the groups they come with
    assert config.compose(["ea.n_gen=4", "experiment=smoke", "seed=3"]).ea.n_gen == 4 and len(calls) == 1
    assert config.compose(["experiment=smoke", "morph=biped"]).morph.name == "biped" and len(calls) == 2
    mine = tmp_path / "conf" / "controller"
    mine.mkdir(parents=True)
    path = [f"hydra.searchpath=[file://{tmp_path / 'conf'}]", "controller=mine"]
    for spread in (0.5, 0.25):  # the user's file changes between two compositions
        (mine / "mine.yaml").write_text(f"name: mine\ncls: custom_controller.Constant\nparams:\n  spread: {spread}\n")
        assert config.compose(path).controller.params.spread == spread


def _hydras_own(overrides, config_name="config"):
    """What Hydra's compose gives, uncached, or the error it raises (type and message)."""
    try:
        cfg = config._compose(config_name, tuple(overrides), False)
    except Exception as e:  # noqa: BLE001 - the error is the result compared
        return type(e), str(e)
    return OmegaConf.to_yaml(cfg), OmegaConf.is_struct(cfg), [type(cfg._get_node(k)).__name__ for k in cfg]


@pytest.mark.parametrize(
    "overrides",
    [
        ["morph=biped", "ea.n_gen=3", "seed=4"],
        ["ea.n_gen=3", "morph=biped"],  # a group after a setting: still composed first
        ["seed=3", "seed=5"],  # the last setting wins
        ["+extra.key=[1,2]", "seed=2"],
        ["render={width: 320}", "render.width=200"],  # a dict, then a setting in it: 200
        ["render.width=200", "render={width: 320}"],  # and the other way round: 320
        ["morph={name: worm}", "morph.name=x"],  # a dict for a group is a setting of its node
        ["morph.name=x", "morph={name: worm}"],
        ["seed=3", "hydra.job.chdir=true", "seed=5", "experiment=smoke"],
        ["seed@x=1"],
        ["~hydra"],
        ["morph@x=biped"],
        ["~record_trajectories", "seed=1"],
        ["ea.generations=3"],  # not a key: Hydra's error, word for word
        ["+seed=3"],
        ["seed=oops"],
        ["morph=nosuch", "seed=1"],
        ["seed=1,2"],
        ["seed=[1"],
    ],
)
def test_a_composition_is_hydras_own_bit_for_bit_or_its_error_word_for_word(overrides):
    want = _hydras_own(overrides)
    try:
        cfg = config.compose(overrides)
    except Exception as e:  # noqa: BLE001
        assert (type(e), str(e)) == want
        return
    assert (OmegaConf.to_yaml(cfg), OmegaConf.is_struct(cfg), [type(cfg._get_node(k)).__name__ for k in cfg]) == want


def test_the_schemas_are_stored_again_where_hydras_store_lost_them():
    """`config.register` is a look where the schemas are in the store, and stores them again
    where they are not (a joblib or submitit job re-creates Hydra's plugins without them)."""
    from hydra.core.config_store import ConfigStore

    launchers = ConfigStore.instance().repo["hydra"]["launcher"]
    config.register()
    del launchers["processes.yaml"]
    config.register()
    assert "processes.yaml" in launchers
    hc = config.compose(["experiment=smoke", "hydra/launcher=processes"], return_hydra_config=True).hydra
    assert hc.launcher._target_.endswith("ProcessLauncher")
