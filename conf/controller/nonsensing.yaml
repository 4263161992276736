# The non-sensing controller of eq. 1: s_i(k) = s_i^0 + a sin(2 pi f k dt + phi_i), |theta| = 2n.
name: nonsensing
cls: vsr_mj.controllers.nonsensing.NonSensing
delta_s_m: 0.001      # s_i^0 in [s0 - ds, s0 + ds] (m)
frequency_hz: 40.0    # f
params:
  amplitude_m: 0.001  # a (m)
