# @package _global_
# Bodies and brains evolved together (vsr_mj/codesign.py, issue 25) on the even surface: the
# direct and CPPN encodings in a 5x1x4 grid x the non-sensing and the distributed sensing
# controller x 5 seeds = 20 runs, each at the budget of the fixed-body runs it is compared with
# (n_pop 30, n_gen 100: 3,130 evaluations, sim=fast). About 80 core-minutes on this project's
# 2-core machine (2.6-5.3 minutes a run; 43 minutes for all 20, two jobs at a time); `resume=true`
# continues it.
# Results: docs/data/codesign.csv, the README's "Bodies and brains" section.
#   python -m vsr_mj.main experiment=codesign [resume=true]
#   python -m vsr_mj.report multirun/codesign
defaults:
  - override /env: even
  - override /sim: fast
  - override /hydra/launcher: processes

quiet: true
ea:
  n_gen: 100

hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 2
  sweep:
    dir: multirun/codesign
  sweeper:
    params:
      seed: range(5)
      morph: direct,cppn
      controller: nonsensing,distributed
