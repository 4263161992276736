"""The remaining lever for a larger timestep, measured: each robot as ONE kinematic tree.

    python -m benchmarks.one_tree [--morph worm biped tripod] [--dt 0.5 1.0 1.4 2.0 2.8 3.5 5.0 7.0]

`implicitfast` integrates tendon damping implicitly, but only within the sparsity of the mass
matrix, i.e. between bodies of one kinematic tree; in vsr_mj every voxel is its own tree (a free
body), so the bond damping comes out wrong (a drag against the world). Here the robot's exported
model is re-nested along a spanning tree of its bonds (the root voxel keeps its free joint; every
other voxel gets 3 slide joints and a ball joint relative to its parent), which keeps every
bond between a parent and its child when the bond graph is a tree (the worm, biped and tripod).
The physics is the same (the same bodies, geoms, sites and tendon springs); only the
coordinates differ. Printed per morphology:
  * the CoM acceleration of the robot falling freely (no contacts, no global damping): it must
    be g = 9.8 m/s^2 exactly;
  * the linear stability limit (`vsr_mj.physics.stability`) with euler (free bodies) and with
    implicitfast on the one-tree model;
  * µs per step (P = 31, one thread, pure C) under random commands held 5 ms, free-body euler vs
    one-tree implicitfast, and how many of 31 such simulations diverge in 1.4 s at each timestep;
  * the resulting ms per 1.4 s evaluation at the largest timestep at which none diverged.
This is a measurement for deciding on that refactor, not a model vsr_mj uses.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
import types
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from benchmarks.levers import jiggle
from benchmarks.stability import DURATION_S
from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot, voxel_name
from vsr_mj.config import PhysicsConfig, SimConfig
from vsr_mj.physics import stability


def one_tree_xml(robot: Robot) -> str:
    """The robot's model re-nested along a breadth-first spanning tree of its bonds."""
    root = ET.fromstring(robot.xml)
    world = root.find("worldbody")
    names = [voxel_name(c) for c in robot.morph.voxels]
    bodies = {b.get("name"): b for b in world.findall("body")}
    pos = {n: np.array([float(x) for x in bodies[n].get("pos").split()]) for n in names}
    nbrs = collections.defaultdict(list)
    for i, j, _ in robot.bonds:
        nbrs[int(i)].append(int(j))
        nbrs[int(j)].append(int(i))
    parent, queue = {0: None}, collections.deque([0])
    while queue:
        i = queue.popleft()
        for j in nbrs[i]:
            if j not in parent:
                parent[j] = i
                queue.append(j)
    if len(parent) != len(names):
        raise ValueError("the bond graph is not connected")
    for i, p in parent.items():  # breadth-first order; the root keeps its free joint
        if p is None:
            continue
        child, par = bodies[names[i]], bodies[names[p]]
        world.remove(child)
        child.set("pos", " ".join(f"{v:.9g}" for v in pos[names[i]] - pos[names[p]]))
        free = child.find("joint")
        idx = list(child).index(free)
        child.remove(free)
        joints = [ET.Element("joint", name=f"{names[i]}_s{a}", type="slide", axis=ax) for a, ax in zip("xyz", ("1 0 0", "0 1 0", "0 0 1"))]
        joints.append(ET.Element("joint", name=f"{names[i]}_ball", type="ball"))
        for k, jel in enumerate(joints):
            child.insert(idx + k, jel)
        par.append(child)
    for el in root.findall("keyframe"):  # its qpos is laid out for free joints
        root.remove(el)
    for el in root.findall("size"):
        el.attrib.pop("nkey", None)
    return ET.tostring(root, encoding="unicode")


def compiled(xml: str, integrator: str, dt: float) -> types.SimpleNamespace:
    spec = mujoco.MjSpec.from_string(xml)
    spec.option.integrator = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}[
        integrator
    ]
    spec.option.timestep = dt
    m = spec.compile()
    if m.nkey == 0:
        spec.add_key(name="rest", qpos=list(m.qpos0))
        m = spec.compile()
    return types.SimpleNamespace(model=m, rest_key=0)  # what vsr_mj.physics.stability needs of a robot


def free_fall_acceleration(h) -> float:
    """Downward acceleration of the robot's centre of mass over 200 steps of free fall (m/s^2)."""
    m = h.model
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    m.opt.viscosity = 0.0  # the global damping is a drag against the world
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, h.rest_key)
    n = 200
    v0 = _com_velocity(m, d)
    mujoco.mj_step(m, d, nstep=n)
    v1 = _com_velocity(m, d)
    return float(-(v1[2] - v0[2]) / (n * m.opt.timestep))


def _com_velocity(m, d) -> np.ndarray:
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    return d.subtree_linvel[0].copy()  # the world's subtree: the whole robot


def moving(h, robot: Robot, P: int = 31) -> tuple[float, int]:
    """(µs per step per simulation, diverged of P) over 1.4 s of random commands held 5 ms."""
    b = mjbatch.Batch(h.model, P, 1)
    b.reset(keyframe=h.rest_key)
    dt = h.model.opt.timestep
    steps = int(round(DURATION_S / dt))
    t = time.perf_counter()
    bad = jiggle(b, robot, steps, dt, np.random.default_rng(0))
    el = time.perf_counter() - t
    bad |= ~np.isfinite(b.bind("qpos")).all(axis=1) | b.warning[:, :, 1].any(axis=1)
    return el / steps / P * 1e6, int(bad.sum())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--morph", nargs="+", default=["worm", "biped", "tripod"])
    ap.add_argument("--dt", nargs="+", type=float, default=[0.5, 1.0, 1.4, 2.0, 2.8, 3.5, 5.0, 7.0], help="ms")
    args = ap.parse_args(argv)
    print(f"mujoco {mujoco.__version__}; {time.strftime('%Y-%m-%d')}; P = 31, one thread, random commands held 5 ms")
    print(
        "| morph | variant | free-fall CoM acceleration (m/s^2) | linear limit | "
        + " | ".join(f"{dt:g} ms: us/step, diverged" for dt in args.dt)
        + " | ms / 1.4 s at the largest stable dt |"
    )
    print("|---|---|---|---|" + "---|" * (len(args.dt) + 1))
    for morph in args.morph:
        robot = Robot(morphology.builtin(morph), PhysicsConfig(bond_layout="beam"), SimConfig())  # a tendon study
        variants = {
            "free bodies, euler": (robot.xml, "euler"),
            "free bodies, implicitfast": (robot.xml, "implicitfast"),
            "one tree, implicitfast": (one_tree_xml(robot), "implicitfast"),
        }
        for name, (xml, integ) in variants.items():
            g = free_fall_acceleration(compiled(xml, integ, 1.4e-4))
            lim = stability.stable_timestep(compiled(xml, integ, 1.4e-4))
            cells, best = [], None
            for dt in args.dt:
                us, bad = moving(compiled(xml, integ, dt * 1e-3), robot)
                cells.append(f"{us:.1f}, {bad}")
                if bad == 0:
                    best = (dt, us)
            ms = f"{DURATION_S / (best[0] * 1e-3) * best[1] * 1e-3:.1f} (at {best[0]:g} ms)" if best else "-"
            print(f"| {morph} | {name} | {g:.4f} | {lim * 1e3:.2f} ms | " + " | ".join(cells) + f" | {ms} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
