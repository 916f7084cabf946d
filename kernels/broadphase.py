"""Broadphase: swept AABBs, a ``wp.Bvh`` refitted only when many leaves moved, and candidate pairs.

Each awake dynamic body queries the tree once and owns the pairs it finds: a pair with a static
or sleeping body, or with an awake dynamic body of a higher slot. So static–static and
sleeping–sleeping pairs are never tested, and each pair is found exactly once.

The tree is not refitted every step (a refit walks every leaf, which would make one awake tower
among thousands of sleeping ones cost as much as all of them). A body whose AABB changed since the
last refit is *dirty* and goes on the dirty list: the tree still holds the others' boxes exactly
(their leaves and every ancestor's bounds still contain them), so queries trust the tree for clean
leaves and test the few dirty ones directly, by brute force. The tree is refitted, and the list
emptied, once it holds more bodies than a brute-force pass is worth (Bullet's split into an active
and a deactivated tree, with the active one replaced by a list).

Pairs land in a per-body row of ``row_capacity`` slots, sorted by partner, then a scan compacts
the rows into a dense list ordered by owner and partner, which the contact solver uses to find
last step's contacts again. Planes stay out of the tree (their boxes are unbounded) and are tested
against every querying body.

Rows are kept from step to step (Box2D's enlarged AABBs and move buffer): an awake body's box is
its swept box grown by a margin, and stays while what it sweeps fits inside, so a body resting or
jittering in place changes no box. A row is found again only when its body's box or awake state
changed, or a body whose box overlapped it (before or after its change) changed: those bodies
query the tree once (``mark_neighbours``) to mark their neighbours. What a row depends on (boxes,
awake states, filters, joint links, planes) is the same then, so a kept row equals the row a
query would find now; the host makes every row be found again when it changes bodies, filters or
links, or restores a snapshot (``requery_all``), and the device does when most bodies changed.

In a world with compounds the rows are still rows of bodies; the dense list then holds a pair per
pair of children (``count_child_pairs``, ``compact_child_pairs``), each with its own manifold.
"""

import warp as wp

from .common import SHAPE_MESH, SHAPE_NONE, SHAPE_PLANE, shape_bounding_radius, shape_world_aabb, block_begin, block_end
from .hulls import HullArrays, body_child_count, child_world_box, children_may_touch, mesh_box

FAR_AWAY = wp.constant(1.0e7)


@wp.func
def swept_aabb(i: int, h: float, speculative_distance: float, body_position: wp.array(dtype=wp.vec3),
               body_rotation: wp.array(dtype=wp.quat), body_linear_velocity: wp.array(dtype=wp.vec3),
               body_angular_velocity: wp.array(dtype=wp.vec3), body_shape_type: wp.array(dtype=int),
               body_shape_params: wp.array(dtype=wp.vec4)):
    """Body i's box grown by what it can sweep in h (speculative contacts then catch fast bodies);
    planes and free slots get a far-away box, since they are never queried through the tree."""
    t = body_shape_type[i]
    if t == SHAPE_NONE or t == SHAPE_PLANE:
        far = wp.vec3(FAR_AWAY, FAR_AWAY, FAR_AWAY)
        return far, far
    p = body_shape_params[i]
    x = body_position[i]
    spin = wp.length(body_angular_velocity[i]) * shape_bounding_radius(t, p) * h
    offset, half = shape_world_aabb(t, p, body_rotation[i])
    half = half + wp.vec3(speculative_distance + spin)
    lo = x + offset - half
    hi = x + offset + half
    sweep = body_linear_velocity[i] * h
    return wp.min(lo, lo + sweep), wp.max(hi, hi + sweep)


@wp.kernel
def compute_all_aabbs(
    # in:
    stride: int,
    dt: wp.array(dtype=float),
    speculative_distance: float,
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    fat_margin: float,
    # out:
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
):
    """Every slot's AABB, before a tree rebuild (between steps); a box that still fits its body
    (update_aabbs' test) stays, so a rebuild does not make every awake body's box grow again."""
    for i in range(block_begin(wp.tid(), body_position.shape[0], stride), block_end(wp.tid(), body_position.shape[0], stride)):
        lo, hi = swept_aabb(i, dt[0], speculative_distance, body_position, body_rotation, body_linear_velocity,
                            body_angular_velocity, body_shape_type, body_shape_params)
        if not box_fits(lo, hi, aabb_lower[i], aabb_upper[i], fat_margin):
            aabb_lower[i] = lo
            aabb_upper[i] = hi


