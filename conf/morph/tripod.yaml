# The tripod of the paper's Figure 1: a row of 5 on top, legs under x = 0, 2 and 4 (8 voxels).
name: tripod
layers:
  - ["#####",
     "#.#.#"]
