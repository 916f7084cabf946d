"""Host side of the contact solver (kernels/contact_solver.py): prepare the manifolds, build the
16-lane batches after coloring, warm start, solve, relax, restitution, and store the impulses for
the next step. The buffers it reads and writes are declared in warpbody/contacts.py."""

from __future__ import annotations

from typing import TYPE_CHECKING

import warp as wp

from .kernels import contact_solver as k
from .launch import grid_threads

if TYPE_CHECKING:
    from .bodies import BodyStorage
    from .broadphase import Broadphase
    from .constraint_graph import ConstraintGraph
    from .contacts import ContactBuffers

# Contact rows are rigid (hertz 0 → no soft bias; the position projection removes penetration):
# Box2D's 30 Hz soft contacts let a tower of 20 buckle (docs/INTERNALS.md, "Contacts and the solver"). The
# soft path stays for rows that want it (joints with CFM/ERP).
CONTACT_HERTZ = 0.0
CONTACT_DAMPING_RATIO = 10.0
CONTACT_HERTZ_CAP = 0.125  # × the substep rate
MAX_PUSH_VELOCITY = 3.0  # m/s
MANIFOLD_SWEEPS = 4  # Gauss–Seidel sweeps over a manifold's points per visit
RELAX_SWEEPS = 2  # the relax pass (no bias) starts from the solve pass: fewer sweeps
RESTITUTION_THRESHOLD = 1.0  # m/s
RESTITUTION_SWEEPS = 8  # Gauss–Seidel sweeps over a manifold's points in the restitution pass

def prepare_contacts(bodies: BodyStorage, contacts: ContactBuffers, dt: wp.array, substeps: int) -> None:
    threads = grid_threads(bodies.device, contacts.capacity)
    wp.launch(
        k.prepare_contacts, dim=threads,
        inputs=[threads, dt, substeps, CONTACT_HERTZ, CONTACT_DAMPING_RATIO, CONTACT_HERTZ_CAP,
                contacts.pair_count, contacts.pairs, contacts.pair_children, contacts.manifold_point_count,
                contacts.manifold_normal, contacts.contact_point_a, contacts.contact_point_b, contacts.contact_feature,
                contacts.manifold_previous, contacts.manifold_cached, contacts.prev_pairs, contacts.prev_point_count,
                contacts.prev_feature, contacts.prev_local_a, contacts.prev_normal_impulse,
                contacts.prev_tangent_impulse,
                bodies.position, bodies.rotation, bodies.inv_mass, bodies.friction, bodies.restitution, bodies.awake,
                bodies.shape_type, bodies.shape_params, bodies.hulls.arrays.compound_span, bodies.hulls.child_material],
        outputs=[contacts.constraint_active, contacts.manifold_inv_mass, contacts.manifold_tangent,
                 contacts.manifold_friction, contacts.manifold_restitution, contacts.manifold_soft,
                 contacts.contact_local_a, contacts.contact_local_b, contacts.contact_impulse],
        device=bodies.device,
    )


def build_batches(bodies: BodyStorage, contacts: ContactBuffers, graph: ConstraintGraph) -> None:
    """After coloring: each color's manifolds transposed into batches of lanes, with their rows."""
    threads = grid_threads(bodies.device, graph.batch_capacity)
    wp.launch(
        k.build_contact_batches, dim=threads,
        inputs=[threads, k.LANES, int(graph.num_worlds > 1), graph.batch_start, graph.batch_constraint, contacts.pairs,
                contacts.manifold_point_count, contacts.manifold_inv_mass, contacts.manifold_normal,
                contacts.manifold_tangent, contacts.manifold_friction, contacts.manifold_restitution,
                contacts.manifold_soft, contacts.contact_point_a, contacts.contact_point_b,
                contacts.contact_separation, contacts.contact_impulse,
                bodies.position, bodies.rotation, bodies.linear_velocity, bodies.angular_velocity, bodies.inv_inertia],
        outputs=[contacts.batch_body_a, contacts.batch_body_b, contacts.batch_inv_mass_a, contacts.batch_inv_mass_b,
                 contacts.batch_basis, contacts.batch_friction, contacts.batch_restitution, contacts.batch_soft,
                 contacts.batch_point_count, contacts.batch_passes, contacts.batch_lane_pass, contacts.row_angular,
                 contacts.row_mass, contacts.row_impulse, contacts.row_separation, contacts.row_max_impulse,
                 contacts.row_relative_velocity, contacts.batch_inertia],
        device=bodies.device,
    )


def _batch_lanes(contacts: ContactBuffers, graph: ConstraintGraph) -> list:
    return [graph.batch_start, contacts.batch_passes, contacts.batch_lane_pass, contacts.batch_body_a,
            contacts.batch_body_b, contacts.batch_inv_mass_a, contacts.batch_inv_mass_b, contacts.batch_basis]


