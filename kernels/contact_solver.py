"""Contact solver: Box2D v3's soft step in 3-D, one constraint (manifold of ≤ 4 points) per thread.

Per substep: integrate velocities → warm start → solve with soft bias → integrate positions →
relax (solve without bias). After the substeps, restitution, then the impulses are stored so that
the next step warm-starts from them (matched by body pair and feature id).

The separation of a point is tracked through the substeps without re-running the narrowphase: each
point is stored in the local frame of both bodies and the current gap is the normal component of
their distance. Lever arms and effective masses stay those of the step start, as in Box2D.
Accumulated impulses (not increments) are clamped: normal ≥ 0, friction inside the Coulomb disk.
"""

import warp as wp

from .common import block_begin, block_end, rotate_by, world_inv_inertia_mul

# The solver is the hot loop: O3 and no adjoints (nothing differentiates through it).
wp.set_module_options({"optimization_level": 3, "enable_backward": False})

MAX_POINTS = wp.constant(4)
mat43 = wp.types.matrix(shape=(4, 3), dtype=wp.float32)  # one vec3 row per manifold point


@wp.func
def soft_coefficients(hertz: float, zeta: float, h: float):
    """(bias rate, mass scale, impulse scale) of a soft constraint, as Box2D's b2MakeSoft."""
    if hertz == 0.0:
        return wp.vec3(0.0, 1.0, 0.0)
    omega = 2.0 * wp.pi * hertz
    a1 = 2.0 * zeta + h * omega
    a2 = h * omega * a1
    a3 = 1.0 / (1.0 + a2)
    return wp.vec3(omega / a1, a2 * a3, a3)


@wp.func
def tangent_basis(n: wp.vec3):
    """A deterministic unit tangent for normal n (so friction warm starting sees the same axes)."""
    t = wp.vec3(0.0)
    if wp.abs(n[0]) >= 0.57735:
        t = wp.vec3(n[1], -n[0], 0.0)
    else:
        t = wp.vec3(0.0, n[2], -n[1])
    return wp.normalize(t)


@wp.func
def effective_mass(inv_ma: float, inv_mb: float, qa: wp.quat, qb: wp.quat, inv_ia: wp.vec3,
                   inv_ib: wp.vec3, ra: wp.vec3, rb: wp.vec3, d: wp.vec3):
    rna = wp.cross(ra, d)
    rnb = wp.cross(rb, d)
    k = inv_ma + inv_mb + wp.dot(rna, world_inv_inertia_mul(qa, inv_ia, rna)) + wp.dot(
        rnb, world_inv_inertia_mul(qb, inv_ib, rnb)
    )
    if k > 0.0:
        return 1.0 / k
    return 0.0


MATCH_DISTANCE = wp.constant(0.05)  # m: how far a point may move and still warm-start


@wp.func
def row_mass(inv_m: float, ja: wp.vec3, ma: wp.vec3, jb: wp.vec3, mb: wp.vec3):
    k = inv_m + wp.dot(ja, ma) + wp.dot(jb, mb)
    if k > 0.0:
        return 1.0 / k
    return 0.0


@wp.func
def find_previous_point(
    a: int, b: int, feature: int, local_a: wp.vec3, local_b: wp.vec3,
    prev_row_offset: wp.array(dtype=int), prev_row_count: wp.array(dtype=int),
    prev_pairs: wp.array(dtype=wp.vec2i), prev_point_count: wp.array(dtype=int),
    prev_feature: wp.array(dtype=int), prev_local_a: wp.array(dtype=wp.vec3),
):
    """Slot of last step's point of the same body pair: the same feature id nearby, or else the
    nearest point (in a's frame) within MATCH_DISTANCE, since a face tie can swap the reference
    face between steps and renumber the features. -1 when none. Pairs live in their owner's row; the owner may
    have been either body."""
    for side in range(2):
        owner = a
        other = b
        mine = local_a
        if side == 1:
            owner = b
            other = a
            mine = local_b
        start = prev_row_offset[owner]
        for q in range(start, start + prev_row_count[owner]):
            pq = prev_pairs[q]
            if pq[1] == other:
                best = int(-1)
                best_d = float(MATCH_DISTANCE)
                for k in range(prev_point_count[q]):
                    s = q * MAX_POINTS + k
                    d = wp.length(prev_local_a[s] - mine)
                    if d < MATCH_DISTANCE and prev_feature[s] == feature:
                        return s
                    if d < best_d:
                        best_d = d
                        best = s
                return best
    return -1


