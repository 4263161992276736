"""Compiled per-step kernels of control: sensing (`sensed_sides`, `senses`), the controllers' maths (`mlp`,
`sines`, `distributed_mlp`), the sides-to-controls map and the strain-rate term (`controls`,
`rest_rate`, `drive`, `beam_drive`, `springs`), the divergence check (`any_warning`), and two
perturbations of what a controller reads and does (`sensor_noise`, `delay_line`)."""

from __future__ import annotations

import math

import numpy as np

from vsr_mj.physics.kernels.jit import (
    _jit,
)


@_jit
def clip(a, lo, hi):
    """Clip `a` to [lo, hi] in place."""
    P, n = a.shape
    for p in range(P):
        for i in range(n):
            a[p, i] = min(max(a[p, i], lo), hi)
    return a


@_jit
def _rest_length(si, sj, lateral2):
    """A bond's control for its voxels' sides: sqrt(((si + sj) / 2)^2 + lateral2) (the one formula)."""
    d = 0.5 * (si + sj)
    return math.sqrt(d * d + lateral2)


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
            out[p, t] = _rest_length(sides[p, tendon_i[t]], sides[p, tendon_j[t]], lateral2[t])
    return out


@_jit
def sensed_sides(qpos, cols_i, cols_j, n_bonds, incident, inv_degree, body, out):
    """Each voxel's side: mean centre distance to its face neighbours.

    The body tables are stacked for T bodies of one layout (`vsr_mj.physics.group.Tables`), simulation
    p running body[p] (T = 1 and body = 0 for one robot).

    Args:
        qpos: (P, nq). cols_i, cols_j: (T, nb, 3) qpos columns of each bond's two centres, the
        first n_bonds[tb] of body t. incident: (T, n, w) bond indices per voxel, padded with nb.
        inv_degree: (T, n). body: (P,) each simulation's body. out: (P, n), written.
    """
    P, nb = qpos.shape[0], cols_i.shape[1]
    dist = np.empty(nb + 1)
    dist[nb] = 0.0
    for p in range(P):
        tb = body[p]
        for b in range(n_bonds[tb]):
            dx = qpos[p, cols_j[tb, b, 0]] - qpos[p, cols_i[tb, b, 0]]
            dy = qpos[p, cols_j[tb, b, 1]] - qpos[p, cols_i[tb, b, 1]]
            dz = qpos[p, cols_j[tb, b, 2]] - qpos[p, cols_i[tb, b, 2]]
            dist[b] = math.sqrt(dx * dx + dy * dy + dz * dz)
        for i in range(incident.shape[1]):
            s = 0.0
            for w in range(incident.shape[2]):
                s += dist[incident[tb, i, w]]
            out[p, i] = s * inv_degree[tb, i]
    return out


