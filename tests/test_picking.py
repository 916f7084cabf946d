"""The mouse-picking constraint: pick, drag, release, the force cap, activation while held."""

import math

import numpy as np
import pytest

import warpbody as wb
from reference import quat_mul, rotate, rotation_matrix


def _scene():
    world = wb.World()
    wb.scenes.ground(world)
    box = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=2.0, position=(0, 0.5, 0))
    cam = wb.Camera(position=(0, 3, 10), target=(0, 0.5, 0), width=640, height=480)
    return world, box, cam


def _angle_deg(q0, q1):
    d = abs(float(np.dot(q0, q1)))
    return math.degrees(2 * math.acos(min(d, 1.0)))


def _about(axis, deg):
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    return np.r_[a * math.sin(math.radians(deg) / 2), math.cos(math.radians(deg) / 2)]


def _ray_box(origin, direction, centre, q, half):
    """Nearest entry point of a ray into an oriented box (slab test in the box's frame)."""
    r = rotation_matrix(q)
    o, d = r.T @ (origin - centre), r.T @ direction
    with np.errstate(divide="ignore"):
        t0, t1 = (-half - o) / d, (half - o) / d
    near, far = np.minimum(t0, t1).max(), np.maximum(t0, t1).min()
    assert 0 < near <= far, "the ray misses the box"
    return origin + near * direction


def _pivot(box, c):
    return box.position + rotate(box.rotation, c.frame_a.origin)


def test_pick_at_a_corner_and_drag_two_metres():
    world, box, cam = _scene()
    corner = np.array([0.45, 0.95, 0.45])  # just inside the top front right corner
    x, y = cam.project(corner)
    picker = wb.Picker(world, cam)
    assert picker.pick(x, y) == box
    c = picker.constraint
    assert c.get_param(wb.STOP_CFM, 0) == 0.5 and c.get_param(wb.STOP_ERP, 5) == 0.5  # the Bullet book's
    hit = box.position + rotate(box.rotation, c.frame_a.origin)
    assert np.linalg.norm(hit - corner) < 0.06  # the pivot is where the ray met the box
    q0 = box.rotation
    # drag to the pixel of a point 2 m to the right (and 1 m up) of the grabbed point
    x2, y2 = cam.project(hit + [2.0, 1.0, 0.0])
    picker.drag(x2, y2)
    target = picker.target
    assert np.linalg.norm(target - hit) == pytest.approx(2.2, abs=0.15)
    for _ in range(60):
        world.step(1 / 60)
    pivot = box.position + rotate(box.rotation, c.frame_a.origin)
    assert np.linalg.norm(pivot - target) < 0.05
    assert _angle_deg(q0, box.rotation) < 3.0  # angular motion locked: it keeps its orientation
    # it hangs from the picker: the pull carries the weight
    assert picker.force[1] == pytest.approx(2.0 * 9.81, rel=0.1)


def test_a_turned_box_is_held_where_the_ray_hit_it():
    """The hit point goes into the body's frame with the inverse rotation: on a box turned 35°
    about y and 20° about x, rotating the wrong way puts the pivot 0.73 m off (measured)."""
    world = wb.World()
    q = quat_mul(_about((0, 1, 0), 35.0), _about((1, 0, 0), 20.0))
    box = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=2.0, position=(0, 2, 0), rotation=q)
    cam = wb.Camera(position=(0, 3, 10), target=(0, 2, 0), width=640, height=480)
    x, y = cam.project(box.position + rotate(q, np.array([0.3, 0.25, 0.5])))  # off-centre, its +z face
    ray_from, ray_to = cam.picking_ray(x, y)
    hit = _ray_box(ray_from, (ray_to - ray_from) / np.linalg.norm(ray_to - ray_from), box.position, q,
                   np.full(3, 0.5))
    picker = wb.Picker(world, cam)
    assert picker.pick(x, y) == box
    c = picker.constraint
    assert np.linalg.norm(_pivot(box, c) - hit) < 1e-4  # measured 3e-7 m (float32)
    assert np.linalg.norm(picker.target - hit) < 1e-4
    p0, q0 = box.position, box.rotation
    path = []
    for _ in range(60):  # held still for 1 s, under gravity, no drag
        world.step(1 / 60)
        path.append(box.position)
    # it sags on the soft (CFM 0.5) rows and settles: measured 20.6 mm at most, 14.4 mm at rest,
    # 0.59° of rotation; bounds ~1.5x (the wrong rotation yanks it 0.73 m)
    assert np.linalg.norm(np.array(path) - p0, axis=1).max() < 0.03
    assert np.linalg.norm(box.position - p0) < 0.022
    assert np.linalg.norm(_pivot(box, c) - hit) < 0.015  # measured 8 mm
    assert _angle_deg(q0, box.rotation) < 1.0
    assert picker.force[1] == pytest.approx(2.0 * 9.81, rel=0.02)  # it carries the weight (19.60 N)


