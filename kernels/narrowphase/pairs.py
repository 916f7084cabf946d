"""The pair routines, in canonical order (a.kind <= b.kind): closed forms, SAT + clipping, GJK."""

import warp as wp

from ..common import SHAPE_BOX, SHAPE_CAPSULE, SHAPE_CONE, SHAPE_CYLINDER, SHAPE_HULL, SHAPE_SPHERE
from .constants import (CAP_SIDES, Convex, DEEP_PENETRATION, FACE_BIAS_ABS, FACE_BIAS_REL, FAR, FEATURE_SIN,
                        PROXIMAL_GAP, PROXIMAL_ITERATIONS, SNAP_TOL, mat16x3, vec16, vec16i)
from .geometry import any_perpendicular, basis, clamp_box, closest_segment_segment, sgn, vabs
from .support import face_normal_toward, separation_along, support_core, support_feature
from .manifold import feature_manifold, push_candidate
from .gjk import empty_manifold, gjk_distance, try_axis

wp.set_module_options({"enable_backward": False})  # contact generation is not differentiated


@wp.func
def collide_box_box(a: Convex, b: Convex, margin: float, scale: float):
    ha = wp.vec3(a.params[0], a.params[1], a.params[2])
    hb = wp.vec3(b.params[0], b.params[1], b.params[2])
    RaT = wp.transpose(wp.quat_to_matrix(a.rot))  # rows = a's axes
    RbT = wp.transpose(wp.quat_to_matrix(b.rot))
    d = b.pos - a.pos
    da = RaT * d
    db = RbT * d
    # |a_i . b_j|, padded so that near-parallel edges do not produce false separating axes
    Cabs = wp.mat33(0.0)
    for i in range(3):
        for j in range(3):
            Cabs[i, j] = wp.abs(wp.dot(RaT[i], RbT[j])) + 1.0e-6
    CabsT = wp.transpose(Cabs)

    sa = float(-FAR)
    ka = int(0)
    sb = float(-FAR)
    kb = int(0)
    for i in range(3):
        s = wp.abs(da[i]) - ha[i] - wp.dot(hb, Cabs[i])
        if s > sa:
            sa = s
            ka = i
        s = wp.abs(db[i]) - wp.dot(ha, CabsT[i]) - hb[i]
        if s > sb:
            sb = s
            kb = i
    se = float(-FAR)
    ei = int(0)
    ej = int(0)
    ne = wp.vec3(0.0, 1.0, 0.0)
    for i in range(3):
        for j in range(3):
            L = wp.cross(RaT[i], RbT[j])
            ll = wp.length(L)
            if ll > 1.0e-4:
                L = L / ll
                s = wp.abs(wp.dot(L, d)) - wp.dot(ha, vabs(RaT * L)) - wp.dot(hb, vabs(RbT * L))
                if s > se:
                    se = s
                    ei = i
                    ej = j
                    ne = L

    n = RaT[ka] * sgn(da[ka])
    s_core = sa
    hint = int(1)
    if sb > sa + 0.005 * wp.abs(sa) + 1.0e-5 * scale:
        n = RbT[kb] * sgn(db[kb])
        s_core = sb
        hint = 2
    if se > s_core + FACE_BIAS_REL * wp.abs(s_core) + FACE_BIAS_ABS * scale:
        n = ne * sgn(wp.dot(ne, d))
        hint = 3
    s_core = separation_along(a, b, n)  # exact, without the padding of Cabs
    if s_core >= margin:
        return empty_manifold(n, s_core)
    if s_core > 0.0:
        # apart: when the closest features are vertex-vertex or vertex-edge, the gap exceeds every
        # SAT axis; GJK gives the exact distance (and never a worse axis)
        dist, v, pa, pb, overlap, n_face = gjk_distance(a, b, wp.vec3(0.0))
        if overlap == 0 and dist > 1.0e-12:
            n_gjk = v / dist
            s_gjk = separation_along(a, b, n_gjk)
            s_face = separation_along(a, b, n_face)
            if s_face > s_gjk:
                n_gjk = n_face
                s_gjk = s_face
            if s_gjk > s_core + 1.0e-7 * scale:
                if s_gjk >= margin:
                    return empty_manifold(n_gjk, s_gjk)
                return feature_manifold(a, b, n_gjk, s_gjk, pb, 0, margin, scale)

    # the deepest point of b's core: b's support point when a's face is the reference; when b's
    # face is, any point of that face supports -n, so take a's support point moved onto b's plane
    witness = support_core(b, -n)
    if hint == 2:
        witness = support_core(a, n) + s_core * n
    if hint == 3:
        # the two supporting edges; the contact is at their closest points
        ca = a.pos
        cb = b.pos
        for m in range(3):
            if m != ei:
                ca += RaT[m] * (sgn(wp.dot(n, RaT[m])) * ha[m])
            if m != ej:
                cb += RbT[m] * (-sgn(wp.dot(n, RbT[m])) * hb[m])
        ea = RaT[ei] * ha[ei]
        eb = RbT[ej] * hb[ej]
        s, t = closest_segment_segment(ca - ea, ca + ea, cb - eb, cb + eb)
        witness = cb - eb + t * (2.0 * eb)
    return feature_manifold(a, b, n, s_core, witness, hint, margin, scale)


