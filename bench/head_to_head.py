"""warpbody against PhysX with the timed chunks interleaved: the ratio a shared, noisy machine gives.

    python bench/head_to_head.py [--scenes pile1000,islands32x32x4] [--rounds 15] [--frames 6]
                                 [--substeps 8,auto] [--peer physx_pgs_4_1] [--out FILE]

``bench/solver.py`` times warpbody's chunks, then the peer's: on this project's VM, whose speed
swings by 2x within minutes (other tenants), a slow spell that falls on one engine's chunks moves
the ratio as much as a real change does (two runs ten minutes apart gave 0.81x and 1.48x of PhysX,
the second with faster code). Here every engine is built and settled first (same scene, same
settling as solver.py), then each round times one chunk of ``--frames`` frames of each engine back
to back, and the reported ratio is the median over the rounds of that round's warpbody ÷ peer.
Each engine's ms/frame is the median of its chunks. Single-threaded, 60 Hz, sleeping off, as in
solver.py.
"""

import argparse
import json
import os
import platform
import sys
import time

import numpy as np
import warp as wp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import solver  # noqa: E402  (its scenes, peers and warpbody set-up)
import warpbody as wb  # noqa: E402


def settle_warpbody(spec, substeps):
    world = wb.World(sleeping=False, solver_substeps=substeps)
    scene = spec["build"](world)
    for _ in range(spec["settle"] + 1):  # (+1: compile and capture outside the timing)
        world.step(1 / 60)
    return world, scene


def head_to_head(name, rounds, frames, substeps, peer):
    spec = solver.SCENES[name]
    engines = {}
    first_world = None
    for sub in substeps:
        world, scene = settle_warpbody(spec, sub)
        first_world = first_world or world
        engines[f"warpbody_{sub}"] = (lambda w=world: w.step(1 / 60), world)
    kind, hz, iterations, maximal = solver.PEERS[peer]
    sim = solver.build_peer(kind, first_world, hz, iterations, maximal)
    per_frame = int(round(hz / 60))

    def peer_frame():
        for _ in range(per_frame):
            sim.step()

    for _ in range(spec["settle"] + 1):
        peer_frame()
    engines[peer] = (peer_frame, None)
    chunks = {label: [] for label in engines}
    for _ in range(rounds):
        for label, (frame, _) in engines.items():
            t0 = time.perf_counter()
            for _ in range(frames):
                frame()
            chunks[label].append((time.perf_counter() - t0) / frames * 1e3)
    sim.close()
    out = {"rounds": rounds, "frames_per_chunk": frames, "engines": {}}
    peer_ms = np.array(chunks[peer])
    for label, ms in chunks.items():
        ms = np.array(ms)
        row = {"ms_per_frame": float(np.median(ms)), "chunks_ms": ms.tolist()}
        world = engines[label][1]
        if world is not None:
            ratio = ms / peer_ms
            row.update(ratio_median=float(np.median(ratio)), ratio_min=float(ratio.min()),
                       ratio_max=float(ratio.max()), substeps=world.solver_substeps)
        out["engines"][label] = row
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="pile1000,islands32x32x4")
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--frames", type=int, default=6, help="frames per timed chunk")
    ap.add_argument("--substeps", default="8,auto", help="warpbody's solver_substeps, one engine each")
    ap.add_argument("--peer", default="physx_pgs_4_1", help=f"of {', '.join(solver.PEERS)}")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "head_to_head.json"))
    a = ap.parse_args(argv)
    substeps = [s if s == "auto" else int(s) for s in a.substeps.split(",")]
    results = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                           "cpus": os.cpu_count(), "python": platform.python_version(), "warp": wp.config.version},
               "command": "python bench/head_to_head.py " + " ".join(argv if argv is not None else sys.argv[1:]),
               "single_run": True, "scenes": {}}
    for name in a.scenes.split(","):
        r = head_to_head(name, a.rounds, a.frames, substeps, a.peer)
        results["scenes"][name] = r
        print(f"\n== {name}: {a.rounds} rounds of {a.frames} frames per engine, interleaved")
        print(f"{'engine':20s} {'ms/frame':>9s} {'÷ ' + a.peer:>20s} {'range':>13s}")
        for label, row in r["engines"].items():
            if "ratio_median" in row:
                extra = f"{row['ratio_median']:20.2f} {row['ratio_min']:6.2f}-{row['ratio_max']:<6.2f}"
                extra += f" ({row['substeps']} substeps)"
            else:
                extra = ""
            print(f"{label:20s} {row['ms_per_frame']:9.2f} {extra}")
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(results, f, indent=1)
    print(f"\nwrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
