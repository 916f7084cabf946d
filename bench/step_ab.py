"""A/B timing of one tree against another, and whether both give the same numbers. Run it once per
tree, alternating, with PYTHONPATH at each checkout:

    PYTHONPATH=/path/to/old python bench/step_ab.py old [--scene islands|pile|tower20] [--substeps 8|auto|k]
    PYTHONPATH=. python bench/step_ab.py new [...] [--kernel build]

The scene settles (islands 60 steps, the pile 300, the tower 60; sleeping off), then prints the
median of 7 chunks of step() calls and of 5 chunks of bare graph replays [ms a step; µs for the
tower], and a hash of every body position after the timed steps: two trees that compute the same
numbers print the same hash. ``--kernel build`` also times the captured launch of
``contact_solver.build_batches`` alone (100 replays a chunk), ``--kernel solve`` one velocity pass
(``contact_solver.solve`` with bias, every color), ``--kernel reuse`` ``narrowphase.reuse_manifolds``."""

import argparse
import hashlib
import statistics
import time

import numpy as np
import warp as wp

import warpbody as wb

SCENES = {"islands": (lambda w: wb.scenes.islands(w, 32, 4), 60, 30),
          "pile": (lambda w: wb.scenes.pile(w, 1000), 300, 15),
          "tower20": (lambda w: wb.scenes.tower(w, 20), 60, 300)}


def chunks(run, n, per):
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        for _ in range(per):
            run()
        wp.synchronize()
        out.append((time.perf_counter() - t0) / per)
    return statistics.median(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("label", nargs="?", default="this tree")
    ap.add_argument("--scene", choices=sorted(SCENES), default="islands")
    ap.add_argument("--substeps", default="8", help='an int or "auto"')
    ap.add_argument("--kernel", choices=("build", "solve", "reuse"), help="also time this stage's launch alone")
    a = ap.parse_args(argv)
    substeps = a.substeps if a.substeps == "auto" else int(a.substeps)
    build, settle, per = SCENES[a.scene]
    world = wb.World(sleeping=False, solver_substeps=substeps)
    build(world)
    for _ in range(settle):
        world.step(1 / 60)
    step = chunks(lambda: world.step(1 / 60), 7, per)
    # the pipeline's graph (before issue 14 the world held it: World._fixed_step_graph)
    pipeline = getattr(world, "pipeline", None)
    graph = pipeline.fixed_step_graph() if pipeline is not None else getattr(world, "_fixed_step_graph")()
    digest = hashlib.sha1(np.ascontiguousarray(world.get_positions()).tobytes()).hexdigest()[:10]
    replay = chunks(lambda: wp.capture_launch(graph), 5, per)
    unit, scale = ("µs", 1e6) if a.scene == "tower20" else ("ms", 1e3)
    line = (f"{a.label} {a.scene} at {world.solver_substeps} substeps: step {step * scale:.3f} {unit}, "
            f"replay {replay * scale:.3f} {unit}, positions {digest}")
    if a.kernel:
        from warpbody import contact_solver as cs
        from warpbody import narrowphase

        bodies, contacts, graph_ = world.bodies_storage, world.contacts_buffers, world.constraint_graph
        stages = {
            "build": ("build_batches", lambda: cs.build_batches(bodies, contacts, graph_)),
            # one velocity pass with bias over every color (it moves the velocities)
            "solve": ("solve", lambda: cs.solve(bodies, contacts, graph_, pipeline.dt, pipeline.substeps,
                                                use_bias=True)),
            "reuse": ("reuse_manifolds", lambda: narrowphase.reuse_manifolds(bodies, contacts)),
        }
        name, launch = stages[a.kernel]
        with wp.ScopedCapture(device=world.device) as cap:
            launch()
        line += f", {name} {chunks(lambda: wp.capture_launch(cap.graph), 7, 100) * 1e3:.3f} ms"
    print(line)


if __name__ == "__main__":
    main()
