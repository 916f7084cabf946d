"""Stack depth, for ``World(solver_substeps="auto")`` (warpbody/substeps.py chooses the substeps).

A body's support depth is the fewest contacts between it and a static body: a box on the ground
is 1, the top of a tower of n boxes n. The deepest over the awake bodies says how tall a stack the
step holds, and a taller stack needs more substeps to stand. Found by relaxing every touching pair
(Bellman–Ford over the contact graph) until nothing changes, inside the captured step.
"""

import warp as wp

from .common import block_begin, block_end

wp.set_module_options({"enable_backward": False})

UNSUPPORTED = wp.constant(1 << 20)  # no chain of contacts to a static body (e.g. falling)


@wp.func
def support_depth(i: int, body_inv_mass: wp.array(dtype=float), depth: wp.array(dtype=int)):
    """0 for a static body, else its entry."""
    if body_inv_mass[i] == 0.0:
        return 0
    return depth[i]


@wp.kernel
def reset_support_depth(
    # in:
    stride: int,
    capacity: int,
    # out:
    depth: wp.array(dtype=int),
):
    """Every slot starts unsupported, each step afresh (the depth carries nothing between steps: a
    sleeping stack that an awake body touches wakes, and its pairs are in this step's list)."""
    for i in range(block_begin(wp.tid(), capacity, stride), block_end(wp.tid(), capacity, stride)):
        depth[i] = UNSUPPORTED


@wp.kernel
def relax_support_depth(
    # in:
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    body_inv_mass: wp.array(dtype=float),
    # out:
    depth: wp.array(dtype=int),
    changed: wp.array(dtype=int),
):
    """One round over the touching pairs: each dynamic body takes one more than its partner's depth
    when that is less than its own."""
    n = pair_count[0]
    for p in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        if manifold_point_count[p] > 0:
            ab = pairs[p]
            da = support_depth(ab[0], body_inv_mass, depth)
            db = support_depth(ab[1], body_inv_mass, depth)
            if body_inv_mass[ab[0]] > 0.0 and db + 1 < da:
                wp.atomic_min(depth, ab[0], db + 1)
                changed[0] = 1
            if body_inv_mass[ab[1]] > 0.0 and da + 1 < db:
                wp.atomic_min(depth, ab[1], da + 1)
                changed[0] = 1


@wp.kernel
def end_depth_round(
    # in:
    max_rounds: int,
    # out:
    rounds: wp.array(dtype=int),
    changed: wp.array(dtype=int),
):
    """Count the round; past max_rounds the walk stops (the deepest then reads at least that)."""
    rounds[0] = rounds[0] + 1
    if rounds[0] >= max_rounds:
        changed[0] = 0


@wp.kernel
def start_depth_rounds(
    # out:
    rounds: wp.array(dtype=int),
    changed: wp.array(dtype=int),
    stack_depth: wp.array(dtype=int),
):
    rounds[0] = 0
    changed[0] = 1
    stack_depth[0] = 0


@wp.kernel
def deepest_support(
    # in:
    stride: int,
    capacity: int,
    body_inv_mass: wp.array(dtype=float),
    depth: wp.array(dtype=int),
    # out:
    stack_depth: wp.array(dtype=int),
):
    """The largest depth among the dynamic bodies that rest on something static."""
    deepest = int(0)
    for i in range(block_begin(wp.tid(), capacity, stride), block_end(wp.tid(), capacity, stride)):
        d = depth[i]
        if body_inv_mass[i] > 0.0 and d < UNSUPPORTED:
            deepest = wp.max(deepest, d)
    if deepest > 0:
        wp.atomic_max(stack_depth, 0, deepest)
