"""Debug lines (Bullet's btIDebugDraw): every body writes its lines into one dense buffer.

A body's lines are, in order: AABB, wireframe, frames, normals. Two passes over the bodies: ``count_body_lines`` gives each body its line count for the mode
flags, an inclusive scan turns the counts into offsets, and ``write_body_lines`` writes the lines
there. Contact points take the same two passes over the pairs (``count_contact_lines``,
``write_contact_lines``), in the order of ``World.contacts()``.

Line counts per body (S = CIRCLE_SEGMENTS):

==============  =========  ====  ======  ======  ======
shape           wireframe  aabb  frames  normals  note
==============  =========  ====  ======  ======  ======
box             12         12    3       6        the 12 edges; a normal per face
sphere          3 S        12    3       0        three great circles (as Bullet)
capsule         4 S + 4    12    3       0        rings at the cap centres, 4 side lines, 2 arcs per cap
cylinder        2 S + 4    12    3       2        rim circles, 4 side lines; the cap normals
plane           2 G        0     3       1        a G × G grid around the point nearest the origin
==============  =========  ====  ======  ======  ======
"""

import warp as wp

from . import joints as joint_kernels
from .common import other_world
from .hulls import HullArrays, body_child, body_child_count
from .common import (SHAPE_BOX, SHAPE_CAPSULE, SHAPE_CONE, SHAPE_CYLINDER, SHAPE_HULL, SHAPE_NONE, SHAPE_PLANE,
                     SHAPE_SPHERE, SHAPE_COMPOUND, SHAPE_TRIANGLE,
                     block_begin, block_end, shape_world_aabb)

# Bullet's btIDebugDraw::DebugDrawModes
DBG_DRAW_WIREFRAME = wp.constant(1)
DBG_DRAW_AABB = wp.constant(2)
DBG_DRAW_CONTACT_POINTS = wp.constant(8)
DBG_DRAW_NORMALS = wp.constant(16384)
DBG_DRAW_FRAMES = wp.constant(32768)

CIRCLE_SEGMENTS = wp.constant(16)
PLANE_GRID_LINES = wp.constant(11)  # per direction
PLANE_GRID_HALF = wp.constant(10.0)  # m, half size of the drawn grid
FRAME_SCALE = wp.constant(2.0)  # frame axis i: 2 × the shape's half extent along it: half of it outside
FRAME_LENGTH = wp.constant(1.0)  # m, a plane's axes (Bullet's drawTransform(transform, 1.0))
NORMAL_LENGTH = wp.constant(1.0)  # m, Bullet's triangle-normal length

ACTIVE_TAG = wp.constant(1)
ISLAND_SLEEPING = wp.constant(2)
WANTS_DEACTIVATION = wp.constant(3)
DISABLE_DEACTIVATION = wp.constant(4)
DISABLE_SIMULATION = wp.constant(5)


@wp.func
def shape_wire_lines(t: int, p: wp.vec4, hulls: HullArrays, triangles: HullArrays):
    """Lines of a shape's wireframe (not a compound's: its children's; a mesh triangle's: the edges of
    its flat hull in ``triangles``)."""
    if t == SHAPE_TRIANGLE:
        return triangles.edge_span[int(p[3])][1]
    if t == SHAPE_BOX:
        return 12
    if t == SHAPE_SPHERE:
        return 3 * CIRCLE_SEGMENTS
    if t == SHAPE_CAPSULE:
        return 4 * CIRCLE_SEGMENTS + 4
    if t == SHAPE_CYLINDER:
        return 2 * CIRCLE_SEGMENTS + 4
    if t == SHAPE_CONE:
        return CIRCLE_SEGMENTS + 4
    if t == SHAPE_HULL:
        return hulls.edge_span[int(p[3])][1]
    if t == SHAPE_PLANE:
        return 2 * PLANE_GRID_LINES
    return 0


