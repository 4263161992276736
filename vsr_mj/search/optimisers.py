"""The optimiser a config's `ea` names: Algorithm 1 (AFPO, `vsr_mj.search.evolution`) or CMA-ES (`vsr_mj.search.cmaes`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.search.evolution import AFPO


def optimiser(ea, controller, evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]):
    """The optimiser `ea.name` names (`afpo`: `AFPO`; `cmaes`: `vsr_mj.search.cmaes.CMAES`) for a controller.

    Raises:
        ConfigError: naming the `ea.*` key of an impossible value, or the missing `cma` package.
    """
    if ea.get("name", "afpo") == "cmaes":
        from vsr_mj.search.cmaes import CMAES  # it imports cma, an optional dependency

        sigma0 = ea.get("sigma0")
        if sigma0 is None:
            raise ConfigError("ea.sigma0: ea=cmaes needs an initial step size (conf/ea/cmaes.yaml sets 0.5)")
        return CMAES(controller.n_params, ea.n_pop, sigma0, controller.search_space(), controller.random, evaluate)
    return AFPO(controller.n_params, ea.n_pop, ea.p_mut, ea.sigma_mut, controller.bounds(), controller.random, evaluate)
