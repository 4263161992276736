"""Model size, rest sag, scaling error and the time of one 1.4 s simulation per built-in morphology.

    python -m benchmarks.model [overrides of the physics config, e.g. bond_layout=x8]
                               [--morph worm biped tripod] [--steps 10000] [--repeat 3]

Every simulation is `vsr_mj.physics.simulation.Simulation` (the floor and the damper term included), on
one thread, holding fixed target sides for --steps steps (the sim config's n_sim, 1.4 s); the time
is one such simulation at the rest side, best of --repeat. The scaling error compares the bonds at
1.1 and 0.9 s0 with the loaded rest shape.
"""

import argparse
import sys
import time

import mujoco
import numpy as np

from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot
from vsr_mj.config import PhysicsConfig, SimConfig
from vsr_mj.physics.simulation import Simulation


def settle(robot: Robot, factor: float, sim: Simulation | None = None) -> np.ndarray:
    sim = sim or Simulation(robot, 1, 1)
    sim.reset(1)
    sides = np.full((1, robot.n), factor * robot.s0)
    for _ in range(robot.sim.n_sim):
        sim.set_sides(sides)
        sim.step()
    return sim.qpos.copy()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("overrides", nargs="*", help="KEY=VALUE overrides of the physics config, e.g. bond_layout=x8")
    ap.add_argument("--morph", nargs="+", default=["worm", "biped", "tripod"])
    ap.add_argument("--steps", type=int, default=SimConfig().n_sim, help="steps per simulation (default: %(default)s)")
    ap.add_argument("--repeat", type=int, default=3, help="timed simulations; the fastest counts")
    args = ap.parse_args(argv)
    physics = PhysicsConfig(**{k: _value(v) for k, v in (a.split("=", 1) for a in args.overrides)})
    sim_cfg = SimConfig(n_sim=args.steps)
    print(f"mujoco {mujoco.__version__}; {time.strftime('%Y-%m-%d')}; physics overrides: {' '.join(args.overrides) or '(none)'}")
    print(
        "| morph | nbody | ntendon | nu | rest sag / side | scaling error 1.1 / 0.9 (worst bond, vs rest) "
        f"| {sim_cfg.n_sim * sim_cfg.timestep_s:g} s sim, ms |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in args.morph:
        r = Robot(morphology.builtin(name), physics, sim_cfg)
        m = r.model
        q_rest = settle(r, 1.0)
        c = r.centres(q_rest)[0]
        sag = np.linalg.norm((c - c.mean(0)) - r.lattice_offsets(), axis=1).max() / r.s0

        def bond_len(q, r=r):
            cc = r.centres(q)[0]
            return np.linalg.norm(cc[r.bonds[:, 1]] - cc[r.bonds[:, 0]], axis=1)

        errs = []
        for f in (1.1, 0.9):
            errs.append(np.abs(bond_len(settle(r, f)) / bond_len(q_rest) / f - 1).max())
        sim = Simulation(r, 1, 1)
        best = np.inf
        for _ in range(args.repeat):
            t = time.perf_counter()
            settle(r, 1.0, sim)
            best = min(best, time.perf_counter() - t)
        print(f"| {name} | {m.nbody} | {m.ntendon} | {m.nu} | {sag:.3f} | {errs[0]:.4f} / {errs[1]:.4f} | {best * 1e3:.0f} |")


def _value(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


if __name__ == "__main__":
    sys.exit(main())
