"""Voxelyze's beam, compiled: each bond's forces and moments from its two voxels' poses and velocities
(`beam`), in the small- or large-angle frame (`bond_frame_switch`), with the quaternion helpers it needs."""

from __future__ import annotations

import math

import numpy as np

from vsr_mj.physics.kernels.jit import (
    _jit,
)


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
