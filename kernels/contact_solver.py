"""Contact solver: Box2D v3's soft step in 3-D, a batch of LANES manifolds (≤ 4 points each, one
color) per thread, solved side by side in SIMD lanes (see "Wide rows" below).

Per substep: integrate velocities → warm start → solve with soft bias → integrate positions →
relax (solve without bias). After the substeps, restitution, then the impulses are stored so that
the next step warm-starts from them (matched by body pair and feature id).

The separation of a point is tracked through the substeps without re-running the narrowphase: each
point is stored in the local frame of both bodies and the current gap is the normal component of
their distance. Lever arms and effective masses stay those of the step start, as in Box2D.
Accumulated impulses (not increments) are clamped: normal ≥ 0, friction inside the Coulomb disk.
"""

import warp as wp

from .common import block_begin, block_end, cap_speed, rotate_by
from .constraint_graph import BATCH_LANES as LANES
from .constraint_graph import OVERFLOW_COLOR
from .hulls import child_surface

# The solver is the hot loop: O3 and no adjoints (nothing differentiates through it).
wp.set_module_options({"optimization_level": 3, "enable_backward": False})

MAX_POINTS = wp.constant(4)


@wp.func
def soft_coefficients(hertz: float, zeta: float, h: float):
    """(bias rate, mass scale, impulse scale) of a soft constraint, as Box2D's b2MakeSoft."""
    if hertz == 0.0:
        return wp.vec3(0.0, 1.0, 0.0)
    omega = 2.0 * wp.pi * hertz
    a1 = 2.0 * zeta + h * omega
    if a1 <= 0.0:  # undamped at h = 0: no bias (Box2D's rate ω / (2ζ + hω) has no limit there)
        return wp.vec3(0.0, 0.0, 1.0)
    a2 = h * omega * a1
    a3 = 1.0 / (1.0 + a2)
    return wp.vec3(omega / a1, a2 * a3, a3)


@wp.func
def tangent_basis(n: wp.vec3):
    """A deterministic unit tangent for normal n (so friction warm starting sees the same axes)."""
    t = wp.vec3(0.0)
    if wp.abs(n[0]) >= 0.57735:
        t = wp.vec3(n[1], -n[0], 0.0)
    else:
        t = wp.vec3(0.0, n[2], -n[1])
    return wp.normalize(t)


ANCHOR_SLACK = wp.constant(0.02)  # m: how far past a body's own point the midpoint may lie (lever_arms)
DEEP_ANCHOR_SLACK = wp.constant(0.25)  # m: the same for overlapping points
MATCH_DISTANCE = wp.constant(0.05)  # m: how far a point may move and still warm-start


@wp.func
def lever_arms(pa: wp.vec3, pb: wp.vec3, xa: wp.vec3, xb: wp.vec3, n: wp.vec3):
    """A point's lever arms from the body centres: to the midpoint of its two surface points (Box2D),
    unless the midpoint lies farther from a centre than that body's own point by more than
    ANCHOR_SLACK (points apart: a fast body's speculative point metres away) or DEEP_ANCHOR_SLACK
    (points overlapping: a body deep inside a huge one): then each body's own point. A midpoint
    lever arm holds half the gap: the friction of a 1000 m/s impact turned into spin about a point
    metres away, and a body deep inside a huge one got a lever arm of the huge one's size (5e14 m),
    whose angular rows overflowed float32. But own points make a couple of the friction impulse
    across an overlap: at 2 cm, a box jammed into a chain of hinged links pumped 29 J a second."""
    mid = 0.5 * (pa + pb)
    ra = mid - xa
    rb = mid - xb
    slack = ANCHOR_SLACK
    if wp.dot(pb - pa, n) < 0.0:
        slack = DEEP_ANCHOR_SLACK
    if wp.length(ra) > wp.length(pa - xa) + slack or wp.length(rb) > wp.length(pb - xb) + slack:
        ra = pa - xa
        rb = pb - xb
    return ra, rb


@wp.func
def find_previous_point(
    q: int, same_order: bool, feature: int, local_a: wp.vec3, local_b: wp.vec3,
    prev_point_count: wp.array(dtype=int), prev_feature: wp.array(dtype=int), prev_local_a: wp.array(dtype=wp.vec3),
):
    """Slot of last step's point of pair slot q (the same body pair, -1: none): the same feature id
    nearby, or else the nearest point (in a's frame) within MATCH_DISTANCE, since a face tie can
    swap the reference face between steps and renumber the features. -1 when none."""
    if q < 0:
        return -1
    mine = local_a
    if not same_order:  # last step's pair was (b, a): its "a" points are on b
        mine = local_b
    best = int(-1)
    best_d = float(MATCH_DISTANCE)
    for k in range(prev_point_count[q]):
        s = q * MAX_POINTS + k
        d = wp.length(prev_local_a[s] - mine)
        if d < MATCH_DISTANCE and prev_feature[s] == feature:
            return s
        if d < best_d:
            best_d = d
            best = s
    return best


