"""Convex hulls and compounds on the device: one world's hulls and compound children packed in flat
arrays (``HullArrays``, which the narrowphase, rays, rendering and drawing all take), the hull's
support function, supporting features and ray test, and a body's children (``body_child``).

A compound body's ``shape_params`` are (hx, hy, hz, compound index): a box about the body's origin
(the children's centre of mass) that holds every child, and the compound's row in
``HullArrays.compound_span``; each child is a convex shape (never a plane or a compound) with its
own type, params (a hull child's row in the hulls) and pose in the body's frame. Every other body
is its own single child (``body_child_count`` 1), so a stage that loops over a body's children
treats every body alike.

A hull body's ``shape_params`` are (hx, hy, hz, hull index): the half extents of a box about the
body's origin (the hull's centroid, axes its principal axes) that holds every vertex, and the row
of the hull in ``HullArrays.span``. The box makes the hull's world AABB and bounding radius the
box's (kernels/common.py), so those need no vertex loop.

Faces are the hull's planar polygons (coplanar triangles of qhull merged) in cyclic order; a face
with more than ``HULL_FACE_VERTICES`` vertices keeps that many, evenly spaced: its contact polygon
is then inscribed in the true face (as a cylinder's cap is, kernels/narrowphase/constants.py).

Feature codes (kernels/narrowphase/support.py): face f is ``HULL_FACE_CODE + f % 320``, edge e
``HULL_EDGE_CODE + e % 384``, vertex v ``HULL_VERTEX_CODE + v % 256`` (ids local to the hull): unique
for hulls of up to 256 vertices and 320 faces, which the warm start's matching relies on; beyond,
two features far apart may share a code (a warm start then starts from the other's impulse).
"""

import warp as wp

from .common import SHAPE_COMPOUND, SHAPE_MESH, SHAPE_PLANE, shape_world_aabb

wp.set_module_options({"enable_backward": False})

HULL_FACE_VERTICES = wp.constant(8)
HULL_FACE_CODE = wp.constant(64)
HULL_EDGE_CODE = wp.constant(384)
HULL_VERTEX_CODE = wp.constant(768)
hull_face8 = wp.types.vector(length=8, dtype=wp.int32)


@wp.struct
class HullArrays:
    """Every hull of a world (warpbody/hulls.py builds it). Vertices are in the body's frame [m]."""

    span: wp.array(dtype=wp.vec4i)  # per hull: first vertex, vertex count, first face, face count
    edge_span: wp.array(dtype=wp.vec2i)  # per hull: first edge, edge count
    vertex: wp.array(dtype=wp.vec3)  # [m]
    face_plane: wp.array(dtype=wp.vec4)  # outward unit normal n and offset d: the solid is n·x <= d
    face_size: wp.array(dtype=int)  # vertices of the face's contact polygon (<= HULL_FACE_VERTICES)
    face_vertex: wp.array(dtype=hull_face8)  # their indices within the hull, in cyclic order
    edge: wp.array(dtype=wp.vec2i)  # each edge's two vertex indices within the hull
    compound_span: wp.array(dtype=wp.vec2i)  # per compound: first child, child count
    child_type: wp.array(dtype=int)  # per child: its shape type (kernels/common.py)
    child_params: wp.array(dtype=wp.vec4)  # its params (a hull child's with its hull row)
    child_position: wp.array(dtype=wp.vec3)  # [m] its origin in the compound body's frame
    child_rotation: wp.array(dtype=wp.quat)  # its rotation in the body's frame
    compound_bvh: wp.array(dtype=wp.uint64)  # per compound: a triangle mesh's wp.Mesh (its triangles), else 0


@wp.func
def body_child_count(h: HullArrays, shape_type: int, params: wp.vec4):
    """Children of a body: a compound's (a triangle mesh's triangles), 1 for every other shape."""
    if shape_type == SHAPE_COMPOUND or shape_type == SHAPE_MESH:
        return h.compound_span[int(params[3])][1]
    return 1


@wp.func
def body_child(h: HullArrays, shape_type: int, params: wp.vec4, child: int):
    """(type, params, position, rotation in the body's frame) of a body's child: the body's own
    shape at its origin unless it is a compound (or a triangle mesh: child k is its triangle k)."""
    if shape_type == SHAPE_COMPOUND or shape_type == SHAPE_MESH:
        c = h.compound_span[int(params[3])][0] + child
        return h.child_type[c], h.child_params[c], h.child_position[c], h.child_rotation[c]
    return shape_type, params, wp.vec3(0.0), wp.quat_identity()


@wp.func
def child_surface(compound_span: wp.array(dtype=wp.vec2i), child_material: wp.array(dtype=wp.vec2), shape_type: int,
                  params: wp.vec4, child: int, friction: float, restitution: float):
    """(friction, restitution) of a body's child: a compound child's own material where it has one
    (warpbody/hulls.py's child_material: friction >= 0), else the body's."""
    if shape_type == SHAPE_COMPOUND:
        m = child_material[compound_span[int(params[3])][0] + child]
        if m[0] >= 0.0:
            return m[0], m[1]
    return friction, restitution


@wp.func
def hull_support_index(h: HullArrays, hull: int, dl: wp.vec3):
    """Row of the vertex extreme along the local direction dl (the first of equals)."""
    s = h.span[hull]
    best = s[0]
    bd = wp.dot(h.vertex[best], dl)
    for i in range(s[0] + 1, s[0] + s[1]):
        dv = wp.dot(h.vertex[i], dl)
        if dv > bd:
            bd = dv
            best = i
    return best


