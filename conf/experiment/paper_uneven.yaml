# @package _global_
# The paper's uneven-surface experiment (Table 3, Figure 6): evolved under eq. 4, validated in
# flat, step and sin; 3 morphologies x 2 controllers x 30 seeds.
#   python -m vsr_mj.main experiment=paper_uneven [hydra/launcher=processes | hydra/launcher=submitit_slurm]
# Cost per run at this protocol, measured (docs/data/paper.csv: `python -m vsr_mj.study paper`, one core per run,
# two at a time on a 2-core machine): see docs/reproduction.md, "Cost per run"; about 5-8 minutes per run
# (the three validation replays included), sensing tripods dearest: 180 runs are about 18 core-hours
# (35 minutes of one core per seed of the 6 cells). On Slurm: hydra/launcher=slurm hydra.launcher.cpus_per_task=1
# hydra.launcher.timeout_min=120 (README, "On a Slurm cluster").
defaults:
  - override /env: uneven

quiet: true

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      morph: worm,biped,tripod
      controller: nonsensing,sensing
      seed: range(30)
