# @package _global_
# Bodies and brains evolved together (vsr_mj/search/codesign.py) on the even surface: the
# direct and CPPN encodings in a 5x1x4 grid x the non-sensing and the distributed sensing
# controller x 5 seeds = 20 runs, each at the budget of the fixed-body runs it is compared with
# (n_pop 30, n_gen 100: 3,130 evaluations), at the paper's timestep (sim=paper, as every preset
# with sensing results): about 4.5 core-hours on this project's 2-core machine, two jobs at a
# time; `resume=true` continues it. With sim=fast (the fixed bodies' comparison runs; not for
# sensing results) it took 80 core-minutes, 2.6-5.3 minutes a run, 43 minutes for all 20.
# Results: docs/data/codesign.csv (sim=fast), docs/results.md, "Evolved bodies against the fixed ones".
#   python -m vsr_mj.main experiment=codesign [sim=fast] [resume=true]
#   python -m vsr_mj.report multirun/codesign
defaults:
  - override /env: even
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
