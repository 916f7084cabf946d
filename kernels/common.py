"""Constants and ``@wp.func`` helpers shared by every pipeline stage.

Shape encoding (``body_shape_type``, ``body_shape_params``; params are in the body's local frame):

=============  ====  =====================================================
shape          type  params (vec4)
=============  ====  =====================================================
box            0     half extents (hx, hy, hz), 0                      [m]
sphere         1     radius, 0, 0, 0                                    [m]
capsule        2     radius, half height of the segment (along y), 0, 0 [m]
cylinder       3     radius, half height (along y), 0, 0                [m]
cone           4     base radius, half height h (along y), 0, 0: the   [m]
                     origin is the centroid, base at -h/2, apex at 1.5h
convex hull    5     half extents of a box about the centroid that     [m]
                     holds the hull, its row in the world's hulls
                     (kernels/hulls.py): the vertices live there
plane          6     unit normal (nx, ny, nz), offset d: n·x = d        [m]
compound       7     half extents of a box about the body's origin     [m]
                     (the children's centre of mass) that holds every
                     child, its row in the world's compounds
                     (kernels/hulls.py): the children live there
triangle mesh  8     half extents of its box (about its centre), its   [m]
                     row in the world's compounds: a compound of
                     triangles with a BVH (static only)
(triangle)     9     a mesh's child only: half extents of the          [m]
                     triangle's box about its centroid, its row in the
                     world's triangles (a flat two-faced hull)
(free slot)    -1    unused
=============  ====  =====================================================
"""

import warp as wp

SHAPE_NONE = wp.constant(-1)
SHAPE_BOX = wp.constant(0)
SHAPE_SPHERE = wp.constant(1)
SHAPE_CAPSULE = wp.constant(2)
SHAPE_CYLINDER = wp.constant(3)
SHAPE_CONE = wp.constant(4)
SHAPE_HULL = wp.constant(5)
SHAPE_PLANE = wp.constant(6)  # the pair table's last kind: a pair's routine takes its shapes in kind order
SHAPE_COMPOUND = wp.constant(7)  # never in the pair table: its children are (kernels/narrowphase/dispatch.py)
SHAPE_MESH = wp.constant(8)  # a compound of triangles found through its BVH (static only)
SHAPE_TRIANGLE = wp.constant(9)  # a mesh's child: collided as a hull of the world's triangles

# A plane's AABB is clamped to this half size so that the broadphase tree stays finite.
PLANE_EXTENT = wp.constant(1.0e5)


@wp.func
def world_inv_inertia_mul(q: wp.quat, inv_inertia_local: wp.vec3, v: wp.vec3):
    """I_world^-1 · v for a diagonal local inverse inertia, without building the matrix."""
    vl = wp.quat_rotate_inv(q, v)
    return wp.quat_rotate(q, wp.cw_mul(inv_inertia_local, vl))


@wp.func
def world_inertia_mul(q: wp.quat, inertia_local: wp.vec3, v: wp.vec3):
    vl = wp.quat_rotate_inv(q, v)
    return wp.quat_rotate(q, wp.cw_mul(inertia_local, vl))


@wp.func
def quat_integrate(q: wp.quat, omega: wp.vec3, h: float):
    """Exact exponential map: rotate q by the world-frame angular velocity omega over time h."""
    speed = wp.length(omega)
    angle = speed * h
    if angle < 1.0e-9:
        return q
    dq = wp.quat_from_axis_angle(omega / speed, angle)
    return wp.normalize(dq * q)


# [m/s], [rad/s] the largest velocity component a body keeps (warpbody.validation.MAX_SPEED, the
# documented range): gravity, forces, torques and solver passes that would push past it are capped
# (kernels/integrate.py, kernels/joints.py), so that
# the step's float32 lengths (|ω|, |v|, whose squares overflow past 1.8e19) stay finite
MAX_SPEED = wp.constant(1.0e18)


