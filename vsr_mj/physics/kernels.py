"""Compiled (numba) per-step kernels: sensing, the controllers' maths, the bonds' drive, the floor.

Sensing (`sensed_sides`, `senses`), the controllers (`mlp`, `sines`, `distributed_mlp`), the sides-to-controls map
and the strain-rate term (`controls`, `rest_rate`, `drive`, `springs`), the divergence check
(`any_warning`), and the centre floor on flat ground (`floor_before`, `floor_after`: the floor
rule's one home) and on a terrain (`terrain_at`, `floor_before_terrain`, `floor_after_terrain`).

They run once per control step for a whole population, so their cost is the framework's
overhead over MuJoCo's own stepping. Each individual's arithmetic is an explicit loop in a fixed
order (no BLAS, no fast-math), so its result never depends on the population size or its place in
the population. Compiled on first use and cached next to this file.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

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
        external: (P, n, 3) other applied force per voxel (N), e.g. the uneven gravity's.
        mass: (n,) kg. k_floor N/m, c_floor N s/m, mu_d, dt s.
        mode: (P, n) int8, written. normal: (P, n) elastic normal force N, written.
        held: (P, n, 2) lateral position before the step, written. xfrc: (P, nbody, 6), written
            for the voxels' bodies (external + floor force).
    """
    P, n = depth_sides.shape
    for p in range(P):
        for i in range(n):
            pen = 0.5 * depth_sides[p, i] - qpos[p, pos_cols[i, 2]]
            _contact(qpos, qvel, pos_cols, vel_cols, body_ids, external, mass, k_floor, c_floor, mu_d, dt, mode, normal, held, xfrc,
                     p, i, pen, 0.0, 0.0, 1.0)  # fmt: skip
    return xfrc


@numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy", inline="always")
def _contact(
    qpos, qvel, pos_cols, vel_cols, body_ids, external, mass, k_floor, c_floor, mu_d, dt, mode, normal, held, xfrc,
    p, i, pen, nx, ny, nz,
):  # fmt: skip
    """The floor rule for voxel i of simulation p, its centre `pen` inside the surface whose unit
    normal is (nx, ny, nz): the one home of the rule, for the flat floor ((0, 0, 1)) and terrains.

    The normal force k pen - c v.n acts along n; a sliding voxel feels mu_d N against its
    velocity in the plane unless that would stop it within the step (then its horizontal
    velocity is zeroed and it is held); a voxel with zero horizontal velocity is at rest
    (`floor_after` decides whether it sticks). On the flat floor each term is the flat rule's,
    value for value (a product with a zero normal component adds zero).
    """
    fx, fy, fz = external[p, i, 0], external[p, i, 1], external[p, i, 2]
    m = FLOOR_FREE
    nf = 0.0
    if pen > 0.0:
        nf = k_floor * pen
        vx, vy, vz = qvel[p, vel_cols[i, 0]], qvel[p, vel_cols[i, 1]], qvel[p, vel_cols[i, 2]]
        vn = vx * nx + vy * ny + vz * nz
        f = nf - c_floor * vn
        fx += f * nx
        fy += f * ny
        fz += f * nz
        tx, ty, tz = vx - vn * nx, vy - vn * ny, vz - vn * nz
        speed = math.sqrt(tx * tx + ty * ty + tz * tz)
        if vx == 0.0 and vy == 0.0:
            m = FLOOR_AT_REST
        elif mu_d * nf * dt < mass[i] * speed:
            m = FLOOR_SLIDING
            fx -= mu_d * nf * tx / speed
            fy -= mu_d * nf * ty / speed
            fz -= mu_d * nf * tz / speed
        else:
            m = FLOOR_STUCK
            qvel[p, vel_cols[i, 0]] = 0.0
            qvel[p, vel_cols[i, 1]] = 0.0
        held[p, i, 0] = qpos[p, pos_cols[i, 0]]
        held[p, i, 1] = qpos[p, pos_cols[i, 1]]
    mode[p, i] = m
    normal[p, i] = nf
    b = body_ids[i]
    xfrc[p, b, 0], xfrc[p, b, 1], xfrc[p, b, 2] = fx, fy, fz


