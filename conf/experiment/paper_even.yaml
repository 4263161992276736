# @package _global_
# The paper's even-surface experiment (Table 2, Figures 2 and 5): 3 morphologies x 2 controllers
# x 30 seeds, each with the paper's parameters (n_pop 30, n_gen 200, dt 0.14 ms, n_sim 10,000).
#   python -m vsr_mj.main experiment=paper_even [hydra/launcher=processes | hydra/launcher=submitit_slurm]
defaults:
  - override /env: even

quiet: true

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      morph: worm,biped,tripod
      controller: nonsensing,sensing
      seed: range(30)
