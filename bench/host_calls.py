"""Single host-side API calls: what one call costs, next to pybullet, against targets.

    python bench/host_calls.py [--quick] [--k 32] [--h 4] [--n 100] [--tower 20] [--no-peers]
                               [--out bench/results/host_calls.json]

Every figure is the median [µs] of calls timed one by one with ``time.perf_counter()`` (plus the
min and the number of calls), after untimed warm-up calls (the first call compiles or loads
kernels and builds lazy structures). Calls that change the world are undone between samples, so
every sample sees the same world. Rows:

- create_body: ``world.create_body(Box(0.5³), mass=1)`` in the k×k×h islands world (32×32×4 =
  4096 boxes, stepped once), at a free spot on the ground between towers (cycled over 64 spots);
  pybullet: ``createMultiBody`` of a 1 kg maximal-coordinate box (one collision shape made
  beforehand, as warpbody's Box is made beforehand) in the same scene replicated in pybullet.
- destroy_body: ``world.destroy_body`` of the body just created (create / destroy alternate, each
  timed on its own, so the world size stays k·k·h and k·k·h + 1); pybullet: ``removeBody``.
- ray_test: ``world.ray_test(from, to)``, one ray from 30 m above the scene to below the ground,
  endpoints drawn at random over the scene (every ray hits a box or the ground), in the islands
  world at rest after the create / destroy calls; pybullet: ``rayTest`` of the same rays (after
  ``performCollisionDetection``, so its AABBs are current).
- first ray after an awake step: an islands world with sleeping off; per sample one
  ``world.step(1/60)`` (untimed), then the first ``ray_test`` after it is timed (the second one
  is kept too, as ``ray_test_second_after_step``).
- add_constraint: on the n×n joint grid (``wb.scenes.joint_grid``, n = 100: 10 000 spheres,
  19 900 point-to-point joints, sleeping off, after 30 warm-up steps), a new
  ``PointToPointConstraint`` between two diagonal grid neighbours (drawn at random) with its pivot
  at their current midpoint (it starts satisfied), ``disable_collisions_between_linked_bodies=True``
  as the grid's own joints. Per sample: a normal step (timed), add_constraint (timed), the step
  right after it (timed), remove_constraint (timed), one more step (timed, not a row: it absorbs
  the removal), so every normal step follows a step with no topology change. The row
  ``step_after_add_constraint`` is the ratio of the medians, step after add / normal step.
- tower step: ``world.step(1/60)`` of ``wb.scenes.tower(world, 20)``, sleeping off; pybullet
  (60 Hz, 10 iterations, bench/peers.py's replica) steps the same tower.

Single run, on whatever else the machine is doing (the JSON records the load average).
"""

import argparse
import gc
import json
import math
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

DT = 1.0 / 60.0
BOX = (0.5, 0.5, 0.5)
# row: (label, target in µs, or ("ratio", x) for a ratio)
ROWS = {
    "create_body": ("create_body (islands, {bodies} bodies)", 20.0),
    "destroy_body": ("destroy_body (islands, {bodies} bodies)", 20.0),
    "ray_test": ("ray_test (islands, {bodies} bodies)", 20.0),
    "ray_test_first_after_step": ("first ray_test after awake step", 200.0),
    "add_constraint": ("add_constraint ({joints}-joint grid)", 1000.0),
    "step_after_add_constraint": ("step after add / normal step", ("ratio", 1.1)),
    "tower_step": ("step, tower of {tower}", 50.0),
}
# repetitions per sample set: (full, --quick)
REPS = {"fast": (1000, 50), "ray_after_step": (30, 5), "constraint": (30, 5), "tower": (1000, 100)}
WARMUP = {"fast": 5, "ray_after_step": 2, "constraint": 2, "tower": 30}


def stats(samples_s):
    """median / min / count (and a little more) of per-call times given in seconds, in µs."""
    us = np.asarray(samples_s, dtype=np.float64) * 1e6
    half = len(us) // 2
    return {"median_us": float(np.median(us)), "min_us": float(np.min(us)), "count": int(len(us)),
            "p90_us": float(np.percentile(us, 90)), "max_us": float(np.max(us)),
            # a trend check: a call that gets slower as it repeats shows here
            "first_half_median_us": float(np.median(us[:half])) if half else float(us[0]),
            "second_half_median_us": float(np.median(us[half:]))}


def timed(fn, *args, **kw):
    t0 = time.perf_counter()
    r = fn(*args, **kw)
    return time.perf_counter() - t0, r


