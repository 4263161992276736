"""Readers with limits that never unpickle (a regular file, bounded in size and depth, no YAML aliases, tags or interpolations), and the CSV and NPZ writers beside their readers."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import stat
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from omegaconf.errors import OmegaConfBaseException

from vsr_mj.system.records.writing import (
    HISTORY_INTS,
    RecordError,
    write_bytes,
    write_text,
)

# ---------------------------------------------------------------------------- reading, with limits
MAX_TEXT_BYTES = 64 * 2**20  # a JSON, YAML or CSV record (the paper's largest checkpoint: ~1 MB)
MAX_NPZ_BYTES = 1 * 2**30  # an .npz record, on disk and decoded (the paper's trajectories: ~1 MB)
MAX_DEPTH = 32  # nesting of a JSON or YAML record (vsr_mj writes at most 7 levels)


def read_bytes(path: Path, limit: int = MAX_TEXT_BYTES) -> bytes:
    """The bytes of the regular file at `path`, at most `limit` of them, or RecordError.

    Opened without blocking (a FIFO is refused, not waited on) and checked on the open file, so
    a link to a device or a FIFO is refused too.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file") from None
    except OSError as e:
        raise RecordError(f"{path}: cannot be read ({e.strerror})") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):  # before a file object: a folder opens, but reads as "fd 3: Is a directory"
        os.close(fd)
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise RecordError(f"{path}: {kind} where a record (a regular file) should be")
    with os.fdopen(fd, "rb") as f:
        if st.st_size > limit:
            raise RecordError(f"{path}: {st.st_size:,} bytes, more than a record may hold ({limit:,})")
        try:
            data = f.read(limit + 1)
        except OSError as e:
            raise RecordError(f"{path}: cannot be read ({e.strerror})") from None
    if len(data) > limit:
        raise RecordError(f"{path}: more than {limit:,} bytes, more than a record may hold")
    return data


def _depth(obj: Any) -> int:
    """How deeply lists and dicts nest in `obj` (0 for a scalar), without recursion."""
    deepest, stack = 0, [(obj, 0)]
    while stack:
        x, d = stack.pop()
        if isinstance(x, (dict, list)):
            deepest = max(deepest, d + 1)
            if deepest > MAX_DEPTH:
                return deepest
            stack.extend((v, d + 1) for v in (x.values() if isinstance(x, dict) else x))
    return deepest


def _check_depth(path: Path, obj: Any) -> Any:
    if _depth(obj) > MAX_DEPTH:
        raise RecordError(f"{path}: nested more than {MAX_DEPTH} levels deep (no record vsr_mj writes is)")
    return obj


MAX_CONFIG_VALUES = 20_000  # a recorded config's values: the largest vsr_mj writes (512 voxels' coordinates) has ~2,000


def check_config_size(path: Path, config: Any, key: str = "config") -> None:
    """A recorded config holds at most MAX_CONFIG_VALUES values, or RecordError naming `key`: it
    becomes an OmegaConf tree node by node (render, `export run=`, `from_run`), whose time grows with it."""
    stack, n = [config], 0
    while stack:
        v = stack.pop()
        n += 1
        if n > MAX_CONFIG_VALUES:
            raise RecordError(f"{path}: field {key}: more than {MAX_CONFIG_VALUES} values (no config vsr_mj writes has as many)")
        if isinstance(v, dict):
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)


def read_json(path: Path, limit: int = MAX_TEXT_BYTES) -> Any:
    """A JSON record: no NaN, Infinity or overflowing numbers (records hold them as null), limits as `read_bytes`."""
    path = Path(path)
    data = read_bytes(path, limit)
    try:
        obj = json.loads(data, parse_constant=_no_constant, parse_float=_finite_float)
    except RecursionError:
        raise RecordError(f"{path}: nested more than {MAX_DEPTH} levels deep (no record vsr_mj writes is)") from None
    except _NotFinite as e:
        raise RecordError(f"{path}: {e}") from None
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError) as e:
        raise RecordError(f"{path}: not valid JSON ({e})") from None
    return _check_depth(path, obj)


class _NotFinite(ValueError):
    pass


def _no_constant(name: str):
    raise _NotFinite(f"{name} is not JSON (records hold non-finite numbers as null)")


def _finite_float(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):
        raise _NotFinite(f"the number {text[:40]} is not finite (records hold non-finite numbers as null)")
    return x


def refuse_interpolations(path: Path, obj: Any, where: str = "") -> None:
    """RecordError if any string in `obj` is an OmegaConf interpolation (`${...}`): records hold values."""
    stack = [(obj, where)]
    while stack:
        x, key = stack.pop()
        if isinstance(x, dict):
            stack.extend((v, f"{key}.{k}" if key else str(k)) for k, v in x.items())
        elif isinstance(x, list):
            stack.extend((v, f"{key}[{i}]") for i, v in enumerate(x))
        elif isinstance(x, str) and "${" in x:
            raise RecordError(f"{path}: {key or 'a value'} is an interpolation ({x[:60]!r}); a record holds values, and none is resolved")