@wp.kernel
def begin_awake_list(
    # out:
    awake_count: wp.array(dtype=int),
    prev_awake_count: wp.array(dtype=int),
    change_count: wp.array(dtype=int),
):
    """Last step's list (plus the bodies its wake pass added) becomes the one to filter."""
    prev_awake_count[0] = awake_count[0]
    awake_count[0] = 0
    change_count[0] = 0


@wp.kernel
def retire_awake_list(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    # out:
    prev_awake_list: wp.array(dtype=int),
):
    """Last step's list becomes the one to filter (rows stay: collect_changes empties those of
    bodies no longer awake)."""
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        prev_awake_list[k] = awake_list[k]


@wp.func
def awake_dynamic(i: int, body_inv_mass: wp.array(dtype=float), body_awake: wp.array(dtype=int),
                  body_shape_type: wp.array(dtype=int)):
    """A live dynamic body that is awake this step: its AABB is recomputed each step."""
    return body_inv_mass[i] != 0.0 and body_awake[i] != 0 and body_shape_type[i] != SHAPE_NONE


@wp.func
def store_aabb(i: int, lo: wp.vec3, hi: wp.vec3, aabb_lower: wp.array(dtype=wp.vec3),
               aabb_upper: wp.array(dtype=wp.vec3), leaf_dirty: wp.array(dtype=int),
               dirty_count: wp.array(dtype=int), dirty_list: wp.array(dtype=int),
               changed: wp.array(dtype=int), changed_lower: wp.array(dtype=wp.vec3),
               changed_upper: wp.array(dtype=wp.vec3)):
    """A box that changed makes its leaf dirty (once, until the next refit), and its body changed
    for the rows (``changed_lower/upper``: every box it had since the rows were last updated)."""
    old_lo = aabb_lower[i]
    old_hi = aabb_upper[i]
    if lo == old_lo and hi == old_hi:
        return
    if changed[i] == 0:
        changed[i] = 1
        changed_lower[i] = wp.min(old_lo, lo)
        changed_upper[i] = wp.max(old_hi, hi)
    else:
        changed_lower[i] = wp.min(changed_lower[i], lo)
        changed_upper[i] = wp.max(changed_upper[i], hi)
    aabb_lower[i] = lo
    aabb_upper[i] = hi
    if leaf_dirty[i] == 0:
        leaf_dirty[i] = 1
        dirty_list[wp.atomic_add(dirty_count, 0, 1)] = i


@wp.kernel
def filter_awake_list(
    # in:
    stride: int,
    rebuild: wp.array(dtype=int),
    prev_awake_count: wp.array(dtype=int),
    prev_awake_list: wp.array(dtype=int),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    body_shape_type: wp.array(dtype=int),
    # out:
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
):
    """The step's awake dynamic bodies (the only ones integrated, solved and queried) are last
    step's minus those whose island fell asleep, plus those its wake passes woke and appended
    (bodies that were asleep, so not on the list). The device changes no other body's awake
    state; the host, between steps, asks for a full rebuild instead."""
    if rebuild[0] != 0:
        return  # build_awake_list makes it from every slot
    n = prev_awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = prev_awake_list[k]
        if awake_dynamic(i, body_inv_mass, body_awake, body_shape_type):
            awake_list[wp.atomic_add(awake_count, 0, 1)] = i


