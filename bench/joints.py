"""Joint grid: an n×n sheet of spheres linked by point-to-point joints, pinned along one edge,
swinging down under gravity (wb.scenes.joint_grid), next to pybullet's createConstraint version.

    python bench/joints.py [--n 100] [--frames 30] [--out bench/results/joints.json]

Both engines step at 60 Hz (pybullet: 10 solver iterations, maximal-coordinate bodies, constraint
max force raised from pybullet's default 500 N so the pins can carry the sheet, collisions between
linked spheres off as in warpbody; the pins go to a static anchor body, since pybullet refuses a
point-to-point from a maximal-coordinate body to the world). Reported per engine: ms per step (median over ``--frames``
steps after a 30-step warm-up, i.e. while the sheet swings) and the largest joint gap [m] at the
end (how well each keeps the sheet connected). Single run.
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
from warpbody import quat  # noqa: E402
from peers import build_pybullet  # noqa: E402

WARMUP = 30


def _median_ms(step, n):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        step()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times))


def _pivots(joints):
    """(slot a, slot b or -1, pivot in a, pivot in b or world) per joint."""
    return [(c.body_a.index, -1 if c.body_b is None else c.body_b.index, c.frame_a.origin, c.frame_b.origin)
            for c in joints]


def _max_gap(pos, rot, piv):
    """pos/rot indexed by slot."""
    worst = 0.0
    a = np.array([p[0] for p in piv])
    b = np.array([p[1] for p in piv])
    pa = pos[a] + quat.rotate(rot[a], np.array([p[2] for p in piv]))
    pb = np.array([p[3] for p in piv], dtype=np.float64)
    linked = b >= 0
    pb[linked] = pos[b[linked]] + quat.rotate(rot[b[linked]], pb[linked])
    worst = float(np.max(np.linalg.norm(pa - pb, axis=1)))
    return worst


def run(n, frames):
    out = {}
    world = wb.World(sleeping=False)
    t0 = time.perf_counter()
    scene = wb.scenes.joint_grid(world, n=n)
    out["bodies"], out["joints"] = len(scene.dynamic), len(world.constraints)
    out["warpbody_build_s"] = time.perf_counter() - t0
    piv = _pivots(world.constraints)

    # pybullet replica, built before warpbody steps (same initial state)
    import pybullet as p

    peer = build_pybullet(world, hz=60, iterations=10)
    slot_to_id = dict(zip(world.bodies.indices.tolist(), peer.all_ids))
    t0 = time.perf_counter()
    # pybullet refuses a point-to-point from a maximal-coordinate body to the world (-1): pin to a
    # static, non-colliding anchor body at the origin instead
    anchor = p.createMultiBody(0.0, p.createCollisionShape(p.GEOM_SPHERE, radius=0.01, physicsClientId=peer.cid),
                               basePosition=[0, 0, 0], useMaximalCoordinates=True, physicsClientId=peer.cid)
    p.setCollisionFilterGroupMask(anchor, -1, 0, 0, physicsClientId=peer.cid)
    for a, b, pa, pb in piv:
        cid = p.createConstraint(slot_to_id[a], -1, slot_to_id[b] if b >= 0 else anchor, -1, p.JOINT_POINT2POINT,
                                 [0, 0, 0], pa.tolist(), pb.tolist(), physicsClientId=peer.cid)
        p.changeConstraint(cid, maxForce=1e9, physicsClientId=peer.cid)
        if b >= 0:
            p.setCollisionFilterPair(slot_to_id[a], slot_to_id[b], -1, -1, 0, physicsClientId=peer.cid)
    out["pybullet_build_s"] = time.perf_counter() - t0

    for _ in range(WARMUP):
        world.step(1 / 60)
    out["warpbody_ms"] = _median_ms(lambda: world.step(1 / 60), frames)
    st = world.bodies_storage
    out["warpbody_max_gap_m"] = _max_gap(st.position.numpy().astype(np.float64),
                                         st.rotation.numpy().astype(np.float64), piv)
    for _ in range(WARMUP):
        peer.step()
    out["pybullet_ms"] = _median_ms(peer.step, frames)
    pos = np.zeros((world.capacity, 3))
    rot = np.tile([0.0, 0.0, 0.0, 1.0], (world.capacity, 1))
    for slot, bid in slot_to_id.items():
        pp, qq = p.getBasePositionAndOrientation(bid, physicsClientId=peer.cid)
        pos[slot], rot[slot] = pp, qq
    out["pybullet_max_gap_m"] = _max_gap(pos, rot, piv)
    out["ratio_warpbody_over_pybullet"] = out["warpbody_ms"] / out["pybullet_ms"]
    peer.close()
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "joints.json"))
    args = ap.parse_args(argv)
    r = run(args.n, args.frames)
    print(f"joint grid {args.n}x{args.n}: {r['bodies']} spheres, {r['joints']} point-to-point joints")
    print(f"{'engine':<12}{'ms/step':>10}{'max gap [m]':>14}")
    print(f"{'warpbody':<12}{r['warpbody_ms']:>10.2f}{r['warpbody_max_gap_m']:>14.4f}")
    print(f"{'pybullet':<12}{r['pybullet_ms']:>10.2f}{r['pybullet_max_gap_m']:>14.4f}")
    print(f"warpbody / pybullet: {r['ratio_warpbody_over_pybullet']:.2f}x (single run, medians of {args.frames} steps)")
    r.update(machine=platform.processor() or platform.machine(), cpus=os.cpu_count(),
             warp=wp.config.version, n=args.n, frames=args.frames, command="python bench/joints.py " + " ".join(argv or sys.argv[1:]))
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(r, f, indent=2)


if __name__ == "__main__":
    main()
