"""Model size, rest sag, scaling error and the time of one 1.4 s simulation per built-in morphology.

    python benchmarks/model.py [overrides of the physics config, e.g. bond_layout=x8]

Every simulation is `vsr_mj.simulation.Simulation` (the floor and the damper term included), on
one thread, holding fixed target sides; the time is one 1.4 s simulation at the rest side, best
of 3. The scaling error compares the bonds at 1.1 and 0.9 s0 with the loaded rest shape.
"""

import sys
import time

import mujoco
import numpy as np

from vsr_mj import morphology
from vsr_mj.config import PhysicsConfig
from vsr_mj.robot import Robot
from vsr_mj.simulation import Simulation


def settle(robot: Robot, factor: float, sim: Simulation | None = None) -> np.ndarray:
    sim = sim or Simulation(robot, 1, 1)
    sim.reset(1)
    sides = np.full((1, robot.n), factor * robot.s0)
    for _ in range(robot.sim.n_sim):
        sim.set_sides(sides)
        sim.step()
    return sim.qpos.copy()


def main() -> None:
    physics = PhysicsConfig(**{k: _value(v) for k, v in (a.split("=", 1) for a in sys.argv[1:])})
    print(f"mujoco {mujoco.__version__}; {time.strftime('%Y-%m-%d')}; physics overrides: {' '.join(sys.argv[1:]) or '(none)'}")
    print("| morph | nbody | ntendon | nu | rest sag / side | scaling error 1.1 / 0.9 (worst bond, vs rest) | 1.4 s sim, ms |")
    print("|---|---|---|---|---|---|---|")
    for name in ("worm", "biped", "tripod"):
        r = Robot(morphology.builtin(name), physics)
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
        sim = Simulation(r, 1, 1)
        best = np.inf
        for _ in range(3):
            t = time.perf_counter()
            settle(r, 1.0, sim)
            best = min(best, time.perf_counter() - t)
        print(
            f"| {name} | {m.nbody} | {m.ntendon} | {m.nu} | {sag:.3f} | {errs[0]:.4f} / {errs[1]:.4f} | {best * 1e3:.0f} |"
        )


def _value(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


if __name__ == "__main__":
    main()
