# 3.5x fewer steps than `paper` for the same 1.4 s: dt = 0.5 ms, 2,800 control steps, control at
# every step (2 kHz, still 50 samples per period of the 40 Hz drive). Stable for the built-ins
# with margin (to 1.0-1.2 ms): benchmarks/stability.py. For open-loop controllers at 40 Hz its
# parity with the paper's engine stays within about 10 % of `paper`'s (benchmarks/parity.py
# sim=fast); for sensing controllers it does not hold: their evolved gaits are tied to the
# timestep (benchmarks/convergence.py; benchmarks/README.md, "Convergence"). Sensing results: sim=paper.
# Everything else as `paper` (the schema's defaults, `SimConfig` in vsr_mj/config.py).
timestep_s: 5.0e-4
n_sim: 2800