@wp.kernel
def prepare_contacts(
    # in:
    stride: int,
    dt: wp.array(dtype=float),
    substeps: int,
    contact_hertz: float,
    contact_damping_ratio: float,
    contact_hertz_cap: float,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    pair_children: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    manifold_normal: wp.array(dtype=wp.vec3),
    contact_point_a: wp.array(dtype=wp.vec3),
    contact_point_b: wp.array(dtype=wp.vec3),
    contact_feature: wp.array(dtype=int),
    manifold_previous: wp.array(dtype=int),
    manifold_cached: wp.array(dtype=int),
    prev_pairs: wp.array(dtype=wp.vec2i),
    prev_point_count: wp.array(dtype=int),
    prev_feature: wp.array(dtype=int),
    prev_local_a: wp.array(dtype=wp.vec3),
    prev_normal_impulse: wp.array(dtype=float),
    prev_tangent_impulse: wp.array(dtype=wp.vec3),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_inv_mass: wp.array(dtype=float),
    body_friction: wp.array(dtype=float),
    body_restitution: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    compound_span: wp.array(dtype=wp.vec2i),
    child_material: wp.array(dtype=wp.vec2),
    # out:
    constraint_active: wp.array(dtype=int),
    manifold_inv_mass: wp.array(dtype=wp.vec2),
    manifold_tangent: wp.array(dtype=wp.vec3),
    manifold_friction: wp.array(dtype=float),
    manifold_restitution: wp.array(dtype=float),
    manifold_soft: wp.array(dtype=wp.vec3),
    contact_local_a: wp.array(dtype=wp.vec3),
    contact_local_b: wp.array(dtype=wp.vec3),
    contact_impulse: wp.array(dtype=wp.vec3),
):
    """Per manifold, in pair order: which pairs are active (for coloring), the warm-start
    impulses and the material terms. The solver rows are built after coloring, straight into the
    batches (build_contact_batches)."""
    for p in range(block_begin(wp.tid(), pair_count[0], stride), block_end(wp.tid(), pair_count[0], stride)):
        if manifold_point_count[p] == 0:
            constraint_active[p] = 0
            continue
        constraint_active[p] = 1
        ab = pairs[p]
        a = ab[0]
        b = ab[1]
        xa = body_position[a]
        xb = body_position[b]
        qa = body_rotation[a]
        qb = body_rotation[b]
        # a sleeping body is an obstacle this step (its island wakes at the end of the step)
        ima = body_inv_mass[a] * float(body_awake[a])
        imb = body_inv_mass[b] * float(body_awake[b])
        manifold_inv_mass[p] = wp.vec2(ima, imb)
        n = manifold_normal[p]
        t1 = tangent_basis(n)
        t2 = wp.cross(n, t1)
        manifold_tangent[p] = t1
        # the touching children's surfaces: a compound child's own material, else its body's
        ch = pair_children[p]
        fa, ea = child_surface(compound_span, child_material, body_shape_type[a], body_shape_params[a], ch[0],
                               body_friction[a], body_restitution[a])
        fb, eb = child_surface(compound_span, child_material, body_shape_type[b], body_shape_params[b], ch[1],
                               body_friction[b], body_restitution[b])
        manifold_friction[p] = wp.sqrt(fa * fb)
        manifold_restitution[p] = wp.max(ea, eb)
        h = dt[0] / float(substeps)
        # contact hertz is capped by the substep rate; static contacts are stiffer (Box2D v3)
        hertz = wp.min(contact_hertz, contact_hertz_cap / h)
        if ima == 0.0 or imb == 0.0:
            hertz = 2.0 * hertz
        manifold_soft[p] = soft_coefficients(hertz, contact_damping_ratio, h)
        q = manifold_previous[p]
        same_order = q >= 0 and prev_pairs[q][0] == a
        cached = manifold_cached[p] != 0
        for k in range(manifold_point_count[p]):
            s = p * MAX_POINTS + k
            la = wp.quat_rotate_inv(qa, contact_point_a[s] - xa)
            lb = wp.quat_rotate_inv(qb, contact_point_b[s] - xb)
            contact_local_a[s] = la
            contact_local_b[s] = lb
            imp = wp.vec3(0.0)
            # a reused manifold's points are last step's, in the same order
            sq = q * MAX_POINTS + k
            if not cached:
                sq = find_previous_point(q, same_order, contact_feature[s], la, lb, prev_point_count, prev_feature,
                                         prev_local_a)
            if sq >= 0:
                tw = prev_tangent_impulse[sq]  # world impulse on last step's b
                if not same_order:  # which is this step's a
                    tw = -tw
                imp = wp.vec3(prev_normal_impulse[sq], wp.dot(tw, t1), wp.dot(tw, t2))
            contact_impulse[s] = imp


# ---------------------------------------------------------------------------------------------
# Wide rows (Box2D v3's b2ContactConstraintSIMD): a batch holds LANES manifolds of one color, one
# per lane, and every quantity is stored lane by lane (a LANES-vector per scalar, a 3×LANES matrix per vector),
# so one thread solves LANES manifolds with the same instructions: on the CPU they are SIMD
# instructions, and the LANES dependency chains run side by side instead of one after another.
# Manifolds of one color share no dynamic body, so the lanes never write the same body. Loops over
# the lanes in the hot kernels unroll (LANES is a constant); build_contact_batches and
# unpack_batch_impulses take the lane count as an argument, so theirs stay loops (unrolled 16 times
# they cost minutes of compiling). The
# overflow color (not colored: its manifolds may share bodies) runs in passes of lanes that share none.

wide = wp.types.vector(length=LANES, dtype=wp.float32)  # one scalar per lane
widei = wp.types.vector(length=LANES, dtype=wp.int32)
wide3 = wp.types.matrix(shape=(3, LANES), dtype=wp.float32)  # one vec3 per lane: rows x, y, z
wide_points = wp.types.matrix(shape=(4, LANES), dtype=wp.float32)  # one wide per manifold point

# row_angular holds ROWS_PER_POINT wide3 per point: for each direction d (normal, tangent 1,
# tangent 2) the angular Jacobians r_a × d, r_b × d and the responses I_a⁻¹(r_a × d), I_b⁻¹(r_b × d)
ROWS_PER_POINT = wp.constant(12)
ROW_JA = wp.constant(0)
ROW_JB = wp.constant(1)
ROW_MA = wp.constant(2)
ROW_MB = wp.constant(3)


@wp.func
def w3_dot(a: wide3, b: wide3):
    return wp.cw_mul(a[0], b[0]) + wp.cw_mul(a[1], b[1]) + wp.cw_mul(a[2], b[2])


@wp.func
def w3_cross(a: wide3, b: wide3):
    """Lane-wise a × b."""
    return wp.matrix_from_rows(wp.cw_mul(a[1], b[2]) - wp.cw_mul(a[2], b[1]),
                               wp.cw_mul(a[2], b[0]) - wp.cw_mul(a[0], b[2]),
                               wp.cw_mul(a[0], b[1]) - wp.cw_mul(a[1], b[0]))


@wp.func
def w3_scale(s: wide, a: wide3):
    return wp.matrix_from_rows(wp.cw_mul(s, a[0]), wp.cw_mul(s, a[1]), wp.cw_mul(s, a[2]))


@wp.func
def w3_set(m: wide3, lane: int, v: wp.vec3):
    m[0, lane] = v[0]
    m[1, lane] = v[1]
    m[2, lane] = v[2]
    return m


