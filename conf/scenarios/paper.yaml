# Gravity schedules: g = (g_x(k), 0, -sqrt(|g|^2 - g_x(k)^2)), with g_x(k) the sum of the terms.
# Term types (declared in vsr_mj/config/tagged.py): constant {value}; sin {amplitude, cycles, phase};
# step {at, value, before}; ramp {start, end, from, to}. Times are fractions of the evaluation,
# `cycles` are periods per evaluation (the paper's f_g = 2 / (dt n_sim) is 2 cycles).
flat:   [{type: constant, value: 0.0}]                # eq. 5, and the even environment
uneven: [{type: sin, amplitude: 1.0, cycles: 2.0}]    # eq. 4, during evolution
step:   [{type: step, at: 0.5, value: 3.0}]           # eq. 6: g_x = 3 for k > n_sim / 2
sin:    [{type: sin, amplitude: 1.0, cycles: 5.0}]    # eq. 7: 2.5 times the frequency of eq. 4
