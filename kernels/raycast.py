"""Ray casts: exact ray–shape intersection and the batch kernels that walk the query tree.

A ray runs from ``ray_from`` to ``ray_to``; the kernels work with the unit direction ``u`` and the
length ``L``, so every shape test below takes a body-frame origin ``o``, unit direction ``u`` and
returns the *distance* to the entry point (``< 0``: no hit), with the body-frame outward normal
packed as ``vec4(distance, nx, ny, nz)``. The host turns distances into Bullet's hit fraction
(distance / L).

Only entries count: a ray whose origin lies inside a shape (or on its surface) does not hit that
shape, as Bullet's ray tests report nothing for a ray starting inside a convex. For a plane,
"inside" is the solid half space n·x ≤ d.

Closest hits (``ray_cast_closest``) find candidates front to back: the compact bulk of the bodies
sits in a uniform grid walked by a 3-D DDA (Amanatides & Woo) that stops at the first cell the ray
leaves beyond its best hit, so a ray that hits something near costs only the cells before it. The
bodies the grid would serve badly (much larger than a cell, like the ground, or far from the rest)
sit in a small ``wp.Bvh`` queried first, with the best distance so far as its ``max_dist`` (a
handful of them, e.g. just the ground, are box-tested one by one instead). Each grid body is
tested once per ray, in the cell where the ray enters its box, and only if that entry lies before
the best hit so far.
All hits (``ray_cast_all``) walk a ``wp.Bvh`` over every bounded body (no early exit to gain).
Trees hold live bounded bodies only (leaf k is body ``slots[k]``; free slots parked in a tree would
swell its nodes); planes, unbounded, are tested one by one. Ties in distance go to the lower
slot, so the closest hit is always the first of the all-hits list.
Every loop is bounded whatever the ray: a tree query by the number of leaves, the grid walk by
nx + ny + nz cell steps, a cell's candidates by its count. A ray whose float32 length is not finite
(the host refuses segments longer than MAX_RAY_LENGTH) hits nothing.
"""

import warp as wp

from .broadphase import query_root
from .hulls import HullArrays, body_child, body_child_count, ray_hull
from .common import SHAPE_BOX, SHAPE_CAPSULE, SHAPE_CONE, SHAPE_CYLINDER, SHAPE_HULL, SHAPE_NONE, SHAPE_PLANE, \
    SHAPE_SPHERE, SHAPE_COMPOUND, SHAPE_MESH, \
    block_begin, block_end, shape_bounding_radius, shape_world_aabb

# AABB padding [m]: keeps a ray grazing a face from being culled by float rounding in the tree
AABB_PAD = wp.constant(1.0e-4)


@wp.func
def miss():
    return wp.vec4(-1.0, 0.0, 0.0, 0.0)


@wp.func
def ray_sphere(o: wp.vec3, u: wp.vec3, r: float):
    c = wp.dot(o, o) - r * r
    b = wp.dot(o, u)
    if c <= 0.0 or b >= 0.0:  # inside, or moving away
        return miss()
    q = o - b * u  # closest point of the line to the centre: stable for far rays
    disc = r * r - wp.dot(q, q)
    if disc < 0.0:
        return miss()
    sd = wp.sqrt(disc)
    t = wp.max(-b - sd, 0.0)
    # the entry point o + t·u as q − √disc·u: for a far ray o + t·u cancels to round-off (to 0,
    # whose normal is no unit vector), while q and √disc are each of the sphere's size
    n = wp.normalize(q - sd * u)
    return wp.vec4(t, n[0], n[1], n[2])


@wp.func
def ray_box(o: wp.vec3, u: wp.vec3, h: wp.vec3):
    if wp.abs(o[0]) <= h[0] and wp.abs(o[1]) <= h[1] and wp.abs(o[2]) <= h[2]:
        return miss()
    t_near = float(-1.0e30)
    t_far = float(1.0e30)
    axis = int(-1)
    for k in range(3):
        if u[k] == 0.0:
            if wp.abs(o[k]) > h[k]:
                return miss()
        else:
            inv = 1.0 / u[k]
            t1 = (-h[k] - o[k]) * inv
            t2 = (h[k] - o[k]) * inv
            lo = wp.min(t1, t2)
            hi = wp.max(t1, t2)
            if lo > t_near:
                t_near = lo
                axis = k
            t_far = wp.min(t_far, hi)
    if axis < 0 or t_near > t_far or t_near < 0.0:
        return miss()
    s = float(1.0)
    if u[axis] > 0.0:
        s = -1.0
    if axis == 0:
        return wp.vec4(t_near, s, 0.0, 0.0)
    if axis == 1:
        return wp.vec4(t_near, 0.0, s, 0.0)
    return wp.vec4(t_near, 0.0, 0.0, s)


