"""Islands and sleeping (Bullet's activation states), data-parallel.

After the solve, each awake body's sleep timer runs while it is slower than its thresholds (and,
under gravity, touches something or hangs from a joint: a body in free flight never falls asleep,
even at the apex of a slow throw) and is not accelerating: its velocities stay within
SLEEP_LINEAR_DRIFT / SLEEP_ANGULAR_DRIFT of those of the timer's first step (kept per body in
sleep_linear_velocity / sleep_angular_velocity) in all but SLEEP_DRIFT_STEPS - 1 steps of the window. Speed alone froze a 5° pendulum mid-swing; the
window's start, not the last step, is the reference so that a slow deceleration adds up and
per-step jitter does not; a zeroed timer (a wake, a host write) opens a fresh window.

Islands are the connected components of the contact and joint graph over the step's awake dynamic
bodies, found by parallel union-find (hook the larger root under the smaller with ``atomic_min``,
then compress, until nothing changes); the label of a body is the lowest slot of its island, so
the result is deterministic. An island sleeps when none of its members is ACTIVE or
DISABLE_DEACTIVATION; its bodies keep the label while asleep.

Every pass but the wake pass walks the awake list (and the step's pairs), so a world of sleeping
islands with one awake costs what that island costs. The wake pass finds a sleeping island by its
label in one pass over all slots, and runs only in a step that wakes one (the wake request). This
is Bullet's rule (contact merges the islands; one active member keeps all awake). Two places ask:
- before the solver (request_contact_wakes): an ACTIVE or DISABLE_DEACTIVATION body touching a
  sleeping one; the woken bodies join this step, whose contact search then runs again;
- after the islands are known (request_wakes): an island that stays awake and touches, or is
  jointed to, a sleeping body; the woken bodies simulate from the next step.

States: a body whose timer passed the deactivation time is WANTS_DEACTIVATION (update_sleep_timers)
and stays so while its island is kept awake; the island sleeps in the step in which no member is
ACTIVE or DISABLE_DEACTIVATION (Bullet's updateActivationState sets WANTS_DEACTIVATION at the end
of a step and its island pass sleeps the island at the start of the next, so there a lone body
shows WANTS_DEACTIVATION for one step; here it goes straight to ISLAND_SLEEPING). Static bodies
are ISLAND_SLEEPING from creation, as in Bullet: every kernel here tells them by inv_mass == 0
(in_islands, request_wake, wake_marked_islands), never by their state.
"""

import warp as wp

from .common import SHAPE_NONE, block_begin, block_end
from .step import StepFields, back_up_body

ACTIVE_TAG = wp.constant(1)
ISLAND_SLEEPING = wp.constant(2)
WANTS_DEACTIVATION = wp.constant(3)
DISABLE_DEACTIVATION = wp.constant(4)
DISABLE_SIMULATION = wp.constant(5)

TOUCH_DISTANCE = wp.constant(0.005)  # m: a contact point this close counts as touching
# Not accelerating: while the sleep timer runs, a body's velocities stay this close to the ones it
# started with (update_sleep_timers). Measured over 2 s windows at 60 Hz: a 5° pendulum of 1 m
# swings through 0.27 m/s and 0.27 rad/s, a plank rocking 5° on a ball 0.3 rad/s; resting stacks
# drift far less once settled (a 20-box tower's sway 0.03 m/s and 0.003 rad/s, a 20-row pyramid
# 0.006 m/s, a settled pile of 200 boxes 0.001 rad/s). Between the two, with margin either way.
SLEEP_LINEAR_DRIFT = wp.constant(0.1)  # m/s
SLEEP_ANGULAR_DRIFT = wp.constant(0.05)  # rad/s
# steps of one window in which the velocities must have drifted past that to restart the timer:
# a dense pile's contacts can kick a body past it for a step (measured with issue 17's first
# contact lever arms: 74 kicks in 11 s among 200 boxes at rest, 6 lasting two steps, and the pile
# slept after 20 s instead of 4; with today's lever arms the 200- and 400-box piles sleep at the
# same step with 1 or 3), each kick keeping the whole island awake another 2 s; a swing or a rock
# drifts past it step after step
SLEEP_DRIFT_STEPS = wp.constant(3)
FIND_LIMIT = wp.constant(1 << 20)


