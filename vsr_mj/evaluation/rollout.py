"""Whole evaluations in compiled code: no Python between MuJoCo steps.

`Evaluator.evaluate` of a built-in controller (`nonsensing`, `sensing`) on kernel bonds hands
the whole closed loop to `run`, a numba function that calls MuJoCo's `mj_step` itself (through
its C address) on one persistent `MjData` per simulation: every control step the senses, the
controller, the clip, the update order, the bonds' drive, uneven gravity, and every MuJoCo step
the beam, the floor rule and `mj_step`, for n_sim control steps, with nothing returned to the
interpreter until the end. It calls the same kernels (`vsr_mj.physics.kernels`) in the same order as the
stepping of `vsr_mj.physics.simulation.Simulation` (the reference path, which the gym and custom
controllers use), so both give the same result bit for bit (tests/test_rollout.py). Each
simulation runs alone from start to end (its arithmetic never depends on the others), so the
simulations are shared among threads in any way with the same results.

A simulation stops at the end of the control step in whose MuJoCo steps a warning was raised,
as the reference path stops it. A MuJoCo *error* (`mju_error`, e.g. an arena too small for the
contacts) cannot be caught inside compiled code; the Batch path reports those one by one
(`sim.compiled: false` selects it).
"""

from __future__ import annotations

import ctypes
import threading
from pathlib import Path

import mujoco
import numpy as np

from vsr_mj.physics.kernels import DEPTH_COMMANDED, DEPTH_MEASURED, DEPTH_REST, MLP, SINES, run  # noqa: F401  (the loop itself)


def _mujoco_library() -> ctypes.CDLL:
    """libmujoco as the `mujoco` package loaded it (the same copy, so one set of globals)."""
    folder = Path(mujoco.__file__).parent
    found = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib")) + sorted(folder.glob("mujoco*.dll"))
    if not found:
        raise ImportError(f"vsr_mj.evaluation.rollout: no MuJoCo library in {folder}")
    return ctypes.CDLL(str(found[0]))


MJ_STEP = ctypes.cast(_mujoco_library().mj_step, ctypes.c_void_p).value  # void mj_step(const mjModel*, mjData*)


# The MjData arrays `run` reads and writes, by their column in `Data.addresses`.
FIELDS = ("qpos", "qvel", "xfrc_applied", "qfrc_passive", "qfrc_constraint", "warning")


class Data:
    """One persistent MjData per simulation, the addresses `run` needs, and the steps to reset them."""

    def __init__(self, robot, nsim: int):
        self.robot = robot
        self.data = [mujoco.MjData(robot.model) for _ in range(nsim)]
        for d in self.data:  # what `run` reads must exist before its first step
            d.qfrc_passive[:] = 0.0
            d.qfrc_constraint[:] = 0.0
        self.addresses = np.array([[d._address] + [_address(d, f) for f in FIELDS] for d in self.data], dtype=np.int64)
        self.nwarning = len(self.data[0].warning)

    def reset(self, models, rest_key: int, lift: float, pos_z: np.ndarray) -> np.ndarray:
        """Put data 0..len(models)-1 at keyframe `rest_key` of each one's model; their model addresses."""
        for d, m in zip(self.data, models):
            mujoco.mj_resetDataKeyframe(m, d, rest_key)
            if lift:
                d.qpos[pos_z] += lift
        return np.array([m._address for m in models], dtype=np.int64)


def _address(d: mujoco.MjData, field: str) -> int:
    if field == "warning":  # mjWarningStat[mjNWARNING]: (lastinfo, number) int32 pairs, inside mjData itself
        return d._address + _warning_offset()
    return getattr(d, field).ctypes.data


_WARNING_OFFSET: list[int] = []


def _warning_offset() -> int:
    """Where mjData's `warning` array lies in the struct (bytes), found once by writing a mark through the bindings.

    The bindings give the counters as objects with no address; the first two are set to a
    16-byte pattern and the struct is read forward until it is found (it lies inside the
    struct, so nothing past it is read), then they are cleared.
    """
    if _WARNING_OFFSET:
        return _WARNING_OFFSET[0]
    d = mujoco.MjData(mujoco.MjModel.from_xml_string("<mujoco/>"))
    marks = (0x5A5A1234, 0x3C3C5678, 0x13572468, 0x24681357)
    d.warning[0].lastinfo, d.warning[0].number, d.warning[1].lastinfo, d.warning[1].number = marks
    pattern = np.array(marks, dtype=np.int32).tobytes()
    chunk, limit, seen = 1 << 10, 1 << 24, b""  # small chunks: at most 1 KiB read past the mark
    for start in range(0, limit, chunk):
        seen += ctypes.string_at(d._address + start, chunk)
        at = seen.find(pattern)
        if at >= 0:
            if at % 4:
                break
            _WARNING_OFFSET.append(at)
            return at
    raise ImportError("vsr_mj.evaluation.rollout: mjData's warning counters were not found; set sim.compiled=false")


def supported(evaluator) -> str | None:
    """Why `evaluator`'s evaluations cannot run compiled (`run`), or None if they can.

    Of the controllers, those whose policy `policy_args` knows run compiled (the built-in
    sinusoid and network); any other takes the stepwise path, evaluation by evaluation.
    """
    r = evaluator.robot
    if not evaluator.simulation.bonds.compiled:
        return "tendon bonds (physics.bond_layout is not kernel)"
    if r.physics.floor != "centre":
        return "MuJoCo's floor contact (physics.floor: mujoco)"
    return None


