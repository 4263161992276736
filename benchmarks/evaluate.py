"""Evaluation speed of the framework, and where its time goes.

    python -m benchmarks.evaluate [overrides ...] [--sim paper fast] [--pop 31] [--morph worm ...]

For each morphology and controller: `Evaluator.evaluate` of P random individuals (closed loop,
every control step, the floor and the damper term of `vsr_mj.physics.simulation` every MuJoCo step), on
a Batch with all usable cores, timed --repeat times (the fastest counts: this machine's timings
vary by 15-50 % run to run). "outside MuJoCo" is the share of that time spent outside
`Batch.step`: the Python loop, the controllers and the compiled kernels (sensing, controls,
the floor); "compiled" where the whole evaluation ran in compiled code (`vsr_mj.evaluation.rollout`, the
default for the built-in controllers: no Batch call to time; `sim.compiled=false` measures it). Reported: ms per evaluation per core (and against Voxelyze's 12 ms for the worm: its simulation alone; side by side with its process start and files, 16 ms, the figure benchmarks/README.md compares with),
evaluations/s, simulated steps/s per core, microseconds per step per voxel (the scaling).
Then, per morphology, where the time of one MuJoCo step goes (MuJoCo's data.timer).

Since the floor is vsr_mj's force law, MuJoCo alone (a bare `Batch.step` or `rollout` of the
same controls) no longer simulates the same robot, so no pure-C or naive-loop comparison is made.
"""

from __future__ import annotations

import argparse
import sys
import time

import mujoco
import numpy as np

from vsr_mj.config import compose
from vsr_mj.evaluation.build import build
from vsr_mj.system.cores import usable_cores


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
    sim = b.evaluator.simulation
    batch, sim.batch = sim.batch, _TimedBatch(sim.batch)
    try:
        t = time.perf_counter()
        b.evaluator.evaluate(theta)
        total = time.perf_counter() - t
        return total, total - sim.batch.seconds
    finally:
        sim.batch = batch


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
    us = {
        t.name[len("mjTIMER_") :].lower(): d.timer[t].duration / nsteps * 1e6
        for t in (
            T.mjTIMER_STEP,
            T.mjTIMER_POS_KINEMATICS,
            T.mjTIMER_POS_COLLISION,
            T.mjTIMER_POS_MAKE,
            T.mjTIMER_VELOCITY,
            T.mjTIMER_ACTUATION,
            T.mjTIMER_CONSTRAINT,
            T.mjTIMER_ADVANCE,
        )
    }
    return us


VOXELYZE_WORM_MS = 12.0  # Kriegman's Voxelyze, one 10,000-step worm evaluation, one core, this kind of machine
VOXELYZE_WORM_STEPS = 0.8e6  # its steps/s for the 4-voxel worm; 46 k steps/s for a 48-voxel body


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of every evaluated config, e.g. physics.bond_layout=beam (the tendons)")
    ap.add_argument("--pop", type=int, default=31, help="population evaluated at once (P)")
    ap.add_argument("--sim", nargs="+", default=["paper", "fast"], help="sim presets (conf/sim)")
    ap.add_argument("--morph", nargs="+", default=["worm", "biped", "tripod", "block442", "block444"])
    ap.add_argument("--controller", nargs="+", default=["nonsensing", "sensing"])
    ap.add_argument("--nthread", type=int, default=None, help="Batch threads (default: all usable cores)")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions; the fastest counts")
    ap.add_argument("--convergence", action="store_true", help="also run benchmarks/convergence.py")
    args = ap.parse_args(argv)

    cores = usable_cores()
    print(
        f"mujoco {mujoco.__version__}, {cores} usable cores, {args.nthread or cores} Batch threads, P = {args.pop}; "
        f"{time.strftime('%Y-%m-%d')}; overrides: {' '.join(args.overrides) or '(none)'}"
    )
    print(f"Voxelyze reference (worm, one core): {VOXELYZE_WORM_MS:.0f} ms per 1.4 s evaluation, {VOXELYZE_WORM_STEPS / 1e3:.0f} k steps/s")
    print(
        "| sim | morph | voxels | controller | ms / eval / core | x Voxelyze (worm) | evals / s | steps / s / core "
        "| us / step / voxel | outside MuJoCo |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    profiles = {}
    for sim in args.sim:
        for morph in args.morph:
            for ctrl in args.controller:
                over = [f"morph={morph}", f"controller={ctrl}", f"sim={sim}", *args.overrides]
                b = build(compose(over), args.pop, args.nthread)
                n_sim, P, nth = b.robot.sim.n_sim, args.pop, b.evaluator.nthread
                steps = n_sim * b.robot.sim.substeps
                theta = b.controller.random(np.random.default_rng(0), P)
                b.evaluator.evaluate(theta[:1])  # warm-up (compiles the kernels)
                t_fw, t_py = min(time_framework(b, theta) for _ in range(args.repeat))
                ms_eval_core = t_fw * nth / P * 1e3
                steps_core = P * steps / (t_fw * nth)
                us_voxel = 1e6 / steps_core / b.robot.n
                xv = f"{ms_eval_core / VOXELYZE_WORM_MS:.1f}" if morph == "worm" else ""
                print(
                    f"| {sim} | {morph} | {b.robot.n} | {ctrl} | {ms_eval_core:.1f} | {xv} | {P / t_fw:.1f} "
                    f"| {steps_core / 1e3:.1f} k | {us_voxel:.2f} | {f'{t_py / t_fw:.1%}' if t_py < t_fw else 'compiled'} |",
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
        from benchmarks import convergence

        print()
        convergence.main([])


if __name__ == "__main__":
    sys.exit(main())