@wp.func
def in_islands(i: int, body_inv_mass: wp.array(dtype=float), body_shape_type: wp.array(dtype=int),
               body_activation_state: wp.array(dtype=int)):
    """Static bodies, free slots and DISABLE_SIMULATION bodies never join an island."""
    return (body_inv_mass[i] > 0.0 and body_shape_type[i] != SHAPE_NONE
            and body_activation_state[i] != DISABLE_SIMULATION)


@wp.func
def in_step_islands(i: int, body_inv_mass: wp.array(dtype=float), body_shape_type: wp.array(dtype=int),
              body_activation_state: wp.array(dtype=int), body_awake: wp.array(dtype=int)):
    """In an island and awake this step (the step's islands are built over these bodies only)."""
    return body_awake[i] != 0 and in_islands(i, body_inv_mass, body_shape_type, body_activation_state)


@wp.func
def find_root(parent: wp.array(dtype=int), i: int):
    r = i
    for _k in range(FIND_LIMIT):
        p = parent[r]
        if p == r:
            break
        r = p
    return r


@wp.kernel
def reset_islands(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    # out:
    body_touching: wp.array(dtype=int),
    island_parent: wp.array(dtype=int),
    island_awake: wp.array(dtype=int),
    loop_condition: wp.array(dtype=int),
    wake_request: wp.array(dtype=int),
):
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        body_touching[i] = 0
        island_parent[i] = i
        island_awake[i] = 0
    if wp.tid() == 0:
        loop_condition[0] = 1
        wake_request[0] = 0


@wp.kernel
def mark_touching(
    # in:
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    contact_separation: wp.array(dtype=float),
    # out:
    body_touching: wp.array(dtype=int),
):
    for p in range(block_begin(wp.tid(), pair_count[0], stride), block_end(wp.tid(), pair_count[0], stride)):
        touching = int(0)
        for k in range(manifold_point_count[p]):
            if contact_separation[p * 4 + k] < TOUCH_DISTANCE:
                touching = 1
        if touching != 0:
            ab = pairs[p]
            body_touching[ab[0]] = 1
            body_touching[ab[1]] = 1


@wp.kernel
def update_sleep_timers(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    dt: wp.array(dtype=float),
    deactivation_time: float,
    under_gravity: int,
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_shape_type: wp.array(dtype=int),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_sleep_threshold: wp.array(dtype=wp.vec2),
    body_touching: wp.array(dtype=int),
    # out:
    body_sleep_timer: wp.array(dtype=float),
    body_sleep_linear_velocity: wp.array(dtype=wp.vec3),
    body_sleep_angular_velocity: wp.array(dtype=wp.vec3),
    body_sleep_drift_steps: wp.array(dtype=int),
    body_activation_state: wp.array(dtype=int),
):
    """Bullet's rule: below both thresholds (compared squared) the timer runs, else it resets;
    past the deactivation time the body wants deactivation. Also reset: a body whose velocities
    drifted from those of the timer's first step by more than SLEEP_*_DRIFT in SLEEP_DRIFT_STEPS
    steps of the window (it accelerates)."""
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        if not in_islands(i, body_inv_mass, body_shape_type, body_activation_state):
            continue
        state = body_activation_state[i]
        if state == ISLAND_SLEEPING:
            continue
        th = body_sleep_threshold[i]
        v = body_linear_velocity[i]
        w = body_angular_velocity[i]
        slow = int(0)
        if wp.dot(v, v) < th[0] * th[0] and wp.dot(w, w) < th[1] * th[1]:
            slow = 1
        if under_gravity != 0 and body_touching[i] == 0:
            slow = 0  # never frozen in mid-air
        # nor mid-swing: compared with the window's start, not the last step, so per-step jitter
        # never adds up, and a timer restarted (or zeroed by a wake, a host write) opens a new window
        running = body_sleep_timer[i] > 0.0
        if slow != 0 and running:
            dv = v - body_sleep_linear_velocity[i]
            dw = w - body_sleep_angular_velocity[i]
            drift = body_sleep_drift_steps[i]
            if wp.dot(dv, dv) > SLEEP_LINEAR_DRIFT * SLEEP_LINEAR_DRIFT or (
                    wp.dot(dw, dw) > SLEEP_ANGULAR_DRIFT * SLEEP_ANGULAR_DRIFT):
                drift = drift + 1
            body_sleep_drift_steps[i] = drift
            if drift >= SLEEP_DRIFT_STEPS:
                slow = 0
        if slow == 0 or not running:
            body_sleep_drift_steps[i] = 0
        if slow != 0 and not running:
            body_sleep_linear_velocity[i] = v
            body_sleep_angular_velocity[i] = w
        t = float(0.0)
        if slow != 0:
            t = body_sleep_timer[i] + dt[0]
        body_sleep_timer[i] = t
        if state == DISABLE_DEACTIVATION:
            continue
        if t > deactivation_time:
            body_activation_state[i] = WANTS_DEACTIVATION
        else:
            body_activation_state[i] = ACTIVE_TAG


