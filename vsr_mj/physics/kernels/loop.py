"""The whole evaluation in compiled code (`run`): MuJoCo's `mj_step` called by its C address on one
MjData per simulation, and the senses, the controller, the drive, the beam and the floor between steps."""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from vsr_mj.physics.kernels.beam import (
    beam,
)
from vsr_mj.physics.kernels.control import (
    beam_drive,
    clip,
    delay_line,
    mlp,
    sensed_sides,
    senses,
    sensor_noise,
    sines,
)
from vsr_mj.physics.kernels.floor import (
    floor_after,
    floor_after_terrain,
    floor_before,
    floor_before_terrain,
)
from vsr_mj.physics.kernels.jit import (
    _jit,
)

# `run` compiles in the kernels of the other modules, and numba checks a cached function against
# its own file only: `vsr_mj.physics.kernels` drops every kernel's cache when any of its files
# changes (`fresh_caches`), so a cached `run` never keeps the kernels it was compiled with.


@intrinsic
def _call_step(typingctx, fn, m, d):
    """Call the C function void f(void*, void*) at address `fn` with the addresses `m`, `d`."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _f64(typingctx, addr):
    """The float64 pointer at address `addr`."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


@intrinsic
def _i32(typingctx, addr):
    """The int32 pointer at address `addr`."""
    sig = types.CPointer(types.int32)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int32)))

    return sig, codegen


SINES, MLP = 0, 1  # controller kinds
DEPTH_COMMANDED, DEPTH_MEASURED, DEPTH_REST = 0, 1, 2  # physics.floor_depth


@_jit
def _views(addresses, p, nq, nv, nbody, nwarning):
    a = addresses[p]
    qpos = numba.carray(_f64(a[1]), (1, nq))
    qvel = numba.carray(_f64(a[2]), (1, nv))
    xfrc = numba.carray(_f64(a[3]), (1, nbody, 6))
    passive = numba.carray(_f64(a[4]), (1, nv))
    constraint = numba.carray(_f64(a[5]), (1, nv))
    warning = numba.carray(_i32(a[6]), (nwarning, 2))
    return qpos, qvel, xfrc, passive, constraint, warning


