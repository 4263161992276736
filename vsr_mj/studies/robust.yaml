# Evolution under a perturbation per evaluation (ea.robust=true): worm and biped x non-sensing and
# sensing on the even surface x 5 seeds = 20 runs at the paper's protocol (n_pop 30, n_gen 200,
# sim=paper), the same as the `paper` study's seeds 0-4 of those cells but for ea.robust. Their
# robustness cards against the paper study's: docs/robustness.md (python -m vsr_mj.report.robust).
#   python -m vsr_mj.study robust [--jobs 2] [--commit]
name: robust
about: evolution under a random perturbation per evaluation (ea.robust), against the paper study's seeds 0-4
seeds: 5
cells:
  env: [even]
  morph: [worm, biped]
  controller: [nonsensing, sensing]
overrides: [ea.robust=true]
