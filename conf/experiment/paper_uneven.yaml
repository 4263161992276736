# @package _global_
# The paper's uneven-surface experiment (Table 3, Figure 6): evolved under eq. 4, validated in
# flat, step and sin; 3 morphologies x 2 controllers x 30 seeds.
#   python -m vsr_mj.main experiment=paper_uneven [hydra/launcher=processes | hydra/launcher=submitit_slurm]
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
