# The `voxelyze` preset as it was from 2026-12-17 to 2026-12-23: the small-angle bond frame
# throughout, no angular momentum damping but the global damping's, applied as MuJoCo's
# viscosity. The runs committed in docs/data before 2026-12-24 were made on it (their rows say
# physics=voxelyze_1217) and re-evaluate on it bit for bit (tests/test_data.py).
defaults:
  - voxelyze
  - _self_

angular_damping_ratio: 0.0
bond_frame: small_angle
global_damping_model: viscosity
