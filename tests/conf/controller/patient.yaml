# `custom_controller.Patient`: each individual waits before it is simulated (tests/test_slurm.py).
name: patient
cls: custom_controller.Patient
params:
  wait_s: 0.05
