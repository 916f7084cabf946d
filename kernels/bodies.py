"""Batch access to body storage: scatter values and impulses into slots chosen by index."""

import warp as wp

from .common import world_inv_inertia_mul


@wp.kernel
def scatter_vec3(
    # in:
    indices: wp.array(dtype=int),
    values: wp.array(dtype=wp.vec3),
    # out:
    out: wp.array(dtype=wp.vec3),
):
    k = wp.tid()
    out[indices[k]] = values[k]


@wp.kernel
def scatter_quat(
    # in:
    indices: wp.array(dtype=int),
    values: wp.array(dtype=wp.quat),
    # out:
    out: wp.array(dtype=wp.quat),
):
    k = wp.tid()
    out[indices[k]] = wp.normalize(values[k])


@wp.kernel
def accumulate_vec3(
    # in:
    indices: wp.array(dtype=int),
    values: wp.array(dtype=wp.vec3),
    # out:
    out: wp.array(dtype=wp.vec3),
):
    k = wp.tid()
    wp.atomic_add(out, indices[k], values[k])


@wp.kernel
def apply_impulses(
    # in:
    indices: wp.array(dtype=int),
    impulses: wp.array(dtype=wp.vec3),
    points: wp.array(dtype=wp.vec3),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_inv_mass: wp.array(dtype=float),
    body_inv_inertia: wp.array(dtype=wp.vec3),
    # out:
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
):
    """Impulse J [N s] at world point p: Δv = J/m, Δω = I⁻¹ (r × J). Atomic: indices may repeat."""
    k = wp.tid()
    i = indices[k]
    inv_m = body_inv_mass[i]
    if inv_m == 0.0:
        return
    j = impulses[k]
    r = points[k] - body_position[i]
    wp.atomic_add(body_linear_velocity, i, inv_m * j)
    wp.atomic_add(
        body_angular_velocity, i, world_inv_inertia_mul(body_rotation[i], body_inv_inertia[i], wp.cross(r, j))
    )


@wp.kernel
def apply_forces_at_points(
    # in:
    indices: wp.array(dtype=int),
    forces: wp.array(dtype=wp.vec3),
    points: wp.array(dtype=wp.vec3),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    # out:
    body_force: wp.array(dtype=wp.vec3),
    body_torque: wp.array(dtype=wp.vec3),
):
    k = wp.tid()
    i = indices[k]
    f = forces[k]
    wp.atomic_add(body_force, i, f)
    wp.atomic_add(body_torque, i, wp.cross(points[k] - body_position[i], f))
