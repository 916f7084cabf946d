"""Narrowphase: a contact manifold for every candidate pair, one thread per pair.

Each pair is put in canonical order (lower shape type first: box, sphere, capsule, cylinder, plane),
collided there, and flipped back so that the output is relative to the pair's own (a, b). All
geometry is computed relative to body a's position, so float32 keeps its precision far from the
world origin. Spheres and capsules are handled as their core (a point, a segment) plus a radius.

A manifold is one normal n (from a to b) and up to four points with
point_b - point_a = separation * n exactly; point_b lies on b's surface and point_a on a's (to
within the feature tolerance when a slightly tilted feature is clipped). Only points with
separation < margin are emitted; more than four candidates are reduced to the deepest one plus
the three that span the largest area.

Methods, and what is exact:

- sphere-sphere, sphere-plane, sphere-box (centre inside too), sphere-capsule, sphere-cylinder,
  capsule-capsule, capsule-plane, box-plane, cylinder-plane: closed forms, exact to float32
  round-off. Parallel capsules that lie on each other, a capsule on a plane, a box on a plane and a
  cylinder on a plane (4 rim points upright, 2 along the line on its side) get several points.
- capsule-box: the core distance is the exact minimum of the convex piecewise quadratic
  |P(t) - clamp(P(t))|^2 (bisection on its monotone derivative); a core that pierces the box is
  separated by SAT over the six axes of the box-segment zonotope (3 faces, 3 edge x segment),
  which is exact for penetration up to the face bias below.
- box-box: SAT over the 15 axes, face axes preferred unless an edge axis is better by
  FACE_BIAS_REL * depth + FACE_BIAS_ABS * size (for stability; this bounds the depth error), then
  Sutherland-Hodgman clipping of the incident feature against the reference face; edge-edge gives
  one point. Apart boxes also run GJK, since for vertex-vertex or vertex-edge closest features the
  gap exceeds every SAT axis.
- cylinder-box, cylinder-capsule, cylinder-cylinder (approximate): GJK distance on support
  functions, made to handle penetration by a proximal iteration: b is shifted along the current
  best normal u until the cores are PROXIMAL_GAP * size apart, and the shifted pair's closest
  direction from GJK becomes the next u. Each step raises s(n) = min_b n.x - max_a n.x, and a fixed
  point is a stationary point of s on the unit sphere, i.e. the penetration normal. The start is
  the best of a small SAT over the shapes' axes, their cross products and the centre line; an
  overlap deeper than DEEP_PENETRATION * size is also started from the centre line and the best
  other axis, since its depth can have several local maxima. The separation is s(n) evaluated
  exactly along the final normal, so it never exceeds the true signed distance. Where a cylinder
  touches with its side the normal is polished with the closed form of the capsule on its axis,
  and it is snapped onto a face (box face, cylinder cap) when that loses no separation, which makes
  side and resting face contacts exact; rim contacts keep the iteration's normal. Against a
  float64 reference on 1800 random poses of 0.2-0.8 m shapes: |separation error| <= 1.5e-5 m and
  normal within 0.5 degrees for |separation| < 0.05 m, |separation error| <= 1e-4 m for overlaps
  up to 0.8 m deep. Manifold points come from clipping the supporting features (box
  face/edge, cylinder cap as an inscribed CAP_SIDES-gon, side line, capsule segment) against each
  other, plus the deepest point when clipping missed it; they lie on the true surfaces, and the
  contact area of a cap is the inscribed polygon, up to r (1 - cos(pi / CAP_SIDES)) = 0.076 r
  inside the rim.

Feature ids (contact_feature) stay the same while the same features touch: for clipped points
(reference feature, incident feature, the two clip lines that meet at the point); for plane
contacts the vertex, end or rim-point index; 0 for single-point contacts.
"""

import math

import warp as wp

from .common import (
    SHAPE_BOX,
    SHAPE_CAPSULE,
    SHAPE_CYLINDER,
    SHAPE_PLANE,
    SHAPE_SPHERE,
    block_begin,
    block_end,
    find_previous_pair,
    shape_bounding_radius,
)

wp.set_module_options({"enable_backward": False})  # contact generation is not differentiated

