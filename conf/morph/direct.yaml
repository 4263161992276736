# A body evolved with its controller (vsr_mj/search/codesign.py), direct encoding (vsr_mj/body/bodies.py):
# per cell of the grid a presence, a phase and a rest-side offset gene (3 x 20 = 60 genes).
# Only the largest face-connected part is kept; fewer than min_voxels voxels: the worst fitness,
# unsimulated. Takes controller=nonsensing (phases and offsets from the body) or distributed.
name: direct
encoding: direct
grid: [5, 1, 4]     # nx, ny, nz cells: side-view bodies like the paper's, up to 20 voxels
min_voxels: 2
