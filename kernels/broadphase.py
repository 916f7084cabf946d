"""Broadphase: swept AABBs, a refitted ``wp.Bvh``, and candidate pairs.

Each awake dynamic body queries the tree once and owns the pairs it finds: a pair with a static
(or, once sleeping lands, a sleeping) body, or with an awake dynamic body of a higher slot. So
static–static and sleeping–sleeping pairs are never tested, and each pair is found exactly once.
Pairs land in a per-body row of ``row_capacity`` slots, then a scan compacts the rows into a dense
list ordered by owner, which the contact solver uses to find last step's contacts again.
Planes stay out of the tree (their boxes are unbounded) and are tested against every querying body.
"""

import warp as wp

from .common import SHAPE_NONE, SHAPE_PLANE, shape_world_aabb_half, block_begin, block_end

FAR_AWAY = wp.constant(1.0e7)


@wp.func
def shape_bounding_radius(shape_type: int, p: wp.vec4):
    h = shape_world_aabb_half(shape_type, p, wp.quat_identity())
    return wp.length(h)


@wp.kernel
def compute_aabbs(
    # inputs
    stride: int,
    dt: wp.array(dtype=float),
    speculative_distance: float,
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    body_inv_mass: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    everything: int,
    # outputs
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    aabb_fresh: wp.array(dtype=int),
):
    """A body that does not move (asleep, static) keeps the AABB it got once at rest: it cannot
    move without the host marking the tree dirty (teleports, creation, destruction), which
    recomputes everything, or without waking."""
    for i in range(block_begin(wp.tid(), body_position.shape[0], stride), block_end(wp.tid(), body_position.shape[0], stride)):
        at_rest = body_awake[i] == 0 or body_inv_mass[i] == 0.0
        if everything == 0 and at_rest and aabb_fresh[i] != 0:
            continue
        aabb_fresh[i] = wp.where(at_rest, 1, 0)
        t = body_shape_type[i]
        if t == SHAPE_NONE or t == SHAPE_PLANE:
            aabb_lower[i] = wp.vec3(FAR_AWAY, FAR_AWAY, FAR_AWAY)
            aabb_upper[i] = wp.vec3(FAR_AWAY, FAR_AWAY, FAR_AWAY)
            continue
        p = body_shape_params[i]
        x = body_position[i]
        h = dt[0]
        # grow by what the body can sweep this step: speculative contacts then catch fast bodies
        spin = wp.length(body_angular_velocity[i]) * shape_bounding_radius(t, p) * h
        half = shape_world_aabb_half(t, p, body_rotation[i]) + wp.vec3(speculative_distance + spin)
        sweep = body_linear_velocity[i] * h
        lo = x - half
        hi = x + half
        aabb_lower[i] = wp.min(lo, lo + sweep)
        aabb_upper[i] = wp.max(hi, hi + sweep)


@wp.func
def aabb_plane_distance(lo: wp.vec3, hi: wp.vec3, pos: wp.vec3, rot: wp.quat, p: wp.vec4):
    """Signed distance from the plane (n·x = d in its body's frame) to the nearest AABB corner."""
    n = wp.quat_rotate(rot, wp.vec3(p[0], p[1], p[2]))
    d = p[3] + wp.dot(n, pos)
    c = 0.5 * (lo + hi)
    e = 0.5 * (hi - lo)
    r = wp.abs(n[0]) * e[0] + wp.abs(n[1]) * e[1] + wp.abs(n[2]) * e[2]
    return wp.dot(n, c) - d - r


@wp.func
def pair_wanted(i: int, j: int, body_inv_mass: wp.array(dtype=float), body_awake: wp.array(dtype=int)):
    # the owner i is awake and dynamic; j must be static, asleep, or an awake dynamic of higher slot
    if j == i:
        return False
    if body_inv_mass[j] == 0.0 or body_awake[j] == 0:
        return True
    return j > i


@wp.func
def filters_interact(i: int, j: int, body_collision_group: wp.array(dtype=int),
                     body_collision_mask: wp.array(dtype=int)):
    """Bullet's collision filter: a pair is kept when (group_i & mask_j) and (group_j & mask_i)."""
    return (body_collision_group[i] & body_collision_mask[j]) != 0 and \
        (body_collision_group[j] & body_collision_mask[i]) != 0


