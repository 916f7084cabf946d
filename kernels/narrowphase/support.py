"""Support functions and supporting features of the cores (the point or segment a radius is added to)."""

import warp as wp

from ..common import SHAPE_BOX, SHAPE_CAPSULE, SHAPE_CONE, SHAPE_CYLINDER, SHAPE_HULL
from ..hulls import HULL_EDGE_CODE, HULL_FACE_CODE, HULL_VERTEX_CODE, hull_best_face, hull_support, hull_support_index
from .constants import CAP_ANGLE, CAP_SIDES, Convex, FEATURE_SIN, mat83
from .geometry import basis, sgn, vabs

wp.set_module_options({"enable_backward": False})  # contact generation is not differentiated


@wp.func
def radial(dl: wp.vec3):
    """(length, unit x, unit z) of dl's part across the local y axis ((0, 1, 0) when it has none)."""
    rr = wp.sqrt(dl[0] * dl[0] + dl[2] * dl[2])
    if rr > 1.0e-12:
        return wp.vec3(rr, dl[0] / rr, dl[2] / rr)
    return wp.vec3(rr, 1.0, 0.0)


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
    elif s.kind == SHAPE_CONE:
        # the apex (1.5 h up) or the base rim point towards d (h/2 down)
        rr = wp.sqrt(dl[0] * dl[0] + dl[2] * dl[2])
        rim = wp.vec3(g[0], -0.5 * g[1], 0.0)
        if rr > 1.0e-12:
            rim = wp.vec3(g[0] * dl[0] / rr, -0.5 * g[1], g[0] * dl[2] / rr)
        apex = wp.vec3(0.0, 1.5 * g[1], 0.0)
        p = rim
        if wp.dot(apex, dl) > wp.dot(rim, dl):
            p = apex
    elif s.kind == SHAPE_HULL:
        p = hull_support(s.hulls, s.hull, dl)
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
    if s.kind == SHAPE_CONE:  # its one flat face, the base (callers check it is near d)
        return 1, wp.quat_rotate(s.rot, wp.vec3(0.0, -1.0, 0.0))
    if s.kind == SHAPE_HULL:
        f, nf = hull_best_face(s.hulls, s.hull, dl)
        return 1, wp.quat_rotate(s.rot, nf)
    return 0, d


@wp.func
def hull_feature(s: Convex, dl: wp.vec3):
    """A hull's supporting feature for the local unit direction dl: (count, local vertices, code).
    The face whose normal is within FEATURE_SIN of dl, else the edge at the support vertex that is
    within FEATURE_SIN of perpendicular to dl, else that vertex (codes: kernels/hulls.py)."""
    V = mat83()
    h = s.hulls
    sp = h.span[s.hull]
    f, nf = hull_best_face(h, s.hull, dl)
    if wp.length(wp.cross(nf, dl)) <= FEATURE_SIN:
        fv = h.face_vertex[f]
        count = h.face_size[f]
        for k in range(count):
            V[k] = h.vertex[sp[0] + fv[k]]
        return count, V, HULL_FACE_CODE + (f - sp[2]) % 320
    iv = hull_support_index(h, s.hull, dl)
    V[0] = h.vertex[iv]
    es = h.edge_span[s.hull]
    best = float(FEATURE_SIN)
    other = int(-1)
    code = HULL_VERTEX_CODE + (iv - sp[0]) % 256
    for e in range(es[0], es[0] + es[1]):
        ev = h.edge[e]
        j = int(-1)
        if sp[0] + ev[0] == iv:
            j = sp[0] + ev[1]
        elif sp[0] + ev[1] == iv:
            j = sp[0] + ev[0]
        if j >= 0:
            de = h.vertex[j] - V[0]
            c = wp.abs(wp.dot(de, dl)) / wp.max(wp.length(de), 1.0e-30)
            if c <= best:
                best = c
                other = j
                code = HULL_EDGE_CODE + (e - es[0]) % 384
    if other < 0:
        return 1, V, code
    V[1] = h.vertex[other]
    return 2, V, code


@wp.func
def cap_polygon(r: float, y: float):
    """The CAP_SIDES-gon inscribed in the circle of radius r at height y (a cylinder's cap, a
    cone's base), in cyclic order."""
    V = mat83()
    for k in range(CAP_SIDES):
        ang = float(k) * CAP_ANGLE
        V[k] = wp.vec3(r * wp.cos(ang), y, r * wp.sin(ang))
    return V


@wp.func
def support_feature(s: Convex, d: wp.vec3):
    """The feature of s's core that supports the unit direction d: (count, world vertices in cyclic
    order, feature code). Codes: box face 0-5, edge 6-17, vertex 18-25; cylinder cap 26-27, side
    line 28, rim point 29; capsule segment 30, end 31-32; sphere 33; cone base 34, side line 35,
    rim point 36, apex 37; a hull's from 64 (kernels/hulls.py)."""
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
        rad = radial(dl)
        rr = rad[0]
        cx = rad[1]
        cz = rad[2]
        sy = sgn(dl[1])
        if rr <= FEATURE_SIN:
            V = cap_polygon(r, sy * hh)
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
    elif s.kind == SHAPE_CONE:
        r = g[0]
        hh = g[1]
        rad = radial(dl)
        rr = rad[0]
        cx = rad[1]
        cz = rad[2]
        # the side's outward normal towards (cx, cz): tilted up from horizontal by atan(r / 2h)
        slant = wp.sqrt(r * r + 4.0 * hh * hh)
        side_n = wp.vec3(2.0 * hh * cx / slant, r / slant, 2.0 * hh * cz / slant)
        rim = wp.vec3(r * cx, -0.5 * hh, r * cz)
        apex = wp.vec3(0.0, 1.5 * hh, 0.0)
        if dl[1] < 0.0 and rr <= FEATURE_SIN:
            V = cap_polygon(r, -0.5 * hh)
            count = CAP_SIDES
            code = 34
        elif wp.length(wp.cross(dl, side_n)) <= FEATURE_SIN and wp.dot(dl, side_n) > 0.0:
            V[0] = rim
            V[1] = apex
            count = 2
            code = 35
        elif wp.dot(apex, dl) > wp.dot(rim, dl):
            V[0] = apex
            code = 37
        else:
            V[0] = rim
            code = 36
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
    elif s.kind == SHAPE_HULL:
        count, V, code = hull_feature(s, dl)
    else:
        code = 33
    for k in range(count):
        V[k] = s.pos + wp.quat_rotate(s.rot, V[k])
    return count, V, code
