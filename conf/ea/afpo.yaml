# Algorithm 1 with the paper's Table 1 values.
n_pop: 30        # population size
n_gen: 200       # generations
p_mut: null      # per-parameter mutation probability; null = 1 / |theta|
sigma_mut: 1.0   # N(0, sigma_mut) perturbation
