"""Bodies: morphologies, bodies from a genome, the MJCF robot, Voxelyze files.

`morphology_of(cfg.morph)` is the one way a `morph` config becomes a `Morphology`: its `layers`,
its `voxels`, or the body of its `vxa` file.
"""

from __future__ import annotations

from vsr_mj.body import morphology, vxa
from vsr_mj.config import MorphologyError


def morphology_of(cfg) -> morphology.Morphology:
    """The morphology of a `morph` config node: exactly one of `layers`, `voxels` and `vxa`.

    Raises:
        MorphologyError: naming the keys where more than one is given.
        ConfigError: a `vxa` file that cannot be read (one line naming it; `vsr_mj.body.vxa.read`).
    """
    path = cfg.get("vxa")
    if path is None:
        return morphology.from_config(cfg)
    given = [k for k in ("layers", "voxels") if cfg.get(k) is not None]
    if given:
        raise MorphologyError(
            f"morph: give exactly one of morph.layers, morph.voxels and morph.vxa (morphology {cfg.get('name')!r} has vxa and {given[0]})"
        )
    body = vxa.read(str(path))
    return morphology.from_voxels(body.voxels.tolist(), name=cfg.get("name") or body.path.stem, key=f"{path}")