@wp.kernel
def build_awake_list(
    # in:
    stride: int,
    dt: wp.array(dtype=float),
    speculative_distance: float,
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_inv_mass: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    # out:
    body_awake_changed: wp.array(dtype=int),
    row_count: wp.array(dtype=int),
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    leaf_dirty: wp.array(dtype=int),
    dirty_count: wp.array(dtype=int),
    dirty_list: wp.array(dtype=int),
    changed: wp.array(dtype=int),
    changed_lower: wp.array(dtype=wp.vec3),
    changed_upper: wp.array(dtype=wp.vec3),
    row_awake: wp.array(dtype=int),
):
    """The same list from every slot, after the host changed bodies (creation, wakes, states).
    A body the host took out of the simulation (put to sleep, DISABLE_SIMULATION, made static)
    gets the AABB of where it is now, as an island falling asleep does: its last one was swept
    from the start of the step that moved it. The order of the list does not matter: pairs are
    ordered by the rows, which are per slot."""
    for i in range(block_begin(wp.tid(), body_inv_mass.shape[0], stride), block_end(wp.tid(), body_inv_mass.shape[0], stride)):
        row_count[i] = 0
        row_awake[i] = 0  # every row is found again (requery_all), whatever they were found with
        if awake_dynamic(i, body_inv_mass, body_awake, body_shape_type):
            awake_list[wp.atomic_add(awake_count, 0, 1)] = i
        elif body_awake_changed[i] != 0:
            lo, hi = swept_aabb(i, dt[0], speculative_distance, body_position, body_rotation, body_linear_velocity,
                                body_angular_velocity, body_shape_type, body_shape_params)
            store_aabb(i, lo, hi, aabb_lower, aabb_upper, leaf_dirty, dirty_count, dirty_list, changed, changed_lower,
                       changed_upper)
        body_awake_changed[i] = 0


@wp.kernel
def end_awake_list_rebuild(
    # out:
    rebuild: wp.array(dtype=int),
    requery_all: wp.array(dtype=int),
):
    rebuild[0] = 0
    requery_all[0] = 1  # the host changed bodies: every row is found again


@wp.kernel
def update_aabbs(
    # in:
    stride: int,
    settling: int,
    dt: wp.array(dtype=float),
    speculative_distance: float,
    fat_margin: float,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_inv_mass: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    # out:
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    leaf_dirty: wp.array(dtype=int),
    dirty_count: wp.array(dtype=int),
    dirty_list: wp.array(dtype=int),
    changed: wp.array(dtype=int),
    changed_lower: wp.array(dtype=wp.vec3),
    changed_upper: wp.array(dtype=wp.vec3),
):
    """AABBs of the awake bodies, at the step start: an awake body keeps its box while the box it
    sweeps this step fits inside, and otherwise gets that swept box grown by ``fat_margin`` (Box2D's
    enlarged AABBs: a body jittering in place changes no box, so it neither dirties the tree nor
    makes its neighbours find their pairs again). With ``settling`` (at the end of a step): of the
    bodies on the list whose island has just fallen asleep instead, whose velocity is zero now, so
    they get their tight AABB in the step that had them awake (build_awake_list does the same for
    bodies the host takes out). A body at rest keeps that AABB (or the one a rebuild gave it): it
    cannot move without waking, or without the host marking the tree for a rebuild (teleports,
    creation, destruction)."""
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        if awake_dynamic(i, body_inv_mass, body_awake, body_shape_type) == (settling != 0):
            continue
        lo, hi = swept_aabb(i, dt[0], speculative_distance, body_position, body_rotation, body_linear_velocity,
                            body_angular_velocity, body_shape_type, body_shape_params)
        if settling == 0:
            if box_fits(lo, hi, aabb_lower[i], aabb_upper[i], fat_margin):
                continue
            lo = lo - wp.vec3(fat_margin)
            hi = hi + wp.vec3(fat_margin)
        store_aabb(i, lo, hi, aabb_lower, aabb_upper, leaf_dirty, dirty_count, dirty_list, changed, changed_lower,
                   changed_upper)


@wp.func
def box_inside(lo: wp.vec3, hi: wp.vec3, outer_lo: wp.vec3, outer_hi: wp.vec3):
    return outer_lo[0] <= lo[0] and outer_lo[1] <= lo[1] and outer_lo[2] <= lo[2] and \
        hi[0] <= outer_hi[0] and hi[1] <= outer_hi[1] and hi[2] <= outer_hi[2]


@wp.func
def box_fits(lo: wp.vec3, hi: wp.vec3, stored_lo: wp.vec3, stored_hi: wp.vec3, fat_margin: float):
    """The stored box still serves a body that sweeps [lo, hi]: it holds that box and reaches at
    most two margins past it (a body that slowed down does not keep the box of its fast steps)."""
    m = wp.vec3(2.0 * fat_margin)
    return box_inside(lo, hi, stored_lo, stored_hi) and box_inside(stored_lo, stored_hi, lo - m, hi + m)


