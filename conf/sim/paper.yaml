# The paper's Table 1: dt = 0.14 ms, n_sim = 10,000 steps (1.4 s of simulated time), control at
# every step. Its values are the schema's defaults, kept in one place: `SimConfig` in
# vsr_mj/config/schemas.py. `python -m vsr_mj.main --cfg job` prints them.
