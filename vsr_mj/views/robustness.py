"""Is this gait real? A robustness card: an evolved best re-evaluated, in its evolution scenario,
under the fixed set of perturbations of `vsr_mj.evaluation.perturbations` (the timestep halved,
friction, Young's modulus and mass changed, the command acting a step later, noise on each sensor
reading), each a few config overrides derived from the run's own values.

Evolution in a soft-body simulator often finds the simulator's artefacts (a controller that flips
voxels at kHz and moves by the bond damper's impulse moves far less at half the timestep). The
card reports, per perturbation, the distance (mm) and its ratio to the nominal distance.

Verdict (`verdict`), from the ratios r = distance / nominal distance (a ratio that is not finite
fails every test): `robust` where every r >= `ROBUST` (0.5; so of the nominal's sign), `artefact`
where r(dt/2) < `ARTEFACT` (0.25, or of the other sign), else `fragile`.

Also: the dominant actuation frequency (the peak, DC left out, of the summed power spectra of the
voxels' commanded sides over time) and the share of voxel-steps in floor contact: a voxel whose
bottom (centre height - half its commanded side) lies within `CONTACT_SIDES` x s0 of the floor
(0.05 s0 = 0.5 mm: five times the 0.1 mm a 1 kg voxel sinks into the default floor, 2 E s0 =
1e5 N/m, under its own weight, and far below the ~s0 a lifted foot clears).
"""

from __future__ import annotations

import json
import math
import multiprocessing
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from vsr_mj.config import ConfigError, compose
from vsr_mj.controllers import InvalidParameters
from vsr_mj.evaluation.build import Parts, build
from vsr_mj.evaluation.perturbations import PERTURBATIONS, overrides, perturbed
from vsr_mj.system import records

ROBUST = 0.5  # every ratio at least this: robust
ARTEFACT = 0.25  # the dt/2 ratio below this: artefact
CONTACT_SIDES = 0.05  # floor contact: a voxel's bottom within this many rest sides of the floor
CACHE = "robustness.json"  # beside a run's records
COLUMNS = ["morph", "controller", "env", "seed", "verdict", "nominal_mm", "min_ratio", "dt2_ratio", "frequency_hz"]
COLUMNS += ["contact_share", "cpu_s"]
COLUMNS += [f"{name}_mm" for name in PERTURBATIONS]


def verdict(ratios: dict[str, float]) -> tuple[str, float, float]:
    """(`robust`, `artefact` or `fragile`; the smallest ratio; the dt/2 ratio) of the ratios to nominal."""
    values = [float(r) for r in ratios.values()]
    smallest = min(values, key=lambda r: r if math.isfinite(r) else -math.inf)
    dt2 = float(ratios["dt/2"])
    if all(math.isfinite(r) and r >= ROBUST for r in values):
        return "robust", smallest, dt2
    if not (math.isfinite(dt2) and dt2 >= ARTEFACT):
        return "artefact", smallest, dt2
    return "fragile", smallest, dt2


def frequency_hz(sides: np.ndarray, dt: float) -> float:
    """The dominant actuation frequency of (T, n) commanded sides (rows up to the first non-finite one)."""
    ok = np.isfinite(sides).all(axis=1)
    s = sides[: len(ok) if ok.all() else int(np.argmin(ok))]
    if len(s) < 4:
        return math.nan
    power = (np.abs(np.fft.rfft(s - s.mean(axis=0), axis=0)) ** 2).sum(axis=1)
    if not power[1:].any():
        return 0.0  # a constant command
    return float(np.fft.rfftfreq(len(s), dt)[1 + int(np.argmax(power[1:]))])


def contact_share(centres: np.ndarray, sides: np.ndarray, s0: float, ground=None) -> float:
    """The share of voxel-steps in floor contact, from (T + 1, n, 3) centres and (T, n) commanded sides."""
    c = centres[1:]
    floor = np.zeros(c.shape[:-1]) if ground is None else np.asarray(ground.height(c[..., 0], c[..., 1]))
    gap = c[..., 2] - 0.5 * sides - floor
    ok = np.isfinite(gap)
    return float(np.mean(gap[ok] <= CONTACT_SIDES * s0)) if ok.any() else math.nan


def _config(overrides_or_cfg):
    if isinstance(overrides_or_cfg, (list, tuple)):
        return compose(list(overrides_or_cfg))
    return overrides_or_cfg if isinstance(overrides_or_cfg, DictConfig) else OmegaConf.structured(overrides_or_cfg)