def free_spots(k, spacing=3.0, count=64, seed=1):
    """Centres of unit boxes resting on the ground midway between four towers (touching nothing)."""
    rng = np.random.default_rng(seed)
    c = (np.arange(k) - (k - 1) / 2.0) * spacing
    i = rng.integers(0, k, size=(count, 2))
    return np.stack([c[i[:, 0]] + spacing / 2, np.full(count, 0.5), c[i[:, 1]] + spacing / 2], axis=1)


def rays(k, count=256, spacing=3.0, seed=2):
    """Rays from 30 m up to 5 m below the ground, endpoints uniform over the towers' square."""
    rng = np.random.default_rng(seed)
    half = max(k * spacing / 2, 1.0)
    a = np.column_stack([rng.uniform(-half, half, count), np.full(count, 30.0), rng.uniform(-half, half, count)])
    b = np.column_stack([rng.uniform(-half, half, count), np.full(count, -5.0), rng.uniform(-half, half, count)])
    return a, b


# ----------------------------------------------------------------------------------------------
def islands_rows(k, h, reps, peers_on):
    """create_body, destroy_body, ray_test (warpbody and pybullet) in the islands world."""
    out, peer_out = {}, {}
    world = wb.World()
    wb.scenes.islands(world, k, h)
    peer = None
    if peers_on:
        try:
            import peers

            peer = peers.build_pybullet(world, 60, 10)  # before warpbody steps: the same initial state
        except ImportError as e:
            peer_out = {name: {"error": f"not installed: {e}"} for name in ("create_body", "destroy_body",
                                                                             "ray_test")}
    world.step(DT)  # a world that has stepped (kernels compiled, buffers sized)
    out["bodies"] = world.body_count
    box = wb.Box(BOX)
    spots = free_spots(k)
    n, warm = reps["fast"], WARMUP["fast"]

    created, destroyed = [], []
    gc.collect()
    for i in range(warm + n):
        pos = spots[i % len(spots)]
        tc, body = timed(world.create_body, box, mass=1.0, position=pos)
        td, _ = timed(world.destroy_body, body)
        if i >= warm:
            created.append(tc)
            destroyed.append(td)
    assert world.body_count == out["bodies"], "create/destroy changed the body count"
    out["create_body"], out["destroy_body"] = stats(created), stats(destroyed)

    a, b = rays(k)
    samples, hits = [], 0
    for i in range(warm):
        world.ray_test(a[i], b[i])
    gc.collect()
    for i in range(n):
        t, hit = timed(world.ray_test, a[i % len(a)], b[i % len(b)])
        samples.append(t)
        hits += bool(hit.has_hit)
    out["ray_test"] = stats(samples)
    out["ray_test"]["hit_fraction"] = hits / n

    if peer is not None:
        p, c = peer.p, peer.cid
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(BOX), physicsClientId=c)
        created, destroyed = [], []
        gc.collect()
        for i in range(warm + n):
            pos = spots[i % len(spots)].tolist()
            tc, bid = timed(p.createMultiBody, baseMass=1.0, baseCollisionShapeIndex=col, basePosition=pos,
                            useMaximalCoordinates=True, physicsClientId=c)
            td, _ = timed(p.removeBody, bid, physicsClientId=c)
            if i >= warm:
                created.append(tc)
                destroyed.append(td)
        peer_out["create_body"], peer_out["destroy_body"] = stats(created), stats(destroyed)
        peer_out["create_body"]["call"] = "createMultiBody (maximal coordinates, shared box shape)"
        peer_out["destroy_body"]["call"] = "removeBody"
        peer_out["bodies"] = p.getNumBodies(physicsClientId=c)
        p.performCollisionDetection(physicsClientId=c)
        af, bf = a.tolist(), b.tolist()
        for i in range(warm):
            p.rayTest(af[i], bf[i], physicsClientId=c)
        samples, hits = [], 0
        gc.collect()
        for i in range(n):
            t, r = timed(p.rayTest, af[i % len(af)], bf[i % len(bf)], physicsClientId=c)
            samples.append(t)
            hits += r[0][0] >= 0
        peer_out["ray_test"] = stats(samples)
        peer_out["ray_test"]["hit_fraction"] = hits / n
        peer_out["ray_test"]["call"] = "rayTest"
        peer.close()
    return out, peer_out


