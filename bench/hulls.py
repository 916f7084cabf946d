"""1000 convex hulls (at most 32 vertices each) rain onto a terrain of static hull tiles:
warpbody against pybullet on the same scene, in one run.

    python bench/hulls.py [--n 1000] [--seconds 8] [--rounds 16] [--out FILE]

The scene is ``wb.scenes.hull_pile`` (16 kinds of random hulls of 24 points, 0.3 kg, friction
0.6, over a 12 x 12 m height field of 24 x 24 static hull tiles inside walls). pybullet gets a
replica built from the warpbody world by bench/peers.py (btConvexHullShape of the same vertices
in the same body frame, warpbody's mass and principal inertia, maximal-coordinate btRigidBody,
damping 0, friction matched, 10 solver iterations: Bullet's default). Both at 60 Hz, sleeping
off, single-threaded. The run is cut into ``--rounds`` chunks; each round steps warpbody's
chunk, then pybullet's, back to back (the VM's speed swings ~2x within minutes: interleaving keeps
the ratio honest), and the ratio reported is the median over rounds of warpbody ÷ pybullet. The
first round holds the pile's start (falling, few contacts), the last ones the settled pile. Also
reported: how deep each engine's hulls sank below the terrain's surface at the end.
"""

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import peers  # noqa: E402
import warpbody as wb  # noqa: E402


def _sink(surface, shapes, positions, rotations):
    """[m] the deepest vertex below the terrain's surface under it (> 0: sunk)."""
    deepest = 0.0
    for shape, p, q in zip(shapes, positions, rotations):
        x, y, z, w = q
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        v = np.asarray(shape.vertices) @ R.T + p
        deepest = max(deepest, float(np.max(surface(v[:, 0], v[:, 2]) - v[:, 1])))
    return deepest


def run(n, seconds, rounds, mesh=False):
    world = wb.World(sleeping=False)
    scene = wb.scenes.hull_pile(world, n, mesh=mesh)
    shapes = [b.shape for b in scene.dynamic]
    vertices = max(len(s.vertices) for s in shapes)
    sim = peers.build_pybullet(world, 60, 10)
    world.step(1 / 60)  # compile and capture outside the timing
    sim.step()
    frames = max(1, int(round(seconds * 60)) // rounds)
    ours, theirs, ratios = [], [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(frames):
            world.step(1 / 60)
        a = (time.perf_counter() - t0) * 1e3 / frames
        t0 = time.perf_counter()
        for _ in range(frames):
            sim.step()
        b = (time.perf_counter() - t0) * 1e3 / frames
        ours.append(a)
        theirs.append(b)
        ratios.append(a / b)
    surface = scene.extra["surface"]
    sink_ours = _sink(surface, shapes, world.get_positions(scene.dynamic), world.get_rotations(scene.dynamic))
    sink_theirs = _sink(surface, shapes, sim.positions(), sim.rotations())
    fell_ours = int(np.sum(world.get_positions(scene.dynamic)[:, 1] < -1.0))
    fell_theirs = int(np.sum(sim.positions()[:, 1] < -1.0))
    sim.close()
    return dict(n=n, seconds=seconds, rounds=rounds, frames_per_round=frames, max_hull_vertices=vertices,
                tiles=len(scene.extra["tiles"]), terrain="triangle mesh" if mesh else "hull tiles", warpbody_ms=ours, pybullet_ms=theirs, ratios=ratios,
                ratio_median=statistics.median(ratios), ratio_settled=statistics.median(ratios[rounds // 2:]),
                warpbody_ms_median=statistics.median(ours), pybullet_ms_median=statistics.median(theirs),
                sink_m={"warpbody": sink_ours, "pybullet": sink_theirs},
                fell_through={"warpbody": fell_ours, "pybullet": fell_theirs},
                contacts_warpbody=len(world.contacts().separation), pybullet=sim.settings["engine"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="hulls (default 1000)")
    ap.add_argument("--seconds", type=float, default=8.0, help="simulated time [s] (default 8)")
    ap.add_argument("--rounds", type=int, default=16, help="interleaved chunks (default 16)")
    ap.add_argument("--mesh", action="store_true",
                    help="the terrain one static triangle mesh (wb.TriangleMesh; pybullet: btBvhTriangleMeshShape)")
    ap.add_argument("--out", help="write the results as JSON")
    a = ap.parse_args(argv)
    r = run(a.n, a.seconds, a.rounds, a.mesh)
    r["machine"] = f"{platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    ground = "one triangle mesh" if a.mesh else f"{r['tiles']} hull tiles"
    print(f"{r['n']} hulls (<= {r['max_hull_vertices']} vertices) on {ground}, 60 Hz, "
          f"{r['seconds']} s in {r['rounds']} interleaved rounds ({r['pybullet']})")
    print("| round | warpbody ms/step | pybullet ms/step | ratio |")
    print("|---|---|---|---|")
    for k, (x, y, q) in enumerate(zip(r["warpbody_ms"], r["pybullet_ms"], r["ratios"])):
        print(f"| {k} | {x:.2f} | {y:.2f} | {q:.2f} |")
    print(f"median ratio {r['ratio_median']:.2f} (settled half {r['ratio_settled']:.2f}); warpbody "
          f"{r['warpbody_ms_median']:.2f} ms, pybullet {r['pybullet_ms_median']:.2f} ms (medians of rounds); "
          f"deepest vertex below the terrain: warpbody {r['sink_m']['warpbody'] * 1e3:.1f} mm, pybullet "
          f"{r['sink_m']['pybullet'] * 1e3:.1f} mm; fell through: {r['fell_through']}")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(r, f, indent=1)
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
