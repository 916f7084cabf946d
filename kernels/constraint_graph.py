"""Constraint graph coloring: constraints of one color share no dynamic body, so a color is solved
in parallel and colors in sequence (Gauss–Seidel across colors, Jacobi-free within one).

Coloring is data-parallel, one round per color, each of a few bidding passes: every uncolored
constraint whose dynamic bodies are still free in this color bids for them with ``atomic_max`` of
a key (pass, scrambled id); a constraint that wins all its bodies takes the color and locks
them. Later passes let the losers try the bodies nobody took, so each color comes close to a
maximal independent set (Luby). Keys grow with every pass, so the body claims never need a reset.
Whatever is left after MAX_COLORS rounds goes to the overflow color, solved by one thread; so does
everything when there are at most SERIAL_LIMIT constraints (a lone awake island), where launching
color by color would cost more than the work.
"""

import warp as wp

from .common import block_begin, block_end

GOLDEN_RATIO_U32 = wp.constant(wp.uint32(0x9E3779B1))  # Knuth's multiplicative hash
MAX_COLORS = wp.constant(32)
OVERFLOW_COLOR = wp.constant(32)  # == MAX_COLORS
BID_PASSES = wp.constant(4)
NO_COLOR = wp.constant(1 << 30)  # constraint slot with nothing to solve; sorts last
MAX_CONSTRAINTS = 1 << 20  # priorities must fit the key's low bits
SERIAL_LIMIT = 32  # this many constraints or fewer: no coloring, all in the overflow color (one world only:
# with many, a world's serial order would depend on where its constraints fall among the others' batches)
BATCH_LANES = wp.constant(16)  # constraints of one color per batch (the contact solver's SIMD width)
# a color's constraints are ordered by size (a contact manifold's points, 0..MAX_SIZE) so that a
# batch's lanes have alike sizes: the solver runs a batch to its largest lane's size
MAX_SIZE = wp.constant(4)
SIZE_BINS = wp.constant(5)  # MAX_SIZE + 1


@wp.func
def scrambled(constraint: int):
    """A bijection of [0, 2^20): pseudo-random but unique priorities. Ordered priorities (by slot)
    make chains where each bid is lost to a lower neighbour and a round colors almost nothing
    (Luby's algorithm needs random priorities)."""
    x = wp.uint32(constraint) * GOLDEN_RATIO_U32
    x = x & wp.uint32(0xFFFFF)
    x = x ^ (x >> wp.uint32(10))
    return int(x)


@wp.func
def bid_key(bid_pass: int, constraint: int):
    """Later passes outbid earlier ones; within a pass the scrambled id decides (unique)."""
    return (wp.int64(bid_pass) << wp.int64(20)) | wp.int64(0xFFFFF - scrambled(constraint))


@wp.func
def world_bid_key(bid_pass: int, constraint: int, ab: wp.vec2i, num_worlds: int,
                  body_world: wp.array(dtype=wp.int32), body_world_rank: wp.array(dtype=wp.int32)):
    """``bid_key``, but with many worlds the priority comes from the pair's bodies' ranks within
    their world (``world_rank``, which other worlds do not change: a shared body's are offset), the
    constraint id breaking ties: a world is colored as it would be in any company, so it steps as
    it would. The ranks go in ordered (a pair's owner may be either body)."""
    if num_worlds <= 1:
        return bid_key(bid_pass, constraint)
    ra = body_world_rank[ab[0]] + wp.where(body_world[ab[0]] < 0, 0x40000, 0)
    rb = body_world_rank[ab[1]] + wp.where(body_world[ab[1]] < 0, 0x40000, 0)
    h = scrambled(wp.min(ra, rb) * 92821 + wp.max(ra, rb))
    return (wp.int64(bid_pass) << wp.int64(52)) | (wp.int64(0xFFFFF - h) << wp.int64(31)) | \
        wp.int64(0x7FFFFFFF - constraint)


@wp.func
def body_free(i: int, dynamic: bool, round_: int, body_colors: wp.array(dtype=int)):
    return (not dynamic) or (body_colors[i] & (1 << round_)) == 0