@wp.func
def w3_get(m: wide3, lane: int):
    return wp.vec3(m[0, lane], m[1, lane], m[2, lane])


@wp.func
def store_lane3(rows: wp.array(dtype=wide3), i: int, lane: int, v: wp.vec3):
    """Column ``lane`` of rows[i] = v, in place."""
    rows[i][0, lane] = v[0]
    rows[i][1, lane] = v[1]
    rows[i][2, lane] = v[2]


@wp.func
def gather3(values: wp.array(dtype=wp.vec3), ids: widei):
    m = wide3()
    for lane in range(LANES):
        m = w3_set(m, lane, values[ids[lane]])
    return m


@wp.func
def scatter3(values: wp.array(dtype=wp.vec3), ids: widei, write: wide, m: wide3):
    for lane in range(LANES):
        if write[lane] != 0.0:
            values[ids[lane]] = w3_get(m, lane)


@wp.func
def write_mask(lane_mask: wide, inv_mass: wide):
    """Lanes whose body is moved by this pass: in the mask, dynamic and awake."""
    w = wide(0.0)
    for lane in range(LANES):
        if lane_mask[lane] != 0.0 and inv_mass[lane] > 0.0:
            w[lane] = 1.0
    return w


@wp.func
def lane_pass_mask(batch_lane_pass: widei, lane_pass: int):
    """The lanes solved in pass ``lane_pass`` of a batch (all of them in one pass, except in the
    overflow color, whose lanes may share bodies)."""
    m = wide(0.0)
    for lane in range(LANES):
        if batch_lane_pass[lane] == lane_pass:
            m[lane] = 1.0
    return m


@wp.func
def lanes_share_a_body(a1: int, b1: int, a2: int, b2: int, dyn_a1: bool, dyn_b1: bool):
    """Whether two manifolds move a common dynamic body (only such lanes must not run together)."""
    return (dyn_a1 and (a1 == a2 or a1 == b2)) or (dyn_b1 and (b1 == a2 or b1 == b2))


@wp.func
def load_batch(bt: int, batch_body_a: wp.array(dtype=widei), batch_body_b: wp.array(dtype=widei),
               batch_inv_mass_a: wp.array(dtype=wide), batch_inv_mass_b: wp.array(dtype=wide),
               batch_basis: wp.array(dtype=wide3)):
    """Bodies, inverse masses and contact basis (n, t1, t2) of batch bt's lanes."""
    return (batch_body_a[bt], batch_body_b[bt], batch_inv_mass_a[bt], batch_inv_mass_b[bt], batch_basis[bt * 3 + 0],
            batch_basis[bt * 3 + 1], batch_basis[bt * 3 + 2])


@wp.func
def batch_range(cursor: wp.array(dtype=int), batch_start: wp.array(dtype=int)):
    """(first batch, batch count) of the color being solved."""
    c = cursor[0]
    first = batch_start[c]
    return first, batch_start[c + 1] - first


