"""`ea=cmaes`: CMA-ES (the `cma` package, `pip install 'vsr_mj[cmaes]'`) in AFPO's place.

The same budget as `ea=afpo` for the same `ea.n_pop` and `ea.n_gen`: generation 0 evaluates
n_pop random individuals (the controller's draw, the very population AFPO starts from for the
same seed); the search starts at the best of them, with step size `ea.sigma0` in units of each
parameter's scale, inside the controller's finite search box (`Controller.search_space`, cma's
`BoundTransform`); each of generations 1..n_gen samples and evaluates lambda = n_pop + 1
individuals. So a run of either optimiser makes n_pop + n_gen (n_pop + 1) evaluations.

The population the records hold (checkpoint.json, the best) is an archive: the n_pop best
individuals evaluated so far, each with its age (generations since it was evaluated). A
diverged individual's loss is `vsr_mj.search.evolution.PENALTY_MM` (cma takes no infinities); its fitness
stays -inf.

Resume, bit for bit: cma's own state is not written (it would take pickling). cma draws its
samples from a numpy Generator of this module's (option `randn`), seeded from the run's
generator, and is deterministic given them and the losses it is told; checkpoint.json's
`optimiser` holds that seed, the start point and every generation's losses, and a resumed run
replays them without simulating, then checks the replayed sample and state against a digest of the last ones.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
from typing import Any, cast

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.controllers import SearchSpace
from vsr_mj.search.evolution import PENALTY_MM, GenerationStats, Population, stats


def _cma():
    try:
        import cma
    except ImportError:
        raise ConfigError("ea=cmaes needs the cma package: pip install 'vsr_mj[cmaes]' (or pip install cma)") from None
    return cma


def _digest(y: np.ndarray, es) -> str:
    """Of a generation's sample and the state cma made of it (its mean and step size after `tell`)."""
    x = np.concatenate([np.ravel(y), np.ravel(es.mean), [float(es.sigma)]]).astype(np.float64)
    return hashlib.sha256(x.tobytes()).hexdigest()[:16]