@_jit
def _hold(qpos, qvel, pos_cols, vel_cols, held, p, i):
    """Hold voxel i of simulation p where it was before the step: lateral position back, lateral velocity 0."""
    qpos[p, pos_cols[i, 0]] = held[p, i, 0]
    qpos[p, pos_cols[i, 1]] = held[p, i, 1]
    qvel[p, vel_cols[i, 0]] = 0.0
    qvel[p, vel_cols[i, 1]] = 0.0


@_jit
def floor_after(qpos, qvel, pos_cols, vel_cols, qfrc_passive, qfrc_constraint, external, mu_s, mode, normal, held):
    """Finish a step of `floor_before`: stick voxels at rest whose lateral force is below mu_s N.

    The lateral force on a voxel at lateral rest is what the step just computed at its
    pre-step state (bond springs and dampers, viscosity, voxel contacts) plus `external` (the
    model has no actuators).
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
                fx = qfrc_passive[p, cx] + qfrc_constraint[p, cx] + external[p, i, 0]
                fy = qfrc_passive[p, cy] + qfrc_constraint[p, cy] + external[p, i, 1]
                limit = mu_s * normal[p, i]
                if fx * fx + fy * fy < limit * limit:
                    m = FLOOR_STUCK
            if m == FLOOR_STUCK:
                _hold(qpos, qvel, pos_cols, vel_cols, held, p, i)
    return qpos


@_jit
def terrain_at(heights, x0, y0, inv_dx, inv_dy, x, y):
    """(h, dh/dx, dh/dy) at (x, y): bilinear in heights[r, c] at (x0 + c dx, y0 + r dy).

    Outside the grid the edge continues (the height of the nearest edge point, no slope across it).
    """
    nrow, ncol = heights.shape
    fx = (x - x0) * inv_dx
    fy = (y - y0) * inv_dy
    outx = fx < 0.0 or fx > ncol - 1
    outy = fy < 0.0 or fy > nrow - 1
    fx = min(max(fx, 0.0), ncol - 1.0)
    fy = min(max(fy, 0.0), nrow - 1.0)
    c = min(int(fx), ncol - 2)
    r = min(int(fy), nrow - 2)
    tx, ty = fx - c, fy - r
    h00, h01 = heights[r, c], heights[r, c + 1]
    h10, h11 = heights[r + 1, c], heights[r + 1, c + 1]
    h = (1.0 - ty) * ((1.0 - tx) * h00 + tx * h01) + ty * ((1.0 - tx) * h10 + tx * h11)
    gx = 0.0 if outx else ((1.0 - ty) * (h01 - h00) + ty * (h11 - h10)) * inv_dx
    gy = 0.0 if outy else ((1.0 - tx) * (h10 - h00) + tx * (h11 - h01)) * inv_dy
    return h, gx, gy


@_jit
def floor_before_terrain(
    qpos, qvel, pos_cols, vel_cols, body_ids, depth_sides, external, mass, k_floor, c_floor, mu_d, dt, mode, normal, held, xfrc,
    heights, x0, y0, inv_dx, inv_dy, unit_normal,
):  # fmt: skip
    """`floor_before` on a terrain: the rule in the tangent plane of the surface under each centre.

    The centre's distance from the plane, d = (z - h) n_z, replaces its height z; the normal force
    k (0.5 side - d) - c v.n acts along the unit normal n; a sliding voxel feels mu_d N against
    its velocity in the plane. A voxel counts as at rest when its horizontal velocity is zero (a
    held voxel keeps its x, y, as on the flat floor).

    Args: as `floor_before`, and the terrain grid (`terrain_at`); unit_normal: (P, n, 3), written.
    """
    P, n = depth_sides.shape
    for p in range(P):
        for i in range(n):
            x, y, z = qpos[p, pos_cols[i, 0]], qpos[p, pos_cols[i, 1]], qpos[p, pos_cols[i, 2]]
            h, gx, gy = terrain_at(heights, x0, y0, inv_dx, inv_dy, x, y)
            nz = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
            nx, ny = -gx * nz, -gy * nz
            unit_normal[p, i, 0], unit_normal[p, i, 1], unit_normal[p, i, 2] = nx, ny, nz
            pen = 0.5 * depth_sides[p, i] - (z - h) * nz
            _contact(qpos, qvel, pos_cols, vel_cols, body_ids, external, mass, k_floor, c_floor, mu_d, dt, mode, normal, held, xfrc,
                     p, i, pen, nx, ny, nz)  # fmt: skip
    return xfrc


@_jit
def floor_after_terrain(
    qpos, qvel, pos_cols, vel_cols, qfrc_passive, qfrc_constraint, external, mu_s, mode, normal, held, gravity, mass, unit_normal
):
    """`floor_after` on a terrain: a voxel at rest sticks while the force on it along the surface,
    gravity included, is below mu_s N.

    Args: as `floor_after`, and gravity: (3,) the model's (m/s^2); mass: (n,);
        unit_normal: (P, n, 3) from `floor_before_terrain`.
    """
    P, n = mode.shape
    for p in range(P):
        for i in range(n):
            m = mode[p, i]
            if m == FLOOR_AT_REST:
                cx, cy, cz = vel_cols[i, 0], vel_cols[i, 1], vel_cols[i, 2]
                fx = qfrc_passive[p, cx] + qfrc_constraint[p, cx] + external[p, i, 0] + mass[i] * gravity[0]
                fy = qfrc_passive[p, cy] + qfrc_constraint[p, cy] + external[p, i, 1] + mass[i] * gravity[1]
                fz = qfrc_passive[p, cz] + qfrc_constraint[p, cz] + external[p, i, 2] + mass[i] * gravity[2]
                nx, ny, nz = unit_normal[p, i, 0], unit_normal[p, i, 1], unit_normal[p, i, 2]
                fn = fx * nx + fy * ny + fz * nz
                tx, ty, tz = fx - fn * nx, fy - fn * ny, fz - fn * nz
                t2 = tx * tx + ty * ty + tz * tz
                limit = mu_s * normal[p, i]
                if t2 < limit * limit:
                    m = FLOOR_STUCK
            if m == FLOOR_STUCK:
                _hold(qpos, qvel, pos_cols, vel_cols, held, p, i)
    return qpos


@_jit
def _rotate(q, v0, v1, v2, inverse):
    """q (w, x, y, z) applied to the vector v (or its conjugate, with `inverse`): (3,) tuple."""
    return _qrot(q[0], q[1], q[2], q[3], v0, v1, v2, inverse)


@_jit
def _sel(x0, x1, x2, i):
    """x_i of three numbers."""
    return x0 if i == 0 else (x1 if i == 1 else x2)


@_jit
def _quat_rotvec(w, x, y, z):
    """The rotation vector (rad) of the unit quaternion (w, x, y, z), as (3,) tuple (the short way round)."""
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    f = 2.0 * math.atan2(s, w) / s
    return (f * x, f * y, f * z)


@_jit
def _rotvec(qa, qb):
    """The rotation vector (rad) of conj(qa) qb, in qa's frame: qb relative to qa, as (3,) tuple."""
    w, x, y, z = _relative(qa, qb)
    return _quat_rotvec(w, x, y, z)


