# CMA-ES (the `cma` package: pip install 'vsr_mj[cmaes]') on AFPO's budget: with the same ea.n_pop
# and ea.n_gen both make n_pop + n_gen (n_pop + 1) evaluations (6,230 at the paper's 30 and
# 200), so `-m ea=afpo,cmaes` compares them fairly. Generation 0 evaluates the same n_pop random
# individuals AFPO starts from; the search starts at their best with step size sigma0 (in units
# of each parameter's scale, vsr_mj.controllers.SearchSpace) and samples n_pop + 1 per
# generation. p_mut and sigma_mut are AFPO's and unused here. vsr_mj/search/cmaes.py says more.
name: cmaes
sigma0: 0.5
# Its runs' folders end in -cmaes, beside AFPO's (conf/config.yaml's hydra.run.dir).