@wp.func
def ray_side(o: wp.vec3, u: wp.vec3, r: float, h: float):
    """Entry through the side of the cylinder of radius r about y, |y| <= h (origin outside)."""
    a = u[0] * u[0] + u[2] * u[2]
    if a < 1.0e-12:
        return miss()
    b = o[0] * u[0] + o[2] * u[2]
    tc = -b / a  # closest approach to the axis, in the xz plane
    qx = o[0] + tc * u[0]
    qz = o[2] + tc * u[2]
    disc = r * r - (qx * qx + qz * qz)
    if disc < 0.0:
        return miss()
    back = wp.sqrt(disc / a)
    t = tc - back
    if t < 0.0:
        return miss()
    y = o[1] + t * u[1]
    if wp.abs(y) > h:
        return miss()
    # the entry point's radial part from the closest approach q (as ray_sphere): o + t·u cancels
    # for a far ray, to (0, 0) at worst, whose normal was NaN
    px = qx - back * u[0]
    pz = qz - back * u[2]
    inv = 1.0 / wp.max(wp.sqrt(px * px + pz * pz), 1.0e-30)
    return wp.vec4(t, px * inv, 0.0, pz * inv)


@wp.func
def closer(a: wp.vec4, b: wp.vec4):
    """The nearer of two hits (a miss has a negative distance)."""
    if a[0] < 0.0:
        return b
    if b[0] < 0.0:
        return a
    if b[0] < a[0]:
        return b
    return a


@wp.func
def ray_capsule(o: wp.vec3, u: wp.vec3, r: float, h: float):
    cy = wp.clamp(o[1], -h, h)
    d = o - wp.vec3(0.0, cy, 0.0)
    if wp.dot(d, d) <= r * r:
        return miss()
    # outside the union, its first point is the first entry into one of its parts
    best = ray_side(o, u, r, h)
    top = ray_sphere(o - wp.vec3(0.0, h, 0.0), u, r)
    bottom = ray_sphere(o + wp.vec3(0.0, h, 0.0), u, r)
    return closer(closer(best, top), bottom)


@wp.func
def ray_cylinder(o: wp.vec3, u: wp.vec3, r: float, h: float):
    if wp.abs(o[1]) <= h and o[0] * o[0] + o[2] * o[2] <= r * r:
        return miss()
    best = ray_side(o, u, r, h)
    if u[1] != 0.0:
        for k in range(2):
            s = float(2 * k - 1)
            t = (s * h - o[1]) / u[1]
            if t >= 0.0:
                px = o[0] + t * u[0]
                pz = o[2] + t * u[2]
                if px * px + pz * pz <= r * r:
                    best = closer(best, wp.vec4(t, 0.0, s, 0.0))
    return best


@wp.func
def ray_cone(o: wp.vec3, u: wp.vec3, r: float, h: float):
    """The cone of base radius r at y = −h/2 and apex at y = 1.5 h (its centroid at the origin):
    the side x² + z² = k² (1.5 h − y)², k = r / 2h, between the two, and the base disc."""
    top = 1.5 * h
    k2 = (r / (2.0 * h)) * (r / (2.0 * h))
    A = top - o[1]
    if o[1] >= -0.5 * h and A >= 0.0 and o[0] * o[0] + o[2] * o[2] <= k2 * A * A:
        return miss()
    best = miss()
    qa = u[0] * u[0] + u[2] * u[2] - k2 * u[1] * u[1]
    qb = 2.0 * (o[0] * u[0] + o[2] * u[2] + k2 * A * u[1])
    qc = o[0] * o[0] + o[2] * o[2] - k2 * A * A
    for j in range(2):
        t = float(-1.0)
        if wp.abs(qa) > 1.0e-12:
            disc = qb * qb - 4.0 * qa * qc
            if disc >= 0.0:
                t = (-qb + float(2 * j - 1) * wp.sqrt(disc)) / (2.0 * qa)
        elif j == 0 and wp.abs(qb) > 1.0e-12:
            t = -qc / qb  # parallel to a side line: one crossing
        if t >= 0.0:
            y = o[1] + t * u[1]
            if y >= -0.5 * h and y <= top:
                px = o[0] + t * u[0]
                pz = o[2] + t * u[2]
                g = wp.vec3(px, k2 * (top - y), pz)
                lg = wp.length(g)
                nrm = wp.vec3(0.0, 1.0, 0.0)  # at the apex itself (within float rounding of it)
                if lg > 1.0e-6 * r:
                    nrm = g / lg
                best = closer(best, wp.vec4(t, nrm[0], nrm[1], nrm[2]))
    if u[1] != 0.0:
        t = (-0.5 * h - o[1]) / u[1]
        if t >= 0.0:
            px = o[0] + t * u[0]
            pz = o[2] + t * u[2]
            if px * px + pz * pz <= r * r:
                best = closer(best, wp.vec4(t, 0.0, -1.0, 0.0))
    return best


@wp.func
def ray_plane(o: wp.vec3, u: wp.vec3, p: wp.vec4):
    n = wp.vec3(p[0], p[1], p[2])
    s0 = wp.dot(n, o) - p[3]
    dn = wp.dot(n, u)
    if s0 <= 0.0 or dn >= 0.0:  # in the solid half space, or moving away
        return miss()
    return wp.vec4(-s0 / dn, n[0], n[1], n[2])


