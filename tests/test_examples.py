"""The examples are tests too (issues 2/3 and 15): each runs through its main(argv)."""

import argparse
import glob
import importlib
import os
import sys

import numpy as np
import pytest

import warpbody as wb

EXAMPLES_DIR = os.path.join(os.path.dirname(__file__), "..", "examples")
sys.path.insert(0, EXAMPLES_DIR)

import chapter4  # noqa: E402
import stack  # noqa: E402

# every example script (examples/_common.py is their shared helper, not an example)
EXAMPLES = sorted(os.path.basename(p)[:-3] for p in glob.glob(os.path.join(EXAMPLES_DIR, "[!_]*.py")))
# short runs of each, for the image test
QUICK_ARGV = {
    "app": ["--frames", "3"],  # headless: frames through the controller, no window
    "assets": ["--seconds", "1", "--count", "4"],
    "chapter4": ["--seconds", "1"],
    "dominoes": ["--count", "6", "--seconds", "1"],
    "motors": ["--seconds", "1"],
    "picking": [],
    "stack": ["--seconds", "0.5", "--tower", "4", "--base", "3"],
    "sweep": ["--local", "--seconds", "0.3", "--heights", "1", "2", "--frictions", "0.5", "--restitutions", "0"],
}


def test_stack_example_reports_standing_stacks():
    r = stack.run(seconds=3.0, tower_height=10, pyramid_base=8, show_progress=False)
    assert r["bodies"] == 1 + 10 + 36
    assert r["tower_drift_m"] < stack.STANDING_DRIFT and r["pyramid_drift_m"] < stack.STANDING_DRIFT
    assert r["contacts"] > 4 * (10 + 36) and r["ms_per_step"] > 0


def test_stack_example_main_exits_zero(capsys):
    assert stack.main(["--seconds", "0.5", "--tower", "4", "--base", "3"]) == 0
    out = capsys.readouterr().out
    assert "standing" in out and "ms per step" in out


def test_chapter4_example():
    world, scene = chapter4.run(seconds=6.0, verbose=False)
    red = scene.extra["red"]
    assert np.linalg.norm(red.position - scene.extra["red_rest"]) < 0.05


def test_dominoes_wave_wakes_and_everything_sleeps_again():
    import dominoes

    r = dominoes.run(count=12, seconds=14.0, verbose=False)
    assert r["fallen"][-1] == 12  # the wave went all the way
    assert max(r["awake"]) >= 3 and r["awake"][-1] == 0  # woke as it passed, then slept
    assert r["dropped_s"] > 0  # the late frames hit the max_substeps guard


def test_readme_snippets_run():
    import re

    readme = open(os.path.join(os.path.dirname(__file__), "..", "README.md")).read()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert len(blocks) >= 2
    namespace = {}  # one session, as a reader would type them
    for code in blocks:
        exec(compile(code, "README.md", "exec"), namespace)


def test_stack_example_writes_png_and_gif(tmp_path, capsys):
    from PIL import Image

    png, gif = tmp_path / "out.png", tmp_path / "out.gif"
    argv = ["--seconds", "0.5", "--tower", "4", "--base", "3", "--png", str(png), "--gif", str(gif),
            "--size", "160x120"]
    assert stack.main(argv) == 0
    assert f"wrote            {gif}" in capsys.readouterr().out
    with Image.open(png) as im:
        assert im.size == (160, 120)
        rgb = np.asarray(im)[:, :, :3]
    # the orange boxes, with their white wireframes, are in the picture (not just ground and sky)
    box = np.array(wb.scenes.BOX_COLOR) * 255
    assert np.sum(np.all(np.abs(rgb - box) < 70, axis=2) & (rgb[:, :, 0] > rgb[:, :, 2] + 60)) > 30
    assert np.sum(np.all(rgb == 255, axis=2)) > 30
    with Image.open(gif) as im:
        assert im.size == (160, 120)
        total = 0
        for k in range(im.n_frames):  # identical frames are merged, their durations summed
            im.seek(k)
            total += im.info["duration"]
    # 30 steps, a frame every 4th: 8 frames at 15 fps (GIF stores centiseconds, rounded down)
    assert 8 * 67 - 10 * im.n_frames <= total <= 8 * 67


