"""Contact-solver benchmark: warpbody against pybullet and MuJoCo on the same scenes, same run.

    python bench/solver.py [--quick] [--out bench/results/solver.json] [--no-peers] [--scale] [--auto]
                           [--scenes pile1000,...] [--peers pybullet_book,...] [--pile-seed 0]

Scenes (warpbody.scenes): pile of 1000 unit boxes rained into a pen (timed after 300 steps of
settling), islands 32×32 towers of 4 (4096 bodies; sleeping off everywhere), tower of 20, pyramid
of base 20 (drift over 20 s next to the cost; the pile's creep: how far its boxes move in 10 s
more once settled, the largest and the median). Each cost is ms per simulated 1/60 s, the median of
5 timed chunks. Peers: pybullet at the book's settings (60 Hz, 10 iterations) and at its own
defaults (240 Hz, 50 iterations), MuJoCo at 60 Hz (Newton solver, its default 100 iterations),
PhysX 5 through SAPIEN 3 at 60 Hz, single-threaded: PGS 4 position / 1 velocity iterations
(PhysX's own defaults) and TGS 10/1 (SAPIEN's); SAPIEN's step adds per-pair contact reports and a
pose copy per body, so its figures are an upper bound for PhysX.
pybullet runs twice at the book's settings: with maximal-coordinate bodies (btRigidBody, the
faster) and with the btMultiBody bodies that createMultiBody and loadURDF make by default (what
REFERENCES.md's 21.5 / 45.3 ms were measured with).
warpbody also reports how one step splits by stage and how much of step() is Python.
``--scale`` adds 128×128 towers of 4 (65 536 bodies) for warpbody alone. ``--auto`` adds warpbody
with ``solver_substeps="auto"`` (warpbody/substeps.py); ``--scenes tower50,pyramid60`` runs issue 18's
taller stacks.
"""

import argparse
import json
import os
import platform
import sys
import time

import numpy as np
import warp as wp

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # no kernel-cache chatter (warp >= 1.19)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import warpbody as wb  # noqa: E402

PEER_SETTLE_BUDGET_S = 60.0
# label: (engine, Hz, iterations, maximal-coordinate bodies); PhysX: (position, velocity) iterations
PEERS = {
    "pybullet_book": ("pybullet", 60, 10, True),
    "pybullet_book_multibody": ("pybullet", 60, 10, False),
    "pybullet_defaults": ("pybullet", 240, 50, True),
    "mujoco_60hz": ("mujoco", 60, 100, True),
    "physx_pgs_4_1": ("physx_pgs", 60, (4, 1), True),
    "physx_tgs_10_1": ("physx_tgs", 60, (10, 1), True),
}

SCENES = {
    "pile1000": dict(build=lambda w: wb.scenes.pile(w, 1000), settle=300, frames=60, drift=False, creep=600),
    "islands32x32x4": dict(build=lambda w: wb.scenes.islands(w, 32, 4), settle=30, frames=30, drift=False),
    "tower20": dict(build=lambda w: wb.scenes.tower(w, 20), settle=0, frames=1200, drift=True),
    "pyramid20": dict(build=lambda w: wb.scenes.pyramid(w, 20), settle=0, frames=1200, drift=True),
    # issue 18's taller stacks (not run by default: --scenes tower50,pyramid60)
    "tower50": dict(build=lambda w: wb.scenes.tower(w, 50), settle=0, frames=1200, drift=True),
    "pyramid60": dict(build=lambda w: wb.scenes.pyramid(w, 60), settle=0, frames=1200, drift=True),
}
DEFAULT_SCENES = ("pile1000", "islands32x32x4", "tower20", "pyramid20")


def creep(step, positions, frames):
    """How far the settled bodies move in ``frames`` more steps (a pile at rest should not): the
    largest and the median displacement [m]."""
    p0 = positions()
    for _ in range(frames):
        step()
    d = np.linalg.norm(positions() - p0, axis=1)
    return {"creep_frames": frames, "creep_max_m": float(d.max()), "creep_median_m": float(np.median(d))}


