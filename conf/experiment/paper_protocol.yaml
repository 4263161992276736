# @package _global_
# The paper's protocol at its timestep in the cells compared with the engine's own runs: even
# surface, worm and biped x non-sensing and sensing x 10 seeds, n_pop 30, n_gen 200, sim=paper
# (the defaults), two jobs at a time, seeds outermost so that a stopped sweep holds every cell at
# about the same number of seeds; `resume=true` continues it. Its cost: docs/reproduction.md
# (measured 2026-12-17 on the physics of then). Results: docs/data/paper_protocol.csv, docs/reproduction.md.
#   python -m vsr_mj.main experiment=paper_protocol [resume=true]
#   python -m vsr_mj.report multirun/paper_protocol
defaults:
  - override /env: even
  - override /hydra/launcher: processes

quiet: true

hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 2
  sweep:
    dir: multirun/paper_protocol
  sweeper:
    params:
      seed: range(10)
      morph: worm,biped
      controller: nonsensing,sensing