def ray_after_step_row(k, h, reps):
    world = wb.World(sleeping=False)
    wb.scenes.islands(world, k, h)
    a, b = rays(k)
    for i in range(WARMUP["ray_after_step"]):
        world.step(DT)
        world.ray_test(a[i], b[i])
        world.ray_test(a[i + 1], b[i + 1])
    first, second, steps = [], [], []
    gc.collect()
    for i in range(reps["ray_after_step"]):
        ts, _ = timed(world.step, DT)
        t1, _ = timed(world.ray_test, a[i % len(a)], b[i % len(b)])
        t2, _ = timed(world.ray_test, a[(i + 7) % len(a)], b[(i + 7) % len(b)])
        steps.append(ts)
        first.append(t1)
        second.append(t2)
    return {"ray_test_first_after_step": stats(first), "ray_test_second_after_step": stats(second),
            "awake_step": stats(steps), "bodies": world.body_count}


def constraint_rows(n, reps, seed=3):
    world = wb.World(sleeping=False)
    t0 = time.perf_counter()
    scene = wb.scenes.joint_grid(world, n=n)
    build_s = time.perf_counter() - t0
    joints = len(world.constraints)
    for _ in range(30):  # as bench/joints.py: the sheet is swinging
        world.step(DT)
    rng = np.random.default_rng(seed)
    idx = np.arange(n * n).reshape(n, n)

    def new_constraint():
        i, kk = rng.integers(0, n - 1, size=2)
        a, b = scene.dynamic[int(idx[i, kk])], scene.dynamic[int(idx[i + 1, kk + 1])]
        pa, pb = np.asarray(a.position, dtype=np.float64), np.asarray(b.position, dtype=np.float64)
        pivot_a = quat.rotate(quat.conj(np.asarray(a.rotation, dtype=np.float64)), 0.5 * (pb - pa))
        return wb.PointToPointConstraint(a, pivot_a, b)  # pivot b: where pivot a is now

    s = {"normal_step": [], "make_constraint": [], "add_constraint": [], "step_after_add": [],
         "remove_constraint": [], "step_after_remove": []}
    warm = WARMUP["constraint"]
    gc.collect()
    for i in range(warm + reps["constraint"]):
        row = {}
        row["normal_step"], _ = timed(world.step, DT)
        row["make_constraint"], c = timed(new_constraint)
        row["add_constraint"], _ = timed(world.add_constraint, c, disable_collisions_between_linked_bodies=True)
        row["step_after_add"], _ = timed(world.step, DT)
        row["remove_constraint"], _ = timed(world.remove_constraint, c)
        row["step_after_remove"], _ = timed(world.step, DT)
        if i >= warm:
            for key, v in row.items():
                s[key].append(v)
    assert len(world.constraints) == joints, "add/remove changed the joint count"
    out = {key: stats(v) for key, v in s.items()}
    out.update(bodies=len(scene.dynamic), joints=joints, build_s=build_s)
    return out


def tower_rows(height, reps, peers_on):
    world = wb.World(sleeping=False)
    wb.scenes.tower(world, height)
    peer_out = {}
    peer = None
    if peers_on:
        try:
            import peers

            peer = peers.build_pybullet(world, 60, 10)
        except ImportError as e:
            peer_out = {"tower_step": {"error": f"not installed: {e}"}}
    n = reps["tower"]

    def run(step):
        for _ in range(WARMUP["tower"]):
            step()
        gc.collect()
        return stats([timed(step)[0] for _ in range(n)])

    out = {"tower_step": run(lambda: world.step(DT)), "bodies": world.body_count}
    if peer is not None:
        peer_out["tower_step"] = run(peer.step)
        peer_out["tower_step"]["call"] = "stepSimulation (60 Hz, 10 iterations)"
        peer.close()
    return out, peer_out


# ----------------------------------------------------------------------------------------------
def build_rows(mine, peer):
    rows = {}
    names = dict(joints=mine["constraints"]["joints"], tower=mine["tower"]["bodies"] - 1,
                 bodies=mine["islands"]["bodies"])
    for key, (label, target) in ROWS.items():
        label = label.format(**names)
        if key == "step_after_add_constraint":
            c = mine["constraints"]
            ratio = c["step_after_add"]["median_us"] / c["normal_step"]["median_us"]
            rows[key] = {"label": label, "ratio": ratio, "target_ratio": target[1], "meets": ratio <= target[1],
                         "step_after_add": c["step_after_add"], "normal_step": c["normal_step"]}
            continue
        src = {"ray_test_first_after_step": mine["ray_after_step"], "add_constraint": mine["constraints"],
               "tower_step": mine["tower"]}.get(key, mine["islands"])
        r = {"label": label, "warpbody": src[key], "target_us": target,
             "meets": src[key]["median_us"] <= target}
        if key in peer:
            r["pybullet"] = peer[key]
        rows[key] = r
    return rows


