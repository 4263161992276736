"""`python -m vsr_mj.main [overrides]`: one evolutionary run (Algorithm 1), or a sweep with -m.

Run records go to the Hydra run folder (`outputs/<morph>-<env>-<controller>/seed<seed>` by
default; `hydra.run.dir=...` to choose): config.yaml, history.csv, checkpoint.json (every
generation), best.json, trajectories.npz, validation.json (uneven) and, last, result.json. A run
killed at any moment restarts from its last complete generation with the same command plus
`resume=true`, and ends exactly as an uninterrupted run would.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
import time
from pathlib import Path

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from vsr_mj import config, records
from vsr_mj.cli import EXIT_CONFIG, user_errors
from vsr_mj.config import ConfigError

config.register()
log = logging.getLogger("vsr_mj")

CHECKPOINT_VERSION = 1


def fingerprint(cfg: DictConfig) -> dict:
    """The resolved config without the keys that do not change results (`records.VOLATILE`)."""
    return records.fingerprint(OmegaConf.to_container(cfg, resolve=True))


def _digest(d: dict) -> str:
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def _differences(a, b, prefix="") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _differences(a.get(k, "<absent>"), b.get(k, "<absent>"), f"{prefix}{k}.")
        return out
    return [] if a == b else [f"{prefix[:-1]} ({a!r} in the checkpoint, {b!r} now)"]


def default_nthread(cfg: DictConfig) -> int:
    """Batch threads: `sim.nthread` if set, else the cores given to this job.

    The cores given to a job: its Slurm allocation (SLURM_CPUS_PER_TASK, which
    `hydra/launcher=submitit_slurm` sets from `hydra.launcher.cpus_per_task`); under
    `hydra/launcher=joblib`, this machine's usable cores divided by `n_jobs` (all cores by
    default, so one thread per job); under `submitit_local`, which starts every job at once,
    `hydra.launcher.cpus_per_task` or 1; otherwise all usable cores.
    """
    from vsr_mj.evaluator import usable_cores

    if cfg.sim.nthread:
        return int(cfg.sim.nthread)
    cores = usable_cores()
    slurm = os.environ.get("SLURM_CPUS_PER_TASK")
    if slurm and slurm.isdigit():
        return max(1, min(int(slurm), cores))
    try:
        from hydra.core.hydra_config import HydraConfig

        launcher = HydraConfig.get().launcher
        target = str(launcher.get("_target_", ""))
    except ValueError:  # no Hydra app running (a library call)
        return cores
    if "joblib" in target:
        n_jobs = int(launcher.get("n_jobs", -1))
        n_jobs = cores if n_jobs <= 0 else min(n_jobs, cores)
        return max(1, cores // n_jobs)
    if "submitit" in target and "Local" in target:
        return max(1, min(int(launcher.get("cpus_per_task") or 1), cores))
    return cores


class Progress:
    """One status line per generation on stderr: generation, best, evaluations/s, time left."""

    def __init__(self, total: int, quiet: bool, label: str):
        self.total, self.quiet, self.label = total, quiet, label
        self.tty = sys.stderr.isatty()
        self.every = 1 if self.tty else max(1, total // 20)

    def update(self, gen: int, best: float, evals_per_s: float, left_s: float) -> None:
        if self.quiet or not (self.tty or gen % self.every == 0 or gen == self.total):
            return
        width = 24
        done = int(width * gen / max(self.total, 1))
        bar = "#" * done + "." * (width - done)
        line = f"{self.label} [{bar}] gen {gen}/{self.total}  best {best:.1f} mm  {evals_per_s:.1f} evals/s  left {_duration(left_s)}"
        end = "\r" if self.tty and gen < self.total else "\n"
        print(line, end=end, file=sys.stderr, flush=True)


def _duration(s: float) -> str:
    if not np.isfinite(s):
        return "?"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{sec:02d}s"


class RunDiverged(RuntimeError):
    """Every evaluation of a run diverged: its records are complete but hold no result."""


EXIT_DIVERGED = 3


def _load_checkpoint(out: Path, fp: dict) -> dict:
    """The checkpoint in `out`, if it has the expected keys and was written by this config."""
    path = out / records.CHECKPOINT
    try:
        ck = records.read_json(path)
    except records.RecordError as e:
        raise ConfigError(f"corrupt checkpoint: {e}; delete it to start over") from None
    needed = {"version", "fingerprint", "generation", "rng", "theta", "fitness", "age", "evaluations", "simulations", "history"}
    if not isinstance(ck, dict) or not needed <= set(ck):
        missing = sorted(needed - set(ck)) if isinstance(ck, dict) else ["everything: it is not a JSON object"]
        raise ConfigError(f"corrupt checkpoint: {path} lacks {missing}; delete it to start over")
    if ck["version"] != CHECKPOINT_VERSION:
        raise ConfigError(f"{path}: checkpoint version {ck['version']!r}, this vsr_mj writes {CHECKPOINT_VERSION}")
    if ck["fingerprint"] != fp:
        diffs = _differences(ck["fingerprint"], fp) if isinstance(ck["fingerprint"], dict) else ["fingerprint (not a config)"]
        raise ConfigError(
            f"{path} was written by another config; it differs in: {'; '.join(diffs[:5])}"
            f"{' ...' if len(diffs) > 5 else ''}. Use the same overrides, or another hydra.run.dir"
        )
    return ck


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _restore(path: Path, ck: dict, cfg: DictConfig, ctrl) -> tuple:
    """(rng, population, history) from a checkpoint, every field checked against the config.

    Raises:
        ConfigError: naming the file and the field that is of the wrong shape or impossible.
    """
    from vsr_mj.evolution import Population

    def bad(field: str, why: str) -> ConfigError:
        return ConfigError(f"corrupt checkpoint: {path}: field {field}: {why}; delete it to start over")

    n_pop, n_params, gen = cfg.ea.n_pop, ctrl.n_params, ck["generation"]
    if not _is_int(gen) or not 0 <= gen <= cfg.ea.n_gen:
        raise bad("generation", f"must be an integer in [0, ea.n_gen = {cfg.ea.n_gen}], got {gen!r}")
    theta = ck["theta"]
    if not (isinstance(theta, list) and len(theta) == n_pop and all(isinstance(t, list) and len(t) == n_params for t in theta)):
        raise bad("theta", f"must be {n_pop} lists (ea.n_pop) of {n_params} numbers (|theta| of {ctrl.describe()})")
    for i, t in enumerate(theta):
        for j, v in enumerate(t):
            if not config.is_finite_number(v):
                raise bad(f"theta[{i}][{j}]", f"must be a finite number, got {v!r}")
    theta = np.array(theta, dtype=np.float64)
    lo, hi = ctrl.bounds()
    outside = np.argwhere((theta < lo) | (theta > hi))
    if len(outside):
        i, j = outside[0]
        raise bad(f"theta[{i}][{j}]", f"{theta[i, j]!r} is outside the controller's bounds [{lo[j]}, {hi[j]}]")
    fitness, age = ck["fitness"], ck["age"]
    if not (isinstance(fitness, list) and len(fitness) == n_pop):
        raise bad("fitness", f"must be a list of {n_pop} numbers (null: diverged)")
    for i, v in enumerate(fitness):
        if v is not None and not config.is_finite_number(v):
            raise bad(f"fitness[{i}]", f"must be a finite number or null, got {v!r}")
    if not (isinstance(age, list) and len(age) == n_pop and all(_is_int(a) and 0 <= a <= gen for a in age)):
        raise bad("age", f"must be a list of {n_pop} integers in [0, generation = {gen}]")
    evaluations, simulations = ck["evaluations"], ck["simulations"]
    for field, v in (("evaluations", evaluations), ("simulations", simulations)):
        if not _is_int(v) or v < 0:
            raise bad(field, f"must be an integer >= 0, got {v!r}")
    if simulations > evaluations:
        raise bad("simulations", f"{simulations} simulations is more than {evaluations} evaluations")
    rng = np.random.default_rng(0)
    try:
        if not isinstance(ck["rng"], dict) or ck["rng"].get("bit_generator") != type(rng.bit_generator).__name__:
            raise ValueError(f"not a {type(rng.bit_generator).__name__} state")
        rng.bit_generator.state = ck["rng"]
    except (ValueError, TypeError, KeyError) as e:
        raise bad("rng", f"not a random generator state ({e})") from None
    history = ck["history"]
    if not (isinstance(history, list) and len(history) == gen + 1):
        raise bad("history", f"must hold one row per generation 0..{gen}, got {len(history) if isinstance(history, list) else history!r}")
    for i, row in enumerate(history):
        if not isinstance(row, dict) or set(row) != set(records.HISTORY_COLUMNS):
            raise bad(f"history[{i}]", f"must have exactly the keys {records.HISTORY_COLUMNS}")
        for k in records.HISTORY_COLUMNS:
            v = row[k]
            if k in records.HISTORY_INTS:
                if not _is_int(v) or v < 0:
                    raise bad(f"history[{i}].{k}", f"must be an integer >= 0, got {v!r}")
            elif v is None and k in ("best_fitness_mm", "median_fitness_mm"):
                row[k] = -np.inf  # written as null: every individual had diverged
            elif not config.is_finite_number(v):
                raise bad(f"history[{i}].{k}", f"must be a finite number, got {v!r}")
        if row["generation"] != i:
            raise bad(f"history[{i}].generation", f"must be {i}, got {row['generation']}")
    if history[-1]["evaluations"] != evaluations or history[-1]["simulations"] != simulations:
        raise bad("history", f"its last row counts {history[-1]['evaluations']} evaluations, the checkpoint {evaluations}")
    pop = Population(theta, records.floats(fitness), np.array(age, dtype=np.int64))
    return rng, pop, history


def run(cfg: DictConfig, out: Path, extra: dict[str, str] | None = None) -> records.Result:
    """Run (or resume) one evolutionary run into folder `out`; return the result record.

    Every config value is checked first; then `out` is locked (`records.FolderLock`: a second
    process on the same folder is refused) and `extra` (relative path -> text, the CLI's
    `.hydra/` files) is written, and only then anything else.

    Raises:
        ConfigError: a bad value, a busy folder, a finished run, a bad checkpoint.
        RunDiverged: every evaluation diverged (after writing the records).
    """
    config.validate_main(cfg)
    out = Path(out)
    created = not out.exists()
    try:
        with records.FolderLock(out) as lock:
            if lock.stale:
                log.warning("%s: took over the lock left by a process that no longer runs (%s)", out, lock.stale)
            return _run_locked(cfg, out, extra or {})
    except (ConfigError, records.RecordError):
        if created and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # refused before the first write: leave no empty folder either
        raise


def _run_locked(cfg: DictConfig, out: Path, extra: dict[str, str]) -> records.Result:
    from vsr_mj.build import build
    from vsr_mj.evaluator import MUJOCO_WARNINGS
    from vsr_mj.evolution import AFPO

    fp = fingerprint(cfg)
    label = f"{cfg.morph.name}-{cfg.env.name}-{cfg.controller.name} seed {cfg.seed}"
    if (out / records.RESULT).exists():
        if not cfg.resume:
            raise ConfigError(f"{out} already holds a finished run; choose another hydra.run.dir (or resume=true to report it)")
        _load_checkpoint(out, fp)
        result = records.Result.read(out / records.RESULT)
        log.info("%s: already finished: %s", label, result.summary)
        if result.status == "diverged":
            raise RunDiverged(result.summary)
        return result
    has_checkpoint = (out / records.CHECKPOINT).exists()
    if has_checkpoint and not cfg.resume:
        raise ConfigError(f"{out} holds a checkpoint of an unfinished run; add resume=true to continue it, or choose another hydra.run.dir")
    ck = _load_checkpoint(out, fp) if has_checkpoint else None
    nthread = default_nthread(cfg)
    parts = build(cfg, capacity=cfg.ea.n_pop + 1, nthread=nthread)
    ctrl, evaluator = parts.controller, parts.evaluator
    restored = _restore(out / records.CHECKPOINT, ck, cfg, ctrl) if ck is not None else None
    for name, text in extra.items():  # everything checked: the first write
        records.write_text(out / name, text)
    g_evo = parts.gravity[parts.evolution]

    def evaluate(theta):
        ev = evaluator.evaluate(theta, g_evo)
        return ev.fitness_mm, ev.diverged

    ea = AFPO(ctrl.n_params, cfg.ea.n_pop, cfg.ea.p_mut, cfg.ea.sigma_mut, ctrl.bounds(), ctrl.random, evaluate)
    records.write_text(out / records.CONFIG, OmegaConf.to_yaml(recorded_config(cfg)))
    rng = np.random.default_rng(cfg.seed)
    if ck is None:
        log.info("%s: %s, |theta| = %d, %d Batch threads, into %s", label, ctrl.describe(), ctrl.n_params, evaluator.nthread, out)
        t0 = time.perf_counter()
        pop, stats = ea.initialise(rng)
        history = [dict(vars(stats), wall_s=time.perf_counter() - t0)]
        _checkpoint(out, fp, 0, rng, pop, history, ea)
        wall_before, start_gen = history[-1]["wall_s"], 1
    else:
        rng, pop, history = restored
        ea.evaluations, ea.simulations = ck["evaluations"], ck["simulations"]
        wall_before, start_gen = history[-1]["wall_s"], ck["generation"] + 1
        log.info("%s: resuming after generation %d from %s", label, ck["generation"], out / records.CHECKPOINT)
    progress = Progress(cfg.ea.n_gen, cfg.quiet, label)
    t0 = time.perf_counter()
    evals_at_start = ea.evaluations
    for gen in range(start_gen, cfg.ea.n_gen + 1):
        pop, stats = ea.step(pop, gen, rng)
        elapsed = time.perf_counter() - t0
        history.append(dict(vars(stats), wall_s=wall_before + elapsed))
        _checkpoint(out, fp, gen, rng, pop, history, ea)
        rate = (ea.evaluations - evals_at_start) / max(elapsed, 1e-9)
        left = elapsed / (gen - start_gen + 1) * (cfg.ea.n_gen - gen)
        progress.update(gen, stats.best_fitness_mm, rate, left)
    try:
        return _finish(cfg, out, parts, ea, pop, rng, history, label)
    finally:
        MUJOCO_WARNINGS.flush()


def _checkpoint(out, fp, gen, rng, pop, history, ea) -> None:
    records.write_csv(out / records.HISTORY, records.HISTORY_COLUMNS, history)
    records.write_json(
        out / records.CHECKPOINT,
        {
            "version": CHECKPOINT_VERSION,
            "fingerprint": fp,
            "generation": gen,
            "rng": rng.bit_generator.state,
            "theta": pop.theta,
            "fitness": pop.fitness,
            "age": pop.age,
            "evaluations": ea.evaluations,
            "simulations": ea.simulations,
            "history": history,
        },
    )


def _finish(cfg, out, parts, ea, pop, rng, history, label) -> records.Result:
    b = ea.best(pop, rng)
    theta = pop.theta[b : b + 1]
    fitness, age = float(pop.fitness[b]), int(pop.age[b])
    ev = parts.evaluator
    trajectories, validation = {}, {}
    replay = ev.evaluate(theta, parts.gravity[parts.evolution], record_com=cfg.record_trajectories)
    if not (replay.fitness_mm[0] == fitness or (np.isinf(fitness) and replay.diverged[0])):
        log.warning("replaying the best gave %r mm, not its recorded %r mm", replay.fitness_mm[0], fitness)
    if replay.com is not None:
        trajectories[f"com_{parts.evolution}"] = replay.com[0]
    for name in parts.validation:
        v = parts.evaluator_for(name).evaluate(theta, parts.gravity[name], record_com=cfg.record_trajectories)
        d = float(v.fitness_mm[0])
        validation[name] = {"distance_mm": d, "rho": d / fitness if fitness not in (0.0,) and np.isfinite(fitness) else None}
        if v.com is not None:
            trajectories[f"com_{name}"] = v.com[0]
    if trajectories:
        records.write_npz(out / records.TRAJECTORIES, **trajectories)
    if parts.validation:
        records.write_json(out / records.VALIDATION, {"fitness_mm": fitness, "scenarios": validation})
    resolved = recorded_config(cfg)
    records.Best(
        controller=cfg.controller.name,
        cls=cfg.controller.cls,
        morph={"name": cfg.morph.name, "voxels": parts.robot.morph.voxels},
        n_params=parts.controller.n_params,
        theta=theta[0],
        fitness_mm=fitness,
        age=age,
        generation=cfg.ea.n_gen,
        seed=cfg.seed,
        evolution_scenario=parts.evolution,
        config=resolved,
    ).write(out / records.BEST)
    wall = history[-1]["wall_s"]
    diverged = sum(h["diverged"] for h in history)
    val = "".join(
        f"; {k} {v['distance_mm']:.1f} mm (rho {v['rho']:.2f})" if v["rho"] is not None else f"; {k} {v['distance_mm']:.1f} mm"
        for k, v in validation.items()
    )
    summary = (
        f"{label}: best {fitness:.1f} mm (age {age}) after {cfg.ea.n_gen} generations, "
        f"{ea.evaluations} evaluations ({ea.simulations} simulated, {diverged} diverged) in {_duration(wall)}{val}"
    )
    status = "complete" if np.isfinite(fitness) else "diverged"
    if status == "diverged":
        summary = f"{label}: every one of the {ea.evaluations} evaluations diverged: no result (try a smaller sim.timestep_s)"
    result = records.Result(
        status=status,
        summary=summary,
        fitness_mm=fitness,
        age=age,
        validation=validation,
        evaluations=ea.evaluations,
        simulations=ea.simulations,
        diverged=diverged,
        wall_s=wall,
        fingerprint=_digest(fingerprint(cfg)),
    )
    result.write(out / records.RESULT)
    if status == "diverged":
        raise RunDiverged(summary)
    log.info("%s", summary)
    _render(cfg, out, parts, replay)
    return result


def recorded_config(cfg: DictConfig) -> dict:
    """The resolved config as the run records hold it: without `resume`, how it was started."""
    d = OmegaConf.to_container(cfg, resolve=True)
    d.pop("resume", None)
    return d


def _render(cfg, out: Path, parts, replay) -> None:
    """The end-of-run plot and (with render.video=true) video and strip; failures only warn."""
    from vsr_mj import gl, render

    try:
        if cfg.render.video:  # replays the best: video, strip and plot
            done = render.render_run(out, width=cfg.render.width, height=cfg.render.height, fps=cfg.render.fps)
            log.info("rendered %s", ", ".join(str(p) for p in done.values()))
        elif cfg.render.plot and replay.com is not None:
            dt = parts.robot.control_period_s
            render.write_trajectory_plot(replay.com[0], dt, out / "trajectory.png", title=f"{cfg.morph.name}, {parts.evolution}")
    except (gl.RenderBackendError, ConfigError) as e:
        log.warning("rendering skipped (the run's records are complete): %s", e)


def _hydra_files(cfg: DictConfig, hc) -> dict[str, str]:
    """What Hydra writes into `.hydra/` (config.yaml `output_subdir: null` leaves that to us, so
    that nothing is written into a folder before its lock is held)."""
    return {
        ".hydra/config.yaml": OmegaConf.to_yaml(cfg),
        ".hydra/hydra.yaml": OmegaConf.to_yaml({"hydra": hc}),
        ".hydra/overrides.yaml": OmegaConf.to_yaml(list(hc.overrides.task)),
    }


@hydra.main(version_base="1.3", config_path="pkg://vsr_mj.conf", config_name="config")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from vsr_mj import sweep

    hc = HydraConfig.get()
    out = Path(hc.runtime.output_dir)
    if hc.mode != RunMode.MULTIRUN:
        with user_errors("vsr_mj.main"):
            try:
                run(cfg, out, _hydra_files(cfg, hc))
            except RunDiverged as e:
                print(f"vsr_mj.main: error: {e}", file=sys.stderr, flush=True)
                raise SystemExit(EXIT_DIVERGED) from None
        return
    # A sweep job: any failure fails this job alone; the sweep reports it at its end.
    try:
        run(cfg, out, _hydra_files(cfg, hc))
    except (ConfigError, records.RecordError) as e:
        sweep.job_failed(hc, EXIT_CONFIG, str(e))
    except RunDiverged as e:
        sweep.job_failed(hc, EXIT_DIVERGED, str(e))
    except Exception as e:  # a bug: its traceback goes to the job's log
        log.exception("job %s failed", hc.job.num)
        sweep.job_failed(hc, 1, f"{type(e).__name__}: {e}")


if __name__ == "__main__":
    main()
