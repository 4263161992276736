# 3.5x fewer steps than `paper` for the same 1.4 s: dt = 0.5 ms, 2,800 control steps, control at
# every step (2 kHz, still 50 samples per period of the 40 Hz drive). Stable for the built-ins
# with margin (to 1.0-1.4 ms) and, at their limit, for 4x4x2 and 4x4x4 blocks (linear limits
# 0.59 and 0.53 ms): benchmarks/stability.py. What it changes against `paper`:
# benchmarks/convergence.py and the README's performance section.
timestep_s: 5.0e-4
n_sim: 2800
substeps: 1
integrator: euler
solver: newton
solver_iterations: 100
solver_tolerance: 1.0e-8
cone: pyramidal
jacobian: auto
nthread: null