@wp.func
def collide_box_sphere(a: Convex, b: Convex, margin: float):
    h = wp.vec3(a.params[0], a.params[1], a.params[2])
    c = wp.quat_rotate_inv(a.rot, b.pos - a.pos)
    q = clamp_box(c, h)
    dv = c - q
    dist = wp.length(dv)
    n_l = wp.vec3(0.0)
    if dist > 1.0e-6 * wp.length(h):
        n_l = dv / dist
    else:
        # centre inside: leave through the nearest face
        depth = h - vabs(c)
        k = int(0)
        if depth[1] < depth[0] and depth[1] <= depth[2]:
            k = 1
        elif depth[2] < depth[0] and depth[2] < depth[1]:
            k = 2
        n_l = basis(k) * sgn(c[k])
        dist = -depth[k]
    n = wp.quat_rotate(a.rot, n_l)
    sep = dist - b.radius
    P = mat16x3()
    S = vec16()
    F = vec16i()
    nc = int(0)
    P, S, F, nc = push_candidate(P, S, F, nc, b.pos - b.radius * n, sep, 0, margin)
    return nc, n, P, S, F


@wp.func
def segment_box_closest_t(p0: wp.vec3, seg: wp.vec3, h: wp.vec3):
    """argmin over t in [0, 1] of the squared distance of p0 + t seg to the box [-h, h]: that
    function is convex and C1, so bisection on its monotone derivative is exact to float32."""
    x0 = p0 - clamp_box(p0, h)
    if wp.dot(x0, seg) >= 0.0:
        return 0.0
    p1 = p0 + seg
    x1 = p1 - clamp_box(p1, h)
    if wp.dot(x1, seg) <= 0.0:
        return 1.0
    lo = float(0.0)
    hi = float(1.0)
    for _it in range(32):
        mid = 0.5 * (lo + hi)
        pm = p0 + mid * seg
        xm = pm - clamp_box(pm, h)
        if wp.dot(xm, seg) < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@wp.func