@_jit
def _relative(qa, qb):
    """conj(qa) qb (w, x, y, z): qb relative to qa, in qa's frame."""
    aw, ax, ay, az = qa[0], -qa[1], -qa[2], -qa[3]
    bw, bx, by, bz = qb[0], qb[1], qb[2], qb[3]
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@_jit
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    """The quaternion product a b (w, x, y, z)."""
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@_jit
def _qrot(w, x, y, z, v0, v1, v2, inverse):
    """The quaternion (w, x, y, z) applied to the vector v (its conjugate with `inverse`): (3,) tuple."""
    if inverse:
        x, y, z = -x, -y, -z
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    tx = 2.0 * (y * v2 - z * v1)
    ty = 2.0 * (z * v0 - x * v2)
    tz = 2.0 * (x * v1 - y * v0)
    return (v0 + w * tx + (y * tz - z * ty), v1 + w * ty + (z * tx - x * tz), v2 + w * tz + (x * ty - y * tx))


@_jit
def _to_centre_line(d1, d2, d3):
    """The frame of the centre line: the quaternion q_a that turns (d1, d2, d3) onto +1, and rotvec(q_a).

    Voxelyze's `CQuat::FromAngleToPosX` (about an axis normal to both), its small-angle form
    included: where |d2/d1| and |d3/d1| are both below `SMALL_ANGLE_RAD` it is
    (1 - (y^2 + z^2)/2, 0, y, z) with y = d3 / 2 d1, z = -d2 / 2 d1 (unit to second order);
    pointing the other way, a half turn about the second axis. Otherwise the angle is
    theta = atan2(|(d2, d3)|, d1) and w, |(x, y, z)| its half-angle cosine and sine,
    sqrt((1 +- cos theta) / 2) (the engine's acos, sin and cos, with one atan2).

    Returns:
        (w, x, y, z, A1_1, A1_2, A1_3).
    """
    if d1 == 0.0 and d2 == 0.0 and d3 == 0.0:
        return 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    r2, r3 = d2 / d1, d3 / d1
    if -SMALL_ANGLE_RAD < r2 < SMALL_ANGLE_RAD and -SMALL_ANGLE_RAD < r3 < SMALL_ANGLE_RAD:
        y, z = 0.5 * r3, -0.5 * r2
        w = 1.0 - 0.5 * (y * y + z * z)
        e1, e2, e3 = _quat_rotvec(w, 0.0, y, z)
        return w, 0.0, y, z, e1, e2, e3
    norm = math.sqrt(d1 * d1 + d2 * d2 + d3 * d3)
    n1, n2, n3 = d1 / norm, d2 / norm, d3 / norm
    a = math.sqrt(n3 * n3 + n2 * n2)
    theta = math.atan2(a, n1)
    if theta > math.pi - DISCARD_ANGLE_RAD:
        return 0.0, 0.0, 1.0, 0.0, 0.0, math.pi, 0.0
    inv = 1.0 / a
    w = math.sqrt(0.5 * (1.0 + n1))
    sin_half = math.sqrt(max(0.5 * (1.0 - n1), 0.0))
    u2, u3 = n3 * inv, -n2 * inv  # the axis
    return w, 0.0, u2 * sin_half, u3 * sin_half, 0.0, u2 * theta, u3 * theta


