"""Batch access to body storage: scatter values and impulses into slots chosen by index."""

import warp as wp

from .common import world_inv_inertia_mul
from .island import ACTIVE_TAG, ISLAND_SLEEPING, WANTS_DEACTIVATION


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


# One body's row as create_body and destroy_body write it. The host packs the values into two
# small staging arrays and replays a captured launch of one of these kernels: a graph replay is
# ~1.5 µs of Python, where the 29 field writes through numpy views cost ~20 (bench/host_calls.py).
# Staging layout (warpbody/bodies.py: BodyStorage.write_new_one packs it):
#   ints:   [slot, shape_type, collision_group, collision_mask, activation_state, world, world_rank]
#   floats: position 0-2, rotation 3-6, linear_velocity 7-9, angular_velocity 10-12, color 13-15,
#           inertia 16-18, inv_inertia 19-21, mass 22, inv_mass 23, friction 24, restitution 25,
#           shape_params 26-29, sleep_threshold 30-31
ROW_FLOATS = 32
RELEASE_PAIRS = 64  # pairs naming the body release_one_body takes (more: the host's batch path)
ROW_INTS = 2 + RELEASE_PAIRS  # write_new_body reads the first 7; release_one_body [slot, m, m pair slots]


@wp.func
def _row_vec3(f: wp.array(dtype=wp.float32), k: int):
    return wp.vec3(f[k], f[k + 1], f[k + 2])


@wp.kernel
def write_new_body(
    # Data in:
    ints: wp.array(dtype=wp.int32),
    floats: wp.array(dtype=wp.float32),
    # Data out:
    position: wp.array(dtype=wp.vec3),
    rotation: wp.array(dtype=wp.quat),
    linear_velocity: wp.array(dtype=wp.vec3),
    angular_velocity: wp.array(dtype=wp.vec3),
    prev_position: wp.array(dtype=wp.vec3),
    prev_rotation: wp.array(dtype=wp.quat),
    interp_position: wp.array(dtype=wp.vec3),
    interp_rotation: wp.array(dtype=wp.quat),
    color: wp.array(dtype=wp.vec3),
    inertia: wp.array(dtype=wp.vec3),
    inv_inertia: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    friction: wp.array(dtype=float),
    restitution: wp.array(dtype=float),
    shape_type: wp.array(dtype=wp.int32),
    shape_params: wp.array(dtype=wp.vec4),
    collision_group: wp.array(dtype=wp.int32),
    collision_mask: wp.array(dtype=wp.int32),
    awake: wp.array(dtype=wp.int32),
    activation_state: wp.array(dtype=wp.int32),
    sleep_timer: wp.array(dtype=float),
    island: wp.array(dtype=wp.int32),
    force: wp.array(dtype=wp.vec3),
    torque: wp.array(dtype=wp.vec3),
    linear_damping: wp.array(dtype=float),
    angular_damping: wp.array(dtype=float),
    sleep_threshold: wp.array(dtype=wp.vec2),
    awake_changed: wp.array(dtype=wp.int32),
    world: wp.array(dtype=wp.int32),
    world_rank: wp.array(dtype=wp.int32),
):
    i = ints[0]
    p = _row_vec3(floats, 0)
    q = wp.quat(floats[3], floats[4], floats[5], floats[6])  # unit already: stored as given, as a batch does
    position[i] = p
    rotation[i] = q
    prev_position[i] = p
    prev_rotation[i] = q
    interp_position[i] = p
    interp_rotation[i] = q
    linear_velocity[i] = _row_vec3(floats, 7)
    angular_velocity[i] = _row_vec3(floats, 10)
    color[i] = _row_vec3(floats, 13)
    inertia[i] = _row_vec3(floats, 16)
    inv_inertia[i] = _row_vec3(floats, 19)
    mass[i] = floats[22]
    inv_mass[i] = floats[23]
    friction[i] = floats[24]
    restitution[i] = floats[25]
    shape_params[i] = wp.vec4(floats[26], floats[27], floats[28], floats[29])
    sleep_threshold[i] = wp.vec2(floats[30], floats[31])
    shape_type[i] = ints[1]
    collision_group[i] = ints[2]
    collision_mask[i] = ints[3]
    activation_state[i] = ints[4]
    world[i] = ints[5]
    world_rank[i] = ints[6]
    awake[i] = 1
    island[i] = i
    sleep_timer[i] = 0.0
    force[i] = wp.vec3(0.0)
    torque[i] = wp.vec3(0.0)
    linear_damping[i] = 0.0
    angular_damping[i] = 0.0
    awake_changed[i] = 1


