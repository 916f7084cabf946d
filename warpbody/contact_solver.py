"""Host side of the contact solver (kernels/contact_solver.py) and the contact buffers.

Buffers (P = pair capacity; point slots are 4 per pair, slot = 4·p + k):

=========================  ======  =====  =====================================================
buffer                     shape   dtype  meaning
=========================  ======  =====  =====================================================
pairs                      (P,)    vec2i  body slots (a, b); a owns the pair (found it)
pair_margin                (P,)    f32    m, speculative distance: points closer than it are kept
pair_count / pair_overflow (1,)    int32  pairs this step / pairs needed when over capacity
manifold_point_count       (P,)    int32  0..4
manifold_normal            (P,)    vec3   unit, from a towards b
manifold_tangent           (P,)    vec3   first friction direction (second = n × t1)
manifold_friction          (P,)    f32    sqrt(μa·μb)
manifold_restitution       (P,)    f32    max(ea, eb)
manifold_soft              (P,)    vec3   (bias rate 1/s, mass scale, impulse scale)
manifold_inv_mass          (P,)    vec2   1/kg, of a and b this step (0 while asleep or static)
contact_point_a / _b       (4P,)   vec3   m, world points on a's / b's surface (narrowphase)
contact_separation         (4P,)   f32    m, at the step start; < 0 is penetration
contact_feature            (4P,)   int32  feature pair id, matches points across steps
contact_local_a / _b       (4P,)   vec3   m, the points in a's / b's body frame
contact_impulse            (4P,)   vec3   N s per substep (normal, t1, t2): the warm start going
                                          in, the step's accumulated impulses coming out
manifold_previous          (P,)    int32  slot of the same body pair last step (-1: new pair)
manifold_cached            (P,)    int32  1: last step's manifold reused (no narrowphase)
manifold_reference_*       (P,)    vec3,  b's pose in a's frame when the manifold was computed
                                   quat,  (the reuse tolerances are measured from it), and the
                                   f32    gap an apart pair was proven to have [m]
prev_*                             -      last step's pairs, features, impulses and manifolds
=========================  ======  =====  =====================================================

The solver's rows live in batches (NB = constraint_graph.batch_capacity(P); a batch is LANES = 16
(kernels/constraint_graph.BATCH_LANES) manifolds of one color, lane by lane: a "wide" scalar is a
vector of LANES floats, a wide vector a 3×LANES matrix wide3 whose columns are the lanes, widei
LANES ints; point rows are indexed 4·batch + k, k < 4 points):

=========================  ========  =====  ===================================================
batch_body_a / _b          (NB,)     widei  body slots per lane (0 in empty lanes)
batch_inv_mass_a / _b      (NB,)     wide   1/kg this step (0: static, asleep or empty lane)
batch_basis                (3·NB,)   wide3  unit normal, tangent 1, tangent 2 (rows 3·batch + i)
batch_friction             (NB,)     wide   sqrt(μa·μb)
batch_restitution          (NB,)     wide   max(ea, eb)
batch_soft                 (NB,)     wide3  (bias rate 1/s, mass scale, impulse scale)
batch_point_count          (NB,)     int32  most points of any lane (missing points: zero rows)
batch_passes               (NB,)     int32  passes over the batch: 1, or in the overflow color as
                                            many as its lanes' shared bodies need
batch_lane_pass            (NB,)     widei  the pass of each lane (-1: empty lane)
row_angular                (48·NB,)  wide3  per point 12 rows: for d = n, t1, t2 (4·d + ...):
                                            r_a × d, r_b × d [m], I_a⁻¹(r_a × d), I_b⁻¹(r_b × d)
                                            [1/(kg m)]: angular Jacobians and Δω per unit impulse
row_mass                   (4·NB,)   wide3  kg, effective masses (normal, tangent 1, tangent 2)
row_impulse                (4·NB,)   wide3  N s per substep, accumulated (normal, t1, t2)
row_separation             (4·NB,)   wide   m, at the step start
row_max_impulse            (4·NB,)   wide   N s, largest normal increment (restitution gate)
row_relative_velocity      (4·NB,)   wide   m/s, normal approach speed at the step start
=========================  ========  =====  ===================================================

Per body (B = body capacity):

=========================  ======  =====  =====================================================
free_linear_velocity       (B,)    vec3   m/s, a body's velocity after integration, before contacts:
free_angular_velocity      (B,)    vec3   rad/s  velocity − free − joint share = what the contacts did
                                                 in the substep (the next substep's warm start)
joint_delta_linear         (B,)    vec3   m/s, what the joints added this substep (they warm-start
joint_delta_angular        (B,)    vec3   rad/s  themselves, so it is kept out of the contacts')
joint_warm_linear          (B,)    vec3   m/s, the joints' warm start of the next substep, stored
joint_warm_angular         (B,)    vec3   rad/s  by their relax pass
=========================  ======  =====  =====================================================
"""

