"""Run records on disk: atomic writes of JSON, CSV, NPZ and text; readers that never unpickle.

Every file is written to a temporary name in its folder and renamed into place, so a reader (or
a run killed mid-write) sees either the old file or the new one, never half of one.

Records are data, and a folder may come from anyone: every reader here takes only a regular file
(not a FIFO, a device or a link to one), at most `MAX_TEXT_BYTES` of JSON, YAML or CSV and
`MAX_NPZ_BYTES` of arrays (their decoded size from the arrays' own declared shapes), nested no
deeper than `MAX_DEPTH`, with no YAML aliases, no tags, no interpolations (`${...}`) and no
non-finite numbers in JSON, or raises `RecordError` naming the file and what is wrong.

`writing` (the files' names, the config's fingerprint, atomic writes), `reading` (the bounded
readers), `folders` (one writer per folder, what a folder may hold), and here `best.json` and
`result.json`; every public name of the three is importable from `vsr_mj.system.records`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from vsr_mj.system.records.folders import (
    HYDRA_FILES,
    LOCK,
    RUN_FILES,
    FolderBusy,
    FolderLock,
    FolderRefused,
    links_in,
    not_ours,
)
from vsr_mj.system.records.reading import (
    MAX_CONFIG_VALUES,
    MAX_DEPTH,
    MAX_NPZ_BYTES,
    MAX_TEXT_BYTES,
    check_config_size,
    floats,
    read_bytes,
    read_history,
    read_json,
    read_npz,
    read_yaml,
    refuse_interpolations,
    write_csv,
    write_npz,
)
from vsr_mj.system.records.writing import (
    BEST,
    CHECKPOINT,
    CONFIG,
    HISTORY,
    HISTORY_COLUMNS,
    HISTORY_INTS,
    LEGACY,
    RESULT,
    TRAJECTORIES,
    VALIDATION,
    VOLATILE,
    RecordError,
    atomic_path,
    digest,
    fingerprint,
    write_bytes,
    write_json,
    write_text,
)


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


__all__ = [
    "BEST",
    "Best",
    "CHECKPOINT",
    "CONFIG",
    "FolderBusy",
    "FolderLock",
    "FolderRefused",
    "HISTORY",
    "HISTORY_COLUMNS",
    "HISTORY_INTS",
    "HYDRA_FILES",
    "LEGACY",
    "LOCK",
    "MAX_CONFIG_VALUES",
    "MAX_COUNT",
    "MAX_DEPTH",
    "MAX_DISTANCE_MM",
    "MAX_NPZ_BYTES",
    "MAX_TEXT_BYTES",
    "RESULT",
    "RUN_FILES",
    "RecordError",
    "Result",
    "TRAJECTORIES",
    "VALIDATION",
    "VOLATILE",
    "atomic_path",
    "check_config_size",
    "digest",
    "fingerprint",
    "floats",
    "links_in",
    "not_ours",
    "read_bytes",
    "read_history",
    "read_json",
    "read_npz",
    "read_yaml",
    "refuse_interpolations",
    "write_bytes",
    "write_csv",
    "write_json",
    "write_npz",
    "write_text",
]