@wp.func
def shape_normal_lines(t: int, p: wp.vec4, hulls: HullArrays, triangles: HullArrays):
    """Lines of a shape's face normals (not a compound's: its children's; a mesh triangle: one a side)."""
    if t == SHAPE_TRIANGLE:
        return triangles.span[int(p[3])][3]
    if t == SHAPE_BOX:
        return 6
    if t == SHAPE_CYLINDER:
        return 2
    if t == SHAPE_CONE:
        return 1
    if t == SHAPE_HULL:
        return hulls.span[int(p[3])][3]
    if t == SHAPE_PLANE:
        return 1
    return 0


@wp.func
def body_line_count(flags: int, t: int, p: wp.vec4, hulls: HullArrays, triangles: HullArrays):
    if t == SHAPE_NONE:
        return 0
    n = int(0)
    for c in range(body_child_count(hulls, t, p)):  # a compound: its children's
        kc, pc, xc, qc = body_child(hulls, t, p, c)
        if (flags & DBG_DRAW_WIREFRAME) != 0:
            n += shape_wire_lines(kc, pc, hulls, triangles)
        if (flags & DBG_DRAW_NORMALS) != 0:
            n += shape_normal_lines(kc, pc, hulls, triangles)
    if (flags & DBG_DRAW_AABB) != 0 and t != SHAPE_PLANE:
        n += 12
    if (flags & DBG_DRAW_FRAMES) != 0:
        n += 3
    return n


@wp.func
def body_size(t: int, p: wp.vec4):
    """The shape's largest half extent in its own frame [m]; 0 for a plane (unbounded)."""
    if t == SHAPE_BOX or t == SHAPE_HULL or t >= SHAPE_COMPOUND:  # its box's
        return wp.max(wp.max(p[0], p[1]), p[2])
    if t == SHAPE_SPHERE:
        return p[0]
    if t == SHAPE_CAPSULE:
        return p[0] + p[1]
    if t == SHAPE_CYLINDER:
        return wp.max(p[0], p[1])
    if t == SHAPE_CONE:  # the apex, 1.5 h from the centroid
        return wp.max(p[0], 1.5 * p[1])
    return 0.0


@wp.func
def frame_lengths(t: int, p: wp.vec4):
    """Lengths of a body's frame axes x, y, z: FRAME_SCALE × the shape's half extent along each
    local axis, so that half of every axis lies outside the shape whatever the body's size (a unit
    box gets 2 m axes, a ground box of half height 1 a 2 m y axis); FRAME_LENGTH each for a plane."""
    if t == SHAPE_BOX or t == SHAPE_HULL or t >= SHAPE_COMPOUND:  # its box's
        return FRAME_SCALE * wp.vec3(p[0], p[1], p[2])
    if t == SHAPE_SPHERE:
        return FRAME_SCALE * wp.vec3(p[0], p[0], p[0])
    if t == SHAPE_CAPSULE:
        return FRAME_SCALE * wp.vec3(p[0], p[0] + p[1], p[0])
    if t == SHAPE_CYLINDER:
        return FRAME_SCALE * wp.vec3(p[0], p[1], p[0])
    if t == SHAPE_CONE:
        return FRAME_SCALE * wp.vec3(p[0], 1.5 * p[1], p[0])
    return wp.vec3(FRAME_LENGTH, FRAME_LENGTH, FRAME_LENGTH)


@wp.func
def activation_color(state: int, inv_mass: float):
    """btCollisionWorld::debugDrawWorld's colors; static bodies are drawn as sleeping (green)."""
    if inv_mass == 0.0:
        return wp.vec3(0.0, 1.0, 0.0)
    if state == ACTIVE_TAG:
        return wp.vec3(1.0, 1.0, 1.0)
    if state == ISLAND_SLEEPING:
        return wp.vec3(0.0, 1.0, 0.0)
    if state == WANTS_DEACTIVATION:
        return wp.vec3(0.0, 1.0, 1.0)
    if state == DISABLE_DEACTIVATION:
        return wp.vec3(1.0, 0.0, 0.0)
    if state == DISABLE_SIMULATION:
        return wp.vec3(1.0, 1.0, 0.0)
    return wp.vec3(0.3, 0.3, 0.3)