@wp.func
def hook(a: int, b: int, island_parent: wp.array(dtype=int), loop_condition: wp.array(dtype=int)):
    ra = find_root(island_parent, a)
    rb = find_root(island_parent, b)
    if ra != rb:
        wp.atomic_min(island_parent, wp.max(ra, rb), wp.min(ra, rb))
        loop_condition[0] = 1


@wp.func
def link(ab: wp.vec2i, body_inv_mass: wp.array(dtype=float), body_shape_type: wp.array(dtype=int),
         body_activation_state: wp.array(dtype=int), body_awake: wp.array(dtype=int),
         island_parent: wp.array(dtype=int), loop_condition: wp.array(dtype=int)):
    """Hook the two bodies of a contact or joint into one island, when both are in this step's."""
    if in_step_islands(ab[0], body_inv_mass, body_shape_type, body_activation_state, body_awake) and in_step_islands(
        ab[1], body_inv_mass, body_shape_type, body_activation_state, body_awake
    ):
        hook(ab[0], ab[1], island_parent, loop_condition)


@wp.kernel
def link_contacts(
    # in:
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_shape_type: wp.array(dtype=int),
    body_activation_state: wp.array(dtype=int),
    body_awake: wp.array(dtype=int),
    # out:
    island_parent: wp.array(dtype=int),
    loop_condition: wp.array(dtype=int),
):
    for p in range(block_begin(wp.tid(), pair_count[0], stride), block_end(wp.tid(), pair_count[0], stride)):
        if manifold_point_count[p] == 0:
            continue
        link(pairs[p], body_inv_mass, body_shape_type, body_activation_state, body_awake, island_parent,
             loop_condition)


@wp.kernel
def link_joints(
    # in:
    stride: int,
    joint_count: wp.array(dtype=int),
    joint_bodies: wp.array(dtype=wp.vec2i),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_shape_type: wp.array(dtype=int),
    body_activation_state: wp.array(dtype=int),
    body_awake: wp.array(dtype=int),
    # out:
    island_parent: wp.array(dtype=int),
    loop_condition: wp.array(dtype=int),
):
    """Jointed bodies share an island, so they sleep and wake together."""
    for j in range(block_begin(wp.tid(), joint_count[0], stride), block_end(wp.tid(), joint_count[0], stride)):
        ab = joint_bodies[j]
        if ab[1] >= 0:  # a joint to the world links nothing
            link(ab, body_inv_mass, body_shape_type, body_activation_state, body_awake, island_parent,
                 loop_condition)


@wp.kernel
def mark_jointed(
    # in:
    stride: int,
    joint_count: wp.array(dtype=int),
    joint_bodies: wp.array(dtype=wp.vec2i),
    # out:
    body_touching: wp.array(dtype=int),
):
    """A joint supports its bodies as a contact does (a hanging chain may sleep)."""
    for j in range(block_begin(wp.tid(), joint_count[0], stride), block_end(wp.tid(), joint_count[0], stride)):
        ab = joint_bodies[j]
        body_touching[ab[0]] = 1
        if ab[1] >= 0:
            body_touching[ab[1]] = 1