import warp as wp

from .kernels import contact_solver as k
from .constraint_graph import batch_capacity
from .launch import grid_threads

# Contact rows are rigid (hertz 0 → no soft bias; the position projection removes penetration):
# Box2D's 30 Hz soft contacts let a tower of 20 buckle (README, "Contacts and the solver"). The
# soft path stays for rows that want it (joints with CFM/ERP).
CONTACT_HERTZ = 0.0
CONTACT_DAMPING_RATIO = 10.0
CONTACT_HERTZ_CAP = 0.125  # × the substep rate
MAX_PUSH_VELOCITY = 3.0  # m/s
MANIFOLD_SWEEPS = 4  # Gauss–Seidel sweeps over a manifold's points per visit
RELAX_SWEEPS = 2  # the relax pass (no bias) starts from the solve pass: fewer sweeps
RESTITUTION_THRESHOLD = 1.0  # m/s
RESTITUTION_SWEEPS = 8  # Gauss–Seidel sweeps over a manifold's points in the restitution pass
MAX_POINTS = 4

_PAIR = {
    "pairs": wp.vec2i, "pair_margin": float, "manifold_point_count": int, "manifold_normal": wp.vec3,
    "manifold_tangent": wp.vec3, "manifold_friction": float, "manifold_restitution": float,
    "manifold_soft": wp.vec3, "manifold_inv_mass": wp.vec2, "constraint_active": int, "prev_pairs": wp.vec2i,
    "prev_point_count": int, "manifold_previous": int, "manifold_cached": int, "manifold_reference_position": wp.vec3,
    "manifold_reference_rotation": wp.quat, "manifold_reference_gap": float,
    "prev_reference_gap": float, "prev_normal_body": int, "prev_normal_local": wp.vec3, "prev_reference_position": wp.vec3,
    "prev_reference_rotation": wp.quat,
}
_POINT = {
    "contact_point_a": wp.vec3, "contact_point_b": wp.vec3, "contact_separation": float,
    "contact_feature": int, "contact_local_a": wp.vec3, "contact_local_b": wp.vec3,
    "contact_impulse": wp.vec3, "prev_feature": int,
    "prev_local_a": wp.vec3, "prev_local_b": wp.vec3, "prev_normal_impulse": float, "prev_tangent_impulse": wp.vec3,
}
_BATCH = {
    "batch_body_a": (1, k.widei), "batch_body_b": (1, k.widei), "batch_inv_mass_a": (1, k.wide),
    "batch_inv_mass_b": (1, k.wide), "batch_basis": (3, k.wide3), "batch_friction": (1, k.wide),
    "batch_restitution": (1, k.wide), "batch_soft": (1, k.wide3), "batch_point_count": (1, int),
    "batch_passes": (1, int), "batch_lane_pass": (1, k.widei),
    "row_angular": (MAX_POINTS * int(k.ROWS_PER_POINT), k.wide3), "row_mass": (MAX_POINTS, k.wide3),
    "row_impulse": (MAX_POINTS, k.wide3), "row_separation": (MAX_POINTS, k.wide),
    "row_max_impulse": (MAX_POINTS, k.wide), "row_relative_velocity": (MAX_POINTS, k.wide),
}


