"""Run records on disk: atomic writes of JSON, CSV, NPZ and text; readers that never unpickle.

Every file is written to a temporary name in its folder and renamed into place, so a reader (or
a run killed mid-write) sees either the old file or the new one, never half of one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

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


class RecordError(ValueError):
    """A record file is missing, corrupt or of the wrong shape; the message names the file."""


def write_bytes(path: Path, data: bytes) -> Path:
    """Write `data` to `path` atomically (temporary file in the same folder, fsync, rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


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


def read_json(path: Path) -> Any:
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise RecordError(f"{path}: not valid JSON ({e})") from None


def floats(values, *, worst: float = -math.inf) -> np.ndarray:
    """A JSON list of numbers with nulls (non-finite values) back to floats, nulls as `worst`."""
    return np.array([worst if v is None else float(v) for v in values], dtype=np.float64)


def write_csv(path: Path, columns: list[str], rows: list[dict]) -> Path:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: _csv_value(row[k]) for k in columns})
    return write_text(path, buf.getvalue())


def _csv_value(v):
    if isinstance(v, float):
        return repr(v)
    return v


def read_history(path: Path) -> list[dict]:
    """history.csv as a list of dicts of numbers."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file") from None
    out = []
    for i, row in enumerate(rows):
        try:
            out.append({k: (int(v) if k in ("generation", "evaluations", "simulations", "best_age", "front_size", "diverged") else float(v)) for k, v in row.items()})
        except (TypeError, ValueError) as e:
            raise RecordError(f"{path}: row {i + 1} is malformed ({e})") from None
    return out


def write_npz(path: Path, **arrays: np.ndarray) -> Path:
    """Plain numeric arrays in an .npz (no object arrays, so no pickles)."""
    buf = io.BytesIO()
    clean = {}
    for k, v in arrays.items():
        v = np.asarray(v)
        if v.dtype == object:
            raise TypeError(f"{k}: object arrays would need pickles; store numbers")
        clean[k] = v
    np.savez(buf, **clean)
    return write_bytes(path, buf.getvalue())


def read_npz(path: Path) -> dict[str, np.ndarray]:
    """Load an .npz with pickles refused."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file") from None
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise RecordError(f"{path}: not a readable .npz ({e})") from None