class CMAES:
    """CMA-ES with AFPO's interface (`initialise`, `step`, `best`, `evaluations`, `simulations`).

    Args:
        n_params: |theta|.
        n_pop: the archive's size; lambda = n_pop + 1 samples per generation.
        sigma0: the initial step size, in units of `space.scale`.
        space: the controller's finite search box and scales.
        random: `random(rng, size) -> (size, n_params)`, the controller's random individuals.
        evaluate: `evaluate(theta (P, n_params)) -> (fitness (P,), diverged (P,))`.
    """

    def __init__(self, n_params, n_pop, sigma0, space: SearchSpace, random, evaluate):
        if n_pop < 1:
            raise ConfigError(f"ea.n_pop: must be >= 1, got {n_pop}")
        if not (np.isfinite(sigma0) and sigma0 > 0):
            raise ConfigError(f"ea.sigma0: must be a finite number > 0, got {sigma0}")
        self.cma = _cma()
        self.n_params, self.n_pop, self.sigma0 = n_params, int(n_pop), float(sigma0)
        self.space, self.random, self.evaluate = space, random, evaluate
        self.evaluations = self.simulations = 0
        self.state: dict = {}  # checkpoint.json's `optimiser`
        self._es: Any = None  # the cma.CMAEvolutionStrategy (cma has no type information)
        self._last = None  # the last generation's sample (genotype units)

    # theta = scale * y: cma works on y, where every parameter's typical step is 1
    def _to_theta(self, y: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(y) * self.space.scale, self.space.lower, self.space.upper)

    def _strategy(self, seed: int, y0: np.ndarray):
        draws = np.random.Generator(np.random.PCG64(seed))
        opts = {
            "popsize": self.n_pop + 1,
            "bounds": [list(self.space.lower / self.space.scale), list(self.space.upper / self.space.scale)],
            "randn": lambda *shape: draws.standard_normal(shape),
            "seed": np.nan,  # leave numpy's global generator alone
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "maxiter": np.inf,
            "maxfevals": np.inf,
        }
        return self.cma.CMAEvolutionStrategy(list(y0), self.sigma0, opts)

    def initialise(self, rng: np.random.Generator) -> tuple[Population, GenerationStats]:
        """Generation 0: n_pop random individuals, evaluated; the search starts at the best."""
        theta = self.random(rng, self.n_pop)
        fitness, diverged = self.evaluate(theta)
        fitness = np.asarray(fitness, dtype=np.float64)
        self.evaluations += self.n_pop
        self.simulations += self.n_pop
        if np.isfinite(fitness).any():
            y0 = theta[int(np.argmax(fitness))] / self.space.scale
        else:
            y0 = (self.space.lower + self.space.upper) / 2 / self.space.scale
        y0 = np.clip(y0, self.space.lower / self.space.scale, self.space.upper / self.space.scale)
        seed = int(rng.integers(2**63))
        self.state = {"cma": importlib.metadata.version("cma"), "seed": seed, "y0": y0.tolist(), "losses": [], "last": None}
        self._es = self._strategy(seed, y0)
        pop = Population(theta, fitness, np.zeros(self.n_pop, dtype=np.int64))
        return pop, self._stats(0, pop, fitness, int(np.sum(diverged)))

    def step(self, pop: Population, generation: int, rng: np.random.Generator) -> tuple[Population, GenerationStats]:
        """One generation: lambda samples, evaluated, told to cma; the archive keeps the n_pop best."""
        y = np.array(self._es.ask())
        theta = self._to_theta(y)
        fitness, diverged = self.evaluate(theta)
        fitness = np.asarray(fitness, dtype=np.float64)
        losses = np.where(np.isfinite(fitness), -fitness, PENALTY_MM)
        self._es.tell(list(y), losses.tolist())
        self.state["losses"].append(losses.tolist())
        self.state["last"] = _digest(y, self._es)
        self.evaluations += len(theta)
        self.simulations += len(theta)
        all_theta = np.concatenate([pop.theta, theta])
        all_fit = np.concatenate([pop.fitness, fitness])
        all_age = np.concatenate([pop.age + 1, np.zeros(len(theta), dtype=np.int64)])
        keep = np.argsort(-all_fit, kind="stable")[: self.n_pop]  # ties: the older one
        nxt = Population(all_theta[keep], all_fit[keep], all_age[keep])
        return nxt, self._stats(generation, nxt, fitness, int(np.sum(diverged)))

    def best(self, pop: Population, rng: np.random.Generator | None) -> int:
        """The archive's fittest (its first: the archive is sorted)."""
        return int(np.argsort(-pop.fitness, kind="stable")[0])

    def seed_of(self, run_seed: int) -> int:
        """The cma seed a run of `seed=run_seed` draws at generation 0 (`initialise`), without evaluating."""
        rng = np.random.default_rng(run_seed)
        self.random(rng, self.n_pop)
        return int(rng.integers(2**63))

    def restore(self, state, generation: int, where: str, run_seed: int | None = None) -> None:
        """Rebuild cma's state after `generation` from checkpoint.json's `optimiser` (module docstring).

        Raises:
            ConfigError: naming `where` (the file) when the state is malformed or its replay
                does not give the recorded sample (another cma version, an edited file).
        """

        def bad(why):
            return ConfigError(f"corrupt checkpoint: {where}: field optimiser: {why}; delete it to start over")

        if not isinstance(state, dict) or set(state) != {"cma", "seed", "y0", "losses", "last"}:
            raise bad("must be the CMA-ES state this vsr_mj writes (cma, seed, y0, losses, last)")
        losses, y0 = state["losses"], state["y0"]
        lam = self.n_pop + 1
        if not (isinstance(losses, list) and len(losses) == generation):
            raise bad(f"must hold the losses of generations 1..{generation}")
        try:
            y0 = np.array(y0, dtype=np.float64)
            L = np.array(losses, dtype=np.float64).reshape(generation, lam)
            seed = int(state["seed"])
        except (TypeError, ValueError) as e:
            raise bad(f"not numbers of the right shape ({e})") from None
        if y0.shape != (self.n_params,) or not np.isfinite(y0).all() or not np.isfinite(L).all() or not 0 <= seed < 2**63:
            raise bad(f"y0 must be {self.n_params} finite numbers, losses finite, seed an integer in [0, 2^63)")
        lo, hi = self.space.lower / self.space.scale, self.space.upper / self.space.scale
        if ((y0 < lo) | (y0 > hi)).any():
            raise bad("y0 lies outside the search space's bounds (a run starts inside them)")
        if (np.abs(L) > PENALTY_MM).any():
            raise bad(f"a loss beyond {PENALTY_MM:g} mm (farther than any robot goes; the penalty of a diverged one)")
        if run_seed is not None and seed != self.seed_of(run_seed):
            raise bad(f"its cma seed is not the one of seed={run_seed} (the state of another run)")
        es = self._strategy(seed, y0)
        y = None
        for row in L:
            y = np.array(es.ask())
            es.tell(list(y), row.tolist())
        if generation and _digest(cast(np.ndarray, y), es) != state["last"]:  # generation > 0: L has rows, y is set
            mine = importlib.metadata.version("cma")
            raise bad(f"replaying it does not give the recorded sample (written with cma {state['cma']}, this is cma {mine})")
        self._es, self.state = es, {**state, "losses": L.tolist(), "y0": y0.tolist()}

    def _stats(self, generation: int, pop: Population, sample_fitness: np.ndarray, diverged: int) -> GenerationStats:
        # the median: of this generation's sample; front_size 0: AFPO's Pareto front, none here
        return stats(self, generation, pop, self.best(pop, None), sample_fitness, 0, diverged)