@wp.func
def put_line(k: int, a: wp.vec3, b: wp.vec3, c: wp.vec3, starts: wp.array(dtype=wp.vec3),
             ends: wp.array(dtype=wp.vec3), colors: wp.array(dtype=wp.vec3)):
    starts[k] = a
    ends[k] = b
    colors[k] = c
    return k + 1


@wp.func
def put_arc(k: int, centre: wp.vec3, u: wp.vec3, v: wp.vec3, r: float, a0: float, a1: float, segments: int,
            c: wp.vec3, starts: wp.array(dtype=wp.vec3), ends: wp.array(dtype=wp.vec3),
            colors: wp.array(dtype=wp.vec3)):
    """``segments`` chords of the arc centre + r (cos a u + sin a v), a from a0 to a1."""
    kk = int(k)
    for s in range(segments):
        t0 = a0 + (a1 - a0) * float(s) / float(segments)
        t1 = a0 + (a1 - a0) * float(s + 1) / float(segments)
        p0 = centre + r * (wp.cos(t0) * u + wp.sin(t0) * v)
        p1 = centre + r * (wp.cos(t1) * u + wp.sin(t1) * v)
        kk = put_line(kk, p0, p1, c, starts, ends, colors)
    return kk


@wp.func
def put_box(k: int, centre: wp.vec3, ex: wp.vec3, ey: wp.vec3, ez: wp.vec3, c: wp.vec3,
            starts: wp.array(dtype=wp.vec3), ends: wp.array(dtype=wp.vec3), colors: wp.array(dtype=wp.vec3)):
    """The 12 edges of the box centre ± ex ± ey ± ez (ex, ey, ez: half-edge vectors)."""
    kk = int(k)
    for s in range(4):
        su = 1.0 - 2.0 * float(s & 1)
        sv = 1.0 - 2.0 * float((s >> 1) & 1)
        kk = put_line(kk, centre - ex + su * ey + sv * ez, centre + ex + su * ey + sv * ez, c, starts, ends, colors)
        kk = put_line(kk, centre - ey + su * ex + sv * ez, centre + ey + su * ex + sv * ez, c, starts, ends, colors)
        kk = put_line(kk, centre - ez + su * ex + sv * ey, centre + ez + su * ex + sv * ey, c, starts, ends, colors)
    return kk


@wp.func
def plane_frame(p: wp.vec4, pos: wp.vec3, rot: wp.quat):
    """World normal n and the point of the plane nearest the origin, as a mat33 rows (n, point, t1)."""
    n = wp.quat_rotate(rot, wp.vec3(p[0], p[1], p[2]))
    d = p[3] + wp.dot(n, pos)
    a = wp.vec3(1.0, 0.0, 0.0)
    if wp.abs(n[0]) > 0.9:
        a = wp.vec3(0.0, 1.0, 0.0)
    t1 = wp.normalize(wp.cross(a, n))
    return wp.matrix_from_rows(n, n * d, t1)


@wp.kernel
def count_body_lines(
    # in:
    stride: int,
    flags: int,
    world_index: int,
    # bodies:
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    hulls: HullArrays,
    triangles: HullArrays,
    body_world: wp.array(dtype=wp.int32),
    # out:
    line_count: wp.array(dtype=int),
):
    """Lines of each body (none for one of another world than ``world_index``, -1: every world)."""
    n = body_shape_type.shape[0]
    for i in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        c = int(0)
        if not other_world(i, world_index, body_world):
            c = body_line_count(flags, body_shape_type[i], body_shape_params[i], hulls, triangles)
        line_count[i] = c