@wp.kernel
def prepare_contacts(
    # inputs
    stride: int,
    dt: wp.array(dtype=float),
    substeps: int,
    contact_hertz: float,
    contact_damping_ratio: float,
    contact_hertz_cap: float,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    manifold_normal: wp.array(dtype=wp.vec3),
    contact_point_a: wp.array(dtype=wp.vec3),
    contact_point_b: wp.array(dtype=wp.vec3),
    contact_feature: wp.array(dtype=int),
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_inv_mass: wp.array(dtype=float),
    body_inv_inertia: wp.array(dtype=wp.vec3),
    body_friction: wp.array(dtype=float),
    body_restitution: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    prev_row_offset: wp.array(dtype=int),
    prev_row_count: wp.array(dtype=int),
    prev_pairs: wp.array(dtype=wp.vec2i),
    prev_point_count: wp.array(dtype=int),
    prev_feature: wp.array(dtype=int),
    prev_local_a: wp.array(dtype=wp.vec3),
    prev_normal_impulse: wp.array(dtype=float),
    prev_tangent_impulse: wp.array(dtype=wp.vec3),
    # outputs
    constraint_active: wp.array(dtype=int),
    manifold_inv_mass: wp.array(dtype=wp.vec2),
    manifold_tangent: wp.array(dtype=wp.vec3),
    manifold_friction: wp.array(dtype=float),
    manifold_restitution: wp.array(dtype=float),
    manifold_soft: wp.array(dtype=wp.vec3),
    contact_local_a: wp.array(dtype=wp.vec3),
    contact_local_b: wp.array(dtype=wp.vec3),
    contact_jacobian_a: wp.array(dtype=wp.mat33),
    contact_jacobian_b: wp.array(dtype=wp.mat33),
    contact_response_a: wp.array(dtype=wp.mat33),
    contact_response_b: wp.array(dtype=wp.mat33),
    contact_mass: wp.array(dtype=wp.vec3),
    contact_impulse: wp.array(dtype=wp.vec3),
    contact_max_normal_impulse: wp.array(dtype=float),
    contact_relative_velocity: wp.array(dtype=float),
):
    for p in range(block_begin(wp.tid(), pair_count[0], stride), block_end(wp.tid(), pair_count[0], stride)):
        if manifold_point_count[p] == 0:
            constraint_active[p] = 0
            continue
        constraint_active[p] = 1
        ab = pairs[p]
        a = ab[0]
        b = ab[1]
        xa = body_position[a]
        xb = body_position[b]
        qa = body_rotation[a]
        qb = body_rotation[b]
        # a sleeping body is an obstacle this step (its island wakes at the end of the step)
        aw_a = float(body_awake[a])
        aw_b = float(body_awake[b])
        ima = body_inv_mass[a] * aw_a
        imb = body_inv_mass[b] * aw_b
        iia = body_inv_inertia[a] * aw_a
        iib = body_inv_inertia[b] * aw_b
        manifold_inv_mass[p] = wp.vec2(ima, imb)
        va = body_linear_velocity[a]
        vb = body_linear_velocity[b]
        wa = body_angular_velocity[a]
        wb = body_angular_velocity[b]
        n = manifold_normal[p]
        t1 = tangent_basis(n)
        t2 = wp.cross(n, t1)
        manifold_tangent[p] = t1
        manifold_friction[p] = wp.sqrt(body_friction[a] * body_friction[b])
        manifold_restitution[p] = wp.max(body_restitution[a], body_restitution[b])
        h = dt[0] / float(substeps)
        # contact hertz is capped by the substep rate; static contacts are stiffer (Box2D v3)
        hertz = wp.min(contact_hertz, contact_hertz_cap / h)
        if ima == 0.0 or imb == 0.0:
            hertz = 2.0 * hertz
        manifold_soft[p] = soft_coefficients(hertz, contact_damping_ratio, h)
        for k in range(manifold_point_count[p]):
            s = p * MAX_POINTS + k
            pa = contact_point_a[s]
            pb = contact_point_b[s]
            mid = 0.5 * (pa + pb)
            ra = mid - xa
            rb = mid - xb
            la = wp.quat_rotate_inv(qa, pa - xa)
            lb = wp.quat_rotate_inv(qb, pb - xb)
            contact_local_a[s] = la
            contact_local_b[s] = lb
            Ja = wp.matrix_from_rows(wp.cross(ra, n), wp.cross(ra, t1), wp.cross(ra, t2))
            Jb = wp.matrix_from_rows(wp.cross(rb, n), wp.cross(rb, t1), wp.cross(rb, t2))
            Ma = wp.matrix_from_rows(world_inv_inertia_mul(qa, iia, Ja[0]), world_inv_inertia_mul(qa, iia, Ja[1]),
                          world_inv_inertia_mul(qa, iia, Ja[2]))
            Mb = wp.matrix_from_rows(world_inv_inertia_mul(qb, iib, Jb[0]), world_inv_inertia_mul(qb, iib, Jb[1]),
                          world_inv_inertia_mul(qb, iib, Jb[2]))
            contact_jacobian_a[s] = Ja
            contact_jacobian_b[s] = Jb
            contact_response_a[s] = Ma
            contact_response_b[s] = Mb
            contact_mass[s] = wp.vec3(
                row_mass(ima + imb, Ja[0], Ma[0], Jb[0], Mb[0]),
                row_mass(ima + imb, Ja[1], Ma[1], Jb[1], Mb[1]),
                row_mass(ima + imb, Ja[2], Ma[2], Jb[2], Mb[2]),
            )
            dv = (vb + wp.cross(wb, rb)) - (va + wp.cross(wa, ra))
            contact_relative_velocity[s] = wp.dot(dv, n)
            contact_max_normal_impulse[s] = 0.0
            imp = wp.vec3(0.0)
            q = find_previous_point(a, b, contact_feature[s], la, lb, prev_row_offset, prev_row_count,
                                    prev_pairs, prev_point_count, prev_feature, prev_local_a)
            if q >= 0:
                tw = prev_tangent_impulse[q]
                imp = wp.vec3(prev_normal_impulse[q], wp.dot(tw, t1), wp.dot(tw, t2))
            contact_impulse[s] = imp


