"""Many worlds in one step: world-steps per second of one ``World(worlds=n)`` against the same
scene stepped world by world: separate warpbody Worlds in a Python loop, pybullet with one client
per world, MuJoCo with one model per world, PhysX (SAPIEN) with one scene per world.

    python bench/worlds.py [--worlds 1024] [--pendulums 4096] [--peer-copies 64] [--runs 3]
                           [--out bench/results/worlds.json]
    python bench/worlds.py --overlap [--worlds 1024] [--runs 3]   # overlapping worlds against spread towers

Scenes (wb.scenes; 60 Hz, sleeping off so that every world is stepped, damping 0, friction 0.6):
- ``tower10``: a tower of 10 unit boxes on a ground (warpbody: one shared static ground for all
  worlds, ``wb.SHARED_WORLD``; the loop and the peers: a ground per world).
- ``chapter4``: the Bullet book's chapter-4 scene (its own ground per world, two boxes dropped on
  it), timed after 150 steps, once both boxes rest on the ground (before that, free fall).
- ``pendulum``: a box bob on a ball joint to a world point, released from the horizontal
  (wb.scenes.pendulum; pybullet pins it to a static anchor body, MuJoCo with a ball joint; no
  PhysX replica: the peers module builds no joints).

The loop of separate Worlds and the peers are stepped for ``--peer-copies`` copies (each copy is
independent, so a Python loop over n copies costs n times one: the rate per world-step is what
they reach at any n; memory for 1024 pybullet clients or SAPIEN scenes is not). Timings are
medians of 5 chunks per run, and of ``--runs`` runs; all engines of a scene run in one invocation,
one after another. warpbody: ``solver_substeps=8`` (its default), pybullet 10 solver iterations,
MuJoCo Newton with 10 iterations, PhysX PGS 4/1 (PhysX's default). ``bytes_per_world``: the
World's Warp buffers divided by its worlds.
"""

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time

import numpy as np
import warp as wp

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import warpbody as wb  # noqa: E402
from warpbody import scenes  # noqa: E402
from peers import build_mujoco, build_physx, build_pybullet  # noqa: E402
from solver import buffer_bytes  # noqa: E402

HZ = 60
DT = 1.0 / HZ


