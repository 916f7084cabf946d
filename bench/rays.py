"""Closest-hit ray casts per second against the 4096-body islands scene, next to pybullet.

    python bench/rays.py [--rays 1000000] [--runs 5] [--peer-runs 3] [--out bench/results/rays.json]

The scene is ``wb.scenes.islands(world, 32, 4)`` (32×32 towers of 4 unit boxes on a ground box),
never stepped. The rays are the picking rays of every pixel of four cameras around the scene
(35–60 m up, looking at its centre, fov 45°, far plane 200 m): 94 % of them hit a box (55 %) or
the ground.
warpbody: ``world.ray_cast_batch`` (numpy in, numpy out, one kernel launch). pybullet: the same
rays through ``rayTestBatch`` in chunks of 16 383 (its per-call limit), default ``numThreads``,
after ``performCollisionDetection`` so its AABBs are current. Rays/s is the median of the runs;
agreement compares the body each engine hit for every ray. Both engines run on one thread; the CPU
time of the process (``time.process_time``) is reported next to wall time because the machine is
shared.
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

FOV_Y = 45.0
PYBULLET_CHUNK = 16383  # rayTestBatch returns 16383 results for 16384 rays; 16385 is refused
CAMERAS = ((30.0, 50.0, 30.0), (-40.0, 40.0, 20.0), (-20.0, 60.0, -30.0), (45.0, 35.0, -10.0))


def make_rays(n):
    """n picking rays, split evenly over the cameras' pixel grids (row-major per camera)."""
    per = int(np.ceil(n / len(CAMERAS)))
    side = int(np.ceil(np.sqrt(per)))
    froms, tos = [], []
    for pos in CAMERAS:
        cam = wb.Camera(position=pos, target=(0.0, 2.0, 0.0), fov_y=FOV_Y, far=200.0, width=side, height=side)
        y, x = np.mgrid[0:side, 0:side] + 0.5
        a, b = cam.picking_ray(x.ravel(), y.ravel())
        froms.append(a[:per])
        tos.append(b[:per])
    return np.concatenate(froms)[:n], np.concatenate(tos)[:n]


def run_warpbody(world, a, b, runs):
    world.ray_cast_batch(a[:1000], b[:1000])  # compile/load and build the tree
    times, cpu = [], []
    for _ in range(runs):
        c0, t0 = time.process_time(), time.perf_counter()
        res = world.ray_cast_batch(a, b)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return res, times, cpu


def run_pybullet(world, a, b, runs):
    import peers

    peer = peers.build_pybullet(world, 60, 10)
    p, c = peer.p, peer.cid
    p.performCollisionDetection(physicsClientId=c)
    slot_of = np.full(max(peer.all_ids) + 2, -1, np.int64)
    slot_of[np.asarray(peer.all_ids)] = world.bodies.indices
    af, bf = a.tolist(), b.tolist()
    times, cpu, body = [], [], None
    for _ in range(runs):
        ids = []
        c0, t0 = time.process_time(), time.perf_counter()
        for s in range(0, len(af), PYBULLET_CHUNK):
            out = p.rayTestBatch(af[s:s + PYBULLET_CHUNK], bf[s:s + PYBULLET_CHUNK], physicsClientId=c)
            ids.extend(r[0] for r in out)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        ids = np.asarray(ids)
        body = np.where(ids >= 0, slot_of[ids], -1)
    frac = np.asarray([r[2] for r in out])  # last chunk only: a spot check of fractions
    peer.close()
    return body, frac, times, cpu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rays", type=int, default=1_000_000)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--peer-runs", type=int, default=3)
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--scales", default="1.2,2.0",
                    help="also time these grid cell scales (× the median body size; default 1.5), single runs")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "rays.json"))
    args = ap.parse_args(argv)

    world = wb.World()
    wb.scenes.islands(world, 32, 4)
    a, b = make_rays(args.rays)
    res, times, cpu = run_warpbody(world, a, b, args.runs)
    mine = {"rays": len(a), "runs_s": times, "median_s": float(np.median(times)),
            "rays_per_s": len(a) / float(np.median(times)), "cpu_runs_s": cpu,
            "rays_per_cpu_s": len(a) / float(np.median(cpu)), "hit_pct": 100.0 * float(np.mean(res.hit)),
            "box_hit_pct": 100.0 * float(np.mean(res.hit & (res.body != 0)))}
    sens = {}
    import warpbody.raycast as rc

    default_scale = rc.GRID_CELL_SCALE
    for sc in [float(x) for x in args.scales.split(",") if x]:
        rc.GRID_CELL_SCALE = sc
        world.ray_caster.invalidate()  # rebuild the grid at this scale
        _, t, _ = run_warpbody(world, a, b, 3)
        sens[str(sc)] = len(a) / float(np.median(t))
    rc.GRID_CELL_SCALE = default_scale
    world.ray_caster.invalidate()
    mine["cell_scale"] = default_scale
    mine["rays_per_s_at_other_cell_scales"] = sens
    out = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "warp": wp.config.version,
                       "device": str(world.device)},
           "command": "python bench/rays.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "scene": "islands 32x32x4 (4096 boxes + ground)", "warpbody": mine}
    if not args.no_peers:
        try:
            body, frac, ptimes, pcpu = run_pybullet(world, a, b, args.peer_runs)
            agree = body == res.body
            tail = slice(len(a) - len(frac), len(a))
            both = agree[tail] & (body[tail] >= 0)
            out["pybullet"] = {"runs_s": ptimes, "median_s": float(np.median(ptimes)),
                               "rays_per_s": len(a) / float(np.median(ptimes)), "cpu_runs_s": pcpu,
                               "rays_per_cpu_s": len(a) / float(np.median(pcpu)),
                               "hit_pct": 100.0 * float(np.mean(body >= 0))}
            out["agreement"] = {
                "same_body_pct": 100.0 * float(np.mean(agree)), "disagreeing_rays": int(np.sum(~agree)),
                "max_fraction_diff_same_body": float(np.max(np.abs(frac[both] - res.fraction[tail][both])))
                if np.any(both) else None,
            }
        except ImportError as e:
            out["pybullet"] = {"error": str(e)}
    pb = out.get("pybullet", {})
    print(f"\nclosest-hit rays against islands 32x32x4, {len(a)} rays, median of {args.runs} "
          f"(pybullet {args.peer_runs}) runs")
    print(f"{'':10s} {'s per batch':>12s} {'M rays/s':>9s} {'M rays/CPU s':>13s} {'hit %':>6s}")
    print(f"{'warpbody':10s} {mine['median_s']:12.3f} {mine['rays_per_s'] / 1e6:9.3f} "
          f"{mine['rays_per_cpu_s'] / 1e6:13.3f} {mine['hit_pct']:6.1f}")
    for sc, r in sens.items():
        print(f"  warpbody with grid cells {sc} x the median body size (median of 3): {r / 1e6:.3f} M rays/s")
    if "rays_per_s" in pb:
        print(f"{'pybullet':10s} {pb['median_s']:12.3f} {pb['rays_per_s'] / 1e6:9.3f} "
              f"{pb['rays_per_cpu_s'] / 1e6:13.3f} {pb['hit_pct']:6.1f}")
        ag = out["agreement"]
        print(f"speed-up {mine['rays_per_s'] / pb['rays_per_s']:.1f}x; same body hit on "
              f"{ag['same_body_pct']:.3f} % of rays ({ag['disagreeing_rays']} differ); largest fraction "
              f"difference on a spot check of {PYBULLET_CHUNK} rays: {ag['max_fraction_diff_same_body']:.2e}")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