@wp.func
def cap_speed(v: wp.vec3):
    """``v`` scaled so that no component exceeds MAX_SPEED, without squaring (an infinite component,
    e.g. a float32 force over a tiny mass, becomes ±MAX_SPEED and the finite ones 0)."""
    m = wp.max(wp.max(wp.abs(v[0]), wp.abs(v[1])), wp.abs(v[2]))
    if m <= MAX_SPEED:
        return v
    if m > 3.0e38:  # inf (NaN compares false above and stays NaN)
        return wp.vec3(wp.where(wp.abs(v[0]) > 3.0e38, wp.sign(v[0]) * MAX_SPEED, 0.0),
                       wp.where(wp.abs(v[1]) > 3.0e38, wp.sign(v[1]) * MAX_SPEED, 0.0),
                       wp.where(wp.abs(v[2]) > 3.0e38, wp.sign(v[2]) * MAX_SPEED, 0.0))
    return v * (MAX_SPEED / m)


@wp.func
def rotate_by(q: wp.quat, dtheta: wp.vec3):
    """q advanced by a small world-frame rotation vector (first order, renormalised): the
    position projections' rotation update."""
    dq = wp.quat(dtheta[0], dtheta[1], dtheta[2], 0.0) * q
    return wp.normalize(wp.quat(q[0] + 0.5 * dq[0], q[1] + 0.5 * dq[1], q[2] + 0.5 * dq[2], q[3] + 0.5 * dq[3]))


@wp.func
def quat_slerp(a: wp.quat, b: wp.quat, t: float):
    """Shortest-arc slerp; falls back to nlerp for nearly equal rotations."""
    d = wp.dot(wp.vec4(a[0], a[1], a[2], a[3]), wp.vec4(b[0], b[1], b[2], b[3]))
    bb = b
    if d < 0.0:
        d = -d
        bb = wp.quat(-b[0], -b[1], -b[2], -b[3])
    if d > 0.9995:
        r = wp.quat(
            a[0] + t * (bb[0] - a[0]),
            a[1] + t * (bb[1] - a[1]),
            a[2] + t * (bb[2] - a[2]),
            a[3] + t * (bb[3] - a[3]),
        )
        return wp.normalize(r)
    theta = wp.acos(d)
    s = wp.sin(theta)
    wa = wp.sin((1.0 - t) * theta) / s
    wb = wp.sin(t * theta) / s
    return wp.quat(
        wa * a[0] + wb * bb[0], wa * a[1] + wb * bb[1], wa * a[2] + wb * bb[2], wa * a[3] + wb * bb[3]
    )


@wp.func
def shape_bounding_radius(shape_type: int, params: wp.vec4):
    """Radius [m] of the smallest sphere about the shape's origin that holds it (0 for a plane; a
    hull's or a compound's box's, which holds it)."""
    if shape_type == SHAPE_BOX or shape_type == SHAPE_HULL or shape_type >= SHAPE_COMPOUND:
        return wp.length(wp.vec3(params[0], params[1], params[2]))
    if shape_type == SHAPE_SPHERE:
        return params[0]
    if shape_type == SHAPE_CAPSULE:
        return params[0] + params[1]
    if shape_type == SHAPE_CYLINDER:
        return wp.sqrt(params[0] * params[0] + params[1] * params[1])
    if shape_type == SHAPE_CONE:  # the apex (1.5 h up) or the base rim (r out, h/2 down)
        return wp.max(1.5 * params[1], wp.sqrt(params[0] * params[0] + 0.25 * params[1] * params[1]))
    return 0.0


@wp.func
def cone_extents(r: float, h: float, ay: wp.vec3):
    """The world box of a cone about its centroid, axis ay: the hull of the apex (1.5 h along ay)
    and the base disc (h/2 the other way; its extent along axis k is r sqrt(1 - ay_k²))."""
    rim = wp.vec3(r * wp.sqrt(wp.max(1.0 - ay[0] * ay[0], 0.0)), r * wp.sqrt(wp.max(1.0 - ay[1] * ay[1], 0.0)),
                  r * wp.sqrt(wp.max(1.0 - ay[2] * ay[2], 0.0)))
    apex = ay * (1.5 * h)
    base = ay * (-0.5 * h)
    return wp.min(apex, base - rim), wp.max(apex, base + rim)