# Voxelyze's bond frame switch (its default precision, PREC_MED): `Vec3D.h` and `VXS_BondInternal.h`.
SMALL_ANGLE_RAD = 1.732e-2  # a relative rotation below this is small (about 1 degree)
DISCARD_ANGLE_RAD = 1e-7
HYSTERESIS = 1.1  # how far past a threshold a bond must go to leave the small-angle frame
SMALL_ANGLE_W = math.cos(0.5 * SMALL_ANGLE_RAD)  # the quaternion w of SMALL_ANGLE_RAD
SMALLISH_ANGLE_W = math.cos(0.5 * HYSTERESIS * SMALL_ANGLE_RAD)
BOND_BEND_RAD = 0.05  # (|d2| + |d3|) / d1 below this is a small turn
BOND_EXTENSION = 1.30  # d1 / rest distance below this is a small extension


@_jit
def bond_frame_switch(small, w, d1, d2, d3, rest):
    """Whether a bond is in the small-angle frame this step, from its state of the last one.

    Voxelyze's rule with its hysteresis (`CVXS_BondInternal::CalcLinForce`): a small-angle bond
    leaves the frame when its relative rotation's quaternion w falls to SMALLISH_ANGLE_W, its
    turn (|d2| + |d3|) / d1 exceeds 1.1 BOND_BEND_RAD or its extension d1 / rest exceeds
    1.1 BOND_EXTENSION; a large-angle bond returns when all three are below SMALL_ANGLE_W's
    angle, BOND_BEND_RAD and BOND_EXTENSION.

    Returns:
        (small now, changed).
    """
    turn = (abs(d3) + abs(d2)) / d1
    extension = d1 / rest
    if not small and w > SMALL_ANGLE_W and turn < BOND_BEND_RAD and extension < BOND_EXTENSION:
        return True, True
    if small and (not w > SMALLISH_ANGLE_W or turn > HYSTERESIS * BOND_BEND_RAD or extension > HYSTERESIS * BOND_EXTENSION):
        return False, True
    return small, False


