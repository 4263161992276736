# Algorithm 1 with the paper's Table 1 values (n_pop 30, n_gen 200, p_mut 1/|theta|, sigma_mut 1):
# the schema's defaults, kept in one place: `EAConfig` in vsr_mj/config/schemas.py.
