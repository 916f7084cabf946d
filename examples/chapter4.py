"""The book's chapter-4 scene: a red box dropped on the ground, a blue one dropped on its edge.

    python examples/chapter4.py [--seconds 6]

The blue box lands on the red one, tilts off it and falls to the ground; the red box stays put.
"""

import argparse

import numpy as np
import warp as wp

import warpbody as wb

wp.config.quiet = True  # no kernel-cache chatter in the report


def run(seconds=6.0, verbose=True):
    world = wb.World(gravity=(0.0, -9.81, 0.0))
    scene = wb.scenes.chapter4(world)
    red, blue = scene.extra["red"], scene.extra["blue"]
    steps = int(round(seconds * 60))
    for k in range(steps):
        world.step(1 / 60, max_substeps=1, fixed_dt=1 / 60)
        if verbose and k % 60 == 0:
            print(f"t={world.time:5.2f}s  red y={red.position[1]:6.3f}  blue=({blue.position[0]:6.3f}, "
                  f"{blue.position[1]:6.3f})")
    return world, scene


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=6.0)
    a = ap.parse_args(argv)
    world, scene = run(a.seconds)
    red, blue = scene.extra["red"], scene.extra["blue"]
    off = np.linalg.norm(red.position - scene.extra["red_rest"])
    print(f"red box {off * 100:.1f} cm from its rest pose; blue box at y = {blue.position[1]:.2f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
