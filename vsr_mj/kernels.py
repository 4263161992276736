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
    """out[p, t] = sqrt(((sides[p, i_t] + sides[p, j_t]) / 2)^2 + lateral2).

    Args:
        sides: (P, n) target sides (m). tendon_i, tendon_j: (nu,) voxel indices of each tendon's
        bond. lateral2: squared lateral site spacing (m^2). out: (P, nu), written.
    """
    P = sides.shape[0]
    for p in range(P):
        for t in range(tendon_i.shape[0]):
            d = 0.5 * (sides[p, tendon_i[t]] + sides[p, tendon_j[t]])
            out[p, t] = math.sqrt(d * d + lateral2)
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
