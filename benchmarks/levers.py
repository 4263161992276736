"""Per-step cost of MuJoCo's contact and solver options (the lever study of 6ef8228), at `physics.floor=mujoco`.

MuJoCo alone: pure C microseconds per MuJoCo step per simulation, on the tendon bonds (`beam`). Since the default floor is
vsr_mj's force law (`vsr_mj/physics/simulation.py`), MuJoCo's floor-contact options matter only at
`physics.floor=mujoco`; the physics levers of the parity work are `benchmarks/parity_levers.py`.

    python -m benchmarks.levers [--morph worm tripod] [--variant base sphere ...] [--steps 2000]

Each variant of the physics/sim config is stepped P = 31 simulations on one thread, 2,000 steps
(--steps) at Δt = 0.14 ms: "rest" at the rest controls (the robot standing still), "moving" with
random target sides in [0.9, 1.1] s0 drawn every 5 ms (the robot jiggling, as under a controller;
the controls change between `Batch.step(nstep=...)` calls, so no Python runs per step).
benchmarks/README.md ("MuJoCo levers") says how to read them.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from mujoco import batch as mjbatch

from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot
from vsr_mj.config import PhysicsConfig, SimConfig

VARIANTS = [
    ("base", {}, {}),
    ("sphere", {"collision_shape": "sphere"}, {}),
    ("elliptic", {}, {"cone": "elliptic"}),
    ("sphere+elliptic", {"collision_shape": "sphere"}, {"cone": "elliptic"}),
    ("iter10", {}, {"solver_iterations": 10}),
    ("cg", {}, {"solver": "cg"}),
    ("pgs", {}, {"solver": "pgs"}),
    ("sparse", {}, {"jacobian": "sparse"}),
    ("sphere+pgs", {"collision_shape": "sphere"}, {"solver": "pgs"}),
    ("sphere+cg", {"collision_shape": "sphere"}, {"solver": "cg"}),
    ("implicitfast", {}, {"integrator": "implicitfast"}),
    ("discrete", {}, {"integrator": "discrete"}),
    ("discrete+cg", {}, {"integrator": "discrete", "solver": "cg"}),
]


HOLD_S = 5e-3  # how long each random command is held


def jiggle(batch, robot: Robot, steps: int, timestep_s: float, rng, moving: bool = True) -> np.ndarray:
    """Step `batch` (of timestep `timestep_s`) for `steps` steps, with random target sides in
    [0.9, 1.1] s0 of `robot` drawn every HOLD_S (or the controls left as they are if not
    `moving`). Returns which simulations raised an error."""
    springs = batch.expand("tendon_lengthspring")  # the controls: the bond springs' rest lengths
    P = springs.shape[0]
    hold = max(1, int(round(HOLD_S / timestep_s)))
    failed = np.zeros(P, dtype=bool)
    for k in range(0, steps, hold):
        if moving:
            springs[:] = robot.controls(rng.uniform(0.9 * robot.s0, 1.1 * robot.s0, (P, robot.n)))[:, :, None]
        try:
            batch.step(nstep=min(hold, steps - k))
        except mjbatch.SimulationError as e:
            failed[list(e.ids)] = True
    return failed


def us_per_step(name: str, phys: dict, sim: dict, moving: bool, P: int = 31, n: int = 2000) -> float:
    # The contact and solver variants only mean something where MuJoCo handles the floor.
    r = Robot(morphology.builtin(name), PhysicsConfig(**{"floor": "mujoco", "bond_layout": "beam", **phys}), SimConfig(**sim))
    b = mjbatch.Batch(r.model, P, 1)
    b.reset(keyframe=r.rest_key)
    rng = np.random.default_rng(0)
    dt = r.model.opt.timestep
    jiggle(b, r, 200, dt, rng, moving)
    t = time.perf_counter()
    jiggle(b, r, n, dt, rng, moving)
    return (time.perf_counter() - t) / n / P * 1e6


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--morph", nargs="+", default=["worm", "tripod"])
    ap.add_argument(
        "--variant",
        nargs="+",
        default=[v for v, _, _ in VARIANTS],
        choices=[v for v, _, _ in VARIANTS],
        metavar="VARIANT",
        help="only these variants (default: all)",
    )
    ap.add_argument("--steps", type=int, default=2000, help="timed MuJoCo steps per variant")
    args = ap.parse_args(argv)
    variants = [v for v in VARIANTS if v[0] in args.variant]
    for name in args.morph:
        for moving in (False, True):
            cells = "  ".join(f"{v} {us_per_step(name, p, s, moving, n=args.steps):.1f}" for v, p, s in variants)
            print(f"{name} {'moving' if moving else 'rest'}: {cells}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
