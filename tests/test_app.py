"""The interactive application's controller (warpbody/app.py), without a screen: the Bullet book's
mouse and keys as App calls, the real-time step, the picture and its HUD, reset and resize.
tests/test_app_window.py drives the real window."""

import os
import subprocess
import sys

import numpy as np
import pytest

import warpbody as wb

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WHITE, GREEN, RED = (255, 255, 255), (0, 255, 0), (255, 0, 0)


def picking_app(**kwargs):
    """The picking scene (two boxes resting 4 m apart) at 320 × 240; (app, red box, blue box)."""
    app = wb.App.from_scene("picking", 320, 240, **kwargs)
    red, blue = [b for b in app.world.bodies if not b.is_static]
    return app, red, blue


def count(image, rgb):
    return int(np.sum(np.all(image[:, :, :3] == rgb, axis=2)))


def ray_point(cam, pixel, distance):
    a, b = cam.picking_ray(*pixel)
    return a + (b - a) / np.linalg.norm(b - a) * distance


# ---- the mouse ---------------------------------------------------------------------------
def test_left_drag_carries_a_box_2m_to_the_cursor_ray_then_lets_go():
    app, red, blue = picking_app()
    cam, start = app.camera, red.position.copy()
    press = cam.project(red.position + (0.0, 0.45, 0.0))  # the top face, near its middle
    app.mouse_press("left", *press)
    assert app.picker.body == red and red.activation_state == wb.DISABLE_DEACTIVATION
    pivot_local = app.picker.constraint.frame_a.origin
    picked = red.transform.transform_point(pivot_local)
    distance = np.linalg.norm(picked - cam.position)
    end = cam.project(picked + (1.25, 1.65, 0.0))  # up and across, into the air
    for k in range(1, 61):  # one second of small moves, a frame each
        app.mouse_move(*(press + (end - press) * k / 60))
        app.update(1 / 60)
    for _ in range(60):
        app.update(1 / 60)
    assert red.activation_state == wb.DISABLE_DEACTIVATION  # held: never sleeps
    assert np.linalg.norm(red.position - start) > 2.0
    held = red.transform.transform_point(pivot_local)
    assert np.linalg.norm(held - ray_point(cam, end, distance)) < 0.05
    app.mouse_release("left", *end)
    assert not app.picker.is_holding and app.world.constraints == []
    assert red.activation_state == wb.ACTIVE_TAG  # may sleep again: it falls first
    for _ in range(240):
        app.update(1 / 60)
    assert red.position[1] < 0.6 and red.is_sleeping  # fell back down and slept


def test_right_click_shoots_a_purple_box_toward_the_clicked_point():
    app, red, blue = picking_app()
    before = set(app.world.bodies)
    aim = blue.position
    pixel = app.camera.project(aim)
    app.mouse_press("right", *pixel)
    app.mouse_release("right", *pixel)
    new = [b for b in app.world.bodies if b not in before]
    assert len(new) == 1
    shot = new[0]
    np.testing.assert_allclose(shot.color, (0.5, 0.0, 1.0))
    a, b = app.camera.picking_ray(*pixel)
    u = (b - a) / np.linalg.norm(b - a)
    v = shot.linear_velocity
    assert np.linalg.norm(v) == pytest.approx(40.0, rel=1e-3) and np.dot(v, u) / np.linalg.norm(v) > 0.9999
    d0 = np.linalg.norm(shot.position - aim)
    for _ in range(6):
        app.update(1 / 60)
    assert np.linalg.norm(shot.position - aim) < d0 - 3.0  # 0.1 s at 40 m/s: ~4 m nearer