@wp.func
def ray_shape(shape_type: int, p: wp.vec4, o: wp.vec3, u: wp.vec3, hulls: HullArrays):
    """Entry distance and outward normal in the shape's frame; distance < 0: no hit."""
    if shape_type == SHAPE_BOX:
        return ray_box(o, u, wp.vec3(p[0], p[1], p[2]))
    if shape_type == SHAPE_SPHERE:
        return ray_sphere(o, u, p[0])
    if shape_type == SHAPE_CAPSULE:
        return ray_capsule(o, u, p[0], p[1])
    if shape_type == SHAPE_CYLINDER:
        return ray_cylinder(o, u, p[0], p[1])
    if shape_type == SHAPE_CONE:
        return ray_cone(o, u, p[0], p[1])
    if shape_type == SHAPE_HULL:
        return ray_hull(hulls, int(p[3]), o, u)
    if shape_type == SHAPE_PLANE:
        return ray_plane(o, u, p)
    return miss()


@wp.func
def ray_body(a: wp.vec3, u: wp.vec3, x: wp.vec3, q: wp.quat, shape_type: int, p: wp.vec4, hulls: HullArrays):
    """World ray (origin a, unit u) against a posed shape: distance and world normal."""
    ol = wp.quat_rotate_inv(q, a - x)
    ul = wp.quat_rotate_inv(q, u)
    r = miss()
    if shape_type == SHAPE_MESH:  # its BVH: the first triangle hit, either side (the normal faces the ray)
        hit = wp.mesh_query_ray(hulls.compound_bvh[int(p[3])], ol, ul, 1.0e30)
        if hit.result:
            nm = hit.normal
            if wp.dot(nm, ul) > 0.0:
                nm = -nm
            r = wp.vec4(hit.t, nm[0], nm[1], nm[2])
    elif shape_type == SHAPE_COMPOUND:  # the first child hit (each in its own frame)
        for c in range(body_child_count(hulls, shape_type, p)):
            kc, pc, xc, qc = body_child(hulls, shape_type, p, c)
            rc = ray_shape(kc, pc, wp.quat_rotate_inv(qc, ol - xc), wp.quat_rotate_inv(qc, ul), hulls)
            if rc[0] >= 0.0 and (r[0] < 0.0 or rc[0] < r[0]):
                nc = wp.quat_rotate(qc, wp.vec3(rc[1], rc[2], rc[3]))
                r = wp.vec4(rc[0], nc[0], nc[1], nc[2])
    else:
        r = ray_shape(shape_type, p, ol, ul, hulls)
    if r[0] < 0.0:
        return r
    n = wp.quat_rotate(q, wp.vec3(r[1], r[2], r[3]))
    return wp.vec4(r[0], n[0], n[1], n[2])


@wp.func
def body_tested(j: int, ray_group: int, ray_mask: int, exclude_static: int,
                body_excluded: wp.array(dtype=int), body_shape_type: wp.array(dtype=int),
                body_inv_mass: wp.array(dtype=float), body_collision_group: wp.array(dtype=int),
                body_collision_mask: wp.array(dtype=int), ray_world: int, body_world: wp.array(dtype=wp.int32)):
    """Bullet's filter: (ray.group & body.mask) and (body.group & ray.mask), minus exclusions; a
    ray of world w (>= 0) sees the bodies of w and the shared ones (world < 0)."""
    if body_shape_type[j] == SHAPE_NONE or body_excluded[j] != 0:
        return False
    if ray_world >= 0 and body_world[j] >= 0 and body_world[j] != ray_world:
        return False
    if exclude_static != 0 and body_inv_mass[j] == 0.0:
        return False
    return (ray_group & body_collision_mask[j]) != 0 and (body_collision_group[j] & ray_mask) != 0


@wp.func
def ray_aabb(a: wp.vec3, u: wp.vec3, inv_u: wp.vec3, lo: wp.vec3, hi: wp.vec3):
    """(entry, exit) distances of the ray through the box; entry > exit: no overlap.
    ``inv_u`` = 1 / u per component (any value where u is 0)."""
    t_near = float(-1.0e30)
    t_far = float(1.0e30)
    for k in range(3):
        if u[k] != 0.0:
            ta = (lo[k] - a[k]) * inv_u[k]
            tb = (hi[k] - a[k]) * inv_u[k]
            t_near = wp.max(t_near, wp.min(ta, tb))
            t_far = wp.min(t_far, wp.max(ta, tb))
        elif a[k] < lo[k] or a[k] > hi[k]:
            t_far = -1.0e30
    return wp.vec2(t_near, t_far)


@wp.func
def before(t: float, j: int, t_best: float, j_best: int):
    """Hit order: by distance, ties by slot."""
    return t < t_best or (t == t_best and j < j_best)


