"""Evaluation speed: the framework vs pure C stepping vs a naive Python loop, side by side.

    python benchmarks/evaluate.py [--sim paper fast] [--pop 31] [--morph worm ...] [--convergence]

For each morphology and controller, on the same model in one run:
  * framework: `Evaluator.evaluate` of P random individuals (closed loop, every control step),
    on a Batch with all usable cores;
  * pure C: the same Batch stepped with `Batch.step(nstep=n_sim)` at fixed controls, the physical
    limit of this model on this machine;
  * naive: one MjData per individual, `mj_step` and the controller called per individual per
    step from Python, on one core (timed over --naive-steps steps and scaled to n_sim).
  * replay in C: the framework's own controls of that evaluation replayed by `Batch.rollout`, the
    same dynamics without Python: the framework's true overhead.
Framework, pure C and replay are timed --repeat times, interleaved, and the fastest of each counts
(this machine's timings vary by 15-50 % run to run; the minimum is the least disturbed).
"outside MuJoCo" is the share of the framework's time spent outside `Batch.step`: the Python
loop and the compiled kernels. Reported: ms per evaluation per core (and against Voxelyze's 12 ms
for the worm), evaluations/s, simulated steps/s per core, microseconds per step per voxel (the
scaling), and the ratios.
Then, per morphology, where the time of one MuJoCo step goes (MuJoCo's data.timer).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from vsr_mj.build import build
from vsr_mj.evaluator import usable_cores



def compose(overrides):
    from hydra import compose as hcompose
    from hydra import initialize_config_dir

    from vsr_mj import config

    config.register()
    with initialize_config_dir(config_dir=str(config.CONF_DIR), version_base="1.3"):
        return hcompose(config_name="config", overrides=list(overrides))


class _TimedBatch:
    """A Batch whose `step` calls are timed: the evaluator's time outside MuJoCo is the rest."""

    def __init__(self, batch):
        self._batch, self.seconds = batch, 0.0

    def step(self, *args, **kwargs):
        t = time.perf_counter()
        try:
            return self._batch.step(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - t

    def __getattr__(self, name):
        return getattr(self._batch, name)


def time_framework(b, theta) -> tuple[float, float]:
    """(seconds of one `evaluate`, the part of them spent outside `Batch.step`)."""
    ev = b.evaluator
    batch, ev.batch = ev.batch, _TimedBatch(ev.batch)
    try:
        t = time.perf_counter()
        ev.evaluate(theta)
        total = time.perf_counter() - t
        return total, total - ev.batch.seconds
    finally:
        ev.batch = batch


def time_pure_c(b, P: int, nthread: int) -> float:
    r = b.robot
    batch = mjbatch.Batch(r.model, P, nthread)
    batch.reset(keyframe=r.rest_key)
    batch.ctrl[:] = r.rest_ctrl()
    t = time.perf_counter()
    batch.step(nstep=r.sim.n_sim * r.sim.substeps)
    return time.perf_counter() - t


def time_naive(b, theta, nsteps: int) -> float:
    """One MjData per individual and a Python controller call per individual per step."""
    r, c = b.robot, b.controller
    m = r.model
    datas = []
    for _ in range(len(theta)):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, r.rest_key)
        datas.append(d)
    policies = [c.bind(theta[i : i + 1]) for i in range(len(theta))]
    sensors = [r.sensor(1) for _ in theta]
    lo, hi = c.side_limits()
    sides = np.empty((1, r.n))
    t = time.perf_counter()
    for k in range(nsteps):
        for d, pol, sen in zip(datas, policies, sensors):
            senses = sen.read(d.qpos[None], d.qvel[None]) if c.uses_sensing else None
            pol.act(k, senses, sides)
            np.clip(sides, lo, hi, out=sides)
            d.ctrl[:] = r.controls(sides)[0]
            mujoco.mj_step(m, d, nstep=r.sim.substeps)
    return time.perf_counter() - t


def profile(b, nsteps: int = 2000) -> dict[str, float]:
    """Microseconds per step in MuJoCo's main stages (one MjData, rest controls)."""
    r = b.robot
    m = r.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, r.rest_key)
    mujoco.set_mjcb_time(time.perf_counter)
    try:
        mujoco.mj_step(m, d, nstep=nsteps)
    finally:
        mujoco.set_mjcb_time(None)
    T = mujoco.mjtTimer
    us = {t.name[len("mjTIMER_") :].lower(): d.timer[t].duration / nsteps * 1e6 for t in (
        T.mjTIMER_STEP, T.mjTIMER_POS_KINEMATICS, T.mjTIMER_POS_COLLISION, T.mjTIMER_POS_MAKE,
        T.mjTIMER_VELOCITY, T.mjTIMER_ACTUATION, T.mjTIMER_CONSTRAINT, T.mjTIMER_ADVANCE)}
    return us


VOXELYZE_WORM_MS = 12.0  # Kriegman's Voxelyze, one 10,000-step worm evaluation, one core (issue 5)
VOXELYZE_WORM_STEPS = 0.8e6  # its steps/s for the 4-voxel worm; 46 k steps/s for a 48-voxel body


