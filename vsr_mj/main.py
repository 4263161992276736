"""`python -m vsr_mj.main [overrides]`: one evolutionary run (Algorithm 1), or a sweep with -m.

Run records go to the Hydra run folder (`outputs/<morph>-<env>-<controller>/seed<seed>` by
default; `hydra.run.dir=...` to choose): config.yaml, history.csv, checkpoint.json (every
generation), best.json, trajectories.npz, validation.json (uneven) and, last, result.json. A run
killed at any moment restarts from its last complete generation with the same command plus
`resume=true`, and ends exactly as an uninterrupted run would.
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path
from typing import cast

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from vsr_mj import config
from vsr_mj.config import ConfigError
from vsr_mj.runs import checkpoint, launcher, sweep
from vsr_mj.runs.cli import (
    EXIT_CONFIG,
    EXIT_DIVERGED,
    EXIT_FAILED,
    Progress,
    RunDiverged,
    broken_yaml,
    composed_once,
    duration,
    os_error,
    remove_empty,
    remove_if_made_and_empty,
    shown_config_problem,
    user_errors,
)
from vsr_mj.system import gl, records
from vsr_mj.system.cores import job_threads
from vsr_mj.system.records import fingerprint
from vsr_mj.views import plots

config.register()
launcher.register()
log = logging.getLogger("vsr_mj")


def run(cfg: DictConfig, out: Path, extra: dict[str, str] | None = None) -> records.Result:
    """Run (or resume) one evolutionary run into folder `out`; return the result record.

    Every config value is checked first; then `out` is locked (`records.FolderLock`: a second
    process on the same folder is refused) and `extra` (relative path -> text, the CLI's
    `.hydra/` files) is written, and only then anything else.

    Raises:
        ConfigError: a bad value, a busy folder, a finished run, a bad checkpoint.
        RunDiverged: every evaluation diverged (after writing the records).
    """
    checked = config.check_main(cfg)  # the one check: `build` takes the result as it is
    out = Path(out)
    created = not out.exists()
    try:
        with records.FolderLock(out) as lock:
            if lock.stale:
                log.warning("%s: took over the lock left by a process that no longer runs (%s)", out, lock.stale)
            return _run_locked(checked, out, extra or {})
    except BaseException:  # a refusal, a bug, Ctrl-C
        if created:
            remove_empty(out, out)  # stopped before the first write: leave no empty folder either
        raise


def _run_locked(checked: config.Checked, out: Path, extra: dict[str, str]) -> records.Result:
    """`run` with `out` locked: refuse or resume by what the folder holds, evolve, checkpoint, record."""
    # Imported here, not above: numba and MuJoCo (about 0.25 s of CPU) are for runs, and a sweep's own
    # process, --help or a refused command line never simulates.
    from vsr_mj.physics.simulation import MUJOCO_WARNINGS
    from vsr_mj.search.optimisers import optimiser
    from vsr_mj.search.problems import search

    cfg = checked.cfg
    fp = fingerprint(cfg)
    label = f"{cfg.morph.name}-{cfg.env.name}-{cfg.controller.name} seed {cfg.seed}"
    ck_path = out / records.CHECKPOINT
    if (out / records.RESULT).exists():
        if not cfg.resume:
            raise ConfigError(
                f"{out} already holds a finished run; choose another hydra.run.dir (a sweep: hydra.sweep.dir), or resume=true to report it"
            )
        checkpoint.read(ck_path, fp)
        result = records.Result.read(out / records.RESULT)
        log.info("%s: already finished: %s", label, result.summary)
        _complete_plot(cfg, out)
        if result.status == "diverged":
            raise RunDiverged(result.summary)
        return result
    has_checkpoint = ck_path.exists()
    if has_checkpoint and not cfg.resume:
        raise ConfigError(
            f"{out} holds a checkpoint of an unfinished run; add resume=true to continue it, or choose another hydra.run.dir (a sweep: hydra.sweep.dir)"
        )
    ck = checkpoint.read(ck_path, fp) if has_checkpoint else None
    if ck is None and (foreign := records.not_ours(out)):
        raise ConfigError(
            f"{out} holds {', '.join(foreign)}, which vsr_mj did not write and a new run would replace; "
            "move them, or choose another hydra.run.dir (a sweep: hydra.sweep.dir)"
        )
    nthread = job_threads(cfg)
    problem = search(checked, capacity=cfg.ea.n_pop + 1, nthread=nthread)  # a controller, or a body and its controller
    restored = ck.restore(ck_path, cfg, problem) if ck is not None else None
    ea = optimiser(cfg.ea, problem, problem.fitness)  # refuses what the optimiser cannot take (ea=cmaes ea.sigma0=null)
    for name, text in extra.items():  # everything checked: the first write
        records.write_text(out / name, text)

    if ck is not None and hasattr(ea, "restore"):  # CMA-ES: its state, replayed from the checkpoint
        ea.restore(ck.optimiser, ck.generation, ck_path, run_seed=int(cfg.seed))
    records.write_text(out / records.CONFIG, OmegaConf.to_yaml(recorded_config(cfg)))
    rng = np.random.default_rng(cfg.seed)
    if ck is None:
        if cfg.resume:
            log.warning("%s: resume=true, but %s holds no checkpoint to resume: starting a new run there", label, out)
        log.info(
            "%s: %s, %s, %d Batch threads, into %s",  # describe() gives |theta|
            label,
            cfg.ea.name,
            problem.describe(),
            problem.nthread,
            out,
        )
        t0 = time.perf_counter()
        pop, stats = ea.initialise(rng)
        history = [dict(vars(stats), wall_s=time.perf_counter() - t0)]
        _write_generation(out, checkpoint.Checkpoint.now(fp, 0, rng, pop, history, ea))
        wall_before, start_gen = history[-1]["wall_s"], 1
    else:
        assert restored is not None  # restored from ck, which is not None here
        rng, pop, history = restored
        ea.evaluations, ea.simulations = ck.evaluations, ck.simulations
        wall_before, start_gen = history[-1]["wall_s"], ck.generation + 1
        log.info("%s: resuming after generation %d from %s", label, ck.generation, ck_path)
    progress = Progress(cfg.ea.n_gen, cfg.quiet, label)
    t0 = time.perf_counter()
    evals_at_start = ea.evaluations
    for gen in range(start_gen, cfg.ea.n_gen + 1):
        pop, stats = ea.step(pop, gen, rng)
        elapsed = time.perf_counter() - t0
        history.append(dict(vars(stats), wall_s=wall_before + elapsed))
        _write_generation(out, checkpoint.Checkpoint.now(fp, gen, rng, pop, history, ea))
        rate = (ea.evaluations - evals_at_start) / max(elapsed, 1e-9)
        left = elapsed / (gen - start_gen + 1) * (cfg.ea.n_gen - gen)
        progress.update(gen, stats.best_fitness_mm, rate, left)
    try:
        return _replay_and_record(cfg, out, problem, ea, pop, rng, history, label)
    finally:
        MUJOCO_WARNINGS.flush()


def _write_generation(out: Path, ck: checkpoint.Checkpoint) -> None:
    """history.csv, then checkpoint.json: a run killed between the two resumes from the previous generation."""
    records.write_csv(out / records.HISTORY, records.HISTORY_COLUMNS, ck.history)
    ck.write(out / records.CHECKPOINT)


def _replay_and_record(cfg, out, problem, ea, pop, rng, history, label) -> records.Result:
    """Replay the best on the evolution scenario and every validation case; write the records; render.

    Writes trajectories.npz, validation.json, best.json, then result.json (last: a folder with it
    is finished).

    Raises:
        RunDiverged: every evaluation diverged (after writing the records).
    """
    fp = fingerprint(cfg)  # the run's (an evolved body's config is replaced by the best body's below)
    b = ea.best(pop, rng)
    fitness, age = float(pop.fitness[b]), int(pop.age[b])
    cfg, parts, theta, body = problem.fixed(pop.theta[b], cfg)  # an evolved body: its fixed body, config and theta
    ev = parts.evaluator
    trajectories, validation = {}, {}
    replay = ev.evaluate(theta, parts.gravity[parts.evolution], record_com=cfg.record_trajectories)
    if not problem.nominal:  # `ea.robust`: evolved in perturbed worlds, recorded in the nominal one
        log.info("%s: the best's fitness in its perturbed world %.1f mm, in the nominal one %.1f mm", label, fitness, replay.fitness_mm[0])
        fitness = float(replay.fitness_mm[0])  # WORST_FITNESS where it diverged
    elif not (replay.fitness_mm[0] == fitness or (np.isinf(fitness) and replay.diverged[0])):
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
        body=body,
    ).write(out / records.BEST)
    wall = history[-1]["wall_s"]
    diverged = sum(h["diverged"] for h in history)
    val = "".join(
        f"; {k} {v['distance_mm']:.1f} mm (rho {v['rho']:.2f})" if v["rho"] is not None else f"; {k} {v['distance_mm']:.1f} mm"
        for k, v in validation.items()
    )
    voxels = f" with {body['voxels']} voxels" if body is not None else ""
    summary = (
        f"{label}: best {fitness:.1f} mm{voxels} (age {age}) after {cfg.ea.n_gen} generations, "
        f"{ea.evaluations} evaluations ({ea.simulations} simulated, {diverged} diverged) in {duration(wall)}{val}"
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
        fingerprint=records.digest(fp),
    )
    result.write(out / records.RESULT)
    if status == "diverged":
        raise RunDiverged(summary)
    log.info("%s", summary)
    log.info("%s", reading(cfg, validation))
    _render(cfg, out, parts, replay)
    return result


def recorded_config(cfg: DictConfig) -> dict:
    """The resolved config as the run records hold it: without `resume`, how it was started."""
    d = cast(dict, OmegaConf.to_container(cfg, resolve=True))  # a DictConfig's container is a dict
    d.pop("resume", None)
    return d


def _complete_plot(cfg, out: Path) -> None:
    """A finished run whose trajectory.png was never written (the disk filled after result.json): it is
    drawn now from the recorded trajectory, so that resume=true leaves the records complete."""
    plot = out / "trajectory.png"
    if not cfg.render.plot or plot.exists() or not (out / records.TRAJECTORIES).exists():
        return
    try:
        com = records.read_npz(out / records.TRAJECTORIES).get(f"com_{cfg.env.evolution}")
        if com is not None:
            dt = float(cfg.sim.timestep_s) * int(cfg.sim.substeps)
            plots.write_trajectory_plot(com, dt, plot, title=f"{cfg.morph.name}, {cfg.env.evolution}")
            log.info("%s: drawn (it was missing)", plot)
    except (records.RecordError, OSError) as e:
        log.warning("%s: not drawn (the run's records are complete): %s", plot, e)


def _render(cfg, out: Path, parts, replay) -> None:
    """The end-of-run plot and (with render.video=true) video and strip; failures only warn."""
    from vsr_mj import render

    try:
        if cfg.render.video:  # replays the best: video, strip and plot
            done = render.render_run(out, width=cfg.render.width, height=cfg.render.height, fps=cfg.render.fps)
            log.info("rendered %s", ", ".join(str(p) for p in done.values()))
        elif cfg.render.plot and replay.com is not None:
            dt = parts.robot.control_period_s
            plots.write_trajectory_plot(replay.com[0], dt, out / "trajectory.png", title=f"{cfg.morph.name}, {parts.evolution}")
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


def reading(cfg, validation: dict) -> str:
    """How to read a run's summary: rho and age, and what the paper's study measured for this cell at this budget."""
    from vsr_mj.runs import studies

    out = "age: the generations the best's lineage has lived (Algorithm 1)"
    if validation:
        out += "; rho: distance in a validation scenario / fitness (above 1: farther there than where it evolved)"
    got = studies.measured(cfg)
    if got is not None:
        mean, sd, n = got
        spread = f" ± {sd:.1f}" if np.isfinite(sd) else ""
        out += f"; the study measured {mean:.1f}{spread} mm for this cell at this budget over {n} seeds (docs/reproduction.md)"
    return out


def main() -> None:
    """The CLI: a `--config-dir` file that is not YAML is one line (Hydra would print a traceback
    naming it last); `--cfg` of a config a run would refuse is the run's one line and exit 2
    (Hydra would print it and exit 0); then Hydra's app (`app`)."""
    if problem := broken_yaml(sys.argv[1:]):
        print(f"vsr_mj.main: error: {problem}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_FAILED)
    if problem := shown_config_problem(sys.argv[1:]):
        print(f"vsr_mj.main: error: {problem}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_CONFIG)
    config.register()  # again: a joblib or submitit job in this process re-creates Hydra's plugins without it
    launcher.register()
    with composed_once():
        app()


@hydra.main(version_base="1.3", config_path="pkg://vsr_mj.conf", config_name="config")
def app(cfg: DictConfig) -> None:
    """One run into Hydra's run folder, or one job of a sweep (a failure fails this job alone)."""
    hc = HydraConfig.get()
    out = Path(hc.runtime.output_dir)
    if hc.mode != RunMode.MULTIRUN:
        with user_errors("vsr_mj.main", "interrupted (Ctrl-C); the same command with resume=true continues from the last generation"):
            try:
                run(cfg, out, _hydra_files(cfg, hc))
            except RunDiverged as e:
                print(f"vsr_mj.main: error: {e}", file=sys.stderr, flush=True)
                raise SystemExit(EXIT_DIVERGED) from None
            except BaseException:  # a refusal, a bug, Ctrl-C
                remove_if_made_and_empty(out)  # stopped before its first write: no empty folder left
                raise
        return
    # A sweep job: any failure fails this job alone; the sweep reports it at its end.
    try:
        run(cfg, out, _hydra_files(cfg, hc))
    except (ConfigError, records.RecordError) as e:
        sweep.job_failed(hc, EXIT_CONFIG, str(e))
    except OSError as e:  # a full disk, a folder it may not write: one line, as for a single run
        sweep.job_failed(hc, EXIT_CONFIG, os_error(e))
    except RunDiverged as e:
        sweep.job_failed(hc, EXIT_DIVERGED, str(e))
    except Exception as e:  # a bug: its traceback goes to the job's log
        if isinstance(e.__cause__, SystemExit):  # an exit asked for by a signal handler (submitit's at a time
            raise e.__cause__ from None  # limit) that compiled code turned into an error: the job exits as asked
        log.exception("job %s failed", hc.job.num)
        sweep.job_failed(hc, EXIT_FAILED, f"{type(e).__name__}: {e}")


if __name__ == "__main__":
    main()