@wp.func
def note_change(i: int, aw: int, changed: wp.array(dtype=int), changed_lower: wp.array(dtype=wp.vec3),
                changed_upper: wp.array(dtype=wp.vec3), aabb_lower: wp.array(dtype=wp.vec3),
                aabb_upper: wp.array(dtype=wp.vec3), row_awake: wp.array(dtype=int), requery: wp.array(dtype=int),
                change_count: wp.array(dtype=int), change_list: wp.array(dtype=int)):
    """Body i (awake now: aw = 1) goes on the change list if its box or awake state changed."""
    if changed[i] != 0 or aw != row_awake[i]:
        if changed[i] == 0:  # only the awake state changed: the box it has is where it is
            changed_lower[i] = aabb_lower[i]
            changed_upper[i] = aabb_upper[i]
        change_list[wp.atomic_add(change_count, 0, 1)] = i
        requery[i] = aw
        changed[i] = 0
        row_awake[i] = aw


@wp.kernel
def collect_changes(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    prev_awake_count: wp.array(dtype=int),
    prev_awake_list: wp.array(dtype=int),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    body_shape_type: wp.array(dtype=int),
    # out:
    changed: wp.array(dtype=int),
    changed_lower: wp.array(dtype=wp.vec3),
    changed_upper: wp.array(dtype=wp.vec3),
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    row_awake: wp.array(dtype=int),
    row_count: wp.array(dtype=int),
    requery: wp.array(dtype=int),
    change_count: wp.array(dtype=int),
    change_list: wp.array(dtype=int),
):
    """The bodies whose box or awake state changed since the rows were last updated (their own
    rows and their neighbours' are found again). Only bodies on this step's awake list or last
    step's can have changed on the device (settling boxes are last step's awake bodies; the host's
    changes rebuild the list and find every row again); those no longer awake lose their rows."""
    for k in range(block_begin(wp.tid(), awake_count[0], stride), block_end(wp.tid(), awake_count[0], stride)):
        note_change(awake_list[k], 1, changed, changed_lower, changed_upper, aabb_lower, aabb_upper, row_awake,
                    requery, change_count, change_list)
    n = prev_awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = prev_awake_list[k]
        if awake_dynamic(i, body_inv_mass, body_awake, body_shape_type):
            continue  # on this step's list too
        row_count[i] = 0
        note_change(i, 0, changed, changed_lower, changed_upper, aabb_lower, aabb_upper, row_awake, requery,
                    change_count, change_list)


@wp.kernel
def mark_neighbours(
    # in:
    stride: int,
    bvh: wp.uint64,
    num_worlds: int,
    body_world: wp.array(dtype=wp.int32),
    awake_count: wp.array(dtype=int),
    change_count: wp.array(dtype=int),
    change_list: wp.array(dtype=int),
    changed_lower: wp.array(dtype=wp.vec3),
    changed_upper: wp.array(dtype=wp.vec3),
    leaf_dirty: wp.array(dtype=int),
    dirty_count: wp.array(dtype=int),
    dirty_list: wp.array(dtype=int),
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    # out:
    requery: wp.array(dtype=int),
    requery_all: wp.array(dtype=int),
):
    """Each changed body's neighbours (boxes overlapping any box it had since the rows were last
    updated: where it was when they paired with it, and where it is) find their rows again. When
    more than half the awake bodies changed, every row is found again instead (one query each,
    not two for most)."""
    nc = change_count[0]
    if requery_all[0] != 0:
        return
    if 2 * nc > awake_count[0]:
        if wp.tid() == 0:
            requery_all[0] = 1
        return
    nd = dirty_count[0]
    for k in range(block_begin(wp.tid(), nc, stride), block_end(wp.tid(), nc, stride)):
        c = change_list[k]
        lo = changed_lower[c]
        hi = changed_upper[c]
        if body_world[c] < 0:
            requery_all[0] = 1  # (a shared body has neighbours in every world)
            continue
        root = query_root(bvh, num_worlds, body_world[c], 0)  # its neighbours are of its world
        if root != -2:
            query = wp.bvh_query_aabb(bvh, lo, hi, root)
            j = int(0)
            while wp.bvh_query_next(query, j):
                if leaf_dirty[j] == 0:
                    requery[j] = 1
        for m in range(nd):
            j = dirty_list[m]
            if aabbs_overlap(lo, hi, aabb_lower[j], aabb_upper[j]):
                requery[j] = 1


