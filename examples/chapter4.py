"""The Bullet book's chapter-4 scene: a red box dropped on the ground, a blue one dropped on its edge.

    python examples/chapter4.py [--seconds 8] [--images DIR] [--png PATH] [--size 480x360]

The blue box lands on the red one, tilts off it and falls to the ground; the red box stays put.
Each image is drawn with Bullet's wireframe and AABB debug drawing on: wireframes are white while
a box moves and turn green once it sleeps (the ground, static, is green throughout; AABBs are red).
The camera frames the two boxes where they are when the image is taken (it is computed from their
bounds, so it follows them down). ``--images DIR`` saves a PNG every half second and after the
last step, ``--png PATH`` the last frame.
"""

import os

import numpy as np

import warpbody as wb
from _common import add_image_options, bounds, frame, parser as _parser

DEBUG_MODE = wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_AABB
STATE_NAMES = {wb.ACTIVE_TAG: "active", wb.ISLAND_SLEEPING: "asleep", wb.WANTS_DEACTIVATION: "wants deactivation",
               wb.DISABLE_DEACTIVATION: "disable deactivation", wb.DISABLE_SIMULATION: "disable simulation"}


def camera(scene, width=480, height=360, cam=None):
    """A camera that frames the scene's two boxes at their current poses (``cam``: re-aim that one)."""
    return frame(*bounds(scene.dynamic), width, height, camera=cam)


def run(seconds=8.0, verbose=True, images=None, every=30, size=(480, 360), png=None):
    """Simulate; with ``images`` (a folder) save a frame every ``every`` steps and after the last
    one, listed in ``scene.extra["images"]`` as (time, blue box's activation state, path); with
    ``png`` save the last frame there."""
    world = wb.World(gravity=(0.0, -9.81, 0.0))
    scene = wb.scenes.chapter4(world)
    red, blue = scene.extra["red"], scene.extra["blue"]
    cam = camera(scene, *size)
    recorder = None
    if images is not None:
        recorder = wb.Recorder(world, cam, os.path.join(images, "chapter4_{:03d}.png"), debug_mode=DEBUG_MODE)
        scene.extra["images"] = []
    steps = int(round(seconds * 60))
    for k in range(steps):
        world.step(1 / 60, max_substeps=1, fixed_dt=1 / 60)
        if verbose and (k + 1) % 60 == 0:
            print(f"t={world.time:5.2f}s  red y={red.position[1]:6.3f}  blue=({blue.position[0]:6.3f}, "
                  f"{blue.position[1]:6.3f})")
        if recorder is not None and ((k + 1) % every == 0 or k == steps - 1):
            camera(scene, cam=cam)  # follow the boxes
            recorder.capture()
            scene.extra["images"].append((world.time, blue.activation_state, recorder.frames[-1]))
    if png:
        image = wb.render(world, camera(scene, cam=cam), debug_mode=DEBUG_MODE)
        scene.extra["png"] = wb.save_png(image, png)
    return world, scene


def parser():
    ap = _parser(__doc__)
    ap.add_argument("--seconds", type=float, default=8.0, help="simulated time [s] (default 8)")
    images = add_image_options(ap, default_size="480x360")
    images.add_argument("--images", metavar="DIR", help="save a debug-drawn PNG every 0.5 s into DIR")
    return ap


def main(argv=None):
    a = parser().parse_args(argv)
    world, scene = run(a.seconds, images=a.images, size=a.size, png=a.png)
    red, blue = scene.extra["red"], scene.extra["blue"]
    off = np.linalg.norm(red.position - scene.extra["red_rest"])
    print(f"red box {off * 100:.1f} cm from its rest pose; blue box at y = {blue.position[1]:.2f} m")
    for t, state, path in scene.extra.get("images", []):
        print(f"  t={t:5.2f}s  blue {STATE_NAMES.get(state, state):18s} {path}")
    if a.png:
        print(f"wrote {a.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
