"""A/B timing of one tree against another: the awake islands (32×32 towers of 4), step() and the
bare graph replay. Run it once per tree, alternating, with PYTHONPATH at each checkout:

    PYTHONPATH=/path/to/old python bench/step_ab.py old
    PYTHONPATH=. python bench/step_ab.py new

Prints the median of 7 chunks of 30 step() calls and of 5 chunks of 30 graph replays [ms]."""

import statistics
import sys
import time

import warp as wp

import warpbody as wb


def main(label):
    world = wb.World(sleeping=False)
    wb.scenes.islands(world, 32, 4)
    for _ in range(60):
        world.step(1 / 60)
    steps = []
    for _ in range(7):
        t0 = time.perf_counter()
        for _ in range(30):
            world.step(1 / 60)
        steps.append((time.perf_counter() - t0) / 30 * 1e3)
    # the pipeline's graph (before issue 14 the world held it: World._fixed_step_graph)
    pipeline = getattr(world, "pipeline", None)
    graph = pipeline.fixed_step_graph() if pipeline is not None else getattr(world, "_fixed_step_graph")()
    replays = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(30):
            wp.capture_launch(graph)
        wp.synchronize()
        replays.append((time.perf_counter() - t0) / 30 * 1e3)
    print(f"{label} step {statistics.median(steps):.3f} ms, replay {statistics.median(replays):.3f} ms")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "this tree")