@wp.kernel
def clear_condition(
    # out:
    loop_condition: wp.array(dtype=int),
):
    loop_condition[0] = 0


@wp.kernel
def compress_islands(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    # out:
    island_parent: wp.array(dtype=int),
):
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        island_parent[i] = find_root(island_parent, i)


@wp.kernel
def island_activity(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    island_parent: wp.array(dtype=int),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_shape_type: wp.array(dtype=int),
    body_activation_state: wp.array(dtype=int),
    # out:
    island_awake: wp.array(dtype=int),
):
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        if not in_islands(i, body_inv_mass, body_shape_type, body_activation_state):
            continue
        s = body_activation_state[i]
        if s == ACTIVE_TAG or s == DISABLE_DEACTIVATION:
            island_awake[island_parent[i]] = 1


@wp.func
def request_wake(awake_side: int, asleep_side: int, keeps_awake: bool, body_inv_mass: wp.array(dtype=float),
                 body_shape_type: wp.array(dtype=int), body_activation_state: wp.array(dtype=int),
                 body_awake: wp.array(dtype=int), body_island: wp.array(dtype=int),
                 wake_label: wp.array(dtype=int), wake_request: wp.array(dtype=int)):
    """Marks the island of a sleeping body that an awake one touches, if the awake one
    ``keeps_awake`` (the callers' rules differ: before the solver, after the islands)."""
    if body_activation_state[asleep_side] != ISLAND_SLEEPING or body_inv_mass[asleep_side] == 0.0:
        return
    if not in_step_islands(awake_side, body_inv_mass, body_shape_type, body_activation_state, body_awake):
        return
    if keeps_awake:
        wake_label[body_island[asleep_side]] = 1
        wake_request[0] = 1


@wp.func
def active_toucher(i: int, body_activation_state: wp.array(dtype=int)):
    return body_activation_state[i] == ACTIVE_TAG or body_activation_state[i] == DISABLE_DEACTIVATION


@wp.kernel
def request_contact_wakes(
    # in:
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_shape_type: wp.array(dtype=int),
    body_activation_state: wp.array(dtype=int),
    body_awake: wp.array(dtype=int),
    body_island: wp.array(dtype=int),
    # out:
    wake_label: wp.array(dtype=int),
    wake_request: wp.array(dtype=int),
):
    """Before the solver: a sleeping island touched by an ACTIVE (or DISABLE_DEACTIVATION) body
    is marked for waking, so that it joins this step's solve, as in Bullet (where the touched
    island and the toucher form one island with an active member). A body that merely wants
    deactivation leaves it to the end of the step, when its whole island is known."""
    n = pair_count[0]
    for p in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        if manifold_point_count[p] == 0:
            continue
        ab = pairs[p]
        request_wake(ab[0], ab[1], active_toucher(ab[0], body_activation_state), body_inv_mass, body_shape_type,
                     body_activation_state, body_awake, body_island, wake_label, wake_request)
        request_wake(ab[1], ab[0], active_toucher(ab[1], body_activation_state), body_inv_mass, body_shape_type,
                     body_activation_state, body_awake, body_island, wake_label, wake_request)