@wp.func
def manifold_bodies(p: int, pairs: wp.array(dtype=wp.vec2i), manifold_inv_mass: wp.array(dtype=wp.vec2)):
    """Bodies of manifold p and their inverse masses this step (0 while asleep or static)."""
    ab = pairs[p]
    m = manifold_inv_mass[p]
    return ab[0], ab[1], m[0], m[1]


@wp.func
def color_slot(t: int, k: int, stride: int, cursor: wp.array(dtype=int), color_start: wp.array(dtype=int),
               color_count: wp.array(dtype=int), color_order: wp.array(dtype=int)):
    """The constraint handled by thread t in its k-th grid-stride turn over the current color."""
    c = cursor[0]
    idx = t + k * stride
    if idx >= color_count[c]:
        return -1
    return color_order[color_start[c] + idx]


@wp.kernel
def warm_start_contacts(
    # inputs
    stride: int,
    contact_capacity: int,
    cursor: wp.array(dtype=int),
    color_start: wp.array(dtype=int),
    color_count: wp.array(dtype=int),
    color_order: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    manifold_inv_mass: wp.array(dtype=wp.vec2),
    manifold_normal: wp.array(dtype=wp.vec3),
    manifold_tangent: wp.array(dtype=wp.vec3),
    contact_response_a: wp.array(dtype=wp.mat33),
    contact_response_b: wp.array(dtype=wp.mat33),
    contact_impulse: wp.array(dtype=wp.vec3),
    body_inv_mass: wp.array(dtype=float),
    # outputs
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
):
    t = wp.tid()
    k = int(0)
    while True:
        p = color_slot(t, k, stride, cursor, color_start, color_count, color_order)
        k += 1
        if p < 0:
            break
        if p >= contact_capacity:
            continue
        a, b, ima, imb = manifold_bodies(p, pairs, manifold_inv_mass)
        n = manifold_normal[p]
        t1 = manifold_tangent[p]
        t2 = wp.cross(n, t1)
        dva = wp.vec3(0.0)
        dwa = wp.vec3(0.0)
        dvb = wp.vec3(0.0)
        dwb = wp.vec3(0.0)
        for j in range(manifold_point_count[p]):
            s = p * MAX_POINTS + j
            imp = contact_impulse[s]
            P = imp[0] * n + imp[1] * t1 + imp[2] * t2
            dva = dva - ima * P
            dvb = dvb + imb * P
            Ma = contact_response_a[s]
            Mb = contact_response_b[s]
            dwa = dwa - (imp[0] * Ma[0] + imp[1] * Ma[1] + imp[2] * Ma[2])
            dwb = dwb + (imp[0] * Mb[0] + imp[1] * Mb[1] + imp[2] * Mb[2])
        if ima > 0.0:
            body_linear_velocity[a] = body_linear_velocity[a] + dva
            body_angular_velocity[a] = body_angular_velocity[a] + dwa
        if imb > 0.0:
            body_linear_velocity[b] = body_linear_velocity[b] + dvb
            body_angular_velocity[b] = body_angular_velocity[b] + dwb