def test_sky_and_static_clicks_do_nothing():
    app, red, blue = picking_app()
    w = app.world
    ground = [b for b in w.bodies if b.is_static][0]
    sky = (5.0, 5.0)
    ground_px = app.camera.project((0.0, 0.0, 2.0))  # on the ground, between and before the boxes
    assert w.ray_test(*app.camera.picking_ray(*sky)).body is None
    assert w.ray_test(*app.camera.picking_ray(*ground_px)).body == ground
    for px in (sky, ground_px):
        app.mouse_press("left", *px)
        app.mouse_move(px[0] + 10, px[1] + 10)
        app.update(1 / 60)
        app.mouse_release("left", px[0] + 10, px[1] + 10)
        assert not app.picker.is_holding and w.constraints == []
        assert app.key_press("d", *px) is True and app.destroy_at(*px) is False
        assert w.body_count == 3 and ground.is_valid
    app.mouse_release("middle", 1, 1)  # a release without a press: nothing
    np.testing.assert_allclose(red.position, (-2.0, 0.5, 0.0), atol=1e-3)


# ---- D -----------------------------------------------------------------------------------
def test_d_destroys_exactly_the_body_under_the_cursor_and_wakes_its_neighbours():
    world = wb.World()
    tower = wb.scenes.tower(world, 3)
    cam = wb.Camera(position=(0.0, 1.5, 8.0), target=(0.0, 1.5, 0.0), width=160, height=120)
    app = wb.App(world, cam)
    for _ in range(180):
        app.update(1 / 60)
    assert world.awake_count == 0  # the tower sleeps
    bottom, middle, top = tower.dynamic
    assert app.key_press("D", *cam.project(middle.position + (0.2, 0.1, 0.5)))  # its front face
    assert not middle.is_valid and bottom.is_valid and top.is_valid and world.body_count == 3
    assert bottom.activation_state == wb.ACTIVE_TAG and top.activation_state == wb.ACTIVE_TAG
    for _ in range(60):
        app.update(1 / 60)
    assert top.position[1] == pytest.approx(1.5, abs=0.02)  # fell onto the bottom box


def test_destroying_the_held_body_lets_go():
    app, red, blue = picking_app()
    px = app.camera.project(red.position + (0.0, 0.45, 0.0))
    app.mouse_press("left", *px)
    assert app.picker.is_holding
    app.key_press("d", *px)
    assert not red.is_valid and not app.picker.is_holding and app.world.constraints == []
    app.mouse_move(px[0], px[1] - 20)  # the drag goes on: nothing to carry
    app.mouse_release("left", px[0], px[1] - 20)
    app.update(1 / 60)
    assert app.world.body_count == 2 and blue.is_valid


# ---- debug flags, the picture, the HUD ------------------------------------------------------
def test_w_and_b_toggle_wireframes_and_aabbs_in_the_frame():
    app, red, blue = picking_app(hud=False)
    plain = app.frame()
    assert count(plain, WHITE) == count(plain, GREEN) == count(plain, RED) == 0
    app.key_press("w", 0, 0)
    wire = app.frame()
    assert app.world.get_debug_mode() == wb.DBG_DRAW_WIREFRAME
    assert count(wire, WHITE) > 50 and count(wire, GREEN) > 50  # awake boxes white, the static ground green
    app.key_press("w", 0, 0)
    np.testing.assert_array_equal(app.frame(), plain)
    app.key_press("b", 0, 0)
    aabb = app.frame()
    assert count(aabb, RED) > 50 and count(aabb, WHITE) == 0
    app.key_press("B", 0, 0)  # Shift or Caps Lock: the same key
    np.testing.assert_array_equal(app.frame(), plain)
    app.key_press("c", 0, 0)
    app.key_press("j", 0, 0)
    assert app.world.get_debug_mode() == wb.DBG_DRAW_CONTACT_POINTS | wb.DBG_DRAW_CONSTRAINTS


def test_sleeping_wireframes_turn_green():
    app, red, blue = picking_app(hud=False)
    app.key_press("w", 0, 0)
    for _ in range(150):
        app.update(1 / 60)
    assert app.world.awake_count == 0
    assert count(app.frame(), WHITE) == 0


