# Open-loop exploration at 7x fewer steps than `paper` (dt = 1 ms, 1,400 steps: the same 1.4 s),
# at the stability edge of the biped and tripod; not for sensing results. Measured in
# docs/benchmarks-history.md, "Cheaper steps at parity" and "Closed-loop results per preset".
# Everything else as `paper` (the schema's defaults, `SimConfig` in vsr_mj/config/schemas.py).
timestep_s: 1.0e-3
n_sim: 1400
