# A distributed sensing controller (Medvet et al. 2020): one small MLP, the same in every voxel, fed
# with that voxel's senses, the drive sin(2 pi f k dt) and the signals its 6 face neighbours sent at
# the previous step; its outputs are the voxel's side and the signals it sends them back.
# |theta| = h (6 + 12 ns) + 1 + 6 ns, the same on every body (97 here). vsr_mj/controllers/distributed.py.
name: distributed
cls: vsr_mj.controllers.distributed.Distributed
# delta_s_m (sides s0 + ds * o, o in [-1, 1]) and frequency_hz (f of the drive): the schema's
# defaults, 1 mm and 40 Hz (`ControllerConfig` in vsr_mj/config/schemas.py), as controller=sensing.
params:
  n_signals: 1     # ns, signals sent across each face (0: every voxel on its own)
  hidden: 5        # h, hidden ReLU units
  init_range: 1.0  # initial weights U[-1, 1]
  normalize: true  # senses as (s - s0) / ds, |v| / 0.1 m/s, |a| dt / 0.1 m/s (false: raw SI, as controller=sensing)