def test_hud_shows_its_lines_in_the_frame():
    app, red, blue = picking_app()
    app.update(1 / 60)
    lines = app.hud_lines()
    assert lines[0].startswith("fps") and "step" in lines[0] and "render" in lines[0] and "ms" in lines[0]
    assert lines[1].startswith("bodies 3   awake 2   contacts ")
    assert lines[2] == "debug: off" and lines[-1] == "H: keys"
    with_hud = app.frame()
    app.hud = False
    without = app.frame()
    differ = np.any(with_hud != without, axis=2)
    ys, xs = np.nonzero(differ)
    assert ys.max() < 80 and xs.max() < 260  # only the top-left box differs
    box = with_hud[: ys.max() + 1, : xs.max() + 1]
    bright = np.all(box[:, :, :3] > 200, axis=2)
    assert bright.sum() > 100 and not np.any(np.all(without[: ys.max() + 1, : xs.max() + 1, :3] > 200, axis=2))
    assert differ.sum() > 3000 and np.mean(box[:, :, :3]) < np.mean(without[: ys.max() + 1, : xs.max() + 1, :3])
    app.hud = True
    for key in ("w", "b", "space", "h"):
        app.key_press(key, 0, 0)
    lines = app.hud_lines()
    assert "debug: wireframe aabb" in lines and any(line.startswith("PAUSED") for line in lines)
    assert len(lines) > 10 and any(line.startswith("D: destroy") for line in lines)  # the key list
    tall = app.frame()  # the key list makes the box taller: the frame changed below the old box
    assert np.any(tall[ys.max() + 20:, :40] != without[ys.max() + 20:, :40])


def test_frame_draws_the_interpolated_poses():
    world = wb.World()
    wb.scenes.ground(world)
    box = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0.0, 5.0, 0.0),
                            linear_velocity=(0.0, -10.0, 0.0))
    cam = wb.Camera(position=(0.0, 4.0, 10.0), target=(0.0, 4.0, 0.0), width=160, height=120)
    app = wb.App(world, cam, hud=False)
    assert app.update(1.5 / 60) == 1  # one step and half a step left: drawn half way back
    assert not np.allclose(box.interpolated_position, box.position)
    image = app.frame()
    np.testing.assert_array_equal(image, wb.render(world, cam, interpolated=True))
    assert np.any(image != wb.render(world, cam))
    with pytest.raises(wb.InvalidArgumentError):
        wb.render(world, cam, interpolated=1)


# ---- time --------------------------------------------------------------------------------
def test_update_goes_through_the_accumulator_and_max_substeps_drops_a_slow_frames_time():
    app, red, blue = picking_app(max_substeps=4)
    w = app.world
    assert app.update(0.5 / 60) == 0 and app.update(0.5 / 60) == 1  # accumulated
    n0 = w.step_count
    assert app.update(100.0) == 4  # a frozen frame: at most max_substeps steps, the rest dropped
    assert w.step_count == n0 + 4 and w.local_time < 1 / 60
    assert app.update(1 / 60) == 1  # and the next frame is a normal one
    with pytest.raises(wb.InvalidArgumentError):
        app.update(-1.0)


def test_pause_single_step_and_events_while_paused():
    app, red, blue = picking_app()
    w = app.world
    app.key_press("space", 0, 0)
    n, t = w.step_count, w.time
    assert app.paused and app.update(1.0) == 0 and w.step_count == n
    app.key_press("s", 0, 0)
    assert w.step_count == n + 1 and w.time == pytest.approx(t + 1 / 60)
    # paused: shooting, picking and destroying still work; the motion waits for a step
    app.mouse_press("right", *app.camera.project(blue.position))
    shot = [b for b in w.bodies if b.color[2] == 1.0 and b.color[0] == 0.5][0]
    at = shot.position.copy()
    px = app.camera.project(red.position + (0.0, 0.45, 0.0))
    app.mouse_press("left", *px)
    assert app.picker.body == red
    app.mouse_release("left", *px)
    app.key_press("d", *app.camera.project(blue.position + (0.0, 0.0, 0.5)))
    assert not blue.is_valid and w.body_count == 3
    np.testing.assert_array_equal(shot.position, at)
    app.key_press("s", 0, 0)
    assert np.linalg.norm(shot.position - at) == pytest.approx(40 / 60, rel=0.05)
    app.key_press("space", 0, 0)
    assert not app.paused and app.update(1 / 60) == 1
    app.key_press("s", 0, 0)  # S only steps while paused
    assert w.step_count == n + 3


