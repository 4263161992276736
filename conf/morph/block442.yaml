# A 4 x 4 x 2 block (32 voxels), for scaling measurements: 4 y slices of a 4 x 2 side view.
name: block442
layers:
  - ["####", "####"]
  - ["####", "####"]
  - ["####", "####"]
  - ["####", "####"]
