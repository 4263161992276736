"""Search: Algorithm 1 (AFPO), CMA-ES, the optimiser a config names, co-design of bodies and controllers."""
