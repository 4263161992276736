# The whole paper at its protocol (Tables 2 and 3, RQ1-RQ3, Figures 2, 5 and 6): worm, biped and
# tripod x non-sensing and sensing x even and uneven surface (evolved under eq. 4, validated in
# flat, step and sin) x 10 seeds = 120 runs, n_pop 30, n_gen 200, sim=paper, physics=voxelyze
# (the defaults). The paper ran 30 seeds per cell: experiment=paper_even / paper_uneven on a
# cluster. Rows: docs/data/paper.csv, paper_history.csv; tables: python -m vsr_mj.report.data.
#   python -m vsr_mj.study paper [--jobs 2] [--commit]
name: paper
about: the paper's Tables 2 and 3 at its protocol, 10 seeds per cell
seeds: 10
cells:
  env: [even, uneven]
  morph: [worm, biped, tripod]
  controller: [nonsensing, sensing]
overrides: []
