"""Run records on disk: atomic writes of JSON, CSV, NPZ and text; readers that never unpickle.

Every file is written to a temporary name in its folder and renamed into place, so a reader (or
a run killed mid-write) sees either the old file or the new one, never half of one.

Records are data, and a folder may come from anyone: every reader here takes only a regular file
(not a FIFO, a device or a link to one), at most `MAX_TEXT_BYTES` of JSON, YAML or CSV and
`MAX_NPZ_BYTES` of arrays (their decoded size from the arrays' own declared shapes), nested no
deeper than `MAX_DEPTH`, with no YAML aliases, no tags, no interpolations (`${...}`) and no
non-finite numbers in JSON, or raises `RecordError` naming the file and what is wrong.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import re
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path
from typing import Any, cast

import numpy as np
import yaml
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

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
# an evolved body with `vsr_mj.search.codesign` after them (a fixed body has none).
LEGACY = {
    "physics.command_acts": "same_step",
    "ea.name": "afpo",
    "ea.sigma0": None,
    "morph.encoding": None,
    "morph.grid": None,
    "morph.min_voxels": 2,
    "morph.n_hidden": None,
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


# ---------------------------------------------------------------------------- best.json and result.json
# Their fields are defined here, once: the run writes them, `render` and `report` read them.
@dataclasses.dataclass
class Best:
    """best.json: the best individual and everything that rebuilds and replays it."""

    controller: str
    cls: str
    morph: dict  # name, voxels
    n_params: int
    theta: list  # the parameters
    fitness_mm: float | None  # None: diverged
    age: int
    generation: int
    seed: int
    evolution_scenario: str
    config: dict  # the resolved config (without `resume`): rebuilds robot, controller, scenario
    # An evolved body's genome and decoding (`vsr_mj.search.codesign.CodesignProblem.record`); absent for
    # a fixed body. `morph` and `config` then hold the decoded body as fixed voxels.
    body: dict | None = None

    def write(self, path: Path) -> Path:
        d = dataclasses.asdict(self)
        if d["body"] is None:
            del d["body"]  # a fixed body's best.json is as before
        return write_json(path, d)

    @classmethod
    def read(cls, path: Path) -> Best:
        best = _read_record(cls, path, "a best-individual record")
        _check_distance(path, "fitness_mm", best.fitness_mm)
        check_config_size(path, best.config)  # bounded size, bounded time
        refuse_interpolations(path, best.config, "config")  # it rebuilds the world: values only
        return best


@dataclasses.dataclass
class Result:
    """result.json, written last: a run folder with it is finished (`status` complete or diverged)."""

    status: str  # "complete", or "diverged" when every evaluation diverged
    summary: str  # the log's summary line
    fitness_mm: float | None
    age: int
    validation: dict  # scenario -> {"distance_mm", "rho"} (None where diverged)
    evaluations: int
    simulations: int
    diverged: int
    wall_s: float
    fingerprint: str  # digest of the config without its volatile keys

    def write(self, path: Path) -> Path:
        return write_json(path, dataclasses.asdict(self))

    @classmethod
    def read(cls, path: Path) -> Result:
        r = _read_record(cls, path, "a result record")
        if r.status not in ("complete", "diverged"):
            raise RecordError(f"{path}: field status: {r.status!r} is not complete or diverged")
        _check_distance(path, "fitness_mm", r.fitness_mm)
        for k, v in r.validation.items():
            if not isinstance(v, dict) or "distance_mm" not in v:
                raise RecordError(f"{path}: field validation.{k}: not a {{distance_mm, rho}} record")
            _check_distance(path, f"validation.{k}.distance_mm", v["distance_mm"])
            rho = v.get("rho")
            if rho is not None and (isinstance(rho, bool) or not isinstance(rho, int | float)):
                raise RecordError(f"{path}: field validation.{k}.rho: must be a ratio or null, got {rho!r}")
        for k in ("age", "evaluations", "simulations", "diverged"):
            if not 0 <= getattr(r, k) <= MAX_COUNT:
                raise RecordError(f"{path}: field {k}: must be an integer from 0 to {MAX_COUNT:g}, got {getattr(r, k)!r}")
        if not 0 <= r.wall_s <= MAX_COUNT:
            raise RecordError(f"{path}: field wall_s: must be seconds from 0 to {MAX_COUNT:g}, got {r.wall_s!r}")
        return r


MAX_DISTANCE_MM = 1e6  # 1 km: farther than any robot goes in a run; a record's distances are at most this
MAX_COUNT = 10**15  # counts and seconds in a record: more is a tampered or corrupt file


def _check_distance(path: Path, key: str, v) -> None:
    """A recorded distance: null (diverged) or a number of at most MAX_DISTANCE_MM mm."""
    if v is not None and (isinstance(v, bool) or not isinstance(v, int | float) or not abs(v) <= MAX_DISTANCE_MM):
        raise RecordError(f"{path}: field {key}: must be a distance of at most {MAX_DISTANCE_MM:g} mm or null, got {v!r}")


_KINDS: dict[str, type | tuple[type, ...]] = {
    "str": str,
    "int": int,
    "float | None": (int, float, type(None)),
    "float": (int, float),
    "dict": dict,
    "dict | None": (dict, type(None)),
    "list": list,
}


def _read_record(cls, path: Path, what: str):
    """`cls` from the JSON at `path`, every field present and of its type, or RecordError naming it."""
    d = read_json(path)
    if not isinstance(d, dict):
        raise RecordError(f"{path}: not {what} (not a JSON object)")
    values = {}
    for f in dataclasses.fields(cls):
        if f.name not in d and f.default is not dataclasses.MISSING:
            continue  # an optional field
        if f.name not in d:
            raise RecordError(f"{path}: not {what}: field {f.name} is missing")
        v = d[f.name]
        if not isinstance(v, _KINDS[str(f.type)]) or isinstance(v, bool):
            raise RecordError(f"{path}: field {f.name}: {v!r} is not a {f.type}")
        values[f.name] = v
    return cls(**values)


# ---------------------------------------------------------------------------- one writer per folder
LOCK = ".vsr_mj.lock"  # in a run (or sweep) folder while a process writes it


class FolderRefused(RecordError):
    """A folder vsr_mj will not write: another live process holds its lock, or it holds a link."""


class FolderBusy(FolderRefused):
    """Another live process holds the folder's lock."""