def test_chapter4_images_show_white_wireframes_then_green_once_asleep(tmp_path):
    from PIL import Image

    world, scene = chapter4.run(seconds=8.0, verbose=False, images=str(tmp_path), every=60, size=(160, 120))
    frames = scene.extra["images"]
    assert len(frames) == 8 and all(os.path.exists(p) for _, _, p in frames)
    assert frames[0][1] == wb.ACTIVE_TAG and frames[-1][1] == wb.ISLAND_SLEEPING

    def count(path, rgb):
        with Image.open(path) as im:
            return int(np.sum(np.all(np.asarray(im)[:, :, :3] == rgb, axis=2)))

    white, green, red = (255, 255, 255), (0, 255, 0), (255, 0, 0)
    first, last = frames[0][2], frames[-1][2]
    assert count(first, white) > 20  # both boxes falling: white wireframes
    assert count(last, white) == 0 and count(last, green) > count(first, green) + 20  # asleep: green
    # the red AABBs hide under the wireframe of an unturned box; the blue one ends tilted
    assert count(first, red) == 0 and count(last, red) > 10


def test_picking_example_stacks_the_boxes():
    import picking

    world, left, right = picking.run(verbose=False)
    assert abs(left.position[1] - 1.5) < 0.05 and abs(left.position[0] - right.position[0]) < 0.3
    assert left.is_sleeping and right.is_sleeping
    assert world.constraints == []  # the picker let go


def test_motors_example_drives_at_the_target_speed_and_holds_the_boom(tmp_path):
    """The wheels' motors roll the cart at speed = ω r (no slip once it is up to speed), the servo
    holds the boom at its angle, the drive's weight is pushed back at the start by about m a / k
    (a ≤ μ g, the traction's limit, plus the damped spring's overshoot) and returns to the middle."""
    import motors

    world, chassis, boom, offset, pushed = motors.run(seconds=3.0, speed=2.0, verbose=False,
                                                      usd=str(tmp_path / "cart.usda"))
    assert chassis.linear_velocity[0] == pytest.approx(2.0, rel=0.01)
    assert motors.boom_angle(boom) == pytest.approx(motors.BOOM_ANGLE, abs=np.radians(0.5))
    assert abs(offset) < 1e-3
    static = 2.0 * 0.6 * 9.81 / 200.0  # m a / k at the traction limit
    zeta = 20.0 / (2.0 * np.sqrt(200.0 * 2.0))
    overshoot = np.exp(-np.pi * zeta / np.sqrt(1 - zeta ** 2))
    assert 0.8 * static < pushed < 1.2 * (1 + overshoot) * static
    loaded, _ = wb.load_usd(str(tmp_path / "cart.usda"))  # the drive and the motors come back
    assert sum(c.drive(0) is not None for c in loaded.constraints) == 1
    assert sum(bool(c.motor_enabled[3]) for c in loaded.constraints) == 5  # four wheels and the servo


def test_assets_example_hulls_come_to_rest_on_the_terrain(tmp_path):
    """Every thrown hull and compound rests on the tiles (none sunk past the solver's slop, none fell
    through), the dice on a face, and the run goes through USD with its hulls and compounds."""
    import assets

    world, ground, thrown = assets.run(seconds=6.0, count=18, verbose=False, usd=str(tmp_path / "assets.usda"))
    tiles, surface = ground.extra["tiles"], ground.extra["surface"]
    assert len(tiles) == 1 and isinstance(tiles[0].shape, wb.TriangleMesh) and len(thrown) == 18
    assert len(tiles[0].shape.triangles) == 2 * 12 ** 2
    assert all(np.linalg.norm(b.linear_velocity) < 0.05 for _, b in thrown)
    assert assets.sink(thrown, surface) < 0.005
    for _, b in thrown:  # above the ground where it lies, not fallen through or off
        assert b.position[1] > surface(b.position[0], b.position[2])
    for name, b in thrown:
        if name == "die":  # a face's axis straight up
            up = wb.quat.rotate(wb.quat.conj(b.rotation), (0.0, 1.0, 0.0))
            assert np.max(np.abs(up)) > np.cos(np.radians(12.0))  # on a tile tilted up to ~10 degrees
    from pxr import Usd

    end = Usd.Stage.Open(str(tmp_path / "assets.usda")).GetEndTimeCode()  # every hull thrown by then
    loaded, bodies = wb.load_usd(str(tmp_path / "assets.usda"), time=end)
    compounds = sum(name in ("dumbbell", "hammer", "ring") for name, _ in thrown)
    assert any(name == "ring" for name, _ in thrown)  # a decomposed torus
    assert compounds >= 4
    assert sum(isinstance(b.shape, wb.ConvexHull) for b in bodies.values()) == len(thrown) - compounds
    assert sum(isinstance(b.shape, wb.TriangleMesh) for b in bodies.values()) == 1
    assert sum(isinstance(b.shape, wb.Compound) for b in bodies.values()) == compounds
    assert len(bodies) == len(ground.static) + len(thrown)  # the tiles and the four walls