def replay_controls(b, theta) -> np.ndarray:
    """The framework's own control sequence for `theta`, (P, n_sim * substeps, nu)."""
    r = b.robot
    sides = b.evaluator.evaluate(theta, record_voxels=True).voxels["sides"]  # (P, n_sim, n)
    P, T, n = sides.shape
    ctrl = r.controls(sides.reshape(P * T, n)).reshape(P, T, -1)
    return np.repeat(ctrl, r.sim.substeps, axis=1)


def time_replay(b, ctrl: np.ndarray) -> float:
    """The framework's own control sequence replayed in C (`Batch.rollout`): same dynamics, no Python."""
    r = b.robot
    P, T = ctrl.shape[:2]
    batch = mjbatch.Batch(r.model, P, b.evaluator.nthread)
    batch.reset(keyframe=r.rest_key)
    t = time.perf_counter()
    batch.rollout(T, control=ctrl, record=(mujoco.mjtState.mjSTATE_TIME,))
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pop", type=int, default=31, help="population evaluated at once (P)")
    ap.add_argument("--sim", nargs="+", default=["paper", "fast"], help="sim presets (conf/sim)")
    ap.add_argument("--naive-steps", type=int, default=300, help="steps timed for the naive loop")
    ap.add_argument("--morph", nargs="+", default=["worm", "biped", "tripod", "block442", "block444"])
    ap.add_argument("--controller", nargs="+", default=["nonsensing", "sensing"])
    ap.add_argument("--nthread", type=int, default=None, help="Batch threads (default: all usable cores)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="interleaved repetitions of framework, pure C and replay; the fastest of each counts")
    ap.add_argument("--convergence", action="store_true", help="also run benchmarks/convergence.py")
    args = ap.parse_args()

    cores = usable_cores()
    print(f"mujoco {mujoco.__version__}, {cores} usable cores, {args.nthread or cores} Batch threads, P = {args.pop}; "
          f"{time.strftime('%Y-%m-%d')}")
    print(f"Voxelyze reference (worm, one core): {VOXELYZE_WORM_MS:.0f} ms per 1.4 s evaluation, "
          f"{VOXELYZE_WORM_STEPS / 1e3:.0f} k steps/s")
    print(
        "| sim | morph | voxels | controller | ms / eval / core | x Voxelyze (worm) | evals / s | steps / s / core "
        "| us / step / voxel | framework / pure C (fixed ctrl) | framework / replay in C | outside MuJoCo "
        "| naive / framework |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    profiles = {}
    for sim in args.sim:
        for morph in args.morph:
            for ctrl in args.controller:
                over = [f"morph={morph}", f"controller={ctrl}", f"sim={sim}"]
                b = build(compose(over), args.pop, args.nthread)
                n_sim, P, nth = b.robot.sim.n_sim, args.pop, b.evaluator.nthread
                steps = n_sim * b.robot.sim.substeps
                theta = b.controller.random(np.random.default_rng(0), P)
                b.evaluator.evaluate(theta[:1])  # warm-up (compiles the kernels)
                ctrl_seq = replay_controls(b, theta)
                runs = [(*time_framework(b, theta), time_pure_c(b, P, nth), time_replay(b, ctrl_seq))
                        for _ in range(args.repeat)]
                (t_fw, t_py), t_c, t_replay = min(x[:2] for x in runs), min(x[2] for x in runs), min(x[3] for x in runs)
                t_naive = time_naive(b, theta, args.naive_steps) * n_sim / args.naive_steps
                ms_eval_core = t_fw * nth / P * 1e3
                steps_core = P * steps / (t_fw * nth)
                us_voxel = 1e6 / steps_core / b.robot.n
                xv = f"{ms_eval_core / VOXELYZE_WORM_MS:.1f}" if morph == "worm" else ""
                print(
                    f"| {sim} | {morph} | {b.robot.n} | {ctrl} | {ms_eval_core:.1f} | {xv} | {P / t_fw:.1f} "
                    f"| {steps_core / 1e3:.1f} k | {us_voxel:.2f} | {t_fw / t_c:.2f} | {t_fw / t_replay:.2f} "
                    f"| {t_py / t_fw:.1%} | {t_naive / t_fw:.1f} |",
                    flush=True,
                )
                profiles.setdefault(sim, {})[morph] = b
    print()
    print("MuJoCo step, microseconds (one MjData, data.timer):")
    keys = None
    for sim, by_morph in profiles.items():
        for morph, b in by_morph.items():
            us = profile(b)
            if keys is None:
                keys = list(us)
                print("| sim | morph | " + " | ".join(keys) + " |")
                print("|---|---|" + "---|" * len(keys))
            print(f"| {sim} | {morph} | " + " | ".join(f"{us[k]:.1f}" for k in keys) + " |")
    if args.convergence:
        import convergence

        print()
        convergence.main([])


if __name__ == "__main__":
    main()