def _distances(parts: Parts, theta: np.ndarray) -> np.ndarray:
    return parts.evaluator_for(parts.evolution).evaluate(theta, parts.gravity[parts.evolution]).fitness_mm


def card_many(overrides_or_cfg, thetas, nthread: int | None = None, allowed_controllers: Sequence[str] = ()) -> list[dict]:
    """The cards of several θ of one experiment: one build per perturbation, all θ in one Evaluator."""
    cfg = _config(overrides_or_cfg)
    theta = np.atleast_2d(np.asarray(thetas, dtype=np.float64))
    P = len(theta)
    t0 = time.process_time()
    parts = build(cfg, capacity=P, nthread=nthread, allowed_controllers=allowed_controllers)
    evo = parts.evolution
    ev = parts.evaluator_for(evo).evaluate(theta, parts.gravity[evo], record_voxels=True)
    assert ev.voxels is not None  # recorded, as asked
    nominal = ev.fitness_mm
    dist = {}
    applied = overrides(cfg, parts.controller.uses_sensing)
    for name, lines in applied.items():
        try:
            p_parts = build(perturbed(cfg, lines), capacity=P, nthread=nthread, allowed_controllers=allowed_controllers)
        except ConfigError as e:
            raise ConfigError(f"perturbation {name} ({' '.join(lines)}): {e}") from None
        dist[name] = _distances(p_parts, theta)
    s0, dt = parts.robot.physics.side_m, parts.robot.control_period_s
    cpu = (time.process_time() - t0) / P
    out = []
    for i in range(P):
        nom = float(nominal[i])
        ratios = {n: (float(d[i]) / nom if math.isfinite(nom) and nom != 0 else math.nan) for n, d in dist.items()}
        word, smallest, dt2 = verdict(ratios)
        out.append(
            dict(
                nominal_mm=nom,
                distance_mm={n: float(d[i]) for n, d in dist.items()},
                ratio=ratios,
                verdict=word,
                min_ratio=smallest,
                dt2_ratio=dt2,
                frequency_hz=frequency_hz(ev.voxels["sides"][i], dt),
                contact_share=contact_share(ev.voxels["centres"][i], ev.voxels["sides"][i], s0, parts.robot.terrain),
                overrides=applied,
                cpu_s=cpu,
            )  # fmt: skip
        )
    return out


def card(overrides_or_cfg, theta, nthread: int | None = None) -> dict:
    """The card of one best: `overrides_or_cfg` (a list of Hydra overrides or a composed config) and its θ.

    Returns: nominal_mm; per perturbation distance_mm and ratio (to nominal); verdict, min_ratio,
    dt2_ratio; frequency_hz; contact_share; the overrides applied; cpu_s (CPU seconds per robot).
    """
    return card_many(overrides_or_cfg, [theta], nthread)[0]


# ---------------------------------------------------------------------------- bests from runs and studies
def from_run(run_dir: Path) -> tuple[DictConfig, dict, list[float]]:
    """(the run's config, its cell and seed, its θ) from best.json (`replay.best_config`: never unpickled)."""
    from vsr_mj.views.replay import best_config

    best, cfg = best_config(Path(run_dir))
    try:
        theta = [float(x) for x in best.theta]
    except (TypeError, ValueError):
        raise records.RecordError(f"{Path(run_dir) / records.BEST}: field theta: not a list of numbers") from None
    meta = dict(morph=cfg.morph.name, controller=cfg.controller.name, env=cfg.env.name, seed=best.seed)
    return cfg, meta, theta


ROW_COLUMNS = ("morph", "controller", "env", "seed", "theta")  # what a data row needs (a study's rows have them)


