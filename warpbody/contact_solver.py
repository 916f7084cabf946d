"""Host side of the contact solver (kernels/contact_solver.py): prepare the manifolds, build the
16-lane batches after coloring, warm start, solve, relax, restitution, and store the impulses for
the next step. The buffers it reads and writes are declared in warpbody/contacts.py."""

import warp as wp

from .kernels import contact_solver as k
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