@_jit
def senses(qpos, qvel, cols_i, cols_j, n_bonds, incident, inv_degree, body, vel_cols, prev, fresh, inv_period, out):
    """(side, |v|, |a|) per voxel; a = (v - prev) / period, 0 where `fresh`; prev <- v.

    Args:
        qpos: (P, nq); qvel: (P, nv). cols_i .. body: as `sensed_sides`. vel_cols: (n, 3) qvel
        columns of each centre's velocity. prev: (P, n, 3) previous velocities, updated.
        fresh: (P,) bool, cleared. inv_period: 1 / control period (1/s). out: (P, n, 3), written.
    """
    P, n = qpos.shape[0], vel_cols.shape[0]
    sensed_sides(qpos, cols_i, cols_j, n_bonds, incident, inv_degree, body, out[:, :, 0])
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
def distributed_mlp(w1, b1, w2, b2, senses, centre, scale, drive, neighbours, body, inbox, outbox, s0, delta_s, out):
    """One MLP per individual, applied in every voxel to its own inputs (the distributed controller).

    Voxel i of individual p feeds x = ((senses[p, i] - centre) / scale, drive, then for each
    face direction d = 0..5 the ns signals inbox[p, j, d ^ 1] that its neighbour j =
    neighbours[i, d] sent toward it, 0 where j = -1) to y = tanh(W2 relu(W1 x + b1) + b2):
    out[p, i] = s0 + delta_s y[0], outbox[p, i, d, :] = y[1 + d ns : 1 + (d + 1) ns].

    Args:
        w1: (P, h, 4 + 6 ns); b1: (P, h); w2: (P, 1 + 6 ns, h); b2: (P, 1 + 6 ns).
        senses: (P, n, 3). centre, scale: (3,). drive: sin(2 pi f k dt).
        neighbours: (T, n, 6) voxel index across each face (+x, -x, +y, -y, +z, -z; d ^ 1 is d's
        opposite), -1 for none, of T bodies; body: (P,) each individual's. inbox: (P, n, 6, ns) the signals of the previous step, read.
        outbox: (P, n, 6, ns) this step's signals, written (not `inbox`). out: (P, n), written.
    """
    P, h, m = w1.shape
    n_out = w2.shape[1]
    n, ns = neighbours.shape[1], inbox.shape[3]
    x = np.empty(m)
    hidden = np.empty(h)
    for p in range(P):
        tb = body[p]
        for i in range(n):
            for q in range(3):
                x[q] = (senses[p, i, q] - centre[q]) / scale[q]
            x[3] = drive
            for d in range(6):
                j = neighbours[tb, i, d]
                for s in range(ns):
                    if j >= 0:
                        x[4 + d * ns + s] = inbox[p, j, d ^ 1, s]
                    else:
                        x[4 + d * ns + s] = 0.0
            for a in range(h):
                v = 0.0
                for c in range(m):
                    v += w1[p, a, c] * x[c]
                v += b1[p, a]
                hidden[a] = v if v > 0.0 else 0.0
            for o in range(n_out):
                v = 0.0
                for a in range(h):
                    v += w2[p, o, a] * hidden[a]
                v = math.tanh(v + b2[p, o])
                if o == 0:
                    out[p, i] = s0 + delta_s * v
                else:
                    outbox[p, i, (o - 1) // ns, (o - 1) % ns] = v
    return out


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@_jit
def _mix(x):
    """splitmix64's finaliser: a well-mixed uint64 of a uint64 (a counter-based generator)."""
    x = x + _GOLDEN
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


@_jit
def sensor_noise(senses, sigma, seed, first, k):
    """Each reading times (1 + sigma z), z standard normal: senses (P, n, 3), row q is simulation `first + q`.

    z is a pure function of (seed, the simulation's index, the control step k, the voxel, the
    sensor): a counter-based draw (splitmix64, then Box-Muller), so it does not depend on the
    threads, the order of evaluation or the path (compiled or stepwise) that asks for it.
    """
    P, n = senses.shape[0], senses.shape[1]
    base = _mix(_mix(np.uint64(seed)) ^ np.uint64(k))
    for q in range(P):
        row = _mix(base ^ _mix(np.uint64(first + q)))
        for i in range(n):
            for e in range(3):
                h1 = _mix(row ^ np.uint64(3 * i + e))
                h2 = _mix(h1)
                u1 = (np.float64(h1 >> np.uint64(11)) + 1.0) * (1.0 / 9007199254740992.0)  # (0, 1]
                u2 = np.float64(h2 >> np.uint64(11)) * (1.0 / 9007199254740992.0)  # [0, 1)
                z = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
                senses[q, i, e] *= 1.0 + sigma * z
    return senses


@_jit
def delay_line(sides, line, k):
    """The sides chosen d = line.shape[1] control steps ago in place of those chosen now (P, n), which wait in (P, d, n) `line`."""
    P, n = sides.shape
    j = k % line.shape[1]
    for p in range(P):
        for i in range(n):
            t = line[p, j, i]
            line[p, j, i] = sides[p, i]
            sides[p, i] = t
    return sides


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


@_jit
def drive(sides, tendon_i, tendon_j, lateral2, gain, rate, rest, prev, lengths, spring):
    """The bonds' controls for target sides, written into the springs: `controls`, then `rest_rate`.

    rest = controls(sides); with `rate`, lengths = rest + gain (rest - prev) and prev <- rest,
    else lengths = rest; both ends of each tendon's `springlength` (spring[p, t, 0:2]) <- lengths.

    Args:
        sides: (P, n). tendon_i, tendon_j, lateral2: as `controls`. gain: (nu,) as `rest_rate`.
        rate: bool. rest, prev, lengths: (P, nu), written. spring: (P, nu, 2), written.
    """
    controls(sides, tendon_i, tendon_j, lateral2, rest)
    if rate:
        rest_rate(rest, prev, gain, lengths)
    else:
        lengths[:, :] = rest
    springs(lengths, spring)
    return spring


@_jit
def beam_drive(sides, bonds, n_bonds, body, inv_period, rate_on, rest, prev, rate):
    """Kernel bonds' controls for target sides: rest = (s_i + s_j) / 2 per bond and its rate.

    rest is `controls`' formula with no lateral spacing. With `rate_on` (the `strain_rate`
    damper), rate = (rest - prev) / control period and prev <- rest; else rate = 0.

    Args:
        sides: (P, n). bonds: (T, nb, 3) i, j, axis of T bodies (as `beam`), the first
            n_bonds[tb] of body t; body: (P,) each simulation's. inv_period: 1 / control period
            (1/s). rest, prev, rate: (P, nb), written (the first n_bonds[body[p]] columns).
    """
    P = rest.shape[0]
    for p in range(P):
        tb = body[p]
        for b in range(n_bonds[tb]):
            rest[p, b] = _rest_length(sides[p, bonds[tb, b, 0]], sides[p, bonds[tb, b, 1]], 0.0)
            if rate_on:
                rate[p, b] = (rest[p, b] - prev[p, b]) * inv_period
                prev[p, b] = rest[p, b]
            else:
                rate[p, b] = 0.0
    return rate


@_jit
def springs(lengths, spring):
    """spring[p, t, 0] = spring[p, t, 1] = lengths[p, t]: a linear spring of rest length `lengths`."""
    P, nu = lengths.shape
    for p in range(P):
        for t in range(nu):
            spring[p, t, 0] = lengths[p, t]
            spring[p, t, 1] = lengths[p, t]
    return spring


@_jit
def any_warning(warning, P):
    """Whether any of the first P simulations' MuJoCo warning counters (nsim, nwarn, 2) is set."""
    for p in range(P):
        for w in range(warning.shape[1]):
            if warning[p, w, 1] != 0:
                return True
    return False