@wp.func
def linked(i: int, j: int, linked_count: int, linked_keys: wp.array(dtype=wp.int64), capacity: int):
    """Whether a joint links i and j with their collisions off (keys min·capacity + max, sorted)."""
    if linked_count == 0:
        return False
    key = wp.int64(wp.min(i, j)) * wp.int64(capacity) + wp.int64(wp.max(i, j))
    lo = int(0)
    hi = linked_count
    while lo < hi:
        mid = (lo + hi) // 2
        if linked_keys[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo < linked_count and linked_keys[lo] == key


@wp.kernel
def find_pairs(
    # inputs
    stride: int,
    bvh: wp.uint64,
    row_capacity: int,
    dt: wp.array(dtype=float),
    speculative_distance: float,
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    plane_count: wp.array(dtype=int),
    plane_slots: wp.array(dtype=int),
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    body_inv_mass: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    body_collision_group: wp.array(dtype=int),
    body_collision_mask: wp.array(dtype=int),
    linked_count: int,
    linked_keys: wp.array(dtype=wp.int64),
    # outputs
    row_pairs: wp.array(dtype=int),
    row_margin: wp.array(dtype=float),
    row_count: wp.array(dtype=int),
    row_overflow: wp.array(dtype=int),
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
):
    for i in range(block_begin(wp.tid(), body_position.shape[0], stride), block_end(wp.tid(), body_position.shape[0], stride)):
        row_count[i] = 0
        if body_inv_mass[i] == 0.0 or body_awake[i] == 0 or body_shape_type[i] == SHAPE_NONE:
            continue
        awake_list[wp.atomic_add(awake_count, 0, 1)] = i  # the substeps integrate only these
        lo = aabb_lower[i]
        hi = aabb_upper[i]
        vi = body_linear_velocity[i]
        h = dt[0]
        base = i * row_capacity
        c = int(0)
        query = wp.bvh_query_aabb(bvh, lo, hi)
        j = int(0)
        while wp.bvh_query_next(query, j):
            if pair_wanted(i, j, body_inv_mass, body_awake) and body_shape_type[j] != SHAPE_NONE:
                if not filters_interact(i, j, body_collision_group, body_collision_mask):
                    continue
                if linked(i, j, linked_count, linked_keys, body_position.shape[0]):
                    continue
                if c < row_capacity:
                    row_pairs[base + c] = j
                    row_margin[base + c] = speculative_distance + h * wp.length(vi - body_linear_velocity[j])
                c += 1
        for k in range(plane_count[0]):
            j = plane_slots[k]
            if not filters_interact(i, j, body_collision_group, body_collision_mask):
                continue
            if linked(i, j, linked_count, linked_keys, body_position.shape[0]):
                continue
            if aabb_plane_distance(lo, hi, body_position[j], body_rotation[j], body_shape_params[j]) < 0.0:
                if c < row_capacity:
                    row_pairs[base + c] = j
                    row_margin[base + c] = speculative_distance + h * wp.length(vi)
                c += 1
        if c > row_capacity:
            wp.atomic_max(row_overflow, 0, c)
            c = row_capacity
        row_count[i] = c


@wp.kernel
def compact_pairs(
    # inputs
    stride: int,
    row_capacity: int,
    pair_capacity: int,
    row_pairs: wp.array(dtype=int),
    row_margin: wp.array(dtype=float),
    row_count: wp.array(dtype=int),
    row_offset: wp.array(dtype=int),
    # outputs
    pairs: wp.array(dtype=wp.vec2i),
    pair_margin: wp.array(dtype=float),
    pair_count: wp.array(dtype=int),
    pair_overflow: wp.array(dtype=int),
):
    """Rows → dense pairs (ordered by owner). row_offset is the exclusive scan of row_count."""
    nb = row_count.shape[0]
    for i in range(block_begin(wp.tid(), nb, stride), block_end(wp.tid(), nb, stride)):
        n = row_count[i]
        start = row_offset[i]
        if i == nb - 1:
            total = start + n
            pair_count[0] = wp.min(total, pair_capacity)
            if total > pair_capacity:
                pair_overflow[0] = total
        for c in range(n):
            k = start + c
            if k < pair_capacity:
                pairs[k] = wp.vec2i(i, row_pairs[i * row_capacity + c])
                pair_margin[k] = row_margin[i * row_capacity + c]


@wp.kernel
def open_step_guard(
    # inputs
    row_overflow: wp.array(dtype=int),
    pair_overflow: wp.array(dtype=int),
    awake_count: wp.array(dtype=int),
    # outputs
    guard: wp.array(dtype=int),
    steps_completed: wp.array(dtype=int),
    maybe_awake: wp.array(dtype=int),
):
    """The rest of the step runs only when no buffer overflowed (otherwise the host grows the
    buffers and re-runs the step, so no pair is ever dropped) and something is awake. With
    nothing awake, the next steps skip the broadphase too (maybe_awake), until the host wakes a
    body."""
    go = 0
    if row_overflow[0] == 0 and pair_overflow[0] == 0:
        go = 1
        if awake_count[0] == 0:
            go = 0
            maybe_awake[0] = 0
            steps_completed[0] = steps_completed[0] + 1
    guard[0] = go


@wp.kernel
def clear_counter(
    # outputs
    counter: wp.array(dtype=int),
):
    counter[0] = 0


@wp.kernel
def close_step_guard(
    # outputs
    guard: wp.array(dtype=int),
    steps_completed: wp.array(dtype=int),
):
    guard[0] = 0
    steps_completed[0] = steps_completed[0] + 1