@wp.kernel
def reset_coloring(
    # in:
    stride: int,
    constraint_count: wp.array(dtype=int),
    constraint_bodies: wp.array(dtype=wp.vec2i),
    constraint_active: wp.array(dtype=int),
    # out:
    constraint_color: wp.array(dtype=int),
    body_colors: wp.array(dtype=int),
    graph_state: wp.array(dtype=int),
):
    """graph_state: [0] round (= color), [1] uncolored count, [2] colors used, [3] bid pass,
    [4] active constraints."""
    for c in range(block_begin(wp.tid(), constraint_count[0], stride), block_end(wp.tid(), constraint_count[0], stride)):
        ab = constraint_bodies[c]
        body_colors[ab[0]] = 0
        body_colors[ab[1]] = 0
        if constraint_active[c] != 0:
            constraint_color[c] = -1
            wp.atomic_add(graph_state, 1, 1)
            wp.atomic_add(graph_state, 4, 1)
        else:
            constraint_color[c] = NO_COLOR


@wp.kernel
def keep_previous_colors(
    # in:
    stride: int,
    serial_limit: int,
    constraint_count: wp.array(dtype=int),
    constraint_bodies: wp.array(dtype=wp.vec2i),
    constraint_previous: wp.array(dtype=int),
    prev_color: wp.array(dtype=int),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    # out:
    constraint_color: wp.array(dtype=int),
    body_colors: wp.array(dtype=int),
    color_count: wp.array(dtype=int),
    graph_state: wp.array(dtype=int),
):
    """A constraint that existed last step keeps its color (as Box2D's persistent graph): last
    step's constraints of one color shared no dynamic body, so neither do any of them now, and the
    rounds only color the new ones (a slot holds one body within a step's history: freed slots
    are reused only after a step). Not when the step is solved serially."""
    if graph_state[4] <= serial_limit:
        return
    for c in range(block_begin(wp.tid(), constraint_count[0], stride), block_end(wp.tid(), constraint_count[0], stride)):
        if constraint_color[c] != -1:
            continue
        ab = constraint_bodies[c]
        q = constraint_previous[c]
        if q < 0:
            continue
        col = prev_color[q]
        if col < 0 or col >= MAX_COLORS:
            continue
        constraint_color[c] = col
        bit = 1 << col
        if body_inv_mass[ab[0]] > 0.0:
            wp.atomic_or(body_colors, ab[0], bit)
        if body_inv_mass[ab[1]] > 0.0:
            wp.atomic_or(body_colors, ab[1], bit)
        wp.atomic_add(color_count, col, 1)
        wp.atomic_max(graph_state, 2, col + 1)
        wp.atomic_sub(graph_state, 1, 1)


@wp.kernel
def reset_color_bins(
    # out:
    color_count: wp.array(dtype=int),
    size_count: wp.array(dtype=int),
):
    """Launched over the size bins, (OVERFLOW_COLOR + 1) · SIZE_BINS: more than the colors."""
    k = wp.tid()
    if k <= OVERFLOW_COLOR:
        color_count[k] = 0
    if k < OVERFLOW_COLOR * SIZE_BINS:
        size_count[k] = 0


@wp.kernel
def reset_claims(
    # in:
    stride: int,
    graph_state: wp.array(dtype=int),
    # out:
    body_claim: wp.array(dtype=wp.int64),
):
    """Before the first round only (it runs inside the rounds loop, so a step that colors
    nothing never walks the bodies)."""
    if graph_state[0] != 0:
        return
    n = body_claim.shape[0]
    for i in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        body_claim[i] = wp.int64(-1)


