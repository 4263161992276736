"""The library API: an experiment's controller-evaluation problem, for optimisers of your own.

    from vsr_mj import Problem

    problem = Problem(["morph=biped", "controller=nonsensing", "sim=fast"])
    theta = problem.random(np.random.default_rng(0), 8)   # (8, problem.n_params)
    result = problem.evaluate(theta)                       # result.fitness_mm, result.diverged
    loss = problem.loss(theta)                             # finite, to minimise: -fitness, diverged -> penalty
    card = problem.card(theta[0])                          # is its gait real? (docs/robustness.md)

`Problem` composes the config exactly as `python -m vsr_mj.main` does (the same overrides, the
same checks and errors), builds the robot, controller and evaluator once, and simulates any
number of parameter vectors, `batch_size` at a time on one `mujoco.batch.Batch`. Fitness is the
distance (mm) the centre of mass travels along +x in the evolution scenario, as in a run.
`space` gives finite bounds and a scale per parameter (`vsr_mj.controllers.SearchSpace`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from vsr_mj import config
from vsr_mj.controllers import SearchSpace
from vsr_mj.evaluation.build import Parts, build
from vsr_mj.search.evolution import PENALTY_MM


@dataclasses.dataclass
class Result:
    """What `Problem.evaluate` says of P individuals.

    Attributes:
        fitness_mm: (P,) distance travelled along +x (mm); -inf where diverged.
        diverged: (P,) bool: the simulation failed (a MuJoCo error or warning, a non-finite state).
        messages: index -> why it diverged.
    """

    fitness_mm: np.ndarray
    diverged: np.ndarray
    messages: dict[int, str]


class Problem:
    """Evaluate controller parameters on one experiment (module docstring).

    Args:
        overrides: Hydra overrides, as on the command line (`["morph=biped", "env=uneven"]`);
            user config folders come in as `hydra.searchpath=[file:///my/conf]`.
        cfg: a composed config instead of `overrides` (`vsr_mj.config.compose`).
        batch_size: individuals simulated at once (the Batch's size).
        nthread: Batch threads (default: `sim.nthread`, else the usable cores).
        scenario: the case evaluated (default: the environment's evolution scenario; any of
            `validation` for the uneven surface's flat, step and sin, or a validation terrain).

    Raises:
        ConfigError: a bad override or value, naming the key (as a run would).

    Attributes:
        config: the composed config; parts: the built `vsr_mj.evaluation.build.Parts` (robot, controller).
        n_params: |theta|; space: its `SearchSpace`; lower, upper, scale: the space's arrays.
        validation: the environment's validation cases.
    """

    def __init__(
        self,
        overrides: Sequence[str] = (),
        *,
        cfg=None,
        batch_size: int = 32,
        nthread: int | None = None,
        scenario: str | None = None,
    ):
        config.check_arguments(overrides, nthread, batch_size=(batch_size, 1_000_000))
        self.config = cfg if cfg is not None else config.compose(list(overrides))
        self.parts: Parts = build(self.config, capacity=int(batch_size), nthread=nthread)
        self.validation = list(self.parts.validation)
        self.scenario = self.parts.evolution if scenario is None else str(scenario)
        if self.scenario not in self.parts.gravity:
            raise config.ConfigError(f"scenario: {self.scenario!r} is not one of {sorted(self.parts.gravity)}")
        self.controller = self.parts.controller
        self.n_params = self.controller.n_params
        self.space: SearchSpace = self.controller.search_space()
        self.lower, self.upper, self.scale = self.space.lower, self.space.upper, self.space.scale
        self._evaluator = self.parts.evaluator_for(self.scenario)
        self._gravity = self.parts.gravity[self.scenario]

    def random(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """`size` random parameter vectors, drawn as the EA draws its first population."""
        return self.controller.random(rng, size)

    def evaluate(self, theta: np.ndarray) -> Result:
        """Simulate every row of `theta` ((P, n_params), or one (n_params,) vector as P = 1).

        Raises:
            InvalidParameters: a row with NaN or infinite values, or the wrong length (before
                anything is simulated).
        """
        theta = np.asarray(theta, dtype=np.float64)
        theta = self.controller.check(theta[None] if theta.ndim == 1 else theta)
        ev = self._evaluator
        fitness, diverged, messages = np.empty(len(theta)), np.zeros(len(theta), dtype=bool), {}
        for start in range(0, len(theta), ev.capacity):
            part = ev.evaluate(theta[start : start + ev.capacity], self._gravity)
            fitness[start : start + len(part.fitness_mm)] = part.fitness_mm
            diverged[start : start + len(part.diverged)] = part.diverged
            messages.update({start + i: why for i, why in part.messages.items()})
        return Result(fitness, diverged, messages)

    def loss(self, theta: np.ndarray, penalty: float = PENALTY_MM) -> np.ndarray:
        """A finite objective to minimise: -fitness (mm), and `penalty` for a diverged individual."""
        r = self.evaluate(theta)
        return np.where(r.diverged, float(penalty), -r.fitness_mm)

    def card(self, theta: np.ndarray) -> dict:
        """The robustness card of one parameter vector, in the evolution scenario (`vsr_mj.views.robustness.card`):
        its nominal distance, the distance and ratio under each perturbation, the verdict, frequency and contact share."""
        from vsr_mj.views import robustness

        theta = self.controller.check(np.asarray(theta, dtype=np.float64).reshape(1, -1))
        return robustness.card(self.config, theta[0], self._evaluator.nthread)

    def describe(self) -> str:
        c = self.config
        return f"{c.morph.name}-{c.env.name}-{c.controller.name}: {self.controller.describe()}, scenario {self.scenario}"
