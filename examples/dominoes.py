"""A row of dominoes: the first is pushed, the wave wakes each domino as it passes, and at the end
everything sleeps again. Prints the number of awake bodies over time.

    python examples/dominoes.py [--count 30] [--seconds 30] [--render-fps 240]

The loop renders at ``--render-fps`` and lets ``step(dt, max_substeps=4, fixed_dt=1/60)`` keep
physics at 60 Hz: frames that arrive late (here: every 100th frame takes 0.2 s) run at most 4 fixed
steps and drop the rest, Bullet's guard against the spiral of death.
"""

import argparse

import numpy as np
import warp as wp

import warpbody as wb

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # no kernel-cache chatter (warp >= 1.19)
wp.config.quiet = True  # the same for older warp


def run(count=30, seconds=30.0, render_fps=240.0, verbose=True):
    world = wb.World()
    scene = wb.scenes.dominoes(world, count)
    first = scene.dynamic[0]
    for _ in range(150):  # let them settle and fall asleep first
        world.step(1 / 60)
    first.apply_impulse((0.12, 0.0, 0.0), point=first.position + (0.0, 0.45, 0.0))
    awake, fallen, steps, dropped = [], [], 0, 0.0
    t, frame = 0.0, 0
    while t < seconds:
        dt = 0.2 if frame % 100 == 99 else 1.0 / render_fps  # a late frame now and then
        due = world.local_time + dt
        n = world.step(dt, max_substeps=4, fixed_dt=1 / 60)
        dropped += max(due - n / 60 - world.local_time, 0.0)
        steps += n
        t += dt
        frame += 1
        if n and world.step_count % 30 == 0:
            rot = world.get_rotations(scene.dynamic)
            tilt = np.degrees(2 * np.arcsin(np.clip(np.linalg.norm(rot[:, :3], axis=1), 0, 1)))
            awake.append(world.awake_count)
            fallen.append(int(np.sum(tilt > 45)))
            if verbose:
                print(f"t={world.time:5.2f}s  awake {awake[-1]:3d}  fallen {fallen[-1]:3d} of {count}")
    return {"awake": awake, "fallen": fallen, "steps": steps, "dropped_s": dropped, "world": world}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=30)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--render-fps", type=float, default=240.0)
    a = ap.parse_args(argv)
    r = run(a.count, a.seconds, a.render_fps)
    print(f"fixed steps {r['steps']}, time dropped by the max_substeps guard {r['dropped_s']:.2f} s")
    print(f"peak awake {max(r['awake'])}, awake at the end {r['awake'][-1]}, fallen {r['fallen'][-1]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
