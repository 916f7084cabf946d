"""Step control: the device flags that decide, inside the captured step, whether the rest of the
step runs (no buffer overflowed, something is awake) and whether contacts are found once more
(a sleeping island woke). Launched from the fixed step in warpbody/pipeline.py."""

import warp as wp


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
    # out:
    guard: wp.array(dtype=int),
    steps_completed: wp.array(dtype=int),
):
    guard[0] = 0
    steps_completed[0] = steps_completed[0] + 1
