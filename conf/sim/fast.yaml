# Open-loop exploration at 3.5x fewer steps than `paper` (dt = 0.5 ms, 2,800 steps: the same
# 1.4 s); not for sensing results. Measured in docs/benchmarks-history.md, "Convergence" (and
# "Closed-loop results per preset").
# Everything else as `paper` (the schema's defaults, `SimConfig` in vsr_mj/config/schemas.py).
timestep_s: 5.0e-4
n_sim: 2800