def box_capsule_normal(a: Convex, b: Convex, scale: float):
    """Box a against the segment core of b: (normal, core separation, deepest point of the segment,
    reference hint for feature_manifold)."""
    h = wp.vec3(a.params[0], a.params[1], a.params[2])
    hh = b.params[1]
    u_l = wp.quat_rotate_inv(a.rot, wp.quat_rotate(b.rot, wp.vec3(0.0, 1.0, 0.0)))
    c_l = wp.quat_rotate_inv(a.rot, b.pos - a.pos)
    p0 = c_l - hh * u_l
    seg = 2.0 * hh * u_l
    t = segment_box_closest_t(p0, seg, h)
    q = p0 + t * seg
    dv = q - clamp_box(q, h)
    dist = wp.length(dv)
    n_l = wp.vec3(0.0)
    s_core = float(0.0)
    w_l = q
    hint = int(0)
    if dist > 1.0e-5 * scale:
        n_l = dv / dist
        s_core = dist
    else:
        # the core pierces the box: SAT over the zonotope's axes (box faces, box edge x segment)
        sf = float(-FAR)
        kf = int(0)
        for k in range(3):
            s = wp.abs(c_l[k]) - h[k] - hh * wp.abs(u_l[k])
            if s > sf:
                sf = s
                kf = k
        se = float(-FAR)
        ke = int(0)
        le = wp.vec3(0.0, 1.0, 0.0)
        for k in range(3):
            L = wp.cross(basis(k), u_l)
            ll = wp.length(L)
            if ll > 1.0e-4:
                L = L / ll
                s = wp.abs(wp.dot(L, c_l)) - wp.dot(h, vabs(L))
                if s > se:
                    se = s
                    ke = k
                    le = L
        n_l = basis(kf) * sgn(c_l[kf])
        s_core = sf
        hint = 1
        w_l = wp.where(wp.dot(n_l, u_l) >= 0.0, p0, p0 + seg)
        if se > sf + FACE_BIAS_REL * wp.abs(sf) + FACE_BIAS_ABS * scale:
            n_l = le * sgn(wp.dot(le, c_l))
            s_core = se
            hint = 3
            # the box edge along axis ke that supports n, and the segment point closest to it
            ce = wp.vec3(0.0)
            for m in range(3):
                if m != ke:
                    ce += basis(m) * (sgn(n_l[m]) * h[m])
            ee = basis(ke) * h[ke]
            s1, t1 = closest_segment_segment(p0, p0 + seg, ce - ee, ce + ee)
            w_l = p0 + s1 * seg
    return wp.quat_rotate(a.rot, n_l), s_core, a.pos + wp.quat_rotate(a.rot, w_l), hint


@wp.func
def collide_box_capsule(a: Convex, b: Convex, margin: float, scale: float):
    n, s_core, witness, hint = box_capsule_normal(a, b, scale)
    if s_core - b.radius >= margin:
        return empty_manifold(n, s_core - b.radius)
    return feature_manifold(a, b, n, s_core, witness, hint, margin, scale)


@wp.func
def collide_sphere_sphere(a: Convex, b: Convex, margin: float):
    d = b.pos - a.pos
    dist = wp.length(d)
    n = wp.vec3(0.0, 1.0, 0.0)  # coincident centres: any direction is a minimum
    if dist > 1.0e-9 * (a.radius + b.radius):
        n = d / dist
    P = mat16x3()
    S = vec16()
    F = vec16i()
    nc = int(0)
    sep = dist - a.radius - b.radius
    P, S, F, nc = push_candidate(P, S, F, nc, b.pos - b.radius * n, sep, 0, margin)
    return nc, n, P, S, F


@wp.func
def collide_sphere_capsule(a: Convex, b: Convex, margin: float):
    axis = wp.quat_rotate(b.rot, wp.vec3(0.0, b.params[1], 0.0))
    p0 = b.pos - axis
    s, t = closest_segment_segment(a.pos, a.pos, p0, b.pos + axis)
    q = p0 + t * (2.0 * axis)
    d = q - a.pos
    dist = wp.length(d)
    n = wp.vec3(0.0)
    if dist > 1.0e-9 * (a.radius + b.radius):
        n = d / dist
    else:
        n = any_perpendicular(axis)
    P = mat16x3()
    S = vec16()
    F = vec16i()
    nc = int(0)
    P, S, F, nc = push_candidate(P, S, F, nc, q - b.radius * n, dist - a.radius - b.radius, 0, margin)
    return nc, n, P, S, F


