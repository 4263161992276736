# A controller that is not part of vsr_mj: found through hydra.searchpath.
name: constant
cls: custom_controller.Constant
params:
  spread: 0.5