@wp.kernel
def check_refit(
    # in:
    dirty_count: wp.array(dtype=int),
    refit_threshold: int,
    # out:
    refit_needed: wp.array(dtype=int),
):
    refit_needed[0] = wp.where(dirty_count[0] > refit_threshold, 1, 0)


@wp.kernel
def clear_dirty_leaves(
    # in:
    stride: int,
    dirty_count: wp.array(dtype=int),
    dirty_list: wp.array(dtype=int),
    # out:
    leaf_dirty: wp.array(dtype=int),
):
    """After a refit, every leaf holds its body's box again."""
    n = dirty_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        leaf_dirty[dirty_list[k]] = 0


@wp.kernel
def end_refit(
    # out:
    dirty_count: wp.array(dtype=int),
    refit_count: wp.array(dtype=int),
):
    dirty_count[0] = 0
    refit_count[0] = refit_count[0] + 1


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
def pair_wanted(i: int, j: int, body_inv_mass: wp.array(dtype=float), body_awake: wp.array(dtype=int),
                num_worlds: int, body_world_rank: wp.array(dtype=wp.int32)):
    # the owner i is awake and dynamic; j must be static, asleep, or an awake dynamic of higher slot
    # (many worlds: of higher rank in its world, which other worlds' slots do not change, so a
    # world's pairs are owned, and their manifolds computed, from the same side in any company)
    if j == i:
        return False
    if body_inv_mass[j] == 0.0 or body_awake[j] == 0:
        return True
    if num_worlds > 1:
        return body_world_rank[j] > body_world_rank[i]
    return j > i


@wp.func
def filters_interact(i: int, j: int, body_collision_group: wp.array(dtype=int),
                     body_collision_mask: wp.array(dtype=int)):
    """Bullet's collision filter: a pair is kept when (group_i & mask_j) and (group_j & mask_i)."""
    return (body_collision_group[i] & body_collision_mask[j]) != 0 and \
        (body_collision_group[j] & body_collision_mask[i]) != 0


@wp.func
def linked(i: int, j: int, linked_counts: wp.array(dtype=int), linked_keys: wp.array(dtype=wp.int64),
           capacity: int):
    """Whether a joint links i and j with their collisions off (keys min·capacity + max, sorted;
    the count on the device, so adding a joint re-captures nothing)."""
    linked_count = linked_counts[0]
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


@wp.func
def add_candidate(i: int, j: int, c: int, base: int, row_capacity: int,
                  body_inv_mass: wp.array(dtype=float), body_awake: wp.array(dtype=int),
                  body_shape_type: wp.array(dtype=int), body_collision_group: wp.array(dtype=int),
                  body_collision_mask: wp.array(dtype=int), linked_count: wp.array(dtype=int),
                  linked_keys: wp.array(dtype=wp.int64), body_world: wp.array(dtype=wp.int32),
                  num_worlds: int, body_world_rank: wp.array(dtype=wp.int32), row_pairs: wp.array(dtype=int)):
    """Puts j in owner i's row when i owns the pair and the filters let it be; returns the new
    count (which may pass row_capacity: the host then grows the rows and re-runs the step)."""
    if not pair_wanted(i, j, body_inv_mass, body_awake, num_worlds, body_world_rank) or body_shape_type[j] == SHAPE_NONE:
        return c
    if not filters_interact(i, j, body_collision_group, body_collision_mask):
        return c
    if linked(i, j, linked_count, linked_keys, body_inv_mass.shape[0]):
        return c
    if not same_world(i, j, body_world):
        return c
    if c < row_capacity:
        row_pairs[base + c] = j
    return c + 1


@wp.func
def aabbs_overlap(lo_a: wp.vec3, hi_a: wp.vec3, lo_b: wp.vec3, hi_b: wp.vec3):
    return lo_a[0] <= hi_b[0] and lo_b[0] <= hi_a[0] and lo_a[1] <= hi_b[1] and lo_b[1] <= hi_a[1] and \
        lo_a[2] <= hi_b[2] and lo_b[2] <= hi_a[2]


