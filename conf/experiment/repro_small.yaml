# @package _global_
# Both of the paper's experiments at a budget for one 2-core machine, at the paper's timestep
# (sim=paper, dt 0.14 ms): 3 morphologies x 2 controllers x 2 environments x 5 seeds = 60 runs,
# the paper's n_pop 30 and 120 of its 200 generations, two jobs at a time; its time on 2 cores is
# estimated from the study's measured times in docs/reproduction.md, "experiment=repro_small"
# (regenerated from docs/data by python -m vsr_mj.report.data). A run is the first 120 generations
# of the paper's run with the same seed (nothing in a generation depends on n_gen), so its table is
# read from the study's curves too.
# Then:
#   python -m vsr_mj.report multirun/repro_small/<date>
defaults:
  - override /hydra/launcher: processes

ea:
  n_pop: 30
  n_gen: 120
quiet: true

hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 2
  sweep:
    dir: multirun/repro_small/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      seed: range(5)
      env: even,uneven
      morph: worm,biped,tripod
      controller: nonsensing,sensing
