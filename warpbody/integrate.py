"""Host side of the integration stage (kernels/integrate.py)."""

import numpy as np
import warp as wp

from .kernels import integrate as k
from .launch import grid_threads


def integrate_velocities(b, dt, substeps, gravity, c, bp, warm_start_delta, has_joints=True):
    """``c``: the contact buffers, whose per-body free velocities and joint shares give the
    warm start of substeps after the first;
    ``bp``: the broadphase, whose list of this step's awake bodies is what gets integrated;
    ``has_joints``: False leaves the joint shares out (the world has no constraints)."""
    threads = grid_threads(b.device, b.capacity)
    wp.launch(
        k.integrate_velocities,
        dim=threads,
        inputs=[
            threads, bp.awake_count, bp.awake_list, dt, substeps, wp.vec3(*gravity), b.rotation,
            b.inv_mass, b.inertia, b.inv_inertia, b.force, b.torque, b.linear_damping, b.angular_damping, b.awake,
            int(warm_start_delta), int(has_joints),
        ],
        outputs=[b.linear_velocity, b.angular_velocity, c.free_linear_velocity, c.free_angular_velocity,
                 c.joint_delta_linear, c.joint_delta_angular, c.joint_warm_linear, c.joint_warm_angular],
        device=b.device,
    )


def integrate_positions(b, dt, substeps, bp):
    threads = grid_threads(b.device, b.capacity)
    wp.launch(
        k.integrate_positions,
        dim=threads,
        inputs=[threads, bp.awake_count, bp.awake_list, dt, substeps, b.inv_mass, b.linear_velocity,
                b.angular_velocity, b.awake],
        outputs=[b.position, b.rotation, b.delta_rotation],
        device=b.device,
    )


def store_previous_transforms(b, interp):
    """``interp``: the Interpolation, whose list holds every body that may have moved."""
    threads = grid_threads(b.device, b.capacity)
    wp.launch(k.store_previous_transforms, dim=threads,
              inputs=[threads, interp.parity, interp.lists, interp.counts, b.position, b.rotation],
              outputs=[b.prev_position, b.prev_rotation, b.delta_rotation], device=b.device)


class Interpolation:
    """The bodies whose interpolated pose may lag their pose, so that ``step()`` blends only those
    (a sleeping world then costs nothing here).

    ==========  ======  =====  ===============================================================
    buffer      shape   dtype  meaning
    ==========  ======  =====  ===============================================================
    pending     (B,)    int32  1 while the body is on the list
    lists       (2, B)  int32  the list, and the one the next call fills (swapped by parity)
    counts      (2,)    int32  their lengths
    parity      (1,)    int32  which of the two is current
    ==========  ======  =====  ===============================================================
    """

    def __init__(self, device, body_capacity):
        self.device = device
        self.parity = wp.zeros(1, dtype=int, device=device)
        self.resize(body_capacity)

    def resize(self, body_capacity):
        """Every slot goes on the list once: the next call settles them all."""
        d, B = self.device, int(body_capacity)
        self.capacity = B
        self.pending = wp.ones(B, dtype=int, device=d)
        lists = np.zeros((2, B), np.int32)
        lists[0] = np.arange(B)
        self.lists = wp.array(lists, dtype=int, device=d)
        self.counts = wp.array([B, 0], dtype=int, device=d)
        self.parity.zero_()


def mark_moving_bodies(b, interp, bp):
    """``bp``: the broadphase, whose awake list holds the bodies that move this step."""
    threads = grid_threads(interp.device, interp.capacity)
    wp.launch(k.mark_moving_bodies, dim=threads, inputs=[threads, bp.awake_count, bp.awake_list, interp.parity],
              outputs=[interp.pending, interp.lists, interp.counts, b.delta_rotation], device=interp.device)


def interpolate_transforms(b, interp, alpha):
    threads = grid_threads(b.device, b.capacity)
    wp.launch(
        k.interpolate_transforms,
        dim=threads,
        inputs=[threads, alpha, interp.parity, b.prev_position, b.prev_rotation, b.position, b.rotation],
        outputs=[interp.pending, interp.lists, interp.counts, b.interp_position, b.interp_rotation],
        device=b.device,
    )
    wp.launch(k.flip_interpolation_lists, dim=1, outputs=[interp.parity, interp.counts], device=b.device)


def clear_forces(b):
    b.force.zero_()
    b.torque.zero_()