@wp.func
def closer_hit(j: int, a: wp.vec3, u: wp.vec3, best: float, best_body: int, best_n: wp.vec3,
               ray_group: int, ray_mask: int, exclude_static: int, body_excluded: wp.array(dtype=int),
               body_position: wp.array(dtype=wp.vec3), body_rotation: wp.array(dtype=wp.quat),
               body_shape_type: wp.array(dtype=int), body_shape_params: wp.array(dtype=wp.vec4),
               hulls: HullArrays, body_inv_mass: wp.array(dtype=float), body_collision_group: wp.array(dtype=int),
               body_collision_mask: wp.array(dtype=int), ray_world: int, body_world: wp.array(dtype=wp.int32)):
    """The closest hit so far (distance, slot, normal), with body j tested when the filters pass it
    (ties by slot: the same hit whatever order the bodies come in)."""
    t = best
    slot = best_body
    normal = best_n
    if body_tested(j, ray_group, ray_mask, exclude_static, body_excluded, body_shape_type, body_inv_mass,
                   body_collision_group, body_collision_mask, ray_world, body_world):
        r = ray_body(a, u, body_position[j], body_rotation[j], body_shape_type[j], body_shape_params[j], hulls)
        if r[0] >= 0.0 and r[0] <= best:
            if best_body < 0 or before(r[0], j, best, best_body):
                t = r[0]
                slot = j
                normal = wp.vec3(r[1], r[2], r[3])
    return t, slot, normal


@wp.func
def inverse_direction(u: wp.vec3):
    """1 / u per component (0 where u is 0), for the slab tests."""
    inv_u = wp.vec3(0.0, 0.0, 0.0)
    for k in range(3):
        if u[k] != 0.0:
            inv_u[k] = 1.0 / u[k]
    return inv_u


@wp.func
def store_closest_hit(i: int, a: wp.vec3, b: wp.vec3, length: float, best: float, best_body: int,
                      best_n: wp.vec3, hit_body: wp.array(dtype=int), hit_fraction: wp.array(dtype=float),
                      hit_point: wp.array(dtype=wp.vec3), hit_normal: wp.array(dtype=wp.vec3)):
    hit_body[i] = best_body
    if best_body >= 0:
        hit_fraction[i] = best / length
        hit_point[i] = a + (best / length) * (b - a)
        hit_normal[i] = best_n
    else:  # Bullet leaves the closest-hit fraction at 1
        hit_fraction[i] = 1.0
        hit_point[i] = b
        hit_normal[i] = wp.vec3(0.0, 0.0, 0.0)


@wp.kernel
def compute_ray_aabbs(
    # in:
    stride: int,
    count: int,
    tree_slots: wp.array(dtype=int),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    # out:
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    changed: wp.array(dtype=int),
):
    """Tight AABB of each of the ``count`` leaves (in blocks: on the CPU one thread walks them,
    ~3× faster than a thread per leaf); ``changed`` is set when any box moved (a sleeping world's
    queries then keep their grid and trees)."""
    t = wp.tid()
    moved = int(0)
    for k in range(block_begin(t, count, stride), block_end(t, count, stride)):
        i = tree_slots[k]
        offset, half = shape_world_aabb(body_shape_type[i], body_shape_params[i], body_rotation[i])
        half = half + wp.vec3(AABB_PAD)
        lo = body_position[i] + offset - half
        hi = body_position[i] + offset + half
        if wp.length_sq(lo - aabb_lower[k]) + wp.length_sq(hi - aabb_upper[k]) != 0.0:
            aabb_lower[k] = lo
            aabb_upper[k] = hi
            moved = 1
    if moved != 0:
        changed[0] = 1