@wp.kernel
def build_contact_batches(
    # in:
    stride: int,
    lanes: int,
    order_lanes: int,
    batch_start: wp.array(dtype=int),
    batch_constraint: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    manifold_inv_mass: wp.array(dtype=wp.vec2),
    manifold_normal: wp.array(dtype=wp.vec3),
    manifold_tangent: wp.array(dtype=wp.vec3),
    manifold_friction: wp.array(dtype=float),
    manifold_restitution: wp.array(dtype=float),
    manifold_soft: wp.array(dtype=wp.vec3),
    contact_point_a: wp.array(dtype=wp.vec3),
    contact_point_b: wp.array(dtype=wp.vec3),
    contact_separation: wp.array(dtype=float),
    contact_impulse: wp.array(dtype=wp.vec3),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_inv_inertia: wp.array(dtype=wp.vec3),
    # out:
    batch_body_a: wp.array(dtype=widei),
    batch_body_b: wp.array(dtype=widei),
    batch_inv_mass_a: wp.array(dtype=wide),
    batch_inv_mass_b: wp.array(dtype=wide),
    batch_basis: wp.array(dtype=wide3),
    batch_friction: wp.array(dtype=wide),
    batch_restitution: wp.array(dtype=wide),
    batch_soft: wp.array(dtype=wide3),
    batch_point_count: wp.array(dtype=int),
    batch_passes: wp.array(dtype=int),
    batch_lane_pass: wp.array(dtype=widei),
    row_angular: wp.array(dtype=wide3),
    row_mass: wp.array(dtype=wide3),
    row_impulse: wp.array(dtype=wide3),
    row_separation: wp.array(dtype=wide),
    row_max_impulse: wp.array(dtype=wide),
    row_relative_velocity: wp.array(dtype=wide),
    batch_inertia: wp.array(dtype=wide3),
):
    """Transposes each batch's manifolds into lanes and builds their rows (lever arms and
    effective masses of the step start, as in Box2D). Empty lanes and missing points get zero
    rows and masses, so the solver runs every lane through the same instructions."""
    total = batch_start[OVERFLOW_COLOR + 1]
    for bt in range(block_begin(wp.tid(), total, stride), block_end(wp.tid(), total, stride)):
        ids_a = widei(0)
        ids_b = widei(0)
        ima = wide(0.0)
        imb = wide(0.0)
        mu = wide(0.0)
        e = wide(0.0)
        count = widei(0)
        points = int(0)
        # the basis and soft terms go straight into the batch's rows, lane by lane: a local wide3
        # set lane by lane is copied whole at every set (most of this kernel's time, measured)
        for r in range(3):
            batch_basis[bt * 3 + r] = wide3()
        batch_soft[bt] = wide3()
        for lane in range(lanes):
            p = batch_constraint[bt * LANES + lane]
            if p < 0:
                continue
            ab = pairs[p]
            ids_a[lane] = ab[0]
            ids_b[lane] = ab[1]
            im = manifold_inv_mass[p]
            ima[lane] = im[0]
            imb[lane] = im[1]
            mu[lane] = manifold_friction[p]
            e[lane] = manifold_restitution[p]
            nl = manifold_normal[p]
            tl = manifold_tangent[p]
            store_lane3(batch_basis, bt * 3 + 0, lane, nl)
            store_lane3(batch_basis, bt * 3 + 1, lane, tl)
            store_lane3(batch_basis, bt * 3 + 2, lane, wp.cross(nl, tl))
            store_lane3(batch_soft, bt, lane, manifold_soft[p])
            count[lane] = manifold_point_count[p]
            points = wp.max(points, count[lane])
        batch_body_a[bt] = ids_a
        batch_body_b[bt] = ids_b
        batch_inv_mass_a[bt] = ima
        batch_inv_mass_b[bt] = imb
        batch_friction[bt] = mu
        batch_restitution[bt] = e
        batch_point_count[bt] = points
        # lanes run together unless (overflow color) they share a dynamic body: then the first
        # pass takes every lane that fits with the ones before it, the next pass the rest, ...
        # With order_lanes (many worlds) a lane runs after every earlier lane it shares a body
        # with instead, so the batch solves its conflicting constraints in their order whichever
        # lanes it holds: a world's overflow constraints then give the same numbers wherever the
        # other worlds' fall (first fit let a later constraint run first, by the batch's boundaries)
        serial = bt >= batch_start[OVERFLOW_COLOR]
        lane_pass = widei(-1)
        passes = int(0)
        for lane in range(lanes):
            if batch_constraint[bt * LANES + lane] < 0:
                continue
            g = int(0)
            if serial and order_lanes != 0:
                for other in range(lanes):
                    if other < lane and lane_pass[other] >= 0:
                        if lanes_share_a_body(ids_a[other], ids_b[other], ids_a[lane], ids_b[lane],
                                              ima[other] > 0.0, imb[other] > 0.0):
                            g = wp.max(g, lane_pass[other] + 1)
            elif serial:
                g = int(-1)
                for cand in range(lanes):
                    if g < 0:
                        clash = bool(False)
                        for other in range(lanes):
                            if other < lane and lane_pass[other] == cand:
                                if lanes_share_a_body(ids_a[other], ids_b[other], ids_a[lane], ids_b[lane],
                                                      ima[other] > 0.0, imb[other] > 0.0):
                                    clash = True
                        if not clash:
                            g = cand
            lane_pass[lane] = g
            passes = wp.max(passes, g + 1)
        batch_lane_pass[bt] = lane_pass
        batch_passes[bt] = passes
        # Per lane: the world inverse inertias (once per lane: 3 products per row instead of two
        # rotations) into the batch's scratch, and each point's lever arms into its t1 Jacobian rows
        # (copied out below before those are written). Then per point, every row across the 16 lanes
        # at once: each lane building its own 12 rows in scalar code cost half as much again. The
        # scratch is read in place; kept in rows written later and copied out, it cost more than
        # the scalar build (measured, bench/RESULTS.md).
        for r in range(6):
            batch_inertia[bt * 6 + r] = wide3()
        for k in range(points):
            ws = bt * MAX_POINTS + k
            rows = ws * ROWS_PER_POINT
            row_angular[rows + 4 + ROW_JA] = wide3()
            row_angular[rows + 4 + ROW_JB] = wide3()
            row_impulse[ws] = wide3()
            row_separation[ws] = wide(0.0)
            row_max_impulse[ws] = wide(0.0)
            row_relative_velocity[ws] = wide(0.0)
        for lane in range(lanes):
            p = batch_constraint[bt * LANES + lane]
            if p < 0:
                continue
            a = ids_a[lane]
            b = ids_b[lane]
            xa = body_position[a]
            xb = body_position[b]
            va = body_linear_velocity[a]
            vb = body_linear_velocity[b]
            wa = body_angular_velocity[a]
            wb = body_angular_velocity[b]
            Ra = wp.quat_to_matrix(body_rotation[a])
            Rb = wp.quat_to_matrix(body_rotation[b])
            Ia = Ra * wp.diag(body_inv_inertia[a] * wp.where(ima[lane] > 0.0, 1.0, 0.0)) * wp.transpose(Ra)
            Ib = Rb * wp.diag(body_inv_inertia[b] * wp.where(imb[lane] > 0.0, 1.0, 0.0)) * wp.transpose(Rb)
            for r in range(3):
                store_lane3(batch_inertia, bt * 6 + r, lane, Ia[r])
                store_lane3(batch_inertia, bt * 6 + 3 + r, lane, Ib[r])
            nl = manifold_normal[p]
            for k in range(count[lane]):
                s = p * MAX_POINTS + k
                ws = bt * MAX_POINTS + k
                rows = ws * ROWS_PER_POINT
                ra, rb = lever_arms(contact_point_a[s], contact_point_b[s], xa, xb, nl)
                store_lane3(row_angular, rows + 4 + ROW_JA, lane, ra)
                store_lane3(row_angular, rows + 4 + ROW_JB, lane, rb)
                dv = (vb + wp.cross(wb, rb)) - (va + wp.cross(wa, ra))
                row_relative_velocity[ws][lane] = wp.dot(dv, nl)
                row_separation[ws][lane] = contact_separation[s]
                store_lane3(row_impulse, ws, lane, contact_impulse[s])
        im_ab = ima + imb
        for k in range(points):
            ws = bt * MAX_POINTS + k
            rows = ws * ROWS_PER_POINT
            ra_w = wide3(row_angular[rows + 4 + ROW_JA])  # copies: these slots are written below
            rb_w = wide3(row_angular[rows + 4 + ROW_JB])
            for d in range(3):
                axis = batch_basis[bt * 3 + d]
                ja = w3_cross(ra_w, axis)
                jb = w3_cross(rb_w, axis)
                ma = wp.matrix_from_rows(w3_dot(batch_inertia[bt * 6 + 0], ja), w3_dot(batch_inertia[bt * 6 + 1], ja),
                                         w3_dot(batch_inertia[bt * 6 + 2], ja))
                mb = wp.matrix_from_rows(w3_dot(batch_inertia[bt * 6 + 3], jb), w3_dot(batch_inertia[bt * 6 + 4], jb),
                                         w3_dot(batch_inertia[bt * 6 + 5], jb))
                row = rows + 4 * d
                row_angular[row + ROW_JA] = ja
                row_angular[row + ROW_JB] = jb
                row_angular[row + ROW_MA] = ma
                row_angular[row + ROW_MB] = mb
                keff = im_ab + w3_dot(ja, ma) + w3_dot(jb, mb)
                for lane in range(LANES):  # (a lane without this point has zero rows and mass)
                    m = float(0.0)
                    if k < count[lane] and keff[lane] > 0.0:
                        m = 1.0 / keff[lane]
                    row_mass[ws][d, lane] = m