def _lift_by_a_corner(lock_angular):
    """Pick the box near its top corner, lift the pivot 2 m over 1 s, hold it 3 s more. Damping
    (0.99 per second, both) lets a free box stop swinging within that time. Returns the tilt of
    the centre → pivot line from vertical [deg], the box's rotation [deg], that line's length and
    its tilt at pick time (from an analytic ray–box hit), and how far the pivot trails its target."""
    world, box, cam = _scene()
    box.linear_damping = box.angular_damping = 0.99
    x, y = cam.project(np.array([0.45, 0.95, 0.45]))
    ray_from, ray_to = cam.picking_ray(x, y)
    hit = _ray_box(ray_from, (ray_to - ray_from) / np.linalg.norm(ray_to - ray_from), box.position,
                   box.rotation, np.full(3, 0.5))
    arm = hit - box.position
    picker = wb.Picker(world, cam, lock_angular=lock_angular)
    assert picker.pick(x, y) == box
    c = picker.constraint
    q0 = box.rotation
    for k in range(240):
        if k < 60:
            picker.drag(*cam.project(hit + [0, 2.0 * (k + 1) / 60, 0]))
        world.step(1 / 60)
    hang = _pivot(box, c) - box.position

    def tilt(v):
        return math.degrees(math.acos(v[1] / np.linalg.norm(v)))

    return (tilt(hang), _angle_deg(q0, box.rotation), np.linalg.norm(hang), np.linalg.norm(arm), tilt(arm),
            np.linalg.norm(_pivot(box, c) - picker.target))


def test_angular_lock_keeps_the_orientation_and_a_free_pick_hangs_the_box_below_the_pivot():
    # locked: lifted by its corner the box keeps its pose (measured 0.62° of rotation), so the line
    # to the pivot keeps its pick-time tilt of 55.5° (measured within 0.62°, the rotation)
    tilt, turned, r, arm, tilt0, miss = _lift_by_a_corner(True)
    assert tilt0 > 45.0  # a real corner pick: far off the vertical through the centre
    assert turned < 2.0
    assert tilt == pytest.approx(tilt0, abs=2.0)
    assert r == pytest.approx(arm, abs=1e-3) and miss < 0.02  # rigid box; the pivot 1 cm short (sag)
    # free: it swings until its centre of mass hangs right under the pivot (measured 0.02° off
    # vertical), turning by just that tilt to get there (measured within 0.01°)
    tilt, turned, r, arm, tilt0, miss = _lift_by_a_corner(False)
    assert tilt < 1.0
    assert turned == pytest.approx(tilt0, abs=2.0)
    assert r == pytest.approx(arm, abs=1e-3) and miss < 0.02


def test_held_box_never_sleeps_and_sleeps_after_release():
    world, box, cam = _scene()
    picker = wb.Picker(world, cam)
    x, y = cam.project(box.position + [0, 0.5, 0.0])
    assert picker.pick(x, y) == box
    assert box.activation_state == wb.DISABLE_DEACTIVATION
    for _ in range(300):  # 5 s, well past the 2 s deactivation time, holding it still
        world.step(1 / 60)
    assert not box.is_sleeping and box.activation_state == wb.DISABLE_DEACTIVATION
    picker.drag(*cam.project(box.position + [0, 2.0, 0]))  # lift it
    for _ in range(60):
        world.step(1 / 60)
    assert box.position[1] > 1.5
    picker.release()
    assert not picker.is_holding and world.constraints == []
    assert box.activation_state == wb.ACTIVE_TAG
    for _ in range(300):
        world.step(1 / 60)
    assert box.position[1] == pytest.approx(0.5, abs=0.02)  # fell back down
    assert box.is_sleeping


