"""Per-step cost of the model levers of issue 5: pure C microseconds per MuJoCo step per simulation.

    python benchmarks/levers.py

Each variant of the physics/sim config is stepped P = 31 simulations on one thread, 2,000 steps
at Δt = 0.14 ms: "rest" at the rest controls (the robot standing still), "moving" with random
target sides in [0.9, 1.1] s0 drawn every 5 ms (the robot jiggling, as under a controller; the
controls change between `Batch.step(nstep=...)` calls, so no Python runs per step). The README's
lever table quotes these figures.
"""

from __future__ import annotations

import time

import numpy as np
from mujoco import batch as mjbatch

from vsr_mj import morphology
from vsr_mj.config import PhysicsConfig, SimConfig
from vsr_mj.robot import Robot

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


def us_per_step(name: str, phys: dict, sim: dict, moving: bool, P: int = 31, n: int = 2000) -> float:
    r = Robot(morphology.builtin(name), PhysicsConfig(**phys), SimConfig(**sim))
    b = mjbatch.Batch(r.model, P, 1)
    b.reset(keyframe=r.rest_key)
    ctrl = b.bind("ctrl")
    rng = np.random.default_rng(0)
    hold = int(round(5e-3 / r.model.opt.timestep))
    s0 = r.s0

    def run(steps: int) -> None:
        for k in range(0, steps, hold):
            if moving:
                r.controls(rng.uniform(0.9 * s0, 1.1 * s0, (P, r.n)), out=ctrl)
            b.step(nstep=min(hold, steps - k))

    run(200)
    t = time.perf_counter()
    run(n)
    return (time.perf_counter() - t) / n / P * 1e6


if __name__ == "__main__":
    for name in ["worm", "tripod"]:
        for moving in (False, True):
            cells = "  ".join(f"{v} {us_per_step(name, p, s, moving):.1f}" for v, p, s in VARIANTS)
            print(f"{name} {'moving' if moving else 'rest'}: {cells}", flush=True)