@wp.kernel
def request_wakes(
    # in:
    stride: int,
    pair_count: wp.array(dtype=int),
    pairs: wp.array(dtype=wp.vec2i),
    manifold_point_count: wp.array(dtype=int),
    joint_count: wp.array(dtype=int),
    joint_bodies: wp.array(dtype=wp.vec2i),
    island_parent: wp.array(dtype=int),
    island_awake: wp.array(dtype=int),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_shape_type: wp.array(dtype=int),
    body_activation_state: wp.array(dtype=int),
    body_awake: wp.array(dtype=int),
    body_island: wp.array(dtype=int),
    # out:
    wake_label: wp.array(dtype=int),
    wake_request: wp.array(dtype=int),
):
    """An island that stays awake and touches (or is jointed to) a sleeping body wakes that body's
    island: its label is marked for the wake pass."""
    n = pair_count[0]
    for p in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        if manifold_point_count[p] == 0:
            continue
        ab = pairs[p]
        request_wake(ab[0], ab[1], island_awake[island_parent[ab[0]]] != 0, body_inv_mass, body_shape_type,
                     body_activation_state, body_awake, body_island, wake_label, wake_request)
        request_wake(ab[1], ab[0], island_awake[island_parent[ab[1]]] != 0, body_inv_mass, body_shape_type,
                     body_activation_state, body_awake, body_island, wake_label, wake_request)
    for j in range(block_begin(wp.tid(), joint_count[0], stride), block_end(wp.tid(), joint_count[0], stride)):
        ab = joint_bodies[j]
        if ab[1] < 0:
            continue
        request_wake(ab[0], ab[1], island_awake[island_parent[ab[0]]] != 0, body_inv_mass, body_shape_type,
                     body_activation_state, body_awake, body_island, wake_label, wake_request)
        request_wake(ab[1], ab[0], island_awake[island_parent[ab[1]]] != 0, body_inv_mass, body_shape_type,
                     body_activation_state, body_awake, body_island, wake_label, wake_request)


@wp.kernel
def apply_island_sleep(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    island_parent: wp.array(dtype=int),
    island_awake: wp.array(dtype=int),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_shape_type: wp.array(dtype=int),
    # out:
    body_activation_state: wp.array(dtype=int),
    body_awake: wp.array(dtype=int),
    body_island: wp.array(dtype=int),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_delta_rotation: wp.array(dtype=wp.vec3),
    still_awake: wp.array(dtype=int),
):
    """still_awake (cleared before) ends up 1 when any body stays awake: the next step runs."""
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        if not in_islands(i, body_inv_mass, body_shape_type, body_activation_state):
            if body_awake[i] != 0:
                still_awake[0] = 1
            continue
        root = island_parent[i]
        body_island[i] = root
        if island_awake[root] == 0:
            body_activation_state[i] = ISLAND_SLEEPING
            body_awake[i] = 0
            body_linear_velocity[i] = wp.vec3(0.0)  # a sleeping body's velocity is exactly zero
            body_angular_velocity[i] = wp.vec3(0.0)
            body_delta_rotation[i] = wp.vec3(0.0)  # what the solver reads of an obstacle's turn
        else:
            still_awake[0] = 1


@wp.kernel
def wake_marked_islands(
    # in:
    stride: int,
    wake_label: wp.array(dtype=int),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_island: wp.array(dtype=int),
    # rollback (kernels/step.py): a woken body is copied before it changes
    step_serial: wp.array(dtype=int),
    step_fields: StepFields,
    step_backup: StepFields,
    step_stamp: wp.array(dtype=int),
    # out:
    body_activation_state: wp.array(dtype=int),
    body_awake: wp.array(dtype=int),
    body_sleep_timer: wp.array(dtype=float),
    still_awake: wp.array(dtype=int),
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
):
    """The one pass over every slot, run only in a step with a wake request. The woken bodies
    join the broadphase's awake list, which the step (or the next) goes on from: they were
    asleep before this step, so they are not on it (a label names a sleeping member of its
    island, never a body that was awake; the host relabels an island whose label body leaves)."""
    n = body_inv_mass.shape[0]
    for i in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        if body_activation_state[i] == ISLAND_SLEEPING and body_inv_mass[i] > 0.0 and wake_label[body_island[i]] != 0:
            back_up_body(i, step_serial[0], step_stamp, step_fields, step_backup)
            body_activation_state[i] = ACTIVE_TAG
            body_awake[i] = 1
            body_sleep_timer[i] = 0.0
            still_awake[0] = 1
            awake_list[wp.atomic_add(awake_count, 0, 1)] = i


@wp.kernel
def clear_wake_labels(
    # in:
    stride: int,
    # out:
    wake_label: wp.array(dtype=int),
    wake_request: wp.array(dtype=int),
):
    n = wake_label.shape[0]
    for i in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        wake_label[i] = 0
    if wp.tid() == 0:
        wake_request[0] = 0  # ends the conditional pass