def links_in(folder: Path) -> list[Path]:
    """The symbolic links directly in `folder` and in its `.hydra/`: where a write would follow one."""
    out = []
    for d in (folder, folder / ".hydra"):
        if d.is_dir() and not d.is_symlink():
            out += sorted(p for p in d.iterdir() if p.is_symlink())
    return out


class FolderLock:
    """An exclusive lock on a folder: one writer at a time, released by the kernel if it dies.

    The lock is an `flock` on `folder/.vsr_mj.lock`, which also holds the holder's pid, host,
    start time and command line (for the error another process gets). A lock file left by a
    killed process is not trusted: no live process holds its `flock`, so the next run takes it
    over (`stale` then describes the dead holder). Use as a context manager.

    A folder with a link in it (or in its `.hydra/`) is refused (`FolderRefused`, naming the
    link): nothing vsr_mj writes goes through a link it did not make, so a planted `main.log`,
    `.vsr_mj.lock` or `.hydra` cannot make it overwrite or append to a file elsewhere. The folder
    itself may be a link (an `outputs/` on another disk).
    """

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK
        self.stale: str | None = None
        self._fd: int | None = None

    def acquire(self) -> FolderLock:
        import fcntl
        import socket
        import sys
        import time

        self.folder.mkdir(parents=True, exist_ok=True)
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666 & ~_umask())
            except OSError as e:
                why = "is a link; remove it" if self.path.is_symlink() else f"cannot be opened ({e.strerror})"
                raise FolderRefused(f"{self.folder}: its lock file {self.path.name} {why}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(fd)
                os.close(fd)
                raise FolderBusy(
                    f"{self.folder} is being written by another process ({holder}); wait for it to finish or "
                    "choose another folder (hydra.run.dir / hydra.sweep.dir)"
                ) from None
            except OSError as e:
                os.close(fd)
                raise FolderBusy(f"{self.folder}: cannot lock {self.path.name} ({e})") from None
            try:  # a holder that released the lock meanwhile unlinked this file: lock the new one
                if os.stat(self.path).st_ino == os.fstat(fd).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        self._fd = fd
        links = links_in(self.folder)
        if links:
            self.release()
            raise FolderRefused(
                f"{self.folder}: holds {', '.join(f'{p.relative_to(self.folder)} (a link to {os.readlink(p)})' for p in links[:3])}"
                f"{' and more' if len(links) > 3 else ''}; vsr_mj writes nothing through a link: remove it, or choose another folder"
            )
        previous = _holder(fd)
        self.stale = previous if previous != "unknown" else None
        for d in self.folder.glob(".*.tmp"):  # `atomic_path`'s folders left by a killed writer: ours, and no one writes now
            if d.is_dir() and not d.is_symlink():
                shutil.rmtree(d, ignore_errors=True)
        me = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.strftime("%Y-%m-%d %H:%M:%S"), "argv": sys.argv}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # before unlocking: see acquire's inode check
        finally:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _holder(fd: int) -> str:
    """Who wrote the lock file open at `fd`: "pid 123 on host since ... (argv)", or "unknown"."""
    try:
        info = json.loads(os.pread(fd, 65536, 0) or b"null")
        argv = " ".join(str(a) for a in info.get("argv", []))[:200]
        return f"pid {info['pid']} on {info['host']} since {info['since']}: {argv}"
    except (ValueError, TypeError, KeyError, AttributeError, OSError):
        return "unknown"


