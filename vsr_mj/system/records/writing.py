"""A run folder's file names, the config's fingerprint, and atomic writes (a temporary name renamed into place)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, cast

import numpy as np
from omegaconf import DictConfig, OmegaConf

CONFIG = "config.yaml"  # the resolved config of the run
HISTORY = "history.csv"
BEST = "best.json"  # best individual: parameters, fitness, age, and what replays it
VALIDATION = "validation.json"
TRAJECTORIES = "trajectories.npz"  # CoM trajectories of the best, per scenario
CHECKPOINT = "checkpoint.json"
RESULT = "result.json"  # written last: a run folder with it is complete

HISTORY_COLUMNS = [
    "generation",
    "evaluations",
    "simulations",
    "best_fitness_mm",
    "best_age",
    "median_fitness_mm",
    "front_size",
    "diverged",
    "wall_s",
]
HISTORY_INTS = ("generation", "evaluations", "simulations", "best_age", "front_size", "diverged")


# Config keys that do not change a run's results: a checkpoint may be resumed with other values,
# and runs that differ only in them (and in `seed`) belong to one group of a report.
VOLATILE = ("resume", "quiet", "record_trajectories", "sim.nthread", "sim.compiled", "render")
# Keys added after runs were made, with the value that means what the code did before them: at
# that value a key is left out of the fingerprint, so a run recorded without it resumes (and is
# grouped) with it. `physics.command_acts` came on 2026-12-17 (`same_step` is the earlier order),
# `ea.name` and `ea.sigma0` with `ea=cmaes` the same day (AFPO, no sigma0), and `morph`'s keys of
# an evolved body with `vsr_mj.search.codesign` after them (a fixed body has none); the robustness
# card's perturbations of the controller's world (`sim.command_delay` ...) and `ea.robust` on 2026-12-24.
LEGACY = {
    "physics.command_acts": "same_step",
    "ea.name": "afpo",
    "ea.sigma0": None,
    "morph.encoding": None,
    "morph.grid": None,
    "morph.min_voxels": 2,
    "morph.n_hidden": None,
    "morph.vxa": None,
    "sim.command_delay": 0,
    "sim.sensor_noise": 0.0,
    "sim.sensor_noise_seed": 0,
    "ea.robust": False,
}


def fingerprint(config: dict | DictConfig, drop: tuple[str, ...] = ()) -> dict:
    """A config without the `VOLATILE` keys, the `LEGACY` keys at their earlier value and the dotted keys in `drop`, as a plain dict.

    Args:
        config: a resolved config (plain dict), or a DictConfig (resolved here).
        drop: more dotted keys to leave out.
    """
    if isinstance(config, DictConfig):
        config = cast(dict, OmegaConf.to_container(config, resolve=True))
    d = json.loads(json.dumps(config))  # a deep copy
    legacy = []
    for key, value in LEGACY.items():
        node = d
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.get(p, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict) and node.get(leaf) == value:
            legacy.append(key)
    for key in (*VOLATILE, *drop, *legacy):
        node = d
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.get(p, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            node.pop(leaf, None)
    return d


def digest(fp: dict) -> str:
    """A short hash of a fingerprint (result.json's `fingerprint`): 16 hex digits of its sorted-key JSON's SHA-256."""
    return hashlib.sha256(json.dumps(fp, sort_keys=True).encode()).hexdigest()[:16]


class RecordError(ValueError):
    """A record file is missing, corrupt or of the wrong shape; the message names the file."""


def _umask() -> int:
    """This process's umask, read without changing it (Linux), else by setting and restoring it."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: Path):
    """Yield a temporary path next to `path`; on success fsync it and rename it to `path`.

    A reader, or a process killed at any moment, sees the old file or the new one, never half
    of one; on failure the temporary file is removed and `path` is untouched. The temporary
    file lives in a private temporary folder, removed with it, so a writer that outlives the
    failure (ffmpeg finishing a video) cannot leave a file behind. The file gets the
    permissions an ordinary `open` would (0666 less the umask), not mkstemp's 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    tmp = folder / path.name
    try:
        tmp.touch()
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as e:  # a write that fails (a full disk) names the record, not a descriptor or the private folder
        if e.filename is None or str(folder) in str(e.filename):
            raise OSError(e.errno, e.strerror, str(path)) from None
        raise
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def write_bytes(path: Path, data: bytes) -> Path:
    """Write `data` to `path` atomically (`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: Path, text: str) -> Path:
    return write_bytes(path, text.encode())


def _jsonable(x: Any) -> Any:
    """Numpy values to plain Python; non-finite floats to None (JSON has no inf or NaN)."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if math.isfinite(x) else None
    return x


def write_json(path: Path, obj: Any) -> Path:
    """JSON, floats exact (repr round-trips), non-finite values as null."""
    return write_text(path, json.dumps(_jsonable(obj), indent=1, allow_nan=False) + "\n")
