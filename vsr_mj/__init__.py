"""vsr_mj: evolving controllers of voxel-based soft robots in MuJoCo.

The library API is `vsr_mj.Problem` (vsr_mj/api.py): from Hydra overrides to the fitness of
any batch of controller parameters.
"""

from vsr_mj.system import blas as _blas
from vsr_mj.system import gl as _gl

_blas.configure()  # before anything imports numpy: one BLAS thread per process (vsr_mj/system/blas.py)
_gl.configure()  # before anything imports mujoco: headless EGL by default (vsr_mj/system/gl.py)

__version__ = "0.2.0"
__all__ = ["Problem", "Result"]


def __getattr__(name: str):
    """`vsr_mj.Problem` and `vsr_mj.Result`, imported on first use (they import MuJoCo)."""
    if name in __all__:
        from vsr_mj import api

        return getattr(api, name)
    raise AttributeError(f"module 'vsr_mj' has no attribute {name!r}")
