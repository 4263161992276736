"""The centre floor, compiled: Voxelyze's floor rule, its one home (`_contact`), on flat ground
(`floor_before`, `floor_after`) and on a terrain (`terrain_at`, `floor_before_terrain`, `floor_after_terrain`)."""

from __future__ import annotations

import math

import numba

from vsr_mj.physics.kernels.jit import (
    _jit,
)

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