def _rate(step, worlds_per_call, warmup, steps=30, chunks=5):
    """(world-steps per second, per chunk) of ``step``, which advances ``worlds_per_call`` worlds."""
    for _ in range(warmup):
        step()
    per = max(steps // chunks, 1)
    rates = []
    for _ in range(chunks):
        t0 = time.perf_counter()
        for _ in range(per):
            step()
        rates.append(worlds_per_call * per / (time.perf_counter() - t0))
    return statistics.median(rates), rates


def _single(builder):
    w = wb.World(sleeping=False)
    builder(w)
    return w


BUILDERS = {  # scene: (its builder for a World of its own, for one world of many, a shared ground?)
    "tower10": (lambda w: scenes.tower(w, 10), lambda w: scenes.tower(w, 10, with_ground=False), True),
    "chapter4": (scenes.chapter4, scenes.chapter4, False),
    "pendulum": (scenes.pendulum, scenes.pendulum, False),
}
WARMUP = {"tower10": 5, "chapter4": 150, "pendulum": 5}  # untimed steps first


def many_worlds(name, n):
    alone, in_world, shared_ground = BUILDERS[name]
    t0 = time.perf_counter()
    w = wb.World(worlds=n, sleeping=False)
    if shared_ground:
        scenes.ground(w)  # a static body made without a world: shared by every world
    scenes.replicate(w, in_world)
    build_s = time.perf_counter() - t0
    rate, chunks = _rate(lambda: w.step(DT), n, WARMUP[name])
    out = {"worlds": n, "bodies": w.body_count, "build_s": build_s, "world_steps_per_s": rate,
           "chunks": chunks, "bytes_per_world": sum(buffer_bytes(w).values()) / n}
    if name == "tower10":  # stability of every tower after the timed steps
        p = w.get_positions(w.bodies_by_world()).reshape(n, 10, 3)
        start = np.stack([np.zeros(10), 0.5 + np.arange(10), np.zeros(10)], axis=1)
        out["max_drift_m"] = float(np.max(np.linalg.norm(p - start[None], axis=2)))
    return out


def separate_worlds(name, copies):
    alone = BUILDERS[name][0]
    ws = [_single(alone) for _ in range(copies)]

    def step():
        for w in ws:
            w.step(DT)
    rate, chunks = _rate(step, copies, WARMUP[name])
    return {"copies": copies, "world_steps_per_s": rate, "chunks": chunks}


def _pendulum_pybullet(copies):
    import pybullet as p

    cids = []
    for _ in range(copies):
        cid = p.connect(p.DIRECT)
        p.setGravity(0, -9.81, 0, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=DT, numSubSteps=0, numSolverIterations=10, physicsClientId=cid)
        bob = p.createMultiBody(1.0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.1] * 3, physicsClientId=cid),
                                basePosition=[1.0, 2.0, 0.0], useMaximalCoordinates=True, physicsClientId=cid)
        p.changeDynamics(bob, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        anchor = p.createMultiBody(0.0, p.createCollisionShape(p.GEOM_SPHERE, radius=0.01, physicsClientId=cid),
                                   basePosition=[0.0, 2.0, 0.0], useMaximalCoordinates=True, physicsClientId=cid)
        p.setCollisionFilterGroupMask(anchor, -1, 0, 0, physicsClientId=cid)
        c = p.createConstraint(bob, -1, anchor, -1, p.JOINT_POINT2POINT, [0, 0, 0], [-1.0, 0, 0], [0, 0, 0],
                               physicsClientId=cid)
        p.changeConstraint(c, maxForce=1e9, physicsClientId=cid)
        cids.append(cid)

    def step():
        for cid in cids:
            p.stepSimulation(physicsClientId=cid)
    rate, chunks = _rate(step, copies, WARMUP["pendulum"])
    for cid in cids:
        p.disconnect(physicsClientId=cid)
    return {"copies": copies, "world_steps_per_s": rate, "chunks": chunks}


_PENDULUM_MJCF = """<mujoco><option timestep="{dt}" gravity="0 -9.81 0" iterations="10" solver="Newton"/>
<worldbody><body pos="0 2 0"><joint type="ball" damping="0"/>
<geom type="box" size="0.1 0.1 0.1" pos="1 0 0" mass="1"/></body></worldbody></mujoco>"""


def _pendulum_mujoco(copies):
    import mujoco

    models = [mujoco.MjModel.from_xml_string(_PENDULUM_MJCF.format(dt=DT)) for _ in range(copies)]
    datas = [mujoco.MjData(m) for m in models]

    def step():
        for m, d in zip(models, datas):
            mujoco.mj_step(m, d)
    rate, chunks = _rate(step, copies, WARMUP["pendulum"])
    return {"copies": copies, "world_steps_per_s": rate, "chunks": chunks}


def peer(name, kind, copies):
    if name == "pendulum":
        if kind == "pybullet":
            return _pendulum_pybullet(copies)
        if kind == "mujoco":
            return _pendulum_mujoco(copies)
        return None
    build = {"pybullet": lambda w: build_pybullet(w, HZ, 10), "mujoco": lambda w: build_mujoco(w, HZ, 10),
             "physx": lambda w: build_physx(w, HZ, "pgs", 4, 1)}[kind]
    sims = [build(_single(BUILDERS[name][0])) for _ in range(copies)]

    def step():
        for s in sims:
            s.step()
    rate, chunks = _rate(step, copies, WARMUP[name])
    for s in sims:
        s.close()
    return {"copies": copies, "world_steps_per_s": rate, "chunks": chunks}


def overlap_run(n, runs):
    """ms per step of n towers of 10 stacked on one spot in a World(worlds=n) against the same towers
    3 m apart on a plane in one plain World (sleeping off, 4 substeps), alternating, ``runs`` each:
    what keeping worlds apart costs when they overlap in space."""
    side = int(math.ceil(math.sqrt(n)))

    def together():
        w = wb.World(worlds=n, sleeping=False, solver_substeps=4)
        scenes.ground(w)
        scenes.replicate(w, scenes.tower, 10, with_ground=False)
        return w

    def spread():
        w = wb.World(sleeping=False, solver_substeps=4)
        scenes.ground(w, half_extents=(3.0 * side + 10, 1.0, 3.0 * side + 10))
        for k in range(n):
            scenes.tower(w, 10, origin=(3.0 * (k % side), 0.0, 3.0 * (k // side)), with_ground=False)
        return w

    out = {"worlds_on_one_spot_ms": [], "spread_in_one_world_ms": [], "rays_one_per_world_ms": [],
           "rays_first_after_a_step_ms": []}
    origins = np.tile(np.float32([0.1, 20.0, 0.1]), (n, 1))
    ends = np.tile(np.float32([0.1, -1.0, 0.1]), (n, 1))
    ray_worlds = np.arange(n, dtype=np.int32)
    for _ in range(runs):
        for key, build in (("worlds_on_one_spot_ms", together), ("spread_in_one_world_ms", spread)):
            w = build()
            rate, _ = _rate(lambda: w.step(DT), 1, 5)
            out[key].append(1e3 / rate)
            if key == "worlds_on_one_spot_ms":  # n rays, one down each world's tower
                w.step(DT)
                t0 = time.perf_counter()
                w.ray_cast_batch(origins, ends, worlds=ray_worlds)
                out["rays_first_after_a_step_ms"].append((time.perf_counter() - t0) * 1e3)
                times = []
                for _ in range(5):
                    t0 = time.perf_counter()
                    w.ray_cast_batch(origins, ends, worlds=ray_worlds)
                    times.append((time.perf_counter() - t0) * 1e3)
                out["rays_one_per_world_ms"].append(statistics.median(times))
    return out


def _median_run(results, key="world_steps_per_s"):
    return statistics.median(r[key] for r in results)


def run(worlds, pendulums, copies, runs):
    out = {"machine": platform.platform(), "processor": platform.processor(), "python": platform.python_version(),
           "warp": wp.config.version, "device": "cpu (one thread)", "runs": runs, "scenes": {}}
    for name, n in (("tower10", worlds), ("chapter4", worlds), ("pendulum", pendulums)):
        entry = {"many": [], "separate": [], "pybullet": [], "mujoco": [], "physx": []}
        for _ in range(runs):
            entry["many"].append(many_worlds(name, n))
            entry["separate"].append(separate_worlds(name, copies))
            for kind in ("pybullet", "mujoco", "physx"):
                try:
                    r = peer(name, kind, copies)
                except ImportError as e:  # a peer not installed: said, not hidden
                    r = {"skipped": f"{type(e).__name__}: {e}"}
                if r is not None:
                    entry[kind].append(r)
        summary = {k: _median_run(v) for k, v in entry.items() if v and "skipped" not in v[0]}
        summary["ratio_over_separate"] = summary["many"] / summary["separate"]
        for kind in ("pybullet", "mujoco", "physx"):
            if kind in summary:
                summary[f"ratio_over_{kind}"] = summary["many"] / summary[kind]
        summary["bytes_per_world"] = entry["many"][0]["bytes_per_world"]
        if "max_drift_m" in entry["many"][0]:
            summary["max_drift_m"] = max(r["max_drift_m"] for r in entry["many"])
        out["scenes"][name] = {"worlds": n, "runs": entry, "median": summary}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--worlds", type=int, default=1024)
    ap.add_argument("--pendulums", type=int, default=4096)
    ap.add_argument("--peer-copies", type=int, default=64)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--overlap", action="store_true", help="only the overlap check (see overlap_run)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "worlds.json"))
    args = ap.parse_args(argv)
    if args.overlap:
        r = overlap_run(args.worlds, args.runs)
        for key, v in r.items():
            print(f"{key}: " + " / ".join(f"{x:.2f}" for x in v) + f"  median {statistics.median(v):.2f}")
        path = args.out.replace("worlds.json", "worlds_overlap.json")
        with open(path, "w") as f:
            json.dump(r, f, indent=1)
        print(f"wrote {path}")
        return
    r = run(args.worlds, args.pendulums, args.peer_copies, args.runs)
    print(f"world-steps per second (medians of {args.runs} runs; peers and the loop: {args.peer_copies} copies)")
    cols = ("many", "separate", "pybullet", "mujoco", "physx")
    print(f"{'scene':<10}{'worlds':>7}" + "".join(f"{c:>12}" for c in cols) + f"{'x loop':>8}{'KB/world':>10}")
    for name, s in r["scenes"].items():
        m = s["median"]
        print(f"{name:<10}{s['worlds']:>7}" + "".join(f"{m[c]:>12.0f}" if c in m else f"{'-':>12}" for c in cols)
              + f"{m['ratio_over_separate']:>8.1f}{m['bytes_per_world'] / 1024:>10.1f}")
    for name, s in r["scenes"].items():
        ratios = ", ".join(f"{k[len('ratio_over_'):]} {v:.2f}x" for k, v in s["median"].items() if k.startswith("ratio"))
        print(f"  {name}: many worlds over {ratios}" +
              (f"; towers' max drift {s['median']['max_drift_m'] * 100:.2f} cm" if "max_drift_m" in s["median"] else ""))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(r, f, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