@wp.func
def put_hull_edges(k: int, h: HullArrays, row: int, x: wp.vec3, q: wp.quat, c: wp.vec3,
                   starts: wp.array(dtype=wp.vec3), ends: wp.array(dtype=wp.vec3), colors: wp.array(dtype=wp.vec3)):
    """A hull's edges (of row ``row`` in ``h``) from line k on."""
    sp = h.span[row]
    es = h.edge_span[row]
    for ie in range(es[0], es[0] + es[1]):
        ev = h.edge[ie]
        k = put_line(k, x + wp.quat_rotate(q, h.vertex[sp[0] + ev[0]]), x + wp.quat_rotate(q, h.vertex[sp[0] + ev[1]]),
                     c, starts, ends, colors)
    return k


@wp.func
def put_hull_normals(k: int, h: HullArrays, row: int, x: wp.vec3, q: wp.quat, c: wp.vec3,
                     starts: wp.array(dtype=wp.vec3), ends: wp.array(dtype=wp.vec3), colors: wp.array(dtype=wp.vec3)):
    """Each face's normal of a hull, from the middle of its contact polygon."""
    sp = h.span[row]
    for jf in range(sp[2], sp[2] + sp[3]):
        fv = h.face_vertex[jf]
        m = h.face_size[jf]
        fc = wp.vec3(0.0)
        for j in range(m):
            fc += h.vertex[sp[0] + fv[j]]
        fc = x + wp.quat_rotate(q, fc / float(m))
        pl = h.face_plane[jf]
        fn = wp.quat_rotate(q, wp.vec3(pl[0], pl[1], pl[2]))
        k = put_line(k, fc, fc + fn * NORMAL_LENGTH, c, starts, ends, colors)
    return k