MAX_MANIFOLD_POINTS = wp.constant(4)
MAX_CANDIDATES = wp.constant(16)  # points before the reduction to MAX_MANIFOLD_POINTS
_CAP_SIDES = 8
CAP_SIDES = wp.constant(_CAP_SIDES)  # a cylinder cap is clipped as this inscribed polygon
CAP_ANGLE = wp.constant(2.0 * math.pi / _CAP_SIDES)
# A feature (face, edge, cap, side line) supports a direction when it is within ~2.9 degrees of
# perpendicular to it; points of a slightly tilted feature then survive or fail the margin test.
FEATURE_SIN = wp.constant(0.05)
GJK_MAX_ITERATIONS = wp.constant(64)
GJK_REL_TOL = wp.constant(1.0e-6)
PROXIMAL_ITERATIONS = wp.constant(16)
PROXIMAL_GAP = wp.constant(0.25)  # shift apart to this fraction of the smaller shape's size
DEEP_PENETRATION = wp.constant(0.1)  # of size: deeper than this, a second start is tried
SNAP_TOL = wp.constant(1.0e-5)  # of size: a face normal may lose this much separation and still win
DEPTH_TIE_TOL = wp.constant(1.0e-4)  # of size: candidates this close to the deepest count as deepest
# of size: reference side planes are pushed out by this, so that a vertex lying on a side (equal
# boxes stacked) stays a vertex, and its feature id steady, under jitter
CLIP_SLOP = wp.constant(1.0e-4)
TIE_TOL = wp.constant(1.0e-3)  # relative: a later candidate must beat the best by this to replace it
FACE_BIAS_REL = wp.constant(0.02)  # an edge axis must beat the best face axis by 2 % ...
FACE_BIAS_ABS = wp.constant(1.0e-4)  # ... plus this fraction of the size
FAR = wp.constant(1.0e30)
# Manifold reuse (Jolt's body-pair cache): while b's contact points have moved less than this
# relative to a since its manifold was computed (and b turned less than 2° relative to a), the
# manifold's body-fixed points are carried along instead of recomputed
CACHE_MAX_DELTA_POSITION = wp.constant(0.001)  # m
CACHE_COS_MAX_DELTA_ROTATION_DIV2 = wp.constant(0.99984769515639)  # cos(1°): 2° of relative turn

vec8 = wp.types.vector(length=8, dtype=wp.float32)
vec8i = wp.types.vector(length=8, dtype=wp.int32)
vec16 = wp.types.vector(length=16, dtype=wp.float32)
vec16i = wp.types.vector(length=16, dtype=wp.int32)
mat43 = wp.types.matrix(shape=(4, 3), dtype=wp.float32)
mat83 = wp.types.matrix(shape=(8, 3), dtype=wp.float32)
mat16x3 = wp.types.matrix(shape=(16, 3), dtype=wp.float32)


@wp.struct
class Convex:
    kind: int  # SHAPE_*
    pos: wp.vec3  # relative to the pair's origin (body a of the canonical pair)
    rot: wp.quat
    params: wp.vec4
    radius: float  # sphere/capsule radius around the core; 0 otherwise


# ------------------------------------------------------------------------------------------------
# small helpers


@wp.func
def sgn(x: float):
    return wp.where(x >= 0.0, 1.0, -1.0)


@wp.func
def basis(k: int):
    e = wp.vec3(0.0)
    e[k] = 1.0
    return e


@wp.func
def vabs(v: wp.vec3):
    return wp.vec3(wp.abs(v[0]), wp.abs(v[1]), wp.abs(v[2]))


@wp.func
def clamp_box(p: wp.vec3, h: wp.vec3):
    """The point of the box [-h, h] closest to p."""
    return wp.vec3(wp.clamp(p[0], -h[0], h[0]), wp.clamp(p[1], -h[1], h[1]), wp.clamp(p[2], -h[2], h[2]))


@wp.func
def any_perpendicular(u: wp.vec3):
    """A unit vector perpendicular to u (x when u is zero)."""
    a = vabs(u)
    e = wp.vec3(1.0, 0.0, 0.0)
    if a[1] <= a[0] and a[1] <= a[2]:
        e = wp.vec3(0.0, 1.0, 0.0)
    elif a[2] <= a[0] and a[2] <= a[1]:
        e = wp.vec3(0.0, 0.0, 1.0)
    p = wp.cross(u, e)
    lp = wp.length(p)
    if lp < 1.0e-20:
        return wp.vec3(1.0, 0.0, 0.0)
    return p / lp


@wp.func
def bound_radius(s: Convex):
    return shape_bounding_radius(s.kind, s.params)


