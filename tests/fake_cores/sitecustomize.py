"""Fake the usable-core count, to check that no test depends on it.

    PYTHONPATH=tests/fake_cores VSR_MJ_FAKE_CORES=16 .venv/bin/python -m pytest -q

Python imports `sitecustomize` at start-up from the path, so every process the tests start
(Hydra jobs, joblib workers, render pools) sees the same count.
"""

import os

_n = os.environ.get("VSR_MJ_FAKE_CORES")
if _n:
    _cores = set(range(int(_n)))
    os.sched_getaffinity = lambda pid: set(_cores)
    os.cpu_count = lambda: len(_cores)