@wp.func
def body_velocities(ids_a: widei, ids_b: widei, body_linear_velocity: wp.array(dtype=wp.vec3),
                    body_angular_velocity: wp.array(dtype=wp.vec3)):
    return (gather3(body_linear_velocity, ids_a), gather3(body_angular_velocity, ids_a),
            gather3(body_linear_velocity, ids_b), gather3(body_angular_velocity, ids_b))


@wp.func
def scatter3_capped(values: wp.array(dtype=wp.vec3), ids: widei, write: wide, m: wide3):
    """``scatter3`` with each written vector capped at MAX_SPEED per component (common.cap_speed):
    Gauss–Seidel passes concentrate momentum (a 1 kg body between 1e3 kg ones at 1e12 rad/s
    reached 1e27 m/s within one pass and overflowed the next rows to NaN). Lane by lane as it is
    written: a test over the whole wide vector first made the islands' step ~8 % slower."""
    for lane in range(LANES):
        if write[lane] != 0.0:
            values[ids[lane]] = cap_speed(w3_get(m, lane))


@wp.func
def store_velocities(ids_a: widei, ids_b: widei, write_a: wide, write_b: wide, va: wide3,
                     wa: wide3, vb: wide3, wb: wide3, body_linear_velocity: wp.array(dtype=wp.vec3),
                     body_angular_velocity: wp.array(dtype=wp.vec3)):
    scatter3_capped(body_linear_velocity, ids_a, write_a, va)
    scatter3_capped(body_angular_velocity, ids_a, write_a, wa)
    scatter3_capped(body_linear_velocity, ids_b, write_b, vb)
    scatter3_capped(body_angular_velocity, ids_b, write_b, wb)


@wp.kernel
def warm_start_contacts(
    # in:
    stride: int,
    cursor: wp.array(dtype=int),
    batch_start: wp.array(dtype=int),
    batch_passes: wp.array(dtype=int),
    batch_lane_pass: wp.array(dtype=widei),
    batch_body_a: wp.array(dtype=widei),
    batch_body_b: wp.array(dtype=widei),
    batch_inv_mass_a: wp.array(dtype=wide),
    batch_inv_mass_b: wp.array(dtype=wide),
    batch_basis: wp.array(dtype=wide3),
    batch_point_count: wp.array(dtype=int),
    row_angular: wp.array(dtype=wide3),
    row_impulse: wp.array(dtype=wide3),
    # out:
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
):
    """The first substep's warm start: last step's impulses through this step's rows."""
    first, count = batch_range(cursor, batch_start)
    for i in range(block_begin(wp.tid(), count, stride), block_end(wp.tid(), count, stride)):
        bt = first + i
        for lane_pass in range(batch_passes[bt]):
            mask = lane_pass_mask(batch_lane_pass[bt], lane_pass)
            ids_a, ids_b, ima, imb, n, t1, t2 = load_batch(bt, batch_body_a, batch_body_b, batch_inv_mass_a,
                                                           batch_inv_mass_b, batch_basis)
            va, wa, vb, wb = body_velocities(ids_a, ids_b, body_linear_velocity, body_angular_velocity)
            for k in range(batch_point_count[bt]):
                ws = bt * MAX_POINTS + k
                imp = row_impulse[ws]
                rows = ws * ROWS_PER_POINT
                P = w3_scale(imp[0], n) + w3_scale(imp[1], t1) + w3_scale(imp[2], t2)
                va = va - w3_scale(ima, P)
                vb = vb + w3_scale(imb, P)
                wa = wa - (w3_scale(imp[0], row_angular[rows + ROW_MA]) + w3_scale(imp[1], row_angular[rows + 4 + ROW_MA])
                           + w3_scale(imp[2], row_angular[rows + 8 + ROW_MA]))
                wb = wb + (w3_scale(imp[0], row_angular[rows + ROW_MB]) + w3_scale(imp[1], row_angular[rows + 4 + ROW_MB])
                           + w3_scale(imp[2], row_angular[rows + 8 + ROW_MB]))
            store_velocities(ids_a, ids_b, write_mask(mask, ima), write_mask(mask, imb), va, wa, vb, wb,
                             body_linear_velocity, body_angular_velocity)


@wp.func
def lane_bias(sep: wide, soft: wide3, inv_h: float, use_bias: int, max_push_velocity: float):
    """(bias velocity, mass scale, impulse scale) per lane: a speculative point may close its gap
    and no more; a penetrating one gets the soft bias in the solve pass and none in the relax."""
    bias = wp.max(sep, wide(0.0)) * inv_h
    mscale = wide(1.0)
    iscale = wide(0.0)
    if use_bias == 0 or (wp.max(soft[0]) == 0.0 and wp.min(soft[1]) == 1.0 and wp.max(soft[2]) == 0.0):
        return bias, mscale, iscale  # rigid rows (the default): no soft terms, all lanes alike
    for lane in range(LANES):
        if sep[lane] <= 0.0:
            bias[lane] = wp.max(soft[0, lane] * sep[lane], -max_push_velocity)
            mscale[lane] = soft[1, lane]
            iscale[lane] = soft[2, lane]
    return bias, mscale, iscale


@wp.func
def coulomb_scale(f1: wide, f2: wide, limit: wide):
    """Per lane, the factor that brings the friction impulse (f1, f2) inside the disk |f| ≤ limit."""
    sc = wide(1.0)
    for lane in range(LANES):
        mag = wp.sqrt(f1[lane] * f1[lane] + f2[lane] * f2[lane])
        if mag > limit[lane]:
            sc[lane] = limit[lane] / mag
    return sc