@wp.func
def closest_segment_segment(p1: wp.vec3, q1: wp.vec3, p2: wp.vec3, q2: wp.vec3):
    """Parameters (s, t) of the closest points p1 + s (q1 - p1), p2 + t (q2 - p2); parallel
    segments give one of the closest pairs."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    f = wp.dot(d2, r)
    s = float(0.0)
    t = float(0.0)
    if a <= 1.0e-20 and e <= 1.0e-20:
        return s, t
    if a <= 1.0e-20:
        t = wp.clamp(f / e, 0.0, 1.0)
        return s, t
    c = wp.dot(d1, r)
    if e <= 1.0e-20:
        s = wp.clamp(-c / a, 0.0, 1.0)
        return s, t
    b = wp.dot(d1, d2)
    denom = a * e - b * b
    if denom > 1.0e-6 * a * e:  # not parallel (sin^2 of the angle > 1e-6)
        s = wp.clamp((b * f - c * e) / denom, 0.0, 1.0)
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = wp.clamp(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t = 1.0
        s = wp.clamp((b - c) / a, 0.0, 1.0)
    return s, t


# ------------------------------------------------------------------------------------------------
# support functions and supporting features of the cores


@wp.func
def support_core(s: Convex, d: wp.vec3):
    """The point of s's core that is extreme along d (world)."""
    dl = wp.quat_rotate_inv(s.rot, d)
    g = s.params
    p = wp.vec3(0.0)
    if s.kind == SHAPE_BOX:
        p = wp.vec3(sgn(dl[0]) * g[0], sgn(dl[1]) * g[1], sgn(dl[2]) * g[2])
    elif s.kind == SHAPE_CAPSULE:
        p = wp.vec3(0.0, sgn(dl[1]) * g[1], 0.0)
    elif s.kind == SHAPE_CYLINDER:
        rr = wp.sqrt(dl[0] * dl[0] + dl[2] * dl[2])
        cx = g[0]
        cz = float(0.0)
        if rr > 1.0e-12:
            cx = g[0] * dl[0] / rr
            cz = g[0] * dl[2] / rr
        p = wp.vec3(cx, sgn(dl[1]) * g[1], cz)
    return s.pos + wp.quat_rotate(s.rot, p)


@wp.func
def separation_along(a: Convex, b: Convex, n: wp.vec3):
    """s(n) = min over b's core of n.x - max over a's core of n.x; the signed distance of the cores
    is the maximum of s over unit n."""
    return wp.dot(n, support_core(b, -n)) - wp.dot(n, support_core(a, n))


@wp.func
def face_normal_toward(s: Convex, d: wp.vec3):
    """(1, normal) of the flat face of s whose normal is closest to d; (0, d) for shapes without."""
    dl = wp.quat_rotate_inv(s.rot, d)
    if s.kind == SHAPE_BOX:
        a = vabs(dl)
        k = int(0)
        if a[1] > a[0] and a[1] >= a[2]:
            k = 1
        elif a[2] > a[0] and a[2] > a[1]:
            k = 2
        return 1, wp.quat_rotate(s.rot, basis(k) * sgn(dl[k]))
    if s.kind == SHAPE_CYLINDER:
        return 1, wp.quat_rotate(s.rot, wp.vec3(0.0, sgn(dl[1]), 0.0))
    return 0, d


