# The worm of the paper's Figure 1: a row of 4 voxels along x (side view, top row first).
name: worm
layers:
  - ["####"]