@wp.kernel
def solve_contacts(
    # inputs
    stride: int,
    contact_capacity: int,
    use_bias: int,
    dt: wp.array(dtype=float),
    substeps: int,
    max_push_velocity: float,
    manifold_sweeps: int,
    cursor: wp.array(dtype=int),
    color_start: wp.array(dtype=int),
    color_count: wp.array(dtype=int),
    color_order: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    manifold_inv_mass: wp.array(dtype=wp.vec2),
    manifold_normal: wp.array(dtype=wp.vec3),
    manifold_tangent: wp.array(dtype=wp.vec3),
    manifold_friction: wp.array(dtype=float),
    manifold_soft: wp.array(dtype=wp.vec3),
    contact_separation: wp.array(dtype=float),
    contact_jacobian_a: wp.array(dtype=wp.mat33),
    contact_jacobian_b: wp.array(dtype=wp.mat33),
    contact_response_a: wp.array(dtype=wp.mat33),
    contact_response_b: wp.array(dtype=wp.mat33),
    contact_mass: wp.array(dtype=wp.vec3),
    body_position: wp.array(dtype=wp.vec3),
    body_prev_position: wp.array(dtype=wp.vec3),
    body_delta_rotation: wp.array(dtype=wp.vec3),
    body_inv_mass: wp.array(dtype=float),
    # outputs
    contact_impulse: wp.array(dtype=wp.vec3),
    contact_max_normal_impulse: wp.array(dtype=float),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
):
    """One velocity pass over the current color. Rows (normal, t1, t2) of each point are
    precomputed: the angular Jacobian r × d and the response I⁻¹ (r × d) of both bodies. The gap
    follows the bodies' motion since the step start to first order, through the same rows."""
    t = wp.tid()
    inv_h = float(substeps) / dt[0]
    k = int(0)
    while True:
        p = color_slot(t, k, stride, cursor, color_start, color_count, color_order)
        k += 1
        if p < 0:
            break
        if p >= contact_capacity:
            continue
        a, b, ima, imb = manifold_bodies(p, pairs, manifold_inv_mass)
        n = manifold_normal[p]
        t1 = manifold_tangent[p]
        t2 = wp.cross(n, t1)
        soft = manifold_soft[p]
        dxn = wp.dot(n, (body_position[b] - body_prev_position[b]) - (body_position[a] - body_prev_position[a]))
        dtha = body_delta_rotation[a]
        dthb = body_delta_rotation[b]
        va = body_linear_velocity[a]
        vb = body_linear_velocity[b]
        wa = body_angular_velocity[a]
        wb = body_angular_velocity[b]
        count = manifold_point_count[p]
        base = p * MAX_POINTS
        # poses do not change during a velocity pass: the gaps and biases are computed once
        bias4 = wp.vec4(0.0)
        mscale4 = wp.vec4(1.0)
        iscale4 = wp.vec4(0.0)
        lam4 = wp.vec4(0.0)
        mass4 = wp.vec4(0.0)
        max4 = wp.vec4(0.0)
        # the normal rows of the points, kept in locals for the sweeps
        jna = mat43()
        jnb = mat43()
        rna = mat43()
        rnb = mat43()
        for j in range(MAX_POINTS):  # constant trip counts unroll, so the vec4 lanes stay registers
            if j >= count:
                continue
            s = base + j
            jna[j] = contact_jacobian_a[s][0]
            jnb[j] = contact_jacobian_b[s][0]
            rna[j] = contact_response_a[s][0]
            rnb[j] = contact_response_b[s][0]
            mass4[j] = contact_mass[s][0]
            max4[j] = contact_max_normal_impulse[s]
            sep = contact_separation[s] + dxn + wp.dot(jnb[j], dthb) - wp.dot(jna[j], dtha)
            if sep > 0.0:
                bias4[j] = sep * inv_h  # speculative: allow closing the gap, no more
            elif use_bias != 0:
                bias4[j] = wp.max(soft[0] * sep, -max_push_velocity)
                mscale4[j] = soft[1]
                iscale4[j] = soft[2]
            lam4[j] = contact_impulse[s][0]
        # non-penetration first, so that friction sees this pass's normal impulses. Several sweeps
        # over the points, alternating direction: one fixed-order sweep leaves a bias in how the
        # load spreads over a face, which tilts the box (and tall stacks sway).
        for sweep in range(manifold_sweeps):
            forward = (sweep + use_bias) % 2 == 1
            for jj in range(MAX_POINTS):
                j = jj
                if not forward:
                    j = MAX_POINTS - 1 - jj
                if j >= count:
                    continue
                vn = wp.dot(vb - va, n) + wp.dot(wb, jnb[j]) - wp.dot(wa, jna[j])
                lam_old = lam4[j]
                dpn = -mass4[j] * mscale4[j] * (vn + bias4[j]) - iscale4[j] * lam_old
                new_n = wp.max(lam_old + dpn, 0.0)
                dpn = new_n - lam_old
                lam4[j] = new_n
                max4[j] = wp.max(max4[j], dpn)
                va = va - (ima * dpn) * n
                wa = wa - dpn * rna[j]
                vb = vb + (imb * dpn) * n
                wb = wb + dpn * rnb[j]
        mu = manifold_friction[p]
        for j in range(MAX_POINTS):
            if j >= count:
                continue
            s = base + j
            Ja = contact_jacobian_a[s]
            Jb = contact_jacobian_b[s]
            dvl = vb - va
            vt1 = wp.dot(dvl, t1) + wp.dot(wb, Jb[1]) - wp.dot(wa, Ja[1])
            vt2 = wp.dot(dvl, t2) + wp.dot(wb, Jb[2]) - wp.dot(wa, Ja[2])
            imp = contact_impulse[s]
            m = contact_mass[s]
            f_old = wp.vec2(imp[1], imp[2])
            acc = f_old + wp.vec2(-m[1] * vt1, -m[2] * vt2)
            limit = mu * lam4[j]
            mag = wp.length(acc)
            if mag > limit:
                acc = acc * (limit / mag)
            d = acc - f_old
            contact_impulse[s] = wp.vec3(lam4[j], acc[0], acc[1])
            contact_max_normal_impulse[s] = max4[j]
            Ma = contact_response_a[s]
            Mb = contact_response_b[s]
            va = va - ima * (d[0] * t1 + d[1] * t2)
            wa = wa - (d[0] * Ma[1] + d[1] * Ma[2])
            vb = vb + imb * (d[0] * t1 + d[1] * t2)
            wb = wb + (d[0] * Mb[1] + d[1] * Mb[2])
        if ima > 0.0:
            body_linear_velocity[a] = va
            body_angular_velocity[a] = wa
        if imb > 0.0:
            body_linear_velocity[b] = vb
            body_angular_velocity[b] = wb