@wp.kernel
def solve_contacts(
    # in:
    stride: int,
    use_bias: int,
    dt: wp.array(dtype=float),
    substeps: int,
    max_push_velocity: float,
    manifold_sweeps: int,
    cursor: wp.array(dtype=int),
    batch_start: wp.array(dtype=int),
    batch_passes: wp.array(dtype=int),
    batch_lane_pass: wp.array(dtype=widei),
    batch_body_a: wp.array(dtype=widei),
    batch_body_b: wp.array(dtype=widei),
    batch_inv_mass_a: wp.array(dtype=wide),
    batch_inv_mass_b: wp.array(dtype=wide),
    batch_basis: wp.array(dtype=wide3),
    batch_friction: wp.array(dtype=wide),
    batch_soft: wp.array(dtype=wide3),
    batch_point_count: wp.array(dtype=int),
    row_angular: wp.array(dtype=wide3),
    row_mass: wp.array(dtype=wide3),
    row_separation: wp.array(dtype=wide),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_prev_position: wp.array(dtype=wp.vec3),
    body_delta_rotation: wp.array(dtype=wp.vec3),
    # out:
    row_impulse: wp.array(dtype=wide3),
    row_max_impulse: wp.array(dtype=wide),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
):
    """One velocity pass over the current color's batches. The gap of a point follows the bodies'
    motion since the step start to first order, through its normal rows."""
    inv_h = float(substeps) / wp.max(dt[0], 1.0e-30)  # finite for any step (a gap of 0 times inf is NaN)
    first, count = batch_range(cursor, batch_start)
    for i in range(block_begin(wp.tid(), count, stride), block_end(wp.tid(), count, stride)):
        bt = first + i
        for lane_pass in range(batch_passes[bt]):
            mask = lane_pass_mask(batch_lane_pass[bt], lane_pass)
            ids_a, ids_b, ima, imb, n, t1, t2 = load_batch(bt, batch_body_a, batch_body_b, batch_inv_mass_a,
                                                           batch_inv_mass_b, batch_basis)
            soft = batch_soft[bt]
            points = batch_point_count[bt]
            va, wa, vb, wb = body_velocities(ids_a, ids_b, body_linear_velocity, body_angular_velocity)
            dxn = w3_dot(n, (gather3(body_position, ids_b) - gather3(body_prev_position, ids_b))
                         - (gather3(body_position, ids_a) - gather3(body_prev_position, ids_a)))
            dtha = gather3(body_delta_rotation, ids_a)
            dthb = gather3(body_delta_rotation, ids_b)
            # poses do not change during a velocity pass: gaps and biases once per visit
            bias = wide_points(0.0)
            mscale = wide_points(1.0)
            iscale = wide_points(0.0)
            lam = wide_points(0.0)
            top = wide_points(0.0)
            for k in range(points):
                ws = bt * MAX_POINTS + k
                rows = ws * ROWS_PER_POINT
                sep = row_separation[ws] + dxn + w3_dot(row_angular[rows + ROW_JB], dthb) - w3_dot(
                    row_angular[rows + ROW_JA], dtha)
                b4, m4, i4 = lane_bias(sep, soft, inv_h, use_bias, max_push_velocity)
                bias[k] = b4
                mscale[k] = m4
                iscale[k] = i4
                lam[k] = row_impulse[ws][0]
                top[k] = row_max_impulse[ws]
            # non-penetration first, so that friction sees this pass's normal impulses; several
            # sweeps over the points, alternating direction (one fixed order biases how the load
            # spreads over a face, which tilts the box, and tall stacks sway)
            for sweep in range(manifold_sweeps):
                forward = (sweep + use_bias) % 2 == 1
                for kk in range(points):
                    k = kk
                    if not forward:
                        k = points - 1 - kk
                    ws = bt * MAX_POINTS + k
                    rows = ws * ROWS_PER_POINT
                    vn = w3_dot(vb - va, n) + w3_dot(wb, row_angular[rows + ROW_JB]) - w3_dot(
                        wa, row_angular[rows + ROW_JA])
                    lam_old = lam[k]
                    dpn = -wp.cw_mul(wp.cw_mul(row_mass[ws][0], mscale[k]), vn + bias[k]) - wp.cw_mul(
                        iscale[k], lam_old)
                    dpn = wp.cw_mul(mask, wp.max(lam_old + dpn, wide(0.0)) - lam_old)
                    lam[k] = lam_old + dpn
                    top[k] = wp.max(top[k], dpn)
                    P = w3_scale(dpn, n)
                    va = va - w3_scale(ima, P)
                    vb = vb + w3_scale(imb, P)
                    wa = wa - w3_scale(dpn, row_angular[rows + ROW_MA])
                    wb = wb + w3_scale(dpn, row_angular[rows + ROW_MB])
            mu = batch_friction[bt]
            for k in range(points):
                ws = bt * MAX_POINTS + k
                rows = ws * ROWS_PER_POINT
                imp = row_impulse[ws]
                m = row_mass[ws]
                dv = vb - va
                vt1 = w3_dot(dv, t1) + w3_dot(wb, row_angular[rows + 4 + ROW_JB]) - w3_dot(
                    wa, row_angular[rows + 4 + ROW_JA])
                vt2 = w3_dot(dv, t2) + w3_dot(wb, row_angular[rows + 8 + ROW_JB]) - w3_dot(
                    wa, row_angular[rows + 8 + ROW_JA])
                f1 = imp[1] - wp.cw_mul(m[1], vt1)
                f2 = imp[2] - wp.cw_mul(m[2], vt2)
                sc = coulomb_scale(f1, f2, wp.cw_mul(mu, lam[k]))
                d1 = wp.cw_mul(mask, wp.cw_mul(f1, sc) - imp[1])
                d2 = wp.cw_mul(mask, wp.cw_mul(f2, sc) - imp[2])
                row_impulse[ws] = wp.matrix_from_rows(lam[k], imp[1] + d1, imp[2] + d2)
                row_max_impulse[ws] = top[k]
                P = w3_scale(d1, t1) + w3_scale(d2, t2)
                va = va - w3_scale(ima, P)
                vb = vb + w3_scale(imb, P)
                wa = wa - (w3_scale(d1, row_angular[rows + 4 + ROW_MA]) + w3_scale(d2, row_angular[rows + 8 + ROW_MA]))
                wb = wb + (w3_scale(d1, row_angular[rows + 4 + ROW_MB]) + w3_scale(d2, row_angular[rows + 8 + ROW_MB]))
            store_velocities(ids_a, ids_b, write_mask(mask, ima), write_mask(mask, imb), va, wa, vb, wb,
                             body_linear_velocity, body_angular_velocity)