@wp.func
def put_wireframe(k: int, t: int, p: wp.vec4, x: wp.vec3, q: wp.quat, c: wp.vec3, hulls: HullArrays,
                  triangles: HullArrays, starts: wp.array(dtype=wp.vec3), ends: wp.array(dtype=wp.vec3),
                  colors: wp.array(dtype=wp.vec3)):
    """A shape's wireframe (shape_wire_lines of them) from line k on; returns the next line."""
    ax = wp.quat_rotate(q, wp.vec3(1.0, 0.0, 0.0))
    ay = wp.quat_rotate(q, wp.vec3(0.0, 1.0, 0.0))
    az = wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))
    pi = wp.pi
    S = CIRCLE_SEGMENTS
    if t == SHAPE_BOX:
        k = put_box(k, x, ax * p[0], ay * p[1], az * p[2], c, starts, ends, colors)
    elif t == SHAPE_SPHERE:
        k = put_arc(k, x, ax, ay, p[0], 0.0, 2.0 * pi, S, c, starts, ends, colors)
        k = put_arc(k, x, ay, az, p[0], 0.0, 2.0 * pi, S, c, starts, ends, colors)
        k = put_arc(k, x, az, ax, p[0], 0.0, 2.0 * pi, S, c, starts, ends, colors)
    elif t == SHAPE_CAPSULE or t == SHAPE_CYLINDER:
        r = p[0]
        h = p[1]
        top = x + ay * h
        bottom = x - ay * h
        k = put_arc(k, top, az, ax, r, 0.0, 2.0 * pi, S, c, starts, ends, colors)
        k = put_arc(k, bottom, az, ax, r, 0.0, 2.0 * pi, S, c, starts, ends, colors)
        k = put_line(k, top + ax * r, bottom + ax * r, c, starts, ends, colors)
        k = put_line(k, top - ax * r, bottom - ax * r, c, starts, ends, colors)
        k = put_line(k, top + az * r, bottom + az * r, c, starts, ends, colors)
        k = put_line(k, top - az * r, bottom - az * r, c, starts, ends, colors)
        if t == SHAPE_CAPSULE:  # a half circle over each cap in the x-y and z-y planes
            k = put_arc(k, top, ax, ay, r, 0.0, pi, S // 2, c, starts, ends, colors)
            k = put_arc(k, top, az, ay, r, 0.0, pi, S // 2, c, starts, ends, colors)
            k = put_arc(k, bottom, ax, ay, r, pi, 2.0 * pi, S // 2, c, starts, ends, colors)
            k = put_arc(k, bottom, az, ay, r, pi, 2.0 * pi, S // 2, c, starts, ends, colors)
    elif t == SHAPE_CONE:  # the base circle and four lines up to the apex
        r = p[0]
        base = x - ay * (0.5 * p[1])
        apex = x + ay * (1.5 * p[1])
        k = put_arc(k, base, az, ax, r, 0.0, 2.0 * pi, S, c, starts, ends, colors)
        k = put_line(k, base + ax * r, apex, c, starts, ends, colors)
        k = put_line(k, base - ax * r, apex, c, starts, ends, colors)
        k = put_line(k, base + az * r, apex, c, starts, ends, colors)
        k = put_line(k, base - az * r, apex, c, starts, ends, colors)
    elif t == SHAPE_HULL:
        k = put_hull_edges(k, hulls, int(p[3]), x, q, c, starts, ends, colors)
    elif t == SHAPE_TRIANGLE:
        k = put_hull_edges(k, triangles, int(p[3]), x, q, c, starts, ends, colors)
    elif t == SHAPE_PLANE:
        f = plane_frame(p, x, q)
        n = f[0]
        o = f[1]
        t1 = f[2]
        t2 = wp.cross(n, t1)
        L = PLANE_GRID_HALF
        for g in range(PLANE_GRID_LINES):
            s = -L + 2.0 * L * float(g) / float(PLANE_GRID_LINES - 1)
            k = put_line(k, o + t1 * s - t2 * L, o + t1 * s + t2 * L, c, starts, ends, colors)
            k = put_line(k, o + t2 * s - t1 * L, o + t2 * s + t1 * L, c, starts, ends, colors)
    return k


@wp.func
def put_normals(k: int, t: int, p: wp.vec4, x: wp.vec3, q: wp.quat, c: wp.vec3, hulls: HullArrays,
                triangles: HullArrays, starts: wp.array(dtype=wp.vec3), ends: wp.array(dtype=wp.vec3),
                colors: wp.array(dtype=wp.vec3)):
    """A shape's face normals (shape_normal_lines of them), yellow, from line k on."""
    ax = wp.quat_rotate(q, wp.vec3(1.0, 0.0, 0.0))
    ay = wp.quat_rotate(q, wp.vec3(0.0, 1.0, 0.0))
    az = wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))
    yellow = wp.vec3(1.0, 1.0, 0.0)
    if t == SHAPE_BOX:
        for a in range(3):
            e = wp.vec3(ax)
            if a == 1:
                e = ay
            elif a == 2:
                e = az
            for sgn in range(2):
                s = 1.0 - 2.0 * float(sgn)
                fc = x + e * (s * p[a])
                k = put_line(k, fc, fc + e * (s * NORMAL_LENGTH), yellow, starts, ends, colors)
    elif t == SHAPE_CYLINDER:
        k = put_line(k, x + ay * p[1], x + ay * (p[1] + NORMAL_LENGTH), yellow, starts, ends, colors)
        k = put_line(k, x - ay * p[1], x - ay * (p[1] + NORMAL_LENGTH), yellow, starts, ends, colors)
    elif t == SHAPE_CONE:  # the base's
        fc = x - ay * (0.5 * p[1])
        k = put_line(k, fc, fc - ay * NORMAL_LENGTH, yellow, starts, ends, colors)
    elif t == SHAPE_HULL:
        k = put_hull_normals(k, hulls, int(p[3]), x, q, yellow, starts, ends, colors)
    elif t == SHAPE_TRIANGLE:
        k = put_hull_normals(k, triangles, int(p[3]), x, q, yellow, starts, ends, colors)
    elif t == SHAPE_PLANE:
        f = plane_frame(p, x, q)
        k = put_line(k, f[1], f[1] + f[0] * NORMAL_LENGTH, yellow, starts, ends, colors)
    return k


@wp.kernel
def write_body_lines(
    # in:
    stride: int,
    flags: int,
    line_scan: wp.array(dtype=int),
    world_index: int,
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    hulls: HullArrays,
    triangles: HullArrays,
    body_activation_state: wp.array(dtype=int),
    body_inv_mass: wp.array(dtype=float),
    body_world: wp.array(dtype=wp.int32),
    # out:
    starts: wp.array(dtype=wp.vec3),
    ends: wp.array(dtype=wp.vec3),
    colors: wp.array(dtype=wp.vec3),
):
    nb = body_shape_type.shape[0]
    for i in range(block_begin(wp.tid(), nb, stride), block_end(wp.tid(), nb, stride)):
        t = body_shape_type[i]
        if t == SHAPE_NONE or other_world(i, world_index, body_world):
            continue
        p = body_shape_params[i]
        k = line_scan[i] - body_line_count(flags, t, p, hulls, triangles)
        x = body_position[i]
        q = body_rotation[i]
        ax = wp.quat_rotate(q, wp.vec3(1.0, 0.0, 0.0))
        ay = wp.quat_rotate(q, wp.vec3(0.0, 1.0, 0.0))
        az = wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))
        c = activation_color(body_activation_state[i], body_inv_mass[i])
        # the AABB first: drawn in order, the wireframe's activation color stays on top where they meet
        if (flags & DBG_DRAW_AABB) != 0 and t != SHAPE_PLANE:
            offset, half = shape_world_aabb(t, p, q)
            k = put_box(k, x + offset, wp.vec3(half[0], 0.0, 0.0), wp.vec3(0.0, half[1], 0.0), wp.vec3(0.0, 0.0, half[2]),
                        wp.vec3(1.0, 0.0, 0.0), starts, ends, colors)
        nc = body_child_count(hulls, t, p)  # a compound: each child at its pose
        if (flags & DBG_DRAW_WIREFRAME) != 0:
            for ch in range(nc):
                kc, pc, xc, qc = body_child(hulls, t, p, ch)
                k = put_wireframe(k, kc, pc, x + wp.quat_rotate(q, xc), q * qc, c, hulls, triangles, starts, ends, colors)
        if (flags & DBG_DRAW_FRAMES) != 0:
            fl = frame_lengths(t, p)
            k = put_line(k, x, x + ax * fl[0], wp.vec3(1.0, 0.0, 0.0), starts, ends, colors)
            k = put_line(k, x, x + ay * fl[1], wp.vec3(0.0, 1.0, 0.0), starts, ends, colors)
            k = put_line(k, x, x + az * fl[2], wp.vec3(0.0, 0.0, 1.0), starts, ends, colors)
        if (flags & DBG_DRAW_NORMALS) != 0:
            for ch in range(nc):
                kc, pc, xc, qc = body_child(hulls, t, p, ch)
                k = put_normals(k, kc, pc, x + wp.quat_rotate(q, xc), q * qc, c, hulls, triangles, starts, ends, colors)