@wp.kernel
def world_groups(
    # in:
    num_worlds: int,
    body_world: wp.array(dtype=wp.int32),
    # out:
    leaf_group: wp.array(dtype=wp.int32),
):
    """The tree's group of each leaf: its body's world, num_worlds for a shared static body."""
    i = wp.tid()
    w = body_world[i]
    leaf_group[i] = wp.where(w < 0, num_worlds, w)


@wp.func
def same_world(i: int, j: int, body_world: wp.array(dtype=wp.int32)):
    """Bodies of two worlds never pair; a shared static body (world < 0) pairs with every world."""
    wi = body_world[i]
    wj = body_world[j]
    return wi == wj or wi < 0 or wj < 0


@wp.func
def query_root(bvh: wp.uint64, num_worlds: int, world: int, walk: int):
    """The tree node walk ``walk`` (0, 1) of a body of ``world`` starts from: with one world the
    whole tree, then nothing; with many, its world's subtree, then the shared bodies' (-2: none)."""
    if num_worlds <= 1:
        return wp.where(walk == 0, -1, -2)
    root = wp.bvh_get_group_root(bvh, wp.where(walk == 0, world, num_worlds))
    return wp.where(root < 0, -2, root)  # (-1 would be the whole tree: a group with no leaf has no root)


@wp.kernel
def find_pairs(
    # in:
    stride: int,
    bvh: wp.uint64,
    num_worlds: int,
    row_capacity: int,
    requery_all: wp.array(dtype=int),
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    leaf_dirty: wp.array(dtype=int),
    dirty_count: wp.array(dtype=int),
    dirty_list: wp.array(dtype=int),
    aabb_lower: wp.array(dtype=wp.vec3),
    aabb_upper: wp.array(dtype=wp.vec3),
    plane_count: wp.array(dtype=int),
    plane_slots: wp.array(dtype=int),
    linked_count: wp.array(dtype=int),
    linked_keys: wp.array(dtype=wp.int64),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    body_inv_mass: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    body_collision_group: wp.array(dtype=int),
    body_collision_mask: wp.array(dtype=int),
    body_world: wp.array(dtype=wp.int32),
    body_world_rank: wp.array(dtype=wp.int32),
    # out:
    requery: wp.array(dtype=int),
    row_pairs: wp.array(dtype=int),
    row_count: wp.array(dtype=int),
    row_overflow: wp.array(dtype=int),
):
    """Row of each awake body that must find its pairs again (``requery``, or all of them): clean
    leaves from the tree, dirty ones from the dirty list, then the planes; sorted by partner, so
    the pair order does not depend on the traversal. The other rows stay as they are: nothing
    that made them changed."""
    na = awake_count[0]
    nd = dirty_count[0]
    every = requery_all[0] != 0
    for k in range(block_begin(wp.tid(), na, stride), block_end(wp.tid(), na, stride)):
        i = awake_list[k]
        if not every and requery[i] == 0:
            continue
        requery[i] = 0
        lo = aabb_lower[i]
        hi = aabb_upper[i]
        base = i * row_capacity
        c = int(0)
        for walk in range(2):  # its world's leaves, then the shared ones (one walk of all: one world)
            root = query_root(bvh, num_worlds, body_world[i], walk)
            if root == -2:
                continue
            query = wp.bvh_query_aabb(bvh, lo, hi, root)
            j = int(0)
            while wp.bvh_query_next(query, j):
                if leaf_dirty[j] != 0:
                    continue  # its leaf is stale: the dirty list has it
                c = add_candidate(i, j, c, base, row_capacity, body_inv_mass, body_awake, body_shape_type,
                                  body_collision_group, body_collision_mask, linked_count, linked_keys, body_world,
                                  num_worlds, body_world_rank, row_pairs)
        for m in range(nd):
            j = dirty_list[m]
            if aabbs_overlap(lo, hi, aabb_lower[j], aabb_upper[j]):
                c = add_candidate(i, j, c, base, row_capacity, body_inv_mass, body_awake, body_shape_type,
                                  body_collision_group, body_collision_mask, linked_count, linked_keys, body_world,
                                  num_worlds, body_world_rank, row_pairs)
        for m in range(plane_count[0]):
            j = plane_slots[m]
            if aabb_plane_distance(lo, hi, body_position[j], body_rotation[j], body_shape_params[j]) < 0.0:
                c = add_candidate(i, j, c, base, row_capacity, body_inv_mass, body_awake, body_shape_type,
                                  body_collision_group, body_collision_mask, linked_count, linked_keys, body_world,
                                  num_worlds, body_world_rank, row_pairs)
        if c > row_capacity:
            wp.atomic_max(row_overflow, 0, c)
            c = row_capacity
        # insertion sort by partner slot (rows are short)
        for a in range(1, c):
            pj = row_pairs[base + a]
            q = a - 1
            while q >= 0 and row_pairs[base + q] > pj:
                row_pairs[base + q + 1] = row_pairs[base + q]
                q -= 1
            row_pairs[base + q + 1] = pj
        row_count[i] = c