@_jit
def beam(qpos, qvel, qadr, dadr, body_ids, bonds, n_bonds, body, rest, rate, k, c, world, small, external, force, xfrc, write_force):
    """Every bond as one Euler-Bernoulli beam between its two rigid voxels, and each voxel's damping against the world.

    Voxelyze's bond (`CVXS_BondInternal::CalcLinForce`, `AddDampForces`). Bond (i, j, axis)
    works in voxel i's frame, link axis 1 along the bond's lattice axis and 2, 3 the next two
    (cyclic): d = R_i^T (p_j - p_i) is j's position from i and t = rotvec(q_i* q_j) j's rotation
    relative to i. The beam's state is an offset P of j in a bond frame and the rotations A1 of
    i and A2 of j in it. In the small-angle frame (voxel i's): P = (d1 - L, d2, d3), A1 = 0,
    A2 = t, L the mean of the two commanded sides (`rest`). In the large-angle frame (the
    centre line's, `small[p, b]` = 0; where the bond is, `bond_frame_switch`, with
    `world[4]` = 1): the frame q_a that turns d onto axis 1 (`_to_centre_line`), P = (|d| - L, 0,
    0), A1 = rotvec(q_a), A2 = rotvec(q_a q_i* q_j). With k = (a1, a2, b1, b2, b3) = (EA/L, GJ/L,
    12EI/L^3, 6EI/L^2, 2EI/L), the force on i (on j the opposite) and the moments on i and j:

        f_i = (a1 P1,  b1 P2 - b2 (A1_3 + A2_3),  b1 P3 + b2 (A1_2 + A2_2))
        m_i = -(a2 (A1_1 - A2_1),  b2 P3 + b3 (2 A1_2 + A2_2),  -b2 P2 + b3 (2 A1_3 + A2_3))
        m_j = -(a2 (A2_1 - A1_1),  b2 P3 + b3 (A1_2 + 2 A2_2),  -b2 P2 + b3 (A1_3 + 2 A2_3))

    Damping adds the same with the rates of P, A1, A2 and the coefficients c = (ca1, ca2, cb1,
    cb2 in forces, cb2 in moments, cb3), the axial rate less `rate` (the rest distance's rate:
    the `strain_rate` damper; 0 gives `length_rate`). The rates are the exact ones in the small
    frame (u = d' in i's rotating frame, s = w_j - w_i), and to first order in the centre line's
    (P1' = e.u, A1' = -R_a W, A2' = R_a (s - W), W = e x u / |d| the line's turning rate), where
    Voxelyze differences the last two steps; as in Voxelyze, a bond that changes frame has no
    damping in that step.

    The world (`world` = (c_g, beta, dt, I, large_angle)): each voxel feels -c_g v (the global
    damping), and its angular momentum is damped as Voxelyze damps it (`CVXS_Voxel::EulerStep`:
    L <- (1 - beta dt)(L + M dt), M the bonds' moment), by the torque -beta (I w + dt M)
    (I the voxel's inertia), which makes MuJoCo's step give the same.

    Args:
        qpos: (P, nq); qvel: (P, nv). qadr, dadr: (n,) each voxel's free joint's qpos / dof address
            (position, quaternion w x y z; linear velocity, angular velocity in the body frame).
        bonds: (T, nb, 3) i, j, axis of T bodies of one layout, the first n_bonds[tb] of body t;
            body: (P,) each simulation's (T = 1, body = 0 for one robot). rest, rate: (P, nb)
            rest distance (m) and its rate (m/s).
        k: (5,) stiffnesses (N/m, N m/rad, N/m, N, N m/rad). c: (6,) dampings (N s/m, N m s/rad, ...).
        world: (5,) c_g (N s/m), beta (1/s), dt (s), I (kg m^2), large_angle (0 or 1).
        small: (P, nb) int8, each bond's frame (1: small-angle), read and updated.
        body_ids: (n,) each voxel's body. external: (P, n, 3) other forces at the centres (N).
        force: (P, n, 3), written: external + the bonds' forces + the global damping (N, world
            frame), what the floor rule then takes as the voxels' other forces.
        xfrc: (P, nbody, 6): the voxels' torques written (N m, world frame); with `write_force`
            their forces too (where no floor rule writes them).
    """
    P = qpos.shape[0]
    a1, a2, b1, b2, b3 = k[0], k[1], k[2], k[3], k[4]
    ca1, ca2, cb1, cb2f, cb2m, cb3 = c[0], c[1], c[2], c[3], c[4], c[5]
    c_g, beta, dt, inertia, switching = world[0], world[1], world[2], world[3], world[4] != 0.0
    n = body_ids.shape[0]
    qi = np.empty(4)
    qj = np.empty(4)
    for p in range(P):
        for v in range(n):
            o = dadr[v]
            for e in range(3):
                force[p, v, e] = external[p, v, e] - c_g * qvel[p, o + e] if c_g != 0.0 else external[p, v, e]
                xfrc[p, body_ids[v], 3 + e] = 0.0  # the moments are summed in place
        tb = body[p]
        for b in range(n_bonds[tb]):
            i, j, ax = bonds[tb, b, 0], bonds[tb, b, 1], bonds[tb, b, 2]
            oi, oj = qadr[i], qadr[j]
            for e in range(4):
                qi[e] = qpos[p, oi + 3 + e]
                qj[e] = qpos[p, oj + 3 + e]
            vi, vj = dadr[i], dadr[j]
            # in voxel i's frame (body coordinates x, y, z)
            dx, dy, dz = _rotate(qi, qpos[p, oj] - qpos[p, oi], qpos[p, oj + 1] - qpos[p, oi + 1], qpos[p, oj + 2] - qpos[p, oi + 2], True)
            rw, rx, ry, rz = _relative(qi, qj)
            ux, uy, uz = _rotate(qi, qvel[p, vj] - qvel[p, vi], qvel[p, vj + 1] - qvel[p, vi + 1], qvel[p, vj + 2] - qvel[p, vi + 2], True)
            wx, wy, wz = qvel[p, vi + 3], qvel[p, vi + 4], qvel[p, vi + 5]  # i's angular velocity, its own frame
            gx, gy, gz = _rotate(qj, qvel[p, vj + 3], qvel[p, vj + 4], qvel[p, vj + 5], False)  # j's, world
            gx, gy, gz = _rotate(qi, gx, gy, gz, True)  # j's, in i's frame
            # rates in i's rotating frame: d' = u - w_i x d, t' = w_j - w_i
            ux -= wy * dz - wz * dy
            uy -= wz * dx - wx * dz
            uz -= wx * dy - wy * dx
            s = (gx - wx, gy - wy, gz - wz)
            d = (dx, dy, dz)
            u = (ux, uy, uz)
            r1, r2, r3 = ax, (ax + 1) % 3, (ax + 2) % 3  # link axis 1, 2, 3 -> body component
            d1, d2, d3 = d[r1], d[r2], d[r3]
            u1, u2, u3 = u[r1], u[r2], u[r3]
            s1, s2, s3 = s[r1], s[r2], s[r3]
            L = rest[p, b]
            is_small, damped = True, True
            if switching:
                is_small, changed = bond_frame_switch(small[p, b] != 0, rw, d1, d2, d3, L)
                small[p, b] = 1 if is_small else 0
                damped = not changed
            if is_small:  # Pos2 = (d1 - L, d2, d3), Angle1 = 0, Angle2 = t: the force on j, the moments
                t = _quat_rotvec(rw, rx, ry, rz)
                t1, t2, t3 = t[r1], t[r2], t[r3]
                fj1 = -(a1 * (d1 - L))
                fj2 = -(b1 * d2 - b2 * t3)
                fj3 = -(b1 * d3 + b2 * t2)
                mi1 = a2 * t1
                mi2 = -(b2 * d3 + b3 * t2)
                mi3 = b2 * d2 - b3 * t3
                mj1 = -mi1
                mj2 = -(b2 * d3 + 2.0 * b3 * t2)
                mj3 = b2 * d2 - 2.0 * b3 * t3
                if damped:
                    fj1 = -(a1 * (d1 - L) + ca1 * (u1 - rate[p, b]))
                    fj2 = -(b1 * d2 - b2 * t3 + cb1 * u2 - cb2f * s3)
                    fj3 = -(b1 * d3 + b2 * t2 + cb1 * u3 + cb2f * s2)
                    mi1 = a2 * t1 + ca2 * s1
                    mi2 = -(b2 * d3 + b3 * t2 + cb2m * u3 + cb3 * s2)
                    mi3 = b2 * d2 - b3 * t3 + cb2m * u2 - cb3 * s3
                    mj1 = -mi1
                    mj2 = -(b2 * d3 + 2.0 * b3 * t2 + cb2m * u3 + 2.0 * cb3 * s2)
                    mj3 = b2 * d2 - 2.0 * b3 * t3 + cb2m * u2 - 2.0 * cb3 * s3
            else:  # the centre line's frame: Pos2 = (|d| - L, 0, 0), Angle1 = rotvec(q_a), Angle2 = rotvec(q_a q_i* q_j)
                aw, ax1, ax2, ax3, e1, e2, e3 = _to_centre_line(d1, d2, d3)
                length = math.sqrt(dx * dx + dy * dy + dz * dz)
                p1 = length - L
                rv = (rx, ry, rz)  # q_i* q_j in link coordinates: the cyclic relabelling of its vector part
                cw, c1, c2, c3 = _qmul(aw, ax1, ax2, ax3, rw, rv[r1], rv[r2], rv[r3])
                f1, f2, f3 = _quat_rotvec(cw, c1, c2, c3)
                # Force1 on i (f_j = -Force1), and the moments (applied negated, as Voxelyze's CalcTotalMoment)
                fi1 = a1 * p1
                fi2 = -b2 * (e3 + f3)
                fi3 = b2 * (e2 + f2)
                mi1 = a2 * (f1 - e1)
                mi2 = -b3 * (2.0 * e2 + f2)
                mi3 = -b3 * (2.0 * e3 + f3)
                mj1 = a2 * (e1 - f1)
                mj2 = -b3 * (e2 + 2.0 * f2)
                mj3 = -b3 * (e3 + 2.0 * f3)
                if damped:  # the rates, to first order: P1' = e.u, A1' = -R_a W, A2' = R_a (s - W)
                    inv = 1.0 / length
                    n1, n2, n3 = d1 * inv, d2 * inv, d3 * inv
                    v1 = n1 * u1 + n2 * u2 + n3 * u3 - rate[p, b]
                    w1 = (n2 * u3 - n3 * u2) * inv  # W = e x u / |d|, the centre line's turning rate
                    w2 = (n3 * u1 - n1 * u3) * inv
                    w3 = (n1 * u2 - n2 * u1) * inv
                    g1, g2, g3 = _qrot(aw, ax1, ax2, ax3, -w1, -w2, -w3, False)
                    h1, h2, h3 = _qrot(aw, ax1, ax2, ax3, s1 - w1, s2 - w2, s3 - w3, False)
                    fi1 += ca1 * v1
                    fi2 -= cb2f * (g3 + h3)
                    fi3 += cb2f * (g2 + h2)
                    mi1 += ca2 * (h1 - g1)
                    mi2 -= cb3 * (2.0 * g2 + h2)
                    mi3 -= cb3 * (2.0 * g3 + h3)
                    mj1 += ca2 * (g1 - h1)
                    mj2 -= cb3 * (g2 + 2.0 * h2)
                    mj3 -= cb3 * (g3 + 2.0 * h3)
                # out of the centre line's frame, into i's (link axes)
                fj1, fj2, fj3 = _qrot(aw, ax1, ax2, ax3, -fi1, -fi2, -fi3, True)
                mi1, mi2, mi3 = _qrot(aw, ax1, ax2, ax3, mi1, mi2, mi3, True)
                mj1, mj2, mj3 = _qrot(aw, ax1, ax2, ax3, mj1, mj2, mj3, True)
            # back: link axes -> i's frame (body component c is link axis (c - axis) mod 3) -> world
            l0, l1, l2 = (3 - ax) % 3, (4 - ax) % 3, (5 - ax) % 3
            fw = _rotate(qi, _sel(fj1, fj2, fj3, l0), _sel(fj1, fj2, fj3, l1), _sel(fj1, fj2, fj3, l2), False)
            miw = _rotate(qi, _sel(mi1, mi2, mi3, l0), _sel(mi1, mi2, mi3, l1), _sel(mi1, mi2, mi3, l2), False)
            mjw = _rotate(qi, _sel(mj1, mj2, mj3, l0), _sel(mj1, mj2, mj3, l1), _sel(mj1, mj2, mj3, l2), False)
            bi, bj = body_ids[i], body_ids[j]
            for e in range(3):
                force[p, j, e] += fw[e]
                force[p, i, e] -= fw[e]
                xfrc[p, bi, 3 + e] += miw[e]
                xfrc[p, bj, 3 + e] += mjw[e]
        if beta != 0.0:  # Voxelyze's angular momentum damping: (1 - beta dt)(I w + dt M) after the step
            keep = 1.0 - beta * dt
            for v in range(n):
                bv, o = body_ids[v], dadr[v]
                qv = qpos[p, qadr[v] + 3 : qadr[v] + 7]
                ox, oy, oz = _rotate(qv, qvel[p, o + 3], qvel[p, o + 4], qvel[p, o + 5], False)  # w, world
                xfrc[p, bv, 3] = keep * xfrc[p, bv, 3] - beta * inertia * ox
                xfrc[p, bv, 4] = keep * xfrc[p, bv, 4] - beta * inertia * oy
                xfrc[p, bv, 5] = keep * xfrc[p, bv, 5] - beta * inertia * oz
        if write_force:
            for v in range(n):
                for e in range(3):
                    xfrc[p, body_ids[v], e] = force[p, v, e]
    return force


