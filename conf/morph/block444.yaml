# A 4 x 4 x 4 block (64 voxels), for scaling measurements: 4 y slices of a 4 x 4 side view.
name: block444
layers:
  - ["####", "####", "####", "####"]
  - ["####", "####", "####", "####"]
  - ["####", "####", "####", "####"]
  - ["####", "####", "####", "####"]
