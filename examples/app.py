"""The interactive application: a window on a scene with the Bullet book's mouse and keyboard controls.

    python examples/app.py [--scene chapter4|stack|dominoes|pile|picking|joints] [--size 640x480]
                           [--frames N --png PATH] [--debug wireframe,aabb] [--no-hud]

Left-drag a box to carry it, right-click to shoot one, D destroys the box under the cursor, W / B /
C / J toggle wireframes, AABBs, contact points and constraints; middle-drag (or Alt+left-drag)
orbits, Shift+middle-drag pans, the wheel zooms; Space pauses, S steps, R resets, H lists the
keys, Esc or Q quits. The HUD (top left) shows fps, ms per step and per render, the bodies, the
awake ones, the contacts and the debug flags that are on.

Physics runs at the fixed step through world.step(elapsed, max_substeps, fixed_dt), and each frame
draws the poses interpolated between the last two steps, as the Bullet book does. ``--frames N``
opens no window: it renders N frames through the same controller (one fixed step each) and prints
their timings; ``--png`` saves the last frame. The same program is the ``warpbody-app`` command.
"""

import warpbody as wb
from _common import parser as _parser


def parser():
    return wb.app.add_arguments(_parser(__doc__))


def main(argv=None):
    return wb.app.launch(parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
