"""Where a MuJoCo step's time goes, per bond model: the ceiling each per-step lever can reach.

    python -m benchmarks.step_cost [--morph worm biped tripod block442 block444] [--steps 20000] [--repeat 3]

For each morphology, one `MjData` stepped with `mj_step` at the paper's Δt (0.14 ms, euler), the
robot floating at its rest controls (gravity off: MuJoCo's share only; vsr_mj's floor and damper
kernels, which `benchmarks/evaluate.py` times with the rest, are left out), for six bond models:

* `beam`: the tendon form (`bond_layout=beam`, 17 tendons per bond, each a spring whose rest
  length, `springlength`, is the control), the default before the compiled beam;
* `actuators`: the same tendons driven by position actuators (control = rest length), as the
  model was before: the same forces, plus MuJoCo's actuation stage;
* `beam13`: `bond_layout=beam13` as built (13 tendons per bond: the beam without its edges);
* `x8`: `bond_layout=x8` as built (8 tendons per bond);
* `kernel`: `bond_layout=kernel`, no tendons: the free bodies' step plus `kernels.beam` (every
  bond as one compiled beam, its forces and moments into `xfrc_applied`) before each step;
* `no bonds`: the voxels' free bodies alone, the floor under any bond model.

Reported: microseconds per step (wall, the fastest of --repeat) and MuJoCo's `data.timer` per
stage, microseconds per step per voxel (the scaling), and per bond over `no bonds` (what each
bond adds to a step).
"""

from __future__ import annotations

import argparse
import sys
import time

import mujoco
import numpy as np

from vsr_mj.body import morphology
from vsr_mj.body.robot import Robot
from vsr_mj.config import PhysicsConfig
from vsr_mj.physics import kernels
from vsr_mj.physics.simulation import Simulation

STAGES = ("pos_kinematics", "pos_inertia", "pos_collision", "pos_make", "velocity", "actuation", "constraint", "advance")
VARIANTS = ("beam", "actuators", "beam13", "x8", "kernel", "no bonds")
_LAYOUT = {"x8": "x8", "beam13": "beam13", "kernel": "kernel"}  # the variants that are another bond layout, as built


def variant(morph: str, name: str) -> mujoco.MjModel:
    """The compiled model of `morph` for bond model `name` (see the module docstring)."""
    r = Robot(morphology.builtin(morph), PhysicsConfig(bond_layout=_LAYOUT.get(name, "beam")))
    if name in ("beam", *_LAYOUT):
        return r.model
    spec = mujoco.MjSpec.from_string(r.xml)
    if name == "actuators":
        rest = []
        for t in spec.tendons:
            act = spec.add_actuator(name=t.name, target=t.name, trntype=mujoco.mjtTrn.mjTRN_TENDON)
            act.set_to_position(kp=t.stiffness[0])
            act.ctrllimited = False
            rest.append(t.springlength[0])
            t.stiffness = [0.0, 0.0, 0.0]
        spec.keys[0].ctrl = rest
    else:
        for t in list(spec.tendons):
            spec.delete(t)
    return spec.compile()


def beam_step(robot: Robot):
    """For a kernel robot, what vsr_mj does before each MuJoCo step: `kernels.beam` into `xfrc_applied`."""
    n, nb = robot.n, len(robot.bonds)
    t = robot.tables
    args = (robot.qpos_adr, robot.dof_adr, robot.body_ids, t.bonds, t.n_bonds, np.zeros(1, dtype=np.int64))
    rest, rate, zero, force = np.full((1, nb), robot.s0), np.zeros((1, nb)), np.zeros((1, n, 3)), np.zeros((1, n, 3))
    world, small = Simulation(robot, 1, 1).bonds.world, np.ones((1, nb), dtype=np.int8)

    def before(d: mujoco.MjData) -> None:
        kernels.beam(
            d.qpos[None], d.qvel[None], *args, rest, rate, robot.beam_k, robot.beam_c, world, small, zero, force, d.xfrc_applied[None], True
        )

    return before


def time_steps(models: list[mujoco.MjModel], steps: int, repeat: int, before=None) -> list[tuple[float, dict[str, float]]]:
    """Per model: (wall microseconds per step, {stage: microseconds per step}) of its fastest repetition.

    The models are timed in turn, repetition by repetition, so that the machine's drifts (these
    machines vary by 15-50 % over minutes) fall on all of them alike: compare ratios. `before`:
    per model, None or what runs before each of its steps (timed with it).
    """
    before = before or [None] * len(models)
    datas = []
    for m, hook in zip(models, before):
        m.opt.gravity[:] = 0.0
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        for _ in range(100):
            if hook:
                hook(d)
            mujoco.mj_step(m, d)
        datas.append(d)
    best = [(np.inf, {}) for _ in models]
    for _ in range(repeat):
        for i, (m, d) in enumerate(zip(models, datas)):
            for t in d.timer:
                t.duration, t.number = 0.0, 0
            hook = before[i]
            t0 = time.perf_counter()
            for _ in range(steps):
                if hook:
                    hook(d)
                mujoco.mj_step(m, d)
            wall = (time.perf_counter() - t0) / steps * 1e6
            if wall < best[i][0]:
                best[i] = (wall, {s: d.timer[getattr(mujoco.mjtTimer, f"mjTIMER_{s.upper()}")].duration / steps * 1e6 for s in STAGES})
    return best


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--morph", nargs="+", default=["worm", "biped", "tripod", "block442", "block444"])
    ap.add_argument("--variant", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    ap.add_argument("--steps", type=int, default=20000, help="steps per timed simulation")
    ap.add_argument("--repeat", type=int, default=3, help="timed simulations; the fastest counts")
    args = ap.parse_args(argv)
    print(f"mujoco {mujoco.__version__}; one MjData, mj_step, dt 0.14 ms, euler; {time.strftime('%Y-%m-%d')}")
    print(
        "| morph | voxels | bonds | ntendon | nu | us / step | us / step / voxel | us / step / bond over no bonds | "
        + " | ".join(STAGES)
        + " |"
    )
    print("|---|---|---|---|---|---|---|---|" + "---|" * len(STAGES))
    rows = []
    for morph in args.morph:
        n = morphology.builtin(morph).n
        models = [variant(morph, name) for name in args.variant]
        hooks = [
            beam_step(Robot(morphology.builtin(morph), PhysicsConfig(bond_layout="kernel"))) if v == "kernel" else None
            for v in args.variant
        ]
        timed = list(zip(args.variant, models, time_steps(models, args.steps, args.repeat, hooks)))
        floor = {name: wall for name, _, (wall, _) in timed}.get("no bonds")
        nb = len(morphology.builtin(morph).bonds())
        for name, m, (wall, stages) in timed:
            per_bond = (wall - floor) / nb if floor is not None else float("nan")
            rows.append(dict(morph=morph, variant=name, voxels=n, ntendon=m.ntendon, nu=m.nu, us_step=wall, us_bond=per_bond, **stages))
            print(
                f"| {morph} | {n} | {name} | {m.ntendon} | {m.nu} | {wall:.2f} | {wall / n:.2f} | {per_bond:.3f} | "
                + " | ".join(f"{stages[s]:.2f}" for s in STAGES)
                + " |",
                flush=True,
            )
    return rows


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
