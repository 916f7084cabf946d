"""The mouse-picking constraint: pick, drag, release, the force cap, activation while held."""

import math

import numpy as np
import pytest

import warpbody as wb
from reference import rotate


def _scene():
    world = wb.World()
    wb.scenes.ground(world)
    box = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=2.0, position=(0, 0.5, 0))
    cam = wb.Camera(position=(0, 3, 10), target=(0, 0.5, 0), width=640, height=480)
    return world, box, cam


def _angle_deg(q0, q1):
    d = abs(float(np.dot(q0, q1)))
    return math.degrees(2 * math.acos(min(d, 1.0)))


def test_pick_at_a_corner_and_drag_two_metres():
    world, box, cam = _scene()
    corner = np.array([0.45, 0.95, 0.45])  # just inside the top front right corner
    x, y = cam.project(corner)
    picker = wb.Picker(world, cam)
    assert picker.pick(x, y) == box
    c = picker.constraint
    assert c.get_param(wb.STOP_CFM, 0) == 0.5 and c.get_param(wb.STOP_ERP, 5) == 0.5  # the seed's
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


def test_pick_misses_and_skips_static_bodies():
    world, box, cam = _scene()
    picker = wb.Picker(world, cam)
    assert picker.pick(5, 5) is None  # the sky
    assert picker.pick(*cam.project(np.array([3.0, 0.0, 2.0]))) is None  # only the ground there
    assert not picker.is_holding
    picker.drag(10, 10)  # nothing held: no effect
    picker.release()
    with pytest.raises(wb.InvalidArgumentError):
        wb.Picker(world, "camera")
    with pytest.raises(wb.InvalidArgumentError):
        picker.max_force = -1.0


def test_destroying_the_held_body_lets_go():
    world, box, cam = _scene()
    picker = wb.Picker(world, cam)
    assert picker.pick(*cam.project(box.position + [0, 0.5, 0.0])) == box
    world.destroy_body(box)
    assert not picker.is_holding and world.constraints == []
    assert np.all(picker.force == 0) and picker.target is None
    picker.drag(100, 100)
    picker.release()
    world.step(1 / 60)


def test_a_bad_pick_keeps_the_held_body_and_a_removed_constraint_restores_it():
    world, box, cam = _scene()
    picker = wb.Picker(world, cam, max_force=math.inf)  # no cap, as a constraint's max_force
    assert picker.pick(*cam.project(box.position + [0, 0.5, 0.0])) == box
    with pytest.raises(wb.InvalidArgumentError):
        picker.pick(float("nan"), 0.0)
    assert picker.is_holding and box.activation_state == wb.DISABLE_DEACTIVATION
    world.remove_constraint(picker.constraint)  # taken away behind the picker's back
    assert not picker.is_holding and box.activation_state == wb.ACTIVE_TAG
