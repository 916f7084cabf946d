"""Step control: the device flags that decide, inside the captured step, whether the rest of the
step runs (no buffer overflowed, something is awake), whether contacts are found once more (a
sleeping island woke) and whether the steps after it run at all (the step left every pose and
velocity finite). Launched from the fixed step in warpbody/pipeline.py."""

import warp as wp

from .common import block_begin, block_end


@wp.kernel
def open_step_guard(
    # in:
    row_overflow: wp.array(dtype=int),
    pair_overflow: wp.array(dtype=int),
    awake_count: wp.array(dtype=int),
    # out:
    guard: wp.array(dtype=int),
    steps_completed: wp.array(dtype=int),
    maybe_awake: wp.array(dtype=int),
):
    """The rest of the step runs only when no buffer overflowed (otherwise the host grows the
    buffers and re-runs the step, so no pair is ever dropped) and something is awake. With
    nothing awake, the next steps skip the broadphase too (maybe_awake), until the host wakes a
    body."""
    go = 0
    if row_overflow[0] == 0 and pair_overflow[0] == 0:
        go = 1
        if awake_count[0] == 0:
            go = 0
            maybe_awake[0] = 0
            steps_completed[0] = steps_completed[0] + 1
    guard[0] = go


@wp.kernel
def set_flag(
    # in:
    value: int,
    # out:
    flag: wp.array(dtype=int),
):
    flag[0] = value


@wp.kernel
def close_step_guard(
    # in:
    healthy: wp.array(dtype=int),
    # out:
    guard: wp.array(dtype=int),
    steps_completed: wp.array(dtype=int),
):
    """The step ran to its end: it counts only when it left everything finite (check_finite)."""
    guard[0] = 0
    if healthy[0] != 0:
        steps_completed[0] = steps_completed[0] + 1


@wp.func
def is_finite_vec3(v: wp.vec3):
    return wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])


@wp.kernel
def check_finite(
    # in:
    stride: int,
    count: wp.array(dtype=int),
    bodies: wp.array(dtype=int),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    # out:
    healthy: wp.array(dtype=int),
):
    """0 when a listed body's pose or velocity is not finite (the awake list at the end of the
    step: every body the step moved): the steps after this one do nothing, and the host rolls this
    one back (warpbody/pipeline.py)."""
    n = count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = bodies[k]
        q = body_rotation[i]
        if not (is_finite_vec3(body_position[i]) and is_finite_vec3(body_linear_velocity[i])
                and is_finite_vec3(body_angular_velocity[i]) and wp.isfinite(q[0]) and wp.isfinite(q[1])
                and wp.isfinite(q[2]) and wp.isfinite(q[3])):
            healthy[0] = 0


# -- the rollback's copy: each body a step writes is copied once, before its first write ---------
@wp.struct
class StepFields:
    """The body fields a fixed step writes (warpbody/bodies.py: every field but
    STEP_CONSTANT_FIELDS and STEP_REDERIVED_FIELDS), live or their copies."""

    position: wp.array(dtype=wp.vec3)
    rotation: wp.array(dtype=wp.quat)
    linear_velocity: wp.array(dtype=wp.vec3)
    angular_velocity: wp.array(dtype=wp.vec3)
    activation_state: wp.array(dtype=int)
    awake: wp.array(dtype=int)
    sleep_timer: wp.array(dtype=float)
    sleep_linear_velocity: wp.array(dtype=wp.vec3)
    sleep_angular_velocity: wp.array(dtype=wp.vec3)
    sleep_drift_steps: wp.array(dtype=int)
    island: wp.array(dtype=int)
    prev_position: wp.array(dtype=wp.vec3)
    prev_rotation: wp.array(dtype=wp.quat)
    delta_rotation: wp.array(dtype=wp.vec3)


@wp.func
def copy_step_fields(src: StepFields, dst: StepFields, i: int):
    dst.position[i] = src.position[i]
    dst.rotation[i] = src.rotation[i]
    dst.linear_velocity[i] = src.linear_velocity[i]
    dst.angular_velocity[i] = src.angular_velocity[i]
    dst.activation_state[i] = src.activation_state[i]
    dst.awake[i] = src.awake[i]
    dst.sleep_timer[i] = src.sleep_timer[i]
    dst.sleep_linear_velocity[i] = src.sleep_linear_velocity[i]
    dst.sleep_angular_velocity[i] = src.sleep_angular_velocity[i]
    dst.sleep_drift_steps[i] = src.sleep_drift_steps[i]
    dst.island[i] = src.island[i]
    dst.prev_position[i] = src.prev_position[i]
    dst.prev_rotation[i] = src.prev_rotation[i]
    dst.delta_rotation[i] = src.delta_rotation[i]


@wp.func
def back_up_body(i: int, serial: int, stamp: wp.array(dtype=int), live: StepFields, backup: StepFields):
    """Copy body i unless this step copied it already (its stamp is the step's serial)."""
    if stamp[i] != serial:
        stamp[i] = serial
        copy_step_fields(live, backup, i)


@wp.kernel
def next_step_serial(
    # out:
    serial: wp.array(dtype=int),
):
    serial[0] = serial[0] + 1


@wp.kernel
def back_up_listed(
    # in:
    stride: int,
    count: wp.array(dtype=int),
    bodies: wp.array(dtype=int),
    serial: wp.array(dtype=int),
    # bodies:
    live: StepFields,
    # out:
    backup: StepFields,
    stamp: wp.array(dtype=int),
):
    """The bodies of a device list (the awake list) before the step writes them."""
    n = count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        back_up_body(bodies[k], serial[0], stamp, live, backup)


@wp.kernel
def back_up_interpolated(
    # in:
    stride: int,
    parity: wp.array(dtype=int),
    lists: wp.array2d(dtype=int),
    counts: wp.array(dtype=int),
    serial: wp.array(dtype=int),
    # bodies:
    live: StepFields,
    # out:
    backup: StepFields,
    stamp: wp.array(dtype=int),
):
    """The bodies of the interpolation list (their step-start poses are written first)."""
    p = parity[0]
    n = counts[p]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        back_up_body(lists[p, k], serial[0], stamp, live, backup)


@wp.kernel
def restore_backed_up(
    # in:
    stride: int,
    count: int,
    serial: wp.array(dtype=int),
    stamp: wp.array(dtype=int),
    backup: StepFields,
    # out:
    live: StepFields,
):
    """The rollback: every body the failed step copied gets its copy back."""
    for i in range(block_begin(wp.tid(), count, stride), block_end(wp.tid(), count, stride)):
        if stamp[i] == serial[0]:
            copy_step_fields(backup, live, i)