@wp.func
def support_feature(s: Convex, d: wp.vec3):
    """The feature of s's core that supports the unit direction d: (count, world vertices in cyclic
    order, feature code). Codes: box face 0-5, edge 6-17, vertex 18-25; cylinder cap 26-27, side
    line 28, rim point 29; capsule segment 30, end 31-32; sphere 33."""
    V = mat83()
    count = int(1)
    code = int(0)
    dl = wp.quat_rotate_inv(s.rot, d)
    g = s.params
    if s.kind == SHAPE_BOX:
        h = wp.vec3(g[0], g[1], g[2])
        a = vabs(dl)
        k = int(0)
        if a[1] > a[0] and a[1] >= a[2]:
            k = 1
        elif a[2] > a[0] and a[2] > a[1]:
            k = 2
        k1 = (k + 1) % 3
        k2 = (k + 2) % 3
        m = int(0)
        if a[1] < a[0] and a[1] <= a[2]:
            m = 1
        elif a[2] < a[0] and a[2] < a[1]:
            m = 2
        if a[k1] * a[k1] + a[k2] * a[k2] <= FEATURE_SIN * FEATURE_SIN:
            sk = sgn(dl[k])
            base = basis(k) * (sk * h[k])
            eu = basis(k1) * h[k1]
            ev = basis(k2) * h[k2]
            V[0] = base + eu + ev
            V[1] = base - eu + ev
            V[2] = base - eu - ev
            V[3] = base + eu - ev
            count = 4
            code = 2 * k + wp.where(sk > 0.0, 1, 0)
        elif a[m] <= FEATURE_SIN:
            m1 = (m + 1) % 3
            m2 = (m + 2) % 3
            base = basis(m1) * (sgn(dl[m1]) * h[m1]) + basis(m2) * (sgn(dl[m2]) * h[m2])
            e = basis(m) * h[m]
            V[0] = base - e
            V[1] = base + e
            count = 2
            code = 6 + 4 * m + wp.where(dl[m1] >= 0.0, 2, 0) + wp.where(dl[m2] >= 0.0, 1, 0)
        else:
            V[0] = wp.vec3(sgn(dl[0]) * h[0], sgn(dl[1]) * h[1], sgn(dl[2]) * h[2])
            code = 18 + wp.where(dl[0] >= 0.0, 4, 0) + wp.where(dl[1] >= 0.0, 2, 0)
            code += wp.where(dl[2] >= 0.0, 1, 0)
    elif s.kind == SHAPE_CYLINDER:
        r = g[0]
        hh = g[1]
        rr = wp.sqrt(dl[0] * dl[0] + dl[2] * dl[2])
        cx = float(1.0)
        cz = float(0.0)
        if rr > 1.0e-12:
            cx = dl[0] / rr
            cz = dl[2] / rr
        sy = sgn(dl[1])
        if rr <= FEATURE_SIN:
            for k in range(CAP_SIDES):
                ang = float(k) * CAP_ANGLE
                V[k] = wp.vec3(r * wp.cos(ang), sy * hh, r * wp.sin(ang))
            count = CAP_SIDES
            code = 26 + wp.where(sy > 0.0, 1, 0)
        elif wp.abs(dl[1]) <= FEATURE_SIN:
            V[0] = wp.vec3(r * cx, -hh, r * cz)
            V[1] = wp.vec3(r * cx, hh, r * cz)
            count = 2
            code = 28
        else:
            V[0] = wp.vec3(r * cx, sy * hh, r * cz)
            code = 29
    elif s.kind == SHAPE_CAPSULE:
        hh = g[1]
        if wp.abs(dl[1]) <= FEATURE_SIN:
            V[0] = wp.vec3(0.0, -hh, 0.0)
            V[1] = wp.vec3(0.0, hh, 0.0)
            count = 2
            code = 30
        else:
            sy = sgn(dl[1])
            V[0] = wp.vec3(0.0, sy * hh, 0.0)
            code = 31 + wp.where(sy > 0.0, 1, 0)
    else:
        code = 33
    for k in range(count):
        V[k] = s.pos + wp.quat_rotate(s.rot, V[k])
    return count, V, code


# ------------------------------------------------------------------------------------------------
# candidate points and their reduction to a manifold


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

    id_base = 1 + ((wp.where(ref_is_a == 1, 0, 64) + code_ref) * 64 + code_inc) * 256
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
    if ref.kind == SHAPE_CYLINDER and nr >= 3:
        # a cap: inside the true rim, not just the inscribed polygon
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


# ------------------------------------------------------------------------------------------------
# GJK distance and the proximal penetration iteration


@wp.func
def closest_on_segment(p: wp.vec3, q: wp.vec3):
    """Parameter t of the point p + t (q - p) closest to the origin."""
    pq = q - p
    den = wp.dot(pq, pq)
    if den <= 1.0e-30:
        return 0.0
    return wp.clamp(-wp.dot(p, pq) / den, 0.0, 1.0)


