"""vsr_mj: evolving controllers of voxel-based soft robots in MuJoCo."""

__version__ = "0.1.0"