@wp.kernel
def apply_restitution(
    # in:
    stride: int,
    lanes: int,
    threshold: float,
    cursor: wp.array(dtype=int),
    batch_start: wp.array(dtype=int),
    batch_passes: wp.array(dtype=int),
    batch_lane_pass: wp.array(dtype=widei),
    batch_body_a: wp.array(dtype=widei),
    batch_body_b: wp.array(dtype=widei),
    batch_inv_mass_a: wp.array(dtype=wide),
    batch_inv_mass_b: wp.array(dtype=wide),
    batch_basis: wp.array(dtype=wide3),
    batch_restitution: wp.array(dtype=wide),
    batch_point_count: wp.array(dtype=int),
    row_angular: wp.array(dtype=wide3),
    row_mass: wp.array(dtype=wide3),
    row_relative_velocity: wp.array(dtype=wide),
    row_max_impulse: wp.array(dtype=wide),
    sweeps: int,
    # out:
    row_impulse: wp.array(dtype=wide3),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
):
    """Once per step: points that approached faster than the threshold and carried load bounce
    back to -e times their approach speed. Several sweeps over a manifold's points, alternating
    direction: one pass in a fixed order gives the first point more than its share, and a box
    that lands flat comes back slow and spinning."""
    first, count = batch_range(cursor, batch_start)
    for i in range(block_begin(wp.tid(), count, stride), block_end(wp.tid(), count, stride)):
        bt = first + i
        e = batch_restitution[bt]
        if wp.max(e) == 0.0:
            continue
        # the points that bounce (1 per lane): approached faster than the threshold, carried load;
        # resting bodies with restitution have none, and their batch is skipped
        bouncing = wide_points(0.0)
        bounces = int(0)
        for k in range(batch_point_count[bt]):
            ws = bt * MAX_POINTS + k
            v0 = row_relative_velocity[ws]
            top = row_max_impulse[ws]
            for lane in range(lanes):
                if e[lane] > 0.0 and v0[lane] <= -threshold and top[lane] != 0.0:
                    bouncing[k, lane] = 1.0
                    bounces = 1
        if bounces == 0:
            continue
        for lane_pass in range(batch_passes[bt]):
            mask = lane_pass_mask(batch_lane_pass[bt], lane_pass)
            ids_a, ids_b, ima, imb, n, t1, t2 = load_batch(bt, batch_body_a, batch_body_b, batch_inv_mass_a,
                                                           batch_inv_mass_b, batch_basis)
            va, wa, vb, wb = body_velocities(ids_a, ids_b, body_linear_velocity, body_angular_velocity)
            count_points = batch_point_count[bt]
            for step in range(sweeps * count_points):
                sweep = step // count_points
                k = step - sweep * count_points
                if sweep % 2 == 1:
                    k = count_points - 1 - k
                ws = bt * MAX_POINTS + k
                rows = ws * ROWS_PER_POINT
                v0 = row_relative_velocity[ws]
                gate = wp.cw_mul(bouncing[k], mask)
                imp = row_impulse[ws]
                vn = w3_dot(vb - va, n) + w3_dot(wb, row_angular[rows + ROW_JB]) - w3_dot(
                    wa, row_angular[rows + ROW_JA])
                dpn = -wp.cw_mul(row_mass[ws][0], vn + wp.cw_mul(e, v0))
                dpn = wp.cw_mul(gate, wp.max(imp[0] + dpn, wide(0.0)) - imp[0])
                row_impulse[ws] = wp.matrix_from_rows(imp[0] + dpn, imp[1], imp[2])
                P = w3_scale(dpn, n)
                va = va - w3_scale(ima, P)
                vb = vb + w3_scale(imb, P)
                wa = wa - w3_scale(dpn, row_angular[rows + ROW_MA])
                wb = wb + w3_scale(dpn, row_angular[rows + ROW_MB])
            store_velocities(ids_a, ids_b, write_mask(mask, ima), write_mask(mask, imb), va, wa, vb, wb,
                             body_linear_velocity, body_angular_velocity)


@wp.kernel
def unpack_batch_impulses(
    # in:
    stride: int,
    lanes: int,
    batch_start: wp.array(dtype=int),
    batch_constraint: wp.array(dtype=int),
    manifold_point_count: wp.array(dtype=int),
    row_impulse: wp.array(dtype=wide3),
    # out:
    contact_impulse: wp.array(dtype=wp.vec3),
):
    """The step's final impulses back in pair order (warm starting, world.contacts())."""
    total = batch_start[OVERFLOW_COLOR + 1]
    for bt in range(block_begin(wp.tid(), total, stride), block_end(wp.tid(), total, stride)):
        for lane in range(lanes):
            p = batch_constraint[bt * LANES + lane]
            if p < 0:
                continue
            for k in range(manifold_point_count[p]):
                contact_impulse[p * MAX_POINTS + k] = w3_get(row_impulse[bt * MAX_POINTS + k], lane)


@wp.func
def manifold_bodies(p: int, pairs: wp.array(dtype=wp.vec2i), manifold_inv_mass: wp.array(dtype=wp.vec2)):
    """Bodies of manifold p and their inverse masses this step (0 while asleep or static)."""
    ab = pairs[p]
    m = manifold_inv_mass[p]
    return ab[0], ab[1], m[0], m[1]


@wp.func
def color_slot(t: int, k: int, stride: int, cursor: wp.array(dtype=int), color_start: wp.array(dtype=int),
               color_count: wp.array(dtype=int), color_order: wp.array(dtype=int)):
    """The constraint handled by thread t in its k-th grid-stride turn over the current color."""
    c = cursor[0]
    idx = t + k * stride
    if idx >= color_count[c]:
        return -1
    return color_order[color_start[c] + idx]