# ---- camera --------------------------------------------------------------------------------
def test_camera_controls_orbit_pan_and_zoom():
    app, red, blue = picking_app()
    cam = app.camera
    eye, target, dist = cam.position, cam.target, cam.distance
    app.mouse_press("middle", 100, 100)
    app.mouse_move(150, 100)
    app.mouse_release("middle", 150, 100)
    assert cam.distance == pytest.approx(dist) and np.allclose(cam.target, target)
    assert not np.allclose(cam.position, eye)
    assert cam.position[0] < eye[0]  # dragged right: the eye swings left, the scene turns with the cursor
    eye = cam.position
    app.mouse_press("left", 100, 100, modifiers=("alt",))  # Alt+left orbits and never picks
    app.mouse_move(100, 140)
    app.mouse_release("left", 100, 140)
    assert not app.picker.is_holding and cam.position[1] > eye[1] and cam.distance == pytest.approx(dist)
    target = cam.target
    app.mouse_press("middle", 100, 100, modifiers=["shift"])  # pan: eye and target move together
    app.mouse_move(60, 100)
    app.mouse_release("middle", 60, 100)
    right = cam.basis[0]
    assert np.dot(cam.target - target, right) > 0 and cam.distance == pytest.approx(dist)
    app.scroll(1, 10, 10)
    assert cam.distance == pytest.approx(0.9 * dist)
    app.scroll(-1, 10, 10)
    app.key_press("z", 0, 0)
    assert cam.distance == pytest.approx(0.9 * dist)
    app.key_press("x", 0, 0)
    assert cam.distance == pytest.approx(dist)
    eye = cam.position
    for key in ("Left", "Right", "Up", "Down"):
        assert app.key_press(key, 0, 0)
    np.testing.assert_allclose(cam.position, eye, atol=1e-9)


def test_resizing_resizes_the_cameras_image_and_the_picking():
    app, red, blue = picking_app()
    app.resize(200, 100)
    assert (app.camera.width, app.camera.height) == (200, 100)
    image = app.frame()
    assert image.shape == (100, 200, 4)
    px = app.camera.project(red.position + (0.0, 0.45, 0.0))
    app.mouse_press("left", *px)
    assert app.picker.body == red  # the pixels of the new size pick the box they show
    with pytest.raises(wb.InvalidArgumentError):
        app.resize(0, 100)


# ---- reset -----------------------------------------------------------------------------------
def test_r_with_a_scene_builds_a_fresh_copy_in_a_new_world():
    app, red, blue = picking_app()
    old = app.world
    old.toggle_debug_flag(wb.DBG_DRAW_WIREFRAME)
    app.mouse_press("right", 160, 120)
    app.key_press("d", *app.camera.project(blue.position))
    app.mouse_press("left", *app.camera.project(red.position + (0.0, 0.45, 0.0)))
    for _ in range(30):
        app.update(1 / 60)
    assert app.key_press("r", 0, 0)
    w = app.world
    assert w is not old and w.body_count == 3 and w.step_count == 0
    assert w.get_debug_mode() == wb.DBG_DRAW_WIREFRAME and not app.picker.is_holding
    np.testing.assert_allclose(w.get_positions()[1:], [(-2.0, 0.5, 0.0), (2.0, 0.5, 0.0)])
    red2 = [b for b in w.bodies if not b.is_static][0]
    app.mouse_press("left", *app.camera.project(red2.position + (0.0, 0.45, 0.0)))
    assert app.picker.body == red2  # the picker works on the new world


