"""Mouse picking, scripted: pick a box at its corner, drag it onto another box, release it.

    python examples/picking.py

The seed application's screenshot scenario with the mouse replaced by a script: the cursor presses
on the near top corner of the left box, lifts it, carries it over the right box and lowers it
there (30 small moves per leg, one per frame, as a drag would), and lets go; the box settles on the
other and both fall asleep.
"""

import argparse

import numpy as np
import warp as wp

import warpbody as wb

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # no kernel-cache chatter (warp >= 1.19)
wp.config.quiet = True  # the same for older warp


def run(verbose=True):
    world = wb.World()
    wb.scenes.ground(world)
    left = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, color=wb.scenes.RED, position=(-2, 0.5, 0))
    right = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, color=wb.scenes.BLUE, position=(2, 0.5, 0))
    camera = wb.Camera(position=(0, 4, 12), target=(0, 0.5, 0), width=640, height=480)
    picker = wb.Picker(world, camera)

    def say(what):
        if verbose:
            print(f"t={world.time:5.2f}s  {what:<26} left={np.round(left.position, 3)}  "
                  f"right={np.round(right.position, 3)}")

    press = camera.project(left.position + [0.45, 0.45, 0.45])  # the near top corner
    held = picker.pick(*press)
    say(f"pick at pixel {np.round(press, 1)}: {'left box' if held == left else held}")
    # the cursor's path, as a hand would move it: up, across, and down onto the right box
    path = [press, camera.project(left.position + [0.45, 2.6, 0.45]),
            camera.project(right.position + [0.45, 2.6, 0.45]), camera.project(right.position + [0.45, 1.6, 0.45])]
    for a, b in zip(path, path[1:]):
        for k in range(1, 31):
            picker.drag(*(a + (b - a) * k / 30))
            world.step(1 / 60)
    for _ in range(60):  # hold it there a second
        world.step(1 / 60)
    say("dragged above the right box")
    picker.release()
    for _ in range(240):
        world.step(1 / 60)
    say("released")
    if verbose:
        print(f"left box is {'asleep' if left.is_sleeping else 'awake'} on top of the right box: "
              f"{abs(left.position[1] - 1.5) < 0.05 and abs(left.position[0] - 2.0) < 0.5}")
    return world, left, right


def main(argv=None):
    argparse.ArgumentParser(description=__doc__).parse_args(argv)
    run()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