@wp.func
def collide_sphere_cylinder(a: Convex, b: Convex, margin: float):
    r = b.params[0]
    hh = b.params[1]
    c = wp.quat_rotate_inv(b.rot, a.pos - b.pos)
    rho = wp.sqrt(c[0] * c[0] + c[2] * c[2])
    ex = float(1.0)
    ez = float(0.0)
    if rho > 1.0e-12:
        ex = c[0] / rho
        ez = c[2] / rho
    q = wp.vec3(c[0], wp.clamp(c[1], -hh, hh), c[2])
    if rho > r:
        q = wp.vec3(r * ex, q[1], r * ez)
    dv = c - q
    dist = wp.length(dv)
    outward = wp.vec3(0.0)  # cylinder -> sphere centre, local
    if dist > 1.0e-6 * (r + hh):
        outward = dv / dist
    else:
        # centre inside: leave through the cap or the side, whichever is nearer
        depth_cap = hh - wp.abs(c[1])
        depth_side = r - rho
        if depth_cap <= depth_side:
            outward = wp.vec3(0.0, sgn(c[1]), 0.0)
            q = wp.vec3(c[0], sgn(c[1]) * hh, c[2])
            dist = -depth_cap
        else:
            outward = wp.vec3(ex, 0.0, ez)
            q = wp.vec3(r * ex, c[1], r * ez)
            dist = -depth_side
    n = -wp.quat_rotate(b.rot, outward)
    P = mat16x3()
    S = vec16()
    F = vec16i()
    nc = int(0)
    pb = b.pos + wp.quat_rotate(b.rot, q)
    P, S, F, nc = push_candidate(P, S, F, nc, pb, dist - a.radius, 0, margin)
    return nc, n, P, S, F


@wp.func
def capsule_capsule_normal(a: Convex, b: Convex, scale: float):
    """Segment cores of a and b: (normal, core separation, closest point on b's segment)."""
    axa = wp.quat_rotate(a.rot, wp.vec3(0.0, a.params[1], 0.0))
    axb = wp.quat_rotate(b.rot, wp.vec3(0.0, b.params[1], 0.0))
    s, t = closest_segment_segment(a.pos - axa, a.pos + axa, b.pos - axb, b.pos + axb)
    qa = a.pos - axa + s * (2.0 * axa)
    qb = b.pos - axb + t * (2.0 * axb)
    dv = qb - qa
    dist = wp.length(dv)
    n = wp.vec3(0.0)
    s_core = float(0.0)
    if dist > 1.0e-6 * scale:
        n = dv / dist
        s_core = dist
    else:
        # the cores cross: push apart perpendicular to both axes
        d = b.pos - a.pos
        n = wp.cross(axa, axb)
        if wp.length(n) <= 1.0e-3 * wp.length(axa) * wp.length(axb):
            n = d - (wp.dot(d, axa) / wp.max(wp.dot(axa, axa), 1.0e-30)) * axa
            if wp.length(n) <= 1.0e-6 * scale:
                n = any_perpendicular(axa)
        n = wp.normalize(n)
        if wp.dot(n, d) < 0.0:
            n = -n
        s_core = separation_along(a, b, n)
    return n, s_core, qb


@wp.func
def collide_capsule_capsule(a: Convex, b: Convex, margin: float, scale: float):
    n, s_core, witness = capsule_capsule_normal(a, b, scale)
    if s_core - a.radius - b.radius >= margin:
        return empty_manifold(n, s_core - a.radius - b.radius)
    return feature_manifold(a, b, n, s_core, witness, 3, margin, scale)


@wp.func
def as_capsule(s: Convex):
    """A cylinder's side is the side of the capsule on its axis: same radius and half height."""
    c = s
    if s.kind == SHAPE_CYLINDER:
        c.kind = SHAPE_CAPSULE
        c.radius = s.params[0]
    return c