@wp.kernel
def bid_for_bodies(
    # in:
    stride: int,
    constraint_count: wp.array(dtype=int),
    constraint_bodies: wp.array(dtype=wp.vec2i),
    constraint_color: wp.array(dtype=int),
    graph_state: wp.array(dtype=int),
    num_worlds: int,
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_colors: wp.array(dtype=int),
    body_world: wp.array(dtype=wp.int32),
    body_world_rank: wp.array(dtype=wp.int32),
    # out:
    body_claim: wp.array(dtype=wp.int64),
):
    r = graph_state[0]
    for c in range(block_begin(wp.tid(), constraint_count[0], stride), block_end(wp.tid(), constraint_count[0], stride)):
        if constraint_color[c] != -1:
            continue
        ab = constraint_bodies[c]
        a_dyn = body_inv_mass[ab[0]] > 0.0
        b_dyn = body_inv_mass[ab[1]] > 0.0
        if not (body_free(ab[0], a_dyn, r, body_colors) and body_free(ab[1], b_dyn, r, body_colors)):
            continue
        key = world_bid_key(graph_state[3], c, ab, num_worlds, body_world, body_world_rank)
        if a_dyn:
            wp.atomic_max(body_claim, ab[0], key)
        if b_dyn:
            wp.atomic_max(body_claim, ab[1], key)


@wp.kernel
def take_colors(
    # in:
    stride: int,
    constraint_count: wp.array(dtype=int),
    constraint_bodies: wp.array(dtype=wp.vec2i),
    num_worlds: int,
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_claim: wp.array(dtype=wp.int64),
    body_world: wp.array(dtype=wp.int32),
    body_world_rank: wp.array(dtype=wp.int32),
    # out:
    body_colors: wp.array(dtype=int),
    constraint_color: wp.array(dtype=int),
    color_count: wp.array(dtype=int),
    graph_state: wp.array(dtype=int),
):
    r = graph_state[0]
    for c in range(block_begin(wp.tid(), constraint_count[0], stride), block_end(wp.tid(), constraint_count[0], stride)):
        if constraint_color[c] != -1:
            continue
        ab = constraint_bodies[c]
        a_dyn = body_inv_mass[ab[0]] > 0.0
        b_dyn = body_inv_mass[ab[1]] > 0.0
        key = world_bid_key(graph_state[3], c, ab, num_worlds, body_world, body_world_rank)
        won = True
        if a_dyn and body_claim[ab[0]] != key:
            won = False
        if b_dyn and body_claim[ab[1]] != key:
            won = False
        if won:
            if a_dyn:
                wp.atomic_or(body_colors, ab[0], 1 << r)
            if b_dyn:
                wp.atomic_or(body_colors, ab[1], 1 << r)
            constraint_color[c] = r
            wp.atomic_add(color_count, r, 1)
            wp.atomic_max(graph_state, 2, r + 1)
            wp.atomic_sub(graph_state, 1, 1)


@wp.kernel
def next_bid_pass(
    # out:
    graph_state: wp.array(dtype=int),
):
    graph_state[3] = graph_state[3] + 1


@wp.kernel
def next_round(
    # out:
    graph_state: wp.array(dtype=int),
    loop_condition: wp.array(dtype=int),
):
    graph_state[0] = graph_state[0] + 1
    go = 0
    if graph_state[1] > 0 and graph_state[0] < MAX_COLORS:
        go = 1
    loop_condition[0] = go


@wp.kernel
def assign_overflow(
    # in:
    stride: int,
    constraint_count: wp.array(dtype=int),
    # out:
    constraint_color: wp.array(dtype=int),
    color_count: wp.array(dtype=int),
):
    for c in range(block_begin(wp.tid(), constraint_count[0], stride), block_end(wp.tid(), constraint_count[0], stride)):
        if constraint_color[c] == -1:
            constraint_color[c] = OVERFLOW_COLOR
            wp.atomic_add(color_count, OVERFLOW_COLOR, 1)


@wp.func
def size_bin(col: int, size: int):
    """The (color, size) bin of a constraint: larger first within a color."""
    return col * SIZE_BINS + MAX_SIZE - wp.clamp(size, 0, MAX_SIZE)


@wp.kernel
def count_sizes(
    # in:
    stride: int,
    constraint_count: wp.array(dtype=int),
    constraint_color: wp.array(dtype=int),
    constraint_size: wp.array(dtype=int),
    # out:
    size_count: wp.array(dtype=int),
):
    """Constraints per (color, size) bin; the overflow color is not split (its lanes' order decides
    its serial passes)."""
    for c in range(block_begin(wp.tid(), constraint_count[0], stride), block_end(wp.tid(), constraint_count[0], stride)):
        col = constraint_color[c]
        if col < OVERFLOW_COLOR:
            wp.atomic_add(size_count, size_bin(col, constraint_size[c]), 1)


