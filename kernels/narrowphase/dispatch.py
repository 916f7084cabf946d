"""The pair dispatch table and the narrowphase kernels (one thread per pair)."""

import warp as wp

from ..common import (SHAPE_BOX, SHAPE_CAPSULE, SHAPE_COMPOUND, SHAPE_CONE, SHAPE_CYLINDER, SHAPE_HULL, SHAPE_PLANE,
                      SHAPE_SPHERE, SHAPE_TRIANGLE, block_begin,
                      block_end,
                      find_previous_pair, shape_bounding_radius)
from ..hulls import HullArrays, body_child
from .constants import CACHE_COS_MAX_DELTA_ROTATION_DIV2, CACHE_MAX_DELTA_POSITION, MAX_MANIFOLD_POINTS, Convex
from .geometry import bound_radius
from .gjk import empty_manifold
from .manifold import reduce_candidates
from .pairs import (collide_box_box, collide_box_capsule, collide_box_sphere, collide_capsule_capsule, collide_convex,
                    collide_plane, collide_sphere_capsule, collide_sphere_cylinder, collide_sphere_sphere)

wp.set_module_options({"enable_backward": False})  # contact generation is not differentiated


# The pair dispatch table: the routine for each pair of shape types in canonical order (row a.kind
# <= column b.kind; the entries below the diagonal are never read). A new shape adds a row and a
# column here, its routines in pairs.py and a branch in collide_canonical. A compound has no row:
# the broadphase gives each pair of its children a pair of its own (pair_children), collided here
# as the two child shapes they are.
PAIR_NONE = wp.constant(0)
PAIR_PLANE = wp.constant(1)  # any convex shape against a plane
PAIR_BOX_BOX = wp.constant(2)
PAIR_BOX_SPHERE = wp.constant(3)
PAIR_BOX_CAPSULE = wp.constant(4)
PAIR_SPHERE_SPHERE = wp.constant(5)
PAIR_SPHERE_CAPSULE = wp.constant(6)
PAIR_SPHERE_CYLINDER = wp.constant(7)
PAIR_CAPSULE_CAPSULE = wp.constant(8)
PAIR_CONVEX = wp.constant(9)  # GJK with the proximal penetration iteration
_SHAPES = 7  # box, sphere, capsule, cylinder, cone, hull, plane (kernels/common.py's SHAPE_* ids 0..6)
_ROUTINES = {
    (SHAPE_BOX, SHAPE_BOX): PAIR_BOX_BOX, (SHAPE_BOX, SHAPE_SPHERE): PAIR_BOX_SPHERE,
    (SHAPE_BOX, SHAPE_CAPSULE): PAIR_BOX_CAPSULE, (SHAPE_BOX, SHAPE_CYLINDER): PAIR_CONVEX,
    (SHAPE_BOX, SHAPE_PLANE): PAIR_PLANE,
    (SHAPE_SPHERE, SHAPE_SPHERE): PAIR_SPHERE_SPHERE, (SHAPE_SPHERE, SHAPE_CAPSULE): PAIR_SPHERE_CAPSULE,
    (SHAPE_SPHERE, SHAPE_CYLINDER): PAIR_SPHERE_CYLINDER, (SHAPE_SPHERE, SHAPE_PLANE): PAIR_PLANE,
    (SHAPE_CAPSULE, SHAPE_CAPSULE): PAIR_CAPSULE_CAPSULE, (SHAPE_CAPSULE, SHAPE_CYLINDER): PAIR_CONVEX,
    (SHAPE_CAPSULE, SHAPE_PLANE): PAIR_PLANE,
    (SHAPE_CYLINDER, SHAPE_CYLINDER): PAIR_CONVEX, (SHAPE_CYLINDER, SHAPE_PLANE): PAIR_PLANE,
    (SHAPE_BOX, SHAPE_CONE): PAIR_CONVEX, (SHAPE_SPHERE, SHAPE_CONE): PAIR_CONVEX,
    (SHAPE_CAPSULE, SHAPE_CONE): PAIR_CONVEX, (SHAPE_CYLINDER, SHAPE_CONE): PAIR_CONVEX,
    (SHAPE_CONE, SHAPE_CONE): PAIR_CONVEX, (SHAPE_CONE, SHAPE_PLANE): PAIR_PLANE,
    (SHAPE_BOX, SHAPE_HULL): PAIR_CONVEX, (SHAPE_SPHERE, SHAPE_HULL): PAIR_CONVEX,
    (SHAPE_CAPSULE, SHAPE_HULL): PAIR_CONVEX, (SHAPE_CYLINDER, SHAPE_HULL): PAIR_CONVEX,
    (SHAPE_CONE, SHAPE_HULL): PAIR_CONVEX, (SHAPE_HULL, SHAPE_HULL): PAIR_CONVEX,
    (SHAPE_HULL, SHAPE_PLANE): PAIR_PLANE,
    (SHAPE_PLANE, SHAPE_PLANE): PAIR_NONE,  # planes are static: never a pair
}
_mat_pairs = wp.types.matrix(shape=(_SHAPES, _SHAPES), dtype=wp.int32)
PAIR_ROUTINE = wp.constant(_mat_pairs(*[int(_ROUTINES.get((a, b), PAIR_NONE)) for a in range(_SHAPES)
                                        for b in range(_SHAPES)]))