@wp.kernel
def apply_restitution(
    # inputs
    stride: int,
    contact_capacity: int,
    threshold: float,
    cursor: wp.array(dtype=int),
    color_start: wp.array(dtype=int),
    color_count: wp.array(dtype=int),
    color_order: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    manifold_inv_mass: wp.array(dtype=wp.vec2),
    manifold_normal: wp.array(dtype=wp.vec3),
    manifold_restitution: wp.array(dtype=float),
    contact_jacobian_a: wp.array(dtype=wp.mat33),
    contact_jacobian_b: wp.array(dtype=wp.mat33),
    contact_response_a: wp.array(dtype=wp.mat33),
    contact_response_b: wp.array(dtype=wp.mat33),
    contact_mass: wp.array(dtype=wp.vec3),
    contact_relative_velocity: wp.array(dtype=float),
    contact_max_normal_impulse: wp.array(dtype=float),
    # outputs
    contact_impulse: wp.array(dtype=wp.vec3),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
):
    """Once per step: points that approached faster than the threshold and carried load bounce
    back to -e times their approach speed."""
    t = wp.tid()
    k = int(0)
    while True:
        p = color_slot(t, k, stride, cursor, color_start, color_count, color_order)
        k += 1
        if p < 0:
            break
        if p >= contact_capacity:
            continue
        e = manifold_restitution[p]
        if e == 0.0:
            continue
        a, b, ima, imb = manifold_bodies(p, pairs, manifold_inv_mass)
        n = manifold_normal[p]
        va = body_linear_velocity[a]
        vb = body_linear_velocity[b]
        wa = body_angular_velocity[a]
        wb = body_angular_velocity[b]
        for j in range(manifold_point_count[p]):
            s = p * MAX_POINTS + j
            v0 = contact_relative_velocity[s]
            if v0 > -threshold or contact_max_normal_impulse[s] == 0.0:
                continue
            vn = wp.dot(vb - va, n) + wp.dot(wb, contact_jacobian_b[s][0]) - wp.dot(wa, contact_jacobian_a[s][0])
            imp = contact_impulse[s]
            dpn = -contact_mass[s][0] * (vn + e * v0)
            new_n = wp.max(imp[0] + dpn, 0.0)
            dpn = new_n - imp[0]
            contact_impulse[s] = wp.vec3(new_n, imp[1], imp[2])
            va = va - (ima * dpn) * n
            wa = wa - dpn * contact_response_a[s][0]
            vb = vb + (imb * dpn) * n
            wb = wb + dpn * contact_response_b[s][0]
        if ima > 0.0:
            body_linear_velocity[a] = va
            body_angular_velocity[a] = wa
        if imb > 0.0:
            body_linear_velocity[b] = vb
            body_angular_velocity[b] = wb


