"""Integration stage: velocities (gravity, user forces, gyroscopic term) and positions.

Linear motion is semi-implicit Euler. Angular motion keeps the world angular momentum
L = R I Rᵀ ω and solves, by a short fixed-point iteration, for the ω that is consistent with the
rotation at the *end* of the substep: ω' = R' I⁻¹ R'ᵀ L with R' = exp(h ω') R. For a torque-free
body L is then conserved to round-off (so |L| stays put and a spin near the intermediate axis flips,
the Dzhanibekov effect), where explicit Euler gains energy and implicit Euler loses |L|.
"""

import warp as wp

from .common import (
    block_begin,
    block_end,
    quat_integrate,
    quat_slerp,
    world_inertia_mul,
    world_inv_inertia_mul,
)

GYRO_ITERATIONS = wp.constant(4)


@wp.kernel
def integrate_velocities(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    dt: wp.array(dtype=float),
    substeps: int,
    gravity: wp.vec3,
    warm_start_delta: int,
    has_joints: int,
    # bodies:
    body_rotation: wp.array(dtype=wp.quat),
    body_inv_mass: wp.array(dtype=float),
    body_inertia: wp.array(dtype=wp.vec3),
    body_inv_inertia: wp.array(dtype=wp.vec3),
    body_force: wp.array(dtype=wp.vec3),
    body_torque: wp.array(dtype=wp.vec3),
    body_linear_damping: wp.array(dtype=float),
    body_angular_damping: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    # out:
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    free_linear_velocity: wp.array(dtype=wp.vec3),
    free_angular_velocity: wp.array(dtype=wp.vec3),
    joint_delta_linear: wp.array(dtype=wp.vec3),
    joint_delta_angular: wp.array(dtype=wp.vec3),
    joint_warm_linear: wp.array(dtype=wp.vec3),
    joint_warm_angular: wp.array(dtype=wp.vec3),
):
    """Also warm-starts substeps after the first. What the contacts did to a body's velocity in the
    last substep (its velocity now, minus its free velocity then, minus what the joints did) is the
    effect of their final impulses through their rows, which are fixed for the step: adding it again
    equals a warm-start pass over every manifold, at a per-body cost. The joints' warm start (their
    impulses through their rows at the new poses, stored by their relax pass) comes the same way."""
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        inv_m = body_inv_mass[i]
        if inv_m == 0.0 or body_awake[i] == 0:
            continue
        contact_dv = wp.vec3(0.0)
        contact_dw = wp.vec3(0.0)
        if warm_start_delta != 0:
            contact_dv = body_linear_velocity[i] - free_linear_velocity[i]
            contact_dw = body_angular_velocity[i] - free_angular_velocity[i]
            if has_joints != 0:
                contact_dv -= joint_delta_linear[i]
                contact_dw -= joint_delta_angular[i]
        h = dt[0] / float(substeps)
        v = body_linear_velocity[i] + h * (gravity + inv_m * body_force[i])
        lin_damping = body_linear_damping[i]
        if lin_damping != 0.0:  # pow is most of this kernel's cost, and damping is mostly off
            v = v * wp.pow(1.0 - lin_damping, h)

        inertia = body_inertia[i]
        inv_inertia = body_inv_inertia[i]
        w = body_angular_velocity[i]
        wn = w
        if inertia[0] == inertia[1] and inertia[1] == inertia[2]:
            # spherical inertia: no gyroscopic torque, nothing to iterate, no rotation needed
            wn = w + (h * inv_inertia[0]) * body_torque[i]
        else:
            q = body_rotation[i]
            L = world_inertia_mul(q, inertia, w) + h * body_torque[i]
            for _k in range(GYRO_ITERATIONS):
                wn = world_inv_inertia_mul(quat_integrate(q, wn, h), inv_inertia, L)
        ang_damping = body_angular_damping[i]
        if ang_damping != 0.0:
            wn = wn * wp.pow(1.0 - ang_damping, h)

        free_linear_velocity[i] = v
        free_angular_velocity[i] = wn
        # the joints' warm start (stored by their last relax) opens this substep's joint share
        jv = wp.vec3(0.0)
        jw = wp.vec3(0.0)
        if warm_start_delta != 0 and has_joints != 0:
            jv = joint_warm_linear[i]
            jw = joint_warm_angular[i]
        v = v + contact_dv + jv
        wn = wn + contact_dw + jw
        if has_joints != 0:  # without joints these stay zero
            joint_delta_linear[i] = jv
            joint_delta_angular[i] = jw
            joint_warm_linear[i] = wp.vec3(0.0)
            joint_warm_angular[i] = wp.vec3(0.0)
        body_linear_velocity[i] = v
        body_angular_velocity[i] = wn


