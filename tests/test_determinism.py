"""Determinism (issue 17): the same calls give bit-identical states in two processes.

Each scene below (pile, islands with sleep and wake, a hinge chain with limits, picking, shooting,
create/destroy) is run in two fresh processes that print ``world.state_hash()`` every 50 steps;
the hashes must agree. tests/test_snapshot.py replays the same scenes after a restore.

Run as a script (``python tests/test_determinism.py``, PYTHONPATH at the repo root) it prints the
hashes as JSON.
"""

import copy
import json
import os
import pathlib
import subprocess
import sys

import numpy as np

import warpbody as wb

ROOT = pathlib.Path(__file__).resolve().parent.parent
DT = 1.0 / 60.0
HASH_EVERY = 50


# -- the scenes: build(world) -> ctx, then act(world, ctx, i) before step i --------------------------

def pile_build(w):
    return {"scene": wb.scenes.pile(w, n=48, inner_half=2.4, seed=3)}


def pile_act(w, ctx, i):
    if i == 420:  # the pile sleeps by then: a nudge wakes its island, which falls asleep again
        w.apply_impulses(ctx["scene"].dynamic[7:8], [(1.5, 2.0, 0.0)])


def islands_build(w):
    return {"scene": wb.scenes.islands(w, 4, 3)}


def islands_act(w, ctx, i):
    dyn = ctx["scene"].dynamic
    if i == 180:  # the towers sleep by then: knock one, wake another
        w.apply_impulses(dyn[2:3], [(3.0, 0.0, 0.0)])
        w.activate(dyn[13])
    if i == 380:
        w.set_linear_velocities(dyn[20:21], [(0.0, 3.0, 0.0)])


def chain_build(w):
    """Eight damped boxes hinged end to end about z (limits ±0.6 rad), the first to the world,
    falling from horizontal: the chain swings, comes to rest on its stops and sleeps (at step 417;
    with damping 0.6 it swings on slowly until step 907, and slept at 468, mid-swing, before sleeping
    required it to stop accelerating); a ground far below."""
    wb.scenes.ground(w, top=-6.0)
    n, half = 8, 0.3
    links = w.create_bodies(wb.Box((half, 0.08, 0.08)), masses=1.0,
                            positions=[((2 * k + 1) * half, 2.0, 0.0) for k in range(n)])
    for b in links:
        b.linear_damping, b.angular_damping = 0.9, 0.9
    cs = [wb.HingeConstraint(links[0], (-half, 0, 0), (0, 0, 1), lower=-1.2, upper=1.2)]
    for k in range(1, n):
        cs.append(wb.HingeConstraint(links[k - 1], (half, 0, 0), (0, 0, 1), links[k], (-half, 0, 0), (0, 0, 1),
                                     lower=-0.6, upper=0.6))
    w.add_constraints(cs, disable_collisions_between_linked_bodies=True)
    return {"links": links, "constraints": cs}


def chain_act(w, ctx, i):
    if i == 630:  # asleep since 417: a push in the plane wakes it (one out of the plane grows
        ctx["links"][-1].apply_impulse((1.5, 0.0, 0.0))  # without bound in this chain of thin links)


def picking_build(w):
    wb.scenes.ground(w)
    boxes = w.create_bodies(wb.Box((0.4, 0.4, 0.4)), masses=1.0,
                            positions=[(-1.5, 0.4, 0.0), (0.0, 0.4, 0.0), (0.0, 1.2, 0.0), (1.5, 0.4, 0.0)])
    cam = wb.Camera(position=(0.0, 3.0, 10.0), target=(0.0, 0.8, 0.0), width=320, height=240)
    return {"boxes": boxes, "camera": cam, "picker": wb.Picker(w, cam)}


def picking_act(w, ctx, i):
    cam, picker = ctx["camera"], ctx["picker"]
    if i == 40:  # grab the top box at its corner
        x, y = cam.project(ctx["boxes"][2].position + (0.2, 0.2, 0.4))
        ctx["xy"] = (float(x), float(y))
        picker.pick(x, y)
    elif 40 < i <= 240:  # drag it up and to the right, then back
        x, y = ctx["xy"]
        t = (i - 40) / 200.0
        picker.drag(x + 60.0 * np.sin(np.pi * t), y - 40.0 * t)
    elif i == 260:
        picker.release()


def shooting_build(w):
    scene = wb.scenes.tower(w, n=5)
    cam = wb.Camera(position=(0.0, 2.5, 12.0), target=(0.0, 2.0, 0.0), width=320, height=240)
    return {"scene": scene, "camera": cam}


