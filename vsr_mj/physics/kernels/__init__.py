"""Compiled (numba) kernels: what runs once per step or per control step for a whole population.

- `control`: sensing (`sensed_sides`, `senses`), the controllers' maths (`mlp`, `sines`,
  `distributed_mlp`), the sides-to-controls map and the strain-rate term (`controls`, `rest_rate`,
  `drive`, `beam_drive`, `springs`), the divergence check (`any_warning`), a controller's
  perturbations (`sensor_noise`, `delay_line`);
- `floor`: the centre floor on flat ground (`floor_before`, `floor_after`; the floor rule's one
  home, `_contact`) and on a terrain (`terrain_at`, `floor_before_terrain`, `floor_after_terrain`);
- `beam`: Voxelyze's beam (`beam`, `bond_frame_switch`);
- `loop`: `run`, the whole evaluation with no Python between MuJoCo's steps.

They are the framework's overhead over MuJoCo's own stepping. Each individual's arithmetic is an
explicit loop in a fixed order (no BLAS, no fast-math), so its result never depends on the
population size or its place in the population. Compiled on first use and cached (numba's cache,
next to these files). numba checks a cached function against its own file only, and `run` and
`beam` compile in kernels of other files: so the caches of every kernel here are dropped together
whenever any of these files changes (`fresh_caches`, at import).
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

from vsr_mj.physics.kernels import beam as _beam_module
from vsr_mj.physics.kernels import control as _control_module
from vsr_mj.physics.kernels import floor as _floor_module
from vsr_mj.physics.kernels import loop as _loop_module
from vsr_mj.physics.kernels.beam import beam, bond_frame_switch
from vsr_mj.physics.kernels.control import (
    any_warning,
    beam_drive,
    clip,
    controls,
    delay_line,
    distributed_mlp,
    drive,
    mlp,
    rest_rate,
    sensed_sides,
    senses,
    sensor_noise,
    sines,
    springs,
)
from vsr_mj.physics.kernels.floor import (
    FLOOR_AT_REST,
    FLOOR_FREE,
    FLOOR_SLIDING,
    FLOOR_STUCK,
    floor_after,
    floor_after_terrain,
    floor_before,
    floor_before_terrain,
    terrain_at,
)
from vsr_mj.physics.kernels.loop import DEPTH_COMMANDED, DEPTH_MEASURED, DEPTH_REST, MLP, SINES, run

log = logging.getLogger(__name__)

MODULES = (_control_module, _floor_module, _beam_module, _loop_module)
STAMP = "vsr_mj-kernels.sources"  # beside numba's cache files: the digest of the sources they were made from


def sources_digest(folder: Path = Path(__file__).parent) -> str:
    """The digest of every source file of this package (the kernels and how they are compiled)."""
    h = hashlib.sha256()
    for path in sorted(folder.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def dispatchers(modules=MODULES) -> list:
    """Every cached numba function the kernel modules define."""
    out = []
    for m in modules:
        for v in vars(m).values():
            if getattr(v, "__module__", None) == m.__name__ and getattr(v, "_cache", None) is not None and hasattr(v, "py_func"):
                out.append(v)
    return out


def fresh_caches(functions=None, digest: str | None = None) -> int:
    """Drop the cached machine code of `functions` (every kernel) if it was made from other sources.

    The sources' digest is kept in a file beside each cache folder; where it differs from
    `digest` (the current sources'), every function's cache index is emptied (numba then
    compiles afresh, and caches again) and the new digest written.

    Returns:
        how many functions' caches were dropped.
    """
    functions = dispatchers() if functions is None else functions
    digest = sources_digest() if digest is None else digest
    dropped = 0
    folders: dict[Path, list] = {}
    for f in functions:
        folders.setdefault(Path(f._cache.cache_path), []).append(f)
    for folder, fs in folders.items():
        stamp = folder / STAMP
        try:
            if stamp.read_text(encoding="ascii") == digest:
                continue
        except (OSError, UnicodeDecodeError):
            pass
        for f in fs:
            f._cache.flush()
            dropped += 1
        try:
            folder.mkdir(parents=True, exist_ok=True)
            stamp.write_text(digest, encoding="ascii")
        except OSError as e:  # a read-only install: numba falls back to its user-wide cache
            log.debug("kernels: cannot write %s (%s)", stamp, e)
    return dropped


fresh_caches()

__all__ = [
    "DEPTH_COMMANDED",
    "DEPTH_MEASURED",
    "DEPTH_REST",
    "FLOOR_AT_REST",
    "FLOOR_FREE",
    "FLOOR_SLIDING",
    "FLOOR_STUCK",
    "MLP",
    "SINES",
    "any_warning",
    "beam",
    "beam_drive",
    "bond_frame_switch",
    "clip",
    "controls",
    "delay_line",
    "distributed_mlp",
    "drive",
    "floor_after",
    "floor_after_terrain",
    "floor_before",
    "floor_before_terrain",
    "mlp",
    "rest_rate",
    "run",
    "sensed_sides",
    "senses",
    "sensor_noise",
    "sines",
    "springs",
    "terrain_at",
]
