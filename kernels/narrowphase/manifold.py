"""Candidate contact points, their reduction to a manifold of up to 4, and the clipping of supporting features."""

import warp as wp

from ..common import SHAPE_CONE, SHAPE_CYLINDER
from .constants import (CLIP_SLOP, Convex, DEPTH_TIE_TOL, FAR, FEATURE_SIN, MAX_CANDIDATES,
                        MAX_MANIFOLD_POINTS, SNAP_TOL, TIE_TOL, mat16x3, mat83, vec16, vec16i, vec8, vec8i)
from .geometry import sgn
from .support import face_normal_toward, separation_along, support_core, support_feature

wp.set_module_options({"enable_backward": False})  # contact generation is not differentiated


@wp.func
def push_candidate(
    P: mat16x3, S: vec16, F: vec16i, nc: int, point_b: wp.vec3, sep: float, feature: int, margin: float
):
    """Append a candidate (b's surface point, separation, feature id) when it is within margin."""
    if sep < margin and nc < MAX_CANDIDATES:
        P[nc] = point_b
        S[nc] = sep
        F[nc] = feature
        return P, S, F, nc + 1
    return P, S, F, nc


@wp.func
def signed_area(p: wp.vec3, q: wp.vec3, x: wp.vec3, n: wp.vec3):
    return wp.dot(wp.cross(q - p, x - p), n)


@wp.func
def reduce_candidates(P: mat16x3, S: vec16, nc: int, n: wp.vec3, scale: float):
    """Indices of at most four candidates: the deepest, the farthest from it, the one that makes the
    largest triangle, and the one that adds most area. Near-ties go to the lower index so that the
    choice does not flicker under tiny pose changes."""
    idx = wp.vec4i(0, 1, 2, 3)
    if nc <= MAX_MANIFOLD_POINTS:
        return nc, idx
    tiny = 1.0e-12 * scale * scale
    smin = float(FAR)
    for k in range(nc):
        smin = wp.min(smin, S[k])
    i0 = int(0)
    for k in range(nc):
        if S[k] <= smin + DEPTH_TIE_TOL * scale:
            i0 = k
            break
    p0 = P[i0]
    i1 = int(-1)
    best = float(0.0)
    for k in range(nc):
        dk = P[k] - p0
        dk = dk - wp.dot(dk, n) * n
        d2 = wp.dot(dk, dk)
        if d2 > best * (1.0 + TIE_TOL) + tiny:
            best = d2
            i1 = k
    idx[0] = i0
    if i1 < 0:
        return 1, idx
    idx[1] = i1
    p1 = P[i1]
    i2 = int(-1)
    best = float(0.0)
    for k in range(nc):
        ak = wp.abs(signed_area(p0, p1, P[k], n))
        if ak > best * (1.0 + TIE_TOL) + tiny:
            best = ak
            i2 = k
    if i2 < 0:
        return 2, idx
    idx[2] = i2
    p2 = P[i2]
    orient = sgn(signed_area(p0, p1, p2, n))
    i3 = int(-1)
    best = float(0.0)
    for k in range(nc):
        if k != i0 and k != i1 and k != i2:
            x = P[k]
            gain = wp.max(
                -orient * signed_area(p0, p1, x, n),
                wp.max(-orient * signed_area(p1, p2, x, n), -orient * signed_area(p2, p0, x, n)),
            )
            if gain > best * (1.0 + TIE_TOL) + tiny:
                best = gain
                i3 = k
    if i3 < 0:
        return 3, idx
    idx[3] = i3
    return 4, idx


# ------------------------------------------------------------------------------------------------
# clipping of supporting features


@wp.func
def clip_polygon_plane(Q: mat16x3, L: vec16i, m: int, o: wp.vec3, c: float, line: int):
    """Sutherland-Hodgman: keep the part of the convex polygon Q[0..m) with o.x <= c.
    L[k] is the id of the line that edge k -> k+1 lies on; the clip line gets id ``line``."""
    R = mat16x3()
    M = vec16i()
    r = int(0)
    if m == 0:
        return R, M, r
    prev = Q[m - 1]
    dprev = wp.dot(o, prev) - c
    lprev = L[m - 1]
    for k in range(m):
        cur = Q[k]
        dcur = wp.dot(o, cur) - c
        if dcur <= 0.0:
            if dprev > 0.0 and r < MAX_CANDIDATES:
                # entering: the new vertex continues along the edge it cut
                R[r] = prev + (dprev / (dprev - dcur)) * (cur - prev)
                M[r] = lprev
                r += 1
            if r < MAX_CANDIDATES:
                R[r] = cur
                M[r] = L[k]
                r += 1
        elif dprev <= 0.0 and r < MAX_CANDIDATES:
            # leaving: the polygon continues along the clip line
            R[r] = prev + (dprev / (dprev - dcur)) * (cur - prev)
            M[r] = line
            r += 1
        prev = cur
        dprev = dcur
        lprev = L[k]
    return R, M, r