def chunked_median(step, frames, chunks=5):
    per = max(frames // chunks, 1)
    times = []
    for _ in range(chunks):
        t0 = time.perf_counter()
        for _ in range(per):
            step()
        times.append((time.perf_counter() - t0) / per * 1e3)
    return float(np.median(times)), times


def run_warpbody(spec, substeps=8):
    world = wb.World(sleeping=False, solver_substeps=substeps)
    scene = spec["build"](world)
    for _ in range(spec["settle"]):
        world.step(1 / 60)
    world.step(1 / 60)  # compile + capture outside the timing
    ms, chunks = chunked_median(lambda: world.step(1 / 60), spec["frames"])
    out = {"ms_per_frame": ms, "chunks_ms": chunks, "bodies": world.body_count,
           "contact_points": len(world.contacts())}
    if spec["drift"]:
        out["drift_m"] = scene.max_drift(world)
    # where the time goes: the same stages run uncaptured, one by one
    prof = [world.profile_step() for _ in range(3)]
    stages = {k: float(np.median([p[k] for p in prof])) * 1e3 for k in prof[0]}
    out["stages_uncaptured_ms"] = stages
    # Python share of step(): step() wall time against the bare graph replay
    graph = world.pipeline.fixed_step_graph()
    reps = max(spec["frames"] // 10, 5)
    t0 = time.perf_counter()
    for _ in range(reps):
        wp.capture_launch(graph)
    replay = (time.perf_counter() - t0) / reps * 1e3
    t0 = time.perf_counter()
    for _ in range(reps):
        world.step(1 / 60)
    full = (time.perf_counter() - t0) / reps * 1e3
    out["graph_replay_ms"] = replay
    out["python_fraction"] = max(full - replay, 0.0) / full
    out["substeps"] = world.solver_substeps  # with "auto": the last step's
    out["colors"] = int(world.constraint_graph.graph_state.numpy()[2])
    out["overflow_constraints"] = int(world.constraint_graph.color_count.numpy()[-1])
    if spec.get("creep"):
        out.update(creep(lambda: world.step(1 / 60), lambda: world.get_positions(scene.dynamic), spec["creep"]))
        out["substeps"] = world.solver_substeps
    return world, scene, out


def build_peer(kind, world, hz, iterations, maximal=True):
    import peers

    if kind == "pybullet":
        return peers.build_pybullet(world, hz, iterations, maximal_coordinates=maximal)
    if kind == "mujoco":
        return peers.build_mujoco(world, hz, iterations)
    if kind in ("physx_pgs", "physx_tgs"):
        position_iterations, velocity_iterations = iterations
        return peers.build_physx(world, hz, kind.split("_")[1], position_iterations, velocity_iterations)
    raise ValueError(f"unknown peer kind {kind!r}")


def run_peer(kind, world, scene, spec, hz, iterations, maximal=True):
    sim = build_peer(kind, world, hz, iterations, maximal)
    per_frame = int(round(hz / 60))

    def frame():
        for _ in range(per_frame):
            sim.step()

    t0 = time.perf_counter()
    for k in range(spec["settle"]):
        frame()
        if time.perf_counter() - t0 > PEER_SETTLE_BUDGET_S:  # a peer that stalls is reported so
            ms = (time.perf_counter() - t0) / (k + 1) * 1e3
            sim.close()
            return {"ms_per_frame": ms, "hz": hz, "iterations": iterations,
                    "note": f"settling stopped after {k + 1} frames ({PEER_SETTLE_BUDGET_S:.0f} s budget); "
                            "ms/frame is the mean while settling"}
    frame()
    ms, chunks = chunked_median(frame, spec["frames"])
    out = {"ms_per_frame": ms, "chunks_ms": chunks, "hz": hz, "iterations": iterations,
           "bodies": sim.settings.get("bodies")}
    if kind.startswith("physx"):  # solver, threads, combine modes, the SAPIEN caveat
        out["settings"] = sim.settings
    if spec["drift"]:
        p = sim.positions()
        out["drift_m"] = float(np.max(np.linalg.norm(p - scene.initial_positions, axis=1)))
    if spec.get("creep"):
        out.update(creep(frame, sim.positions, spec["creep"]))
    sim.close()
    return out


def buffer_bytes(world):
    """{owner: bytes} of the Warp buffers a World's stages hold (each array counted once)."""
    owners = {"bodies": world.bodies_storage, "broadphase": world.broadphase, "contacts": world.contacts_buffers,
              "constraint_graph": world.constraint_graph, "islands": world.pipeline.islands,
              "interpolation": world.pipeline.interpolation, "joints": world.joint_storage}
    seen, by_owner = set(), {}
    for label, owner in owners.items():
        arrays = [getattr(owner, name, None) for name in dir(owner) if not name.startswith("__")]
        arrays += list(getattr(owner, "arrays", {}).values())
        for a in arrays:
            if isinstance(a, wp.array) and id(a) not in seen:
                seen.add(id(a))
                by_owner[label] = by_owner.get(label, 0) + a.capacity
    return by_owner


def scale_run():
    world = wb.World(sleeping=False)
    wb.scenes.islands(world, 128, 4)
    world.step(1 / 60)
    ms, chunks = chunked_median(lambda: world.step(1 / 60), 10)
    by_owner = buffer_bytes(world)
    nbytes = sum(by_owner.values())
    pairs = int(world.contacts_buffers.pair_count.numpy()[0])
    pair_bytes = by_owner["contacts"] + by_owner["constraint_graph"]
    return {"bodies": world.body_count, "body_capacity": world.capacity, "ms_per_frame": ms, "chunks_ms": chunks,
            "bytes_per_body": nbytes / world.body_count,
            "bytes_per_body_by_owner": {k: v / world.body_count for k, v in by_owner.items()},
            "pairs": pairs, "pair_capacity": world.contacts_buffers.capacity,
            "bytes_per_pair_slot": pair_bytes / world.contacts_buffers.capacity,
            "bytes_per_pair_found": pair_bytes / max(pairs, 1)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "solver.json"))
    ap.add_argument("--quick", action="store_true", help="fewer frames (a smoke run)")
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--scale", action="store_true", help="also 65 536 bodies (warpbody only)")
    ap.add_argument("--scenes", default=",".join(DEFAULT_SCENES), help=f"of {', '.join(SCENES)}")
    ap.add_argument("--auto", action="store_true",
                    help='also warpbody with solver_substeps="auto" (row warpbody_auto; ratio = default ÷ auto)')
    ap.add_argument("--peers", default=",".join(PEERS), help="which peer runs (labels below)")
    ap.add_argument("--pile-seed", type=int, default=0, help="the pile's random drop (scenes.pile's seed)")
    a = ap.parse_args(argv)
    results = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                           "cpus": os.cpu_count(), "python": platform.python_version(),
                           "warp": wp.config.version},
               "command": "python bench/solver.py " + " ".join(argv if argv is not None else sys.argv[1:]),
               "single_run": True, "scenes": {}}
    for name in a.scenes.split(","):
        spec = dict(SCENES[name])
        if name == "pile1000" and a.pile_seed:
            spec["build"] = lambda w: wb.scenes.pile(w, 1000, seed=a.pile_seed)
        if a.quick:
            spec["frames"] = min(spec["frames"], 30)
            spec["settle"] = min(spec["settle"], 30)
            if spec.get("creep"):
                spec["creep"] = min(spec["creep"], 30)
        world, scene, mine = run_warpbody(spec)
        row = {"warpbody": mine}
        if a.auto:
            row["warpbody_auto"] = run_warpbody(spec, "auto")[2]
            row["warpbody_auto"]["note"] = f"{row['warpbody_auto']['substeps']} substeps"
        if not a.no_peers:
            for label, (kind, hz, it, maximal) in PEERS.items():
                if label not in a.peers.split(","):
                    continue
                if name.startswith("islands") and label == "pybullet_defaults" and a.quick:
                    continue
                try:
                    row[label] = run_peer(kind, world, scene, spec, hz, it, maximal)
                except ImportError as e:
                    row[label] = {"error": f"not installed: {e}"}
        results["scenes"][name] = row
        print_row(name, row)
    if a.scale:
        results["scale_65536"] = scale_run()
        s = results["scale_65536"]
        print(f"\nscale: {s['bodies']} bodies  {s['ms_per_frame']:.1f} ms/frame  "
              f"{s['bytes_per_body']:.0f} bytes of buffers a body  ("
              + ", ".join(f"{k} {v:.0f}" for k, v in s["bytes_per_body_by_owner"].items()) + ")")
        print(f"       {s['pairs']} pairs in {s['pair_capacity']} pair slots: {s['bytes_per_pair_slot']:.0f} bytes a "
              f"slot, {s['bytes_per_pair_found']:.0f} a pair found (contacts and their coloring)")
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(results, f, indent=1)
    print(f"\nwrote {a.out}")
    return 0


