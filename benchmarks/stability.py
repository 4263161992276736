"""How large a timestep the model takes, and what a 12 ms worm evaluation would need.

    python -m benchmarks.stability [--morph worm biped tripod block442] [--dt 0.5 0.7 1.0 1.2 1.4 1.7 2.0]
                                   [--pop 31] [--check-cost block442 block444 [--repeat 3]]

Two measures per morphology:
  * closed loop: random non-sensing and sensing controllers (--pop each, the same seeds at every
    timestep) evaluated for the paper's 1.4 s with `euler` at each timestep in ms (control at every
    step); printed is how many diverged, and the largest timestep at which none did;
  * linear: `vsr_mj.physics.stability.stable_timestep`, the largest timestep at which the one-step
    transition matrix (`mjd_transitionFD`) of the robot floating at rest (contacts off, no
    gravity) has no growing mode, with and without the bonds' tendon damping. "damped" is what
    `euler` integrates (explicit tendon damping); "undamped" is the bonds' stiffness alone, the
    limit an integrator that treated the damping implicitly at no extra cost would reach.
Then the timestep that a 12 ms worm evaluation (Voxelyze's) would need at the measured cost of
one MuJoCo step.

With --check-cost (alone, unless --dt is given too), what the start-of-run check (`stability.warn_if_unstable`) costs per
morphology, wall and CPU (all threads), at one BLAS thread (what vsr_mj sets,
`vsr_mj/system/blas.py`) and at one per core, side by side: on the idle machine, and beside a
busy process per core (a sweep, one job per core).
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import time

import mujoco
import numpy as np

from benchmarks.evaluate import VOXELYZE_WORM_MS
from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot
from vsr_mj.config import PhysicsConfig, SimConfig, compose
from vsr_mj.evaluation.build import build
from vsr_mj.physics import stability
from vsr_mj.system.cores import usable_cores

DURATION_S = 1.4


def diverged(morph: str, controller: str, dt: float, pop: int) -> tuple[int, float]:
    """(number diverged out of `pop` random controllers, µs per step per simulation per core)."""
    n_sim = int(round(DURATION_S / dt))
    b = build(compose([f"morph={morph}", f"controller={controller}", f"sim.timestep_s={dt}", f"sim.n_sim={n_sim}"]), pop)
    theta = b.controller.random(np.random.default_rng(11), pop)
    b.evaluator.evaluate(theta[:1])  # warm-up
    t = time.perf_counter()
    ev = b.evaluator.evaluate(theta)
    us = (time.perf_counter() - t) * b.evaluator.nthread / pop / n_sim * 1e6
    return int(ev.diverged.sum()), us


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--morph", nargs="+", default=["worm", "biped", "tripod", "block442"])
    ap.add_argument("--dt", nargs="+", type=float, help="ms (default 0.5 0.7 1.0 1.2 1.4 1.7 2.0; with --check-cost, none)")
    ap.add_argument("--pop", type=int, default=31, help="random controllers per controller type")
    ap.add_argument("--check-cost", nargs="*", metavar="MORPH", help="time the start-of-run check for these morphologies")
    ap.add_argument("--repeat", type=int, default=3, help="--check-cost: the fastest of this many")
    args = ap.parse_args(argv)
    before = logging.root.manager.disable
    logging.disable(logging.WARNING)  # every divergence would be logged
    if args.dt is None and not args.check_cost:
        args.dt = [0.5, 0.7, 1.0, 1.2, 1.4, 1.7, 2.0]
    try:
        if args.dt:
            _table(args)
        if args.check_cost:
            check_cost(args.check_cost, args.repeat)
    finally:
        logging.disable(before)


def _timed(f, *args) -> tuple[float, float]:
    """(wall s, CPU s of this process, all its threads) of one call of f(*args)."""
    w, c = time.perf_counter(), time.process_time()
    f(*args)
    return time.perf_counter() - w, time.process_time() - c


def _check_afresh(robot) -> tuple[float, float]:
    """`_timed` of the start-of-run check itself, not of its memo (a process analyses a model once)."""
    stability.forget()
    return _timed(stability.warn_if_unstable, robot)


def check_cost(morphs: list[str], repeat: int) -> None:
    """The start-of-run check's cost at one BLAS thread and at one per core, idle and busy (module docstring)."""
    from threadpoolctl import threadpool_limits

    cores = usable_cores()
    print(f"\nThe start-of-run check (`warn_if_unstable`, the fastest of {repeat}), {time.strftime('%Y-%m-%d')}, {cores} cores:")
    print("| morph | dofs | machine | BLAS threads | wall (ms) | CPU (ms) |")
    print("|---|---|---|---|---|---|")
    for morph in morphs:
        robot = Robot(morphology.builtin(morph), PhysicsConfig(), SimConfig())
        for busy in (False, True):
            spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(cores if busy else 0)]
            try:
                for n in sorted({1, cores}):
                    with threadpool_limits(n, user_api="blas"):
                        wall, cpu = min(_check_afresh(robot) for _ in range(repeat))
                    machine = f"beside {cores} busy processes" if busy else "idle"
                    print(
                        f"| {morph} | {robot.tendon_form().model.nv} | {machine} | {n} | {wall * 1e3:.3g} | {cpu * 1e3:.3g} |", flush=True
                    )
            finally:
                for p in spinners:
                    p.kill()
                    p.wait()


def _table(args) -> None:
    print(
        f"mujoco {mujoco.__version__}; {time.strftime('%Y-%m-%d')}; euler; {args.pop} random non-sensing + "
        f"{args.pop} random sensing controllers per cell, 1.4 s each"
    )
    print(
        "| morph | " + " | ".join(f"{dt:g} ms" for dt in args.dt) + " | largest stable (closed loop) "
        "| linear limit, damped | linear limit, undamped | us / step (at 0.5 ms) |"
    )
    print("|---|" + "---|" * (len(args.dt) + 4))
    worm_us = None
    for morph in args.morph:
        cells, best, us_ref = [], None, None
        for dt in args.dt:
            nd, us = zip(*(diverged(morph, c, dt * 1e-3, args.pop) for c in ("nonsensing", "sensing")))
            if us_ref is None:
                us_ref = float(np.mean(us))
            cells.append(f"{sum(nd)}/{2 * args.pop}")
            if sum(nd) == 0 and (best is None or dt > best):
                best = dt
        robot = Robot(morphology.builtin(morph), PhysicsConfig(), SimConfig())
        damped = stability.stable_timestep(robot) * 1e3
        undamped = stability.stable_timestep(robot, damped=False) * 1e3
        if morph == "worm":
            worm_us = us_ref
        print(
            f"| {morph} | " + " | ".join(cells) + f" | {best if best is not None else '-'} ms | {damped:.2f} ms "
            f"| {undamped:.2f} ms | {us_ref:.1f} |",
            flush=True,
        )
    if worm_us is not None:
        need = DURATION_S * worm_us * 1e-6 / (VOXELYZE_WORM_MS * 1e-3) * 1e3
        print(
            f"\nA {VOXELYZE_WORM_MS:.0f} ms worm evaluation at {worm_us:.1f} us per step (closed loop, first timestep) "
            f"needs {DURATION_S / need * 1e3:.0f} steps, i.e. dt >= {need:.2f} ms."
        )


if __name__ == "__main__":
    sys.exit(main())