@wp.kernel
def scatter_by_color(
    # in:
    stride: int,
    constraint_count: wp.array(dtype=int),
    constraint_color: wp.array(dtype=int),
    constraint_size: wp.array(dtype=int),
    color_start: wp.array(dtype=int),
    batch_start: wp.array(dtype=int),
    size_start: wp.array(dtype=int),
    # out:
    size_cursor: wp.array(dtype=int),
    color_order: wp.array(dtype=int),
    batch_constraint: wp.array(dtype=int),
    prev_color: wp.array(dtype=int),
):
    """Counting sort by color and, within a color, by size (largest first), each color cut into
    batches of BATCH_LANES. The order inside a color does not change the result: its constraints
    share no dynamic body, so solving them in any order (or side by side) gives the same numbers.
    The overflow color's constraints are placed by place_overflow, in constraint order. Also keeps
    each pair slot's color for the next step's keep_previous_colors (which has read this step's
    already)."""
    for c in range(block_begin(wp.tid(), constraint_count[0], stride), block_end(wp.tid(), constraint_count[0], stride)):
        col = constraint_color[c]
        prev_color[c] = col
        if col >= OVERFLOW_COLOR:
            continue
        bin = size_bin(col, constraint_size[c])
        r = size_start[bin] + wp.atomic_add(size_cursor, bin, 1)
        color_order[color_start[col] + r] = c
        batch_constraint[(batch_start[col] + r // BATCH_LANES) * BATCH_LANES + r % BATCH_LANES] = c


@wp.kernel
def mark_overflow(
    # in:
    stride: int,
    constraint_count: wp.array(dtype=int),
    constraint_color: wp.array(dtype=int),
    # out:
    overflow_flag: wp.array(dtype=int),
):
    """1 for each constraint of the overflow color, 0 for every other slot (to be scanned)."""
    n = overflow_flag.shape[0]
    for c in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        overflow_flag[c] = wp.where(c < constraint_count[0] and constraint_color[c] == OVERFLOW_COLOR, 1, 0)


@wp.kernel
def place_overflow(
    # in:
    stride: int,
    constraint_count: wp.array(dtype=int),
    constraint_color: wp.array(dtype=int),
    overflow_rank: wp.array(dtype=int),
    color_start: wp.array(dtype=int),
    batch_start: wp.array(dtype=int),
    # out:
    color_order: wp.array(dtype=int),
    batch_constraint: wp.array(dtype=int),
):
    """The overflow color's constraints in constraint order, each at its rank among them (the
    exclusive scan of mark_overflow): their serial passes (and pack_overflow) depend on the order,
    so it is not an atomic cursor's, which varies from run to run on CUDA."""
    for c in range(block_begin(wp.tid(), constraint_count[0], stride), block_end(wp.tid(), constraint_count[0], stride)):
        if constraint_color[c] == OVERFLOW_COLOR:
            r = overflow_rank[c]
            color_order[color_start[OVERFLOW_COLOR] + r] = c
            batch_constraint[(batch_start[OVERFLOW_COLOR] + r // BATCH_LANES) * BATCH_LANES + r % BATCH_LANES] = c


PACK_LIMIT = wp.constant(64)  # overflow constraints packed into conflict-free batches (a quadratic walk) up to this


@wp.kernel
def pack_overflow(
    # in:
    color_start: wp.array(dtype=int),
    color_count: wp.array(dtype=int),
    batch_start: wp.array(dtype=int),
    color_order: wp.array(dtype=int),
    constraint_bodies: wp.array(dtype=wp.vec2i),
    body_inv_mass: wp.array(dtype=float),
    # out:
    batch_constraint: wp.array(dtype=int),
):
    """One thread: the overflow color's constraints, in order, each into the first of its batches
    whose lanes share no dynamic body with it (else the first with a free lane), so that a batch
    runs its lanes in one pass where it can (a tower's chain of contacts took two passes a batch in
    constraint order: every other lane shares a box). Past PACK_LIMIT the constraint order stays."""
    n = color_count[OVERFLOW_COLOR]
    if n > PACK_LIMIT:
        return
    first = batch_start[OVERFLOW_COLOR]
    batches = batch_start[OVERFLOW_COLOR + 1] - first
    for i in range(batches * BATCH_LANES):
        batch_constraint[first * BATCH_LANES + i] = -1
    for i in range(n):
        c = color_order[color_start[OVERFLOW_COLOR] + i]
        ab = constraint_bodies[c]
        dyn_a = body_inv_mass[ab[0]] > 0.0
        dyn_b = body_inv_mass[ab[1]] > 0.0
        slot = int(-1)
        spare = int(-1)
        for bt in range(batches):
            if slot < 0:
                free = int(-1)
                clash = bool(False)
                for lane in range(BATCH_LANES):
                    o = batch_constraint[(first + bt) * BATCH_LANES + lane]
                    if o < 0:
                        if free < 0:
                            free = lane
                    else:
                        ob = constraint_bodies[o]
                        if (dyn_a and (ab[0] == ob[0] or ab[0] == ob[1])) or (
                                dyn_b and (ab[1] == ob[0] or ab[1] == ob[1])):
                            clash = True
                if free >= 0:
                    if not clash:
                        slot = (first + bt) * BATCH_LANES + free
                    elif spare < 0:
                        spare = (first + bt) * BATCH_LANES + free
        if slot < 0:
            slot = spare
        batch_constraint[slot] = c


@wp.kernel
def color_ranges(
    # in:
    color_count: wp.array(dtype=int),
    size_count: wp.array(dtype=int),
    # out:
    color_start: wp.array(dtype=int),
    batch_start: wp.array(dtype=int),
    batch_constraint: wp.array(dtype=int),
    size_start: wp.array(dtype=int),
    size_cursor: wp.array(dtype=int),
):
    """Exclusive prefixes over MAX_COLORS + 1 bins (constraints, and batches of BATCH_LANES, whose
    total ends batch_start), and within each color over its size bins (size_start counts from the
    color's start); the empty lanes of each color's last batch are marked -1. Fixed loops over the
    bins, not a walk of the data."""
    s = int(0)
    nb = int(0)
    for k in range(OVERFLOW_COLOR + 1):
        color_start[k] = s
        batch_start[k] = nb
        n = color_count[k]
        s += n
        full = n // BATCH_LANES
        rest = n - full * BATCH_LANES
        if rest > 0:
            for lane in range(rest, BATCH_LANES):
                batch_constraint[(nb + full) * BATCH_LANES + lane] = -1
            full += 1
        nb += full
        if k < OVERFLOW_COLOR:
            within = int(0)
            for j in range(SIZE_BINS):
                size_start[k * SIZE_BINS + j] = within
                size_cursor[k * SIZE_BINS + j] = 0
                within += size_count[k * SIZE_BINS + j]
    batch_start[OVERFLOW_COLOR + 1] = nb


@wp.kernel
def begin_color_pass(
    # in:
    graph_state: wp.array(dtype=int),
    # out:
    cursor: wp.array(dtype=int),
    loop_condition: wp.array(dtype=int),
):
    cursor[0] = 0
    go = 0
    if graph_state[2] > 0:
        go = 1
    loop_condition[0] = go


@wp.kernel
def next_color(
    # in:
    graph_state: wp.array(dtype=int),
    # out:
    cursor: wp.array(dtype=int),
    loop_condition: wp.array(dtype=int),
):
    c = cursor[0] + 1
    cursor[0] = c
    go = 0
    if c < graph_state[2]:
        go = 1
    loop_condition[0] = go


@wp.kernel
def clear_graph_state(
    # out:
    graph_state: wp.array(dtype=int),
):
    graph_state[wp.tid()] = 0


@wp.kernel
def start_rounds(
    # in:
    serial_limit: int,
    # out:
    graph_state: wp.array(dtype=int),
    loop_condition: wp.array(dtype=int),
):
    graph_state[0] = 0
    go = 0
    # a handful of constraints is solved by one thread in order (the overflow path): exact
    # Gauss–Seidel, and a pass is one launch instead of two per color
    if graph_state[4] > serial_limit and graph_state[1] > 0:
        go = 1
    loop_condition[0] = go