@wp.func
def shape_world_aabb(shape_type: int, params: wp.vec4, q: wp.quat):
    """(centre offset from the body's origin, half extents) of the world AABB of a rotated shape,
    tight for sphere, capsule, cylinder and cone. The centre is the body's origin for every shape
    but the cone, whose centroid is a quarter of the height above its base, not its box's middle."""
    if shape_type == SHAPE_CONE:
        lo, hi = cone_extents(params[0], params[1], wp.quat_rotate(q, wp.vec3(0.0, 1.0, 0.0)))
        return 0.5 * (lo + hi), 0.5 * (hi - lo)
    return wp.vec3(0.0, 0.0, 0.0), centred_aabb_half(shape_type, params, q)


@wp.func
def centred_aabb_half(shape_type: int, params: wp.vec4, q: wp.quat):
    """Half extents of the world AABB of a rotated shape whose box is centred on its origin (every
    one but the cone: ``shape_world_aabb``)."""
    if shape_type == SHAPE_SPHERE:
        return wp.vec3(params[0], params[0], params[0])
    ax = wp.quat_rotate(q, wp.vec3(1.0, 0.0, 0.0))
    ay = wp.quat_rotate(q, wp.vec3(0.0, 1.0, 0.0))
    az = wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))
    if shape_type == SHAPE_BOX or shape_type == SHAPE_HULL or shape_type >= SHAPE_COMPOUND:  # its box's
        return wp.vec3(
            wp.abs(ax[0]) * params[0] + wp.abs(ay[0]) * params[1] + wp.abs(az[0]) * params[2],
            wp.abs(ax[1]) * params[0] + wp.abs(ay[1]) * params[1] + wp.abs(az[1]) * params[2],
            wp.abs(ax[2]) * params[0] + wp.abs(ay[2]) * params[1] + wp.abs(az[2]) * params[2],
        )
    r = params[0]
    h = params[1]
    if shape_type == SHAPE_CAPSULE:
        return wp.vec3(
            wp.abs(ay[0]) * h + r, wp.abs(ay[1]) * h + r, wp.abs(ay[2]) * h + r
        )
    if shape_type == SHAPE_CYLINDER:
        # disc of radius r with normal ay: extent along axis k is r*sqrt(1 - ay_k^2)
        return wp.vec3(
            wp.abs(ay[0]) * h + r * wp.sqrt(wp.max(1.0 - ay[0] * ay[0], 0.0)),
            wp.abs(ay[1]) * h + r * wp.sqrt(wp.max(1.0 - ay[1] * ay[1], 0.0)),
            wp.abs(ay[2]) * h + r * wp.sqrt(wp.max(1.0 - ay[2] * ay[2], 0.0)),
        )
    return wp.vec3(0.0, 0.0, 0.0)


@wp.func
def block_begin(t: int, n: int, threads: int):
    """First item of thread t when ``threads`` threads share n items in contiguous blocks: one
    item per thread when there are as many threads as items (CUDA), long runs on the CPU, where a
    thread's items are then walked in memory order."""
    chunk = (n + threads - 1) // threads
    return wp.min(t * chunk, n)


@wp.func
def block_end(t: int, n: int, threads: int):
    chunk = (n + threads - 1) // threads
    return wp.min((t + 1) * chunk, n)


@wp.func
def find_previous_pair(a: int, b: int, children: wp.vec2i, prev_row_offset: wp.array(dtype=int),
                       prev_row_count: wp.array(dtype=int), prev_pairs: wp.array(dtype=wp.vec2i),
                       prev_pair_children: wp.array(dtype=wp.vec2i)):
    """Slot of last step's pair of bodies a and b between the same children (a's, b's), or -1. A
    pair lives in its owner's broadphase row, and the owner may have been either body, so both
    rows are searched."""
    for side in range(2):
        owner = a
        other = b
        kids = children
        if side == 1:
            owner = b
            other = a
            kids = wp.vec2i(children[1], children[0])
        start = prev_row_offset[owner]
        for q in range(start, start + prev_row_count[owner]):
            pq = prev_pairs[q]
            if pq[0] == owner and pq[1] == other and prev_pair_children[q] == kids:
                return q
    return -1


@wp.func
def other_world(i: int, world_index: int, body_world: wp.array(dtype=wp.int32)):
    """Body i is of another world than the one drawn (``world_index`` >= 0; -1 draws every world;
    a shared body, world < 0, is of every world)."""
    return world_index >= 0 and body_world[i] >= 0 and body_world[i] != world_index
