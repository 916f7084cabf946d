"""warpbody's main example: a tower of 20 boxes and a pyramid of 210 side by side.

    python examples/stack.py [--seconds 10] [--tower 20] [--base 20] [--png out.png] [--gif out.gif]
                             [--size 640x480] [--usd out.usda]

Simulates at Bullet's default 60 Hz fixed step (a progress bar on stderr) and prints a short
report: bodies, contacts, ms per step, and how far the stacks drifted (they stand if no box moved
more than 2 cm). ``--png`` saves an image of the last frame, ``--gif`` an animation of the run
(15 frames per simulated second), both with wireframes on so that the boxes of a stack stand
apart (white: awake; sleeping is off here). ``--usd out.usda`` records the run into a USD stage
(wb.UsdRecorder, one frame per step).
"""

import time

import numpy as np

import warpbody as wb
from _common import add_image_options, parser as _parser, progress

STANDING_DRIFT = 0.02  # m


def build(tower_height=20, pyramid_base=20):
    # sleeping off: the report judges the solver, not a stack that fell asleep after 2 s
    world = wb.World(gravity=(0.0, -9.81, 0.0), sleeping=False)
    tower = wb.scenes.tower(world, tower_height, origin=(-6.0, 0.0, 0.0))
    pyramid = wb.scenes.pyramid(world, pyramid_base, origin=(pyramid_base / 2 + 2.0, 0.0, 0.0),
                                with_ground=False)
    return world, tower, pyramid


def camera(tower_height=20, pyramid_base=20, width=640, height=480):
    """A view of both stacks: x from the tower (-6) to the pyramid's right end, y up to the top."""
    x0, x1 = -6.5, pyramid_base + 2.5
    top = max(tower_height, pyramid_base)
    centre = np.array([(x0 + x1) / 2, top / 2, 0.0])
    dist = 1.15 * max((x1 - x0) / 2 / (np.tan(np.radians(22.5)) * width / height), top / 2 / np.tan(np.radians(22.5)))
    return wb.Camera(position=centre + [0.0, 0.25 * dist, dist], target=centre, fov_y=45.0,
                     width=width, height=height)


GIF_EVERY = 4  # steps per GIF frame: 15 frames per simulated second
IMAGE_DEBUG_MODE = wb.DBG_DRAW_WIREFRAME


def run(seconds=10.0, tower_height=20, pyramid_base=20, show_progress=True, png=None, gif=None,
        size=(640, 480), usd=None):
    world, tower, pyramid = build(tower_height, pyramid_base)
    cam = camera(tower_height, pyramid_base, *size)
    recorder = wb.Recorder(world, cam, gif, fps=60 / GIF_EVERY, debug_mode=IMAGE_DEBUG_MODE) if gif else None
    stage = wb.UsdRecorder(world, usd, fps=60.0) if usd else None
    if stage:
        stage.record()  # the initial poses at time code 0
    steps = int(round(seconds * 60))
    times = []
    bar = progress(steps, show_progress)
    for k in range(steps):
        t0 = time.perf_counter()
        world.step(1 / 60, max_substeps=1, fixed_dt=1 / 60)
        times.append(time.perf_counter() - t0)
        if recorder is not None and k % GIF_EVERY == 0:
            recorder.capture()
        if stage:
            stage.record()
        bar.update()
    bar.close()
    files = []
    if recorder is not None:
        files.append(recorder.save())
    if png:
        files.append(wb.save_png(wb.render(world, cam, debug_mode=IMAGE_DEBUG_MODE), png))
    if stage:
        stage.save()
        files.append(usd)
    return {
        "files": files,
        "bodies": world.body_count,
        "contacts": len(world.contacts()),
        "ms_per_step": 1e3 * float(np.median(times[min(10, steps - 1):])),
        "first_step_s": times[0],
        "tower_drift_m": tower.max_drift(world),
        "pyramid_drift_m": pyramid.max_drift(world),
        "seconds": seconds,
    }


def parser():
    ap = _parser(__doc__)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated time [s] (default 10)")
    ap.add_argument("--tower", type=int, default=20, help="boxes in the tower (default 20)")
    ap.add_argument("--base", type=int, default=20, help="boxes in the pyramid's bottom row (default 20)")
    images = add_image_options(ap)
    images.add_argument("--gif", metavar="PATH", help="save the run as an animated GIF (15 frames per second)")
    ap.add_argument_group("USD").add_argument("--usd", metavar="OUT.usda",
                                              help="record the run into this USD file (.usda text, .usd/.usdc binary)")
    return ap


def main(argv=None):
    a = parser().parse_args(argv)
    r = run(a.seconds, a.tower, a.base, png=a.png, gif=a.gif, size=a.size, usd=a.usd)
    print(f"bodies           {r['bodies']}")
    print(f"contact points   {r['contacts']}")
    print(f"ms per step      {r['ms_per_step']:.2f}  (median; first step incl. compile {r['first_step_s']:.1f} s)")
    for name, key in (("tower", "tower_drift_m"), ("pyramid", "pyramid_drift_m")):
        d = r[key]
        state = "standing" if d < STANDING_DRIFT else "FELL"
        print(f"{name:8s} drift   {100 * d:6.2f} cm after {r['seconds']:g} s  -> {state}")
    for path in r["files"]:
        print(f"wrote            {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