class ContactBuffers:
    def __init__(self, device, capacity, body_capacity):
        self.device = device
        self.pair_count = wp.zeros(1, dtype=int, device=device)
        self.pair_overflow = wp.zeros(1, dtype=int, device=device)
        # steps that stored the pair history (a step with nothing awake keeps last one's): a freed
        # slot takes a new body only once this moved on, so no stored pair names a reused slot
        self.history_stores = wp.zeros(1, dtype=int, device=device)
        self.capacity = 0
        self.resize(capacity, body_capacity)

    def resize(self, capacity, body_capacity):
        """(Re)allocate; warm-start history is dropped (only happens between steps)."""
        d = self.device
        for name, dt in _PAIR.items():
            setattr(self, name, wp.zeros(capacity, dtype=dt, device=d))
        for name, dt in _POINT.items():
            setattr(self, name, wp.zeros(capacity * MAX_POINTS, dtype=dt, device=d))
        batches = batch_capacity(capacity)
        for name, (per_batch, dt) in _BATCH.items():
            setattr(self, name, wp.zeros(batches * per_batch, dtype=dt, device=d))
        for name in ("free_linear_velocity", "free_angular_velocity", "joint_delta_linear", "joint_delta_angular",
                     "joint_warm_linear", "joint_warm_angular"):
            setattr(self, name, wp.zeros(body_capacity, dtype=wp.vec3, device=d))
        self.prev_row_offset = wp.zeros(body_capacity, dtype=int, device=d)
        self.prev_row_count = wp.zeros(body_capacity, dtype=int, device=d)
        self.capacity = capacity


def prepare_contacts(b, c, dt, substeps):
    threads = grid_threads(b.device, c.capacity)
    wp.launch(
        k.prepare_contacts, dim=threads,
        inputs=[threads, dt, substeps, CONTACT_HERTZ, CONTACT_DAMPING_RATIO, CONTACT_HERTZ_CAP,
                c.pair_count, c.pairs, c.manifold_point_count, c.manifold_normal, c.contact_point_a,
                c.contact_point_b, c.contact_feature, b.position, b.rotation, b.inv_mass, b.friction,
                b.restitution, b.awake, c.manifold_previous, c.manifold_cached, c.prev_pairs,
                c.prev_point_count, c.prev_feature, c.prev_local_a, c.prev_normal_impulse,
                c.prev_tangent_impulse],
        outputs=[c.constraint_active, c.manifold_inv_mass, c.manifold_tangent, c.manifold_friction,
                 c.manifold_restitution, c.manifold_soft, c.contact_local_a, c.contact_local_b,
                 c.contact_impulse],
        device=b.device,
    )


def build_batches(b, c, graph):
    """After coloring: each color's manifolds transposed into batches of lanes, with their rows."""
    threads = grid_threads(b.device, graph.batch_capacity)
    wp.launch(
        k.build_contact_batches, dim=threads,
        inputs=[threads, k.LANES, graph.batch_start, graph.batch_constraint, c.pairs, c.manifold_point_count,
                c.manifold_inv_mass, c.manifold_normal, c.manifold_tangent, c.manifold_friction,
                c.manifold_restitution, c.manifold_soft, c.contact_point_a, c.contact_point_b,
                c.contact_separation, c.contact_impulse, b.position, b.rotation, b.linear_velocity,
                b.angular_velocity, b.inv_inertia],
        outputs=[c.batch_body_a, c.batch_body_b, c.batch_inv_mass_a, c.batch_inv_mass_b, c.batch_basis,
                 c.batch_friction, c.batch_restitution, c.batch_soft, c.batch_point_count, c.batch_passes,
                 c.batch_lane_pass, c.row_angular,
                 c.row_mass, c.row_impulse, c.row_separation, c.row_max_impulse, c.row_relative_velocity],
        device=b.device,
    )


def _batch_lanes(c, graph):
    return [graph.batch_start, c.batch_passes, c.batch_lane_pass, c.batch_body_a, c.batch_body_b,
            c.batch_inv_mass_a, c.batch_inv_mass_b, c.batch_basis]


