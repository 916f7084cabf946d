"""GJK distance and the proximal penetration iteration (for pairs with no closed form)."""

import warp as wp

from .constants import Convex, FAR, GJK_MAX_ITERATIONS, GJK_REL_TOL, mat16x3, mat43, vec16, vec16i
from .support import separation_along, support_core

wp.set_module_options({"enable_backward": False})  # contact generation is not differentiated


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