@wp.func
def pair_hidden(p: int, world_index: int, pairs: wp.array(dtype=wp.vec2i), body_world: wp.array(dtype=wp.int32)):
    """Pair p is of another world than the one drawn (one of its bodies is)."""
    ab = pairs[p]
    return other_world(ab[0], world_index, body_world) or other_world(ab[1], world_index, body_world)


@wp.kernel
def count_contact_lines(
    # in:
    stride: int,
    pair_count: wp.array(dtype=int),
    manifold_point_count: wp.array(dtype=int),
    world_index: int,
    pairs: wp.array(dtype=wp.vec2i),
    body_world: wp.array(dtype=wp.int32),
    # out:
    line_count: wp.array(dtype=int),
):
    n = manifold_point_count.shape[0]
    for p in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        c = int(0)
        if p < pair_count[0] and not pair_hidden(p, world_index, pairs, body_world):
            c = manifold_point_count[p]
        line_count[p] = c


@wp.kernel
def write_contact_lines(
    # in:
    stride: int,
    base: int,
    length: float,
    line_scan: wp.array(dtype=int),
    pair_count: wp.array(dtype=int),
    manifold_point_count: wp.array(dtype=int),
    manifold_normal: wp.array(dtype=wp.vec3),
    contact_point_a: wp.array(dtype=wp.vec3),
    contact_point_b: wp.array(dtype=wp.vec3),
    world_index: int,
    pairs: wp.array(dtype=wp.vec2i),
    body_world: wp.array(dtype=wp.int32),
    # out:
    starts: wp.array(dtype=wp.vec3),
    ends: wp.array(dtype=wp.vec3),
    colors: wp.array(dtype=wp.vec3),
):
    """Point (midpoint of the two surface points, as World.contacts()) → point + normal · length,
    the normal as Bullet's ``normalWorldOnB``: out of body b, towards a (the manifold's from a to b,
    negated). A body resting on the ground owns the pair (a), so the line points up, out of the
    ground, where it can be seen."""
    n = wp.min(pair_count[0], manifold_point_count.shape[0])
    for p in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        if pair_hidden(p, world_index, pairs, body_world):
            continue
        m = manifold_point_count[p]
        k = base + line_scan[p] - m
        nrm = -manifold_normal[p]
        for j in range(m):
            pt = 0.5 * (contact_point_a[4 * p + j] + contact_point_b[4 * p + j])
            k = put_line(k, pt, pt + nrm * length, wp.vec3(1.0, 1.0, 0.0), starts, ends, colors)