@wp.func
def within_bound(p: wp.vec3, x: wp.vec3, shape_type: int, params: wp.vec4):
    """Point p of a body centred at x, pulled back into the body's bounding sphere (planes: as is).

    A small body deep inside a huge one gets its point as the huge one's surface point minus the
    depth (1e17 m each, float32 spacing 1e10 m): 1e11 m from the body, a lever arm whose angular
    rows overflowed float32 (a needle inside a 1e18 m box went NaN). A true surface point is never
    more than float rounding outside, so this changes nothing else."""
    if shape_type == SHAPE_PLANE:
        return p
    d = p - x
    # the common case without a square root: well inside the sphere, by squares (a subset of the
    # test below, so the result is the same; two roots a point were ~0.3 ms of the islands' step)
    r2 = float(0.0)
    if shape_type == SHAPE_BOX or shape_type == SHAPE_HULL or shape_type >= SHAPE_COMPOUND:  # its box's
        r2 = params[0] * params[0] + params[1] * params[1] + params[2] * params[2]
    elif shape_type == SHAPE_SPHERE:
        r2 = params[0] * params[0]
    elif shape_type == SHAPE_CAPSULE:
        r2 = (params[0] + params[1]) * (params[0] + params[1])
    elif shape_type == SHAPE_CYLINDER:
        r2 = params[0] * params[0] + params[1] * params[1]
    elif shape_type == SHAPE_CONE:
        r2 = wp.max(2.25 * params[1] * params[1], params[0] * params[0] + 0.25 * params[1] * params[1])
    if wp.dot(d, d) <= r2 * 1.0015:
        return p
    r = shape_bounding_radius(shape_type, params)
    L = wp.length(d)
    if L <= r * 1.001 + 1.0e-6:
        return p
    return x + d * (r / L)


@wp.func
def collide_canonical(a: Convex, b: Convex, margin: float, scale: float):
    """The pair's routine from PAIR_ROUTINE; requires a.kind <= b.kind."""
    ta = a.kind
    tb = b.kind
    r = PAIR_NONE
    if ta >= 0 and tb >= 0:
        r = PAIR_ROUTINE[ta, tb]
    if r == PAIR_PLANE:
        return collide_plane(a, b, margin, scale)
    if r == PAIR_BOX_BOX:
        return collide_box_box(a, b, margin, scale)
    if r == PAIR_BOX_SPHERE:
        return collide_box_sphere(a, b, margin)
    if r == PAIR_BOX_CAPSULE:
        return collide_box_capsule(a, b, margin, scale)
    if r == PAIR_SPHERE_SPHERE:
        return collide_sphere_sphere(a, b, margin)
    if r == PAIR_SPHERE_CAPSULE:
        return collide_sphere_capsule(a, b, margin)
    if r == PAIR_SPHERE_CYLINDER:
        return collide_sphere_cylinder(a, b, margin)
    if r == PAIR_CAPSULE_CAPSULE:
        return collide_capsule_capsule(a, b, margin, scale)
    if r == PAIR_CONVEX:
        return collide_convex(a, b, margin, scale)
    return empty_manifold(wp.vec3(0.0), 0.0)


@wp.func
def make_convex(kind: int, pos: wp.vec3, rot: wp.quat, params: wp.vec4, hulls: HullArrays, triangles: HullArrays):
    """The shape for the pair routines; a mesh's triangle is the flat hull of its row in ``triangles``."""
    s = Convex()
    s.kind = kind
    s.pos = pos
    s.rot = wp.normalize(rot)
    s.params = params
    s.radius = 0.0
    s.hull = -1
    s.hulls = hulls
    if kind == SHAPE_SPHERE or kind == SHAPE_CAPSULE:
        s.radius = params[0]
    if kind == SHAPE_HULL or kind == SHAPE_TRIANGLE:
        s.hull = int(params[3])
    if kind == SHAPE_TRIANGLE:
        s.kind = SHAPE_HULL
        s.hulls = triangles
    return s


