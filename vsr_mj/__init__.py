"""vsr_mj: evolving controllers of voxel-based soft robots in MuJoCo."""

from vsr_mj import gl as _gl

_gl.configure()  # before anything imports mujoco: headless EGL by default (vsr_mj/gl.py)

__version__ = "0.1.0"