@wp.func
def closest_on_triangle(a: wp.vec3, b: wp.vec3, c: wp.vec3):
    """Barycentric weights of the point of triangle abc closest to the origin: the projection when it
    falls inside, else the best of the three edges (robust for slivers, unlike region tests)."""
    nrm = wp.cross(b - a, c - a)
    nn = wp.dot(nrm, nrm)
    if nn > 1.0e-30:
        wa = wp.dot(wp.cross(b, c), nrm) / nn
        wb = wp.dot(wp.cross(c, a), nrm) / nn
        wc = 1.0 - wa - wb
        if wa >= 0.0 and wb >= 0.0 and wc >= 0.0:
            return wp.vec3(wa, wb, wc)
    t = closest_on_segment(a, b)
    x = a + t * (b - a)
    best = wp.dot(x, x)
    lam = wp.vec3(1.0 - t, t, 0.0)
    t = closest_on_segment(b, c)
    x = b + t * (c - b)
    dx = wp.dot(x, x)
    if dx < best:
        best = dx
        lam = wp.vec3(0.0, 1.0 - t, t)
    t = closest_on_segment(c, a)
    x = c + t * (a - c)
    dx = wp.dot(x, x)
    if dx < best:
        lam = wp.vec3(t, 0.0, 1.0 - t)
    return lam


@wp.func
def closest_on_simplex(W: mat43, k: int):
    """Barycentric weights of the simplex point closest to the origin; inside = 1 when a full
    tetrahedron contains the origin."""
    lam = wp.vec4(1.0, 0.0, 0.0, 0.0)
    if k == 2:
        t = closest_on_segment(W[0], W[1])
        lam = wp.vec4(1.0 - t, t, 0.0, 0.0)
    elif k == 3:
        l3 = closest_on_triangle(W[0], W[1], W[2])
        lam = wp.vec4(l3[0], l3[1], l3[2], 0.0)
    elif k == 4:
        best = float(FAR)
        outside_any = int(0)
        for f in range(4):
            # face (i, j, l) with opposite vertex o
            i = 0
            j = 1
            l = 2
            o = 3
            if f == 1:
                j = 2
                l = 3
                o = 1
            elif f == 2:
                j = 3
                l = 1
                o = 2
            elif f == 3:
                i = 1
                j = 3
                l = 2
                o = 0
            pa = W[i]
            nrm = wp.cross(W[j] - pa, W[l] - pa)
            sp = -wp.dot(pa, nrm)
            sd = wp.dot(W[o] - pa, nrm)
            if sp * sd <= 0.0:
                outside_any = 1
                l3 = closest_on_triangle(pa, W[j], W[l])
                x = l3[0] * pa + l3[1] * W[j] + l3[2] * W[l]
                dx = wp.dot(x, x)
                if dx < best:
                    best = dx
                    lam = wp.vec4(0.0)
                    lam[i] = l3[0]
                    lam[j] = l3[1]
                    lam[l] = l3[2]
        if outside_any == 0:
            return wp.vec4(0.25, 0.25, 0.25, 0.25), 1
    return lam, 0


@wp.func
def gjk_distance(a: Convex, b: Convex, shift: wp.vec3):
    """Closest points of a's core and (b's core + shift). Returns (distance, v = closest point of
    the Minkowski difference b - a to the origin, point on a, point on shifted b, overlap flag)."""
    W = mat43()
    SA = mat43()
    lam = wp.vec4(1.0, 0.0, 0.0, 0.0)
    d0 = (b.pos + shift) - a.pos  # first search direction: the centre line
    if wp.dot(d0, d0) < 1.0e-24:
        d0 = wp.vec3(1.0, 0.0, 0.0)
    SA[0] = support_core(a, d0)
    W[0] = support_core(b, -d0) + shift - SA[0]
    k = int(1)
    v = W[0]
    overlap = int(0)
    for _it in range(GJK_MAX_ITERATIONS):
        vv = wp.dot(v, v)
        if vv <= 1.0e-30:
            overlap = 1
            break
        sa = support_core(a, v)
        w = support_core(b, -v) + shift - sa
        # |v| - v.w/|v| bounds the distance error; the second term is float32 round-off
        if vv - wp.dot(v, w) <= GJK_REL_TOL * vv + 2.0e-7 * wp.sqrt(vv) * wp.length(w):
            break
        if k >= 4:
            break
        W[k] = w
        SA[k] = sa
        k += 1
        lam4, inside = closest_on_simplex(W, k)
        if inside == 1:
            # a tetrahedron around the origin: overlap, or a flat one that round-off misjudged
            k -= 1
            if vv <= GJK_REL_TOL * GJK_REL_TOL * wp.dot(w, w):
                overlap = 1
            break
        # keep the vertices that carry weight
        Wn = mat43()
        SAn = mat43()
        ln = wp.vec4(0.0)
        kn = int(0)
        vn = wp.vec3(0.0)
        for i in range(k):
            if lam4[i] > 0.0:
                Wn[kn] = W[i]
                SAn[kn] = SA[i]
                ln[kn] = lam4[i]
                vn += lam4[i] * W[i]
                kn += 1
        if kn == 0 or wp.dot(vn, vn) >= vv:
            # no progress (round-off): keep the previous simplex, whose v is the better one
            k -= 1
            break
        W = Wn
        SA = SAn
        lam = ln
        k = kn
        v = vn
    pa = wp.vec3(0.0)
    for i in range(k):
        pa += lam[i] * SA[i]
    # on a flat part of the Minkowski difference the final triangle's own normal is exact, where
    # v / |v| is only good to ~sqrt(tolerance)
    n_face = wp.normalize(v)
    if k == 3:
        nt = wp.cross(W[1] - W[0], W[2] - W[0])
        lt = wp.length(nt)
        if lt > 1.0e-20:
            nt = nt / lt
            if wp.dot(nt, v) < 0.0:
                nt = -nt
            n_face = nt
    return wp.length(v), v, pa, pa + v, overlap, n_face


