"""Host side of the integration stage (kernels/integrate.py)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from .kernels import integrate as k
from .launch import grid_threads

if TYPE_CHECKING:
    from .bodies import BodyStorage
    from .broadphase import Broadphase
    from .contacts import ContactBuffers


def integrate_velocities(bodies: BodyStorage, dt: wp.array, substeps: int, gravity: np.ndarray,
                         contacts: ContactBuffers, broadphase: Broadphase, warm_start_delta: bool,
                         has_joints: bool = True) -> None:
    """``contacts``: the contact buffers, whose per-body free velocities and joint shares give the
    warm start of substeps after the first;
    ``broadphase``: the broadphase, whose list of this step's awake bodies is what gets integrated;
    ``has_joints``: False leaves the joint shares out (the world has no constraints)."""
    threads = grid_threads(bodies.device, bodies.capacity)
    wp.launch(
        k.integrate_velocities,
        dim=threads,
        inputs=[
            threads, broadphase.awake_count, broadphase.awake_list, dt, substeps, wp.vec3(*gravity),
            int(warm_start_delta), int(has_joints),
            bodies.rotation, bodies.inv_mass, bodies.inertia, bodies.inv_inertia, bodies.force, bodies.torque,
            bodies.linear_damping, bodies.angular_damping, bodies.awake,
        ],
        outputs=[bodies.linear_velocity, bodies.angular_velocity, contacts.free_linear_velocity,
                 contacts.free_angular_velocity, contacts.joint_delta_linear, contacts.joint_delta_angular,
                 contacts.joint_warm_linear, contacts.joint_warm_angular],
        device=bodies.device,
    )


def integrate_positions(bodies: BodyStorage, dt: wp.array, substeps: int, broadphase: Broadphase) -> None:
    threads = grid_threads(bodies.device, bodies.capacity)
    wp.launch(
        k.integrate_positions,
        dim=threads,
        inputs=[threads, broadphase.awake_count, broadphase.awake_list, dt, substeps,
                bodies.inv_mass, bodies.linear_velocity, bodies.angular_velocity, bodies.awake],
        outputs=[bodies.position, bodies.rotation, bodies.delta_rotation],
        device=bodies.device,
    )


def store_previous_transforms(bodies: BodyStorage, interp: Interpolation) -> None:
    """``interp``: the Interpolation, whose list holds every body that may have moved."""
    threads = grid_threads(bodies.device, bodies.capacity)
    wp.launch(k.store_previous_transforms, dim=threads,
              inputs=[threads, interp.parity, interp.lists, interp.counts, bodies.position, bodies.rotation],
              outputs=[bodies.prev_position, bodies.prev_rotation, bodies.delta_rotation], device=bodies.device)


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

    # -- state, for save_state / restore_state (warpbody/snapshot.py) ---------------------------
    def state_arrays(self):
        """Every buffer: the list of bodies to blend is state."""
        return {"pending": self.pending, "lists": self.lists, "counts": self.counts, "parity": self.parity}

    def state_host(self):
        """The body capacity."""
        return {"capacity": self.capacity}

    def load_state_host(self, host):
        """Reallocate at the snapshot's body capacity when it differs (True then)."""
        if int(host["capacity"]) == self.capacity:
            return False
        self.resize(int(host["capacity"]))
        return True


def mark_moving_bodies(bodies: BodyStorage, interp: Interpolation, broadphase: Broadphase) -> None:
    """``broadphase``: the broadphase, whose awake list holds the bodies that move this step."""
    threads = grid_threads(interp.device, interp.capacity)
    wp.launch(k.mark_moving_bodies, dim=threads,
              inputs=[threads, broadphase.awake_count, broadphase.awake_list, interp.parity],
              outputs=[interp.pending, interp.lists, interp.counts, bodies.delta_rotation], device=interp.device)


def interpolate_transforms(bodies: BodyStorage, interp: Interpolation, alpha: wp.array) -> None:
    threads = grid_threads(bodies.device, bodies.capacity)
    wp.launch(
        k.interpolate_transforms,
        dim=threads,
        inputs=[threads, alpha, interp.parity, bodies.prev_position, bodies.prev_rotation, bodies.position,
                bodies.rotation],
        outputs=[interp.pending, interp.lists, interp.counts, bodies.interp_position, bodies.interp_rotation],
        device=bodies.device,
    )
    wp.launch(k.flip_interpolation_lists, dim=1, outputs=[interp.parity, interp.counts], device=bodies.device)


def clear_forces(bodies: BodyStorage) -> None:
    bodies.force.zero_()
    bodies.torque.zero_()