def from_rows(path: Path, seeds: Sequence[int] | None = None, extra: Sequence[str] = ()) -> list[tuple[list[str], dict, list[float]]]:
    """(overrides, cell, seed and recorded fitness, θ) of each row of a data CSV with `ROW_COLUMNS` (a
    study's, `docs/data/paper.csv`, or `paper_protocol.csv`); `extra` overrides go before each row's
    (e.g. `physics=voxelyze_1217` for rows made on that physics)."""
    import csv
    import io

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such data file")
    try:
        reader = csv.DictReader(io.StringIO(records.read_bytes(path, limit=256 << 20).decode("utf-8"), newline=""))
        rows = list(reader)
    except (UnicodeDecodeError, csv.Error) as e:
        raise records.RecordError(f"{path}: not a CSV of bests ({e})") from None
    missing = [c for c in ROW_COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise records.RecordError(f"{path}: no column {missing[0]!r} (a row of bests needs {', '.join(ROW_COLUMNS)})")
    out = []
    for i, r in enumerate(rows):
        try:
            seed, theta = int(r["seed"]), [float(x) for x in json.loads(r["theta"])]
            recorded = float(r["fitness_mm"]) if r.get("fitness_mm") else math.nan
        except (TypeError, ValueError) as e:
            raise records.RecordError(f"{path}: row {i + 1}: key seed/theta/fitness_mm: {str(e).splitlines()[0]}") from None
        if seeds is None or seed in seeds:
            meta = dict(morph=r["morph"], controller=r["controller"], env=r["env"], seed=seed, recorded_mm=recorded)
            out.append(([*extra, f"morph={r['morph']}", f"controller={r['controller']}", f"env={r['env']}"], meta, theta))
    return out


def run_folders(paths: Sequence[Path]) -> list[Path]:
    """Run folders (with best.json) of `paths`: each a run folder, or a sweep holding run folders at any depth."""
    out = []
    for p in map(Path, paths):
        if (p / records.BEST).is_file() or not p.is_dir():
            out.append(p)  # a run (or a missing folder: its card names it)
        else:
            found = sorted(b.parent for b in p.rglob(records.BEST))
            if not found:
                raise ConfigError(f"{p}: no best.json in it or below (not a run folder or a sweep)")
            out += found
    return out


def _mapped(fn, items: list, jobs: int):
    """`fn` of each item in order: in `jobs` spawned processes where there are several of both, else here."""
    if jobs > 1 and len(items) > 1:
        with multiprocessing.get_context("spawn").Pool(min(jobs, len(items))) as pool:
            yield from pool.imap(fn, items)
    else:
        yield from map(fn, items)


def _cell_job(job) -> list[dict]:
    source, thetas, nthread = job
    return card_many(source, thetas, nthread)


def cards(bests: Sequence[tuple], jobs: int = 1, progress=None) -> list[dict]:
    """The cards of (config source, meta, θ) bests: bests of one source (a cell) share one build and one
    Evaluator; `jobs` > 1 runs cells in that many spawned processes. `progress(done, total)` after each cell.
    Each card gets its best's meta; the order is the bests'."""
    cells: dict[str, list[int]] = {}
    for i, (source, _, _) in enumerate(bests):
        cells.setdefault(repr(source), []).append(i)
    work = [(bests[idx[0]][0], [bests[i][2] for i in idx], 1 if jobs > 1 else None) for idx in cells.values()]
    out: list = [None] * len(bests)

    def put(k: int, got: list[dict]) -> None:
        for i, c in zip(list(cells.values())[k], got):
            out[i] = {**bests[i][1], **c}
        if progress is not None:
            progress(k + 1, len(work))

    for k, got in enumerate(_mapped(_cell_job, work, jobs)):
        put(k, got)
    return out


def run_card(run_dir: Path, allowed_controllers: Sequence[str] = ()) -> dict:
    """A run folder's card, cached beside its records as robustness.json (reused while its θ and
    perturbations are the same). A controller class outside vsr_mj is imported only if in `allowed_controllers`."""
    run_dir = Path(run_dir)
    cfg, meta, theta = from_run(run_dir)
    path = run_dir / CACHE
    want = overrides(cfg, uses_sensing=True)  # every perturbation's lines: the applicable ones follow from cfg
    if path.is_file():
        try:
            old = records.read_json(path)
        except records.RecordError:
            old = None
        if isinstance(old, dict) and old.get("theta") == theta and old.get("overrides") == want and isinstance(old.get("card"), dict):
            return _from_json(old["card"])
    try:
        got = {**meta, **card_many(cfg, [theta], allowed_controllers=allowed_controllers)[0]}
    except (ConfigError, InvalidParameters) as e:
        raise ConfigError(f"{run_dir / records.BEST}: {e}") from None
    try:
        records.write_json(path, dict(theta=theta, overrides=want, card=got))
    except OSError:  # a read-only run folder: the card, uncached
        pass
    return got


def _card_or_why(job: tuple[Path, tuple[str, ...]]) -> dict | str:
    run_dir, allowed = job
    try:
        return run_card(run_dir, allowed)
    except (ConfigError, InvalidParameters, records.RecordError, OSError) as e:
        return str(e).splitlines()[0]


def run_cards(
    run_dirs: Sequence[Path], jobs: int = 1, progress=None, errors: list | None = None, allowed_controllers: Sequence[str] = ()
) -> list:
    """`run_card` of each folder, `jobs` folders at a time in spawned processes; `progress(done, total)` after each.

    With `errors` (a list), a folder whose card fails gets None and (folder, why) goes into it; without, the first failure raises.
    """
    run_dirs = list(run_dirs)
    out: list = []

    def put(k: int, got) -> None:
        if isinstance(got, str):
            if errors is None:
                raise ConfigError(got)
            errors.append((run_dirs[k], got))
            got = None
        out.append(got)
        if progress is not None:
            progress(k + 1, len(run_dirs))

    for k, got in enumerate(_mapped(_card_or_why, [(d, tuple(allowed_controllers)) for d in run_dirs], jobs)):
        put(k, got)
    return out


def _from_json(c: dict) -> dict:
    """A cached card, its nulls (non-finite values) back to nan."""

    def num(v):
        return math.nan if v is None else v

    c = {k: num(v) for k, v in c.items()}
    for k in ("distance_mm", "ratio"):
        c[k] = {n: num(v) for n, v in c[k].items()}
    return c


# ---------------------------------------------------------------------------- command line
def row(c: dict) -> dict:
    """A card as a row of `COLUMNS`."""
    return {
        **{k: c[k] for k in COLUMNS if k in c and not k.endswith("_mm")},
        "nominal_mm": float(c["nominal_mm"]),
        **{f"{n}_mm": float(c["distance_mm"].get(n, math.nan)) for n in PERTURBATIONS},  # nan: does not apply
    }


def _eta(started: float, what: str = "cells"):
    def show(done: int, total: int) -> None:
        left = (time.monotonic() - started) / done * (total - done)
        print(f"robustness: {done}/{total} {what}, ETA {left:.0f} s", file=sys.stderr, flush=True)

    return show


def main(argv: Sequence[str] | None = None) -> int:
    """python -m vsr_mj.views.robustness RUN_DIR|SWEEP... | --data ROWS.csv [--seeds 0-4] [--set OVERRIDE]... [--out FILE.csv] [--jobs N]"""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m vsr_mj.views.robustness", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", type=Path, help="run folders (each with best.json), or sweeps holding them")
    ap.add_argument("--data", type=Path, help="a CSV of bests (docs/data/paper.csv, paper_protocol.csv)")
    ap.add_argument(
        "--set", action="append", default=[], metavar="OVERRIDE", help="with --data: an override for every row (physics=voxelyze_1217)"
    )
    ap.add_argument("--seeds", help="only these seeds of --data: FIRST-LAST")
    ap.add_argument("--out", type=Path, help="write the cards as CSV here")
    ap.add_argument("--jobs", type=int, default=1, help="cells in parallel processes")
    ap.add_argument(
        "--allow-controller", action="append", default=[], metavar="CLS", help="import this controller class of a run (not vsr_mj's)"
    )
    a = ap.parse_args(argv)
    try:
        if bool(a.runs) == bool(a.data):
            raise ConfigError("give run folders or --data, not both or neither")
        if a.jobs < 1:
            raise ConfigError(f"--jobs {a.jobs}: at least 1")
        seeds = None
        if a.seeds:
            try:
                lo, _, hi = a.seeds.partition("-")
                seeds = range(int(lo), int(hi or lo) + 1)
            except ValueError:
                raise ConfigError(f"--seeds {a.seeds}: not FIRST-LAST") from None
        if a.set and not a.data:
            raise ConfigError("--set goes with --data (a run folder's config is its own)")
        if a.data:
            got = cards(from_rows(a.data, seeds, a.set), a.jobs, _eta(time.monotonic()))
        else:
            folders = run_folders(a.runs)
            got = run_cards(folders, a.jobs, _eta(time.monotonic(), "runs") if len(folders) > 1 else None, None, a.allow_controller)
    except (ConfigError, InvalidParameters, records.RecordError, OSError) as e:
        print(f"error: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    for c in got:
        print(
            f"{c['morph']}-{c['env']}-{c['controller']} seed {c['seed']}: {c['verdict']}, min ratio {c['min_ratio']:.2f}, "
            f"dt/2 ratio {c['dt2_ratio']:.2f}, {c['frequency_hz']:.1f} Hz, contact {c['contact_share']:.2f}"
        )
    off = [c for c in got if "recorded_mm" in c and math.isfinite(c["recorded_mm"]) and c["nominal_mm"] != c["recorded_mm"]]
    if off:
        print(
            f"robustness: warning: {len(off)} of {len(got)} nominal distances differ from the rows' fitness_mm "
            "(the rows were made on another physics or sim? --set physics=...)",
            file=sys.stderr,
        )
    if a.out:
        records.write_csv(a.out, COLUMNS, [row(c) for c in got])
    return 0


if __name__ == "__main__":
    sys.exit(main())