@wp.func
def try_axis(
    a: Convex,
    b: Convex,
    axis: wp.vec3,
    best_u: wp.vec3,
    best_s: float,
    second_u: wp.vec3,
    second_s: float,
):
    """SAT step: keep whichever sign of axis separates the cores most, and the best axis that
    points elsewhere (> 45 degrees away) as a second start for deep overlaps."""
    la = wp.length(axis)
    if la < 1.0e-6:
        return best_u, best_s, second_u, second_s
    u = axis / la
    su = separation_along(a, b, u)
    s_neg = separation_along(a, b, -u)
    if s_neg > su:
        u = -u
        su = s_neg
    if su > best_s:
        if wp.dot(u, best_u) < 0.7:
            return u, su, best_u, best_s
        return u, su, second_u, second_s
    if su > second_s and wp.dot(u, best_u) < 0.7:
        return best_u, best_s, u, su
    return best_u, best_s, second_u, second_s


@wp.func
def empty_manifold(n: wp.vec3, gap: float):
    """No point within the margin; S[0] carries what the pair is known to be apart at least."""
    S = vec16()
    S[0] = gap
    return 0, n, mat16x3(), S, vec16i()


# ------------------------------------------------------------------------------------------------
# pair routines (canonical order: a.kind <= b.kind)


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
    elif a.kind == SHAPE_CYLINDER:
        # the supporting feature (cap polygon, side line or rim point), then the deepest rim point
        count, V, code = support_feature(a, n)
        for k in range(count):
            x = V[k]
            height = wp.dot(np_w, x) - level
            fid = int(0)
            if code == 26 or code == 27:
                fid = 1 + (code - 26) * CAP_SIDES + k
            elif code == 28:
                fid = 1 + 2 * CAP_SIDES + k
            P, S, F, nc = push_candidate(P, S, F, nc, x - height * np_w, height, fid, margin)
        x = support_core(a, n)
        height = wp.dot(np_w, x) - level
        smin = float(FAR)
        for k in range(nc):
            smin = wp.min(smin, S[k])
        if nc == 0 or height < smin - SNAP_TOL * scale:
            P, S, F, nc = push_candidate(P, S, F, nc, x - height * np_w, height, 0, margin)
    return nc, n, P, S, F


@wp.func
def collide_canonical(a: Convex, b: Convex, margin: float, scale: float):
    """Dispatch on the shape types; requires a.kind <= b.kind."""
    ta = a.kind
    tb = b.kind
    if ta < 0 or tb < 0 or ta == SHAPE_PLANE:
        return empty_manifold(wp.vec3(0.0), 0.0)
    if tb == SHAPE_PLANE:
        return collide_plane(a, b, margin, scale)
    if ta == SHAPE_BOX:
        if tb == SHAPE_BOX:
            return collide_box_box(a, b, margin, scale)
        if tb == SHAPE_SPHERE:
            return collide_box_sphere(a, b, margin)
        if tb == SHAPE_CAPSULE:
            return collide_box_capsule(a, b, margin, scale)
        return collide_convex(a, b, margin, scale)
    if ta == SHAPE_SPHERE:
        if tb == SHAPE_SPHERE:
            return collide_sphere_sphere(a, b, margin)
        if tb == SHAPE_CAPSULE:
            return collide_sphere_capsule(a, b, margin)
        return collide_sphere_cylinder(a, b, margin)
    if ta == SHAPE_CAPSULE and tb == SHAPE_CAPSULE:
        return collide_capsule_capsule(a, b, margin, scale)
    return collide_convex(a, b, margin, scale)