@wp.func
def publish_pair_count(row_offset: wp.array(dtype=int), row_sizes: wp.array(dtype=int), pair_capacity: int,
                       requery_all: wp.array(dtype=int), pair_count: wp.array(dtype=int),
                       pair_overflow: wp.array(dtype=int)):
    """The list's length from the scan of the rows' sizes (capped at the capacity, the need past it
    recorded for the host to grow), and the rows all found."""
    nb = row_sizes.shape[0]
    total = row_offset[nb - 1] + row_sizes[nb - 1]
    pair_count[0] = wp.min(total, pair_capacity)
    if total > pair_capacity:
        pair_overflow[0] = total
    requery_all[0] = 0


@wp.kernel
def compact_pairs(
    # in:
    stride: int,
    row_capacity: int,
    pair_capacity: int,
    dt: wp.array(dtype=float),
    speculative_distance: float,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    row_pairs: wp.array(dtype=int),
    row_count: wp.array(dtype=int),
    row_offset: wp.array(dtype=int),
    # bodies:
    body_linear_velocity: wp.array(dtype=wp.vec3),
    # out:
    requery_all: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    pair_children: wp.array(dtype=wp.vec2i),
    pair_margin: wp.array(dtype=float),
    pair_count: wp.array(dtype=int),
    pair_overflow: wp.array(dtype=int),
):
    """Rows → dense pairs (ordered by owner), each with its speculative distance for this step
    (what the two bodies can close in it), between the bodies' own shapes (children (0, 0): a world
    without compounds). row_offset is the exclusive scan of row_count over every slot; only awake
    bodies have rows."""
    if wp.tid() == 0:
        publish_pair_count(row_offset, row_count, pair_capacity, requery_all, pair_count, pair_overflow)
    h = dt[0]
    na = awake_count[0]
    for k in range(block_begin(wp.tid(), na, stride), block_end(wp.tid(), na, stride)):
        i = awake_list[k]
        n = row_count[i]
        start = row_offset[i]
        vi = body_linear_velocity[i]
        for c in range(n):
            q = start + c
            if q < pair_capacity:
                j = row_pairs[i * row_capacity + c]
                pairs[q] = wp.vec2i(i, j)
                pair_children[q] = wp.vec2i(0, 0)
                pair_margin[q] = speculative_distance + h * wp.length(vi - body_linear_velocity[j])

@wp.func
def walk_child_pairs(
    i: int, write: int, start: int, end: int, pair_capacity: int, row_capacity: int, h: float,
    speculative_distance: float, row_pairs: wp.array(dtype=int), row_count: wp.array(dtype=int),
    body_position: wp.array(dtype=wp.vec3), body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3), body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4), hulls: HullArrays, pairs: wp.array(dtype=wp.vec2i),
    pair_children: wp.array(dtype=wp.vec2i), pair_margin: wp.array(dtype=float),
):
    """The pairs of children in slot i's row, in order: two plain shapes are 1 pair; otherwise the
    children that may come within the pair's margin (speculative distance + the step's relative
    motion) at the step's start: a compound's children whose boxes meet its partner's children's
    (children_may_touch), a triangle mesh's triangles its BVH finds in each child's grown box.
    Returns how many; with ``write`` also puts them at start.. (below ``end`` and the capacity).
    count_child_pairs and compact_child_pairs both walk a row through here, so they agree."""
    q = start
    ti = body_shape_type[i]
    pi = body_shape_params[i]
    xi = body_position[i]
    qi = body_rotation[i]
    vi = body_linear_velocity[i]
    ni = body_child_count(hulls, ti, pi)
    for c in range(row_count[i]):
        j = row_pairs[i * row_capacity + c]
        margin = speculative_distance + h * wp.length(vi - body_linear_velocity[j])
        tj = body_shape_type[j]
        if tj == SHAPE_MESH:  # (the owner is dynamic: never a mesh)
            for ca in range(ni):
                lo, hi = child_world_box(hulls, ti, pi, xi, qi, ca, margin)
                bvh, mlo, mhi = mesh_box(hulls, body_shape_params[j], body_position[j], body_rotation[j], lo, hi)
                query = wp.mesh_query_aabb(bvh, mlo, mhi)
                t = int(0)
                while wp.mesh_query_aabb_next(query, t):
                    if write != 0 and q < pair_capacity and q < end:
                        pairs[q] = wp.vec2i(i, j)
                        pair_children[q] = wp.vec2i(ca, t)
                        pair_margin[q] = margin
                    q += 1
        else:
            nj = body_child_count(hulls, tj, body_shape_params[j])
            for ca in range(ni):
                for cb in range(nj):
                    if ni * nj == 1 or children_may_touch(hulls, ti, pi, xi, qi, ca, tj, body_shape_params[j],
                                                          body_position[j], body_rotation[j], cb, margin):
                        if write != 0 and q < pair_capacity and q < end:
                            pairs[q] = wp.vec2i(i, j)
                            pair_children[q] = wp.vec2i(ca, cb)
                            pair_margin[q] = margin
                        q += 1
    return q - start