# ---------------------------------------------------------------- the whole evaluation
# `run` inlines the kernels above, and numba caches a function by its own file: so it lives in
# this file, and a change of any kernel recompiles it (a cached `run` in another file would keep
# the kernels it was compiled with).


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
    # uneven gravity: (n_sim, 3) offsets or (0, 3)
    dg,
    # out: the control step each simulation stopped at (n_sim if it ran to the end)
    stopped,
):  # fmt: skip
    """Simulations `sims` from their reset state for n_sim control steps (module docstring).

    Each simulation p's arrays are views of its MjData (`Data`); `models[p]` is its model's
    address. Everything is per simulation, in the order of `Simulation.step` and
    `Evaluator.evaluate`; `stopped[p]` is the control step in which it raised a MuJoCo warning,
    or n_sim.
    """
    nq, nv, nbody, nwarning = sizes[0], sizes[1], sizes[2], sizes[3]
    n = body_ids.shape[0]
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
                wave = math.sin(c_omega_dt * k)
                mlp(w1[p : p + 1], b1[p : p + 1], w2[p : p + 1], b2[p : p + 1], sensed, wave, c_s0, c_delta, sides)
            else:
                sines(rest[p : p + 1], phase[p : p + 1], c_amplitude, c_omega_dt * k, sides)
            clip(sides, lo, hi)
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
        stopped[p] = stop
    return stopped