@wp.kernel
def ray_cast_brute(
    # in:
    stride: int,
    tree_count: int,
    tree_slots: wp.array(dtype=int),
    ray_from: wp.array(dtype=wp.vec3),
    ray_to: wp.array(dtype=wp.vec3),
    ray_group: int,
    ray_mask: int,
    exclude_static: int,
    plane_count: wp.array(dtype=int),
    plane_slots: wp.array(dtype=int),
    ray_world: wp.array(dtype=wp.int32),
    # bodies:
    body_excluded: wp.array(dtype=int),
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    hulls: HullArrays,
    body_inv_mass: wp.array(dtype=float),
    body_collision_group: wp.array(dtype=int),
    body_collision_mask: wp.array(dtype=int),
    body_world: wp.array(dtype=wp.int32),
    # out:
    hit_body: wp.array(dtype=int),
    hit_fraction: wp.array(dtype=float),
    hit_point: wp.array(dtype=wp.vec3),
    hit_normal: wp.array(dtype=wp.vec3),
):
    """Closest hit of a few rays right after the bodies moved, without the query structures: every
    leaf's bounding sphere tested against the ray (its position and size only; the pose's rotation
    is read for the few it passes), no box stored and no tree refitted. The same hits as ray_cast_closest (the order is by distance, ties
    by slot, whatever the walk)."""
    n = ray_from.shape[0]
    for i in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        a = ray_from[i]
        b = ray_to[i]
        rw = ray_world[wp.where(ray_world.shape[0] > 1, i, 0)]  # its world (one for all rays: one entry)
        delta = b - a
        length = wp.length(delta)
        best = float(length)
        best_body = int(-1)
        best_n = wp.vec3(0.0, 0.0, 0.0)
        if length > 0.0 and wp.isfinite(length):
            u = delta / length
            for leaf in range(tree_count + plane_count[0]):
                j = int(0)
                if leaf < tree_count:
                    j = tree_slots[leaf]
                else:
                    j = plane_slots[leaf - tree_count]
                near = float(0.0)
                if leaf < tree_count:  # planes have no bound: always tested
                    # the bounding sphere (no rotation read): the ray's closest approach to the
                    # centre, from the perpendicular offset (no cancellation far away)
                    rad = shape_bounding_radius(body_shape_type[j], body_shape_params[j]) * 1.0001 + AABB_PAD
                    c = body_position[j] - a
                    t = wp.dot(c, u)
                    off = c - t * u
                    near = t - rad
                    if wp.dot(off, off) > rad * rad or t + rad < 0.0:
                        near = 2.0e30
                if near <= best:
                    best, best_body, best_n = closer_hit(j, a, u, best, best_body, best_n, ray_group, ray_mask,
                                                        exclude_static, body_excluded, body_position, body_rotation,
                                                        body_shape_type, body_shape_params, hulls, body_inv_mass,
                                                        body_collision_group, body_collision_mask, rw, body_world)
        store_closest_hit(i, a, b, length, best, best_body, best_n, hit_body, hit_fraction, hit_point, hit_normal)