# What a run writes into its folder, by name, and how each is recognised as vsr_mj's own: a new
# run replaces only files that are (a user's file of the same name is refused, not replaced).
_MAGIC = {"trajectory.png": b"\x89PNG", "strip.png": b"\x89PNG", TRAJECTORIES: b"PK\x03\x04"}


def _ours(path: Path) -> bool:
    name = path.name
    try:
        if not path.is_file() or path.is_symlink():
            return False
        if name in _MAGIC:
            with open(path, "rb") as f:
                return f.read(len(_MAGIC[name])) == _MAGIC[name]
        if name == "video.mp4":
            with open(path, "rb") as f:
                return f.read(12)[4:8] == b"ftyp"
        if name == HISTORY:
            with open(path, "rb") as f:
                return f.readline().rstrip(b"\r\n") == ",".join(HISTORY_COLUMNS).encode()
        if path.parent.name == ".hydra":  # Hydra's own files: YAML (with interpolations), a mapping or the overrides' list
            d = yaml.safe_load(read_bytes(path).decode("utf-8"))
            return isinstance(d, list if name == "overrides.yaml" else dict)
        if name == CONFIG:
            return {"morph", "controller", "ea"} <= set(read_yaml(path))
        if name in (BEST, RESULT, VALIDATION, CHECKPOINT):
            return isinstance(read_json(path), dict)
    except (OSError, RecordError, ValueError, yaml.YAMLError):
        return False
    return True


RUN_FILES = (CONFIG, HISTORY, BEST, VALIDATION, TRAJECTORIES, RESULT, "trajectory.png", "video.mp4", "strip.png")
HYDRA_FILES = (".hydra/config.yaml", ".hydra/hydra.yaml", ".hydra/overrides.yaml")


def not_ours(folder: Path) -> list[str]:
    """The files of a run folder that a new run would replace and that vsr_mj did not write (relative names)."""
    folder = Path(folder)
    return [
        name for name in (*RUN_FILES, *HYDRA_FILES) if (folder / name).exists() or (folder / name).is_symlink() if not _ours(folder / name)
    ]
