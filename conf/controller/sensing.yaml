# The sensing controller of eq. 2-3: an MLP (3n+1 inputs, h = round(0.65 n) ReLU, n tanh outputs).
name: sensing
cls: vsr_mj.controllers.sensing.Sensing
delta_s_m: 0.001      # sides s0 + ds * o, o in [-1, 1] (m)
frequency_hz: 40.0    # f of the sin(2 pi f k dt) input
params:
  hidden_ratio: 0.65  # h / n
  init_range: 1.0     # initial weights U[-1, 1]
