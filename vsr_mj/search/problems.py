"""What a run searches, behind one face: a controller for a fixed body, or a body with its controller.

`search(checked, capacity, nthread)` gives a `ControllerSearch` (the paper's: a controller's
parameters on the config's body) or a `vsr_mj.search.codesign.CodesignProblem` (a body's genes
and its controller's together), and `vsr_mj.main` runs either the same way. Both offer:

- the space an optimiser searches: `n_params`, `bounds()`, `random(rng, size)`, `search_space()`;
- `describe()` (a line for logs) and `nthread` (the Batch threads an evaluation uses);
- `fitness(x)`: (fitness_mm, diverged) of a population, what the optimiser maximises;
- `fixed(x, cfg)`: the best individual as a fixed experiment to replay and record, (its config,
  its `Parts`, its controller's theta (1, n), and the record of its evolved body or None).
"""

from __future__ import annotations

from typing import cast

import numpy as np

from vsr_mj.config import Checked
from vsr_mj.evaluation.build import Parts, build
from vsr_mj.evaluation.evaluator import Evaluator
from vsr_mj.search.codesign import CodesignProblem, is_codesign


class ControllerSearch:
    """A controller's parameters on the config's fixed body (module docstring)."""

    def __init__(self, parts: Parts):
        self.parts, self.controller = parts, parts.controller
        self._gravity = parts.gravity[parts.evolution]

    @property
    def n_params(self) -> int:
        return self.controller.n_params

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.controller.bounds()

    def random(self, rng: np.random.Generator, size: int) -> np.ndarray:
        return self.controller.random(rng, size)

    def search_space(self):
        return self.controller.search_space()

    def describe(self) -> str:
        return self.controller.describe()

    @property
    def nthread(self) -> int:
        return cast(Evaluator, self.parts.evaluator).nthread  # search() builds the parts with one

    def fitness(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ev = cast(Evaluator, self.parts.evaluator).evaluate(theta, self._gravity)
        return ev.fitness_mm, ev.diverged

    def fixed(self, theta: np.ndarray, cfg):
        return cfg, self.parts, np.asarray(theta)[None], None


def search(checked: Checked, capacity: int, nthread: int | None) -> ControllerSearch | CodesignProblem:
    """The search a checked config asks for (module docstring)."""
    if is_codesign(checked.cfg):
        return CodesignProblem(cfg=checked, capacity=capacity, nthread=nthread)
    return ControllerSearch(build(checked, capacity=capacity, nthread=nthread))