@wp.func
def make_convex(kind: int, pos: wp.vec3, rot: wp.quat, params: wp.vec4):
    s = Convex()
    s.kind = kind
    s.pos = pos
    s.rot = wp.normalize(rot)
    s.params = params
    s.radius = 0.0
    if kind == SHAPE_SPHERE or kind == SHAPE_CAPSULE:
        s.radius = params[0]
    return s


@wp.kernel
def reuse_manifolds(
    # inputs
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    prev_row_offset: wp.array(dtype=int),
    prev_row_count: wp.array(dtype=int),
    prev_pairs: wp.array(dtype=wp.vec2i),
    prev_point_count: wp.array(dtype=int),
    prev_normal_body: wp.array(dtype=int),
    prev_normal_local: wp.array(dtype=wp.vec3),
    prev_reference_position: wp.array(dtype=wp.vec3),
    prev_reference_rotation: wp.array(dtype=wp.quat),
    prev_reference_gap: wp.array(dtype=float),
    prev_feature: wp.array(dtype=int),
    prev_local_a: wp.array(dtype=wp.vec3),
    prev_local_b: wp.array(dtype=wp.vec3),
    pair_margin: wp.array(dtype=float),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    # outputs
    manifold_previous: wp.array(dtype=int),
    manifold_cached: wp.array(dtype=int),
    manifold_reference_position: wp.array(dtype=wp.vec3),
    manifold_reference_rotation: wp.array(dtype=wp.quat),
    manifold_reference_gap: wp.array(dtype=float),
    manifold_point_count: wp.array(dtype=int),
    manifold_normal: wp.array(dtype=wp.vec3),
    contact_point_a: wp.array(dtype=wp.vec3),
    contact_point_b: wp.array(dtype=wp.vec3),
    contact_separation: wp.array(dtype=float),
    contact_feature: wp.array(dtype=int),
):
    """Before the narrowphase: a touching pair whose contact points on b have moved less than 1 mm
    relative to a (|Δx| + Δθ · lever, Δθ < 2°) since the pose its manifold was computed at keeps
    that manifold. Its points stay fixed
    in the bodies (so feature ids, and warm starting, carry over), its normal in one body's frame
    (a static b's, else a's); the separation is re-measured along the normal, and point a is put
    back at point_b - separation · n. A pair that was apart by at least g (the narrowphase's proven
    gap, at least its margin then) stays apart while b cannot have come within the margin now:
    g - (|Δx| + Δθ · r_b) >= margin, with Δx, Δθ b's motion relative to a since then and r_b its
    bounding radius. Anything else (new pairs, swapped order, planes as b) is left to the
    narrowphase, and the pose it is computed at becomes the pair's reference. Pairs are matched by
    slot: a freed slot takes a new body only after a step, so a match is always the same bodies.
    Also records each pair's slot of last step (manifold_previous), which warm starting and the
    graph's kept colors use."""
    for p in range(block_begin(wp.tid(), pair_count[0], stride), block_end(wp.tid(), pair_count[0], stride)):
        a = pairs[p][0]
        b = pairs[p][1]
        xa = body_position[a]
        qa = body_rotation[a]
        qb = body_rotation[b]
        rel_x = wp.quat_rotate_inv(qa, body_position[b] - xa)
        rel_q = wp.quat_inverse(qa) * qb
        manifold_cached[p] = 0
        manifold_reference_position[p] = rel_x
        manifold_reference_rotation[p] = rel_q
        manifold_reference_gap[p] = pair_margin[p]
        q = find_previous_pair(a, b, prev_row_offset, prev_row_count, prev_pairs)
        manifold_previous[p] = q  # for warm starting and the kept colors
        if q < 0:
            continue
        if prev_pairs[q][0] != a:
            continue
        count = prev_point_count[q]
        ref_x = prev_reference_position[q]
        ref_q = prev_reference_rotation[q]
        dq = wp.abs(ref_q[0] * rel_q[0] + ref_q[1] * rel_q[1] + ref_q[2] * rel_q[2] + ref_q[3] * rel_q[3])
        if count == 0:
            if body_shape_type[b] == SHAPE_PLANE:
                continue
            r_b = bound_radius(make_convex(body_shape_type[b], wp.vec3(0.0), qb, body_shape_params[b]))
            closer = wp.length(rel_x - ref_x) + 2.0 * wp.acos(wp.min(dq, 1.0)) * r_b
            if prev_reference_gap[q] - closer < pair_margin[p]:  # may have come within the margin
                continue
            manifold_cached[p] = 1  # still apart: nothing to compute
            manifold_reference_position[p] = ref_x
            manifold_reference_rotation[p] = ref_q
            manifold_reference_gap[p] = prev_reference_gap[q]
            manifold_point_count[p] = 0
            continue
        if dq < CACHE_COS_MAX_DELTA_ROTATION_DIV2:
            continue
        # b's cached points swing with b's turn relative to a: each moves by at most
        # |Δx| + Δθ·|its lever from b's centre| (a ball spinning in place must not keep its points)
        lever = float(0.0)
        for k in range(count):
            lever = wp.max(lever, wp.length(prev_local_b[q * MAX_MANIFOLD_POINTS + k]))
        moved = wp.length(rel_x - ref_x) + 2.0 * wp.acos(wp.min(dq, 1.0)) * lever
        if moved > CACHE_MAX_DELTA_POSITION:
            continue
        manifold_cached[p] = 1
        manifold_reference_position[p] = ref_x
        manifold_reference_rotation[p] = ref_q
        n = wp.quat_rotate(body_rotation[prev_normal_body[q]], prev_normal_local[q])
        xb = body_position[b]
        for k in range(count):
            s = q * MAX_MANIFOLD_POINTS + k
            o = p * MAX_MANIFOLD_POINTS + k
            pa = xa + wp.quat_rotate(qa, prev_local_a[s])
            pb = xb + wp.quat_rotate(qb, prev_local_b[s])
            sep = wp.dot(pb - pa, n)
            contact_point_a[o] = pb - sep * n
            contact_point_b[o] = pb
            contact_separation[o] = sep
            contact_feature[o] = prev_feature[s]
        manifold_point_count[p] = count
        manifold_normal[p] = n