def test_assets_example_on_hull_tiles(tmp_path):
    """--tiles: the same throw onto static hull tiles (the terrain of the hull benchmark)."""
    import assets

    world, ground, thrown = assets.run(seconds=4.0, count=8, verbose=False, tiles=True)
    tiles, surface = ground.extra["tiles"], ground.extra["surface"]
    assert len(tiles) == 12 ** 2 and all(isinstance(t.shape, wb.ConvexHull) for t in tiles)
    assert assets.sink(thrown, surface) < 0.005
    assert all(b.position[1] > surface(b.position[0], b.position[2]) for _, b in thrown)


def test_every_example_is_covered():
    assert EXAMPLES == sorted(QUICK_ARGV)


@pytest.mark.parametrize("name", EXAMPLES)
def test_help_lists_every_option_with_a_help_text(name):
    ap = importlib.import_module(name).parser()
    options = [a for a in ap._actions if not isinstance(a, argparse._HelpAction)]
    assert options, f"{name}: no option"
    for action in options:
        assert action.option_strings, f"{name}: positional {action.dest}"
        assert action.help and action.help.strip() and action.help is not argparse.SUPPRESS, \
            f"{name}: {action.option_strings} has no help text"
    assert "--png" in ap._option_string_actions and "--size" in ap._option_string_actions
    # a one-line description; the rest of the docstring is the epilog, its lines kept as written
    assert ap.description and "\n" not in ap.description
    assert ap.formatter_class is argparse.RawDescriptionHelpFormatter
    text = ap.format_help()
    assert all(line in text for line in ap.epilog.splitlines())


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_writes_a_png_of_the_requested_size(name, tmp_path, capsys):
    from PIL import Image

    png = tmp_path / f"{name}.png"
    assert importlib.import_module(name).main(QUICK_ARGV[name] + ["--png", str(png), "--size", "96x72"]) == 0
    assert str(png) in capsys.readouterr().out
    with Image.open(png) as im:
        assert im.size == (96, 72)
        rgb = np.asarray(im.convert("RGB")).reshape(-1, 3)
    colors, counts = np.unique(rgb, axis=0, return_counts=True)
    assert len(colors) >= 4 and counts.max() < 0.9 * len(rgb)  # a picture, not one flat background


@pytest.mark.parametrize("seconds", [2.0, 1.25])
def test_dominoes_stops_at_the_requested_time(seconds, capsys):
    import dominoes

    r = dominoes.run(count=6, seconds=seconds, verbose=False)
    assert r["steps"] == round(seconds * 60)  # fixed steps after the push, none past the end
    assert r["times"][0] == 0.0 and r["times"][-1] == pytest.approx(seconds)
    assert r["dropped_s"] > 0  # late frames still hit the max_substeps guard
    assert dominoes.main(["--count", "6", "--seconds", str(seconds)]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("t=")]
    assert lines[-1].startswith(f"t={seconds:5.2f}s")  # the time counts from the push
    assert all(float(ln[2:7]) <= seconds for ln in lines)


def test_chapter4_camera_frames_the_boxes():
    world, scene = chapter4.run(seconds=8.0, verbose=False)
    _, ids = wb.render(world, chapter4.camera(scene, 160, 120), return_ids=True)
    red, blue = (float(np.mean(ids == b.index)) for b in (scene.extra["red"], scene.extra["blue"]))
    # measured: red 0.087, blue 0.126 of the image at rest (0.21 together); the old hand-placed
    # camera at 26 m gave 0.007 and 0.008 (~35 px squares at 480 x 360)
    assert red > 0.06 and blue > 0.08 and red + blue > 0.15
