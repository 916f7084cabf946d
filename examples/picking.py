"""Mouse picking, scripted: pick a box at its corner, drag it onto another box, release it.

    python examples/picking.py [--png PATH] [--size 640x480]

The Bullet book's picking demo with the mouse replaced by a script: the cursor presses on the near
top corner of the left box, lifts it, carries it over the right box and lowers it there (30 small
moves per leg, one per frame, as a drag would), and lets go; the box settles on the other and both
fall asleep.

The window is a wb.Camera framed on the region the drag covers (both boxes and the air above
them); the cursor's pixels are that camera's projections of points next to the boxes.
"""

import numpy as np

import warpbody as wb
from _common import add_image_options, frame, parser as _parser

HALF = 0.5  # m, the boxes' half extent
LIFT = 2.6  # m, how high above a box's centre the cursor carries the held corner


def camera(width=640, height=480):
    """The window: framed on both boxes and the air the held box passes through."""
    return frame((-2 - HALF, 0.0, -HALF), (2 + HALF, HALF + LIFT + HALF, HALF), width, height,
                 view=(0.0, 0.3, 1.0))


def run(verbose=True, png=None, size=(640, 480)):
    world = wb.World()
    wb.scenes.ground(world)
    left = world.create_body(wb.Box((HALF,) * 3), mass=1.0, color=wb.scenes.RED, position=(-2, HALF, 0))
    right = world.create_body(wb.Box((HALF,) * 3), mass=1.0, color=wb.scenes.BLUE, position=(2, HALF, 0))
    cam = camera(*size)
    picker = wb.Picker(world, cam)

    def say(what):
        if verbose:
            print(f"t={world.time:5.2f}s  {what:<26} left={np.round(left.position, 3)}  "
                  f"right={np.round(right.position, 3)}")

    corner = np.array([0.9, 0.9, 0.9]) * HALF  # the near top corner, just inside the box
    press = cam.project(left.position + corner)
    held = picker.pick(*press)
    say(f"pick at pixel {np.round(press, 1)}: {'left box' if held == left else held}")
    # the cursor's path, as a hand would move it: up, across, and down onto the right box
    path = [press, cam.project(left.position + corner + (0, LIFT, 0)),
            cam.project(right.position + corner + (0, LIFT, 0)), cam.project(right.position + corner + (0, 1.6, 0))]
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
    if png:
        wb.save_png(wb.render(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME), png)
    return world, left, right


def parser():
    ap = _parser(__doc__)
    add_image_options(ap)
    return ap


def main(argv=None):
    a = parser().parse_args(argv)
    run(png=a.png, size=a.size)
    if a.png:
        print(f"wrote {a.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