@wp.kernel
def reuse_manifolds(
    # in:
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    pair_children: wp.array(dtype=wp.vec2i),
    prev_row_offset: wp.array(dtype=int),
    prev_row_count: wp.array(dtype=int),
    prev_pairs: wp.array(dtype=wp.vec2i),
    prev_pair_children: wp.array(dtype=wp.vec2i),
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
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    hulls: HullArrays,
    # out:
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
    graph's kept colors use. b's motion is its child's (pair_children: a mesh's triangle, a
    compound's child), from the child's origin with the child's radius: a 1e-4 rad wobble of a hull
    on a terrain mesh whose middle is 6 m away moves nothing under the hull, where measured from
    the mesh's middle it recomputed the hull's triangles every other step."""
    for p in range(block_begin(wp.tid(), pair_count[0], stride), block_end(wp.tid(), pair_count[0], stride)):
        a = pairs[p][0]
        b = pairs[p][1]
        xa = body_position[a]
        qa = body_rotation[a]
        qb = body_rotation[b]
        child_type, child_params, child_origin, child_rotation = body_child(
            hulls, body_shape_type[b], body_shape_params[b], pair_children[p][1])
        rel_x = wp.quat_rotate_inv(qa, body_position[b] + wp.quat_rotate(qb, child_origin) - xa)
        rel_q = wp.quat_inverse(qa) * qb
        manifold_cached[p] = 0
        manifold_reference_position[p] = rel_x
        manifold_reference_rotation[p] = rel_q
        manifold_reference_gap[p] = pair_margin[p]
        q = find_previous_pair(a, b, pair_children[p], prev_row_offset, prev_row_count, prev_pairs,
                               prev_pair_children)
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
            r_b = shape_bounding_radius(child_type, child_params)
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
        # |Δx| + Δθ·|its lever from b's child's origin| (a ball spinning in place must not keep its points)
        lever = float(0.0)
        for k in range(count):
            lever = wp.max(lever, wp.length(prev_local_b[q * MAX_MANIFOLD_POINTS + k] - child_origin))
        moved = wp.length(rel_x - ref_x) + 2.0 * wp.acos(wp.min(dq, 1.0)) * lever
        if moved > CACHE_MAX_DELTA_POSITION:
            continue
        n = wp.quat_rotate(body_rotation[prev_normal_body[q]], prev_normal_local[q])
        xb = body_position[b]
        # the narrowphase keeps only points closer than the margin; so must a reused manifold. Each
        # reuse re-measures along a normal turned with a, and a's point is put back on b's: the
        # small turns of a resting pile ratchet the separation up (a kept pair of boxes in the soak
        # drifted 3.5 mm a step, to 1e37 m in 30 000 steps, and overflowed the solver rows to NaN)
        # the points are written as they are measured (once each): a pair with a far one goes to
        # the narrowphase, which writes its own points over them
        far = int(0)
        for k in range(count):
            s = q * MAX_MANIFOLD_POINTS + k
            o = p * MAX_MANIFOLD_POINTS + k
            pa = xa + wp.quat_rotate(qa, prev_local_a[s])
            pb = xb + wp.quat_rotate(qb, prev_local_b[s])
            sep = wp.dot(pb - pa, n)
            if not (sep < pair_margin[p]):
                far = 1
            contact_point_a[o] = within_bound(pb - sep * n, xa, body_shape_type[a], body_shape_params[a])
            contact_point_b[o] = pb
            contact_separation[o] = sep
            contact_feature[o] = prev_feature[s]
        if far != 0:
            continue
        manifold_cached[p] = 1
        manifold_reference_position[p] = ref_x
        manifold_reference_rotation[p] = ref_q
        manifold_point_count[p] = count
        manifold_normal[p] = n


@wp.kernel
def narrowphase(
    # in:
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    pair_children: wp.array(dtype=wp.vec2i),
    pair_margin: wp.array(dtype=float),
    manifold_cached: wp.array(dtype=int),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    hulls: HullArrays,
    triangles: HullArrays,
    # out:
    manifold_reference_gap: wp.array(dtype=float),
    manifold_point_count: wp.array(dtype=int),
    manifold_normal: wp.array(dtype=wp.vec3),
    contact_point_a: wp.array(dtype=wp.vec3),
    contact_point_b: wp.array(dtype=wp.vec3),
    contact_separation: wp.array(dtype=float),
    contact_feature: wp.array(dtype=int),
):
    """One thread per pair; see the module docstring. Pairs whose manifold was reused
    (reuse_manifolds) are skipped. A pair of a compound is between one child of each body
    (pair_children; every other body is its own child)."""
    for p in range(block_begin(wp.tid(), pair_count[0], stride), block_end(wp.tid(), pair_count[0], stride)):
        if manifold_cached[p] != 0:
            continue
        ia = pairs[p][0]
        ib = pairs[p][1]
        ka, pa_, xa_, qa_ = body_child(hulls, body_shape_type[ia], body_shape_params[ia], pair_children[p][0])
        kb, pb_, xb_, qb_ = body_child(hulls, body_shape_type[ib], body_shape_params[ib], pair_children[p][1])
        flip = ka > kb
        if flip:  # (Warp has no tuple swap)
            ia = pairs[p][1]
            ib = pairs[p][0]
            k0 = ka
            p0 = pa_
            x0 = xa_
            q0 = qa_
            ka = kb
            pa_ = pb_
            xa_ = xb_
            qa_ = qb_
            kb = k0
            pb_ = p0
            xb_ = x0
            qb_ = q0
        origin = body_position[ia]
        qa = body_rotation[ia]
        qb = body_rotation[ib]
        a = make_convex(ka, wp.quat_rotate(qa, xa_), qa * qa_, pa_, hulls, triangles)
        b = make_convex(kb, body_position[ib] - origin + wp.quat_rotate(qb, xb_), qb * qb_, pb_, hulls, triangles)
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
            pa = within_bound(pb - S[i] * n, origin, body_shape_type[ia], body_shape_params[ia])
            pb = within_bound(pb, body_position[ib], body_shape_type[ib], body_shape_params[ib])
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