@wp.func
def hull_support(h: HullArrays, hull: int, dl: wp.vec3):
    """The vertex extreme along the local direction dl."""
    return h.vertex[hull_support_index(h, hull, dl)]


@wp.func
def hull_best_face(h: HullArrays, hull: int, dl: wp.vec3):
    """(face row, its normal) of the face whose normal is closest to dl (local)."""
    s = h.span[hull]
    f = s[2]
    best = float(-2.0)
    for k in range(s[2], s[2] + s[3]):
        p = h.face_plane[k]
        c = p[0] * dl[0] + p[1] * dl[1] + p[2] * dl[2]
        if c > best:
            best = c
            f = k
    p = h.face_plane[f]
    return f, wp.vec3(p[0], p[1], p[2])


@wp.func
def ray_hull(h: HullArrays, hull: int, o: wp.vec3, u: wp.vec3):
    """Entry distance and outward normal of the local ray (o, u) into the hull (the intersection of
    its faces' half spaces); a miss from inside, as every shape's ray test."""
    s = h.span[hull]
    t_near = float(-1.0e30)
    t_far = float(1.0e30)
    nrm = wp.vec3(0.0)
    inside = int(1)
    for k in range(s[2], s[2] + s[3]):
        p = h.face_plane[k]
        n = wp.vec3(p[0], p[1], p[2])
        s0 = wp.dot(n, o) - p[3]  # > 0: outside this face's plane
        dn = wp.dot(n, u)
        if s0 > 0.0:
            inside = 0
        if dn == 0.0:
            if s0 > 0.0:
                return wp.vec4(-1.0, 0.0, 0.0, 0.0)
        else:
            t = -s0 / dn
            if dn < 0.0:
                if t > t_near:
                    t_near = t
                    nrm = n
            else:
                t_far = wp.min(t_far, t)
    if inside == 1 or t_near > t_far or t_near < 0.0:
        return wp.vec4(-1.0, 0.0, 0.0, 0.0)
    return wp.vec4(t_near, nrm[0], nrm[1], nrm[2])


@wp.func
def hull_contains(h: HullArrays, hull: int, x: wp.vec3):
    """x (local) strictly inside every face plane."""
    s = h.span[hull]
    for k in range(s[2], s[2] + s[3]):
        p = h.face_plane[k]
        if p[0] * x[0] + p[1] * x[1] + p[2] * x[2] >= p[3]:
            return False
    return True


@wp.func
def mesh_box(h: HullArrays, params: wp.vec4, x: wp.vec3, q: wp.quat, lo: wp.vec3, hi: wp.vec3):
    """(BVH id, lower, upper): the world box (lo, hi) as a box in the frame of the triangle mesh at
    (x, q) (the box around the turned box), to query its BVH with."""
    c = wp.quat_rotate_inv(q, 0.5 * (lo + hi) - x)
    e = 0.5 * (hi - lo)
    ax = wp.quat_rotate_inv(q, wp.vec3(1.0, 0.0, 0.0))
    ay = wp.quat_rotate_inv(q, wp.vec3(0.0, 1.0, 0.0))
    az = wp.quat_rotate_inv(q, wp.vec3(0.0, 0.0, 1.0))
    r = wp.vec3(wp.abs(ax[0]) * e[0] + wp.abs(ay[0]) * e[1] + wp.abs(az[0]) * e[2],
                wp.abs(ax[1]) * e[0] + wp.abs(ay[1]) * e[1] + wp.abs(az[1]) * e[2],
                wp.abs(ax[2]) * e[0] + wp.abs(ay[2]) * e[1] + wp.abs(az[2]) * e[2])
    return h.compound_bvh[int(params[3])], c - r, c + r


@wp.func
def child_world_box(h: HullArrays, shape_type: int, params: wp.vec4, x: wp.vec3, q: wp.quat, child: int,
                    grow: float):
    """(lower, upper): the world box of a body's child (body_child) at the body's pose (x, q), grown by
    ``grow`` on every side."""
    ct, cp, co, cq = body_child(h, shape_type, params, child)
    off, half = shape_world_aabb(ct, cp, q * cq)
    c = x + wp.quat_rotate(q, co) + off
    g = half + wp.vec3(grow)
    return c - g, c + g


@wp.func
def children_may_touch(h: HullArrays, type_a: int, params_a: wp.vec4, xa: wp.vec3, qa: wp.quat, ca: int,
                       type_b: int, params_b: wp.vec4, xb: wp.vec3, qb: wp.quat, cb: int, margin: float):
    """Whether child ca of body a can be within ``margin`` of child cb of body b at their poses: their
    world boxes, a's grown by the margin, overlap (a plane's box is everything). Two compounds touching
    make a pair only of children that may touch, not every child of one with every child of the other."""
    if type_b == SHAPE_PLANE:
        return True
    alo, ahi = child_world_box(h, type_a, params_a, xa, qa, ca, margin)
    blo, bhi = child_world_box(h, type_b, params_b, xb, qb, cb, 0.0)
    return (alo[0] <= bhi[0] and blo[0] <= ahi[0] and alo[1] <= bhi[1] and blo[1] <= ahi[1]
            and alo[2] <= bhi[2] and blo[2] <= ahi[2])

