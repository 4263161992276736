# @package _global_
# A tiny budget (seconds) for tests and trying things out: 4 individuals, 2 generations,
# 200 steps (28 ms of simulated time).
ea:
  n_pop: 4
  n_gen: 2
sim:
  n_sim: 200
quiet: true
