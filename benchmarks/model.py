"""Model size, rest sag, scaling error and the time of one 1.4 s simulation per built-in morphology.

    python benchmarks/model.py

Time is pure C (`Batch.step(nstep=n_sim)` on one thread, fixed controls at the rest side), best of 3.
"""

import time

import mujoco
import numpy as np
from mujoco import batch

from vsr_mj import morphology
from vsr_mj.robot import Robot


def settle(robot: Robot, factor: float) -> np.ndarray:
    b = batch.Batch(robot.model, 1, 1)
    b.reset(keyframe=robot.rest_key)
    b.ctrl[:] = robot.controls(np.full((1, robot.n), factor * robot.s0))
    b.step(nstep=robot.sim.n_sim)
    return b.qpos.copy()


def main() -> None:
    print(f"mujoco {mujoco.__version__}")
    print("| morph | nbody | ntendon | nu | rest sag / side | scaling error 1.1 / 0.9 (worst bond, vs rest) | 1.4 s sim, ms |")
    print("|---|---|---|---|---|---|---|")
    for name in ("worm", "biped", "tripod"):
        r = Robot(morphology.builtin(name))
        m = r.model
        q_rest = settle(r, 1.0)
        c = r.centres(q_rest)[0]
        sag = np.linalg.norm((c - c.mean(0)) - r.lattice_offsets(), axis=1).max() / r.s0

        def bond_len(q):
            cc = r.centres(q)[0]
            return np.linalg.norm(cc[r.bonds[:, 1]] - cc[r.bonds[:, 0]], axis=1)

        errs = []
        for f in (1.1, 0.9):
            errs.append(np.abs(bond_len(settle(r, f)) / bond_len(q_rest) / f - 1).max())
        b = batch.Batch(m, 1, 1)
        best = np.inf
        for _ in range(3):
            b.reset(keyframe=r.rest_key)
            t = time.perf_counter()
            b.step(nstep=r.sim.n_sim)
            best = min(best, time.perf_counter() - t)
        print(
            f"| {name} | {m.nbody} | {m.ntendon} | {m.nu} | {sag:.3f} | {errs[0]:.4f} / {errs[1]:.4f} | {best * 1e3:.0f} |"
        )


if __name__ == "__main__":
    main()