def shooting_act(w, ctx, i):
    if i in (30, 100, 170, 450):
        x, y = ctx["camera"].project(ctx["scene"].dynamic[(1 + i // 70) % 5].position)
        w.shoot_box(ctx["camera"], float(x), float(y), speed=15.0)


def churn_build(w):
    wb.scenes.ground(w)
    base = w.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0, positions=[(2.0 * k, 0.5, 0.0) for k in range(4)])
    return {"base": base, "made": []}


def churn_act(w, ctx, i):
    if i % 25 == 5:  # a body dropped every 25 steps ...
        k = i // 25
        shape = wb.Sphere(0.3) if k % 2 else wb.Box((0.3, 0.2, 0.3))
        ctx["made"].append(w.create_body(shape, mass=0.5, position=(0.7 * (k % 5) - 1.0, 2.0 + 0.1 * k, 0.0)))
    if i % 40 == 39 and ctx["made"]:  # ... and the oldest destroyed every 40
        w.destroy_body(ctx["made"].pop(0))
    if i == 150:
        w.destroy_bodies(ctx["base"][1:2])
    if i == 200:  # a force through the next step
        w.apply_forces(ctx["base"][2:3], [(0.0, 30.0, 0.0)], points=[(4.0, 1.0, 0.3)])
    if i == 260:  # a create and destroy between two steps, while things sleep
        w.destroy_body(w.create_body(wb.Box((0.2, 0.2, 0.2)), mass=1.0, position=(5.0, 3.0, 0.0)))


SCENES = {  # name: (build, act, steps)
    "pile": (pile_build, pile_act, 700),
    "islands": (islands_build, islands_act, 700),
    "chain": (chain_build, chain_act, 700),
    "picking": (picking_build, picking_act, 700),
    "shooting": (shooting_build, shooting_act, 700),
    "churn": (churn_build, churn_act, 700),
}


def make(name):
    """(world, ctx) of scene ``name``, before its first step."""
    build, _, _ = SCENES[name]
    w = wb.World()
    return w, build(w)


def run(w, ctx, name, start, stop, every=1, saves=(), saved=None, acted=False):
    """Steps ``start`` .. ``stop - 1`` of scene ``name``: ``act`` then one step of 1/60 s (with
    ``acted``, step ``start``'s act is taken as done). Returns {step: state_hash after it} for
    every ``every``-th step (and the last). At each step in ``saves``, between its act and the
    step, puts (snapshot, a copy of ctx) in ``saved[step]``: what the act left pending (new
    bodies, forces, constraint edits, freed slots) is in the snapshot."""
    act = SCENES[name][1]
    hashes = {}
    for i in range(start, stop):
        if not (acted and i == start):
            act(w, ctx, i)
        if i in saves:
            saved[i] = (w.save_state(), {k: copy.copy(v) for k, v in ctx.items()})
        w.step(DT)
        if (i + 1) % every == 0 or i + 1 == stop:
            hashes[i + 1] = w.state_hash()
    return hashes


def all_hashes():
    out = {}
    for name, (_, _, steps) in SCENES.items():
        w, ctx = make(name)
        out[name] = run(w, ctx, name, 0, steps, every=HASH_EVERY)
    return out


def test_two_processes_give_bit_identical_states():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    procs = [subprocess.Popen([sys.executable, __file__], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = []
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-2000:]
        results.append(json.loads(out.strip().splitlines()[-1]))
    a, b = results
    assert set(a) == set(SCENES)
    for name in SCENES:
        assert a[name] == b[name], name
        # the hash does follow the state: it changes while things move
        assert len(set(a[name].values())) > 2, name


def test_the_hash_sees_the_last_bit_and_only_the_state():
    w, ctx = make("shooting")
    run(w, ctx, "shooting", 0, 40)
    h = w.state_hash()
    assert h == w.state_hash() and len(h) == 32
    box = ctx["scene"].dynamic[0]
    v = box.linear_velocity.astype(np.float32)
    nudged = np.nextafter(v[0], np.float32(1.0))
    box.linear_velocity = (float(nudged), float(v[1]), float(v[2]))
    assert w.state_hash() != h
    box.linear_velocity = v.astype(np.float64)
    assert w.state_hash() == h
    w.set_debug_mode(wb.DBG_DRAW_AABB)  # not state
    w.debug_lines()
    assert w.state_hash() == h


if __name__ == "__main__":
    print(json.dumps(all_hashes()))
