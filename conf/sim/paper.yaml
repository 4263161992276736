# The paper's Table 1: dt = 0.14 ms, n_sim = 10,000 steps (1.4 s of simulated time).
timestep_s: 1.4e-4      # MuJoCo timestep (s)
n_sim: 10000            # control steps per evaluation
substeps: 1             # MuJoCo steps per control step
integrator: euler
solver: newton
solver_iterations: 100
solver_tolerance: 1.0e-8
cone: pyramidal         # friction cone
jacobian: auto          # dense below 60 dofs
nthread: null           # Batch threads; null = the cores this process may use