@wp.kernel
def count_child_pairs(
    # in:
    stride: int,
    row_capacity: int,
    dt: wp.array(dtype=float),
    speculative_distance: float,
    row_pairs: wp.array(dtype=int),
    row_count: wp.array(dtype=int),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    hulls: HullArrays,
    pairs: wp.array(dtype=wp.vec2i),  # (compact_child_pairs' outputs: walk_child_pairs does not write them here)
    pair_children: wp.array(dtype=wp.vec2i),
    pair_margin: wp.array(dtype=float),
    # out:
    row_child_pairs: wp.array(dtype=int),
):
    """Where a world has compounds: how many pairs of children each slot's row makes
    (walk_child_pairs; 0 for a slot without a row), which the scan turns into the rows' places in
    the pair list."""
    h = dt[0]
    for i in range(block_begin(wp.tid(), row_count.shape[0], stride), block_end(wp.tid(), row_count.shape[0], stride)):
        total = int(0)
        if row_count[i] > 0:
            total = walk_child_pairs(i, 0, 0, 0, 0, row_capacity, h, speculative_distance, row_pairs, row_count,
                                     body_position, body_rotation, body_linear_velocity, body_shape_type,
                                     body_shape_params, hulls, pairs, pair_children, pair_margin)
        row_child_pairs[i] = total


@wp.kernel
def compact_child_pairs(
    # in:
    stride: int,
    row_capacity: int,
    pair_capacity: int,
    dt: wp.array(dtype=float),
    speculative_distance: float,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    row_pairs: wp.array(dtype=int),
    row_count: wp.array(dtype=int),
    row_child_pairs: wp.array(dtype=int),
    row_offset: wp.array(dtype=int),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    hulls: HullArrays,
    # out:
    requery_all: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    pair_children: wp.array(dtype=wp.vec2i),
    pair_margin: wp.array(dtype=float),
    pair_count: wp.array(dtype=int),
    pair_overflow: wp.array(dtype=int),
):
    """compact_pairs where a world has compounds: each body pair becomes one pair per pair of
    children (a's child, b's child; Bullet's compound algorithm gives each its own manifold), in
    row order, children in order (walk_child_pairs, as count_child_pairs counted them). row_offset
    is the exclusive scan of row_child_pairs."""
    if wp.tid() == 0:
        publish_pair_count(row_offset, row_child_pairs, pair_capacity, requery_all, pair_count, pair_overflow)
    h = dt[0]
    na = awake_count[0]
    for k in range(block_begin(wp.tid(), na, stride), block_end(wp.tid(), na, stride)):
        i = awake_list[k]
        walk_child_pairs(i, 1, row_offset[i], row_offset[i] + row_child_pairs[i], pair_capacity, row_capacity, h,
                         speculative_distance, row_pairs, row_count, body_position, body_rotation,
                         body_linear_velocity, body_shape_type, body_shape_params, hulls, pairs, pair_children,
                         pair_margin)
