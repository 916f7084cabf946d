"""The examples are tests too (issue 2/3)."""

import os
import sys

import numpy as np

import warpbody as wb

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))

import chapter4  # noqa: E402
import stack  # noqa: E402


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
