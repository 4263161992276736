"""Linear stability of a robot's MuJoCo step: will this timestep diverge?

The bonds are stiff and damped; `euler` integrates the tendon damping explicitly, so above a
timestep of about 1 ms for the built-ins (0.5 ms for 4x4x2 blocks) the stiffest bond modes grow
instead of decaying. That limit is a property of the linearised step map: the robot floating at
rest (contacts off, no gravity), its one-step transition matrix (`mjd_transitionFD`, the
configured integrator) and that matrix's spectral radius, which exceeds 1 exactly when some mode
grows. Rigid-body modes have eigenvalue 1. Contacts and gravity shift the closed-loop limit
somewhat (`benchmarks/stability.py` compares both); the linear figure is the quick, model-only
warning.
"""

from __future__ import annotations

import copy
import hashlib
import logging

import mujoco
import numpy as np

from vsr_mj.system.memo import Memo

log = logging.getLogger(__name__)

# Tolerance on the spectral radius: the rigid-body modes' eigenvalue 1 is defective (a Jordan
# block), so finite differences spread it by about sqrt(eps); a growing bond mode crosses it fast.
_TOLERANCE = 1e-4
# The check costs a finite-difference Jacobian and a dense eigen-decomposition of size 2 nv:
# 0.5 s for a 4x4x4 block (nv = 384; one BLAS thread); above this size `warn_if_unstable` skips it.
MAX_CHECKED_DOFS = 600
# The radii this process has computed, keyed by the analysed model's bytes (MuJoCo's binary model:
# the bonds, masses, timestep, keyframes) and its rest keyframe. The same body built again (under
# another controller or gravity, a benchmark's repeats, a gym environment's resets) costs a hash of
# the model (about 1 ms), not a second Jacobian and eigen-decomposition (0.5 s for a 4x4x4 block).
_RADII: Memo[float] = Memo(256)
# Integrators explicit in position, whose limit the linearised step shows. `discrete` is implicit
# in position (and its finite-difference linearisation through the solver is too noisy to judge);
# MuJoCo cannot linearise `rk4`.
CHECKED_INTEGRATORS = ("euler", "implicit", "implicitfast")
# A timestep within this factor of the limit is stable but barely damps the stiffest modes
# (the tripod at 1 ms, its limit 1.02 ms, rings for seconds after a step change): warned too.
MARGIN = 1.1


def spectral_radius(robot, timestep_s: float | None = None, *, damped: bool = True) -> float:
    """Largest |eigenvalue| of the step map of `robot` floating at rest.

    Args:
        robot: a `vsr_mj.body.robot.Robot` (anything with its `model` and `rest_key`).
        timestep_s: the MuJoCo timestep to analyse (default: the robot's).
        damped: False zeroes the tendon damping (the bonds' stiffness alone).
    """
    robot = robot.tendon_form() if hasattr(robot, "tendon_form") else robot  # kernel bonds: their tendon form
    m = copy.copy(robot.model)
    if timestep_s is not None:
        m.opt.timestep = timestep_s
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    m.opt.gravity[:] = 0.0
    if not damped:
        m.tendon_damping[:] = 0.0
    buf = np.empty(mujoco.mj_sizeModel(m), np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return _RADII.get((hashlib.sha256(buf.data).digest(), int(robot.rest_key)), lambda: _radius(m, robot.rest_key))


def _radius(m: mujoco.MjModel, rest_key: int) -> float:
    """Largest |eigenvalue| of the finite-difference step map of `m` at keyframe `rest_key`."""
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, rest_key)
    mujoco.mj_forward(m, d)
    A = np.zeros((2 * m.nv + m.na, 2 * m.nv + m.na))
    mujoco.mjd_transitionFD(m, d, 1e-8, True, A, None, None, None)
    if not np.isfinite(A).all():  # a step so long that one step overflows: unstable beyond measure
        return float("inf")
    return float(np.abs(np.linalg.eigvals(A)).max())


def forget() -> None:
    """Drop the radii this process has computed: each model is analysed anew (a benchmark timing the check)."""
    _RADII.clear()


def is_stable(robot, timestep_s: float | None = None, *, damped: bool = True) -> bool:
    """Whether no mode of the linearised step grows (spectral radius <= 1)."""
    return spectral_radius(robot, timestep_s, damped=damped) <= 1.0 + _TOLERANCE


def stable_timestep(robot, *, damped: bool = True, lo: float = 1e-5, hi: float = 5e-2, rel: float = 0.01) -> float:
    """The largest linearly stable timestep (s), bisected to `rel`; nan if even `lo` is unstable."""
    if not is_stable(robot, lo, damped=damped):
        return float("nan")
    if is_stable(robot, hi, damped=damped):
        return hi
    while hi / lo > 1.0 + rel:
        mid = float(np.sqrt(lo * hi))
        lo, hi = (mid, hi) if is_stable(robot, mid, damped=damped) else (lo, mid)
    return lo


def warn_if_unstable(robot) -> bool:
    """Log a warning naming `sim.timestep_s` if the robot's timestep is linearly unstable, or
    stable by less than `MARGIN`.

    Only `CHECKED_INTEGRATORS` are checked, and robots of at most `MAX_CHECKED_DOFS` degrees of
    freedom (100 voxels).

    Kernel bonds (`bond_layout: kernel`) are checked on their tendon form, the same beam.

    Returns:
        True if it warned.
    """
    robot = robot.tendon_form()
    if robot.sim.integrator not in CHECKED_INTEGRATORS:
        log.debug("integrator %s: timestep stability not checked", robot.sim.integrator)
        return False
    if robot.model.nv > MAX_CHECKED_DOFS:
        log.debug("%d dofs: timestep stability not checked (limit %d)", robot.model.nv, MAX_CHECKED_DOFS)
        return False
    dt = robot.sim.timestep_s
    try:
        # Stable with the margin is stable at dt too: the stable timesteps are those below one limit
        # (what `stable_timestep` bisects), so the common case costs one analysis, not two.
        if is_stable(robot, dt * MARGIN):
            return False
        if is_stable(robot):
            limit = stable_timestep(robot, lo=dt, hi=dt * MARGIN, rel=0.02)
            log.warning(
                "sim.timestep_s = %.3g ms is within %.0f %% of this robot's stability limit of about %.3g ms "
                "(integrator %s; %d voxels): its stiffest bond modes are barely damped, so bodies ring "
                "and some individuals may diverge. Lower sim.timestep_s for this robot.",
                dt * 1e3,
                (MARGIN - 1.0) * 100,
                limit * 1e3,
                robot.sim.integrator,
                robot.n,
            )
            return True
        limit = stable_timestep(robot, hi=dt, rel=0.05)
    except mujoco.FatalError as e:  # a model MuJoCo cannot linearise
        log.debug("timestep stability not checked: %s", e)
        return False
    log.warning(
        "sim.timestep_s = %.3g ms is above this robot's stability limit of about %.3g ms "
        "(integrator %s; %d voxels): its bond modes grow, so expect diverged individuals "
        "(fitness -inf). Lower sim.timestep_s (sim=paper: 0.14 ms).",
        robot.sim.timestep_s * 1e3,
        limit * 1e3,
        robot.sim.integrator,
        robot.n,
    )
    return True