@wp.func
def proximal_normal(a: Convex, b: Convex, u_start: wp.vec3, s_start: float, scale: float):
    """Local maximum of s(n) near u_start: shift b along u until the cores are PROXIMAL_GAP * scale
    apart, take GJK's closest direction of the shifted pair as the next u. Each step raises s
    (s(m) >= s(u) + t (1 - m.u)); apart pairs are done after one exact GJK distance.
    Returns (normal, s along it, point of b's core deepest along -normal)."""
    u = u_start
    su = s_start
    n = u
    sn = su
    wb = support_core(b, -u)
    gap = PROXIMAL_GAP * scale
    for _it in range(PROXIMAL_ITERATIONS):
        t = wp.max(gap - su, 0.0)
        shift = t * u
        dist, v, pa, pb, overlap, n_face = gjk_distance(a, b, shift)
        if overlap == 1 or dist <= 1.0e-12:
            break
        m = v / dist
        sm = separation_along(a, b, m)
        s_face = separation_along(a, b, n_face)
        if s_face > sm:
            m = n_face
            sm = s_face
        improved = sm > sn
        if improved:
            n = m
            sn = sm
        if improved or _it == 0:
            wb = pb - shift
        if t == 0.0 or not improved or sm <= su + 1.0e-7 * scale:
            break  # t == 0: the pair was apart and GJK gave the exact distance
        u = m
        su = sm
    return n, sn, wb


@wp.func
def collide_convex(a: Convex, b: Convex, margin: float, scale: float):
    """General pair (used for cylinder vs box, capsule, cylinder): SAT start, proximal GJK, features."""
    # start: the best of the shapes' axes, their cross products and the centre line
    u = wp.vec3(0.0, 1.0, 0.0)
    su = float(-FAR)
    u2 = wp.vec3(1.0, 0.0, 0.0)
    su2 = float(-FAR)
    d = b.pos - a.pos
    u, su, u2, su2 = try_axis(a, b, d, u, su, u2, su2)
    for i in range(3):
        ai = wp.quat_rotate(a.rot, basis(i))
        u, su, u2, su2 = try_axis(a, b, ai, u, su, u2, su2)
        u, su, u2, su2 = try_axis(a, b, wp.quat_rotate(b.rot, basis(i)), u, su, u2, su2)
        for j in range(3):
            bj = wp.quat_rotate(b.rot, basis(j))
            u, su, u2, su2 = try_axis(a, b, wp.cross(ai, bj), u, su, u2, su2)
    # a hull's faces are its own axes: the face of each that looks at the other
    if a.kind == SHAPE_HULL:
        has_a, fa = face_normal_toward(a, d)
        u, su, u2, su2 = try_axis(a, b, fa, u, su, u2, su2)
    if b.kind == SHAPE_HULL:
        has_b, fb = face_normal_toward(b, -d)
        u, su, u2, su2 = try_axis(a, b, -fb, u, su, u2, su2)
    if su - a.radius - b.radius >= margin:  # s(u) is a lower bound of the distance
        return empty_manifold(u, su - a.radius - b.radius)
    n, sn, wb = proximal_normal(a, b, u, su, scale)
    if sn < -DEEP_PENETRATION * scale:
        # deep overlap: the depth has several local maxima; try again from the centre line and from
        # the best start axis that points elsewhere
        for k in range(2):
            uk = u2
            sk = su2
            if k == 0:
                uk = d
                sk = float(-FAR)
                if wp.length(d) > 1.0e-6 * scale:
                    uk = wp.normalize(d)
                    sk = separation_along(a, b, uk)
            if sk > -FAR:
                nk, snk, wbk = proximal_normal(a, b, uk, sk, scale)
                if snk > sn:
                    n = nk
                    sn = snk
                    wb = wbk
    # polish: where a cylinder touches with its side it is locally the capsule on its axis, whose
    # closed form is exact where GJK's normal is only good to ~sqrt(float eps) on curved contacts;
    # taken only for a true side contact that loses no separation (rim and cap contacts keep GJK's)
    # (a cone's side is no capsule's, nor is a hull a box: their pairs keep GJK's normal)
    if a.kind != SHAPE_CONE and b.kind != SHAPE_CONE and a.kind != SHAPE_HULL and b.kind != SHAPE_HULL:
        ca = as_capsule(a)
        cb = as_capsule(b)
        n_c = n
        s_c = float(0.0)
        w_c = wb
        if ca.kind == SHAPE_BOX:
            n_c, s_c, w_c, hint_c = box_capsule_normal(ca, cb, scale)
        else:
            n_c, s_c, w_c = capsule_capsule_normal(ca, cb, scale)
        s_cyl = separation_along(a, b, n_c)
        # a side contact: the capsule is exactly as far as the cylinder (a rounded end would be nearer)
        side = wp.abs((s_c - ca.radius - cb.radius) - (s_cyl - a.radius - b.radius)) <= 1.0e-6 * scale
        if side and s_cyl >= sn - 1.0e-7 * scale:
            n = n_c
            sn = s_cyl
            wb = w_c - wp.where(b.kind == SHAPE_CYLINDER, cb.radius, 0.0) * n_c
    if sn - a.radius - b.radius >= margin:
        return empty_manifold(n, sn - a.radius - b.radius)
    return feature_manifold(a, b, n, sn, wb, 0, margin, scale)