class Runner:
    """The compiled path of one `Evaluator`: its MjData, its arguments, its threads."""

    def __init__(self, evaluator):
        self.ev = evaluator
        r = evaluator.robot
        self.data = Data(r, evaluator.capacity)
        sim = evaluator.simulation
        self._pos_z = np.ascontiguousarray(r.index.pos_cols[:, 2])
        self._sizes = np.array([r.model.nq, r.model.nv, r.model.nbody, self.data.nwarning], dtype=np.int64)
        self._stopped = np.empty(evaluator.capacity, dtype=np.int64)
        t = r.terrain
        self._heights = np.ascontiguousarray(t.heights) if t is not None else np.zeros((0, 0))
        self._terrain = np.array([t.x0, t.y0, 1.0 / t.dx, 1.0 / t.dy]) if t is not None else np.zeros(4)
        depth = {"commanded": DEPTH_COMMANDED, "measured": DEPTH_MEASURED, "rest": DEPTH_REST}[r.physics.floor_depth]
        self._floor = (
            sim._floor_k, sim._floor_c, sim._mu_s, sim._mu_d, sim.timestep_s, depth, self._heights, self._terrain, sim._gravity,
        )  # fmt: skip
        self._order = (sim._next_step, sim.strain_rate, sim._inv_period, sim.substeps, evaluator.n_sim)
        self._no_dg = np.zeros((0, 3))
        self._no_com = np.zeros((0, 1, 3))
        self._models = None  # copies of the Batch's per-simulation models, written into at each evaluation

    def models(self, P: int) -> list:
        """Simulations 0..P-1's models as the Batch has them, with any per-simulation fields (`Batch.expand`)."""
        b = self.ev.simulation.batch
        if self._models is None:
            self._models = [b.get_model(p) for p in range(self.ev.capacity)]
        return [b.get_model(p, self._models[p]) for p in range(P)]

    def evaluate(self, P: int, dg: np.ndarray | None, controller, models, com: np.ndarray | None = None) -> np.ndarray:
        """Run P simulations of `controller` (`policy_args` of a bound policy) to the end; their state into the Simulation's rows,
        and the CoM after each control step into rows 1.. of (P, n_sim + 1, 3) `com` where one is given.

        Returns:
            (P,) the control step each stopped at on a MuJoCo warning, n_sim where none.
        """
        ev, sim, r = self.ev, self.ev.simulation, self.ev.robot
        model_addr = self.data.reset(models, r.rest_key, sim._lift, self._pos_z)
        t = sim.tables
        kind, arrays, scalars = controller
        args = (
            MJ_STEP, model_addr, self.data.addresses, self._sizes,
            np.ascontiguousarray(r.qpos_adr), np.ascontiguousarray(r.dof_adr), np.ascontiguousarray(r.body_ids),
            sim._pos_cols, sim._vel_cols, sim._mass, t.bonds, t.n_bonds, t.cols_i, t.cols_j, t.incident, t.inv_degree,
            np.ascontiguousarray(sim.body[:P]), t.rest, r.beam_k, r.beam_c, sim.bonds.world, r.s0,
            *self._floor, *self._order, kind, *arrays, *scalars, ev._lo, ev._hi,
            ev.delay, float(ev.noise[0]), np.uint64(ev.noise[1]),
            self._no_dg if dg is None else np.ascontiguousarray(dg), self._stopped, self._no_com if com is None else com,
        )  # fmt: skip
        chunks = [c for c in np.array_split(np.arange(P), min(ev.nthread, P)) if len(c)]
        if len(chunks) == 1:
            run(chunks[0], *args)
        else:
            errors: list[BaseException] = []

            def work(ids):
                try:
                    run(ids, *args)
                except BaseException as e:  # noqa: BLE001  (re-raised in the caller)
                    errors.append(e)

            threads = [threading.Thread(target=work, args=(c,)) for c in chunks]
            for th in threads:
                th.start()
            for th in threads:
                th.join()
            if errors:
                raise errors[0]
        for p in range(P):  # the end state where the evaluator reads it
            d = self.data.data[p]
            sim.qpos[p] = d.qpos
            sim.qvel[p] = d.qvel
            sim._warning[p] = [(w.lastinfo, w.number) for w in d.warning]
        return self._stopped[:P].copy()


def policy_args(policy):
    """(kind, (rest, phase, w1, b1, w2, b2), (s0, delta_s, amplitude, omega_dt)) of a built-in policy, or None."""
    from vsr_mj.controllers.nonsensing import _SinePolicy
    from vsr_mj.controllers.sensing import _MLPPolicy

    two, three = np.zeros((1, 1)), np.zeros((1, 1, 1))
    if type(policy) is _MLPPolicy:
        layers = tuple(np.ascontiguousarray(a) for a in (policy.w1, policy.b1, policy.w2, policy.b2))
        return MLP, (two, two, *layers), (policy.s0, policy.delta_s, 0.0, policy.omega_dt)
    if type(policy) is _SinePolicy:
        sine = (np.ascontiguousarray(policy.rest), np.ascontiguousarray(policy.phase))
        return SINES, (*sine, three, two, three, two), (0.0, 0.0, policy.amplitude, policy.omega_dt)
    return None
