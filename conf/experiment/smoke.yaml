# @package _global_
# A tiny budget (seconds) for tests and trying things out: 4 individuals, 2 generations,
# 200 steps (28 ms of simulated time). Enough to see that a command runs, too short for results:
# a robot moves about a millimetre, so with a terrain (env=hilly, steppy, slope: it starts 2
# voxel sides ahead) every ground reads as flat, and render.video=true makes a single frame (two
# at 30 fps need 50 ms). A run says both in a warning; raise sim.n_sim (and ea.*) for results.
ea:
  n_pop: 4
  n_gen: 2
sim:
  n_sim: 200
quiet: true
