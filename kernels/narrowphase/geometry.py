"""Small geometry helpers of the narrowphase."""

import warp as wp

from ..common import shape_bounding_radius
from .constants import Convex

wp.set_module_options({"enable_backward": False})  # contact generation is not differentiated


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