@wp.kernel
def store_impulses(
    # inputs
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    manifold_normal: wp.array(dtype=wp.vec3),
    manifold_tangent: wp.array(dtype=wp.vec3),
    contact_feature: wp.array(dtype=int),
    contact_local_a: wp.array(dtype=wp.vec3),
    contact_impulse: wp.array(dtype=wp.vec3),
    # outputs
    prev_pairs: wp.array(dtype=wp.vec2i),
    prev_point_count: wp.array(dtype=int),
    prev_feature: wp.array(dtype=int),
    prev_local_a: wp.array(dtype=wp.vec3),
    prev_normal_impulse: wp.array(dtype=float),
    prev_tangent_impulse: wp.array(dtype=wp.vec3),
):
    for p in range(block_begin(wp.tid(), pair_count[0], stride), block_end(wp.tid(), pair_count[0], stride)):
        prev_pairs[p] = pairs[p]
        n_pts = manifold_point_count[p]
        prev_point_count[p] = n_pts
        n = manifold_normal[p]
        t1 = manifold_tangent[p]
        t2 = wp.cross(n, t1)
        for j in range(n_pts):
            s = p * MAX_POINTS + j
            imp = contact_impulse[s]
            prev_feature[s] = contact_feature[s]
            prev_local_a[s] = contact_local_a[s]
            prev_normal_impulse[s] = imp[0]
            prev_tangent_impulse[s] = imp[1] * t1 + imp[2] * t2  # world frame survives a new basis


