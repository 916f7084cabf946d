"""Tolerances, fixed-size vector types and the Convex shape the pair routines share."""

import math

import warp as wp

from ..hulls import HullArrays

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
    hull: int  # a hull's row in hulls (kernels/hulls.py); -1 for every other kind
    hulls: HullArrays  # the world's hulls (read only for a hull)
