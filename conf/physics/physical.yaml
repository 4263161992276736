# The paper's engine with one change: a bond's damper resists the bond's actual motion only, as
# a physical dashpot does, so a change of rest length gives no kick. Matched against
# benchmarks/data/open_loop_damping_on_length.csv (benchmarks/parity.py).
defaults:
  - voxelyze
  - _self_

bond_damper: length_rate  # damps d(length)/dt only