_FAST = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml where PyYAML has it: a large record in bounded time


class _RecordLoader(_FAST):  # type: ignore[misc, valid-type]  # a base picked at run time (C or Python loader)
    """YAML read as OmegaConf reads it (its float forms, no timestamps, duplicate keys refused),
    into plain values: no OmegaConf node per entry (a 100,000-entry list took seconds each way)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.value in seen:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping", node.start_mark, f"found duplicate key {key_node.value}", key_node.start_mark
                )
            seen.add(key_node.value)
        return super().construct_mapping(node, deep=deep)


_RecordLoader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag not in ("tag:yaml.org,2002:timestamp", "tag:yaml.org,2002:float")]
    for k, v in _FAST.yaml_implicit_resolvers.items()
}
_RecordLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?[0-9]+(?:_[0-9]+)*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9]+(?:_[0-9]+)*(?:[eE][-+]?[0-9]+)
        |\.[0-9]+(?:_[0-9]+)*(?:[eE][-+][0-9]+)?
        |[-+]?[0-9]+(?:_[0-9]+)*(?::[0-5]?[0-9])+\.[0-9_]*
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def read_yaml(path: Path) -> dict:
    """A YAML record (config.yaml) as a plain dict, read as data: no aliases or anchors, no tags,
    no interpolation (none is resolved), limits as `read_bytes`; its numbers as OmegaConf reads them."""
    path = Path(path)
    try:
        text = read_bytes(path).decode("utf-8")
        for ev in yaml.parse(text, Loader=_FAST):
            if isinstance(ev, yaml.AliasEvent) or getattr(ev, "anchor", None):
                raise RecordError(f"{path}: holds a YAML alias or anchor (line {ev.start_mark.line + 1}); records hold plain values")
            if getattr(ev, "tag", None) is not None:  # an explicit tag: !!python/..., !!binary, ...
                raise RecordError(f"{path}: holds a YAML tag {ev.tag[:40]!r} (line {ev.start_mark.line + 1}); records hold plain values")
        d = yaml.load(text, Loader=_RecordLoader)
    except UnicodeDecodeError:
        raise RecordError(f"{path}: not UTF-8 text") from None
    except RecursionError:
        raise RecordError(f"{path}: nested more than {MAX_DEPTH} levels deep (no record vsr_mj writes is)") from None
    except yaml.YAMLError as e:
        raise RecordError(f"{path}: not valid YAML ({' '.join(str(e).split())[:200]})") from None
    except OmegaConfBaseException as e:
        raise RecordError(f"{path}: not a config ({' '.join(str(e).split())[:200]})") from None
    if not isinstance(d, dict):
        raise RecordError(f"{path}: not a config (not a YAML mapping)")
    _check_depth(path, d)
    refuse_interpolations(path, d)
    return d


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
        rows = list(csv.DictReader(io.StringIO(read_bytes(path).decode("utf-8"), newline="")))
    except (UnicodeDecodeError, csv.Error) as e:
        raise RecordError(f"{path}: not a CSV record ({e})") from None
    out = []
    for i, row in enumerate(rows):
        try:
            out.append({k: (int(v) if k in HISTORY_INTS else float(v)) for k, v in row.items()})
        except (TypeError, ValueError) as e:
            raise RecordError(f"{path}: row {i + 1} is malformed ({e})") from None
    return out


def write_npz(path: Path, **arrays: np.ndarray) -> Path:
    """Plain numeric arrays in an .npz (no object arrays, so no pickles)."""
    buf = io.BytesIO()
    clean: dict[str, Any] = {}  # Any: np.savez's stubs would match an ndarray to its allow_pickle keyword
    for k, v in arrays.items():
        v = np.asarray(v)
        if v.dtype == object:
            raise TypeError(f"{k}: object arrays would need pickles; store numbers")
        clean[k] = v
    np.savez(buf, **clean)
    return write_bytes(path, buf.getvalue())


_NPY_HEADERS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}


def read_npz(path: Path) -> dict[str, np.ndarray]:
    """An .npz record: plain numeric arrays only (no pickles), at most `MAX_NPZ_BYTES` on disk and
    decoded, the decoded size taken from each array's declared shape before anything is unpacked."""
    path = Path(path)
    data = read_bytes(path, MAX_NPZ_BYTES)
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            decoded = 0
            for info in z.infolist():
                with z.open(info) as f:
                    header = _NPY_HEADERS.get(np.lib.format.read_magic(f))
                    if header is None:
                        raise RecordError(f"{path}: {info.filename} is not an array in a format vsr_mj writes")
                    shape, _, dtype = header(f)
                if dtype.hasobject:
                    raise RecordError(f"{path}: {info.filename} holds objects (pickles); records hold numbers")
                decoded += math.prod(shape) * dtype.itemsize
                if decoded > MAX_NPZ_BYTES:
                    raise RecordError(f"{path}: its arrays declare more than {MAX_NPZ_BYTES:,} bytes, more than a record may hold")
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except RecordError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError, RuntimeError) as e:
        raise RecordError(f"{path}: not a readable .npz ({e})") from None
