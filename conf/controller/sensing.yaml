# The sensing controller of eq. 2-3: an MLP (3n+1 inputs, h = round(0.65 n) ReLU, n tanh outputs).
name: sensing
cls: vsr_mj.controllers.sensing.Sensing
# delta_s_m (sides s0 + ds * o, o in [-1, 1]) and frequency_hz (f of the sin(2 pi f k dt) input):
# the schema's defaults, 1 mm and 40 Hz (`ControllerConfig` in vsr_mj/config/schemas.py).
params:
  hidden_ratio: 0.65  # h / n
  init_range: 1.0     # initial weights U[-1, 1]