def test_r_without_a_scene_restores_the_snapshot():
    world = wb.World()
    wb.scenes.ground(world)
    a = world.create_body(wb.Sphere(0.5), mass=2.0, color=(0.1, 0.9, 0.1), position=(-1.0, 0.5, 0.0),
                          friction=0.3, restitution=0.4)
    b = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, color=(0.9, 0.1, 0.1), position=(1.0, 0.5, 0.0))
    a.linear_damping = 0.2
    cam = wb.Camera(position=(0.0, 2.0, 8.0), target=(0.0, 0.5, 0.0), width=160, height=120)
    app = wb.App(world, cam)
    app.mouse_press("right", 80, 60)  # a body more
    app.key_press("d", *cam.project(a.position))  # a body less
    assert not a.is_valid and world.body_count == 3
    for _ in range(30):
        app.update(1 / 60)
    app.key_press("r", 0, 0)
    assert app.world is world and world.body_count == 3
    again = [x for x in world.bodies if isinstance(x.shape, wb.Sphere)][0]
    assert again.mass == 2.0 and again.friction == pytest.approx(0.3) and again.restitution == pytest.approx(0.4)
    assert again.linear_damping == pytest.approx(0.2)
    np.testing.assert_allclose(again.color, (0.1, 0.9, 0.1), atol=1e-6)
    np.testing.assert_allclose(again.position, (-1.0, 0.5, 0.0))
    np.testing.assert_allclose(b.position, (1.0, 0.5, 0.0), atol=1e-6)
    np.testing.assert_allclose(b.linear_velocity, 0.0)


# ---- bad input and the window's absence ---------------------------------------------------------
def test_bad_arguments_raise_our_error_and_unknown_keys_are_ignored():
    app, red, blue = picking_app()
    E = wb.InvalidArgumentError
    for call in (lambda: app.mouse_press("top", 0, 0), lambda: app.mouse_release(1, 0, 0),
                 lambda: app.mouse_press("left", float("nan"), 0), lambda: app.mouse_move("a", 0),
                 lambda: app.mouse_press("left", 0, 0, modifiers=("hyper",)),
                 lambda: app.key_press(5, 0, 0), lambda: app.key_press(None, 0, 0),
                 lambda: app.key_press("d", float("inf"), 0), lambda: app.scroll(float("nan"), 0, 0),
                 lambda: wb.App(None, app.camera), lambda: wb.App(app.world, "camera"),
                 lambda: wb.App(app.world, app.camera, max_substeps=0),
                 lambda: wb.App(app.world, app.camera, fixed_dt=0.0),
                 lambda: wb.App(app.world, app.camera, scene="chapter4"),
                 lambda: wb.App(app.world, app.camera, hud=1),
                 lambda: wb.App.from_scene("nowhere")):
        with pytest.raises(E):
            call()
    assert app.key_press("F13", 0, 0) is False and app.key_press("", 0, 0) is False
    assert app.world.body_count == 3 and not app.paused


def test_no_tk_at_import_and_run_without_a_display_raises_our_error():
    code = ("import sys, warpbody as wb\n"
            "assert 'tkinter' not in sys.modules\n"
            "app = wb.App.from_scene('picking', 64, 48)\n"
            "app.frame()\n"
            "assert 'tkinter' not in sys.modules\n"
            "try:\n"
            "    app.run()\n"
            "except wb.NoDisplayError as e:\n"
            "    assert isinstance(e, wb.WarpbodyError) and 'display' in str(e).lower(), e\n"
            "    print('raised')\n")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = ROOT
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "raised", r.stderr
