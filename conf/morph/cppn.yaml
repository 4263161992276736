# A body evolved with its controller (vsr_mj/search/codesign.py), CPPN encoding (vsr_mj/body/bodies.py): a
# fixed network of each cell's (x, y, z, distance from the centre) gives its presence, phase and
# rest-side offset; 8 hidden units are 67 genes for any grid. Only the largest face-connected
# part is kept; fewer than min_voxels voxels: the worst fitness, unsimulated. Takes
# controller=nonsensing (phases and offsets from the body) or distributed.
name: cppn
encoding: cppn
grid: [5, 1, 4]     # nx, ny, nz cells: side-view bodies like the paper's, up to 20 voxels
min_voxels: 2
n_hidden: 8
