# @package _global_
# Both of the paper's experiments at a budget for one 2-core machine: 3 morphologies x 2
# controllers x 2 environments x 5 seeds = 60 runs, n_pop 20 and n_gen 80 (instead of 30 and 200)
# at sim=fast, two jobs at a time. Its run time and results: docs/reproduction.md; its sensing
# results are sim=fast's, not the paper's (benchmarks/README.md, "Convergence"). Then:
#   python -m vsr_mj.report multirun/repro_small/<date>
defaults:
  - override /sim: fast
  - override /hydra/launcher: joblib

ea:
  n_pop: 20
  n_gen: 80
quiet: true

hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 2
  sweep:
    dir: multirun/repro_small/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      env: even,uneven
      morph: worm,biped,tripod
      controller: nonsensing,sensing
      seed: range(5)
