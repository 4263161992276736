"""The library API (vsr_mj/api.py, README "Library API") and the examples that drive it."""

import re

import numpy as np
import pytest
from conftest import ROOT, SMALL, cli

import vsr_mj
from vsr_mj.api import PENALTY_MM, Problem
from vsr_mj.config import ConfigError
from vsr_mj.controllers import InvalidParameters
from vsr_mj.system import records

FAST = ["sim=fast", "sim.n_sim=400"]


def readme_block(heading: str) -> str:
    text = (ROOT / "README.md").read_text()
    section = text[text.index(heading) :]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readmes_library_example_runs_as_printed():
    namespace = {}
    exec(compile(readme_block("## Library API"), "README.md", "exec"), namespace)  # noqa: S102
    problem, result, loss = namespace["problem"], namespace["result"], namespace["loss"]
    assert isinstance(problem, vsr_mj.Problem) and result.fitness_mm.shape == (16,)
    assert np.array_equal(loss, -result.fitness_mm)  # nothing diverged: the loss is minus the distance


def test_a_problem_gives_the_fitness_a_run_recorded_for_its_best(tmp_path):
    out = tmp_path / "run"
    over = [*SMALL, "controller=sensing", "render.plot=false"]
    assert cli("vsr_mj.main", *over, f"hydra.run.dir={out}").returncode == 0
    best = records.Best.read(out / records.BEST)
    problem = Problem(over, batch_size=3)
    assert problem.evaluate(best.theta).fitness_mm[0] == best.fitness_mm  # bit for bit
    card = problem.card(best.theta)  # its robustness card: the same nominal distance, every perturbation
    assert card["nominal_mm"] == best.fitness_mm and "sensor-noise" in card["distance_mm"] and card["verdict"]


def test_more_individuals_than_the_batch_holds_are_simulated_in_turn_bit_for_bit():
    small, one = Problem(["controller=sensing", *FAST], batch_size=3), Problem(["controller=sensing", *FAST], batch_size=1)
    theta = small.random(np.random.default_rng(1), 7)
    whole = small.evaluate(theta)
    assert np.array_equal(whole.fitness_mm, np.concatenate([one.evaluate(t).fitness_mm for t in theta]))
    assert np.ptp(whole.fitness_mm) > 0


def test_a_diverged_individual_is_flagged_and_its_loss_is_finite():
    problem = Problem(["controller=sensing", *FAST], batch_size=4)
    theta = problem.random(np.random.default_rng(2), 4)
    problem._evaluator.batch.expand("opt.timestep")[2] = 0.01  # a 10 ms step for simulation 2 only: its stiff bonds blow up
    result = problem.evaluate(theta)
    assert result.diverged.tolist() == [False, False, True, False] and result.fitness_mm[2] == -np.inf
    assert "step" in result.messages[2]
    loss = problem.loss(theta)
    assert np.isfinite(loss).all() and loss[2] == PENALTY_MM and loss[2] > loss[[0, 1, 3]].max()


@pytest.mark.parametrize("controller", ["nonsensing", "sensing"])
def test_the_search_space_is_finite_holds_the_random_draws_and_lies_inside_the_bounds(controller):
    problem = Problem([f"controller={controller}", *FAST], batch_size=1)
    space, (lo, hi) = problem.space, problem.controller.bounds()
    assert np.isfinite(space.lower).all() and np.isfinite(space.upper).all() and (space.scale > 0).all()
    assert (space.lower >= lo).all() and (space.upper <= hi).all()
    assert space.contains(problem.random(np.random.default_rng(0), 200)).all()
    if controller == "nonsensing":  # the phases: [0, 2 pi], periodic
        assert space.periodic.tolist() == [False, True] * 4 and space.upper[1] == pytest.approx(2 * np.pi)