@wp.func
def collide_plane(a: Convex, b: Convex, margin: float, scale: float):
    """Any non-plane shape a against the plane b: a's deepest core points, projected onto the plane."""
    np_w = wp.quat_rotate(b.rot, wp.vec3(b.params[0], b.params[1], b.params[2]))
    level = b.params[3] + wp.dot(np_w, b.pos)  # plane n.x = level, solid below
    n = -np_w
    ra = a.radius
    P = mat16x3()
    S = vec16()
    F = vec16i()
    nc = int(0)
    if a.kind == SHAPE_BOX:
        for k in range(8):
            corner = wp.vec3(
                wp.where((k & 1) != 0, a.params[0], -a.params[0]),
                wp.where((k & 2) != 0, a.params[1], -a.params[1]),
                wp.where((k & 4) != 0, a.params[2], -a.params[2]),
            )
            x = a.pos + wp.quat_rotate(a.rot, corner)
            height = wp.dot(np_w, x) - level
            P, S, F, nc = push_candidate(P, S, F, nc, x - height * np_w, height, k, margin)
    elif a.kind == SHAPE_SPHERE:
        height = wp.dot(np_w, a.pos) - level
        P, S, F, nc = push_candidate(P, S, F, nc, a.pos - height * np_w, height - ra, 0, margin)
    elif a.kind == SHAPE_CAPSULE:
        # both ends when it lies along the plane, else the lower end
        axis = wp.quat_rotate(a.rot, wp.vec3(0.0, a.params[1], 0.0))
        lying = wp.abs(wp.dot(np_w, axis)) <= FEATURE_SIN * a.params[1]
        for k in range(2):
            x = a.pos + wp.where(k == 0, -1.0, 1.0) * axis
            if lying or wp.dot(np_w, x - a.pos) <= 0.0:
                height = wp.dot(np_w, x) - level
                P, S, F, nc = push_candidate(P, S, F, nc, x - height * np_w, height - ra, k, margin)
    elif a.kind == SHAPE_CYLINDER or a.kind == SHAPE_CONE or a.kind == SHAPE_HULL:
        # the supporting feature (cap or base polygon, side line or rim point; a hull's face, edge
        # or vertex), then the deepest rim point (apex, vertex)
        count, V, code = support_feature(a, n)
        for k in range(count):
            x = V[k]
            height = wp.dot(np_w, x) - level
            fid = int(0)
            if code == 26 or code == 27:
                fid = 1 + (code - 26) * CAP_SIDES + k
            elif code == 34:
                fid = 1 + k
            elif code == 28 or code == 35:
                fid = 1 + 2 * CAP_SIDES + k
            elif a.kind == SHAPE_HULL:
                fid = 1 + code * 8 + k
            P, S, F, nc = push_candidate(P, S, F, nc, x - height * np_w, height, fid, margin)
        x = support_core(a, n)
        height = wp.dot(np_w, x) - level
        smin = float(FAR)
        for k in range(nc):
            smin = wp.min(smin, S[k])
        if nc == 0 or height < smin - SNAP_TOL * scale:
            P, S, F, nc = push_candidate(P, S, F, nc, x - height * np_w, height, 0, margin)
    return nc, n, P, S, F
