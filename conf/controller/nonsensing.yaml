# The non-sensing controller of eq. 1: s_i(k) = s_i^0 + a sin(2 pi f k dt + phi_i), |theta| = 2n.
name: nonsensing
cls: vsr_mj.controllers.nonsensing.NonSensing
# delta_s_m (s_i^0 in [s0 - ds, s0 + ds]) and frequency_hz (f): the schema's defaults, 1 mm and
# 40 Hz (`ControllerConfig` in vsr_mj/config/schemas.py).
params:
  amplitude_m: 0.001  # a (m)