@wp.kernel
def ray_cast_closest(
    # in:
    stride: int,
    bvh: wp.uint64,
    tree_count: int,
    tree_slots: wp.array(dtype=int),
    ray_from: wp.array(dtype=wp.vec3),
    ray_to: wp.array(dtype=wp.vec3),
    ray_group: int,
    ray_mask: int,
    exclude_static: int,
    plane_count: wp.array(dtype=int),
    plane_slots: wp.array(dtype=int),
    ray_world: wp.array(dtype=wp.int32),
    grid_on: int,
    grid_lower: wp.vec3,
    grid_upper: wp.vec3,
    cell_size: float,
    grid_dims: wp.vec3i,
    cell_start: wp.array(dtype=int),
    cell_count: wp.array(dtype=int),
    cell_items: wp.array(dtype=int),
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    leaf_slots: wp.array(dtype=int),
    big_linear: int,
    big_lower: wp.array(dtype=wp.vec3),
    big_upper: wp.array(dtype=wp.vec3),
    tree_worlds: int,
    # bodies:
    body_excluded: wp.array(dtype=int),
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    hulls: HullArrays,
    body_inv_mass: wp.array(dtype=float),
    body_collision_group: wp.array(dtype=int),
    body_collision_mask: wp.array(dtype=int),
    body_world: wp.array(dtype=wp.int32),
    # out:
    hit_body: wp.array(dtype=int),
    hit_fraction: wp.array(dtype=float),
    hit_point: wp.array(dtype=wp.vec3),
    hit_normal: wp.array(dtype=wp.vec3),
):
    """Closest hit: the tree of the bodies outside the grid and the planes give a first bound,
    then a 3-D DDA walks the grid cells front to back and stops at the first cell the ray leaves
    beyond the best hit. Thread t casts a block of rays (one ray per thread on CUDA)."""
    n = ray_from.shape[0]
    for i in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        a = ray_from[i]
        b = ray_to[i]
        rw = ray_world[wp.where(ray_world.shape[0] > 1, i, 0)]  # its world (one for all rays: one entry)
        delta = b - a
        length = wp.length(delta)
        best = float(length)
        best_body = int(-1)
        best_n = wp.vec3(0.0, 0.0, 0.0)
        if length > 0.0 and wp.isfinite(length):  # the host refuses longer rays; this keeps u finite
            u = delta / length
            inv_u = inverse_direction(u)
            if big_linear != 0:  # a handful of bodies outside the grid: their boxes one by one
                for leaf in range(tree_count):
                    span = ray_aabb(a, u, inv_u, big_lower[leaf], big_upper[leaf])
                    if span[0] <= span[1] and span[1] >= 0.0 and span[0] <= best:
                        j = tree_slots[leaf]
                        best, best_body, best_n = closer_hit(j, a, u, best, best_body, best_n, ray_group, ray_mask,
                                                            exclude_static, body_excluded, body_position, body_rotation,
                                                            body_shape_type, body_shape_params, hulls, body_inv_mass,
                                                            body_collision_group, body_collision_mask, rw, body_world)
            else:
                for walk in range(2):  # the whole tree; or (tree_worlds > 1) the ray's world's, then the shared one
                    root = query_root(bvh, tree_worlds, rw, walk)
                    if root == -2:
                        continue
                    query = wp.bvh_query_ray(bvh, a, u, root)
                    leaf = int(0)
                    for _visit in range(tree_count):  # each leaf comes at most once
                        if not wp.bvh_query_next(query, leaf, best):  # max_dist = best: prunes
                            break
                        j = tree_slots[leaf]
                        best, best_body, best_n = closer_hit(j, a, u, best, best_body, best_n, ray_group, ray_mask,
                                                            exclude_static, body_excluded, body_position,
                                                            body_rotation, body_shape_type, body_shape_params, hulls,
                                                            body_inv_mass, body_collision_group, body_collision_mask,
                                                            rw, body_world)
            for k in range(plane_count[0]):
                j = plane_slots[k]
                best, best_body, best_n = closer_hit(j, a, u, best, best_body, best_n, ray_group, ray_mask,
                                                    exclude_static, body_excluded, body_position, body_rotation,
                                                    body_shape_type, body_shape_params, hulls, body_inv_mass,
                                                    body_collision_group, body_collision_mask, rw, body_world)
            # grid: clip [0, best] to its box
            t0 = float(0.0)
            t1 = float(best)
            if grid_on == 0:
                t1 = -1.0
            for k in range(3):
                if u[k] != 0.0:
                    inv = 1.0 / u[k]
                    ta = (grid_lower[k] - a[k]) * inv
                    tb = (grid_upper[k] - a[k]) * inv
                    t0 = wp.max(t0, wp.min(ta, tb))
                    t1 = wp.min(t1, wp.max(ta, tb))
                elif a[k] < grid_lower[k] or a[k] > grid_upper[k]:
                    t1 = -1.0
            if t0 <= t1:
                p = a + t0 * u
                inv_cell = 1.0 / cell_size
                nx = grid_dims[0]
                ny = grid_dims[1]
                nz = grid_dims[2]
                cx = wp.clamp(int(wp.floor((p[0] - grid_lower[0]) * inv_cell)), 0, nx - 1)
                cy = wp.clamp(int(wp.floor((p[1] - grid_lower[1]) * inv_cell)), 0, ny - 1)
                cz = wp.clamp(int(wp.floor((p[2] - grid_lower[2]) * inv_cell)), 0, nz - 1)
                # per axis: the step (±1, 0), the ray distance of the next cell face, between faces
                sx = int(0)
                sy = int(0)
                sz = int(0)
                tx = float(1.0e30)
                ty = float(1.0e30)
                tz = float(1.0e30)
                dx = float(1.0e30)
                dy = float(1.0e30)
                dz = float(1.0e30)
                if u[0] != 0.0:
                    sx = int(wp.sign(u[0]))
                    dx = cell_size / wp.abs(u[0])
                    tx = (grid_lower[0] + float(cx + (sx + 1) // 2) * cell_size - a[0]) / u[0]
                if u[1] != 0.0:
                    sy = int(wp.sign(u[1]))
                    dy = cell_size / wp.abs(u[1])
                    ty = (grid_lower[1] + float(cy + (sy + 1) // 2) * cell_size - a[1]) / u[1]
                if u[2] != 0.0:
                    sz = int(wp.sign(u[2]))
                    dz = cell_size / wp.abs(u[2])
                    tz = (grid_lower[2] + float(cz + (sz + 1) // 2) * cell_size - a[2]) / u[2]
                cell = (cx * ny + cy) * nz + cz
                eps = 1.0e-3 * cell_size
                t_enter = float(t0)  # where the ray entered the current cell
                walking = int(1)
                # each step moves one cell index one way and the walk ends when an index leaves
                # the grid: at most nx + ny + nz - 2 steps, whatever the ray
                for _step in range(nx + ny + nz):
                    if walking == 0:
                        break
                    t_exit = wp.min(wp.min(tx, ty), tz)
                    start = cell_start[cell]
                    for m in range(start, start + cell_count[cell]):
                        leaf = cell_items[m]
                        span = ray_aabb(a, u, inv_u, aabb_lower[leaf], aabb_upper[leaf])
                        # a body listed in several cells is tested once: in the cell where the ray
                        # enters its box (or starts, inside it)
                        te = wp.max(span[0], t0)
                        if te <= span[1] and te <= best and te >= t_enter - eps and te <= t_exit + eps:
                            j = leaf_slots[leaf]
                            best, best_body, best_n = closer_hit(j, a, u, best, best_body, best_n, ray_group, ray_mask,
                                                                exclude_static, body_excluded, body_position, body_rotation,
                                                                body_shape_type, body_shape_params, hulls, body_inv_mass,
                                                                body_collision_group, body_collision_mask, rw, body_world)
                    t_enter = t_exit
                    # leave the cell through its nearest face; stop once past the best hit
                    if tx <= ty and tx <= tz:
                        if best <= tx or tx > t1:
                            walking = 0
                        else:
                            cx += sx
                            cell += sx * ny * nz
                            tx += dx
                            if cx < 0 or cx >= nx:
                                walking = 0
                    elif ty <= tz:
                        if best <= ty or ty > t1:
                            walking = 0
                        else:
                            cy += sy
                            cell += sy * nz
                            ty += dy
                            if cy < 0 or cy >= ny:
                                walking = 0
                    else:
                        if best <= tz or tz > t1:
                            walking = 0
                        else:
                            cz += sz
                            cell += sz
                            tz += dz
                            if cz < 0 or cz >= nz:
                                walking = 0
        store_closest_hit(i, a, b, length, best, best_body, best_n, hit_body, hit_fraction, hit_point, hit_normal)


@wp.func
def insert_hit(base: int, stored: int, cap: int, t: float, j: int, n: wp.vec3,
               hit_body: wp.array(dtype=int), hit_distance: wp.array(dtype=float),
               hit_normal: wp.array(dtype=wp.vec3)):
    """Insert into the row [base, base + cap) kept sorted by (distance, slot), holding the
    ``cap`` nearest; returns the new number stored."""
    k = int(stored)
    if stored == cap:
        last = base + cap - 1
        if not before(t, j, hit_distance[last], hit_body[last]):
            return stored
        k = cap - 1
    while k > 0:
        prev = base + k - 1
        if not before(t, j, hit_distance[prev], hit_body[prev]):
            break
        hit_body[base + k] = hit_body[prev]
        hit_distance[base + k] = hit_distance[prev]
        hit_normal[base + k] = hit_normal[prev]
        k -= 1
    hit_body[base + k] = j
    hit_distance[base + k] = t
    hit_normal[base + k] = n
    return wp.min(stored + 1, cap)


@wp.func
def take_hit(j: int, a: wp.vec3, u: wp.vec3, length: float, base: int, stored: int, max_hits: int,
             ray_group: int, ray_mask: int, exclude_static: int, rw: int,
             body_excluded: wp.array(dtype=int), body_position: wp.array(dtype=wp.vec3),
             body_rotation: wp.array(dtype=wp.quat), body_shape_type: wp.array(dtype=int),
             body_shape_params: wp.array(dtype=wp.vec4), hulls: HullArrays, body_inv_mass: wp.array(dtype=float),
             body_collision_group: wp.array(dtype=int), body_collision_mask: wp.array(dtype=int),
             body_world: wp.array(dtype=wp.int32), hit_body: wp.array(dtype=int),
             hit_distance: wp.array(dtype=float), hit_normal: wp.array(dtype=wp.vec3)):
    """Body j against the ray (a + t u, t <= length) when the filters let it be tested: its hit
    goes into the row (insert_hit). Returns (the number stored, 1 if it was hit else 0)."""
    if not body_tested(j, ray_group, ray_mask, exclude_static, body_excluded, body_shape_type, body_inv_mass,
                       body_collision_group, body_collision_mask, rw, body_world):
        return stored, 0
    r = ray_body(a, u, body_position[j], body_rotation[j], body_shape_type[j], body_shape_params[j], hulls)
    if r[0] >= 0.0 and r[0] <= length:
        return insert_hit(base, stored, max_hits, r[0], j, wp.vec3(r[1], r[2], r[3]), hit_body, hit_distance,
                          hit_normal), 1
    return stored, 0


@wp.kernel
def ray_cast_all(
    # in:
    bvh: wp.uint64,
    tree_count: int,
    tree_slots: wp.array(dtype=int),
    max_hits: int,
    tree_worlds: int,
    ray_from: wp.array(dtype=wp.vec3),
    ray_to: wp.array(dtype=wp.vec3),
    ray_group: int,
    ray_mask: int,
    exclude_static: int,
    plane_count: wp.array(dtype=int),
    plane_slots: wp.array(dtype=int),
    ray_world: wp.array(dtype=wp.int32),
    # bodies:
    body_excluded: wp.array(dtype=int),
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    hulls: HullArrays,
    body_inv_mass: wp.array(dtype=float),
    body_collision_group: wp.array(dtype=int),
    body_collision_mask: wp.array(dtype=int),
    body_world: wp.array(dtype=wp.int32),
    # out:
    hit_count: wp.array(dtype=int),
    hit_overflow: wp.array(dtype=int),
    hit_body: wp.array(dtype=int),
    hit_fraction: wp.array(dtype=float),
    hit_point: wp.array(dtype=wp.vec3),
    hit_normal: wp.array(dtype=wp.vec3),
):
    """Every hit of ray i, the ``max_hits`` nearest kept in row i sorted by fraction; the number
    of hits that did not fit goes to hit_overflow[i]."""
    i = wp.tid()
    a = ray_from[i]
    rw = ray_world[wp.where(ray_world.shape[0] > 1, i, 0)]
    delta = ray_to[i] - a
    length = wp.length(delta)
    base = i * max_hits
    stored = int(0)
    total = int(0)
    if length > 0.0 and wp.isfinite(length):  # the host refuses longer rays; this keeps u finite
        u = delta / length
        for walk in range(2):  # the whole tree; or (tree_worlds > 1) the ray's world's, then the shared one
            root = query_root(bvh, tree_worlds, rw, walk)
            if root == -2:
                continue
            query = wp.bvh_query_ray(bvh, a, u, root)
            leaf = int(0)
            for _visit in range(tree_count):  # each leaf comes at most once
                if not wp.bvh_query_next(query, leaf, length):
                    break
                stored, hit = take_hit(tree_slots[leaf], a, u, length, base, stored, max_hits, ray_group,
                                       ray_mask, exclude_static, rw, body_excluded, body_position, body_rotation,
                                       body_shape_type, body_shape_params, hulls, body_inv_mass,
                                       body_collision_group, body_collision_mask, body_world, hit_body,
                                       hit_fraction, hit_normal)
                total += hit
        for k in range(plane_count[0]):
            stored, hit = take_hit(plane_slots[k], a, u, length, base, stored, max_hits, ray_group, ray_mask,
                                   exclude_static, rw, body_excluded, body_position, body_rotation, body_shape_type,
                                   body_shape_params, hulls, body_inv_mass, body_collision_group,
                                   body_collision_mask, body_world, hit_body, hit_fraction, hit_normal)
            total += hit
    # the row held distances: turn them into fractions and points; pad the rest
    for k in range(max_hits):
        if k < stored:
            f = hit_fraction[base + k] / length
            hit_fraction[base + k] = f
            hit_point[base + k] = a + f * delta
        else:
            hit_body[base + k] = -1
            hit_fraction[base + k] = 1.0
            hit_point[base + k] = a + delta
            hit_normal[base + k] = wp.vec3(0.0, 0.0, 0.0)
    hit_count[i] = stored
    hit_overflow[i] = total - stored


@wp.kernel
def set_flags(
    # in:
    idx: wp.array(dtype=int),
    value: int,
    # out:
    flags: wp.array(dtype=int),
):
    flags[idx[wp.tid()]] = value


@wp.func
def cell_of(p: wp.vec3, grid_lower: wp.vec3, inv_cell: float, grid_dims: wp.vec3i):
    return wp.vec3i(
        wp.clamp(int(wp.floor((p[0] - grid_lower[0]) * inv_cell)), 0, grid_dims[0] - 1),
        wp.clamp(int(wp.floor((p[1] - grid_lower[1]) * inv_cell)), 0, grid_dims[1] - 1),
        wp.clamp(int(wp.floor((p[2] - grid_lower[2]) * inv_cell)), 0, grid_dims[2] - 1),
    )


@wp.kernel
def grid_count(
    # in:
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    grid_lower: wp.vec3,
    grid_upper: wp.vec3,
    cell_size: float,
    grid_dims: wp.vec3i,
    max_span: int,
    # out:
    in_grid: wp.array(dtype=int),
    cell_count: wp.array(dtype=int),
):
    """Leaf k goes into the grid when its box lies inside the grid and spans at most max_span
    cells; the others (the ground, far-flung bodies) stay in the tree."""
    k = wp.tid()
    lo = aabb_lower[k]
    hi = aabb_upper[k]
    in_grid[k] = 0
    # inside the grid's box (written so that a NaN box, which compares false, stays out too)
    if not (lo[0] >= grid_lower[0] and lo[1] >= grid_lower[1] and lo[2] >= grid_lower[2]):
        return
    if not (hi[0] <= grid_upper[0] and hi[1] <= grid_upper[1] and hi[2] <= grid_upper[2]):
        return
    inv_cell = 1.0 / cell_size
    c0 = cell_of(lo, grid_lower, inv_cell, grid_dims)
    c1 = cell_of(hi, grid_lower, inv_cell, grid_dims)
    if (c1[0] - c0[0] + 1) * (c1[1] - c0[1] + 1) * (c1[2] - c0[2] + 1) > max_span:
        return
    in_grid[k] = 1
    for x in range(c0[0], c1[0] + 1):
        for y in range(c0[1], c1[1] + 1):
            for z in range(c0[2], c1[2] + 1):
                wp.atomic_add(cell_count, (x * grid_dims[1] + y) * grid_dims[2] + z, 1)


@wp.kernel
def grid_fill(
    # in:
    tree_slots: wp.array(dtype=int),
    in_grid: wp.array(dtype=int),
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    grid_lower: wp.vec3,
    cell_size: float,
    grid_dims: wp.vec3i,
    cell_start: wp.array(dtype=int),
    # out:
    cell_cursor: wp.array(dtype=int),
    cell_items: wp.array(dtype=int),
):
    k = wp.tid()
    if in_grid[k] == 0:
        return
    inv_cell = 1.0 / cell_size
    c0 = cell_of(aabb_lower[k], grid_lower, inv_cell, grid_dims)
    c1 = cell_of(aabb_upper[k], grid_lower, inv_cell, grid_dims)
    for x in range(c0[0], c1[0] + 1):
        for y in range(c0[1], c1[1] + 1):
            for z in range(c0[2], c1[2] + 1):
                cell = (x * grid_dims[1] + y) * grid_dims[2] + z
                cell_items[cell_start[cell] + wp.atomic_add(cell_cursor, cell, 1)] = k
