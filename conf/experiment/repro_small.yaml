# @package _global_
# A reproduction of both of the paper's experiments that fits one 2-core machine (46 minutes
# here): 3 morphologies x 2 controllers x 2 environments x 5 seeds = 60 runs, with n_pop 20 and
# n_gen 80 (instead of 30 and 200) at sim=fast (dt 0.5 ms, n_sim 2800: the same 1.4 s; see
# benchmarks/README.md, "Convergence"), two jobs at a time. Then:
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
