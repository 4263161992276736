"""The one way the kernels are compiled: numba, cached, no GIL, no fast-math (each result in a fixed order)."""

from __future__ import annotations

import numba

_jit = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
