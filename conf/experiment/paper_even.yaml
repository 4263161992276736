# @package _global_
# The paper's even-surface experiment (Table 2, Figures 2 and 5): 3 morphologies x 2 controllers
# x 30 seeds, each with the paper's parameters (n_pop 30, n_gen 200, dt 0.14 ms, n_sim 10,000).
#   python -m vsr_mj.main experiment=paper_even [hydra/launcher=processes | hydra/launcher=submitit_slurm]
# Cost per run at this protocol, measured (docs/data/paper.csv: `python -m vsr_mj.study paper`, one core per run,
# two at a time on a 2-core machine): see docs/reproduction.md, "Cost per run"; about 3-10 minutes per run,
# worm cheapest, sensing tripods dearest: 180 runs are about 18-20 core-hours (35-40 minutes of one
# core per seed of the 6 cells). On Slurm: hydra/launcher=slurm hydra.launcher.cpus_per_task=1
# hydra.launcher.timeout_min=120 (README, "On a Slurm cluster").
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