RELEASE_LABELS = 16  # sleeping islands one release_one_body may wake (more: the host's batch path)


@wp.func
def _touched(k: int, i: int, pairs: wp.array(dtype=wp.vec2i), manifold_point_count: wp.array(dtype=int)):
    """Pair k's other body than i when it touches i (-1: it has no points)."""
    p = pairs[k]
    if manifold_point_count[k] == 0:
        return -1
    return p[0] + p[1] - i


@wp.func
def _dynamic_body(o: int, shape_type: wp.array(dtype=wp.int32), inv_mass: wp.array(dtype=float)):
    return o >= 0 and shape_type[o] >= 0 and inv_mass[o] > 0.0  # a live (not freed) dynamic body


@wp.func
def _wake_body(o: int, activation_state: wp.array(dtype=wp.int32), awake: wp.array(dtype=wp.int32),
               awake_changed: wp.array(dtype=wp.int32)):
    activation_state[o] = ACTIVE_TAG
    awake[o] = 1
    awake_changed[o] = 1


@wp.kernel
def release_one_body(
    # Data in:
    ints: wp.array(dtype=wp.int32),
    pairs: wp.array(dtype=wp.vec2i),
    island: wp.array(dtype=wp.int32),
    # Data out:
    manifold_point_count: wp.array(dtype=int),
    labels: wp.array(dtype=wp.int32),
    shape_type: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    mass: wp.array(dtype=float),
    awake: wp.array(dtype=wp.int32),
    activation_state: wp.array(dtype=wp.int32),
    linear_velocity: wp.array(dtype=wp.vec3),
    angular_velocity: wp.array(dtype=wp.vec3),
    force: wp.array(dtype=wp.vec3),
    torque: wp.array(dtype=wp.vec3),
    inertia: wp.array(dtype=wp.vec3),
    inv_inertia: wp.array(dtype=wp.vec3),
    awake_changed: wp.array(dtype=wp.int32),
    sleep_timer: wp.array(dtype=float),
):
    """destroy_body of slot ints[0] on the device, as warpbody/bodies.py's destroy_bodies does it on
    the host for a batch: what touched the body wakes (island.wake: a sleeping one with its island),
    so does the body's own island, the pairs naming it (the host found them: ints[1] of them, from
    ints[2]) lose their points, and the slot reads as free (FREED_ROW). labels: [1 done | 0 nothing
    written (more than RELEASE_LABELS islands to wake: the host's path), islands woken, their labels]."""
    i = ints[0]
    m = ints[1]
    nl = int(0)
    for q in range(-1, m):  # -1: the body itself
        o = i
        if q >= 0:
            o = _touched(ints[2 + q], i, pairs, manifold_point_count)
        if _dynamic_body(o, shape_type, inv_mass) and activation_state[o] == ISLAND_SLEEPING:
            seen = int(0)
            for r in range(nl):
                if labels[2 + r] == island[o]:
                    seen = 1
            if seen == 0:
                if nl == RELEASE_LABELS:
                    labels[0] = 0
                    return
                labels[2 + nl] = island[o]
                nl += 1
    labels[0] = 1
    labels[1] = nl
    for q in range(-1, m):
        o = i
        if q >= 0:
            o = _touched(ints[2 + q], i, pairs, manifold_point_count)
            manifold_point_count[ints[2 + q]] = 0  # world.contacts() and the debug lines read them
        if _dynamic_body(o, shape_type, inv_mass):
            sleep_timer[o] = 0.0
            if activation_state[o] == WANTS_DEACTIVATION:
                _wake_body(o, activation_state, awake, awake_changed)
    if nl > 0:  # the sleeping islands' members (a label names its island's lowest sleeping slot)
        for j in range(shape_type.shape[0]):
            if _dynamic_body(j, shape_type, inv_mass) and activation_state[j] == ISLAND_SLEEPING:
                for r in range(nl):
                    if labels[2 + r] == island[j]:
                        _wake_body(j, activation_state, awake, awake_changed)
                        sleep_timer[j] = 0.0
    shape_type[i] = -1
    inv_mass[i] = 0.0
    mass[i] = 0.0
    awake[i] = 0
    activation_state[i] = 0
    linear_velocity[i] = wp.vec3(0.0)
    angular_velocity[i] = wp.vec3(0.0)
    force[i] = wp.vec3(0.0)
    torque[i] = wp.vec3(0.0)
    inertia[i] = wp.vec3(0.0)
    inv_inertia[i] = wp.vec3(0.0)
    awake_changed[i] = 1
