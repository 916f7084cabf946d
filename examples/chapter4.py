"""The book's chapter-4 scene: a red box dropped on the ground, a blue one dropped on its edge.

    python examples/chapter4.py [--seconds 8] [--images DIR]

The blue box lands on the red one, tilts off it and falls to the ground; the red box stays put.
``--images DIR`` saves a PNG every half second with Bullet's wireframe and AABB debug drawing on:
wireframes are white while a box moves and turn green once it sleeps (the ground, static, is
green throughout; AABBs are red).
"""

import argparse
import os

import numpy as np
import warp as wp

import warpbody as wb

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # no kernel-cache chatter (warp >= 1.19)
wp.config.quiet = True  # the same for older warp

DEBUG_MODE = wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_AABB


def camera(width=480, height=360):
    return wb.Camera(position=(6.0, 9.0, 26.0), target=(2.0, 7.0, 0.0), fov_y=50.0, width=width, height=height)


def run(seconds=8.0, verbose=True, images=None, every=30, size=(480, 360)):
    """Simulate; with ``images`` (a folder) save a frame every ``every`` steps and after the last
    one, listed in ``scene.extra["images"]`` as (time, blue box's activation state, path)."""
    world = wb.World(gravity=(0.0, -9.81, 0.0))
    scene = wb.scenes.chapter4(world)
    red, blue = scene.extra["red"], scene.extra["blue"]
    recorder = None
    if images is not None:
        recorder = wb.Recorder(world, camera(*size), os.path.join(images, "chapter4_{:03d}.png"),
                               debug_mode=DEBUG_MODE)
        scene.extra["images"] = []
    steps = int(round(seconds * 60))
    for k in range(steps):
        world.step(1 / 60, max_substeps=1, fixed_dt=1 / 60)
        if verbose and k % 60 == 0:
            print(f"t={world.time:5.2f}s  red y={red.position[1]:6.3f}  blue=({blue.position[0]:6.3f}, "
                  f"{blue.position[1]:6.3f})")
        if recorder is not None and ((k + 1) % every == 0 or k == steps - 1):
            recorder.capture()
            scene.extra["images"].append((world.time, blue.activation_state, recorder.frames[-1]))
    return world, scene


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--images", metavar="DIR", help="save debug-drawn PNGs every 0.5 s into DIR")
    a = ap.parse_args(argv)
    world, scene = run(a.seconds, images=a.images)
    red, blue = scene.extra["red"], scene.extra["blue"]
    off = np.linalg.norm(red.position - scene.extra["red_rest"])
    print(f"red box {off * 100:.1f} cm from its rest pose; blue box at y = {blue.position[1]:.2f} m")
    if a.images:
        names = {wb.ACTIVE_TAG: "active", wb.ISLAND_SLEEPING: "asleep", wb.WANTS_DEACTIVATION: "wants deactivation"}
        for t, state, path in scene.extra["images"]:
            print(f"  t={t:5.2f}s  blue {names.get(state, state):18s} {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
