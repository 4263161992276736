"""Would one Batch of padded models serve a generation of different bodies bit for bit?

    python -m benchmarks.padding [--bodies 40] [--pad 20] [--controller nonsensing] [--seed 0]

One Batch can run a model per simulation (`mujoco.batch.Batch.set_models`) only where every model
gives MjData the same layout: the same number of voxels. Bodies of different sizes would share one
only if each were padded to the grid's size with parked voxels: free bodies far from the robot,
colliding with nothing, never bonded and not read by the kernels (appended after the robot's
voxels, so every qpos address of the robot is unchanged). This measures whether a body's fitness
in its padded model equals its own model's, bit for bit: `--bodies` random direct genomes on a
5x1x4 grid (`sim=fast`), each body's robot padded to `--pad` voxels.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time

import mujoco
import numpy as np

from vsr_mj.evaluation.evaluator import Evaluator
from vsr_mj.search.codesign import CodesignProblem


def padded(robot, n_total: int):
    """`robot` with its model padded to `n_total` voxels (module docstring); the same index."""
    spec = mujoco.MjSpec.from_string(robot.xml)
    first = spec.body(robot.model.body(int(robot.body_ids[0])).name)
    extra = []
    for k in range(n_total - robot.n):
        pos = [0.0, 5.0 + 0.05 * k, 1.0]  # 5 m aside, 1 m up: nothing there to touch
        b = spec.worldbody.add_body(name=f"parked{k}", pos=pos)
        b.explicitinertial = True
        b.mass, b.inertia, b.ipos = first.mass, list(first.inertia), [0.0, 0.0, 0.0]
        b.add_freejoint(name=f"parked{k}_free")
        g = b.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[robot.s0 / 2] * 3)
        g.contype = g.conaffinity = 0
        extra += [*pos, 1.0, 0.0, 0.0, 0.0]
    spec.key("rest").qpos = list(robot.model.key_qpos[robot.rest_key]) + extra
    out = copy.copy(robot)
    out.model = spec.compile()
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bodies", type=int, default=40)
    ap.add_argument("--pad", type=int, default=20)
    ap.add_argument("--controller", default="nonsensing")
    ap.add_argument("--n-sim", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    over = [f"controller={args.controller}", "sim=fast"] + ([f"sim.n_sim={args.n_sim}"] if args.n_sim else [])
    problem = CodesignProblem(over, encoding="direct", grid=(5, 1, 4), capacity=args.bodies)
    genomes = problem.random(np.random.default_rng(args.seed), args.bodies)
    own = problem.evaluate(genomes)
    same, differ = 0, []
    for i, body in enumerate(own.bodies):
        if not body.viable:
            continue
        robot = problem.robot_for(body)
        theta = problem.theta(body, genomes[i])[None]
        f = (
            Evaluator(padded(robot, max(args.pad, body.n)), problem.controller_for(robot), 1, 1)
            .evaluate(theta, problem.gravity)
            .fitness_mm[0]
        )
        if f == own.fitness_mm[i]:
            same += 1
        else:
            differ.append((body.n, float(own.fitness_mm[i]), float(f)))
    print(f"padding {time.strftime('%Y-%m-%d')}: {same + len(differ)} bodies, padded to {args.pad} voxels, {args.controller}\n")
    print(f"bit for bit: {same}; different: {len(differ)}")
    if differ:
        print("\n| voxels | own model mm | padded mm | relative difference |\n|---|---|---|---|")
        for n, a, b in differ:
            rel = abs(a - b) / max(abs(a), 1e-300) if np.isfinite(a) and np.isfinite(b) else float("inf")
            print(f"| {n} | {a!r} | {b!r} | {rel:.1e} |")
    return {"same": same, "different": differ}


if __name__ == "__main__":
    main()
    sys.exit(0)