@wp.kernel
def store_impulses(
    # in:
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    manifold_normal: wp.array(dtype=wp.vec3),
    manifold_tangent: wp.array(dtype=wp.vec3),
    manifold_reference_position: wp.array(dtype=wp.vec3),
    manifold_reference_rotation: wp.array(dtype=wp.quat),
    manifold_reference_gap: wp.array(dtype=float),
    contact_feature: wp.array(dtype=int),
    contact_local_a: wp.array(dtype=wp.vec3),
    contact_local_b: wp.array(dtype=wp.vec3),
    contact_impulse: wp.array(dtype=wp.vec3),
    # bodies:
    body_prev_rotation: wp.array(dtype=wp.quat),
    body_inv_mass: wp.array(dtype=float),
    # out:
    prev_pairs: wp.array(dtype=wp.vec2i),
    prev_point_count: wp.array(dtype=int),
    prev_normal_body: wp.array(dtype=int),
    prev_normal_local: wp.array(dtype=wp.vec3),
    prev_reference_position: wp.array(dtype=wp.vec3),
    prev_reference_rotation: wp.array(dtype=wp.quat),
    prev_reference_gap: wp.array(dtype=float),
    prev_feature: wp.array(dtype=int),
    prev_local_a: wp.array(dtype=wp.vec3),
    prev_local_b: wp.array(dtype=wp.vec3),
    prev_normal_impulse: wp.array(dtype=float),
    prev_tangent_impulse: wp.array(dtype=wp.vec3),
    history_stores: wp.array(dtype=int),
):
    """What the next step matches against: impulses (warm starting) and manifolds (reuse)."""
    if wp.tid() == 0:
        history_stores[0] = history_stores[0] + 1
    for p in range(block_begin(wp.tid(), pair_count[0], stride), block_end(wp.tid(), pair_count[0], stride)):
        prev_pairs[p] = pairs[p]
        n_pts = manifold_point_count[p]
        prev_point_count[p] = n_pts
        n = manifold_normal[p]
        # the normal in the frame of a static b (which never turns: a resting box keeps the
        # ground's normal exactly), else in a's, at the step-start pose the manifold belongs to
        frame = pairs[p][0]
        if body_inv_mass[pairs[p][1]] == 0.0:
            frame = pairs[p][1]
        prev_normal_body[p] = frame
        prev_normal_local[p] = wp.quat_rotate_inv(body_prev_rotation[frame], n)
        prev_reference_position[p] = manifold_reference_position[p]
        prev_reference_rotation[p] = manifold_reference_rotation[p]
        prev_reference_gap[p] = manifold_reference_gap[p]
        t1 = manifold_tangent[p]
        t2 = wp.cross(n, t1)
        for j in range(n_pts):
            s = p * MAX_POINTS + j
            imp = contact_impulse[s]
            prev_feature[s] = contact_feature[s]
            prev_local_a[s] = contact_local_a[s]
            prev_local_b[s] = contact_local_b[s]
            prev_normal_impulse[s] = imp[0]
            prev_tangent_impulse[s] = imp[1] * t1 + imp[2] * t2  # world frame survives a new basis


@wp.kernel
def solve_contact_positions(
    # in:
    stride: int,
    baumgarte: float,
    linear_slop: float,
    max_correction: float,
    cursor: wp.array(dtype=int),
    color_start: wp.array(dtype=int),
    color_count: wp.array(dtype=int),
    color_order: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    manifold_inv_mass: wp.array(dtype=wp.vec2),
    manifold_normal: wp.array(dtype=wp.vec3),
    contact_local_a: wp.array(dtype=wp.vec3),
    contact_local_b: wp.array(dtype=wp.vec3),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_inv_inertia: wp.array(dtype=wp.vec3),
    # out:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
):
    """Non-linear Gauss–Seidel position projection (Box2D v2, Jolt's position iterations).

    Soft contacts settle at a penetration proportional to the load they carry (a spring), so a tall
    stack sinks; this pass pushes each point back to ``linear_slop`` without adding velocity."""
    t = wp.tid()
    k = int(0)
    while True:
        p = color_slot(t, k, stride, cursor, color_start, color_count, color_order)
        k += 1
        if p < 0:
            break
        a, b, ima, imb = manifold_bodies(p, pairs, manifold_inv_mass)
        n = manifold_normal[p]
        xa = body_position[a]
        xb = body_position[b]
        qa = body_rotation[a]
        qb = body_rotation[b]
        # rotations and world inverse inertias once per manifold, not per point (matrix products
        # instead of ten quaternion rotations a point)
        Ra = wp.quat_to_matrix(qa)
        Rb = wp.quat_to_matrix(qb)
        Ia = Ra * wp.diag(body_inv_inertia[a] * wp.where(ima > 0.0, 1.0, 0.0)) * wp.transpose(Ra)
        Ib = Rb * wp.diag(body_inv_inertia[b] * wp.where(imb > 0.0, 1.0, 0.0)) * wp.transpose(Rb)
        # block-Jacobi over the manifold's points: every point sees the same poses, so the
        # correction does not depend on the order of the points (a fixed order would tilt the box)
        count = manifold_point_count[p]
        dxa = wp.vec3(0.0)
        dxb = wp.vec3(0.0)
        dra = wp.vec3(0.0)
        drb = wp.vec3(0.0)
        for j in range(count):
            s = p * MAX_POINTS + j
            pa = xa + Ra * contact_local_a[s]
            pb = xb + Rb * contact_local_b[s]
            sep = wp.dot(pb - pa, n)
            C = wp.clamp(baumgarte * (sep + linear_slop), -max_correction, 0.0)
            if C < 0.0:
                ra, rb = lever_arms(pa, pb, xa, xb, n)
                rna = wp.cross(ra, n)
                rnb = wp.cross(rb, n)
                ma = Ia * rna
                mb = Ib * rnb
                kn = ima + imb + wp.dot(rna, ma) + wp.dot(rnb, mb)
                if kn > 0.0:
                    lam = -C / kn  # the impulse along n; I⁻¹(r × λn) = λ I⁻¹(r × n)
                    dxa = dxa - (ima * lam) * n
                    dra = dra - lam * ma
                    dxb = dxb + (imb * lam) * n
                    drb = drb + lam * mb
        # summed, not averaged: for a face the point masses add up to the body's (4 corners of a
        # cube resting flat each carry a quarter), so the sum moves it by exactly β·C
        xa = xa + dxa
        qa = rotate_by(qa, dra)
        xb = xb + dxb
        qb = rotate_by(qb, drb)
        if ima > 0.0:
            body_position[a] = xa
            body_rotation[a] = qa
        if imb > 0.0:
            body_position[b] = xb
            body_rotation[b] = qb