@wp.kernel
def solve_contact_positions(
    # inputs
    stride: int,
    contact_capacity: int,
    baumgarte: float,
    linear_slop: float,
    max_correction: float,
    cursor: wp.array(dtype=int),
    color_start: wp.array(dtype=int),
    color_count: wp.array(dtype=int),
    color_order: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    manifold_inv_mass: wp.array(dtype=wp.vec2),
    manifold_normal: wp.array(dtype=wp.vec3),
    contact_local_a: wp.array(dtype=wp.vec3),
    contact_local_b: wp.array(dtype=wp.vec3),
    body_inv_mass: wp.array(dtype=float),
    body_inv_inertia: wp.array(dtype=wp.vec3),
    # outputs
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
):
    """Non-linear Gauss–Seidel position projection (Box2D v2, Jolt's position iterations).

    Soft contacts settle at a penetration proportional to the load they carry (a spring), so a tall
    stack sinks; this pass pushes each point back to ``linear_slop`` without adding velocity."""
    t = wp.tid()
    k = int(0)
    while True:
        p = color_slot(t, k, stride, cursor, color_start, color_count, color_order)
        k += 1
        if p < 0:
            break
        if p >= contact_capacity:
            continue
        a, b, ima, imb = manifold_bodies(p, pairs, manifold_inv_mass)
        n = manifold_normal[p]
        iia = body_inv_inertia[a] * wp.where(ima > 0.0, 1.0, 0.0)
        iib = body_inv_inertia[b] * wp.where(imb > 0.0, 1.0, 0.0)
        xa = body_position[a]
        xb = body_position[b]
        qa = body_rotation[a]
        qb = body_rotation[b]
        # block-Jacobi over the manifold's points: every point sees the same poses, so the
        # correction does not depend on the order of the points (a fixed order would tilt the box)
        count = manifold_point_count[p]
        dxa = wp.vec3(0.0)
        dxb = wp.vec3(0.0)
        dra = wp.vec3(0.0)
        drb = wp.vec3(0.0)
        for j in range(count):
            s = p * MAX_POINTS + j
            pa = xa + wp.quat_rotate(qa, contact_local_a[s])
            pb = xb + wp.quat_rotate(qb, contact_local_b[s])
            sep = wp.dot(pb - pa, n)
            C = wp.clamp(baumgarte * (sep + linear_slop), -max_correction, 0.0)
            if C < 0.0:
                mid = 0.5 * (pa + pb)
                ra = mid - xa
                rb = mid - xb
                m = effective_mass(ima, imb, qa, qb, iia, iib, ra, rb, n)
                P = (-C * m) * n
                dxa = dxa - ima * P
                dra = dra - world_inv_inertia_mul(qa, iia, wp.cross(ra, P))
                dxb = dxb + imb * P
                drb = drb + world_inv_inertia_mul(qb, iib, wp.cross(rb, P))
        # summed, not averaged: for a face the point masses add up to the body's (4 corners of a
        # cube resting flat each carry a quarter), so the sum moves it by exactly β·C
        xa = xa + dxa
        qa = rotate_by(qa, dra)
        xb = xb + dxb
        qb = rotate_by(qb, drb)
        if ima > 0.0:
            body_position[a] = xa
            body_rotation[a] = qa
        if imb > 0.0:
            body_position[b] = xb
            body_rotation[b] = qb