@wp.kernel
def integrate_positions(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    dt: wp.array(dtype=float),
    substeps: int,
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_awake: wp.array(dtype=int),
    # out:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_delta_rotation: wp.array(dtype=wp.vec3),
):
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        if body_inv_mass[i] == 0.0 or body_awake[i] == 0:
            continue
        h = dt[0] / float(substeps)
        w = body_angular_velocity[i]
        body_position[i] = body_position[i] + h * body_linear_velocity[i]
        body_rotation[i] = quat_integrate(body_rotation[i], w, h)
        body_delta_rotation[i] = body_delta_rotation[i] + h * w


@wp.kernel
def store_previous_transforms(
    # in:
    stride: int,
    parity: wp.array(dtype=int),
    lists: wp.array2d(dtype=int),
    counts: wp.array(dtype=int),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    # out:
    body_prev_position: wp.array(dtype=wp.vec3),
    body_prev_rotation: wp.array(dtype=wp.quat),
    body_delta_rotation: wp.array(dtype=wp.vec3),
):
    """The step-start pose. Only bodies on the interpolation list can have moved since the last
    one (any other has prev = pose and no rotation since: it has not moved since it came to rest,
    was created or was teleported), and a body about to move is on it or at rest."""
    p = parity[0]
    n = counts[p]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = lists[p, k]
        body_prev_position[i] = body_position[i]
        body_prev_rotation[i] = body_rotation[i]
        body_delta_rotation[i] = wp.vec3(0.0)


@wp.kernel
def mark_moving_bodies(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    parity: wp.array(dtype=int),
    # out:
    pending: wp.array(dtype=int),
    lists: wp.array2d(dtype=int),
    counts: wp.array(dtype=int),
    body_delta_rotation: wp.array(dtype=wp.vec3),
):
    """A body that moves this step needs interpolating until a call finds it at rest. Its
    rotation since the step start starts at zero (also for an awake body so slow that its pose
    did not change in float32, which has left the list)."""
    p = parity[0]
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        body_delta_rotation[i] = wp.vec3(0.0)
        if pending[i] == 0:
            pending[i] = 1
            lists[p, wp.atomic_add(counts, p, 1)] = i


@wp.kernel
def interpolate_transforms(
    # in:
    stride: int,
    alpha: wp.array(dtype=float),
    parity: wp.array(dtype=int),
    # bodies:
    body_prev_position: wp.array(dtype=wp.vec3),
    body_prev_rotation: wp.array(dtype=wp.quat),
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    # out:
    pending: wp.array(dtype=int),
    lists: wp.array2d(dtype=int),
    counts: wp.array(dtype=int),
    body_interp_position: wp.array(dtype=wp.vec3),
    body_interp_rotation: wp.array(dtype=wp.quat),
):
    """Blends the pending bodies' last two poses. One that did not move in the last step lands on
    its pose and leaves the list; the others carry over to the other list (swapped by parity)."""
    p = parity[0]
    n = counts[p]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = lists[p, k]
        x0 = body_prev_position[i]
        x1 = body_position[i]
        q0 = body_prev_rotation[i]
        q1 = body_rotation[i]
        if x0 == x1 and q0 == q1:
            body_interp_position[i] = x1
            body_interp_rotation[i] = q1
            pending[i] = 0
            continue
        t = alpha[0]
        body_interp_position[i] = wp.lerp(x0, x1, t)
        body_interp_rotation[i] = quat_slerp(q0, q1, t)
        lists[1 - p, wp.atomic_add(counts, 1 - p, 1)] = i


@wp.kernel
def flip_interpolation_lists(
    # out:
    parity: wp.array(dtype=int),
    counts: wp.array(dtype=int),
):
    p = parity[0]
    counts[p] = 0
    parity[0] = 1 - p

