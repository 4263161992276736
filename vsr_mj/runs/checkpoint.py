"""checkpoint.json: a run's state after its last complete generation, written every generation, read to resume."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, cast

import numpy as np

from vsr_mj.config import ConfigError, is_finite_number, is_integer
from vsr_mj.search.evolution import Population
from vsr_mj.system import records

CHECKPOINT_VERSION = 1


@dataclasses.dataclass
class Checkpoint:
    """checkpoint.json's fields, in the file's order: the record is declared here, once.

    Attributes:
        version: `CHECKPOINT_VERSION` of the vsr_mj that wrote it.
        fingerprint: the config without its volatile keys (`records.fingerprint`).
        generation: the last complete generation, in [0, ea.n_gen].
        rng: the EA's random generator state (`bit_generator.state`) after that generation.
        theta: (n_pop, n_params) the population's parameters.
        fitness: (n_pop,) fitness (mm); None (-inf in memory) where diverged.
        age: (n_pop,) ages (generations).
        evaluations, simulations: the EA's counts so far.
        history: one row per generation 0..generation, history.csv's columns.
        optimiser: what else the optimiser needs to go on (`ea=cmaes`: `vsr_mj.search.cmaes.CMAES.state`);
            absent for AFPO, whose state is the population and the generator.
    """

    version: int
    fingerprint: dict
    generation: int
    rng: dict
    theta: Any
    fitness: Any
    age: Any
    evaluations: int
    simulations: int
    history: list
    optimiser: dict | None = None

    @classmethod
    def now(cls, fingerprint: dict, generation: int, rng: np.random.Generator, pop: Population, history: list, ea) -> Checkpoint:
        """The state of a run after `generation`."""
        return cls(
            CHECKPOINT_VERSION,
            fingerprint,
            generation,
            cast(dict, rng.bit_generator.state),  # a dict (typed Mapping); the field's type is read back as "dict"
            pop.theta,
            pop.fitness,
            pop.age,
            ea.evaluations,
            ea.simulations,
            history,
            getattr(ea, "state", None) or None,
        )

    def write(self, path: Path) -> Path:
        """Write the record to `path` atomically (`records.write_json`)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if fields["optimiser"] is None:
            del fields["optimiser"]  # AFPO's checkpoints as before
        return records.write_json(path, fields)

    def restore(self, path: Path, cfg, controller) -> tuple[np.random.Generator, Population, list[dict]]:
        """(rng, population, history) from this checkpoint, every field checked against the config.

        Args:
            path: the file it was read from (for the messages).
            cfg: the run's config (`ea.n_pop`, `ea.n_gen`).
            controller: what the run searches (`vsr_mj.search.problems`: |theta| and its bounds).

        Raises:
            ConfigError: naming the file and the field that is of the wrong shape or impossible.
        """

        def bad(field: str, why: str) -> ConfigError:
            return ConfigError(f"corrupt checkpoint: {path}: field {field}: {why}; delete it to start over")

        n_pop, n_params, gen = cfg.ea.n_pop, controller.n_params, self.generation
        if not is_integer(gen) or not 0 <= gen <= cfg.ea.n_gen:
            raise bad("generation", f"must be an integer in [0, ea.n_gen = {cfg.ea.n_gen}], got {gen!r}")
        theta = self.theta
        if not (isinstance(theta, list) and len(theta) == n_pop and all(isinstance(t, list) and len(t) == n_params for t in theta)):
            raise bad("theta", f"must be {n_pop} lists (ea.n_pop) of {n_params} numbers (|theta| of {controller.describe()})")
        for i, t in enumerate(theta):
            for j, v in enumerate(t):
                if not is_finite_number(v):
                    raise bad(f"theta[{i}][{j}]", f"must be a finite number, got {v!r}")
        theta = np.array(theta, dtype=np.float64)
        lo, hi = controller.bounds()
        outside = np.argwhere((theta < lo) | (theta > hi))
        if len(outside):
            i, j = outside[0]
            raise bad(f"theta[{i}][{j}]", f"{theta[i, j]!r} is outside the controller's bounds [{lo[j]}, {hi[j]}]")
        fitness, age = self.fitness, self.age
        if not (isinstance(fitness, list) and len(fitness) == n_pop):
            raise bad("fitness", f"must be a list of {n_pop} numbers (null: diverged)")
        for i, v in enumerate(fitness):
            if v is not None and not (is_finite_number(v) and abs(v) <= records.MAX_DISTANCE_MM):
                raise bad(f"fitness[{i}]", f"must be a distance of at most {records.MAX_DISTANCE_MM:g} mm or null, got {v!r}")
        if not (isinstance(age, list) and len(age) == n_pop and all(is_integer(a) and 0 <= a <= gen for a in age)):
            raise bad("age", f"must be a list of {n_pop} integers in [0, generation = {gen}]")
        evaluations, simulations = self.evaluations, self.simulations
        for field, v in (("evaluations", evaluations), ("simulations", simulations)):
            if not is_integer(v) or v < 0:
                raise bad(field, f"must be an integer >= 0, got {v!r}")
        if simulations > evaluations:
            raise bad("simulations", f"{simulations} simulations is more than {evaluations} evaluations")
        rng = np.random.default_rng(0)
        try:
            if not isinstance(self.rng, dict) or self.rng.get("bit_generator") != type(rng.bit_generator).__name__:
                raise ValueError(f"not a {type(rng.bit_generator).__name__} state")
            rng.bit_generator.state = self.rng
        except (ValueError, TypeError, KeyError) as e:
            raise bad("rng", f"not a random generator state ({e})") from None
        history = self.history
        if not (isinstance(history, list) and len(history) == gen + 1):
            raise bad(
                "history", f"must hold one row per generation 0..{gen}, got {len(history) if isinstance(history, list) else history!r}"
            )
        for i, row in enumerate(history):
            if not isinstance(row, dict) or set(row) != set(records.HISTORY_COLUMNS):
                raise bad(f"history[{i}]", f"must have exactly the keys {records.HISTORY_COLUMNS}")
            for k in records.HISTORY_COLUMNS:
                v = row[k]
                if k in records.HISTORY_INTS:
                    if not is_integer(v) or v < 0:
                        raise bad(f"history[{i}].{k}", f"must be an integer >= 0, got {v!r}")
                elif v is None and k in ("best_fitness_mm", "median_fitness_mm"):
                    row[k] = -np.inf  # written as null: every individual had diverged
                elif not is_finite_number(v):
                    raise bad(f"history[{i}].{k}", f"must be a finite number, got {v!r}")
            if row["generation"] != i:
                raise bad(f"history[{i}].generation", f"must be {i}, got {row['generation']}")
        if history[-1]["evaluations"] != evaluations or history[-1]["simulations"] != simulations:
            raise bad("history", f"its last row counts {history[-1]['evaluations']} evaluations, the checkpoint {evaluations}")
        pop = Population(theta, records.floats(fitness), np.array(age, dtype=np.int64))
        return rng, pop, history