def print_table(rows, title):
    print(title)
    head = f"{'call':38s} | {'warpbody (median µs)':>20s} | {'pybullet':>10s} | {'target':>9s} | meets"
    print(head)
    print("-" * len(head))
    for key, r in rows.items():
        if "ratio" in r:
            print(f"{r['label']:38s} | {r['ratio']:19.3f}× | {'-':>10s} | "
                  f"{'≤ ' + format(r['target_ratio'], 'g') + '×':>9s} | {'yes' if r['meets'] else 'no'}")
            continue
        p = r.get("pybullet", {})
        peer = f"{p['median_us']:10.1f}" if "median_us" in p else f"{'-':>10s}"
        print(f"{r['label']:38s} | {r['warpbody']['median_us']:20.1f} | {peer} | "
              f"{'≤ ' + format(r['target_us'], 'g'):>9s} | {'yes' if r['meets'] else 'no'}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    ap.add_argument("--k", type=int, default=32, help="islands: k×k towers")
    ap.add_argument("--h", type=int, default=4, help="islands: boxes per tower")
    ap.add_argument("--n", type=int, default=100, help="joint grid n×n (100: 19 900 joints)")
    ap.add_argument("--tower", type=int, default=20, help="boxes in the stepped tower")
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                                                  "host_calls.json"))
    a = ap.parse_args(argv)
    reps = {key: v[1 if a.quick else 0] for key, v in REPS.items()}
    res = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                       "cpus": os.cpu_count(), "python": platform.python_version(), "warp": wp.config.version,
                       "loadavg_start": list(os.getloadavg())},
           "command": "python bench/host_calls.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "single_run": True, "quick": a.quick, "k": a.k, "h": a.h, "n": a.n, "tower": a.tower,
           "repetitions": reps, "warmup_calls": WARMUP,
           "method": "each call timed alone with time.perf_counter(); median/min/count over the repetitions "
                     "after untimed warm-up calls; world-changing calls undone between samples"}
    mine, peer = {}, {}
    t0 = time.perf_counter()
    mine["islands"], peer_isl = islands_rows(a.k, a.h, reps, not a.no_peers)
    mine["ray_after_step"] = ray_after_step_row(a.k, a.h, reps)
    mine["constraints"] = constraint_rows(a.n, reps)
    mine["tower"], peer_tower = tower_rows(a.tower, reps, not a.no_peers)
    peer.update(peer_isl)
    peer.update(peer_tower)
    res["warpbody"], res["pybullet"] = mine, peer
    res["rows"] = rows = build_rows(mine, peer)
    res["wall_s"] = time.perf_counter() - t0
    res["machine"]["loadavg_end"] = list(os.getloadavg())
    try:
        from importlib.metadata import version

        res["machine"]["pybullet"] = version("pybullet")
    except Exception:
        pass
    c = mine["constraints"]
    print_table(rows, f"\nsingle host calls: islands {a.k}×{a.k}×{a.h} ({mine['islands']['bodies']} bodies), "
                      f"joint grid {a.n}×{a.n} ({c['joints']} joints), tower of {a.tower}; "
                      f"medians of {reps['fast']} calls ({reps['ray_after_step']} for the first ray after a step, "
                      f"{reps['constraint']} for the grid, {reps['tower']} tower steps)")
    print(f"grid: normal step {c['normal_step']['median_us'] / 1e3:.2f} ms, after add "
          f"{c['step_after_add']['median_us'] / 1e3:.2f} ms, remove_constraint {c['remove_constraint']['median_us']:.0f} µs, "
          f"step after remove {c['step_after_remove']['median_us'] / 1e3:.2f} ms; awake islands step "
          f"{mine['ray_after_step']['awake_step']['median_us'] / 1e3:.2f} ms, second ray after it "
          f"{mine['ray_after_step']['ray_test_second_after_step']['median_us']:.1f} µs")
    bad = [key for key, r in rows.items() if "warpbody" in r and not all(
        math.isfinite(r["warpbody"][f]) for f in ("median_us", "min_us"))]
    if bad:
        print("non-finite timings: " + ", ".join(bad))
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(res, f, indent=1)
    print(f"wrote {a.out} ({res['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