@wp.kernel
def narrowphase(
    # inputs
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    pair_margin: wp.array(dtype=float),
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    manifold_cached: wp.array(dtype=int),
    # outputs
    manifold_reference_gap: wp.array(dtype=float),
    manifold_point_count: wp.array(dtype=int),
    manifold_normal: wp.array(dtype=wp.vec3),
    contact_point_a: wp.array(dtype=wp.vec3),
    contact_point_b: wp.array(dtype=wp.vec3),
    contact_separation: wp.array(dtype=float),
    contact_feature: wp.array(dtype=int),
):
    """One thread per pair; see the module docstring. Pairs whose manifold was reused
    (reuse_manifolds) are skipped."""
    for p in range(block_begin(wp.tid(), pair_count[0], stride), block_end(wp.tid(), pair_count[0], stride)):
        if manifold_cached[p] != 0:
            continue
        ia = pairs[p][0]
        ib = pairs[p][1]
        flip = body_shape_type[ia] > body_shape_type[ib]
        if flip:
            ia = pairs[p][1]
            ib = pairs[p][0]
        origin = body_position[ia]
        a = make_convex(body_shape_type[ia], wp.vec3(0.0), body_rotation[ia], body_shape_params[ia])
        b = make_convex(
            body_shape_type[ib], body_position[ib] - origin, body_rotation[ib], body_shape_params[ib]
        )
        scale = bound_radius(a)
        if b.kind != SHAPE_PLANE:
            scale = wp.min(scale, bound_radius(b))
        scale = wp.max(scale, 1.0e-6)
        margin = pair_margin[p]

        nc, n, P, S, F = collide_canonical(a, b, margin, scale)
        count, idx = reduce_candidates(P, S, nc, n, scale)
        if nc == 0:  # apart: at least the margin, or what the routine proved
            manifold_reference_gap[p] = wp.max(margin, S[0])

        base = p * MAX_MANIFOLD_POINTS
        for k in range(count):
            i = idx[k]
            pb = P[i] + origin
            pa = pb - S[i] * n
            if flip:
                contact_point_a[base + k] = pb
                contact_point_b[base + k] = pa
            else:
                contact_point_a[base + k] = pa
                contact_point_b[base + k] = pb
            contact_separation[base + k] = S[i]
            contact_feature[base + k] = F[i]
        manifold_point_count[p] = count
        if flip:
            manifold_normal[p] = -n
        else:
            manifold_normal[p] = n
