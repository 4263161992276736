"""What a run searches, behind one face: a controller for a fixed body, or a body with its controller.

`search(checked, capacity, nthread)` gives a `ControllerSearch` (the paper's: a controller's
parameters on the config's body) or a `vsr_mj.search.codesign.CodesignProblem` (a body's genes
and its controller's together), and `vsr_mj.main` runs either the same way. Both offer:

- the space an optimiser searches: `n_params`, `bounds()`, `random(rng, size)`, `search_space()`;
- `describe()` (a line for logs) and `nthread` (the Batch threads an evaluation uses);
- `fitness(x)`: (fitness_mm, diverged) of a population, what the optimiser maximises;
- `fixed(x, cfg)`: the best individual as a fixed experiment to replay and record, (its config,
  its `Parts`, its controller's theta (1, n), and the record of its evolved body or None);
- `nominal`: whether `fitness` is the distance the record holds (false for `ea.robust`, whose
  fitness is a perturbed world's: the record holds the best's replay in the nominal one).

With `ea.robust=true` the controller search is a `RobustSearch`: each individual is evaluated under
one perturbation of `vsr_mj.evaluation.perturbations` (the set that applies to its controller),
drawn by a generator seeded with the run's seed and the bytes of its θ. The draw is a function of
the individual alone: the same seed gives the same run, at any thread count, resumed or not.
"""

from __future__ import annotations

import zlib
from typing import cast

import numpy as np

from vsr_mj.config import Checked
from vsr_mj.evaluation import perturbations
from vsr_mj.evaluation.build import Parts, build
from vsr_mj.evaluation.evaluator import Evaluator
from vsr_mj.search.codesign import CodesignProblem, is_codesign


class ControllerSearch:
    """A controller's parameters on the config's fixed body (module docstring)."""

    nominal = True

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


class RobustSearch(ControllerSearch):
    """`ea.robust`: each evaluation under one perturbation, drawn per individual (module docstring)."""

    nominal = False

    def __init__(self, parts: Parts, cfg, capacity: int, nthread: int | None):
        super().__init__(parts)
        self.seed = int(cfg.seed)
        self.worlds = perturbations.overrides(cfg, parts.controller.uses_sensing)
        self._parts = [build(perturbations.perturbed(cfg, lines), capacity=capacity, nthread=nthread) for lines in self.worlds.values()]

    def describe(self) -> str:
        return f"{super().describe()}, each evaluation under one of {len(self.worlds)} perturbations ({', '.join(self.worlds)})"

    def draw(self, theta: np.ndarray) -> np.ndarray:
        """(P,) each individual's perturbation: an index into `worlds`."""
        rows = np.ascontiguousarray(theta, dtype=np.float64)
        return np.array([np.random.default_rng([self.seed, zlib.crc32(t.tobytes())]).integers(len(self._parts)) for t in rows])

    def fitness(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fit, diverged = np.empty(len(theta)), np.zeros(len(theta), dtype=bool)
        drawn = self.draw(theta)
        for j in np.unique(drawn):
            idx = np.flatnonzero(drawn == j)
            parts = self._parts[j]
            ev = cast(Evaluator, parts.evaluator).evaluate(theta[idx], parts.gravity[parts.evolution])
            fit[idx], diverged[idx] = ev.fitness_mm, ev.diverged
        return fit, diverged


def search(checked: Checked, capacity: int, nthread: int | None) -> ControllerSearch | CodesignProblem:
    """The search a checked config asks for (module docstring)."""
    if is_codesign(checked.cfg):
        return CodesignProblem(cfg=checked, capacity=capacity, nthread=nthread)
    parts = build(checked, capacity=capacity, nthread=nthread)
    if checked.cfg.ea.get("robust"):
        return RobustSearch(parts, checked.cfg, capacity, nthread)
    return ControllerSearch(parts)