JOINT_FRAME_LINES = wp.constant(7)  # frame A axes, frame B axes, pivot A → pivot B
TWIST_ARC_SEGMENTS = wp.constant(12)
JOINT_AXIS_SCALE = wp.constant(0.6)  # frame axes: 0.6 × the joined bodies' size (0.3 m for a 0.5 m box)
JOINT_ARC_SCALE = wp.constant(0.5)  # the twist arc's radius: 0.5 × that size
JOINT_SIZE_DEFAULT = wp.constant(0.5)  # m, the size used where neither body has one (a plane)


@wp.func
def joint_line_count(draw_frames: int, draw_limits: int, lo: joint_kernels.vec6, hi: joint_kernels.vec6):
    """Frames: 7 lines; limits: one per limited linear axis, an arc for a limited twist."""
    n = int(0)
    if draw_frames != 0:
        n = JOINT_FRAME_LINES
    if draw_limits != 0:
        for i in range(3):
            if lo[i] < hi[i]:
                n += 1
        if lo[3] < hi[3]:
            n += TWIST_ARC_SEGMENTS
    return n


@wp.kernel
def count_joint_lines(
    # in:
    draw_frames: int,
    draw_limits: int,
    joint_lower: wp.array(dtype=joint_kernels.vec6),
    joint_upper: wp.array(dtype=joint_kernels.vec6),
    world_index: int,
    joint_bodies: wp.array(dtype=wp.vec2i),
    body_world: wp.array(dtype=wp.int32),
    # out:
    line_count: wp.array(dtype=int),
):
    j = wp.tid()
    c = int(0)
    if not other_world(joint_bodies[j][0], world_index, body_world):  # (a joint stays within a world)
        c = joint_line_count(draw_frames, draw_limits, joint_lower[j], joint_upper[j])
    line_count[j] = c


