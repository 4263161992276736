"""Algorithm 1: age-fitness Pareto optimisation with mutation only, on arrays. Knows no MuJoCo.

Arrays over individuals: theta (N, n_params), fitness (N,) (maximised; -inf for diverged
individuals), age (N,) ints (minimised). Every random number comes from the one
`numpy.random.Generator` passed in, in a fixed order per generation: mutation, newcomer,
selection tie-breaks.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from vsr_mj.config import ConfigError

PENALTY_MM = 1e6  # the loss of a diverged individual where a loss must be finite: worse than any distance a robot walks in 1.4 s


def pareto_fronts(fitness: np.ndarray, age: np.ndarray) -> np.ndarray:
    """Front index of every individual under dominance on (fitness max, age min).

    a dominates b when fitness_a >= fitness_b and age_a <= age_b with one inequality strict.
    Front 0 is the non-dominated set; front r + 1 is non-dominated once fronts <= r are removed.

    Returns:
        (N,) int front indices.
    """
    f = np.asarray(fitness, dtype=np.float64)
    a = np.asarray(age)
    geq = (f[:, None] >= f[None, :]) & (a[:, None] <= a[None, :])
    strict = (f[:, None] > f[None, :]) | (a[:, None] < a[None, :])
    dominates = geq & strict  # dominates[i, j]: i dominates j
    front = np.full(len(f), -1)
    remaining = np.ones(len(f), dtype=bool)
    r = 0
    while remaining.any():
        dominated = (dominates & remaining[:, None]).any(axis=0)
        current = remaining & ~dominated
        front[current] = r
        remaining &= ~current
        r += 1
    return front


def rank(fitness: np.ndarray, age: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices ordered by front, then higher fitness, then at random (draws N uniforms).

    The first n of them are the selection of n; the first is the best individual.
    """
    front = pareto_fronts(fitness, age)
    ties = rng.random(len(front))
    return np.lexsort((ties, -np.asarray(fitness, dtype=np.float64), front))


def mutate(
    theta: np.ndarray, rng: np.random.Generator, p_mut: float, sigma_mut: float, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Perturb each parameter with probability p_mut by N(0, sigma_mut), then clip to bounds.

    Returns:
        (children (N, n_params), changed (N,) bool: whether a child differs from its parent).
    """
    mask = rng.random(theta.shape) < p_mut
    noise = rng.normal(0.0, sigma_mut, theta.shape)
    children = np.clip(theta + np.where(mask, noise, 0.0), lower, upper)
    return children, (children != theta).any(axis=1)


@dataclasses.dataclass
class Population:
    """The EA's state between generations."""

    theta: np.ndarray  # (n_pop, n_params)
    fitness: np.ndarray  # (n_pop,)
    age: np.ndarray  # (n_pop,) int64


@dataclasses.dataclass
class GenerationStats:
    """What one generation reports (one row of history.csv)."""

    generation: int
    evaluations: int  # individuals evaluated so far (n_pop + g (n_pop + 1) by the paper's count)
    simulations: int  # of those, how many were simulated (children equal to their parent are not)
    best_fitness_mm: float
    best_age: int
    median_fitness_mm: float
    front_size: int
    diverged: int  # diverged individuals among those simulated this generation


class AFPO:
    """Algorithm 1 of the paper (docs/design.md §2).

    Args:
        n_params: |theta|.
        n_pop: population size.
        p_mut: per-parameter mutation probability (None: 1 / |theta|).
        sigma_mut: standard deviation of the Gaussian perturbation.
        bounds: (lower, upper) per-parameter arrays, enforced after mutation.
        random: `random(rng, size) -> (size, n_params)`, the controller's random individuals.
        evaluate: `evaluate(theta (P, n_params)) -> (fitness (P,), diverged (P,))`.
    """

    def __init__(
        self,
        n_params: int,
        n_pop: int,
        p_mut: float | None,
        sigma_mut: float,
        bounds: tuple[np.ndarray, np.ndarray],
        random: Callable[[np.random.Generator, int], np.ndarray],
        evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    ):
        if n_pop < 1:
            raise ConfigError(f"ea.n_pop: must be >= 1, got {n_pop}")
        self.p_mut = 1.0 / n_params if p_mut is None else float(p_mut)
        if not 0.0 <= self.p_mut <= 1.0:
            raise ConfigError(f"ea.p_mut: must be in [0, 1] or null (1 / |theta|), got {p_mut}")
        if not sigma_mut >= 0:
            raise ConfigError(f"ea.sigma_mut: must be >= 0, got {sigma_mut}")
        self.n_params, self.n_pop, self.sigma_mut = n_params, n_pop, float(sigma_mut)
        self.lower, self.upper = bounds
        self.random, self.evaluate = random, evaluate
        self.evaluations = 0
        self.simulations = 0

    def initialise(self, rng: np.random.Generator) -> tuple[Population, GenerationStats]:
        """Lines 1-4: n_pop random individuals of age 0, evaluated (generation 0)."""
        theta = self.random(rng, self.n_pop)
        fitness, diverged = self.evaluate(theta)
        self.evaluations += self.n_pop
        self.simulations += self.n_pop
        pop = Population(theta, np.asarray(fitness, dtype=np.float64), np.zeros(self.n_pop, dtype=np.int64))
        return pop, self._stats(0, pop, int(np.sum(diverged)))

    def step(self, pop: Population, generation: int, rng: np.random.Generator) -> tuple[Population, GenerationStats]:
        """Lines 6-13: parents and one mutant each at age + 1, one newcomer at 0, select n_pop."""
        children, changed = mutate(pop.theta, rng, self.p_mut, self.sigma_mut, self.lower, self.upper)
        newcomer = self.random(rng, 1)
        todo = np.concatenate([children[changed], newcomer])
        fit_new, diverged = self.evaluate(todo)
        fit_new = np.asarray(fit_new, dtype=np.float64)
        child_fit = pop.fitness.copy()  # an unchanged child is its parent: fitness known
        child_fit[changed] = fit_new[:-1]
        theta = np.concatenate([pop.theta, children, newcomer])
        fitness = np.concatenate([pop.fitness, child_fit, fit_new[-1:]])
        age = np.concatenate([pop.age + 1, pop.age + 1, [0]])
        keep = rank(fitness, age, rng)[: self.n_pop]
        self.evaluations += self.n_pop + 1
        self.simulations += len(todo)
        nxt = Population(theta[keep], fitness[keep], age[keep])
        return nxt, self._stats(generation, nxt, int(np.sum(diverged)))

    def best(self, pop: Population, rng: np.random.Generator) -> int:
        """Index of the best individual by the selection rule."""
        return int(rank(pop.fitness, pop.age, rng)[0])

    def _stats(self, generation: int, pop: Population, diverged: int) -> GenerationStats:
        front = pareto_fronts(pop.fitness, pop.age)
        # The fittest is always non-dominated; among equal fitness the youngest.
        b = int(np.lexsort((pop.age, -pop.fitness))[0])
        return stats(self, generation, pop, b, pop.fitness, int((front == 0).sum()), diverged)


def stats(ea, generation: int, pop: Population, best: int, median_of: np.ndarray, front_size: int, diverged: int) -> GenerationStats:
    """A generation's `GenerationStats`: `ea`'s counts, the best `pop[best]`, the median of `median_of`."""
    return GenerationStats(
        generation=generation,
        evaluations=ea.evaluations,
        simulations=ea.simulations,
        best_fitness_mm=float(pop.fitness[best]),
        best_age=int(pop.age[best]),
        median_fitness_mm=float(np.median(median_of)),
        front_size=front_size,
        diverged=diverged,
    )
