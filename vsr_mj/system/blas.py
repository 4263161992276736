"""One BLAS thread per process unless the user says otherwise, set before numpy is first imported.

vsr_mj runs in parallel by processes (one sweep job per core) and by its own batch threads; numpy's
OpenBLAS would start a thread per core on top in every process. Its one large call here, the
eigenvalues of the stability check (`vsr_mj.physics.stability`), gains nothing from a second
thread and spends twice the CPU on it (its idle threads spin), and a busy machine makes that
worse (`benchmarks/README.md`, "BLAS threads"). So vsr_mj's package `__init__` calls
`configure()` first thing: OPENBLAS_NUM_THREADS=1 where it is unset. A value the user set is
kept, and a process that imported numpy before vsr_mj keeps the threads it has.
"""

from __future__ import annotations

import os

VARIABLE = "OPENBLAS_NUM_THREADS"


def configure() -> None:
    """Set OPENBLAS_NUM_THREADS=1 for this process and its children, unless it is set already."""
    os.environ.setdefault(VARIABLE, "1")
