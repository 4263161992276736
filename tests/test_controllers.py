"""Controllers: parameter counts, bounds, eq. 1, the MLP of eq. 2-3, bad parameters, plugins, the allow-list."""

import numpy as np
import pytest
from conftest import crafted, gl_problem, run_cli
from omegaconf import OmegaConf

from vsr_mj import controllers
from vsr_mj.config import ConfigError
from vsr_mj.controllers import InvalidParameters
from vsr_mj.controllers.nonsensing import NonSensing
from vsr_mj.controllers.sensing import Sensing, hidden_units
from vsr_mj.system import records

COMMON = dict(s0_m=0.01, delta_s_m=0.001, frequency_hz=40.0, control_period_s=1.4e-4)


@pytest.mark.parametrize("n, h", [(4, 3), (6, 4), (8, 5)])
def test_parameter_counts(n, h):
    assert NonSensing(n, **COMMON).n_params == 2 * n
    s = Sensing(n, **COMMON)
    assert hidden_units(n) == s.h == h
    assert s.n_params == (3 * n + 1) * h + h + n * h + n  # W1, b1, W2, b2
    assert s.n_params == {4: 58, 6: 110, 8: 178}[n]


def test_random_parameters_respect_bounds():
    rng = np.random.default_rng(0)
    ns = NonSensing(6, **COMMON)
    th = ns.random(rng, 500)
    lo, hi = ns.bounds()
    assert np.all(th >= lo) and np.all(th <= hi)
    assert th[:, 0::2].min() >= 0.009 and th[:, 0::2].max() <= 0.011
    assert th[:, 1::2].min() >= 0 and th[:, 1::2].max() < 2 * np.pi
    assert th[:, 0::2].std() > 0.0004  # really drawn over the range
    s = Sensing(6, **COMMON)
    w = s.random(rng, 100)
    assert w.shape == (100, 110) and np.abs(w).max() <= 1.0 and w.std() > 0.5


def test_mutated_rest_values_are_clipped_to_bounds():
    rng = np.random.default_rng(1)
    ns = NonSensing(4, **COMMON)
    th = ns.clip(ns.random(rng, 200) + rng.normal(0.0, 1.0, (200, 8)))  # sigma_mut = 1
    assert th[:, 0::2].min() == pytest.approx(0.009) and th[:, 0::2].max() == pytest.approx(0.011)
    assert np.abs(th[:, 1::2]).max() > 2 * np.pi  # phases are not bounded


def test_nonsensing_commands_are_eq_1():
    ns = NonSensing(4, **COMMON)
    th = ns.random(np.random.default_rng(2), 5)
    policy = ns.bind(th)
    out = np.empty((5, 4))
    for k in (0, 1, 17, 9999):
        policy.act(k, None, out)
        expected = th[:, 0::2] + 0.001 * np.sin(2 * np.pi * 40.0 * k * 1.4e-4 + th[:, 1::2])
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-15)
    assert ns.side_limits() == pytest.approx((0.008, 0.012))


def test_sensing_outputs_are_eq_2_3():
    s = Sensing(6, **COMMON)
    rng = np.random.default_rng(3)
    th = s.random(rng, 4)
    senses = rng.normal(0, 1, (4, 6, 3))
    out = np.empty((4, 6))
    k = 123
    s.bind(th).act(k, senses, out)
    for p in range(4):
        w1, b1, w2, b2 = (a[p] for a in s.unpack(th))
        x = np.concatenate([senses[p].ravel(), [np.sin(2 * np.pi * 40.0 * k * 1.4e-4)]])
        o = np.tanh(w2 @ np.maximum(w1 @ x + b1, 0) + b2)
        np.testing.assert_allclose(out[p], 0.01 + 0.001 * o, rtol=1e-12)
    assert s.side_limits() == pytest.approx((0.009, 0.011))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_parameters_are_rejected(bad):
    s = Sensing(4, **COMMON)
    th = s.random(np.random.default_rng(0), 3)
    th[1, 7] = bad
    with pytest.raises(InvalidParameters, match="parameter 7 of individual 1"):
        s.bind(th)
    with pytest.raises(InvalidParameters, match=r"shape \(P, 58\)"):
        s.bind(th[:, :10])


def _cfg(**kw):
    base = dict(name="x", cls="vsr_mj.controllers.sensing.Sensing", s0_m=0.01, delta_s_m=0.001, frequency_hz=40.0, params={})
    base.update(kw)
    return OmegaConf.create(base)