@_jit
def run(
    sims, mj_step, models, addresses, sizes,
    # the robot and its bodies
    qadr, dadr, body_ids, pos_cols, vel_cols, mass, bonds, n_bonds, cols_i, cols_j, incident, inv_degree, body, rest0,
    beam_k, beam_c, world, s0,
    # the floor
    floor_k, floor_c, mu_s, mu_d, dt, depth_mode, heights, terrain, gravity,
    # the update order and the damper
    next_step, rate_on, inv_period, substeps, n_sim,
    # the controller: kind, the sinusoid's rest and phase (P, n), the MLP's layers, scalars, side limits
    kind, rest, phase, w1, b1, w2, b2, c_s0, c_delta, c_amplitude, c_omega_dt, lo, hi,
    # the controller's perturbations: its command's delay (control steps), its sensors' noise (sigma, seed)
    delay, noise_sigma, noise_seed,
    # uneven gravity: (n_sim, 3) offsets or (0, 3)
    dg,
    # out: the control step each simulation stopped at (n_sim if it ran to the end); the CoM after
    # each control step (P, n_sim + 1, 3), written where it has P rows (row 0 by the caller)
    stopped, com,
):  # fmt: skip
    """Simulations `sims` from their reset state for n_sim control steps (module docstring).

    Each simulation p's arrays are views of its MjData (`Data`); `models[p]` is its model's
    address. Everything is per simulation, in the order of `Simulation.step` and
    `Evaluator.evaluate`; `stopped[p]` is the control step in which it raised a MuJoCo warning,
    or n_sim.
    """
    nq, nv, nbody, nwarning = sizes[0], sizes[1], sizes[2], sizes[3]
    n = body_ids.shape[0]
    record_com = com.shape[0] > 0
    nb = bonds.shape[1]
    terrain_on = heights.shape[0] > 0
    for s in range(sims.shape[0]):
        p = sims[s]
        qpos, qvel, xfrc, passive, constraint, warning = _views(addresses, p, nq, nv, nbody, nwarning)
        tb = body[p : p + 1]
        tbody = body[p]
        # per-simulation state, as `Simulation.restart` leaves it
        lengths = np.empty((1, nb))
        prev_rest = np.empty((1, nb))
        for b in range(nb):
            lengths[0, b] = rest0[tbody, b]
            prev_rest[0, b] = rest0[tbody, b]
        beam_rate = np.zeros((1, nb))
        small = np.ones((1, nb), dtype=np.int8)
        external = np.zeros((1, n, 3))
        force = np.zeros((1, n, 3))
        depth_sides = np.full((1, n), s0)
        queued = np.full((1, n), s0)
        sides = np.empty((1, n))
        mode = np.zeros((1, n), dtype=np.int8)
        normal = np.zeros((1, n))
        held = np.zeros((1, n, 2))
        unit_normal = np.zeros((1, n, 3))
        sensed = np.zeros((1, n, 3))
        prev_v = np.zeros((1, n, 3))
        fresh = np.ones(1, dtype=np.bool_)
        line = np.full((1, max(delay, 1), n), s0)  # `delay_line`: the rest side until the first command acts
        for w in range(nwarning):
            warning[w, 0] = 0
            warning[w, 1] = 0
        for v in range(n):
            for e in range(6):
                xfrc[0, body_ids[v], e] = 0.0
        rest_pending = False
        is_queued = False
        stop = n_sim
        for k in range(n_sim):
            # the controller, from the state after step k - 1
            if kind == MLP:
                senses(qpos, qvel, cols_i, cols_j, n_bonds, incident, inv_degree, tb, vel_cols, prev_v, fresh, inv_period, sensed)
                if noise_sigma != 0.0:
                    sensor_noise(sensed, noise_sigma, noise_seed, p, k)
                wave = math.sin(c_omega_dt * k)
                mlp(w1[p : p + 1], b1[p : p + 1], w2[p : p + 1], b2[p : p + 1], sensed, wave, c_s0, c_delta, sides)
            else:
                sines(rest[p : p + 1], phase[p : p + 1], c_amplitude, c_omega_dt * k, sides)
            clip(sides, lo, hi)
            if delay > 0:
                delay_line(sides, line, k)
            if next_step:
                queued[0, :] = sides[0, :]
                is_queued = True
            else:
                beam_drive(sides, bonds, n_bonds, tb, inv_period, rate_on, lengths, prev_rest, beam_rate)
                rest_pending = False
                if depth_mode == DEPTH_COMMANDED:
                    depth_sides[0, :] = sides[0, :]
            if dg.shape[0] > 0:
                for v in range(n):
                    for e in range(3):
                        external[0, v, e] = mass[v] * dg[k, e]
            # `Simulation.step`
            if rest_pending:
                beam_rate[0, :] = 0.0
                rest_pending = False
            warned = False
            for _ in range(substeps):
                beam(
                    qpos, qvel, qadr, dadr, body_ids, bonds, n_bonds, tb, lengths, beam_rate, beam_k, beam_c, world, small,
                    external, force, xfrc, False,
                )  # fmt: skip
                if depth_mode == DEPTH_MEASURED:
                    sensed_sides(qpos, cols_i, cols_j, n_bonds, incident, inv_degree, tb, depth_sides)
                if terrain_on:
                    floor_before_terrain(
                        qpos, qvel, pos_cols, vel_cols, body_ids, depth_sides, force, mass, floor_k, floor_c, mu_d, dt, mode, normal, held,
                        xfrc, heights, terrain[0], terrain[1], terrain[2], terrain[3], unit_normal,
                    )  # fmt: skip
                else:
                    floor_before(
                        qpos,
                        qvel,
                        pos_cols,
                        vel_cols,
                        body_ids,
                        depth_sides,
                        force,
                        mass,
                        floor_k,
                        floor_c,
                        mu_d,
                        dt,
                        mode,
                        normal,
                        held,
                        xfrc,
                    )
                _call_step(mj_step, models[p], addresses[p, 0])
                if terrain_on:
                    floor_after_terrain(
                        qpos, qvel, pos_cols, vel_cols, passive, constraint, force, mu_s, mode, normal, held, gravity, mass, unit_normal
                    )
                else:
                    floor_after(qpos, qvel, pos_cols, vel_cols, passive, constraint, force, mu_s, mode, normal, held)
                for w in range(nwarning):
                    if warning[w, 1] != 0:
                        warned = True
            if rate_on:
                rest_pending = True
            if is_queued:
                beam_drive(queued, bonds, n_bonds, tb, inv_period, rate_on, lengths, prev_rest, beam_rate)
                rest_pending = False
                if depth_mode == DEPTH_COMMANDED:
                    depth_sides[0, :] = queued[0, :]
                is_queued = False
            if warned:
                stop = k
                break
            if record_com:  # `Robot.com`: the voxels' mean centre, summed in voxel order
                for e in range(3):
                    c = 0.0
                    for v in range(n):
                        c += qpos[0, pos_cols[v, e]]
                    com[p, k + 1, e] = c / n
        stopped[p] = stop
    return stopped
