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
    count: int,
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_shape_type: wp.array(dtype=int),
    # out:
    healthy: wp.array(dtype=int),
):
    """0 when a body's pose or velocity is not finite: the steps after this one do nothing, and
    the host rolls this one back (warpbody/pipeline.py)."""
    for i in range(block_begin(wp.tid(), count, stride), block_end(wp.tid(), count, stride)):
        q = body_rotation[i]
        if body_shape_type[i] >= 0 and not (is_finite_vec3(body_position[i]) and is_finite_vec3(body_linear_velocity[i])
                and is_finite_vec3(body_angular_velocity[i]) and wp.isfinite(q[0]) and wp.isfinite(q[1])
                and wp.isfinite(q[2]) and wp.isfinite(q[3])):
            healthy[0] = 0