def test_drag_into_a_wall_neither_launches_nor_tunnels():
    world, box, cam = _scene()
    world.create_body(wb.Box((0.1, 2.0, 3.0)), mass=0.0, position=(2.0, 2.0, 0))  # a wall at x = 2
    picker = wb.Picker(world, cam)
    picker.pick(*cam.project(box.position + [0, 0.5, 0.0]))
    picker.max_force = 100.0
    # far behind the wall: the cap keeps the pull finite
    picker.drag(*cam.project(np.array([6.0, 1.0, 0.0])))
    worst_x, pull, speeds = -np.inf, 0.0, []
    for _ in range(120):
        world.step(1 / 60)
        worst_x = max(worst_x, box.position[0])
        speeds.append(float(np.linalg.norm(box.linear_velocity)))
        pull = max(pull, float(np.linalg.norm(picker.force)))
    assert worst_x < 2.0 - 0.1 - 0.5 + 0.02  # pressed against the wall, never through it
    # no launch: never faster than the capped pull can make it over the 1.5 m run-up ...
    assert max(speeds) < math.sqrt(2 * 100.0 * 1.5 / 2.0)
    assert max(speeds[-30:]) < 0.2  # ... and at rest against the wall afterwards, no rebound
    assert pull <= 100.0 * 1.01  # the applied force respects the cap
    assert np.linalg.norm(picker.force) == pytest.approx(100.0, rel=0.05)  # pushing with all of it
    assert picker.force[0] > 80.0  # towards the wall


@pytest.mark.parametrize("g", [9.81, 15.0, 0.0])
def test_the_default_cap_is_twenty_times_the_weight(g):
    """No max_force given: the pull is capped at 20 m |g| (20 m · 9.81 without gravity)."""
    world = wb.World(gravity=(0, -g, 0))
    wb.scenes.ground(world)
    box = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=2.0, position=(0, 0.5, 0))
    cam = wb.Camera(position=(0, 3, 10), target=(0, 0.5, 0), width=640, height=480)
    picker = wb.Picker(world, cam)
    assert picker.max_force is None  # the default, until a pick knows the body
    assert picker.pick(*cam.project(box.position + [0, 0.5, 0.0])) == box
    cap = 20.0 * 2.0 * (g or 9.81)
    assert picker.max_force == pytest.approx(cap)
    picker.drag(*cam.project(np.array([0.0, -3.0, 0.0])))  # far down into the ground
    corners = np.array(np.meshgrid(*[[-0.5, 0.5]] * 3)).reshape(3, -1).T
    pulls, lowest = [], np.inf
    for _ in range(120):
        world.step(1 / 60)
        pulls.append(float(np.linalg.norm(picker.force)))
        lowest = min(lowest, (box.position + rotate(box.rotation, corners))[:, 1].min())
    pulls = np.array(pulls)
    # saturated from the first step on: the pull is the cap to 6e-7 (measured), never more
    assert pulls.max() <= cap * (1 + 1e-4)
    assert np.all(np.abs(pulls / cap - 1) < 1e-3)
    assert picker.force[1] < -0.9 * cap  # pressing down
    assert lowest > -0.005  # the ground holds the capped pull: measured 0.06 mm deep at most


def _world_state(world):
    return (world.positions, world.rotations, world.get_linear_velocities(world.bodies),
            world.get_angular_velocities(world.bodies), world.get_activation_states(world.bodies))


def _assert_same_state(a, b):
    for x, y in zip(a, b):
        assert np.array_equal(x, y)