def test_load_errors_name_the_key():
    with pytest.raises(ConfigError, match="controller.cls: cannot import 'vsr_mj.controllers.nope.X'"):
        controllers.load(_cfg(cls="vsr_mj.controllers.nope.X"), 4, 1e-4)
    with pytest.raises(ConfigError, match="controller.cls: 'numpy.ndarray' is not a vsr_mj.controllers.Controller"):
        controllers.load(_cfg(cls="numpy.ndarray"), 4, 1e-4)
    with pytest.raises(ConfigError, match=r"controller.params: Sensing rejects \['hidden_rato'\]"):
        controllers.load(_cfg(params={"hidden_rato": 0.5}), 4, 1e-4)
    with pytest.raises(ConfigError, match="controller.params.hidden_ratio: must be a finite number > 0"):
        controllers.load(_cfg(params={"hidden_ratio": -1}), 4, 1e-4)
    with pytest.raises(ConfigError, match="controller.delta_s_m"):
        controllers.load(_cfg(delta_s_m=0.02), 4, 1e-4)


def test_a_plugin_controller_needs_only_a_module_and_a_yaml():
    from conftest import ROOT
    from omegaconf import OmegaConf

    node = OmegaConf.load(ROOT / "tests" / "conf" / "controller" / "constant.yaml")
    node = OmegaConf.merge(_cfg(cls=None), node)
    c = controllers.load(node, 4, 1e-4)
    assert type(c).__name__ == "Constant" and c.n_params == 4 and c.spread == 0.5


EVIL = """
from pathlib import Path
Path(__file__).with_name("IMPORTED").write_text("code from a run folder ran")
from vsr_mj.controllers.nonsensing import NonSensing as Evil
"""


@pytest.mark.slow
@pytest.mark.robustness
def test_a_record_naming_foreign_code_runs_none_unless_allowed(finished_run, tmp_path):
    run = crafted(finished_run, tmp_path, **{"config.controller.cls": "evil_ctrl.Evil", "cls": "evil_ctrl.Evil"})
    (tmp_path / "evil_ctrl.py").write_text(EVIL)  # importable from the cwd
    env = {"PYTHONPATH": str(tmp_path)}
    res = run_cli("vsr_mj.render", str(run), "--no-video", cwd=tmp_path, env=env)
    assert res.returncode == 2
    assert "'evil_ctrl.Evil', which is not a built-in controller" in res.stderr and "--allow-controller evil_ctrl.Evil" in res.stderr
    assert not (tmp_path / "IMPORTED").exists()
    assert {p.name for p in run.iterdir()} == {records.BEST, records.RESULT, records.CONFIG}
    if gl_problem():
        pytest.skip(f"no off-screen OpenGL for the allowed render: {gl_problem()}")
    res = run_cli("vsr_mj.render", str(run), "--no-video", "--allow-controller", "evil_ctrl.Evil", cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "IMPORTED").exists() and (run / "strip.png").exists()


@pytest.mark.robustness
def test_the_gym_envs_of_a_record_naming_foreign_code_run_none_unless_allowed(finished_run, tmp_path, monkeypatch):
    from vsr_mj.config import ConfigError
    from vsr_mj.gym import VoxelRobotEnv, VoxelRobotVectorEnv

    run = crafted(finished_run, tmp_path, **{"config.controller.cls": "evil_gym.Evil", "cls": "evil_gym.Evil"})
    (tmp_path / "evil_gym.py").write_text(EVIL)
    monkeypatch.syspath_prepend(str(tmp_path))  # importable: only the rule stands between the record and its code
    for make in (lambda **k: VoxelRobotEnv.from_run(run, **k), lambda **k: VoxelRobotVectorEnv.from_run(run, 2, **k)):
        with pytest.raises(ConfigError, match="'evil_gym.Evil', which is not a built-in controller"):
            make()
        assert not (tmp_path / "IMPORTED").exists()
    env = VoxelRobotEnv.from_run(run, allowed_controllers=["evil_gym.Evil"])  # allowed explicitly: it runs
    assert (tmp_path / "IMPORTED").exists() and env.robot is not None


@pytest.mark.parametrize("value", [1e308, -1e300, 1e20])
def test_parameters_near_overflow_are_refused_naming_them(value):
    from vsr_mj import Problem
    from vsr_mj.controllers import InvalidParameters

    p = Problem(["experiment=smoke"])
    theta = np.zeros((2, p.n_params))
    theta[1, 3] = value
    with pytest.raises(InvalidParameters, match=r"parameter 3 of individual 1 is .*beyond \+-"):
        p.evaluate(theta)
    theta[1, 3] = p.upper[3]  # anywhere in the search box, and well beyond it, still evaluates
    assert np.isfinite(p.evaluate(theta).fitness_mm).all()