def warm_start(bodies: BodyStorage, contacts: ContactBuffers, graph: ConstraintGraph) -> None:
    graph.for_each_color(lambda stride, dim, cursor: wp.launch(
        k.warm_start_contacts, dim=dim,
        inputs=[stride, cursor, *_batch_lanes(contacts, graph), contacts.batch_point_count, contacts.row_angular,
                contacts.row_impulse],
        outputs=[bodies.linear_velocity, bodies.angular_velocity], device=bodies.device,
    ), batches=True)


def solve(bodies: BodyStorage, contacts: ContactBuffers, graph: ConstraintGraph, dt: wp.array, substeps: int,
          use_bias: bool) -> None:
    graph.for_each_color(lambda stride, dim, cursor: wp.launch(
        k.solve_contacts, dim=dim,
        inputs=[stride, int(use_bias), dt, substeps, MAX_PUSH_VELOCITY,
                MANIFOLD_SWEEPS if use_bias else RELAX_SWEEPS, cursor, *_batch_lanes(contacts, graph),
                contacts.batch_friction, contacts.batch_soft, contacts.batch_point_count, contacts.row_angular,
                contacts.row_mass, contacts.row_separation,
                bodies.position, bodies.prev_position, bodies.delta_rotation],
        outputs=[contacts.row_impulse, contacts.row_max_impulse, bodies.linear_velocity, bodies.angular_velocity],
        device=bodies.device,
    ), batches=True)


def apply_restitution(bodies: BodyStorage, contacts: ContactBuffers, graph: ConstraintGraph) -> None:
    graph.for_each_color(lambda stride, dim, cursor: wp.launch(
        k.apply_restitution, dim=dim,
        inputs=[stride, k.LANES, RESTITUTION_THRESHOLD, cursor, *_batch_lanes(contacts, graph),
                contacts.batch_restitution, contacts.batch_point_count, contacts.row_angular, contacts.row_mass,
                contacts.row_relative_velocity, contacts.row_max_impulse, RESTITUTION_SWEEPS],
        outputs=[contacts.row_impulse, bodies.linear_velocity, bodies.angular_velocity], device=bodies.device,
    ), batches=True)


def store_impulses(bodies: BodyStorage, contacts: ContactBuffers, graph: ConstraintGraph,
                   broadphase: Broadphase) -> None:
    threads = grid_threads(contacts.device, graph.batch_capacity)
    wp.launch(
        k.unpack_batch_impulses, dim=threads,
        inputs=[threads, k.LANES, graph.batch_start, graph.batch_constraint, contacts.manifold_point_count,
                contacts.row_impulse],
        outputs=[contacts.contact_impulse], device=contacts.device,
    )
    threads = grid_threads(contacts.device, contacts.capacity)
    wp.launch(
        k.store_impulses, dim=threads,
        inputs=[threads, contacts.pair_count, contacts.pairs, contacts.manifold_point_count, contacts.manifold_normal,
                contacts.manifold_tangent, contacts.manifold_reference_position, contacts.manifold_reference_rotation,
                contacts.manifold_reference_gap, contacts.contact_feature, contacts.contact_local_a,
                contacts.contact_local_b, contacts.contact_impulse,
                bodies.prev_rotation, bodies.inv_mass],
        outputs=[contacts.prev_pairs, contacts.prev_point_count, contacts.prev_normal_body, contacts.prev_normal_local,
                 contacts.prev_reference_position, contacts.prev_reference_rotation, contacts.prev_reference_gap,
                 contacts.prev_feature, contacts.prev_local_a, contacts.prev_local_b, contacts.prev_normal_impulse,
                 contacts.prev_tangent_impulse, contacts.history_stores],
        device=contacts.device,
    )
    # the broadphase rows of this step, where the next step finds its predecessors (a memcpy)
    wp.copy(contacts.prev_row_offset, broadphase.row_offset)
    wp.copy(contacts.prev_row_count, broadphase.pairs_per_row(bodies))
    wp.copy(contacts.prev_pair_children, contacts.pair_children)


# Position projection after the soft step (see kernels/contact_solver.solve_contact_positions).
POSITION_ITERATIONS = 1  # a second pass: same drift and resting penetration (docs/INTERNALS.md, "Contacts and the solver")
BAUMGARTE = 0.2
LINEAR_SLOP = 0.0005  # m: per contact; a stack of 20 may sink 20 × this at most
MAX_CORRECTION = 0.2  # m per iteration


def solve_positions(bodies: BodyStorage, contacts: ContactBuffers, graph: ConstraintGraph) -> None:
    for _ in range(POSITION_ITERATIONS):
        graph.for_each_color(lambda stride, dim, cursor: wp.launch(
            k.solve_contact_positions, dim=dim,
            inputs=[stride, BAUMGARTE, LINEAR_SLOP, MAX_CORRECTION, cursor,
                    graph.color_start, graph.color_count, graph.color_order, contacts.pairs,
                    contacts.manifold_point_count, contacts.manifold_inv_mass, contacts.manifold_normal,
                    contacts.contact_local_a, contacts.contact_local_b,
                    bodies.inv_mass, bodies.inv_inertia],
            outputs=[bodies.position, bodies.rotation], device=bodies.device,
        ))