def test_a_controller_of_ones_own_gets_a_search_space_from_its_bounds_and_draws():
    from custom_controller import Constant  # tests/custom_controller.py: no search_space of its own

    class Unbounded(Constant):
        def bounds(self):
            lo, hi = super().bounds()
            lo[1:] = -np.inf  # parameter 0 keeps its finite bounds
            hi[1:] = np.inf
            return lo, hi

    c = Unbounded(4, s0_m=0.01, delta_s_m=0.002, frequency_hz=4.0, control_period_s=1e-3)
    space = c.search_space()
    assert (space.lower[0], space.upper[0]) == (0.008, 0.012)
    assert np.isfinite(space.lower).all() and space.contains(c.random(np.random.default_rng(5), 100)).all()
    assert space.upper[1] - space.lower[1] > 3 * 0.0039  # the draws' range, widened three times


def test_the_validation_scenarios_are_problems_too():
    flat = Problem(["env=uneven", *FAST], batch_size=2)
    step = Problem(["env=uneven", *FAST], batch_size=2, scenario="step")
    assert flat.scenario == "uneven" and set(flat.validation) == {"flat", "step", "sin"}
    theta = flat.random(np.random.default_rng(3), 2)
    assert not np.array_equal(flat.evaluate(theta).fitness_mm, step.evaluate(theta).fitness_mm)
    with pytest.raises(ConfigError, match="scenario: 'stairs' is not one of"):
        Problem(["env=uneven", *FAST], scenario="stairs")


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        (dict(overrides=["morph=wrom"]), Exception, "morph"),
        (dict(overrides=["sim.n_sim=-3"]), ConfigError, "sim.n_sim"),
        (dict(overrides=FAST, batch_size=0), ConfigError, "batch_size"),
    ],
)
def test_bad_arguments_are_errors_that_name_them(kwargs, error, message):
    with pytest.raises(error, match=message):
        Problem(**kwargs)


def test_nan_or_misshapen_parameters_are_refused_before_anything_is_simulated():
    problem = Problem(FAST, batch_size=2)
    theta = problem.random(np.random.default_rng(0), 2)
    theta[1, 3] = np.nan
    with pytest.raises(InvalidParameters, match="parameter 3 of individual 1"):
        problem.evaluate(theta)
    with pytest.raises(InvalidParameters, match="shape"):
        problem.evaluate(np.zeros((2, problem.n_params + 1)))


# ---------------------------------------------------------------------------- the examples
def load(name):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_cma_example_drives_the_problem_to_a_walking_worm():
    pytest.importorskip("cma")
    best = load("cma_es").main(["--evaluations", "48", "--popsize", "8", "sim.n_sim=1400"])
    problem = Problem(["morph=worm", "controller=nonsensing", "sim=fast", "sim.n_sim=1400"], batch_size=1)
    assert best["evaluations"] == 48 and best["distance_mm"] > 20
    assert problem.evaluate(best["theta"]).fitness_mm[0] == best["distance_mm"]  # the best it reports is real


def test_the_differential_evolution_example_drives_the_problem_to_a_walking_worm():
    best = load("differential_evolution").main(["--generations", "2", "--popsize", "2", "sim.n_sim=1400"])
    problem = Problem(["morph=worm", "controller=nonsensing", "sim=fast", "sim.n_sim=1400"], batch_size=1)
    assert best["evaluations"] == 3 * 16 and best["distance_mm"] > 20  # SciPy: popsize x |theta| per generation, 3 of them
    assert problem.evaluate(best["theta"]).fitness_mm[0] == pytest.approx(best["distance_mm"], abs=0)


def test_the_ppo_example_runs_a_tiny_budget_and_writes_its_curve(tmp_path):
    pytest.importorskip("stable_baselines3")
    curve = load("ppo").main(
        ["--steps", "512", "--n-steps", "64", "--envs", "2", "--eval-every", "256", "--n-sim", "200", "--out", str(tmp_path)]
    )
    assert [r["steps"] for r in curve] == [0, 256, 512]
    assert (tmp_path / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (tmp_path / "policy.zip").exists()
