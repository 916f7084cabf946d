"""Many-object islands: k×k separate towers of h unit boxes, awake, asleep, and after one nudge.

    python bench/islands.py [--k 32] [--h 4] [--big 128] [--out bench/results/islands.json]

Reports, next to pybullet (60 Hz, 10 iterations) and PhysX 5 through SAPIEN 3 (60 Hz, PGS 4/1
iterations, single-threaded; an upper bound for PhysX, see bench/peers.py), same scene, same run:
the time until everything sleeps, ms/step awake (sleeping disabled), ms/step all asleep, ms in the
step after one tower is nudged and in the steps after it. For warpbody also: a world of one tower alone (what one awake
island costs), and the towers asleep again with one free body awake that touches nothing (the
fixed cost of an awake step). ``--big 128`` adds 128×128×4 (65 536 bodies) for warpbody.
Single run; every ms figure is a median over its timed steps (150 for the awake ones, 30 asleep).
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

AWAKE_STEPS = 5  # the awake figures time this many × frames steps
NUDGE = (0.5, 0.0, 0.0)  # m/s to the top box of one tower


def median_ms(step, n):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        step()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times)), times


def run_warpbody(k, h, frames=30):
    out = {}
    awake = wb.World(sleeping=False)
    wb.scenes.islands(awake, k, h)
    awake.step(1 / 60)
    # awake: 5 × frames steps (~2.5 s), as the VM's speed shifts for seconds at a time
    out["awake_ms"], _ = median_ms(lambda: awake.step(1 / 60), AWAKE_STEPS * frames)

    world = wb.World()
    scene = wb.scenes.islands(world, k, h)
    t0, steps = time.perf_counter(), 0
    while world.awake_count and steps < 600:
        world.step(1 / 60)
        steps += 1
    out["settle_steps"], out["settle_wall_s"] = steps, time.perf_counter() - t0
    out["all_asleep"] = world.awake_count == 0
    out["asleep_ms"], _ = median_ms(lambda: world.step(1 / 60), frames)
    top = scene.dynamic[h - 1]  # top box of the first tower
    top.linear_velocity = NUDGE
    t0 = time.perf_counter()
    world.step(1 / 60)
    out["nudge_step_ms"] = (time.perf_counter() - t0) * 1e3
    out["after_nudge_ms"], _ = median_ms(lambda: world.step(1 / 60), 10)
    out["awake_after_nudge"] = world.awake_count
    out["one_island_awake_ms"] = out["awake_ms"] / (k * k)  # its share of the awake step
    # the fixed cost of an awake step: the towers asleep again, one body awake that touches nothing
    while world.awake_count and steps < 1200:
        world.step(1 / 60)
        steps += 1
    probe = world.create_body(wb.Sphere(0.2), mass=1.0, position=(-1000.0, 1000.0, -1000.0))
    probe.activation_state = wb.DISABLE_DEACTIVATION
    world.step(1 / 60)
    out["asleep_again"] = world.awake_count == 1
    out["one_free_body_ms"], _ = median_ms(lambda: world.step(1 / 60), 10 * frames)
    alone = wb.World(sleeping=False)  # one tower and the ground, nothing else
    wb.scenes.islands(alone, 1, h)
    alone.step(1 / 60)
    out["one_island_alone_ms"], _ = median_ms(lambda: alone.step(1 / 60), 10 * frames)
    return out


def run_peer(sim, h, frames=30):
    """The peer's figures (``peers.py``'s interface): awake, asleep once it sleeps, the nudge."""
    out = {}
    sim.set_sleeping(False)
    sim.step()
    out["awake_ms"], _ = median_ms(sim.step, AWAKE_STEPS * frames)
    if sim.set_sleeping(True):
        for _ in range(240):  # 4 s: Bullet sleeps an island after 2 s below threshold, PhysX a body after 0.4 s
            sim.step()
        if hasattr(sim, "sleeping_count"):
            out["asleep_bodies"] = sim.sleeping_count()
        out["asleep_ms"], _ = median_ms(sim.step, frames)
    sim.nudge(h - 1, NUDGE)
    t0 = time.perf_counter()
    sim.step()
    out["nudge_step_ms"] = (time.perf_counter() - t0) * 1e3
    out["after_nudge_ms"], _ = median_ms(sim.step, 10)
    if hasattr(sim, "sleeping_count"):
        out["awake_after_nudge"] = len(sim.bodies) - sim.sleeping_count()
    sim.close()
    return out


def run_pybullet(k, h, frames=30):
    import peers

    world = wb.World()
    wb.scenes.islands(world, k, h)
    return run_peer(peers.build_pybullet(world, 60, 10), h, frames)


def run_physx(k, h, frames=30, solver="pgs", position_iterations=4, velocity_iterations=1):
    import peers

    world = wb.World()
    wb.scenes.islands(world, k, h)
    sim = peers.build_physx(world, 60, solver, position_iterations, velocity_iterations)
    return {"solver": sim.settings["solver"], "iterations": [position_iterations, velocity_iterations],
            **run_peer(sim, h, frames)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--k", type=int, default=32)
    ap.add_argument("--h", type=int, default=4)
    ap.add_argument("--big", type=int, default=0, help="also k×k for this k, warpbody only")
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "islands.json"))
    a = ap.parse_args(argv)
    res = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "warp": wp.config.version},
           "command": "python bench/islands.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "single_run": True, "k": a.k, "h": a.h}
    res["warpbody"] = mine = run_warpbody(a.k, a.h)
    if not a.no_peers:
        try:
            res["pybullet"] = run_pybullet(a.k, a.h)
        except ImportError as e:
            res["pybullet"] = {"error": str(e)}
        try:
            res["physx"] = run_physx(a.k, a.h)
        except ImportError as e:
            res["physx"] = {"error": str(e)}
    if a.big:
        res["warpbody_big"] = run_warpbody(a.big, a.h, frames=5)
    print(f"\n{a.k}×{a.k} towers of {a.h} ({a.k * a.k * a.h} bodies), ms per 1/60 s step")
    print(f"{'':22s} {'warpbody':>9s} {'pybullet':>9s} {'ratio':>6s} {'physx':>9s} {'ratio':>6s}")
    for key, label in (("awake_ms", "awake (no sleeping)"), ("asleep_ms", "all asleep"),
                       ("nudge_step_ms", "step of the nudge"), ("after_nudge_ms", "steps after it")):
        cols = ""
        for name in ("pybullet", "physx"):
            p = res.get(name, {}).get(key)
            peer = "-" if p is None else f"{p:9.3f}"
            ratio = "" if not p else f"{mine[key] / p:6.2f}"
            cols += f" {peer:>9s} {ratio:>6s}"
        print(f"{label:22s} {mine[key]:9.3f}{cols}")
    px = res.get("physx", {})
    if "awake_ms" in px:
        print(f"physx ({px['solver']} {px['iterations'][0]}/{px['iterations'][1]}): "
              f"{px.get('asleep_bodies', '-')} bodies asleep before the nudge, "
              f"{px['awake_after_nudge']} awake after it")
    print(f"warpbody: all asleep after {mine['settle_steps']} steps; asleep = "
          f"{100 * mine['asleep_ms'] / mine['awake_ms']:.2f} % of awake; after the nudge "
          f"{mine['awake_after_nudge']} bodies awake")
    print(f"one free body awake among the sleeping towers, touching nothing: {mine['one_free_body_ms']:.3f} ms "
          f"({mine['one_free_body_ms'] - mine['asleep_ms']:.3f} over asleep)")
    for key, label in (("one_island_alone_ms", "a world of that one tower alone"),
                       ("one_island_awake_ms", "its share of the awake step")):
        target = mine["asleep_ms"] + 2 * mine[key]
        verdict = "met" if mine["after_nudge_ms"] <= target else "missed"
        print(f"wake-one target, one island = {label} ({mine[key]:.3f} ms): asleep + 2 × island = "
              f"{target:.3f} ms: {verdict}")
    if a.big:
        big = res["warpbody_big"]
        print(f"{a.big}×{a.big}×{a.h}: awake {big['awake_ms']:.1f} ms, asleep {big['asleep_ms']:.2f} ms, "
              f"after a nudge {big['after_nudge_ms']:.2f} ms, settled in {big['settle_steps']} steps")
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(res, f, indent=1)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
