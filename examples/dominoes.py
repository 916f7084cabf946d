"""A row of dominoes: the first is pushed, the wave wakes each domino as it passes, and at the end
everything sleeps again. Prints the number of awake and fallen dominoes every half second.

    python examples/dominoes.py [--count 30] [--seconds 30] [--render-fps 240] [--png PATH]

The dominoes first settle (and fall asleep) for 2.5 s; then the first one is pushed, and
``--seconds`` of simulated time run from that push (the printed t counts from it). The loop renders
at ``--render-fps`` and lets ``step(dt, max_substeps=4, fixed_dt=1/60)`` keep physics at 60 Hz:
frames that arrive late (here: every 100th frame takes 0.2 s) run at most 4 fixed steps and drop
the rest of their time, Bullet's guard against the spiral of death. Dropped time is not simulated,
so the run takes more frames than seconds × render fps.
"""

import numpy as np

import warpbody as wb
from _common import add_image_options, bounds, frame, parser as _parser

FIXED_DT = 1 / 60
SETTLE_STEPS = 150  # 2.5 s: the row settles and falls asleep before the push
SAMPLE_STEPS = 30  # a sample (and a printed line) every half second of simulated time
LATE_EVERY, LATE_DT = 100, 0.2  # every 100th frame arrives 0.2 s late
MAX_SUBSTEPS = 4


def camera(scene, width=640, height=480):
    """A camera that frames the row of dominoes at their current poses, from the front and above."""
    return frame(*bounds(scene.dynamic), width, height, view=(0.35, 0.6, 1.0))


def run(count=30, seconds=30.0, render_fps=240.0, verbose=True, png=None, size=(640, 480)):
    """Push the first domino and simulate ``seconds`` from the push. Returns the samples (``times``
    since the push, ``awake``, ``fallen``), the fixed ``steps`` taken, the ``dropped_s`` time the
    max_substeps guard dropped, the ``frames`` rendered and the ``world``."""
    world = wb.World()
    scene = wb.scenes.dominoes(world, count)
    first = scene.dynamic[0]
    for _ in range(SETTLE_STEPS):
        world.step(FIXED_DT)
    first.apply_impulse((0.12, 0.0, 0.0), point=first.position + (0.0, 0.45, 0.0))
    target = int(round(seconds / FIXED_DT))  # fixed steps from the push to the end
    start = world.step_count
    times, awake, fallen = [], [], []

    def sample(done):
        rot = world.get_rotations(scene.dynamic)
        tilt = np.degrees(2 * np.arcsin(np.clip(np.linalg.norm(rot[:, :3], axis=1), 0, 1)))
        times.append(done * FIXED_DT)
        awake.append(world.awake_count)
        fallen.append(int(np.sum(tilt > 45)))
        if verbose:
            print(f"t={times[-1]:5.2f}s  awake {awake[-1]:3d}  fallen {fallen[-1]:3d} of {count}")

    dropped, frame_count, done = 0.0, 0, 0
    sample(0)
    while done < target:
        dt = LATE_DT if frame_count % LATE_EVERY == LATE_EVERY - 1 else 1.0 / render_fps
        # the last frame ends exactly at the requested time: no fixed step runs past it
        dt = min(dt, (target - done) * FIXED_DT - world.local_time)
        due = world.local_time + dt
        n = world.step(dt, max_substeps=MAX_SUBSTEPS, fixed_dt=FIXED_DT)
        dropped += max(due - n * FIXED_DT - world.local_time, 0.0)
        frame_count += 1
        before, done = done, world.step_count - start
        if done // SAMPLE_STEPS > before // SAMPLE_STEPS or (done == target and done % SAMPLE_STEPS):
            sample(done)
    if png:
        wb.save_png(wb.render(world, camera(scene, *size), debug_mode=wb.DBG_DRAW_WIREFRAME), png)
    return {"times": times, "awake": awake, "fallen": fallen, "steps": done, "dropped_s": dropped,
            "frames": frame_count, "world": world, "scene": scene}


def parser():
    ap = _parser(__doc__)
    ap.add_argument("--count", type=int, default=30, help="dominoes in the row (default 30)")
    ap.add_argument("--seconds", type=float, default=30.0,
                    help="simulated time [s] to run after the push (default 30)")
    ap.add_argument("--render-fps", type=float, default=240.0,
                    help="frames per second of the render loop that calls step() (default 240)")
    add_image_options(ap)
    return ap


def main(argv=None):
    a = parser().parse_args(argv)
    r = run(a.count, a.seconds, a.render_fps, png=a.png, size=a.size)
    print(f"fixed steps {r['steps']} in {r['frames']} frames, time dropped by the max_substeps guard "
          f"{r['dropped_s']:.2f} s")
    print(f"peak awake {max(r['awake'])}, awake at the end {r['awake'][-1]}, fallen {r['fallen'][-1]}")
    if a.png:
        print(f"wrote {a.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