def test_pick_misses_and_skips_static_bodies():
    world, box, cam = _scene()
    picker = wb.Picker(world, cam)
    for _ in range(180):  # the box falls asleep on the ground
        world.step(1 / 60)
    assert box.is_sleeping
    before = _world_state(world)
    assert picker.pick(5, 5) is None  # the sky
    assert picker.pick(*cam.project(np.array([3.0, 0.0, 2.0]))) is None  # only the ground there
    assert not picker.is_holding and picker.target is None and np.all(picker.force == 0)
    picker.drag(10, 10)  # nothing held: no effect ...
    picker.release()
    picker.release()
    assert world.constraints == [] and not picker.is_holding
    _assert_same_state(before, _world_state(world))  # ... nothing moved or woke
    assert box.is_sleeping and box.activation_state == wb.ISLAND_SLEEPING
    # a pick and release earlier leaves nothing behind for later drags and releases either
    assert picker.pick(*cam.project(box.position + [0, 0.5, 0.0])) == box
    picker.release()
    for _ in range(180):
        world.step(1 / 60)
    assert box.is_sleeping
    before = _world_state(world)
    picker.drag(*cam.project(box.position + [0, 2.0, 0]))
    picker.release()
    assert not picker.is_holding and world.constraints == []
    _assert_same_state(before, _world_state(world))
    for _ in range(30):
        world.step(1 / 60)
    _assert_same_state(before, _world_state(world))  # still asleep, still in place
    with pytest.raises(wb.InvalidArgumentError):
        wb.Picker(world, "camera")
    with pytest.raises(wb.InvalidArgumentError):
        picker.max_force = -1.0


@pytest.mark.parametrize("then", ["is_holding", "drag", "release", "step"])
def test_destroying_the_held_body_lets_go(then):
    """Whatever the picker is asked first after the held body is destroyed, it lets go, raises
    nothing, touches no other body, and picks again."""
    world, box, cam = _scene()
    other = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(-2.0, 0.5, 0))
    picker = wb.Picker(world, cam)
    assert picker.pick(*cam.project(box.position + [0, 0.5, 0.0])) == box
    world.step(1 / 60)
    slot = box.index
    world.destroy_body(box)
    assert world.constraints == []  # the constraint went with its body
    p_other = other.position
    if then == "is_holding":
        assert not picker.is_holding
    elif then == "drag":
        picker.drag(100, 100)
    elif then == "release":
        picker.release()
    else:
        world.step(1 / 60)
    assert not picker.is_holding and world.constraints == []
    assert np.all(picker.force == 0) and picker.target is None
    picker.drag(100, 100)
    picker.release()
    for _ in range(30):
        world.step(1 / 60)
    assert world.constraints == []
    assert np.linalg.norm(other.position - p_other) < 1e-3  # the bystander rests where it was
    # a body created in the freed slot is not held by the stale pick
    new = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=2.0, position=(0, 0.5, 0))
    assert new.index == slot
    picker.drag(*cam.project(np.array([0.0, 3.0, 0.0])))
    for _ in range(30):
        world.step(1 / 60)
    assert new.position[1] == pytest.approx(0.5, abs=0.01) and world.constraints == []
    assert picker.pick(*cam.project(other.position + [0, 0.5, 0.0])) == other  # it picks again
    assert picker.is_holding and [picker.constraint] == world.constraints


def test_a_bad_pick_keeps_the_held_body_and_a_removed_constraint_restores_it():
    world, box, cam = _scene()
    picker = wb.Picker(world, cam, max_force=math.inf)  # no cap, as a constraint's max_force
    assert picker.pick(*cam.project(box.position + [0, 0.5, 0.0])) == box
    with pytest.raises(wb.InvalidArgumentError):
        picker.pick(float("nan"), 0.0)
    assert picker.is_holding and box.activation_state == wb.DISABLE_DEACTIVATION
    world.remove_constraint(picker.constraint)  # taken away behind the picker's back
    assert not picker.is_holding and box.activation_state == wb.ACTIVE_TAG


# ---- found by the fuzz (tests/fuzz.py) ---------------------------------------------------------
def test_bad_pixels_are_refused_by_name_held_or_not():
    """picking_ray raised numpy's ValueError for "x" and TypeError for 1j, took True for 1, and
    Picker.drag returned without a look at the pixel when nothing was held (NaN accepted)."""
    w = wb.World()
    cam = wb.Camera(width=64, height=48)
    picker = wb.Picker(w, cam)
    for bad, what in (("x", "strings"), (1j, "complex"), (True, "booleans"), ([1.0, "a"], "strings")):
        with pytest.raises(wb.InvalidArgumentError, match=what):
            cam.picking_ray(bad, 1.0)
    for bad in (math.nan, math.inf, "x"):
        with pytest.raises(wb.InvalidArgumentError):
            picker.drag(bad, 10.0)
