"""Compiled (numba) per-step kernels: sensing, the sensing MLP, and the sides-to-controls map.

They run once per control step for a whole population, so their cost is the framework's
overhead over MuJoCo's own stepping. Each individual's arithmetic is an explicit loop in a fixed
order (no BLAS, no fast-math), so its result never depends on the population size or its place in
the population. Compiled on first use and cached next to this file.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")


@_jit
def clip(a, lo, hi):
    """Clip `a` to [lo, hi] in place."""
    P, n = a.shape
    for p in range(P):
        for i in range(n):
            a[p, i] = min(max(a[p, i], lo), hi)
    return a


@_jit
def controls(sides, tendon_i, tendon_j, lateral2, out):
    """out[p, t] = sqrt(((sides[p, i_t] + sides[p, j_t]) / 2)^2 + lateral2[t]).

    Args:
        sides: (P, n) target sides (m). tendon_i, tendon_j: (nu,) voxel indices of each tendon's
        bond. lateral2: (nu,) squared lateral site spacing of each tendon (m^2). out: (P, nu).
    """
    P = sides.shape[0]
    for p in range(P):
        for t in range(tendon_i.shape[0]):
            d = 0.5 * (sides[p, tendon_i[t]] + sides[p, tendon_j[t]])
            out[p, t] = math.sqrt(d * d + lateral2[t])
    return out


@_jit
def sensed_sides(qpos, cols_i, cols_j, incident, inv_degree, out):
    """Each voxel's side: mean centre distance to its face neighbours.

    Args:
        qpos: (P, nq). cols_i, cols_j: (nb, 3) qpos columns of each bond's two centres.
        incident: (n, w) bond indices per voxel, padded with nb. inv_degree: (n,).
        out: (P, n), written.
    """
    P, nb = qpos.shape[0], cols_i.shape[0]
    dist = np.empty(nb + 1)
    dist[nb] = 0.0
    for p in range(P):
        for b in range(nb):
            dx = qpos[p, cols_j[b, 0]] - qpos[p, cols_i[b, 0]]
            dy = qpos[p, cols_j[b, 1]] - qpos[p, cols_i[b, 1]]
            dz = qpos[p, cols_j[b, 2]] - qpos[p, cols_i[b, 2]]
            dist[b] = math.sqrt(dx * dx + dy * dy + dz * dz)
        for i in range(incident.shape[0]):
            s = 0.0
            for w in range(incident.shape[1]):
                s += dist[incident[i, w]]
            out[p, i] = s * inv_degree[i]
    return out


@_jit
def senses(qpos, qvel, cols_i, cols_j, incident, inv_degree, vel_cols, prev, fresh, inv_period, out):
    """(side, |v|, |a|) per voxel; a = (v - prev) / period, 0 where `fresh`; prev <- v.

    Args:
        qpos: (P, nq); qvel: (P, nv). vel_cols: (n, 3) qvel columns of each centre's velocity.
        prev: (P, n, 3) previous velocities, updated. fresh: (P,) bool, cleared.
        inv_period: 1 / control period (1/s). out: (P, n, 3), written.
    """
    P, n = qpos.shape[0], vel_cols.shape[0]
    sensed_sides(qpos, cols_i, cols_j, incident, inv_degree, out[:, :, 0])
    for p in range(P):
        for i in range(n):
            vx = qvel[p, vel_cols[i, 0]]
            vy = qvel[p, vel_cols[i, 1]]
            vz = qvel[p, vel_cols[i, 2]]
            out[p, i, 1] = math.sqrt(vx * vx + vy * vy + vz * vz)
            if fresh[p]:
                out[p, i, 2] = 0.0
            else:
                ax = (vx - prev[p, i, 0]) * inv_period
                ay = (vy - prev[p, i, 1]) * inv_period
                az = (vz - prev[p, i, 2]) * inv_period
                out[p, i, 2] = math.sqrt(ax * ax + ay * ay + az * az)
            prev[p, i, 0] = vx
            prev[p, i, 1] = vy
            prev[p, i, 2] = vz
        fresh[p] = False
    return out


@_jit
def mlp(w1, b1, w2, b2, senses, drive, s0, delta_s, out):
    """out[p] = s0 + delta_s tanh(W2 relu(W1 x + b1) + b2), x = (senses[p].ravel(), drive).

    Args:
        w1: (P, h, 3n+1); b1: (P, h); w2: (P, n, h); b2: (P, n). senses: (P, n, 3).
        drive: sin(2 pi f k dt). out: (P, n), written.
    """
    P, h, m = w1.shape
    n = w2.shape[1]
    hidden = np.empty(h)
    for p in range(P):
        for j in range(h):
            a = 0.0
            for i in range(n):
                a += w1[p, j, 3 * i] * senses[p, i, 0]
                a += w1[p, j, 3 * i + 1] * senses[p, i, 1]
                a += w1[p, j, 3 * i + 2] * senses[p, i, 2]
            a += w1[p, j, m - 1] * drive
            a += b1[p, j]
            hidden[j] = a if a > 0.0 else 0.0
        for i in range(n):
            a = 0.0
            for j in range(h):
                a += w2[p, i, j] * hidden[j]
            a += b2[p, i]
            out[p, i] = s0 + delta_s * math.tanh(a)
    return out


@_jit
def sines(rest, phase, amplitude, angle, out):
    """out = rest + amplitude sin(angle + phase), all (P, n)."""
    P, n = rest.shape
    for p in range(P):
        for i in range(n):
            out[p, i] = rest[p, i] + amplitude * math.sin(angle + phase[p, i])
    return out


@_jit
def rest_rate(rest, prev, gain, out):
    """out = rest + gain (rest - prev); prev <- rest. rest, prev, out: (P, nu); gain: (nu,).

    gain[t] = tau_t / control period, tau_t = c_t / k_t of tendon t.

    The controls of a `strain_rate` bond damper: a spring k (rest - length) on a
    tendon of damping c = tau k gives k (rest - length) - c (d length/dt - d rest/dt).
    """
    P, nu = rest.shape
    for p in range(P):
        for t in range(nu):
            r = rest[p, t]
            out[p, t] = r + gain[t] * (r - prev[p, t])
            prev[p, t] = r
    return out


# Floor contact modes of a voxel during one step (`floor_before` / `floor_after`).
FLOOR_FREE = 0  # not touching: no floor force
FLOOR_SLIDING = 1  # sliding: normal force and dynamic friction against its lateral velocity
FLOOR_AT_REST = 2  # touching with zero lateral velocity: sticks if the lateral force allows
FLOOR_STUCK = 3  # held: lateral position and velocity kept through the step


@_jit
def floor_before(
    qpos, qvel, pos_cols, vel_cols, body_ids, depth_sides, external, mass, k_floor, c_floor, mu_d, dt, mode, normal, held, xfrc
):
    """Voxelyze's floor rule (`CalcFloorEffect`) at each voxel's centre, for the horizontal floor z = 0.

    A voxel whose centre is less than half its side above the floor is pushed up with
    k (0.5 side - z) - c v_z, at its centre (no moment). Friction: a sliding voxel feels
    mu_d N against its lateral velocity, unless that would stop it within the step, in which
    case its lateral velocity is zeroed here and it is held (FLOOR_STUCK); a touching voxel at
    lateral rest is FLOOR_AT_REST, decided by `floor_after` once the step's forces are known.

    Args:
        qpos: (P, nq); qvel: (P, nv), lateral velocities of stopping voxels zeroed.
        pos_cols, vel_cols: (n, 3) columns of each voxel's centre and linear velocity.
        body_ids: (n,) MuJoCo body of each voxel. depth_sides: (P, n) sides setting the depth (m).
        external: (n, 3) other applied force per voxel (N), e.g. the uneven gravity's.
        mass: (n,) kg. k_floor N/m, c_floor N s/m, mu_d, dt s.
        mode: (P, n) int8, written. normal: (P, n) elastic normal force N, written.
        held: (P, n, 2) lateral position before the step, written. xfrc: (P, nbody, 6), written
            for the voxels' bodies (external + floor force).
    """
    P, n = depth_sides.shape
    for p in range(P):
        for i in range(n):
            b = body_ids[i]
            fx, fy, fz = external[i, 0], external[i, 1], external[i, 2]
            pen = 0.5 * depth_sides[p, i] - qpos[p, pos_cols[i, 2]]
            m = FLOOR_FREE
            nf = 0.0
            if pen > 0.0:
                nf = k_floor * pen
                fz += nf - c_floor * qvel[p, vel_cols[i, 2]]
                vx, vy = qvel[p, vel_cols[i, 0]], qvel[p, vel_cols[i, 1]]
                speed = math.sqrt(vx * vx + vy * vy)
                if speed == 0.0:
                    m = FLOOR_AT_REST
                elif mu_d * nf * dt < mass[i] * speed:
                    m = FLOOR_SLIDING
                    fx -= mu_d * nf * vx / speed
                    fy -= mu_d * nf * vy / speed
                else:
                    m = FLOOR_STUCK
                    qvel[p, vel_cols[i, 0]] = 0.0
                    qvel[p, vel_cols[i, 1]] = 0.0
                held[p, i, 0] = qpos[p, pos_cols[i, 0]]
                held[p, i, 1] = qpos[p, pos_cols[i, 1]]
            mode[p, i] = m
            normal[p, i] = nf
            xfrc[p, b, 0], xfrc[p, b, 1], xfrc[p, b, 2] = fx, fy, fz
    return xfrc


@_jit
def floor_after(qpos, qvel, pos_cols, vel_cols, qfrc_actuator, qfrc_passive, qfrc_constraint, external, mu_s, mode, normal, held):
    """Finish a step of `floor_before`: stick voxels at rest whose lateral force is below mu_s N.

    The lateral force on a voxel at lateral rest is what the step just computed at its
    pre-step state (bond springs and dampers, viscosity, voxel contacts) plus `external`.
    Below mu_s N it sticks (Voxelyze zeroes its lateral force), as does every FLOOR_STUCK
    voxel: its lateral position is restored and its lateral velocity zeroed. Above, it breaks
    away and keeps the step's motion (no friction this step, as in Voxelyze).

    Args: as `floor_before`; qfrc_*: (P, nv) the step's generalised forces.
    """
    P, n = mode.shape
    for p in range(P):
        for i in range(n):
            m = mode[p, i]
            if m == FLOOR_AT_REST:
                cx, cy = vel_cols[i, 0], vel_cols[i, 1]
                fx = qfrc_actuator[p, cx] + qfrc_passive[p, cx] + qfrc_constraint[p, cx] + external[i, 0]
                fy = qfrc_actuator[p, cy] + qfrc_passive[p, cy] + qfrc_constraint[p, cy] + external[i, 1]
                limit = mu_s * normal[p, i]
                if fx * fx + fy * fy < limit * limit:
                    m = FLOOR_STUCK
            if m == FLOOR_STUCK:
                qpos[p, pos_cols[i, 0]] = held[p, i, 0]
                qpos[p, pos_cols[i, 1]] = held[p, i, 1]
                qvel[p, vel_cols[i, 0]] = 0.0
                qvel[p, vel_cols[i, 1]] = 0.0
    return qpos
