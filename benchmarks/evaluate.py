"""Evaluation speed: the framework vs pure C stepping vs a naive Python loop, side by side.

    python benchmarks/evaluate.py [--pop 31] [--n-sim N] [--naive-steps 1000] [--morph worm ...]

For each morphology and controller, on the same model in one run:
  * framework: `Evaluator.evaluate` of P random individuals (closed loop, every control step),
    on a Batch with all usable cores;
  * pure C: the same Batch stepped with `Batch.step(nstep=n_sim)` at fixed controls, the physical
    limit of this model on this machine;
  * naive: one MjData per individual, `mj_step` and the controller called per individual per
    step from Python, on one core (timed over --naive-steps steps and scaled to n_sim).
Reported: ms per evaluation per core, evaluations/s, simulated steps/s per core, the framework's
time over pure C (its overhead), and the naive loop's time over the framework's.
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


def time_framework(b, theta) -> float:
    t = time.perf_counter()
    b.evaluator.evaluate(theta)
    return time.perf_counter() - t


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pop", type=int, default=31, help="population evaluated at once (P)")
    ap.add_argument("--n-sim", type=int, default=None, help="control steps per evaluation (default: sim preset)")
    ap.add_argument("--sim", default="paper", help="sim preset (conf/sim)")
    ap.add_argument("--naive-steps", type=int, default=500, help="steps timed for the naive loop")
    ap.add_argument("--morph", nargs="+", default=["worm", "biped", "tripod"])
    ap.add_argument("--controller", nargs="+", default=["nonsensing", "sensing"])
    args = ap.parse_args()

    cores = usable_cores()
    print(f"mujoco {mujoco.__version__}, {cores} usable cores, P = {args.pop}, sim = {args.sim}")
    header = (
        "| morph | controller | ms / eval / core | evals / s | steps / s / core | pure C steps / s / core "
        "| framework / pure C | naive / framework |"
    )
    print(header)
    print("|---|---|---|---|---|---|---|---|")
    profiles = {}
    for morph in args.morph:
        for ctrl in args.controller:
            over = [f"morph={morph}", f"controller={ctrl}", f"sim={args.sim}"]
            if args.n_sim:
                over.append(f"sim.n_sim={args.n_sim}")
            b = build(compose(over), args.pop)
            n_sim, P = b.robot.sim.n_sim, args.pop
            theta = b.controller.random(np.random.default_rng(0), P)
            b.evaluator.evaluate(theta[:1])  # warm-up
            t_fw = time_framework(b, theta)
            t_c = time_pure_c(b, P, b.evaluator.nthread)
            t_naive = time_naive(b, theta, args.naive_steps) * n_sim / args.naive_steps
            ms_eval_core = t_fw * b.evaluator.nthread / P * 1e3
            steps_core = P * n_sim / (t_fw * b.evaluator.nthread)
            c_steps_core = P * n_sim / (t_c * b.evaluator.nthread)
            print(
                f"| {morph} | {ctrl} | {ms_eval_core:.0f} | {P / t_fw:.1f} | {steps_core / 1e3:.1f} k "
                f"| {c_steps_core / 1e3:.1f} k | {t_fw / t_c:.2f} | {t_naive / t_fw:.1f} |",
                flush=True,
            )
            profiles[morph] = b
    print()
    print("MuJoCo step, microseconds (one MjData, data.timer):")
    keys = None
    for morph, b in profiles.items():
        us = profile(b)
        if keys is None:
            keys = list(us)
            print("| morph | " + " | ".join(keys) + " |")
            print("|---|" + "---|" * len(keys))
        print(f"| {morph} | " + " | ".join(f"{us[k]:.1f}" for k in keys) + " |")


if __name__ == "__main__":
    main()