def print_row(name, row):
    mine = row["warpbody"]
    print(f"\n== {name}: {mine['bodies']} bodies, {mine['contact_points']} contact points, "
          f"{mine['colors']} colors, overflow {mine['overflow_constraints']}")
    print(f"{'engine':20s} {'ms/frame':>9s} {'ratio':>7s} {'drift cm':>9s} {'creep cm (max, median)':>23s}")
    for label, r in row.items():
        if "error" in r:
            print(f"{label:20s} {r['error']}")
            continue
        ratio = mine["ms_per_frame"] / r["ms_per_frame"]
        drift = f"{100 * r['drift_m']:9.2f}" if "drift_m" in r else f"{'':9s}"
        moved = (f"{100 * r['creep_max_m']:11.2f} {100 * r['creep_median_m']:11.3f}" if "creep_max_m" in r
                 else f"{'':23s}")
        note = f"  ({r['note']})" if "note" in r else ""
        print(f"{label:20s} {r['ms_per_frame']:9.2f} {ratio:7.2f} {drift} {moved}{note}")
    st = mine["stages_uncaptured_ms"]
    tot = sum(st.values())
    print("warpbody stages (uncaptured): " + ", ".join(f"{k} {100 * v / tot:.0f}%" for k, v in st.items()))
    print(f"warpbody Python share of step(): {100 * mine['python_fraction']:.1f}% "
          f"(graph replay {mine['graph_replay_ms']:.2f} ms)")


if __name__ == "__main__":
    raise SystemExit(main())