@wp.func
def incident_contact(x: wp.vec3, n: wp.vec3, ref_is_a: int, g: wp.vec3, hg: float, ra: float, rb: float):
    """Contact of an incident core point x against the reference plane g.y = hg (g.n > 0): moving
    along n from the incident surface to the reference surface. Returns (point on b, separation)."""
    gn = wp.max(wp.dot(g, n), 0.5)
    if ref_is_a == 1:
        pb = x - rb * n
        sep = (wp.dot(g, pb) - hg - ra) / gn
        return pb, sep
    pa = x + ra * n
    sep = (hg - rb - wp.dot(g, pa)) / gn
    return pa + sep * n, sep


@wp.func
def feature_manifold(
    a: Convex,
    b: Convex,
    n_in: wp.vec3,
    s_in: float,
    witness_b: wp.vec3,
    ref_hint: int,
    margin: float,
    scale: float,
):
    """Manifold from a normal n (a -> b), the core separation s along it and the deepest point of b's
    core. ref_hint: 1 / 2 = n is a face normal of a / b (that face is the reference), 3 = pick the
    reference by feature size, 0 = first try to snap n onto a face normal of either shape.
    The incident feature is clipped against the side planes of the reference feature; each clipped
    point's separation is measured along n to the reference face's plane (or, for a segment or
    point, its support plane)."""
    n = n_in
    s_core = s_in
    hint = ref_hint
    if hint == 0:
        hint = 3
        best = s_core - SNAP_TOL * scale
        has_a, fa = face_normal_toward(a, n)
        if has_a == 1 and wp.length(wp.cross(fa, n)) <= FEATURE_SIN:
            sa = separation_along(a, b, fa)
            if sa >= best:
                best = sa
                hint = 1
                n = fa
                s_core = sa
        has_b, fb = face_normal_toward(b, -n_in)
        if has_b == 1 and wp.length(wp.cross(fb, n_in)) <= FEATURE_SIN:
            sb = separation_along(a, b, -fb)
            if (hint == 3 and sb >= best) or (hint == 1 and sb > best + SNAP_TOL * scale):
                hint = 2
                n = -fb
                s_core = sb

    P = mat16x3()
    S = vec16()
    F = vec16i()
    nc = int(0)
    ra = a.radius
    rb = b.radius
    na, VA, code_a = support_feature(a, n)
    nb, VB, code_b = support_feature(b, -n)
    h_a = wp.dot(n, support_core(a, n))  # a's support plane n.x = h_a
    h_b = wp.dot(n, support_core(b, -n))  # b's support plane n.x = h_b
    ref_is_a = int(1)
    if hint == 2 or (hint == 3 and nb > na):
        ref_is_a = 0
    R = VA
    nr = na
    I = VB
    ni = nb
    code_ref = code_a
    code_inc = code_b
    if ref_is_a == 0:
        R = VB
        nr = nb
        I = VA
        ni = na
        code_ref = code_b
        code_inc = code_a

    # reference plane: a face's own plane (so that points land on it even when n is a little off
    # its normal), else the support plane along n
    g = n
    hg = h_a
    if ref_is_a == 0:
        hg = h_b
    if nr >= 3:
        fn = wp.cross(R[1] - R[0], R[2] - R[0])
        lf = wp.length(fn)
        if lf > 1.0e-12:
            g = fn / lf
            if wp.dot(g, n) < 0.0:
                g = -g
            hg = wp.dot(g, R[0])

    # side planes of the reference feature, all containing n (clipping = projection along n)
    O = mat83()
    C = vec8()
    Lid = vec8i()
    npl = int(0)
    if nr >= 3:
        centroid = wp.vec3(0.0)
        for j in range(nr):
            centroid += R[j]
        centroid = centroid / float(nr)
        for j in range(nr):
            e = R[(j + 1) % nr] - R[j]
            o = wp.cross(e, n)
            lo = wp.length(o)
            if lo > 1.0e-12:
                o = o / lo
                if wp.dot(o, centroid - R[j]) > 0.0:
                    o = -o
                O[npl] = o
                C[npl] = wp.dot(o, R[j]) + CLIP_SLOP * scale
                Lid[npl] = 8 + j
                npl += 1
    elif nr == 2:
        e = R[1] - R[0]
        e = e - wp.dot(e, n) * n
        le = wp.length(e)
        if le > 1.0e-9 * scale:
            o = e / le
            O[0] = o
            C[0] = wp.dot(o, R[1]) + CLIP_SLOP * scale
            Lid[0] = 8
            O[1] = -o
            C[1] = -wp.dot(o, R[0]) + CLIP_SLOP * scale
            Lid[1] = 9
            npl = 2

    # (codes < 1024: a hull's run to 1023, kernels/hulls.py; a clipped point's vcode < 256)
    id_base = 1 + ((wp.where(ref_is_a == 1, 0, 1024) + code_ref) * 1024 + code_inc) * 256
    if nr >= 3 and ni >= 3:
        Q = mat16x3()
        L = vec16i()
        m = ni
        for k in range(ni):
            Q[k] = I[k]
            L[k] = k
        for j in range(npl):
            Q, L, m = clip_polygon_plane(Q, L, m, O[j], C[j], Lid[j])
        for k in range(m):
            x = Q[k]
            vcode = L[(k + m - 1) % m] * 16 + L[k]
            pb, sep = incident_contact(x, n, ref_is_a, g, hg, ra, rb)
            P, S, F, nc = push_candidate(P, S, F, nc, pb, sep, id_base + vcode, margin)
    elif ni == 2 and npl >= 2:
        dI = I[1] - I[0]
        dI = dI - wp.dot(dI, n) * n
        ldi = wp.length(dI)
        parallel = int(0)
        if nr >= 3:
            parallel = 1
        elif ldi > 1.0e-9 * scale:
            if wp.length(wp.cross(O[0], dI / ldi)) <= FEATURE_SIN:
                parallel = 1
        if parallel == 1:
            t0 = float(0.0)
            t1 = float(1.0)
            c0 = int(-1)
            c1 = int(-1)
            empty = int(0)
            for j in range(npl):
                d0 = wp.dot(O[j], I[0]) - C[j]
                d1 = wp.dot(O[j], I[1]) - C[j]
                if d0 > 0.0 and d1 > 0.0:
                    empty = 1
                elif d0 > 0.0:
                    t = d0 / (d0 - d1)
                    if t > t0:
                        t0 = t
                        c0 = j
                elif d1 > 0.0:
                    t = d0 / (d0 - d1)
                    if t < t1:
                        t1 = t
                        c1 = j
            if empty == 0 and t0 <= t1:
                for end in range(2):
                    tt = t0
                    vcode = wp.where(c0 < 0, 0, 2 + c0)
                    if end == 1:
                        tt = t1
                        vcode = wp.where(c1 < 0, 1, 18 + c1)
                    if end == 0 or t1 - t0 > 1.0e-6:
                        x = I[0] + tt * (I[1] - I[0])
                        pb, sep = incident_contact(x, n, ref_is_a, g, hg, ra, rb)
                        P, S, F, nc = push_candidate(P, S, F, nc, pb, sep, id_base + vcode, margin)

    # the deepest point itself, when clipping did not already find it ...
    s_w = s_core - ra - rb
    w_b = witness_b
    if ni == 1 and ref_is_a == 0:
        # a single incident point of a is the deepest point; moved along n onto b's core. (The
        # caller's witness is b's support point, which for a reference face of b can be any point
        # of that face, e.g. a far corner of a large ground box.)
        w_b = I[0] + s_core * n
    smin = float(FAR)
    for k in range(nc):
        smin = wp.min(smin, S[k])
    # ... and only over the reference feature (a support vertex of a face contact may lie anywhere
    # on the face); a normal tilted off the reference face lets the witness overhang its edge by
    # up to |s| tan(tilt)
    inside = int(1)
    ref = a
    if ref_is_a == 0:
        ref = b
    overhang = wp.abs(s_w) * wp.length(wp.cross(g, n)) / wp.max(wp.dot(g, n), 0.5)
    if (ref.kind == SHAPE_CYLINDER or ref.kind == SHAPE_CONE) and nr >= 3:
        # a cap (a cone's base): inside the true rim, not just the inscribed polygon
        axis = wp.quat_rotate(ref.rot, wp.vec3(0.0, 1.0, 0.0))
        rel = w_b - ref.pos
        radial = rel - wp.dot(rel, axis) * axis
        if wp.length(radial) > ref.params[0] + CLIP_SLOP * scale + overhang:
            inside = 0
    else:
        for j in range(npl):
            if wp.dot(O[j], w_b) > C[j] + overhang:
                inside = 0
    if nc == 0 or (s_w < smin - SNAP_TOL * scale and inside == 1):
        P, S, F, nc = push_candidate(P, S, F, nc, w_b - rb * n, s_w, 0, margin)
    return nc, n, P, S, F
