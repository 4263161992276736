# 7x fewer steps than `paper` for the same 1.4 s: dt = 1 ms, 1,400 control steps, control at every
# step (1 kHz, 25 samples per period of the 40 Hz drive). The cheapest `euler` step that meets the
# open-loop parity targets (benchmarks/README.md, "Physics parity"), but at the explicit tendon
# damping's stability edge: the worm's limit is 1.3 ms and the biped's 1.15 ms, while the tripod's
# 1.02 ms leaves it ringing (a run warns when it starts if its timestep is within 10 % of its
# robot's limit, or above it; benchmarks/stability.py). For open-loop exploration of small
# bodies, like `fast`; sensing results: sim=paper.
# Everything else as `paper` (the schema's defaults, `SimConfig` in vsr_mj/config.py).
timestep_s: 1.0e-3
n_sim: 1400