FIELDS = tuple(f.name for f in dataclasses.fields(Checkpoint))
OPTIONAL = ("optimiser",)


def size_limit(fingerprint: dict) -> int:
    """The most bytes a checkpoint of this config can hold: the records' limit, or more for a long run.

    A checkpoint grows with its generations (history rows, and CMA-ES's losses, n_pop + 1 per
    generation): past about 124,000 CMA-ES generations of n_pop 30 it outgrows the 64 MiB records'
    limit, and the run's own resume would refuse it. The bound follows the config's budget (a
    user's own, not the file's), at a generous 64 bytes per number and 1 KiB per history row.
    """
    ea = fingerprint.get("ea", {}) if isinstance(fingerprint, dict) else {}
    try:
        n_gen, n_pop = int(ea.get("n_gen", 0)), int(ea.get("n_pop", 0))
    except (TypeError, ValueError):
        return records.MAX_TEXT_BYTES
    n_gen, n_pop = min(max(n_gen, 0), 10**7), min(max(n_pop, 0), 10**6)
    return max(records.MAX_TEXT_BYTES, (n_gen + 1) * ((n_pop + 1) * 64 + 1024))


def read(path: Path, fingerprint: dict) -> Checkpoint:
    """The checkpoint at `path`, if it has every field and was written by this vsr_mj and this config.

    Its fields' values are checked later, against the controller (`Checkpoint.restore`): this
    check needs no model, so a checkpoint of another run is refused before one is built.

    Args:
        path: the checkpoint.json of a run folder.
        fingerprint: the run's config without its volatile keys (`records.fingerprint(cfg)`).

    Raises:
        ConfigError: corrupt, incomplete, of another version, or of another config (naming
            the keys that differ).
    """
    try:
        ck = records.read_json(path, size_limit(fingerprint))
    except records.RecordError as e:
        raise ConfigError(f"corrupt checkpoint: {e}; delete it to start over") from None
    needed = set(FIELDS) - set(OPTIONAL)
    if not isinstance(ck, dict) or not needed <= set(ck):
        missing = sorted(needed - set(ck)) if isinstance(ck, dict) else ["everything: it is not a JSON object"]
        raise ConfigError(f"corrupt checkpoint: {path} lacks {missing}; delete it to start over")
    if ck["version"] != CHECKPOINT_VERSION:
        raise ConfigError(f"{path}: checkpoint version {ck['version']!r}, this vsr_mj writes {CHECKPOINT_VERSION}")
    if ck["fingerprint"] != fingerprint:
        diffs = _differences(ck["fingerprint"], fingerprint) if isinstance(ck["fingerprint"], dict) else ["fingerprint (not a config)"]
        raise ConfigError(
            f"{path} was written by another config; it differs in: {'; '.join(diffs[:5])}"
            f"{' ...' if len(diffs) > 5 else ''}. Use the same overrides, or another hydra.run.dir (a sweep: hydra.sweep.dir)"
        )
    return Checkpoint(**{k: ck[k] for k in FIELDS if k in ck})


def _differences(a, b, prefix="") -> list[str]:
    """The dotted keys where nested dicts `a` (the checkpoint's) and `b` (now) differ, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            # a key the fingerprint leaves out stands at its `LEGACY` value (e.g. ea.name afpo)
            missing = records.LEGACY.get(f"{prefix}{k}", "<absent>")
            out += _differences(a.get(k, missing), b.get(k, missing), f"{prefix}{k}.")
        return out
    return [] if a == b else [f"{prefix[:-1]} ({a!r} in the checkpoint, {b!r} now)"]