@wp.kernel
def write_joint_lines(
    # in:
    base: int,
    draw_frames: int,
    draw_limits: int,
    line_scan: wp.array(dtype=int),
    joint_bodies: wp.array(dtype=wp.vec2i),
    joint_frame_a_position: wp.array(dtype=wp.vec3),
    joint_frame_a_rotation: wp.array(dtype=wp.quat),
    joint_frame_b_position: wp.array(dtype=wp.vec3),
    joint_frame_b_rotation: wp.array(dtype=wp.quat),
    joint_lower: wp.array(dtype=joint_kernels.vec6),
    joint_upper: wp.array(dtype=joint_kernels.vec6),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    world_index: int,
    body_world: wp.array(dtype=wp.int32),
    # out:
    starts: wp.array(dtype=wp.vec3),
    ends: wp.array(dtype=wp.vec3),
    colors: wp.array(dtype=wp.vec3),
):
    """Joint j's lines from ``base + scan[j] − count[j]``: frames (A bright, B dark, RGB = xyz)
    and the pivot gap (magenta); limits: each limited linear axis' travel along frame A's axis
    (yellow), a limited twist's range as an arc about frame A's x. Sizes follow the joined bodies:
    with s the smaller size of the two (a plane has none; a joint to the world has body a only),
    the axes are JOINT_AXIS_SCALE · s long and the arc's radius is JOINT_ARC_SCALE · s."""
    j = wp.tid()
    ab = joint_bodies[j]
    if other_world(ab[0], world_index, body_world):
        return
    bb = ab[1]
    if bb < 0:
        bb = ab[0]
    size_a = body_size(body_shape_type[ab[0]], body_shape_params[ab[0]])
    size_b = body_size(body_shape_type[bb], body_shape_params[bb])
    size = wp.min(size_a, size_b)
    if size <= 0.0:
        size = wp.max(size_a, size_b)
    if size <= 0.0:
        size = JOINT_SIZE_DEFAULT
    axis_length = JOINT_AXIS_SCALE * size
    QA, pa, QB, pb, xb = joint_kernels.joint_pose(j, body_position[ab[0]], body_rotation[ab[0]], body_position[bb],
                                                  body_rotation[bb], joint_bodies, joint_frame_a_position,
                                                  joint_frame_a_rotation, joint_frame_b_position,
                                                  joint_frame_b_rotation)
    lo = joint_lower[j]
    hi = joint_upper[j]
    k = base + line_scan[j] - joint_line_count(draw_frames, draw_limits, lo, hi)
    if draw_frames != 0:
        for i in range(3):
            e = wp.vec3(0.0)
            e[i] = 1.0
            k = put_line(k, pa, pa + axis_length * wp.quat_rotate(QA, e), e, starts, ends, colors)
        for i in range(3):
            e = wp.vec3(0.0)
            e[i] = 1.0
            k = put_line(k, pb, pb + axis_length * wp.quat_rotate(QB, e), 0.5 * e, starts, ends, colors)
        k = put_line(k, pa, pb, wp.vec3(1.0, 0.0, 1.0), starts, ends, colors)
    if draw_limits != 0:
        for i in range(3):
            if lo[i] < hi[i]:
                e = wp.vec3(0.0)
                e[i] = 1.0
                axis = wp.quat_rotate(QA, e)
                k = put_line(k, pa + lo[i] * axis, pa + hi[i] * axis, wp.vec3(1.0, 1.0, 0.0), starts, ends, colors)
        if lo[3] < hi[3]:
            u = wp.quat_rotate(QA, wp.vec3(0.0, 1.0, 0.0))
            v = wp.quat_rotate(QA, wp.vec3(0.0, 0.0, 1.0))
            put_arc(k, pa, u, v, JOINT_ARC_SCALE * size, lo[3], hi[3], TWIST_ARC_SEGMENTS, wp.vec3(1.0, 1.0, 0.0),
                    starts, ends, colors)
