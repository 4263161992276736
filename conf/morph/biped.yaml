# The biped of the paper's Figure 1: a row of 4 on top, legs under x = 0 and x = 3 (6 voxels).
name: biped
layers:
  - ["####",
     "#..#"]