def warm_start(b, c, graph):
    graph.for_each_color(lambda stride, dim, cursor: wp.launch(
        k.warm_start_contacts, dim=dim,
        inputs=[stride, cursor, *_batch_lanes(c, graph), c.batch_point_count, c.row_angular, c.row_impulse],
        outputs=[b.linear_velocity, b.angular_velocity], device=b.device,
    ), batches=True)


def solve(b, c, graph, dt, substeps, use_bias):
    graph.for_each_color(lambda stride, dim, cursor: wp.launch(
        k.solve_contacts, dim=dim,
        inputs=[stride, int(use_bias), dt, substeps, MAX_PUSH_VELOCITY,
                MANIFOLD_SWEEPS if use_bias else RELAX_SWEEPS, cursor, *_batch_lanes(c, graph),
                c.batch_friction, c.batch_soft, c.batch_point_count, c.row_angular, c.row_mass,
                c.row_separation, b.position, b.prev_position, b.delta_rotation],
        outputs=[c.row_impulse, c.row_max_impulse, b.linear_velocity, b.angular_velocity],
        device=b.device,
    ), batches=True)


def apply_restitution(b, c, graph):
    graph.for_each_color(lambda stride, dim, cursor: wp.launch(
        k.apply_restitution, dim=dim,
        inputs=[stride, k.LANES, RESTITUTION_THRESHOLD, cursor, *_batch_lanes(c, graph), c.batch_restitution,
                c.batch_point_count, c.row_angular, c.row_mass, c.row_relative_velocity, c.row_max_impulse,
                RESTITUTION_SWEEPS],
        outputs=[c.row_impulse, b.linear_velocity, b.angular_velocity], device=b.device,
    ), batches=True)


def store_impulses(b, c, graph, broadphase):
    threads = grid_threads(c.device, graph.batch_capacity)
    wp.launch(
        k.unpack_batch_impulses, dim=threads,
        inputs=[threads, k.LANES, graph.batch_start, graph.batch_constraint, c.manifold_point_count, c.row_impulse],
        outputs=[c.contact_impulse], device=c.device,
    )
    threads = grid_threads(c.device, c.capacity)
    wp.launch(
        k.store_impulses, dim=threads,
        inputs=[threads, c.pair_count, c.pairs, c.manifold_point_count, c.manifold_normal, c.manifold_tangent,
                c.manifold_reference_position, c.manifold_reference_rotation, c.manifold_reference_gap,
                c.contact_feature,
                c.contact_local_a, c.contact_local_b, c.contact_impulse, b.prev_rotation, b.inv_mass],
        outputs=[c.prev_pairs, c.prev_point_count, c.prev_normal_body, c.prev_normal_local, c.prev_reference_position,
                 c.prev_reference_rotation, c.prev_reference_gap, c.prev_feature, c.prev_local_a, c.prev_local_b,
                 c.prev_normal_impulse, c.prev_tangent_impulse, c.history_stores],
        device=c.device,
    )
    # the broadphase rows of this step, where the next step finds its predecessors (a memcpy)
    wp.copy(c.prev_row_offset, broadphase.row_offset)
    wp.copy(c.prev_row_count, broadphase.row_count)


# Position projection after the soft step (see kernels/contact_solver.solve_contact_positions).
POSITION_ITERATIONS = 1  # a second pass: same drift and resting penetration (README)
BAUMGARTE = 0.2
LINEAR_SLOP = 0.0005  # m: per contact; a stack of 20 may sink 20 × this at most
MAX_CORRECTION = 0.2  # m per iteration


def solve_positions(b, c, graph):
    for _ in range(POSITION_ITERATIONS):
        graph.for_each_color(lambda stride, dim, cursor: wp.launch(
            k.solve_contact_positions, dim=dim,
            inputs=[stride, BAUMGARTE, LINEAR_SLOP, MAX_CORRECTION, cursor,
                    graph.color_start, graph.color_count, graph.color_order, c.pairs,
                    c.manifold_point_count, c.manifold_inv_mass, c.manifold_normal, c.contact_local_a,
                    c.contact_local_b,
                    b.inv_mass, b.inv_inertia],
            outputs=[b.position, b.rotation], device=b.device,
        ))
