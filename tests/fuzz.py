"""A seeded fuzz of warpbody's public API (issue 17).

``run_seed(seed, calls)`` builds a world from the seed (empty, a few bodies, a pile of 100–300, far
and huge bodies, joints; sleeping on or off), then makes ``calls`` random public calls drawn from
a weighted table (``OPS`` below): creating and destroying bodies of every shape (hulls, compounds
of 1-4 children at offsets, static triangle meshes of 1-8 triangles among them; masses 0 to the
ends of the documented range, positions and sizes up to the documented limits), the batch and
single-body setters, impulses, forces and torques at points, activation, stepping with odd ``dt``
(1e-7 s to 0.3 s, ``max_substeps`` 0 and > 1), every ray call (segments up to the 1e18 m limit),
constraints (the presets and the generic 6-DOF with limits and parameters), the picker, shooting
and destroying through a camera, USD export and import, rendering, snapshots, files, debug lines.
With probability ``BAD_RATE`` a call gets one invalid argument (NaN, inf, 1e39, complex, a string,
a wrong shape, a stale or foreign handle, a value outside its documented range).

Invariants, checked after every call (``Fuzzer.call``):

- an exception is a documented refusal: ``wb.InvalidArgumentError`` or ``wb.InvalidHandleError``
  (any other type, a ``wb.SimulationError`` included, is a failure); a call meant to be valid that
  is refused, or one with an invalid argument that is accepted, is a failure;
- a refused call changes nothing: ``world.state_hash()``, every body and joint buffer of every
  slot, the slots' bookkeeping, the counts and capacity, the constraints and their parameters, the
  clock and settings, the validity of every handle the fuzz holds (and the picker's state);
- counts and handles agree: ``world.body_count`` equals the live handles the fuzz tracks,
  ``world.bodies`` is exactly those, every destroyed (or restored-away) handle is invalid, every
  constraint in the world is added and joins live bodies, and the capacity stays within 4 × the
  most slots ever needed (a slot leak grows it without bound);
- every live body's pose, velocities and interpolated pose are finite and its rotation is a unit
  quaternion after every accepted call; isolated spinning bodies (``spin_probe``) never gain
  rotational energy or angular momentum in a step;
- results are consistent: steps taken, ray fractions in [0, 1] on live bodies with unit normals,
  hits sorted, images of the asked size, a restored snapshot or loaded file hashes as when saved,
  a USD round trip gives back every body;
- no warning other than ``wb.WarpbodyWarning``; every call ends within ``call_timeout`` seconds
  (a watchdog thread, so a hang inside a kernel is caught too).

Profiles (``--profile``). ``default`` exercises every documented range, but keeps dynamic bodies to
1e-4–1e3 m without needles, masses to 1e-3–1e3 kg, speeds to 1e6 (forces, torques and impulses are
scaled to keep them there: ``tame_push``), forces' points within 1 m and joints within 100 m
(larger and thinner shapes are made static; far positions, huge static bodies, long rays, extreme
sizes of static bodies and the range ends of every setter stay): there a ``wb.SimulationError`` is
a failure. ``extreme`` adds the ranges' ends all at once (1e18 m dynamic bodies, 1e-30 kg bodies in
contact, 1e18 m/s, forces at 1e18 m points, joints of any span), where the float32 solver can blow
up: a SimulationError there is counted (``simulation_errors``) and must leave the world finite and
consistent. ``worlds`` fuzzes a ``World(worlds=2..8)`` within the default profile's ranges: towers
(the worlds alike), small piles or a few boxes per world, a ground shared or one per world; every
call that makes bodies or casts rays passes a world (or relies on ``default_world``, or on a
static body's being shared), and the table gains ``worlds`` (``WORLD_OPS``): ``default_world`` and
``in_world``, ``bodies_in_world``, ``bodies_by_world``, ``reset_worlds`` from a snapshot (the
chosen worlds come back as saved, bit for bit, the others do not change), ``render_worlds``, and
``independence``: a world stepped 1-3 times from a snapshot gives the same bits again after the
other worlds' velocities are changed and a body of theirs destroyed or added (also where
constraints go past the 32 colors: the crowds the fuzz makes overflow the coloring). Checked after every
call there: each body is in the world the call put it in and stays there, no dynamic body is
shared, constraints and contacts keep to one world (or a shared static body), and ray hits,
picks, ``destroy_at`` and ``render(world_index=)`` see only their world and the shared bodies.

Run it: ``python -m tests.fuzz --seed 3 --calls 200 --verbose`` (one seed in this process, each
call printed) or ``python -m tests.fuzz --seeds 0:100 --calls 1000 --json out.json`` (each seed in
its own subprocess, so a segfault or a hang is reported as such with the call it happened in);
``--ops apply,step`` restricts the table.
A failure names the seed, the call index, the call and its arguments; the same command with that
seed reproduces it (the world's behaviour is deterministic on the CPU).

``WARPBODY_FUZZ_PLANT`` plants a bug in this process (tests/test_fuzz.py shows each is caught):
``wake_on_bad_points`` (a refused apply_impulses wakes the bodies first), ``nan_after_step`` (a
step leaves a NaN velocity), ``type_error`` (a refused ray_test raises TypeError), ``hang`` (a
variable step of 1e-7 s sleeps), ``segfault`` (a render kills the process), ``slot_leak`` (freed
slots are never reused), ``spin_gain`` (a step adds 1 % to every angular velocity); for the worlds
profile ``reset_touches_others`` (reset_worlds also stops the other worlds' bodies) and
``cross_talk`` (a step pushes world 0's first body by world 1's speeds).
"""

from __future__ import annotations

import argparse
import copy
import faulthandler
import hashlib
import json
import math
import os
import pathlib
import random
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
import warnings

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent

ACCEPT, REJECT, EITHER = "accept", "reject", "either"
BAD_RATE = 0.25  # share of calls given one invalid argument
CALL_TIMEOUT = 90.0  # [s] per call (a cold kernel cache compiles a module in ~40 s)
SEED_TIMEOUT = 1800.0  # [s] per seed in the driver
MAX_DEAD = 64  # destroyed handles kept for stale-handle calls
PROBE_REGION = 3.0e5  # [m] spin probes live around (3e5, 3e5, 3e5): no other body is placed there
ENERGY_TOL = 1e-3  # relative gain of a probe's rotational energy or |L| in one step call
QUAT_TOL = 1e-3
PROFILES = ("default", "extreme", "worlds")
DYNAMIC_SIZE = 1.0e3  # [m] default profile: larger shapes are made static
DYNAMIC_ASPECT = 1.0e6  # default profile: shapes whose sizes lie further apart are made static
DYNAMIC_MIN_SIZE = 1.0e-4  # [m] default profile: thinner shapes are made static
JOINT_SPAN = 100.0  # [m] default profile: joined bodies lie at most this far apart


class FuzzFailure(AssertionError):
    """An invariant broke: ``kind`` says which, ``detail`` what was seen."""

    def __init__(self, kind, detail):
        super().__init__(f"{kind}: {detail}")
        self.kind, self.detail = kind, detail


# ---------------------------------------------------------------------------------------------
# describing arguments (for the report: the call reproduces from the seed, this says what it was)
def short(v, depth=0):
    import warpbody as wb

    if isinstance(v, np.ndarray):
        if v.size <= 8:
            return f"np.array({np.array2string(v, separator=',', precision=6).replace(chr(10), '')}, {v.dtype})"
        flat = v.reshape(-1)
        extra = ""
        if v.dtype.kind in "fc":
            extra = f", nan={int(np.isnan(flat).sum())}, max|x|={np.max(np.abs(flat)) if flat.size else 0:.3g}"
        return f"array(shape={v.shape}, dtype={v.dtype}{extra})"
    if isinstance(v, wb.Body):
        return f"Body({v.index},{v.generation}{'' if _safe_valid(v) else ',invalid'})"
    if isinstance(v, wb.BodyArray):
        return f"BodyArray(n={len(v)})"
    if isinstance(v, (list, tuple)) and depth < 2:
        items = [short(x, depth + 1) for x in v[:6]]
        if len(v) > 6:
            items.append(f"... {len(v)} items")
        s = ", ".join(items)
        return f"[{s}]" if isinstance(v, list) else f"({s}{',' if len(v) == 1 else ''})"
    if hasattr(v, "numpy") and not isinstance(v, np.ndarray):
        return f"wp.array(shape={getattr(v, 'shape', '?')})"
    if isinstance(v, float):
        return repr(v)
    r = repr(v)
    return r if len(r) <= 80 else r[:77] + "..."


def _safe_valid(b):
    try:
        return b.is_valid
    except Exception:
        return False


class ShapeSpec:
    """A shape the call builds (so that a bad size reaches the shape's own checks inside the call)."""

    def __init__(self, kind, *params):
        self.kind, self.params = kind, params

    def build(self):
        import warpbody as wb

        if self.kind == "Compound":  # children: (ShapeSpec, origin, rotation, (friction, restitution) or None),
            # then centre of mass and axes or None
            return wb.Compound([(c.build(), wb.Transform(o, q), None if m is None else wb.Material(*m))
                                for c, o, q, m in self.params[0]], *self.params[1:])
        return getattr(wb, self.kind)(*self.params)

    def __repr__(self):
        return f"{self.kind}({', '.join(short(p) for p in self.params)})"

    def sizes(self):
        """The shape's size parameters as one flat array (a hull's point coordinates, a compound's
        children's sizes)."""
        if self.kind == "Compound":
            return np.concatenate([kid[0].sizes() for kid in self.params[0]])
        return np.ravel(np.asarray(self.params[0] if self.kind == "Box" else self.params[:2], dtype=float))

    def bound(self):
        """A bounding radius [m] (inf for a plane)."""
        p = self.params
        if self.kind == "Box":
            return float(np.linalg.norm(p[0]))
        if self.kind == "Sphere":
            return float(p[0])
        if self.kind in ("Capsule", "Cylinder"):
            return float(p[0]) + float(p[1])
        if self.kind == "Cone":  # the apex is 1.5 half heights from the centroid
            return float(p[0]) + 1.5 * float(p[1])
        if self.kind in ("ConvexHull", "TriangleMesh"):  # (a mesh's points about its box's centre: within twice)
            return float(np.max(np.linalg.norm(np.asarray(p[0]), axis=1))) * (1.01 if self.kind == "ConvexHull" else 2.02)
        if self.kind == "Compound":  # about the children's centre of mass: within the farthest child's reach, twice
            return 2.0 * max(float(np.linalg.norm(kid[1])) + kid[0].bound() for kid in p[0])
        return math.inf


def shape_bound(shape):
    import warpbody as wb

    if isinstance(shape, wb.Box):
        return float(np.linalg.norm(shape.half_extents))
    if isinstance(shape, wb.Sphere):
        return float(shape.radius)
    if isinstance(shape, (wb.Capsule, wb.Cylinder)):
        return float(shape.radius) + float(shape.half_height)
    if isinstance(shape, wb.Cone):
        return float(shape.radius) + 1.5 * float(shape.half_height)
    if isinstance(shape, (wb.ConvexHull, wb.Compound, wb.TriangleMesh)):
        return float(np.linalg.norm(shape.half_extents))
    return math.inf


def build(v):
    return v.build() if isinstance(v, ShapeSpec) else v


class Op:
    """One call: ``fn(**args)`` (ShapeSpec arguments built inside the call), what it should do
    (``expect``), the kinds of its arguments (which ``Fuzzer.corrupt`` may replace with an invalid
    value) and ``after(result)``, which checks an accepted call's result and updates the tracking."""

    def __init__(self, name, fn, args=None, kinds=None, expect=ACCEPT, after=None, extra_state=None):
        self.name, self.fn, self.args = name, fn, dict(args or {})
        self.kinds = dict(kinds or {})
        self.expect, self.after, self.extra_state = expect, after, extra_state
        self.bad_arg = None

    def describe(self):
        a = ", ".join(f"{k}={short(v)}" for k, v in self.args.items())
        bad = f"  [invalid: {self.bad_arg}]" if self.bad_arg else ""
        return f"{self.name}({a}){bad}"

    def run(self):
        return self.fn(**{k: build(v) for k, v in self.args.items()})


# ---------------------------------------------------------------------------------------------
# the world's full state, for "a refused call changes nothing"
def _digest(x):
    h = hashlib.blake2b(digest_size=8)
    if isinstance(x, np.ndarray):
        h.update(str(x.dtype).encode() + str(x.shape).encode())
        h.update(np.ascontiguousarray(x).tobytes())
    else:
        h.update(repr(x).encode())
    return h.hexdigest()


def fingerprint(world):
    """{what: digest} of everything a call could change (tests/test_validation.py's snapshot,
    hashed): every body and joint field of every slot, the slots' bookkeeping, the constraints
    and their parameters, the world's settings and clock."""
    st = world.bodies_storage
    fp = {"state_hash": world.state_hash(), "body_count": world.body_count, "capacity": world.capacity}
    for name, a in st.arrays.items():
        fp[f"body.{name}"] = _digest(a.numpy())
    for name, a in world.joint_storage.arrays.items():
        fp[f"joint.{name}"] = _digest(a.numpy())
    fp.update(alive=_digest(st.alive), generation=_digest(st.generation), live=_digest(st.live_indices()),
              shapes=_digest([repr(s) for s in st.shapes]), constraints=_digest([id(c) for c in world.constraints]),
              gravity=_digest(world.gravity), time=world.time, local_time=world.local_time,
              step_count=world.step_count, sleeping=world.sleeping, deactivation_time=world.deactivation_time,
              iterations=world.solver_iterations, debug_mode=int(world.get_debug_mode()),
              drawer=id(world.get_debug_drawer()),
              excluded=_digest(world.ray_caster.excluded.numpy()) if world.ray_caster.capacity else None,
              forces_applied=world.pipeline.forces_applied, has_restitution=world.pipeline.has_restitution,
              pose_version=st.pose_version, topology_version=st.topology_version, default_world=world.default_world)
    for k, c in enumerate(world.constraints):
        fp[f"constraint{k}"] = _digest((c.lower_limits.tolist(), c.upper_limits.tolist(), c.stop_cfm.tolist(),
                                        c.stop_erp.tolist(), c.max_force, c.frame_a.origin.tolist(),
                                        c.frame_a.rotation.tolist(), c.frame_b.origin.tolist(),
                                        c.frame_b.rotation.tolist(), c.disable_collisions, c.is_added))
    return fp


# ---------------------------------------------------------------------------------------------
# planted bugs (tests/test_fuzz.py): each makes one public call misbehave the way a real bug would
def plant(name):
    import warpbody as wb
    from warpbody import bodies as wbbodies

    if name == "wake_on_bad_points":
        orig = wb.World.apply_impulses

        def apply_impulses(self, bodies, impulses, points=None):
            if points is not None and not np.all(np.isfinite(np.asarray(points, dtype=float))):
                self.activate(bodies)  # the bug: wake before the check
            return orig(self, bodies, impulses, points)

        wb.World.apply_impulses = apply_impulses
    elif name == "nan_after_step":
        orig = wb.World.step

        def step(self, *a, **k):
            n = orig(self, *a, **k)
            if n and self.body_count:
                st = self.bodies_storage
                idx = st.live_indices()[-1:]
                st.write("linear_velocity", idx, np.array([[np.nan, 0.0, 0.0]]))
            return n

        wb.World.step = step
    elif name == "type_error":
        orig = wb.World.ray_test

        def ray_test(self, ray_from, ray_to, *a, **k):
            try:
                return orig(self, ray_from, ray_to, *a, **k)
            except wb.InvalidArgumentError as e:
                raise TypeError(str(e)) from None

        wb.World.ray_test = ray_test
    elif name == "hang":
        orig = wb.World.step

        def step(self, dt, max_substeps=1, fixed_dt=1 / 60):
            if max_substeps == 0 and dt == 1e-7:
                time.sleep(3600)
            return orig(self, dt, max_substeps, fixed_dt)

        wb.World.step = step
    elif name == "segfault":
        import ctypes

        def render(*a, **k):
            ctypes.string_at(0)  # a read of address 0: SIGSEGV

        wb.render = render
    elif name == "slot_leak":
        wbbodies.BodyStorage.recycle_released = lambda self, *a, **k: None
    elif name == "spin_gain":
        orig = wb.World.step

        def step(self, *a, **k):
            n = orig(self, *a, **k)
            if n and self.body_count:
                st = self.bodies_storage
                idx = st.live_indices()
                st.write("angular_velocity", idx, st.read("angular_velocity", idx) * 1.01)
            return n

        wb.World.step = step
    elif name == "reset_touches_others":
        orig = wb.World.reset_worlds

        def reset_worlds(self, worlds, state):
            orig(self, worlds, state)
            chosen = np.zeros(self.num_worlds, bool)
            chosen[np.asarray(worlds)] = True  # (indices or a mask)
            for k in np.flatnonzero(~chosen):  # the bug: the other worlds' bodies stop as well
                others = self.bodies_in_world(int(k), dynamic_only=True)
                if len(others):
                    self.set_linear_velocities(others, np.zeros((len(others), 3)))

        wb.World.reset_worlds = reset_worlds
    elif name == "cross_talk":
        orig = wb.World.step

        def step(self, *a, **k):
            n = orig(self, *a, **k)
            if n and self.num_worlds > 1:  # the bug: world 0's first body feels world 1's speeds
                w0, w1 = self.bodies_in_world(0, dynamic_only=True), self.bodies_in_world(1, dynamic_only=True)
                if len(w0) and len(w1):
                    push = 1e-3 * float(np.abs(self.get_linear_velocities(w1)).sum())
                    self.set_linear_velocities(w0[0], [np.asarray(w0[0].linear_velocity) + (push, 0.0, 0.0)])
            return n

        wb.World.step = step
    elif name:
        raise SystemExit(f"unknown WARPBODY_FUZZ_PLANT {name!r}")


# ---------------------------------------------------------------------------------------------
class Fuzzer:
    def __init__(self, seed, calls, verbose=False, call_timeout=CALL_TIMEOUT, progress=None, out=sys.stdout,
                 profile="default", ops=None):
        import warpbody as wb

        if profile not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}, got {profile!r}")
        self.wb, self.profile = wb, profile
        self.extreme = profile == "extreme"  # every range's ends at once
        self.tame = not self.extreme  # the default and worlds profiles: the tamed ranges
        table = dict(OPS + WORLD_OPS)
        if ops:
            unknown = sorted(set(ops) - set(table))
            if unknown:
                raise ValueError(f"unknown ops {unknown}; the table: {sorted(table)}")
        drawn = OPS + WORLD_OPS if ops else OPS + (WORLD_OPS if profile == "worlds" else [])
        self.ops = [(k, v) for k, v in drawn if not ops or k in ops]
        self.seed, self.calls, self.verbose = seed, calls, verbose
        self.call_timeout, self.progress, self.out = call_timeout, progress, out
        self.rng = random.Random(seed)
        # draws added since the planted-bug tests' seeds were set (compound children's materials, zero
        # moments): a stream of their own, so that the main one stays as it was
        self.extra_rng = random.Random(seed + 7919)
        self.np = np.random.default_rng(seed)
        self.tmp = tempfile.mkdtemp(prefix=f"wbfuzz{seed}_")
        self.stats = {"calls": 0, "accepted": 0, "rejected": 0, "steps": 0, "fixed_steps": 0, "invalid_args": 0}
        self.op_counts = {}
        self.max_call_s, self.max_call = 0.0, ""
        self.index = -1
        self.file_no = 0
        # a second world whose handles, snapshots and constraints are foreign to the fuzzed one
        self.other = wb.World()
        self.foreign = list(self.other.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=[1.0, 0.0],
                                                     positions=[(0, 1, 0), (3, 1, 0)]))
        self.foreign_snapshot = self.other.save_state()
        self.world = None
        self.build_world()

    # -- tracking ---------------------------------------------------------------------------------
    def adopt(self, world):
        """Fuzz ``world`` from now on: its bodies are the live set; the old world's handles and
        snapshots become foreign."""
        if self.world is not None:
            self.foreign = (list(self.live.values())[:8] + self.foreign)[:16]
            self.foreign_snapshot = self.snapshots[-1][0] if self.snapshots else self.foreign_snapshot
        self.world = world
        self.live = {(b.index, b.generation): b for b in world.bodies}
        self.static = {k: b.is_static for k, b in self.live.items()}
        self.dead = []
        self.snapshots = []  # (snapshot, live, static, hash, count, picker copy)
        self.files = []  # (path, live, static, hash, count)
        self.probes = {}  # key -> (energy, |L|) at the last baseline
        self.forces_pending = False  # forces or torques act through the next step
        self.garbage_flipped, self.garbage_source = False, None
        self.pending = []  # constraints made but not added
        self.camera = self.random_camera()
        self.owner = None  # key -> world index (SHARED_WORLD: a shared static body); None: read it next
        self.picker = self.new_picker(self.camera)
        self.peak_demand = max(world.body_count, 1)
        self.destroyed_since_step = 0
        self.cap_floor = world.capacity

    def track_new(self, bodies, static, worlds=None):
        """``worlds``: where the call put them (one index or one per body), checked by check_world."""
        for i, (b, s) in enumerate(zip(bodies, static)):
            self.live[(b.index, b.generation)] = b
            self.static[(b.index, b.generation)] = bool(s)
            if worlds is not None and self.owner is not None:
                self.owner[(b.index, b.generation)] = int(worlds if np.ndim(worlds) == 0 else worlds[i])
        self.note_demand()

    def track_dead(self, bodies):
        for b in bodies:
            k = (b.index, b.generation)
            if k in self.live:
                self.dead.append(self.live.pop(k))
                self.static.pop(k, None)
                self.probes.pop(k, None)
                self.destroyed_since_step += 1
        self.dead = self.dead[-MAX_DEAD:]
        self.note_demand()

    def note_demand(self):
        self.peak_demand = max(self.peak_demand, len(self.live) + self.destroyed_since_step)

    def sync_from_world(self, live_keys):
        """After a restore: the live set is the snapshot's; handles made since are dead."""
        self.owner = None  # the snapshot's worlds: read from the world at the next check
        for k in list(self.live):
            if k not in live_keys:
                self.dead.append(self.live.pop(k))
                self.probes.pop(k, None)
        for k, b in live_keys.items():
            self.live[k] = b
        self.dead = [b for b in self.dead if (b.index, b.generation) not in self.live][-MAX_DEAD:]

    # -- random values --------------------------------------------------------------------------------
    def r(self, a=0.0, b=1.0):
        return self.rng.uniform(a, b)

    def chance(self, p):
        return self.rng.random() < p

    def pick(self, seq):
        return seq[self.rng.randrange(len(seq))]

    def vec(self, lo=-1.0, hi=1.0):
        return tuple(self.r(lo, hi) for _ in range(3))

    def quat(self):
        q = self.np.normal(size=4)
        q /= np.linalg.norm(q)
        if self.chance(0.1):
            q *= 1.0 + self.r(-5e-4, 5e-4)  # near-unit: renormalised, valid
        if self.chance(0.1):
            q = np.array([0.0, 0.0, 0.0, 1.0])
        return tuple(float(x) for x in q)

    def size(self):
        u = self.rng.random()
        if u < 0.8:
            return self.r(0.05, 2.0)
        if u < 0.9:
            return self.pick([1e-3, 1e-6, 1e-12, 1e-18])  # tiny, down to MIN_SIZE
        return self.pick([20.0, 1e3, 1e6, 1e12, 1e15, 1e18])  # huge, up to MAX_LENGTH

    def shape_spec(self, allow_plane=True, axes_ok=False):
        """A random shape; ``axes_ok``: a compound may fix its principal axes (its dynamic body then
        needs create_body's inertia)."""
        kind = self.pick(["Box", "Box", "Sphere", "Capsule", "Cylinder", "Cone", "ConvexHull", "Compound"]
                         + (["Plane", "TriangleMesh"] if allow_plane else []))
        if kind == "Compound":  # 1 to 4 children at offsets of about their size
            kids = []
            for _ in range(self.rng.randint(1, 4)):
                c = self.shape_spec(allow_plane=False)
                while c.kind == "Compound" or not c.bound() <= 1e17:  # the compound's box stays in range
                    c = self.shape_spec(allow_plane=False)
                reach = c.bound()
                # a child's own surface now and then (out-of-range ones: the public-API table's cases)
                r = self.extra_rng
                material = None if r.random() >= 0.3 else (r.choice([0.0, 0.1, 0.6, 2.0, 1e18]),
                                                            r.choice([0.0, 0.3, 0.9, 1.0]))
                kids.append((c, tuple(self.rng.uniform(-reach, reach) for _ in range(3)), self.quat(), material))
            # a mass frame of its own: a centre of mass among the children, fixed axes (create_body's inertia)
            com = tuple(float(np.mean([kid[1][k] for kid in kids])) * self.r(0.5, 1.5) for k in range(3)) \
                if self.chance(0.25) else None
            return ShapeSpec("Compound", kids, com, self.quat() if axes_ok and self.chance(0.2) else None)
        if kind == "Box":
            if self.chance(0.7):
                s = self.size()
                return ShapeSpec("Box", tuple(min(max(s * self.r(0.5, 1.5), 1e-18), 1e18) for _ in range(3)))
            return ShapeSpec("Box", (self.size(), self.size(), self.size()))
        if kind == "Sphere":
            return ShapeSpec("Sphere", self.size())
        if kind in ("Capsule", "Cylinder", "Cone"):
            return ShapeSpec(kind, self.size(), self.size() if self.chance(0.3) else self.r(0.05, 2.0))
        if kind == "ConvexHull":  # 4 to 24 random points, of a size as a box's (within the size range)
            s = min(max(self.size(), 1e-16), 1e17)
            pts = np.array([[self.rng.gauss(0.0, 1.0) for _ in range(3)] for _ in range(self.rng.randint(4, 24))]) * s
            return ShapeSpec("ConvexHull", np.clip(pts, -1e18, 1e18))
        if kind == "TriangleMesh":  # static: 1 to 8 triangles of random points, of a size as a box's
            s = min(max(self.size(), 1e-16), 1e17)
            m = self.rng.randint(1, 8)
            pts = np.array([[self.rng.gauss(0.0, 1.0) for _ in range(3)] for _ in range(m + 2)]) * s
            return ShapeSpec("TriangleMesh", np.clip(pts, -1e18, 1e18), [(0, k + 1, k + 2) for k in range(m)])
        n = self.vec() if self.chance(0.3) else (0.0, 1.0, 0.0)
        if max(abs(x) for x in n) < 1e-3:
            n = (0.0, 1.0, 0.0)
        return ShapeSpec("Plane", n, self.pick([0.0, 0.0, -1.0, self.r(-5, 5), 1e18, -1e17]))

    def mass(self, shape=None):
        u = self.rng.random()
        if shape is not None and shape.kind in ("Plane", "TriangleMesh"):  # static only
            return 0.0
        if u < 0.15:
            return 0.0
        if u < 0.9:
            return self.r(0.1, 10.0)
        if self.tame:  # the range's ends in contact overflow float32 rows (--profile extreme)
            return self.pick([1e-3, 1e-2, 1e2, 1e3])
        return self.pick([1e-30, 1e-10, 1e10, 1e30])

    def position(self):
        u = self.rng.random()
        if u < 0.85:
            return (self.r(-12, 12), self.r(0, 25), self.r(-12, 12))
        if u < 0.95:
            return tuple(self.pick([1e18, -1e18, 5e17, -1e17, 1e12, 0.0]) for _ in range(3))
        return (self.pick([1e18, -1e18]), self.r(0, 5), 0.0)

    def velocity(self):
        u = self.rng.random()
        if u < 0.5:
            return (0.0, 0.0, 0.0)
        if u < 0.97:
            return self.vec(-5, 5)
        if self.tame:  # 1e18 m/s bodies hitting jointed ones overflow the joint rows
            return tuple(self.pick([1e6, -1e6, 1e3, 0.0]) for _ in range(3))
        return tuple(self.pick([1e18, -1e18, 1e9, 0.0]) for _ in range(3))

    def color(self):
        return self.vec(0.0, 1.0)

    def filt(self):
        wb = self.wb
        return self.pick([None, None, None, wb.DEFAULT_FILTER, wb.STATIC_FILTER, wb.DEBRIS_FILTER, wb.ALL_FILTER,
                          self.rng.randrange(-2 ** 31, 2 ** 31)])

    def random_camera(self):
        wb = self.wb
        for _ in range(10):
            pos = self.vec(-30, 30) if self.chance(0.9) else tuple(self.pick([1e17, -1e17, 0.0]) for _ in range(3))
            tgt = (self.r(-3, 3), self.r(0, 5), self.r(-3, 3))
            try:
                return wb.Camera(position=pos, target=tgt, fov_y=self.r(20, 100), width=self.rng.randrange(8, 80),
                                 height=self.rng.randrange(8, 60), far=self.pick([1000.0, 100.0, 1e6]))
            except wb.InvalidArgumentError:
                continue
        return wb.Camera(width=64, height=48)

    def some_live(self, k=None, allow_empty=False, dynamic_only=False):
        keys = [k_ for k_ in self.live if not dynamic_only or not self.static[k_]]
        if not keys:
            return []
        if k is None:
            k = self.rng.randint(0 if allow_empty else 1, min(len(keys), self.pick([1, 3, 10, 50])))
        return [self.live[k_] for k_ in self.rng.sample(keys, min(k, len(keys)))]

    def one_live(self, dynamic_only=False):
        s = self.some_live(1, dynamic_only=dynamic_only)
        return s[0] if s else None

    def bodies_arg(self, dynamic_only=False):
        """(bodies argument, the list of handles it stands for)."""
        wb = self.wb
        u = self.rng.random()
        if u < 0.15 and not dynamic_only:
            return None, [self.live[k] for k in sorted(self.live)]
        chosen = self.some_live(dynamic_only=dynamic_only)
        if u < 0.3 and len(chosen) == 1:
            return chosen[0], chosen
        if u < 0.45:
            return wb.BodyArray(self.world, [b.index for b in chosen], [b.generation for b in chosen]), chosen
        return chosen, chosen

    def stale(self):
        return self.pick(self.dead) if self.dead else None

    # -- many worlds (a World(worlds=n); the worlds profile builds one) ------------------------------
    @property
    def multi(self):
        return self.world.num_worlds > 1

    def owners_from_world(self):
        """{key: world index} of every live body as bodies_in_world gives them (SHARED_WORLD: in none)."""
        w = self.world
        own = {(b.index, b.generation): self.wb.SHARED_WORLD for b in w.bodies}
        for k in range(w.num_worlds):
            arr = w.bodies_in_world(k)
            for key in zip(arr.indices.tolist(), arr.generations.tolist()):
                own[key] = k
        return own

    def owners(self):
        """The live bodies' worlds as of the last check (read now after a restore or a new world)."""
        if self.owner is None:
            self.owner = self.owners_from_world()
        return self.owner

    def slot_worlds(self):
        """(capacity,) each live slot's world, SHARED_WORLD for a shared static body, -2 for a free slot."""
        sw = np.full(self.world.capacity, -2, np.int64)
        for (i, _), o in self.owners_from_world().items():
            sw[i] = o
        return sw

    def world_kw(self, static):
        """A create call's world argument in a World of several, and the world the body must land in:
        a world index; for a static body now and then SHARED_WORLD or none (shared too); none where
        ``default_world`` is set, now and then (it lands there). ({}, 0) in a plain World."""
        w = self.world
        if w.num_worlds == 1:
            return {}, 0
        if w.default_world is not None and self.chance(0.3):
            return {}, w.default_world
        if static and self.chance(0.3):  # (made without one, a static body is shared unless default_world is set)
            none = self.chance(0.5) and w.default_world is None
            return ({}, self.wb.SHARED_WORLD) if none else ({"world": self.wb.SHARED_WORLD}, self.wb.SHARED_WORLD)
        k = self.rng.randrange(w.num_worlds)
        return {"world": k}, k

    def ray_world_kw(self, n=None):
        """(args, kinds) of a ray query's world in a World of several: ``world=k`` for one ray,
        ``worlds=`` one index or one per ray for n rays; nothing in a plain World."""
        nw = self.world.num_worlds
        if nw == 1:
            return {}, {}
        if n is None:
            return {"world": self.rng.randrange(nw)}, {"world": "ray_world"}
        if n == 0 or self.chance(0.5):
            return {"worlds": self.rng.randrange(nw)}, {"worlds": "ray_world"}
        return {"worlds": self.np.integers(0, nw, n)}, {"worlds": f"ray_worlds:{n}"}

    def new_picker(self, camera, **kw):
        """A Picker of the fuzzed world; in a World of several, in a random one of them."""
        if self.multi:
            kw["world_index"] = self.rng.randrange(self.world.num_worlds)
        return self.wb.Picker(self.world, camera, **kw)

    def check_hit_worlds(self, slots, worlds, name):
        """Every hit (a body slot; -1: none) is of its ray's world or a shared static body."""
        if not self.multi:
            return
        sw = self.slot_worlds()
        s_ = np.asarray(slots, dtype=np.int64)
        wr = np.asarray(worlds)
        if wr.ndim:
            wr = wr.reshape((-1,) + (1,) * (s_.ndim - 1))
        wr = np.broadcast_to(wr, s_.shape)
        hit = s_ >= 0
        got = sw[s_[hit]]
        ok = (got == wr[hit]) | (got == self.wb.SHARED_WORLD)
        if not np.all(ok):
            j = int(np.argmax(~ok))
            raise FuzzFailure("worlds", f"{name}: a ray of world {int(wr[hit][j])} hit slot {int(s_[hit][j])} of world "
                                        f"{int(got[j])}")

    def check_contact_worlds(self, c, name="contacts"):
        """No contact joins bodies of two worlds (a shared static body meets every world)."""
        if not self.multi or not len(c):
            return
        sw = self.slot_worlds()
        a, b = sw[np.asarray(c.body_a)], sw[np.asarray(c.body_b)]
        shared = self.wb.SHARED_WORLD
        bad = (a != b) & (a != shared) & (b != shared)
        if np.any(bad):
            j = int(np.argmax(bad))
            raise FuzzFailure("worlds", f"{name}: a contact between slot {int(c.body_a[j])} of world {int(a[j])} and "
                                        f"slot {int(c.body_b[j])} of world {int(b[j])}")

    def check_worlds(self):
        """Each body is where the call that made it put it and stays there; no dynamic body is shared;
        every constraint keeps to one world (or holds a body to a shared static one)."""
        w, shared = self.world, self.wb.SHARED_WORLD
        now = self.owners_from_world()
        if self.owner is not None:
            for key, o in self.owner.items():
                if key in now and now[key] != o:
                    raise FuzzFailure("worlds", f"{self.live.get(key)!r} is in world {now[key]}, it was put in {o}")
        for key, o in now.items():
            if o == shared and not self.static.get(key, True):
                raise FuzzFailure("worlds", f"dynamic {self.live.get(key)!r} belongs to no world")
        for c in w.constraints:
            if c.body_b is not None:
                oa = now.get((c.body_a.index, c.body_a.generation))
                ob = now.get((c.body_b.index, c.body_b.generation))
                if oa != ob and shared not in (oa, ob):
                    raise FuzzFailure("worlds", f"{c!r} joins worlds {oa} and {ob}")
        self.owner = now

    def world_record(self):
        """What a snapshot of a World of several saw: each body's world, pose and velocities (for
        reset_worlds); None in a plain World."""
        if not self.multi:
            return None
        return dict(owner=dict(self.owners()), state=dict(zip(self.live, self.body_states(list(self.live.values())))))

    def body_states(self, bodies):
        """(n, 13) float32 pose and velocities of ``bodies``: the bits a trajectory is compared by."""
        w = self.world
        if not bodies:
            return np.zeros((0, 13), np.float32)
        return np.concatenate([w.get_positions(bodies), w.get_rotations(bodies), w.get_linear_velocities(bodies),
                               w.get_angular_velocities(bodies)], axis=1)

    # -- invalid values --------------------------------------------------------------------------------
    def bad_value(self, kind, value):
        """An invalid replacement for an argument of ``kind`` (None: no table for it)."""
        self.garbage_flipped = False
        nan3, inf3, big3 = (math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, 1e39)
        cplx3, str3, short3 = (1 + 2j, 0.0, 0.0), "abc", (1.0, 2.0)
        vec_bad = [nan3, inf3, big3, cplx3, str3, short3, (True, False, True), np.array([1, 2, 3], dtype=complex),
                   [[1.0, 2.0, 3.0]], object()]
        handle_bad = [x for x in (self.stale(), self.pick(self.foreign), "body", 5, None) if x is not None or True]
        if kind == "vec3":
            return self.pick(vec_bad)
        if kind == "pos":
            return self.pick(vec_bad + [(2e18, 0.0, 0.0), (0.0, -1e19, 0.0)])
        if kind == "vel":
            return self.pick(vec_bad + [(2e18, 0.0, 0.0), (0.0, 0.0, -5e18)])
        if kind == "color":
            return self.pick([nan3, (2.0, 0.0, 0.0), (0.0, -0.5, 0.0), str3, cplx3, short3])
        if kind == "quat":
            return self.pick([(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0), (math.nan, 0.0, 0.0, 1.0), (0.0, 0.0, 1.0),
                              (1j, 0, 0, 1), "abcd", (0.0, 0.0, 0.0, 1e39)])
        if kind == "mass":
            return self.pick([-1.0, math.nan, math.inf, 1e31, 1e-31, 1e39, 1e300, 1 + 0j, np.complex128(2.0), "1",
                              True, np.bool_(True), [[1.0]]])
        if kind == "size":
            return self.pick([0.0, -1.0, 2e18, 1e-19, 1e-46, math.nan, math.inf, 1e39, 1j, "1", True])
        if kind == "offset":
            return self.pick([2e18, -1e39, math.nan, math.inf, 1j, "0"])
        if kind == "shape":
            return self.pick(["box", None, 5, ShapeSpec("Box", (0.0, 1.0, 1.0)), ShapeSpec("Box", (1.0, -1.0, 1.0)),
                              ShapeSpec("Box", ("1", "1", "1")), ShapeSpec("Sphere", math.nan),
                              ShapeSpec("Sphere", 1e39), ShapeSpec("Capsule", 1e-19, 1.0),
                              ShapeSpec("Cylinder", 1.0, 1e-40), ShapeSpec("Plane", (0.0, 0.0, 0.0), 0.0),
                              ShapeSpec("Plane", (0.0, 1.0, 0.0), 2e18), ShapeSpec("Plane", (1e39, 0.0, 0.0), 0.0),
                              ShapeSpec("Sphere", 1 + 0j)])
        if kind == "friction":
            return self.pick([-1.0, 1e19, math.nan, math.inf, 1j, "0.5", [[0.1]]])
        if kind == "restitution":
            return self.pick([-0.1, 1.5, 1e30, math.nan, "0.5", 1j])
        if kind == "damping":
            return self.pick([-0.5, 1.5, math.nan, "0", None])
        if kind == "filter":
            return self.pick([1.5, 2 ** 40, -(2 ** 40), "all", math.nan])
        if kind == "state":
            return self.pick([0, 6, 7, 2.5, "ACTIVE_TAG", True, np.array([1, 2]), math.nan, None])
        if kind == "threshold":
            return self.pick([-1.0, math.nan, math.inf, 1e39, 1j, "1"])
        if kind == "dt":
            return self.pick([-1.0, -1e-9, math.nan, math.inf, 1e39, "x", 1j, None])
        if kind == "fixed_dt":
            return self.pick([0.0, -1.0, math.nan, math.inf, 1e-50, "x"])
        if kind == "substeps":
            return self.pick([-1, 1.5, math.nan, "1", True, None])
        if kind == "handle":
            return self.pick(handle_bad)
        if kind == "bodies":
            st = self.stale()
            live = self.some_live()
            opts = [[self.pick(self.foreign)], live + [self.pick(self.foreign)], ["x"], "abc", 5.0,
                    np.zeros((2, 3)), [live[0], 3] if live else [3]]
            if st is not None:
                opts += [[st], live + [st]]
            return self.pick(opts)
        if kind.startswith("batch1"):  # (n,) numbers
            n = int(kind.split(":")[1])
            a = np.ones(n)
            opts = [np.ones(n + 1), np.ones((n, 1)), np.ones(n, dtype=complex), np.array(["1"] * n), -a]
            if n:
                b = a.copy()
                b[self.rng.randrange(n)] = self.pick([math.nan, math.inf, 1e39, 1e31])
                opts.append(b)
            return self.pick(opts)
        if kind.startswith("batch") or kind.startswith("quats"):  # batch3:n, batchpos:n, batchvel:n, quats:n
            base, n = kind.split(":")
            n = int(n)
            w = 4 if base == "quats" else 3
            a = np.zeros((max(n, 1), w))
            if w == 4:
                a[:, 3] = 1.0
            bad_row = a.copy()
            opts = [np.zeros((n, w - 1)), np.zeros((n, w), dtype=complex), "abc",
                    np.zeros((n, w)).astype(object), np.zeros((n, w), dtype=bool)]
            if base != "batchposfree":  # positions that set the count: any number of rows is valid
                opts.append(np.zeros((n + 1, w)))
            if n:
                for v in ([math.nan] * w, [math.inf] * w, [1e39] * w):
                    b = bad_row[:n].copy()
                    b[self.rng.randrange(n)] = v
                    opts.append(b)
                if base in ("batchpos", "batchposfree", "batchvel"):
                    b = a[:n].copy()
                    b[self.rng.randrange(n), 0] = 2e18
                    opts.append(b)
                if base == "quats":
                    opts.append(np.zeros((n, 4)))
            return self.pick(opts)
        if kind == "pixel":
            return self.pick([math.nan, math.inf, -math.inf, "x", 1j, None, True, [1.0, "a"]])
        if kind == "ray_pt":
            return self.pick([nan3, big3, cplx3, short3, str3, (0.0, -1e19, 0.0)])
        if kind == "max_hits":
            return self.pick([0, -1, 1.5, math.nan, "4", None])
        if kind == "limit":
            return self.pick([math.nan, math.inf, -math.inf, 1e39, 1j])
        if kind == "angular_limit":  # (a pair past ±π is refused only in order: lower > upper frees the axis)
            return self.pick([math.nan, math.inf, -math.inf, 1j, "1"])
        if kind == "axis":
            return self.pick([6, 7, -1, 1.5, "x", math.nan, None])
        if kind == "param_axis":  # None and -1: all six (Bullet's -1)
            return self.pick([6, 7, -2, 1.5, "x", math.nan])
        if kind == "cfm":
            return self.pick([-1.0, math.nan, math.inf, "0"])
        if kind == "erp":
            return self.pick([2.0, -0.1, 0.0, math.nan, math.inf])
        if kind == "param":  # ERP, STOP_ERP, CFM, STOP_CFM are 1-4
            return self.pick([0, 5, 99, "STOP_CFM", 2.5])
        if kind == "motor_speed":
            return self.pick([math.nan, math.inf, 1e7, "1", 1j])
        if kind == "non_negative":
            return self.pick([-1.0, math.nan, "1", 1j, -math.inf])
        if kind == "positive":
            return self.pick([0.0, -1.0, math.nan, "1", 1j, 1e-50])
        if kind == "transform":
            return self.pick(["frame", 5, (0.0, 0.0, 0.0)])
        if kind == "camera":
            return self.pick(["cam", None, 5, self.world])
        if kind == "pixels":  # (None is the camera's own size)
            return self.pick([0, -1, 1.5, "x", math.nan, True])
        if kind == "debug_mode":
            return self.pick(["wireframe", 2.5, -1, 1 << 30, True, 4])
        if kind == "bool":
            return self.pick(["yes", 1, None])
        if kind == "unit":
            return self.pick([math.nan, -0.5, 1.5, "x"])
        if kind == "nonzero_vec":
            return self.pick([(0.0, 0.0, 0.0), nan3, str3])
        if kind == "fps":
            return self.pick([0.0, -1.0, math.nan, "60"])
        if kind == "usd_path":
            return self.pick([os.path.join(self.tmp, "x.txt"), os.path.join(self.tmp, "nofolder", "x.usda")])
        if kind == "usd_file":
            return self.garbage_file(".usda")
        if kind == "snapshot":
            return self.pick([self.foreign_snapshot, "snapshot", 5, None, self.garbage_file(".npz")])
        if kind == "world_file":
            return self.garbage_file(".npz")
        nw = self.world.num_worlds
        if kind == "world":  # a create call's (SHARED_WORLD, -1, is valid for a static body)
            return self.pick([nw, nw + 7, -2, 1.5, "0", True, 2 ** 40, math.nan])
        if kind in ("ray_world", "world_index"):  # (None: a ray needs its world in a World of several)
            return self.pick([nw, -1, 1.5, "0", True, math.nan] + ([None] if kind == "ray_world" else []))
        if kind.startswith("ray_worlds"):
            n = int(kind.split(":")[1])
            return self.pick([np.full(n, nw), np.zeros(n + 1, int), np.zeros(n), np.full(n, -1), "0", None])
        if kind == "world_set":  # reset_worlds' worlds: indices or a mask
            return self.pick([np.zeros(nw + 1, bool), [nw], [-1], "all", 1.5, [[0]], np.zeros(nw)])
        return None

    def garbage_expect(self):
        """A flipped byte may land where no check looks (a zip header's date): the file is then
        as good as the original, and loads."""
        return EITHER if self.garbage_flipped else REJECT

    def after_garbage_restore(self, snap):
        if not isinstance(snap, str) or not self.garbage_flipped:
            return None
        src = self.garbage_source

        def after(_):  # it loaded: the world is the original file's state
            self.sync_from_world(src[1])
            self.static = dict(src[2])
            if self.world.state_hash() != src[3]:
                raise FuzzFailure("restore", "a file with a flipped byte loaded a different state")
            self.picker = self.new_picker(self.camera)
            self.probes = {k: None for k in self.probes if k in self.live}
        return after

    def garbage_file(self, ext):
        """A missing, empty, garbage or truncated file (or one with a flipped byte: garbage_expect)."""
        self.garbage_flipped = False
        self.file_no += 1
        path = os.path.join(self.tmp, f"bad{self.file_no}{ext}")
        u = self.rng.random()
        if u < 0.2:
            return path  # missing
        if u < 0.4 or not self.files or ext != ".npz":
            with open(path, "wb") as f:  # (never empty: an empty .usda is a valid, empty stage)
                f.write(b"\x00" + bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(0, 64))))
            return path
        self.garbage_source = self.pick(self.files)
        data = pathlib.Path(self.garbage_source[0]).read_bytes()
        if self.chance(0.5):
            data = data[: self.rng.randrange(len(data))]  # truncated
        else:
            k = self.rng.randrange(len(data))  # one flipped byte
            data = data[:k] + bytes([data[k] ^ 0x5A]) + data[k + 1:]
            self.garbage_flipped = True
        pathlib.Path(path).write_bytes(data)
        return path

    def corrupt(self, op):
        names = [k for k in op.kinds if op.kinds[k].split(":")[0] in BAD_KINDS]
        if not names:
            return False
        k = self.pick(names)
        op.args[k] = self.bad_value(op.kinds[k], op.args.get(k))
        op.bad_arg, op.expect, op.after = k, REJECT, None
        return True

    # -- the world ----------------------------------------------------------------------------------
    def add_some_joints(self):
        """1-6 of the constraints op_add_constraint makes, at build time (a refused one is skipped)."""
        for _ in range(self.rng.randint(1, 6)):
            op = self.op_add_constraint(False)
            try:
                res = op.run()
            except self.wb.WarpbodyError:
                continue
            if op.after:
                op.after(res)

    def build_worlds(self):
        """The worlds profile's World(worlds=2..8): every world a tower, a small pile or a few boxes
        (worlds alike or not), one ground shared by all or one per world, joints now and then."""
        wb = self.wb
        n = self.pick([2, 3, 4, 8])
        kind = self.pick(["towers", "piles", "few", "few", "joints"])
        w = wb.World(worlds=n, gravity=self.pick([(0.0, -9.81, 0.0)] * 4 + [(0.0, 0.0, 0.0)]),
                     sleeping=self.chance(0.6), initial_capacity=self.pick([1, 8, 64, 200]),
                     solver_substeps=self.pick([8, 8, 4, 2]))
        w.deactivation_time = self.pick([2.0, 2.0, 0.5, 0.0])
        self.world_kind = f"{n} worlds of {kind}"
        shared_ground = kind != "piles" and self.chance(0.7)
        if shared_ground:
            wb.scenes.ground(w)  # static and made without world=: shared by every world
        if kind == "towers":  # alike: bodies_by_world reads them as (worlds, m, ...)
            wb.scenes.replicate(w, wb.scenes.tower, self.rng.randint(2, 8), with_ground=not shared_ground)
        elif kind == "piles":
            wb.scenes.replicate(w, wb.scenes.pile, self.rng.randint(10, 40), inner_half=2.0,
                                seed=self.rng.randrange(1000))
        else:
            for k in range(n):
                with w.in_world(k):
                    if not shared_ground and self.chance(0.8):
                        w.create_body(wb.Plane(), mass=0.0)
                    for _ in range(self.rng.randint(0, 6)):
                        w.create_body(wb.Box((self.r(0.2, 1), self.r(0.2, 1), self.r(0.2, 1))), mass=self.r(0.5, 5),
                                      position=(self.r(-5, 5), self.r(0.5, 8), self.r(-5, 5)), rotation=self.quat())
        self.adopt(w)
        if kind == "joints":
            self.add_some_joints()
        self.baseline_probes()

    def build_world(self):
        wb = self.wb
        if self.profile == "worlds":
            return self.build_worlds()
        kind = self.pick(["empty", "few", "few", "pile", "joints", "far"])
        g = self.pick([(0.0, -9.81, 0.0)] * 4 + [(0.0, 0.0, 0.0), self.vec(-20, 20)])
        w = wb.World(gravity=g, sleeping=self.chance(0.6), initial_capacity=self.pick([1, 8, 64, 64, 200]),
                     solver_substeps=self.pick([8, 8, 8, 4, 1]))
        w.deactivation_time = self.pick([2.0, 2.0, 0.5, 0.0])
        self.world_kind = kind
        if kind in ("few", "joints", "far"):
            if self.chance(0.6):
                wb.scenes.ground(w)
            elif self.chance(0.5):
                w.create_body(wb.Plane(), mass=0.0)
            n = self.rng.randint(1, 10)
            for _ in range(n):
                spec = self.shape_spec(allow_plane=False) if kind == "far" else ShapeSpec(
                    "Box", (self.r(0.2, 1), self.r(0.2, 1), self.r(0.2, 1)))
                m = self.mass(spec) if kind == "far" else self.r(0.5, 5)
                if not self.dynamic_ok(spec):
                    m = 0.0
                spec = self.tame_extreme_mass(spec, m)
                pos = self.position() if kind == "far" else (self.r(-5, 5), self.r(0.5, 8), self.r(-5, 5))
                try:
                    w.create_body(spec.build(), mass=m, position=pos, rotation=self.quat())
                except wb.InvalidArgumentError:
                    pass  # an extreme mass with an extreme size: its inertia does not fit float32
        elif kind == "pile":
            wb.scenes.pile(w, n=self.rng.randint(100, 300), inner_half=self.pick([4.0, 6.0]),
                           seed=self.rng.randrange(1000))
        self.adopt(w)
        if kind == "joints":
            self.add_some_joints()
        for _ in range(self.rng.randint(0, 3) if kind != "empty" else 0):
            op = self.op_spin_probe(False)
            op.after(op.run())
        self.baseline_probes()

    # -- the ops --------------------------------------------------------------------------------------
    # Each op_* returns an Op; ``bad``: the runner will corrupt one argument (an op that makes its
    # own invalid variant sets expect=REJECT itself and leaves kinds empty).
    def op_create_body(self, bad):
        wb, w = self.wb, self.world
        spec = self.shape_spec(axes_ok=True)
        m = self.mass(spec)
        if spec.kind not in ("Plane", "TriangleMesh") and self.chance(0.3):
            m = self.pick([0.0, self.r(0.1, 10)])
        if not self.dynamic_ok(spec):
            m = 0.0
        spec = self.tame_extreme_mass(spec, m)
        static = m == 0.0
        expect = ACCEPT if self.inertia_fits(spec, m) else EITHER
        args = dict(shape=spec, mass=m, color=self.color(), position=self.position(), rotation=self.quat(),
                    friction=self.pick([0.6, self.r(0, 1), 0.0, 1e18]),
                    restitution=self.pick([0.0, self.r(0, 1), 1.0]),
                    linear_velocity=(0.0, 0.0, 0.0) if static else self.velocity(),
                    angular_velocity=(0.0, 0.0, 0.0) if static else self.velocity(),
                    collision_group=self.filt(), collision_mask=self.filt())
        kinds = dict(shape="shape", mass="mass", color="color", position="pos", rotation="quat",
                     friction="friction", restitution="restitution", linear_velocity="vel",
                     angular_velocity="vel", collision_group="filter", collision_mask="filter")
        wkw, where = self.world_kw(static)
        args.update(wkw)
        kinds.update({k: "world" for k in wkw})
        fixed_axes = spec.kind == "Compound" and spec.params[2] is not None
        if not static and (fixed_axes or self.chance(0.1)):  # the body's own moments, about the solid's size
            args["inertia"] = tuple(m * spec.bound() ** 2 * self.r(0.05, 0.4) for _ in range(3))
            if self.extra_rng.random() < 0.2:  # a locked axis (Bullet's zero localInertia), now and then all three
                k = self.extra_rng.randrange(4)
                args["inertia"] = tuple(0.0 if k in (j, 3) else x for j, x in enumerate(args["inertia"]))
        if bad and self.multi and not static and self.chance(0.2):  # a dynamic body in no world
            if w.default_world is None and self.chance(0.5):
                args.pop("world", None)
            else:
                args["world"] = wb.SHARED_WORLD
            return Op("create_body", w.create_body, args, expect=REJECT)
        if bad and self.chance(0.15) and not static:  # a documented refusal the generic table cannot make
            args["shape"] = ShapeSpec("Plane")  # a dynamic plane
            return Op("create_body", w.create_body, args, expect=REJECT)

        def after(body):
            if not isinstance(body, wb.Body) or not body.is_valid:
                raise FuzzFailure("bad result", f"create_body returned {body!r}")
            if body.is_static != static:
                raise FuzzFailure("bad result", f"is_static {body.is_static}, mass {m}")
            self.expect_close(body.position, args["position"], "position")
            self.track_new([body], [static], where)

        return Op("create_body", w.create_body, args, kinds, expect, after)

    def tame_extreme_mass(self, spec, m):
        """Default profile: a mass at an end of the range (1e-30, 1e30 kg) gets a shape of ordinary
        size. Extreme masses in extreme sizes give inverse inertias times lever arms near float32's
        end (1e-30 kg in a 1 mm thick rod: 1e38 in a contact row), which the solver cannot keep finite."""
        if self.extreme or m == 0.0 or 1e-20 <= m <= 1e20:
            return spec
        return ShapeSpec("Box", (self.r(0.1, 1), self.r(0.1, 1), self.r(0.1, 1)))

    def dynamic_ok(self, spec):
        """The default profile keeps sizes above DYNAMIC_SIZE or below DYNAMIC_MIN_SIZE, and needles
        (sizes more than DYNAMIC_ASPECT apart), static: a dynamic body of 1e18 m swallows the scene
        and needs speeds past MAX_SPEED; a 1e-18 m body has an inverse inertia of 1e36, a 1e-18 m
        thick rod of 1 m moments 1e36 apart, beyond what the float32 contact rows hold (--profile
        extreme makes all of them)."""
        if self.extreme or spec.kind in ("Plane", "TriangleMesh"):  # (static: mass() gives 0)
            return True
        sizes = spec.sizes()
        return spec.bound() <= DYNAMIC_SIZE and sizes.min() >= DYNAMIC_MIN_SIZE and \
            sizes.max() <= DYNAMIC_ASPECT * sizes.min()

    def inertia_fits(self, spec, m):
        """Whether the inertia of mass ``m`` in ``spec`` clearly fits float32 with its inverse
        (else the body may be refused, as documented)."""
        if m == 0.0:
            return True
        sizes = [float(x) for x in spec.sizes()]
        lo, hi = min(sizes), max(sizes)
        return 1e-34 < m * lo * lo and m * hi * hi < 1e34 and m * lo * lo > 1e-34

    def op_create_bodies(self, bad):
        wb = self.wb
        n = self.pick([1, 2, 5, 10, 40, self.rng.randint(1, 60)])
        if self.chance(0.5):
            spec = ShapeSpec("Box", (self.r(0.1, 1), self.r(0.1, 1), self.r(0.1, 1))) if self.chance(0.5) \
                else self.shape_spec(allow_plane=False)
            specs = [spec] * n
            shapes = spec
        else:
            specs = [self.shape_spec(allow_plane=False) for _ in range(n)]
            shapes = specs
        if self.chance(0.5):
            m = self.pick([1.0, 0.0, self.r(0.1, 10)])
            masses_list = [m if self.dynamic_ok(s) else 0.0 for s in specs]
        else:
            masses_list = [self.mass(s) if self.dynamic_ok(s) else 0.0 for s in specs]
            specs = [self.tame_extreme_mass(s, m) for s, m in zip(specs, masses_list)]
            if shapes is not specs:
                shapes = specs
        masses = masses_list[0] if len(set(masses_list)) == 1 else np.array(masses_list)
        static = np.array(masses_list) == 0.0
        grid = np.stack(np.meshgrid(np.arange(5), np.arange(5), np.arange(5), indexing="ij"), -1).reshape(-1, 3)
        base = np.array([self.r(-10, 10), self.r(1, 20), self.r(-10, 10)])
        positions = base + 1.5 * grid[:n].astype(float) if n <= len(grid) else self.np.uniform(-10, 10, (n, 3))
        if self.chance(0.1):
            positions = positions + self.pick([1e17, -1e17, 1e12])
        args = dict(shapes=[ShapeSpec(s.kind, *s.params) for s in specs] if shapes is specs else shapes,
                    masses=masses, positions=positions)
        kinds = dict(masses="mass" if np.ndim(masses) == 0 else f"batch1:{n}", positions=f"batchpos:{n}")
        if self.chance(0.5):
            args["rotations"] = np.array([self.quat() for _ in range(n)])
            kinds["rotations"] = f"quats:{n}"
        if self.chance(0.4):
            args["colors"] = self.color() if self.chance(0.5) else self.np.uniform(0, 1, (n, 3))
            kinds["colors"] = "color"
        if self.chance(0.4):
            args["friction"] = self.r(0, 1) if self.chance(0.5) else self.np.uniform(0, 1, n)
            kinds["friction"] = "friction"
        if self.chance(0.3):
            args["restitution"] = self.r(0, 1) if self.chance(0.5) else self.np.uniform(0, 1, n)
            kinds["restitution"] = "restitution"
        if self.chance(0.4):
            v = self.np.uniform(-3, 3, (n, 3))
            v[static] = 0.0
            args["linear_velocities"] = v
            kinds["linear_velocities"] = f"batchvel:{n}"
        if self.chance(0.3):
            v = self.np.uniform(-3, 3, (n, 3))
            v[static] = 0.0
            args["angular_velocities"] = v
            kinds["angular_velocities"] = f"batchvel:{n}"
        if self.chance(0.2):
            args["collision_group"] = self.pick([wb.DEFAULT_FILTER, wb.DEBRIS_FILTER])
            kinds["collision_group"] = "filter"
        if self.chance(0.2):
            args["collision_mask"] = self.np.integers(-2 ** 31, 2 ** 31, n)
            kinds["collision_mask"] = "filter"
        if self.chance(0.1):  # Warp arrays are taken too
            import warp as wp

            args["positions"] = wp.array(positions, dtype=wp.vec3)
            kinds.pop("positions")
        if "positions" in kinds and not any(isinstance(v, (list, np.ndarray)) for k, v in args.items()
                                            if k != "positions"):
            kinds["positions"] = f"batchposfree:{n}"  # nothing else is per body: the rows are the count
        where = 0
        if self.multi:
            w, u = self.world, self.rng.random()
            if u < 0.3 and (w.default_world is not None or np.all(static)):  # the default world, or shared
                where = w.default_world if w.default_world is not None else wb.SHARED_WORLD
            elif u < 0.65:
                where = wb.SHARED_WORLD if np.all(static) and self.chance(0.2) else self.rng.randrange(w.num_worlds)
                args["worlds"], kinds["worlds"] = where, "world"
            else:
                where = self.np.integers(0, w.num_worlds, n)
                where[static & (self.np.random(n) < 0.3)] = wb.SHARED_WORLD
                args["worlds"] = where
        fits = all(self.inertia_fits(s, m) for s, m in zip(specs, masses_list))
        if "shapes" in kinds or True:
            kinds["shapes"] = "shape"
        if bad and isinstance(args["shapes"], list) and masses_list[-1] > 0 and self.chance(0.2):  # a dynamic plane
            args["shapes"] = args["shapes"][:-1] + [wb.Plane()] if n > 1 else args["shapes"][:0]
            return Op("create_bodies", self._create_bodies, args, expect=REJECT)

        def after(arr):
            if not isinstance(arr, wb.BodyArray) or len(arr) != n:
                raise FuzzFailure("bad result", f"create_bodies returned {arr!r}, expected {n}")
            self.track_new(list(arr), static, where)

        return Op("create_bodies", self._create_bodies, args, kinds, ACCEPT if fits else EITHER, after)

    def _create_bodies(self, shapes, **kw):
        if isinstance(shapes, list):
            shapes = [build(s) for s in shapes]
        return self.world.create_bodies(shapes, **kw)

    def op_destroy_body(self, bad):
        w = self.world
        b = self.one_live()
        if b is None or bad:
            return Op("destroy_body", w.destroy_body, dict(body=self.bad_value("handle", None)), expect=REJECT)

        def after(_):
            if b.is_valid:
                raise FuzzFailure("handles", f"{b!r} still valid after destroy_body")
            self.track_dead([b])

        return Op("destroy_body", w.destroy_body, dict(body=b), after=after)

    def op_destroy_bodies(self, bad):
        wb, w = self.wb, self.world
        chosen = self.some_live(allow_empty=True)
        arg = chosen if self.chance(0.7) else wb.BodyArray(w, [b.index for b in chosen], [b.generation for b in chosen])
        if bad:
            opts = [lambda: self.bad_value("bodies", None)]
            if chosen:
                opts.append(lambda: chosen + [chosen[0]])  # twice
            return Op("destroy_bodies", w.destroy_bodies, dict(bodies=self.pick(opts)()), expect=REJECT)

        def after(_):
            for b in chosen:
                if b.is_valid:
                    raise FuzzFailure("handles", f"{b!r} still valid after destroy_bodies")
            self.track_dead(chosen)

        return Op("destroy_bodies", w.destroy_bodies, dict(bodies=arg), after=after)

    def op_churn(self, bad):
        """Create and destroy bodies between steps (the slot-leak path, with sleeping on)."""
        wb, w = self.wb, self.world
        k = self.rng.randint(1, 8)
        steps = self.pick([0, 1, 1, 2])

        def churn(k, steps_each):
            for _ in range(k):
                b = w.create_body(wb.Sphere(0.2), mass=1.0, position=(self.r(-3, 3), self.r(1, 4), self.r(-3, 3)),
                                  **self.world_kw(False)[0])
                w.destroy_body(b)
                self.dead.append(b)
                self.destroyed_since_step += 1
                self.note_demand()
                for _ in range(steps_each):
                    if w.step(1 / 60):
                        self.destroyed_since_step = 0
            self.dead = self.dead[-MAX_DEAD:]

        return Op("churn", churn, dict(k=k, steps_each=steps))

    def _batch_values(self, field, handles):
        n = len(handles)
        if field == "position":
            v = np.array([self.position() for _ in range(n)]).reshape(n, 3)
        elif field == "rotation":
            v = np.array([self.quat() for _ in range(n)]).reshape(n, 4)
        else:
            v = np.array([self.velocity() for _ in range(n)]).reshape(n, 3)
            for i, b in enumerate(handles):
                if self.static.get((b.index, b.generation), False):
                    v[i] = 0.0
        jointed = self.jointed()
        for i, b in enumerate(handles):
            if (b.index, b.generation) in jointed:
                v[i] = self.tame_value(field, b)
        return v

    def jointed(self):
        """Keys of the bodies in a constraint, which the default profile moves only moderately: a
        joint stretched to 1e18 m, or spun at 1e15 rad/s, needs speeds past MAX_SPEED."""
        if self.extreme:
            return set()
        return {(b.index, b.generation) for c in self.world.constraints for b in (c.body_a, c.body_b)
                if b is not None}

    def tame_value(self, field, b):
        if field == "position":
            return np.asarray(b.position) + self.vec(-2, 2)
        if field == "rotation":
            return self.quat()
        if self.static.get((b.index, b.generation), False):
            return (0.0, 0.0, 0.0)
        return self.vec(-5, 5)

    def sane(self, b):
        """A body a default-profile joint may take: near, slow, modest."""
        if self.extreme:
            return True
        return (np.max(np.abs(b.position)) < 1e6 and np.max(np.abs(b.linear_velocity)) < 1e3
                and np.max(np.abs(b.angular_velocity)) < 1e3 and b.mass < 1e6 and shape_bound(b.shape) <= DYNAMIC_SIZE)

    def op_set_batch(self, bad):
        w = self.world
        field = self.pick(["position", "rotation", "linear_velocity", "angular_velocity"])
        meth = {"position": w.set_positions, "rotation": w.set_rotations, "linear_velocity": w.set_linear_velocities,
                "angular_velocity": w.set_angular_velocities}[field]
        arg, handles = self.bodies_arg()
        values = self._batch_values(field, handles)
        kind = {"position": "batchpos", "rotation": "quats"}.get(field, "batchvel")
        name = meth.__name__
        if bad and field in ("linear_velocity", "angular_velocity") and self.chance(0.2):
            st = [b for b in handles if self.static.get((b.index, b.generation))]
            if st:
                i = handles.index(st[0])
                values[i] = (1.0, 0.0, 0.0)
                return Op(name, meth, dict(bodies=arg, values=values), expect=REJECT)
        if bad and self.chance(0.1):  # swapped arguments
            return Op(name, meth, dict(bodies=values, values=arg), expect=REJECT)

        def after(_):
            if handles and field == "position":
                got = w.get_positions(handles)
                self.expect_close(got, values, name)

        return Op(name, meth, dict(bodies=arg, values=values), dict(bodies="bodies", values=f"{kind}:{len(handles)}"),
                  after=after)

    def op_body_attr(self, bad):
        wb = self.wb
        b = self.one_live()
        if b is None:
            return self.op_step(bad)
        static = self.static.get((b.index, b.generation), False)
        name = self.pick(["position", "rotation", "linear_velocity", "angular_velocity", "color", "friction",
                          "restitution", "linear_damping", "angular_damping", "collision_group", "collision_mask",
                          "activation_state"])
        tame = (b.index, b.generation) in self.jointed()
        value, kind = {
            "position": (self.tame_value("position", b) if tame else self.position(), "pos"),
            "rotation": (self.quat(), "quat"),
            "linear_velocity": (self.tame_value("v", b) if tame else (0.0, 0.0, 0.0) if static else self.velocity(),
                                "vel"),
            "angular_velocity": (self.tame_value("v", b) if tame else (0.0, 0.0, 0.0) if static else
                                 self.velocity(), "vel"),
            "color": (self.color(), "color"), "friction": (self.pick([self.r(0, 1), 0.0, 1e18]), "friction"),
            "restitution": (self.pick([self.r(0, 1), 1.0, 0.0]), "restitution"),
            "linear_damping": (self.pick([self.r(0, 1), 0.0, 1.0]), "damping"),
            "angular_damping": (self.pick([self.r(0, 1), 0.0, 1.0]), "damping"),
            "collision_group": (self.pick([1, 2, 8, -1, 0]), "filter"),
            "collision_mask": (self.pick([1, 2, 8, -1, 0, 2 ** 31 - 1]), "filter"),
            "activation_state": (self.pick(list(wb.ActivationState)), "state"),
        }[name]
        if bad and self.chance(0.25) and self.stale() is not None:
            return Op(f"body.{name} =", lambda body, value: setattr(body, name, value),
                      dict(body=self.stale(), value=value), expect=REJECT)
        if bad and name.endswith("velocity") and static:
            return Op(f"body.{name} =", lambda body, value: setattr(body, name, value),
                      dict(body=b, value=(0.0, 1.0, 0.0)), expect=REJECT)
        return Op(f"body.{name} =", lambda body, value: setattr(body, name, value), dict(body=b, value=value),
                  dict(value=kind))

    def op_body_get(self, bad):
        b = self.one_live()
        if bad or b is None:
            b = self.stale()
            if b is None:
                return self.op_step(False)
            name = self.pick(["position", "mass", "shape", "transform", "inertia", "activation_state"])
            return Op(f"body.{name}", lambda body: getattr(body, name), dict(body=b), expect=REJECT)
        name = self.pick(["position", "rotation", "linear_velocity", "angular_velocity", "interpolated_position",
                          "interpolated_rotation", "transform", "mass", "inertia", "is_static", "shape", "is_sleeping",
                          "sleeping_thresholds", "color", "friction", "restitution", "linear_damping",
                          "collision_group", "collision_mask", "activation_state"])

        def after(v):
            if name in ("position", "linear_velocity", "angular_velocity", "inertia", "interpolated_position"):
                if not np.all(np.isfinite(v)):
                    raise FuzzFailure("non-finite", f"body.{name} = {v}")
                if v.flags.writeable:
                    raise FuzzFailure("bad result", f"body.{name} is writeable")

        return Op(f"body.{name}", lambda body: getattr(body, name), dict(body=b), after=after)

    def op_apply(self, bad):
        w = self.world
        what = self.pick(["apply_impulses", "apply_impulses", "apply_forces", "apply_torques"])
        arg, handles = self.bodies_arg()
        n = len(handles)
        mag = self.pick([1.0, 10.0, 1e3, 1e6])
        vals = self.np.uniform(-mag, mag, (n, 3))
        jointed = self.jointed()
        for i, b in enumerate(handles):
            if (b.index, b.generation) in jointed:
                vals[i] = np.clip(vals[i], -10.0, 10.0)
        args = {"bodies": arg, {"apply_impulses": "impulses", "apply_forces": "forces",
                                "apply_torques": "torques"}[what]: vals}
        kinds = {"bodies": "bodies", list(args)[1]: f"batch3:{n}"}
        if what != "apply_torques" and self.chance(0.6):
            pos = w.get_positions(handles) if n else np.zeros((0, 3))
            # a force at a far point is a torque of 1e18 m × the force, kept up for the whole step
            # (an impulse's is checked and refused past MAX_SPEED): a spin far past the default
            # profile's speeds, as the extreme profile has them
            far = self.chance(0.1) and (what == "apply_impulses" or self.extreme)
            args["points"] = np.clip(pos + (self.np.uniform(-1e18, 1e18, (n, 3)) if far else
                                            self.np.uniform(-1, 1, (n, 3))), -1e18, 1e18)
            kinds["points"] = f"batchpos:{n}"
        vals = self.tame_push(handles, vals, args.get("points"), what)
        dyn = [k for k, b in enumerate(handles) if not b.is_static]
        if what == "apply_impulses" and "points" in args and dyn and self.tame and self.chance(0.25):
            # one impulse that would spin its body far past MAX_SPEED: the whole call is refused
            k = self.pick(dyn)
            args["points"][k] = np.clip(np.asarray(handles[k].position) + (1e18, 0.0, 0.0), -1e18, 1e18)
            vals[k] = (0.0, 100.0 * float(np.max(handles[k].inertia)), 0.0)  # a turn of ~1e20 rad/s
        args[list(args)[1]] = vals
        expect = ACCEPT
        if what == "apply_impulses" and n:
            # refused when the impulse would take a velocity component past MAX_SPEED (README)
            speed = self.speed_after_impulse(handles, vals, args.get("points"))
            expect = REJECT if speed > 1e19 else EITHER if speed > 0.5e18 else ACCEPT
        if bad and "points" in kinds and n and self.chance(0.5):  # item 7: NaN points on sleeping bodies
            p = args["points"].copy()
            p[self.rng.randrange(n)] = self.pick([(math.nan, 0, 0), (0, 1e19, 0), (math.inf, 0, 0)])
            args["points"] = p
            op = Op(what, getattr(w, what), args, expect=REJECT)
            op.bad_arg = "points"
            return op
        return Op(what, getattr(w, what), args, kinds, expect)

    def tame_push(self, handles, vals, points, what):
        """The default profile's speeds (to 1e6): each dynamic body's force, torque or impulse
        scaled down so that over the longest step the fuzz asks for (0.3 s) it changes no speed by
        more than 1e6 (a 1e6 N m torque on a 1 mm box of 10 g spins it at 1e14 rad/s, past what the
        profile promises: the extreme profile keeps them)."""
        if self.extreme or not len(handles):
            return vals
        vals = np.array(vals, dtype=np.float64, copy=True)
        pos = self.world.get_positions(handles)
        span = 1.0 if what.startswith("apply_impulse") else 0.3
        for k, b in enumerate(handles):
            if b.is_static:
                continue
            turning = [float(x) for x in b.inertia if x > 0]  # (a moment of 0 is a locked axis: nothing turns it)
            inertia = min(turning) if turning else math.inf
            if what.startswith("apply_torque"):
                turn = np.linalg.norm(vals[k])
            else:
                lever = np.zeros(3) if points is None else np.asarray(points[k], np.float64) - pos[k]
                turn = np.linalg.norm(np.cross(lever, vals[k]))
            push = max(np.linalg.norm(vals[k]) / b.mass, turn / inertia) * span
            if push > 1e6:
                vals[k] *= 1e6 / push
        return vals

    def speed_after_impulse(self, handles, impulses, points):
        """The largest velocity component the impulses would give (float64, from public getters)."""
        w = self.world
        pos, rot = w.get_positions(handles), w.get_rotations(handles)
        p = pos if points is None else points
        worst = 0.0
        for k, b in enumerate(handles):
            if b.is_static:
                continue
            x, y, z, s = rot[k]
            R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - s * z), 2 * (x * z + s * y)],
                          [2 * (x * y + s * z), 1 - 2 * (x * x + z * z), 2 * (y * z - s * x)],
                          [2 * (x * z - s * y), 2 * (y * z + s * x), 1 - 2 * (x * x + y * y)]])
            with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
                dv = impulses[k] / b.mass
                moments = np.asarray(b.inertia, dtype=np.float64)
                inv = np.where(moments > 0, 1.0 / np.where(moments > 0, moments, 1.0), 0.0)  # 0: a locked axis
                dw = R @ ((R.T @ np.cross(p[k] - pos[k], impulses[k])) * inv)
                v = np.abs(np.concatenate([b.linear_velocity + dv, b.angular_velocity + dw]))
            worst = max(worst, float(np.max(v)) if np.all(np.isfinite(v)) else math.inf)
        return worst

    def op_ignore_pair(self, bad):
        """Body.set_ignore_collision_check on two live bodies (the same one twice: refused), and
        check_collide_with agreeing with it afterwards."""
        a, b = self.one_live(), self.one_live()
        if a is None or b is None:
            return self.op_step(bad)
        ignore = self.chance(0.7)

        def after(_):  # (a pair may still not collide after ignore=False: a joint may disable it)
            if ignore and a.check_collide_with(b):
                raise FuzzFailure("bad result", "check_collide_with is True for a pair set to ignore each other")

        return Op("body.set_ignore_collision_check", a.set_ignore_collision_check, dict(other=b, ignore=ignore),
                  dict(other="handle", ignore="bool"), expect=REJECT if a == b else ACCEPT,
                  after=None if a == b else after)

    def op_body_apply(self, bad):
        b = self.one_live()
        if b is None:
            return self.op_step(bad)
        what = self.pick(["apply_impulse", "apply_force", "apply_torque"])
        args = {"v": self.vec(-10, 10)}  # modest: the batch op makes the large ones
        kinds = {"v": "vec3"}
        if what != "apply_torque" and self.chance(0.5):
            args["point"] = tuple(np.asarray(b.position) + np.array(self.vec(-1, 1)))
            kinds["point"] = "pos"

        args["v"] = tuple(self.tame_push([b], np.array([args["v"]]), None if "point" not in args
                                         else np.array([args["point"]]), what)[0])
        expect = ACCEPT
        if what == "apply_impulse":
            speed = self.speed_after_impulse([b], np.array([args["v"]]),
                                             None if "point" not in args else np.array([args["point"]]))
            expect = EITHER if speed > 0.5e18 else ACCEPT

        def fn(v, point=None):
            if what == "apply_torque":
                return b.apply_torque(v)
            return getattr(b, what)(v, point=point)

        return Op(f"body.{what}", fn, args, kinds, expect)

    def op_activation(self, bad):
        wb, w = self.wb, self.world
        which = self.pick(["activate", "set_activation_states", "set_activation_states", "set_sleeping_thresholds"])
        arg, handles = self.bodies_arg()
        if which == "activate":
            return Op("activate", w.activate, dict(bodies=arg), dict(bodies="bodies"))
        if which == "set_activation_states":
            state = self.pick(list(wb.ActivationState) + [1, 2, 4, wb.ISLAND_SLEEPING, wb.ISLAND_SLEEPING])
            return Op("set_activation_states", w.set_activation_states, dict(bodies=arg, state=state),
                      dict(bodies="bodies", state="state"))
        return Op("set_sleeping_thresholds", w.set_sleeping_thresholds,
                  dict(bodies=arg, linear=self.pick([0.8, 0.0, self.r(0, 5), 1e30]),
                       angular=self.pick([1.0, 0.0, self.r(0, 5)])),
                  dict(bodies="bodies", linear="threshold", angular="threshold"))

    def op_world_settings(self, bad):
        wb, w = self.wb, self.world
        which = self.pick(["gravity", "deactivation_time", "solver_iterations", "sleeping", "debug_mode",
                           "toggle_debug_flag"])
        if which == "gravity":
            g = self.pick([(0.0, -9.81, 0.0), (0.0, 0.0, 0.0), self.vec(-20, 20), (0.0, -1e4, 0.0)])
            return Op("world.gravity =", lambda value: setattr(w, "gravity", value), dict(value=g), dict(value="vec3"))
        if which == "deactivation_time":
            return Op("world.deactivation_time =", lambda value: setattr(w, "deactivation_time", value),
                      dict(value=self.pick([0.0, 0.5, 2.0, 10.0])), dict(value="threshold"))
        if which == "solver_iterations":
            return Op("world.solver_iterations =", lambda value: setattr(w, "solver_iterations", value),
                      dict(value=self.pick([1, 1, 2, 3])), dict(value="substeps"))
        if which == "sleeping":
            return Op("world.sleeping =", lambda value: setattr(w, "sleeping", value), dict(value=self.chance(0.5)))
        flags = [int(f) for f in wb.DebugDrawModes if int(f)]
        if which == "debug_mode":
            mode = 0
            for f in flags:
                if self.chance(0.3):
                    mode |= f
            return Op("set_debug_mode", w.set_debug_mode, dict(mode=mode), dict(mode="debug_mode"))
        return Op("toggle_debug_flag", w.toggle_debug_flag, dict(flag=self.pick(flags)), dict(flag="debug_mode"))

    def op_step(self, bad):
        w = self.world
        ms = self.pick([1, 1, 1, 0, 0, 2, 4, 10])
        dt = self.pick([1 / 60, 1 / 60, 1 / 60, 1 / 240, 1 / 30, 1e-7, 1e-5, 1e-3, 0.1, 0.3, 0.0, 5.0])
        if ms == 0 and dt > 0.3:
            dt = 0.3
        fixed = self.pick([1 / 60] * 6 + [1 / 120, 1 / 30, 1e-3, 0.05])
        if ms > 1 and dt / fixed > 12:
            dt = fixed * self.rng.randint(1, 12)
        if self.world_kind == "pile" and ms > 4:
            ms = 4
        before = (w.step_count, w.time)
        self.baseline_probes()

        def after(n):
            if ms == 0:
                want = 1 if dt > 0 else 0
                if n != want:
                    raise FuzzFailure("bad result", f"step returned {n}, expected {want}")
            elif not 0 <= n <= ms:
                raise FuzzFailure("bad result", f"step returned {n} with max_substeps={ms}")
            if w.step_count != before[0] + n:
                raise FuzzFailure("bad result", f"step_count {w.step_count}, expected {before[0] + n}")
            if not (math.isfinite(w.time) and w.time >= before[1]):
                raise FuzzFailure("bad result", f"time {w.time} after {before[1]}")
            if ms and not (0.0 <= w.local_time < fixed + 1e-9):
                raise FuzzFailure("bad result", f"local_time {w.local_time} with fixed_dt {fixed}")
            self.stats["steps"] += 1
            self.stats["fixed_steps"] += n
            if n:
                self.destroyed_since_step = 0
            self.check_probes(n)

        return Op("step", w.step, dict(dt=dt, max_substeps=ms, fixed_dt=fixed),
                  dict(dt="dt", max_substeps="substeps", fixed_dt="fixed_dt"), after=after)

    def ray_points(self):
        u = self.rng.random()
        if u < 0.4 and self.live:
            b = self.one_live()
            p = np.asarray(b.position)
            if np.max(np.abs(p)) < 1e17:
                d = np.array(self.vec(-1, 1)) * self.pick([3.0, 30.0, 1e6])
                a, z = p + d, p - d
                if np.max(np.abs(a)) <= 1e18 and np.max(np.abs(z)) <= 1e18 and np.linalg.norm(a - z) > 1e-6:
                    return tuple(a), tuple(z)
        if u < 0.55:  # very long: up to the 1e18 m limit
            L = self.pick([1e17, 4.9e17, 5e17 * 0.999])
            d = np.array(self.vec(-1, 1))
            d /= max(np.linalg.norm(d), 1e-9)
            c = np.array(self.vec(-5, 5))
            return tuple(c - d * L), tuple(c + d * L)
        a = np.array(self.vec(-15, 15)) + (0, 10, 0)
        z = np.array(self.vec(-15, 15))
        if np.linalg.norm(a - z) < 1e-6:
            z = z + 1.0
        return tuple(a), tuple(z)

    def ray_filters(self, args, kinds):
        wb = self.wb
        if self.chance(0.3):
            args["collision_group"] = self.pick([wb.DEFAULT_FILTER, wb.ALL_FILTER, wb.STATIC_FILTER])
            kinds["collision_group"] = "filter"
        if self.chance(0.3):
            args["collision_mask"] = self.pick([wb.ALL_FILTER, wb.ALL_FILTER ^ wb.STATIC_FILTER, 0])
            kinds["collision_mask"] = "filter"
        if self.chance(0.2):
            args["exclude_static"] = True
        if self.chance(0.3) and self.live:
            args["exclude"] = self.some_live()
            kinds["exclude"] = "bodies"

    def check_hit(self, hit, name):
        wb = self.wb
        if not isinstance(hit, wb.RayHit):
            raise FuzzFailure("bad result", f"{name} returned {hit!r}")
        if not (0.0 <= hit.fraction <= 1.0):
            raise FuzzFailure("bad result", f"{name}: fraction {hit.fraction}")
        if hit.has_hit:
            if hit.body is None or not hit.body.is_valid:
                raise FuzzFailure("bad result", f"{name}: hit body {hit.body!r} is not live")
            if not (np.all(np.isfinite(hit.point)) and np.all(np.isfinite(hit.normal))):
                raise FuzzFailure("non-finite", f"{name}: point {hit.point} normal {hit.normal}")
            if abs(np.linalg.norm(hit.normal) - 1.0) > 1e-3:
                raise FuzzFailure("bad result", f"{name}: normal {hit.normal} is not unit")

    def op_ray_test(self, bad):
        w = self.world
        a, z = self.ray_points()
        args, kinds = dict(ray_from=a, ray_to=z), dict(ray_from="ray_pt", ray_to="ray_pt")
        self.ray_filters(args, kinds)
        wargs, wkinds = self.ray_world_kw()
        args.update(wargs)
        kinds.update(wkinds)
        if bad and self.chance(0.15):
            args["ray_to"] = args["ray_from"]  # a zero-length single ray is refused
            return Op("ray_test", w.ray_test, args, expect=REJECT)
        if bad and self.chance(0.15):  # longer than MAX_RAY_LENGTH (item 2: > 1.8e19 m hung)
            d = np.array(self.vec())
            d /= max(np.linalg.norm(d), 1e-9)
            args["ray_from"] = tuple(np.asarray(args["ray_to"]) - d * self.pick([1.2e18, 2e19, 1e30]))
            return Op("ray_test", w.ray_test, args, expect=REJECT)
        every = self.chance(0.4)
        a32, z32 = np.float32(args["ray_from"]), np.float32(args["ray_to"])
        degenerate = np.array_equal(a32, z32)  # a far short ray is one point in float32: refused

        def after(res):
            if every:
                if not isinstance(res, list):
                    raise FuzzFailure("bad result", f"ray_test_all returned {res!r}")
                for h in res:
                    self.check_hit(h, "ray_test_all")
                    if not h.has_hit:
                        raise FuzzFailure("bad result", "ray_test_all returned a miss")
                fr = [h.fraction for h in res]
                if fr != sorted(fr):
                    raise FuzzFailure("bad result", f"ray_test_all not sorted: {fr}")
            else:
                self.check_hit(res, "ray_test")
            hits = [h for h in (res if every else [res]) if h.has_hit]
            self.check_hit_worlds([h.body.index for h in hits], args.get("world", -1), "ray_test")

        return Op("ray_test_all" if every else "ray_test", w.ray_test_all if every else w.ray_test, args, kinds,
                  after=after, expect=EITHER if degenerate else ACCEPT)

    def op_ray_batch(self, bad):
        w = self.world
        n = self.pick([1, 4, 32, 200, 0])
        pairs = [self.ray_points() for _ in range(min(n, 8))]
        o = np.array([p[0] for p in pairs] * (n // max(len(pairs), 1) + 1))[:n].reshape(n, 3)
        e = np.array([p[1] for p in pairs] * (n // max(len(pairs), 1) + 1))[:n].reshape(n, 3)
        if n and self.chance(0.2):
            e[0] = o[0]  # a zero-length ray in a batch hits nothing
        every = self.chance(0.5)
        args, kinds = dict(origins=o, ends=e), dict(origins=f"batchpos:{n}", ends=f"batchpos:{n}")
        if every:
            args["max_hits"] = self.pick([1, 2, 4, 16])
            kinds["max_hits"] = "max_hits"
        self.ray_filters(args, kinds)
        wargs, wkinds = self.ray_world_kw(n)
        args.update(wargs)
        kinds.update(wkinds)
        if bad and n and self.chance(0.3):  # one segment too long (item 2: > 1e18 m)
            o, e = o.copy(), e.copy()
            o[-1], e[-1] = (-7e17, 0.0, 0.0), (7e17, 0.0, 1.0)
            args.update(origins=o, ends=e)
            return Op("ray_cast_batch_all" if every else "ray_cast_batch",
                      w.ray_cast_batch_all if every else w.ray_cast_batch, args, expect=REJECT)
        if self.chance(0.1):
            import warp as wp

            args["origins"] = wp.array(o, dtype=wp.vec3)
            kinds.pop("origins")

        def after(res):
            cap = w.capacity
            body = np.asarray(res.body)
            frac = np.asarray(res.fraction)
            if len(body) != n:
                raise FuzzFailure("bad result", f"{n} rays, {len(body)} results")
            ok = (body >= -1) & (body < cap)
            if not np.all(ok):
                raise FuzzFailure("bad result", f"body slots out of range: {body[~ok][:4]}")
            hit_slots = body[body >= 0]
            alive = w.bodies_storage.alive
            if hit_slots.size and not np.all(alive[hit_slots]):
                raise FuzzFailure("bad result", f"rays hit dead slots {hit_slots[~alive[hit_slots]][:4]}")
            self.check_hit_worlds(body, args.get("worlds", -1), "ray_cast_batch")
            f = frac[body >= 0]
            if f.size and not (np.all(f >= 0) and np.all(f <= 1)):
                raise FuzzFailure("bad result", f"fractions outside [0, 1]: {f[(f < 0) | (f > 1)][:4]}")
            pts = np.asarray(res.point)[body >= 0]
            nrm = np.asarray(res.normal)[body >= 0]
            if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(nrm))):
                raise FuzzFailure("non-finite", "ray batch hit points or normals")
            if every:
                cnt = np.asarray(res.count)
                if np.any(cnt > args["max_hits"]) or np.any(np.asarray(res.overflow) < 0):
                    raise FuzzFailure("bad result", "ray_cast_batch_all count or overflow")
                for i in range(n):
                    fr = frac[i, : cnt[i]]
                    if np.any(np.diff(fr) < 0):
                        raise FuzzFailure("bad result", f"ray {i}: hits not sorted {fr}")
            elif f.size:
                un = np.abs(np.linalg.norm(nrm, axis=1) - 1.0)
                if np.any(un > 1e-3):
                    raise FuzzFailure("bad result", "ray batch normals not unit")

        return Op("ray_cast_batch_all" if every else "ray_cast_batch",
                  w.ray_cast_batch_all if every else w.ray_cast_batch, args, kinds, after=after)

    def make_constraint(self, a, b):
        wb = self.wb
        kind = self.pick(["PointToPoint", "Hinge", "Slider", "Fixed", "Generic", "Generic"])
        p = self.vec(-0.5, 0.5)
        if kind == "PointToPoint":
            return wb.PointToPointConstraint(a, p, b, self.vec(-0.5, 0.5) if b is not None and self.chance(0.5) else None)
        if kind == "Hinge":
            ax = np.array(self.vec())
            ax = tuple(ax / max(np.linalg.norm(ax), 1e-9)) if np.linalg.norm(ax) > 1e-3 else (0.0, 0.0, 1.0)
            lo = self.r(-3, 0)
            return wb.HingeConstraint(a, p, ax, b, lower=lo, upper=self.pick([self.r(0, 3), lo - 1, lo]))
        if kind == "Slider":
            return wb.SliderConstraint(a, None, b, None, lower=self.r(-1, 0), upper=self.pick([self.r(0, 1), -2.0]))
        if kind == "Fixed":
            return wb.FixedConstraint(a, b)
        fa = wb.Transform(self.vec(-0.5, 0.5), self.quat())
        fb = None if self.chance(0.5) else wb.Transform(self.vec(-1, 1) if b is not None else
                                                         tuple(np.asarray(a.position) + self.vec(-1, 1)), self.quat())
        c = wb.Generic6DofConstraint(a, fa, b, fb)
        for axis in range(6):
            u = self.rng.random()
            lim = 1.0 if axis < 3 else math.pi
            if u < 0.3:
                c.set_limit(axis, 1.0, -1.0)  # free
            elif u < 0.6:
                lo = self.r(-lim, 0)
                c.set_limit(axis, lo, self.r(0, lim))
        if self.chance(0.5):
            c.set_param(wb.STOP_CFM, self.pick([0.0, 0.01, 1.0]), self.pick([None, 0, 4]))
        if self.chance(0.5):
            c.set_param(wb.STOP_ERP, self.pick([0.2, 0.8, 1.0, 0.01]), self.pick([None, 1, 5]))
        if self.chance(0.3):
            c.max_force = self.pick([10.0, 1e6, math.inf])
        return c

    def op_add_constraint(self, bad):
        wb, w = self.wb, self.world
        dyn = [b for b in self.some_live(4, dynamic_only=True) if self.sane(b)][:2]
        if not dyn:
            return self.op_create_body(bad)
        a = dyn[0]
        u = self.rng.random()
        b = dyn[1] if len(dyn) > 1 and u < 0.6 else (self.one_live() if u < 0.7 else None)
        if b is not None and self.tame and (
                np.linalg.norm(np.asarray(a.position) - np.asarray(b.position)) > JOINT_SPAN):
            b = None  # a joint of 1e16 m turning at 1e13 rad/s needs speeds past MAX_SPEED (--profile extreme)
        if b is not None and (b == a or not self.sane(b)):
            b = None
        if b is not None and self.multi and self.owners().get((b.index, b.generation)) not in (
                self.owners().get((a.index, a.generation)), wb.SHARED_WORLD):
            b = None  # (a joint keeps to one world: the "cross" variant below)
        disable = self.chance(0.5)
        if bad:
            variant = self.pick(["stale", "foreign", "same", "twice", "not", "destroyed"] + ["cross"] * 2 * self.multi)
            if variant == "cross":  # a body of another world
                own = self.owners()
                other = [x for x in self.some_live(20, dynamic_only=True)
                         if own.get((x.index, x.generation)) != own.get((a.index, a.generation))]
                if other:
                    return Op("add_constraint", lambda body_a, body_b: w.add_constraint(self.make_constraint(body_a, body_b)),
                              dict(body_a=a, body_b=other[0]), expect=REJECT)
            if variant == "stale" and self.stale() is not None:
                return Op("add_constraint", lambda body_a, body_b: w.add_constraint(self.make_constraint(body_a, body_b)),
                          dict(body_a=a, body_b=self.stale()), expect=REJECT)
            if variant == "foreign":
                return Op("add_constraint", lambda body_a, body_b: w.add_constraint(self.make_constraint(body_a, body_b)),
                          dict(body_a=a, body_b=self.pick(self.foreign)), expect=REJECT)
            if variant == "same":
                return Op("add_constraint", lambda body_a, body_b: w.add_constraint(wb.FixedConstraint(body_a, body_b)),
                          dict(body_a=a, body_b=a), expect=REJECT)
            if variant == "twice" and w.constraints:
                return Op("add_constraint", w.add_constraint, dict(constraint=self.pick(w.constraints)), expect=REJECT)
            if variant == "destroyed" and self.pending:
                c = self.pending.pop(0)
                ok = all(x is None or x.is_valid for x in (c.body_a, c.body_b)) and not c.is_added
                return Op("add_constraint", w.add_constraint, dict(constraint=c), expect=EITHER if ok else REJECT,
                          after=lambda _: None)
            return Op("add_constraint", w.add_constraint, dict(constraint=self.pick(["joint", None, 5, a])),
                      expect=REJECT)
        if self.chance(0.15):  # make one now, add it later (its body may be gone by then)
            def make(body_a, body_b):
                self.pending = (self.pending + [self.make_constraint(body_a, body_b)])[-8:]
            return Op("make_constraint", make, dict(body_a=a, body_b=b))

        def add(body_a, body_b, disable_collisions_between_linked_bodies):
            cs = [self.make_constraint(body_a, body_b)]
            if self.chance(0.2):
                cs.append(self.make_constraint(body_a, None))
                w.add_constraints(cs, disable_collisions_between_linked_bodies)
                return cs
            return [w.add_constraint(cs[0], disable_collisions_between_linked_bodies)]

        def after(cs):
            if not cs:  # the build-time variant
                return
            for c in cs:
                if not c.is_added or c not in w.constraints:
                    raise FuzzFailure("bad result", f"{c!r} not added")

        return Op("add_constraint", add, dict(body_a=a, body_b=b, disable_collisions_between_linked_bodies=disable),
                  after=after)

    def op_remove_constraint(self, bad):
        wb, w = self.wb, self.world
        cs = w.constraints
        if bad or not cs:
            other = wb.FixedConstraint(self.foreign[0])
            return Op("remove_constraint", w.remove_constraint,
                      dict(constraint=self.pick([other, "joint", None] + self.pending[:1])), expect=REJECT)
        c = self.pick(cs)

        def after(_):
            if c.is_added or c in w.constraints:
                raise FuzzFailure("bad result", "constraint still added after remove_constraint")

        return Op("remove_constraint", w.remove_constraint, dict(constraint=c), after=after)

    def op_constraint_edit(self, bad):
        wb, w = self.wb, self.world
        cs = w.constraints + self.pending
        if not cs:
            return self.op_add_constraint(bad)
        c = self.pick(cs)
        which = self.pick(["set_limit", "set_linear_limits", "set_angular_limits", "set_param", "set_frequency",
                           "max_force", "frame_b", "frame_a", "get_param", "set_motor", "set_servo", "set_drive"])
        if which in ("set_motor", "set_servo", "set_drive"):
            return self._motor_op(c, which)
        if which == "set_limit":
            axis = self.rng.randrange(6)
            lim = 2.0 if axis < 3 else math.pi
            lo, hi = self.r(-lim, lim), self.r(-lim, lim)
            if bad and axis >= 3 and self.chance(0.3):  # an angular limit past ±π, in order
                lo, hi = self.pick([(-4.0, 0.5), (-0.5, 4.0), (-4.0, 4.0)])
                return Op("c.set_limit", c.set_limit, dict(axis=axis, lower=lo, upper=hi), expect=REJECT)
            return Op("c.set_limit", c.set_limit, dict(axis=axis, lower=lo, upper=hi),
                      dict(axis="axis", lower="angular_limit" if axis >= 3 else "limit",
                           upper="angular_limit" if axis >= 3 else "limit"))
        if which == "set_linear_limits":
            lo = self.vec(-1, 1)
            return Op("c.set_linear_limits", c.set_linear_limits, dict(lower=lo, upper=self.vec(-1, 1)),
                      dict(lower="vec3", upper="vec3"))
        if which == "set_angular_limits":
            lo = self.vec(-3, 3)
            op = Op("c.set_angular_limits", c.set_angular_limits, dict(lower=lo, upper=self.vec(-3, 3)),
                    dict(lower="vec3", upper="vec3"))
            if bad and self.chance(0.3):
                op.args["upper"] = (4.0, 0.0, 0.0)
                op.expect, op.kinds = REJECT, {}
            return op
        if which == "set_param":
            param = self.pick([wb.STOP_CFM, wb.STOP_ERP, wb.CFM, wb.ERP])
            erp = param in (wb.STOP_ERP, wb.ERP)
            v = self.r(0.01, 1) if erp else self.pick([0.0, 0.1, 10.0])
            return Op("c.set_param", c.set_param, dict(param=param, value=v, axis=self.pick([None, -1, 0, 3, 5])),
                      dict(param="param", value="erp" if erp else "cfm", axis="param_axis"))
        if which == "set_frequency":
            return Op("c.set_frequency", c.set_frequency,
                      dict(axis=self.pick([0, 2, 3, 5, None]), hertz=self.pick([1.0, 5.0, 30.0]),
                           damping_ratio=self.pick([0.0, 0.7, 1.0]), dt=self.pick([1 / 60, 1e-3])),
                      dict(axis="param_axis", hertz="positive", dt="positive"))
        if which == "max_force":
            return Op("c.max_force =", lambda value: setattr(c, "max_force", value),
                      dict(value=self.pick([1.0, 1e3, math.inf])), dict(value="positive"))
        if which == "get_param":
            return Op("c.get_param", c.get_param, dict(param=self.pick([wb.STOP_CFM, wb.STOP_ERP]),
                                                       axis=self.rng.randrange(6)), dict(param="param", axis="axis"))
        frame = getattr(c, which)
        return Op(f"c.{which}.origin =", lambda value: setattr(frame, "origin", value), dict(value=self.vec(-2, 2)),
                  dict(value="vec3"))

    def _motor_op(self, c, which):
        """A motor, a servo or a drive on a random axis: refused on a locked axis, a motor where a
        drive is and a drive where a motor is, a servo without a motor."""
        axis = self.rng.randrange(6)
        locked = c.lower_limits[axis] == c.upper_limits[axis]
        if which == "set_motor":
            expect = REJECT if locked or c.drive(axis) is not None else ACCEPT
            return Op("c.set_motor", c.set_motor, dict(axis=axis, target_velocity=self.r(-20, 20),
                                                       max_force=self.pick([0.0, 5.0, 1e3, math.inf])),
                      dict(axis="axis", target_velocity="motor_speed", max_force="non_negative"), expect=expect)
        if which == "set_servo":
            expect = ACCEPT if c.motor_enabled[axis] else REJECT
            return Op("c.set_servo", lambda axis, target: (c.set_servo(axis), c.set_servo_target(axis, target)),
                      dict(axis=axis, target=self.r(-3, 3) if axis >= 3 else self.r(-1, 1)), {"axis": "axis"},
                      expect=expect)
        expect = REJECT if locked or c.motor_enabled[axis] else ACCEPT
        return Op("c.set_drive", c.set_drive, dict(axis=axis, stiffness=self.pick([0.0, 10.0, 1e4]),
                                                   damping=self.pick([0.0, 1.0, 100.0]),
                                                   target_position=self.r(-1, 1), target_velocity=self.r(-5, 5),
                                                   max_force=self.pick([10.0, math.inf]),
                                                   acceleration=self.chance(0.5)),
                  dict(axis="axis", stiffness="non_negative", damping="non_negative", target_velocity="motor_speed",
                       max_force="non_negative"), expect=expect)

    def op_picker(self, bad):
        wb, w = self.wb, self.world
        cam, pk = self.camera, self.picker
        which = self.pick(["pick", "pick", "drag", "drag", "release", "camera", "max_force", "new"])
        if which == "pick":
            b = self.one_live(dynamic_only=True)
            if b is not None and self.chance(0.7):
                x, y = cam.project(b.position)
                x, y = (float(x), float(y)) if np.isfinite(x) and np.isfinite(y) else (cam.width / 2, cam.height / 2)
            else:
                x, y = self.r(0, cam.width), self.r(0, cam.height)

            def after(body):
                if body is not None:
                    if not pk.is_holding or pk.body != body or not body.is_valid:
                        raise FuzzFailure("bad result", f"picked {body!r} but holding={pk.is_holding}")
                    self.check_hit_worlds([body.index], -1 if pk.world_index is None else pk.world_index, "picker.pick")
                    if body.activation_state != wb.DISABLE_DEACTIVATION:
                        raise FuzzFailure("bad result", f"held body is {body.activation_state}")

            return Op("picker.pick", pk.pick, dict(x=x, y=y), dict(x="pixel", y="pixel"), after=after,
                      expect=self.ray_expect(cam, x, y))
        if which == "drag":
            return Op("picker.drag", pk.drag, dict(x=self.r(-50, cam.width + 50), y=self.r(-50, cam.height + 50)),
                      dict(x="pixel", y="pixel"))
        if which == "release":
            def after(_):
                if pk.is_holding:
                    raise FuzzFailure("bad result", "still holding after release")
            return Op("picker.release", pk.release, after=after)
        if which == "max_force":
            return Op("picker.max_force =", lambda value: setattr(pk, "max_force", value),
                      dict(value=self.pick([10.0, 1e4, math.inf])), dict(value="positive"))
        if which == "camera":
            if self.chance(0.5):
                return Op("camera.orbit", cam.orbit, dict(yaw=self.r(-90, 90), pitch=self.r(-30, 30)),
                          dict(yaw="pixel", pitch="pixel"))
            return Op("camera.zoom", cam.zoom, dict(factor=self.r(0.5, 2)), dict(factor="positive"))

        def new(lock_angular, max_force):
            self.picker.release()
            self.camera = self.random_camera()
            self.picker = self.new_picker(self.camera, lock_angular=lock_angular, max_force=max_force)

        if bad:
            return Op("wb.Picker", lambda camera: wb.Picker(w, camera), dict(camera=self.bad_value("camera", None)),
                      expect=REJECT)
        return Op("new picker", new, dict(lock_angular=self.chance(0.7), max_force=self.pick([None, None, 50.0])))

    def op_shoot_destroy(self, bad):
        wb, w, cam = self.wb, self.world, self.camera
        x, y = self.r(0, cam.width), self.r(0, cam.height)
        if self.chance(0.6):
            args = dict(camera=cam, x=x, y=y, speed=self.pick([40.0, 0.0, 5.0, 1e3]),
                        half_extents=self.pick([(0.5, 0.5, 0.5), (0.1, 0.2, 0.3)]), mass=self.pick([1.0, 0.1, 50.0]),
                        color=self.color())
            wargs, wkinds = self.ray_world_kw()  # (the box's world: None takes default_world, as create_body)
            args.update(wargs)
            wkinds = {k: "world" for k in wkinds}

            def after(body):
                if not isinstance(body, wb.Body) or not body.is_valid:
                    raise FuzzFailure("bad result", f"shoot_box returned {body!r}")
                self.track_new([body], [False], args.get("world", 0))

            return Op("shoot_box", w.shoot_box, args,
                      dict(camera="camera", x="pixel", y="pixel", speed="threshold", half_extents="pos",
                           mass="positive", color="color", **wkinds), after=after)
        before = {k: b for k, b in self.live.items()}
        wargs, wkinds = self.ray_world_kw()

        def after(gone):
            if gone not in (True, False):
                raise FuzzFailure("bad result", f"destroy_at returned {gone!r}")
            now = {(b.index, b.generation) for b in w.bodies}
            lost = [b for k, b in before.items() if k not in now]
            if len(lost) != int(gone) or any(self.static.get((b.index, b.generation)) for b in lost):
                raise FuzzFailure("bad result", f"destroy_at returned {gone}, destroyed {lost}")
            for b in lost if self.multi else ():
                if self.owners().get((b.index, b.generation)) != wargs["world"]:
                    raise FuzzFailure("worlds", f"destroy_at(world={wargs['world']}) destroyed {b!r} of world "
                                                f"{self.owners().get((b.index, b.generation))}")
            self.track_dead(lost)

        return Op("destroy_at", w.destroy_at, dict(camera=cam, x=x, y=y, **wargs),
                  dict(camera="camera", x="pixel", y="pixel", **wkinds), after=after, expect=self.ray_expect(cam, x, y))

    def ray_expect(self, cam, x, y):
        """A far camera's picking ray may be one point in float32 (a single ray test refuses it)."""
        a, b = cam.picking_ray(x, y)
        return EITHER if np.array_equal(a.astype(np.float32), b.astype(np.float32)) else ACCEPT

    def op_render(self, bad):
        wb, w = self.wb, self.world
        wd, ht = self.rng.randrange(4, 48), self.rng.randrange(4, 40)
        args = dict(world=w, camera=self.camera, width=wd, height=ht, return_ids=self.chance(0.5),
                    interpolated=self.chance(0.3), smooth_shading=self.chance(0.7))
        kinds = dict(camera="camera", width="pixels", height="pixels", interpolated="bool", smooth_shading="bool")
        if self.chance(0.5):
            args["debug_mode"] = self.pick([0, int(wb.DBG_DRAW_WIREFRAME), int(wb.DBG_DRAW_AABB | wb.DBG_DRAW_FRAMES),
                                            int(wb.DBG_DRAW_CONSTRAINTS | wb.DBG_DRAW_CONSTRAINT_LIMITS)])
            kinds["debug_mode"] = "debug_mode"
        if self.chance(0.2):
            args["ambient"] = self.r(0, 1)
            kinds["ambient"] = "unit"
        if self.chance(0.2):
            args["light_direction"] = self.vec()
            kinds["light_direction"] = "nonzero_vec"
        if self.multi and self.chance(0.6):  # one world and the shared bodies (else every world)
            args["world_index"], kinds["world_index"] = self.rng.randrange(w.num_worlds), "world_index"

        def after(res):
            img = res[0] if args["return_ids"] else res
            if img.shape != (ht, wd, 4) or img.dtype != np.uint8:
                raise FuzzFailure("bad result", f"image {img.shape} {img.dtype}, asked {ht}x{wd}")
            if args["return_ids"]:
                ids = res[1]
                if ids.shape != (ht, wd) or np.any(ids < -1) or np.any(ids >= w.capacity):
                    raise FuzzFailure("bad result", "render ids out of range")
                drawn = ids[ids >= 0]
                if drawn.size and not np.all(w.bodies_storage.alive[drawn]):
                    raise FuzzFailure("bad result", "render drew a dead slot")
                if "world_index" in args:
                    self.check_hit_worlds(np.unique(drawn), args["world_index"], "render(world_index=)")

        return Op("render", lambda **a: wb.render(**a), args, kinds, after=after)

    def op_debug_lines(self, bad):
        wb, w = self.wb, self.world
        flags = 0
        for f in wb.DebugDrawModes:
            if int(f) and self.chance(0.4):
                flags |= int(f)
        if self.chance(0.3):
            class Drawer(wb.DebugDrawer):
                def __init__(self):
                    self.n = 0

                def draw_line(self, from_, to, color):
                    self.n += 1

            def draw(flags):
                old = w.get_debug_mode()
                w.set_debug_mode(flags)  # refused first, before the drawer is set
                d = Drawer()
                w.set_debug_drawer(d)
                n = w.debug_draw_world()
                w.set_debug_mode(old)
                w.set_debug_drawer(None)
                if n != d.n:
                    raise FuzzFailure("bad result", f"debug_draw_world returned {n}, drew {d.n}")
                return n

            return Op("debug_draw_world", draw, dict(flags=flags), dict(flags="debug_mode"))

        def after(res):
            s, e, c = res
            if not (s.shape == e.shape == c.shape and s.ndim == 2 and s.shape[1] == 3):
                raise FuzzFailure("bad result", f"debug_lines shapes {s.shape} {e.shape} {c.shape}")
            if not (np.all(np.isfinite(s)) and np.all(np.isfinite(e))):
                raise FuzzFailure("non-finite", "debug_lines")

        args, kinds = dict(flags=flags if self.chance(0.8) else None), dict(flags="debug_mode")
        if self.multi and self.chance(0.5):
            args["world_index"], kinds["world_index"] = self.rng.randrange(w.num_worlds), "world_index"
        return Op("debug_lines", w.debug_lines, args, kinds, after=after)

    def op_contacts(self, bad):
        w = self.world

        def after(c):
            if len(c):
                slots = np.concatenate([c.body_a, c.body_b])
                if np.any(slots < 0) or np.any(slots >= w.capacity):
                    raise FuzzFailure("bad result", "contact slots out of range")
                for name in ("position", "normal", "separation", "normal_impulse"):
                    if not np.all(np.isfinite(getattr(c, name))):
                        raise FuzzFailure("non-finite", f"contacts().{name}")
                self.check_contact_worlds(c)

        return Op("contacts", w.contacts, after=after)

    def op_getters(self, bad):
        w = self.world
        name = self.pick(["get_positions", "get_rotations", "get_linear_velocities", "get_angular_velocities",
                          "get_interpolated_positions", "get_interpolated_rotations", "get_activation_states"])
        arg, handles = self.bodies_arg()

        def after(v):
            if len(v) != len(handles):
                raise FuzzFailure("bad result", f"{name}: {len(v)} rows for {len(handles)} bodies")
            if not np.all(np.isfinite(v)):
                raise FuzzFailure("non-finite", name)

        return Op(name, getattr(w, name), dict(bodies=arg), dict(bodies="bodies"), after=after)

    def op_handle(self, bad):
        w = self.world
        cap = w.capacity
        if bad:  # a slot that is no slot
            return Op("world.handle", w.handle, dict(slot=self.pick([-1, cap, cap + 1000, 2 ** 70, 1.5, "x", None, math.nan])), expect=REJECT)
        slot = self.rng.randrange(cap)
        alive = bool(w.bodies_storage.alive[slot])

        def after(b):
            if (b.index, b.generation) not in self.live:
                raise FuzzFailure("handles", f"world.handle({slot}) = {b!r}, not a live handle the fuzz holds")

        return Op("world.handle", w.handle, dict(slot=slot), expect=ACCEPT if alive else REJECT, after=after)

    def op_snapshot(self, bad):
        w = self.world
        which = self.pick(["save_state", "save_state", "restore_state", "restore_state", "save", "restore_file",
                           "load_world"])
        if which == "save_state" and not bad:
            def after(s):
                self.snapshots = (self.snapshots + [(s, dict(self.live), dict(self.static), w.state_hash(),
                                                     w.body_count, copy.copy(self.picker), self.world_record())])[-4:]
                if s.body_count != w.body_count:
                    raise FuzzFailure("bad result", f"snapshot body_count {s.body_count} != {w.body_count}")
            return Op("save_state", w.save_state, after=after)
        if which == "save" and not bad:
            self.file_no += 1
            path = os.path.join(self.tmp, f"state{self.file_no}.npz")

            def after(_):
                self.files = (self.files + [(path, dict(self.live), dict(self.static), w.state_hash(),
                                             w.body_count)])[-3:]
            return Op("world.save", w.save, dict(path=path), after=after)
        if which == "restore_state" and self.snapshots and not bad:
            snap, live, static, h, count, picker, _ = self.pick(self.snapshots)

            def after(_):
                self.sync_from_world(live)
                self.static = dict(static)
                if w.state_hash() != h or w.body_count != count:
                    raise FuzzFailure("restore", f"hash {w.state_hash()} != {h} or count {w.body_count} != {count}")
                self.picker = copy.copy(picker)  # the README: copy a Picker along with the snapshot
                self.camera = self.picker.camera
                self.probes = {k: None for k in self.probes if k in self.live}
                self.forces_pending = True  # the snapshot's pending forces and torques act in the next step
            return Op("restore_state", w.restore_state, dict(snapshot=snap), after=after)
        if which == "restore_file" and self.files and not bad:
            path, live, static, h, count = self.pick(self.files)

            def after(_):
                self.sync_from_world(live)
                self.static = dict(static)
                if w.state_hash() != h or w.body_count != count:
                    raise FuzzFailure("restore", f"file: hash {w.state_hash()} != {h} or count {w.body_count}")
                self.picker = self.new_picker(self.camera)  # a file makes new constraints: the old picker's is gone
                self.probes = {k: None for k in self.probes if k in self.live}
                self.forces_pending = True
            return Op("restore_state(file)", w.restore_state, dict(snapshot=path), after=after)
        if which == "load_world" and self.files and not bad:
            path, live, static, h, count = self.pick(self.files)
            switch = self.chance(0.5)

            def after(nw):
                if nw.state_hash() != h or nw.body_count != count:
                    raise FuzzFailure("restore", f"load_world: hash {nw.state_hash()} != {h}")
                if switch:
                    self.picker.release()
                    self.adopt(nw)
            return Op("load_world", self.wb.load_world, dict(path=path), after=after)
        if which in ("load_world",):
            path = self.bad_value("world_file", None)
            return Op("load_world", self.wb.load_world, dict(path=path), expect=self.garbage_expect())
        if bad or which != "save":
            snap = self.bad_value("snapshot", None)
            return Op("restore_state", w.restore_state, dict(snapshot=snap), after=self.after_garbage_restore(snap),
                      expect=self.garbage_expect() if isinstance(snap, str) else REJECT)
        return self.op_step(False)

    def op_usd(self, bad):
        wb, w = self.wb, self.world
        self.file_no += 1
        path = os.path.join(self.tmp, f"run{self.file_no}" + self.pick([".usda", ".usdc", ".usd"]))
        if bad:
            if self.chance(0.5):
                return Op("load_usd", wb.load_usd, dict(path=self.bad_value("usd_file", None)), expect=REJECT)
            args = dict(world=w, path=path, fps=60.0)
            op = Op("UsdRecorder", lambda **a: wb.UsdRecorder(**a).save(), args, dict(path="usd_path", fps="fps"))
            return op
        switch = self.chance(0.3)

        index = {"world_index": self.rng.randrange(w.num_worlds)} if self.multi else {}

        def roundtrip(world, path, up_axis):  # the world itself is only read (a stage holds one world)
            rec = wb.UsdRecorder(world, path, fps=60.0, up_axis=up_axis, **index)
            rec.record()
            rec.save()
            nw, bodies = wb.load_usd(path)
            count = len(world.bodies_in_world(index["world_index"], with_shared=True)) if index else world.body_count
            return count, nw, bodies

        # limits of the format, not refusals of bad input: a body moved past ±MAX_LENGTH by the
        # simulation is refused by the loader; a far plane's 200 m quad degenerates in float32
        odd = w.body_count and (np.max(np.abs(w.get_positions())) > 1e18 or any(
            isinstance(b.shape, wb.Plane) and (abs(b.shape.offset) > 1e6 or np.max(np.abs(b.position)) > 1e6)
            for b in w.bodies))

        def after(res):
            count, nw, bodies = res
            if nw.body_count != count or len(bodies) != count:
                raise FuzzFailure("usd", f"exported {count} bodies, loaded {nw.body_count} ({len(bodies)} paths)")
            if switch:
                self.picker.release()
                self.adopt(nw)

        return Op("usd roundtrip", roundtrip, dict(world=w, path=path, up_axis=self.pick(["Y", "Z"])), after=after,
                  expect=EITHER if odd else ACCEPT)

    def op_spin_probe(self, bad):
        """An isolated body spinning fast (item 4): its rotational energy and |L| must not grow."""
        wb, w = self.wb, self.world
        k = len(self.probes) + self.rng.randrange(1000)
        pos = (PROBE_REGION + 50.0 * (k % 20), PROBE_REGION + 50.0 * (k // 20 % 20), PROBE_REGION + 50.0 * (k // 400))
        he = (self.r(0.1, 1), self.r(0.1, 1), self.r(0.1, 1))
        spin = np.array(self.vec(-1, 1)) * self.pick([10.0, 100.0, 1e3, 1e4])
        shape = self.pick([ShapeSpec("Box", he), ShapeSpec("Cylinder", he[0], he[1]), ShapeSpec("Capsule", he[0], he[1])])
        wkw, where = self.world_kw(False)

        def make(shape, position, angular_velocity):
            b = w.create_body(shape, mass=self.r(0.5, 5), position=position, rotation=self.quat(),
                              angular_velocity=angular_velocity, **wkw)
            b.angular_damping = 0.0
            b.activation_state = wb.DISABLE_DEACTIVATION
            return b

        def after(b):
            self.track_new([b], [False], where)
            self.probes[(b.index, b.generation)] = None

        return Op("spin_probe", make, dict(shape=shape, position=pos, angular_velocity=tuple(spin)), after=after)

    def op_worlds(self, bad):
        """The many-worlds API (the worlds profile's op): default_world and in_world, bodies_in_world
        and bodies_by_world, reset_worlds from a snapshot, render_worlds, and that a world's
        trajectory does not depend on the other worlds (``independence``)."""
        wb, w = self.wb, self.world
        if not self.multi:  # a loaded USD stage or file of one world
            return self.op_getters(bad)
        nw, shared = w.num_worlds, wb.SHARED_WORLD
        which = self.pick(["default_world", "in_world", "bodies_in_world", "bodies_by_world", "reset_worlds",
                           "reset_worlds", "independence", "independence", "independence", "render_worlds"])
        if which == "default_world":
            k = self.pick([None, self.rng.randrange(nw)])
            if bad:
                return Op("set_default_world", w.set_default_world, dict(index=self.bad_value("world_index", None)),
                          expect=REJECT)

            def after(_):
                if w.default_world != k:
                    raise FuzzFailure("bad result", f"default_world is {w.default_world}, set {k}")
            return Op("set_default_world", w.set_default_world, dict(index=k), after=after)
        if which == "in_world":
            k, m, before = self.rng.randrange(nw), self.rng.randint(1, 4), w.default_world
            pos = [(self.r(-5, 5), self.r(1, 6), self.r(-5, 5)) for _ in range(m)]
            wall = self.chance(0.3)

            def make(index):
                with w.in_world(index):  # bodies made without world= join it, statics too
                    made = [w.create_body(wb.Box((0.3, 0.3, 0.3)), mass=1.0, position=p) for p in pos]
                    if wall:
                        made.append(w.create_body(wb.Box((2.0, 0.2, 2.0)), mass=0.0, position=(0.0, -0.2, 0.0)))
                return made

            def after(made):
                self.track_new(made, [False] * m + [True] * wall, index)
                if w.default_world != before:
                    raise FuzzFailure("bad result", f"in_world left default_world {w.default_world}, was {before}")
            index = self.bad_value("world_index", None) if bad else k
            return Op("in_world", make, dict(index=index), expect=REJECT if bad else ACCEPT, after=None if bad else after)
        if which == "bodies_in_world":
            k, dyn, with_shared = self.rng.randrange(nw), self.chance(0.3), self.chance(0.3)

            def after(arr):
                own = self.owners()
                want = sorted(key for key, o in own.items() if (o == k or (with_shared and o == shared))
                              and not (dyn and self.static[key]))
                got = list(zip(arr.indices.tolist(), arr.generations.tolist()))
                if sorted(got) != want or got != sorted(got):
                    raise FuzzFailure("worlds", f"bodies_in_world({k}, dynamic_only={dyn}, with_shared={with_shared}): "
                                                f"{short(got)}, expected {short(want)} in slot order")
            args = dict(index=k, dynamic_only=dyn, with_shared=with_shared)
            return Op("bodies_in_world", w.bodies_in_world, args,
                      dict(index="world_index", dynamic_only="bool", with_shared="bool"), after=after)
        if which == "bodies_by_world":
            dyn = self.chance(0.7)
            own = self.owners()
            per = [sorted(key for key, o in own.items() if o == j and not (dyn and self.static[key])) for j in range(nw)]

            def after(arr):
                m = len(per[0])
                got = list(zip(arr.indices.tolist(), arr.generations.tolist()))
                if got != [key for keys in per for key in keys]:
                    raise FuzzFailure("worlds", f"bodies_by_world: {short(got)}, expected world by world in slot order")
                if m:
                    p = w.get_positions(arr).reshape(nw, m, 3)
                    for j in range(nw):
                        if not np.array_equal(p[j], w.get_positions([self.live[key] for key in per[j]])):
                            raise FuzzFailure("worlds", f"bodies_by_world: positions of world {j} differ")
            expect = ACCEPT if len({len(x) for x in per}) == 1 else REJECT
            return Op("bodies_by_world", w.bodies_by_world, dict(dynamic_only=dyn), dict(dynamic_only="bool"),
                      expect=expect, after=after if expect == ACCEPT else None)
        if which == "reset_worlds":
            saved = [x for x in self.snapshots if x[6] is not None]
            if not saved:
                return self.op_snapshot(False)
            snap, rec = (lambda x: (x[0], x[6]))(self.pick(saved))
            chosen = sorted(self.rng.sample(range(nw), self.rng.randint(1, nw)))
            mask = np.isin(np.arange(nw), chosen)
            arg = mask if self.chance(0.3) else (chosen[0] if len(chosen) == 1 and self.chance(0.5) else np.array(chosen))
            own = self.owners()
            same = all({k for k, o in rec["owner"].items() if o == j} == {k for k, o in own.items() if o == j}
                       for j in chosen)
            if bad:
                variant = self.pick(["worlds", "state"])
                args = dict(worlds=self.bad_value("world_set", None) if variant == "worlds" else arg,
                            state=snap if variant == "worlds" else self.pick([self.foreign_snapshot, "snapshot", None]))
                return Op("reset_worlds", w.reset_worlds, args, expect=REJECT)
            others = [self.live[k] for k, o in own.items() if o not in chosen]
            before = self.body_states(others)

            def after(_):
                if not np.array_equal(self.body_states(others), before):
                    raise FuzzFailure("worlds", f"reset_worlds({chosen}) changed a body of another world")
                mine = [k for k, o in own.items() if o in chosen]
                now = self.body_states([self.live[k] for k in mine])
                for i, k in enumerate(mine):
                    if not np.array_equal(now[i], rec["state"][k]):
                        raise FuzzFailure("worlds", f"reset_worlds({chosen}): {self.live[k]!r} is not as in the snapshot")
                self.probes = {k: None for k in self.probes}
            return Op("reset_worlds", w.reset_worlds, dict(worlds=arg, state=snap), expect=ACCEPT if same else REJECT,
                      after=after if same else None)
        if which == "render_worlds":
            ws = sorted(self.rng.sample(range(nw), self.rng.randint(1, min(nw, 4))))
            cols = self.pick([None, 1, 2])
            wd, ht = self.rng.randrange(4, 24), self.rng.randrange(4, 20)

            def after(img):
                c = cols or int(math.ceil(math.sqrt(len(ws))))
                want = (-(-len(ws) // c) * ht, c * wd, 4)
                if img.shape != want or img.dtype != np.uint8:
                    raise FuzzFailure("bad result", f"render_worlds image {img.shape}, expected {want}")
            return Op("render_worlds", lambda **a: wb.render_worlds(**a),
                      dict(world=w, camera=self.camera, worlds=ws, columns=cols, width=wd, height=ht),
                      dict(camera="camera", width="pixels", height="pixels"), after=after)
        # independence: world k steps the same, bit for bit, whatever the other worlds do meanwhile
        # (the fuzz builds no "auto" World: there one substep count for all worlds couples them)
        if self.picker.is_holding:  # (restoring the snapshot would take the picker's constraint back)
            return self.op_step(bad)
        k, steps = self.rng.randrange(nw), self.rng.randint(1, 3)
        kick = self.np.uniform(-2.0, 2.0, (len(self.live), 3))
        destroy, create = self.chance(0.3), self.chance(0.3)

        def independence(world_index, steps):
            own = self.owners()
            mine = [self.live[key] for key, o in own.items() if o == world_index]
            others = [self.live[key] for key, o in own.items() if o not in (world_index, shared) and not self.static[key]]
            snap = w.save_state()
            for _ in range(steps):
                w.step(1 / 60)
            first = self.body_states(mine)
            w.restore_state(snap)
            if others:  # the other worlds differ: other velocities, a body fewer, a body more
                w.set_linear_velocities(others, kick[: len(others)])
                if destroy:
                    w.destroy_body(others[-1])
                    self.track_dead([others[-1]])
            if create:
                j = (world_index + 1 + self.rng.randrange(nw - 1)) % nw
                b = w.create_body(wb.Sphere(0.3), mass=1.0, position=(self.r(-3, 3), self.r(1, 4), self.r(-3, 3)), world=j)
                self.track_new([b], [False], j)
            for _ in range(steps):
                w.step(1 / 60)
                self.check_contact_worlds(w.contacts(), "independence")
            second = self.body_states(mine)
            if not np.array_equal(first, second):
                i = int(np.argmax(np.any(first != second, axis=1)))
                d = np.flatnonzero(first[i] != second[i])
                raise FuzzFailure("worlds", f"world {world_index} stepped {steps} times differs when the other worlds "
                                            f"differ: {mine[i]!r}'s (position, rotation, velocities)[{d.tolist()}] "
                                            f"{first[i][d].tolist()} then {second[i][d].tolist()}")
            return len(mine)

        def after(_):
            self.stats["steps"] += 2 * steps
            self.probes = {key: None for key in self.probes}
        return Op("independence", independence, dict(world_index=k, steps=steps), after=after)

    # -- probes -------------------------------------------------------------------------------------
    def probe_state(self, b):
        """(rotational energy, |L|) of body ``b`` in float64 from its state."""
        q = np.asarray(b.rotation, dtype=np.float64)
        x, y, z, s = q
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - s * z), 2 * (x * z + s * y)],
                      [2 * (x * y + s * z), 1 - 2 * (x * x + z * z), 2 * (y * z - s * x)],
                      [2 * (x * z - s * y), 2 * (y * z + s * x), 1 - 2 * (x * x + y * y)]])
        wl = R.T @ np.asarray(b.angular_velocity, dtype=np.float64)
        I = np.asarray(b.inertia, dtype=np.float64)
        return 0.5 * float(np.sum(I * wl * wl)), float(np.linalg.norm(I * wl))

    def isolated(self, b):
        """No other body, constraint or contact near probe ``b``."""
        w = self.world
        key = (b.index, b.generation)
        p = np.asarray(b.position)
        r = shape_bound(b.shape)
        for k, o in self.live.items():
            if k == key:
                continue
            if isinstance(o.shape, self.wb.Plane):  # the solid half space n·x <= offset, in o's frame
                n_w = o.transform.transform_vector(o.shape.normal)
                if float(np.dot(n_w, p - np.asarray(o.position))) - o.shape.offset < r + 1.0:
                    return False
                continue
            d = np.linalg.norm(np.asarray(o.position) - p)
            if d < r + shape_bound(o.shape) + 1.0 + 0.5 * np.linalg.norm(o.linear_velocity):
                return False
        for c in w.constraints:
            if b in (c.body_a, c.body_b):
                return False
        c = w.contacts()
        return not (np.any(c.body_a == b.index) or np.any(c.body_b == b.index))

    def baseline_probes(self):
        for k in list(self.probes):
            b = self.live.get(k)
            if b is None:
                self.probes.pop(k)
                continue
            self.probes[k] = self.probe_state(b) if self.isolated(b) else None

    def check_probes(self, n):
        if n == 0:  # no fixed step ran: nothing moved, and pending forces stay pending
            return
        if self.forces_pending:  # a torque applied since the last step acts in this one
            self.forces_pending = False
            return
        for k, base in list(self.probes.items()):
            b = self.live.get(k)
            if b is None or base is None or n == 0:
                continue
            if b.activation_state != self.wb.DISABLE_DEACTIVATION or not self.isolated(b):
                continue
            e, L = self.probe_state(b)
            e0, L0 = base
            if e > e0 * (1 + ENERGY_TOL) + 1e-9 or L > L0 * (1 + ENERGY_TOL) + 1e-9:
                raise FuzzFailure("energy", f"spin probe {b!r}: energy {e0:.6g} -> {e:.6g}, |L| {L0:.6g} -> {L:.6g} "
                                            f"in {n} steps")

    # -- checks ---------------------------------------------------------------------------------------
    def expect_close(self, got, want, what):
        got, want = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
        if got.shape != want.shape or not np.allclose(got, want, rtol=1e-6, atol=1e-5):
            raise FuzzFailure("bad result", f"{what}: stored {short(got)}, given {short(want)}")

    def extra_state(self):
        pk = self.picker
        return (id(pk.constraint), repr(pk.body), repr(getattr(pk, "_distance", None)),
                None if pk.constraint is None else pk.constraint.frame_b.origin.tolist(),
                [(id(c), c.lower_limits.tolist(), c.upper_limits.tolist(), c.stop_cfm.tolist(), c.stop_erp.tolist(),
                  c.max_force, c.frame_a.origin.tolist(), c.frame_b.origin.tolist()) for c in self.pending],
                repr(self.camera), [_safe_valid(b) for b in self.dead], [_safe_valid(b) for b in self.foreign])

    def check_world(self, accepted):
        w = self.world
        if w.body_count != len(self.live):
            raise FuzzFailure("handles", f"body_count {w.body_count}, the fuzz holds {len(self.live)} live handles")
        keys = [(b.index, b.generation) for b in w.bodies]
        if sorted(keys) != sorted(self.live):
            extra = sorted(set(keys) - set(self.live))[:4]
            missing = sorted(set(self.live) - set(keys))[:4]
            raise FuzzFailure("handles", f"world.bodies differs: unexpected {extra}, missing {missing}")
        for b in self.dead[-8:]:
            if b.is_valid:
                raise FuzzFailure("handles", f"destroyed {b!r} is valid")
        sample = list(self.live.values())
        for b in (self.rng.sample(sample, min(3, len(sample))) if sample else []):
            if not b.is_valid:
                raise FuzzFailure("handles", f"live {b!r} is not valid")
        bound = max(self.cap_floor, 64, 4 * self.peak_demand)
        if w.capacity > bound:
            raise FuzzFailure("slot leak", f"capacity {w.capacity} > 4 × the most slots needed ({self.peak_demand})")
        for c in w.constraints:
            if not c.is_added or not c.body_a.is_valid or (c.body_b is not None and not c.body_b.is_valid):
                raise FuzzFailure("constraints", f"{c!r} in the world with a dead body or not added")
        if self.multi:
            self.check_worlds()
        if accepted and w.body_count:
            for name, arr in (("position", w.get_positions()), ("rotation", w.get_rotations()),
                              ("linear_velocity", w.get_linear_velocities()),
                              ("angular_velocity", w.get_angular_velocities()),
                              ("interpolated_position", w.get_interpolated_positions()),
                              ("interpolated_rotation", w.get_interpolated_rotations())):
                ok = np.all(np.isfinite(arr), axis=1)
                if not np.all(ok):
                    k = int(np.flatnonzero(~ok)[0])
                    raise FuzzFailure("non-finite", f"{name} of {w.bodies[k]!r} = {arr[k].tolist()}")
                if name.endswith("rotation"):
                    dev = np.abs(np.linalg.norm(arr, axis=1) - 1.0)
                    if np.any(dev > QUAT_TOL):
                        k = int(np.argmax(dev))
                        raise FuzzFailure("non-unit", f"{name} of {w.bodies[k]!r} = {arr[k].tolist()}")

    # -- the loop -----------------------------------------------------------------------------------
    def next_op(self):
        names, weights = zip(*self.ops)
        name = self.rng.choices(names, weights)[0]
        bad = self.chance(BAD_RATE)
        op = getattr(self, "op_" + name)(bad)
        if bad and op.expect != REJECT:
            self.corrupt(op)
        if op.expect == REJECT:
            self.stats["invalid_args"] += 1
        return op

    def call(self, op):
        wb, w = self.wb, self.world
        before = fingerprint(w)
        extra = self.extra_state()
        live_before = list(self.live.values())
        t0 = time.perf_counter()
        err = None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                result = op.run()
            except FuzzFailure:
                raise
            except Exception as e:  # noqa: BLE001 - classified below
                err = e
        dt = time.perf_counter() - t0
        if dt > self.max_call_s:
            self.max_call_s, self.max_call = dt, op.name
        odd = [x for x in caught if not issubclass(x.category, wb.WarpbodyWarning)]
        if odd:
            x = odd[0]
            raise FuzzFailure("warning", f"{x.category.__name__}: {x.message} ({x.filename}:{x.lineno})")
        sim_error = getattr(wb, "SimulationError", None)
        if err is not None:
            documented = isinstance(err, (wb.InvalidArgumentError, wb.InvalidHandleError)) or (
                isinstance(err, wb.WarpbodyError) and type(err).__name__ == "NoDisplayError")
            if sim_error is not None and isinstance(err, sim_error):
                if self.extreme and op.name in ("step", "churn", "usd roundtrip"):
                    # a blow-up at an absurd state: rolled back to before its step (README), so the
                    # world must be finite and consistent
                    self.stats["simulation_errors"] = self.stats.get("simulation_errors", 0) + 1
                    self.check_world(True)
                    return "simulation error", err
                documented = False
            if not documented:
                tb = "".join(traceback.format_exception(type(err), err, err.__traceback__)[-6:])
                raise FuzzFailure("undocumented exception", f"{type(err).__module__}.{type(err).__name__}: {err}\n{tb}")
            if op.expect == ACCEPT:
                raise FuzzFailure("valid input refused", f"{type(err).__name__}: {err}")
            self.stats["rejected"] += 1
            after = fingerprint(w)
            diff = [k for k in before if before.get(k) != after.get(k)] + [k for k in after if k not in before]
            if diff:
                raise FuzzFailure("refused call changed the world", f"{type(err).__name__}: {err}; changed: {diff[:8]}")
            if self.extra_state() != extra:
                raise FuzzFailure("refused call changed the world", f"{type(err).__name__}: {err}; the picker, a "
                                                                    "pending constraint or a handle's validity changed")
            for b in live_before:
                if not b.is_valid:
                    raise FuzzFailure("refused call changed the world", f"{b!r} became invalid")
            self.check_world(False)
            return "rejected", err
        if op.expect == REJECT:
            raise FuzzFailure("invalid input accepted", f"returned {short(result)}")
        self.stats["accepted"] += 1
        if op.name in ("apply_forces", "apply_torques", "body.apply_force", "body.apply_torque", "churn"):
            self.forces_pending = True
        if op.after is not None:
            op.after(result)
        if op.name != "step":
            self.baseline_probes()
        self.check_world(True)
        return "accepted", result

    def run(self):
        t0 = time.perf_counter()
        self.say(f"seed {self.seed}: world {self.world_kind}, {self.world.body_count} bodies, "
                 f"sleeping {self.world.sleeping}")
        try:
            for i in range(self.calls):
                self.index = i
                op = self.next_op()
                desc = op.describe()
                self.op_counts[op.name] = self.op_counts.get(op.name, 0) + 1
                if self.progress is not None:
                    self.progress.write(f"{i}\t{desc}\n")
                    self.progress.flush()
                if self.verbose:
                    self.say(f"[{i}] {desc}")
                faulthandler.dump_traceback_later(self.call_timeout, exit=True)
                try:
                    outcome, value = self.call(op)
                except FuzzFailure as f:
                    return self.result(t0, failure=dict(kind=f.kind, detail=f.detail, index=i, call=desc,
                                                        traceback=traceback.format_exc()[-3000:]))
                finally:
                    faulthandler.cancel_dump_traceback_later()
                self.stats["calls"] += 1
                if self.verbose:
                    self.say(f"    -> {outcome}: {short(value) if outcome == 'accepted' else type(value).__name__ + ': ' + str(value)[:160]}")
            return self.result(t0)
        finally:
            shutil.rmtree(self.tmp, ignore_errors=True)

    def result(self, t0, failure=None):
        return dict(seed=self.seed, profile=self.profile, world=self.world_kind, calls=self.stats["calls"], accepted=self.stats["accepted"],
                    rejected=self.stats["rejected"], invalid_args=self.stats["invalid_args"],
                    steps=self.stats["steps"], fixed_steps=self.stats["fixed_steps"],
                    simulation_errors=self.stats.get("simulation_errors", 0),
                    bodies=self.world.body_count, seconds=round(time.perf_counter() - t0, 3),
                    max_call_s=round(self.max_call_s, 3), max_call=self.max_call, ops=self.op_counts,
                    result="ok" if failure is None else "FAIL", failure=failure)

    def say(self, text):
        print(text, file=self.out, flush=True)


# argument kinds with a table of invalid values (Fuzzer.bad_value)
BAD_KINDS = {"param_axis", "vec3", "pos", "vel", "color", "quat", "mass", "size", "offset", "shape", "friction", "restitution",
             "damping", "filter", "state", "threshold", "dt", "fixed_dt", "substeps", "handle", "bodies", "batch1",
             "batch3", "batchpos", "batchposfree", "batchvel", "quats", "pixel", "ray_pt", "max_hits", "limit", "angular_limit", "axis",
             "cfm", "erp", "param", "positive", "transform", "camera", "pixels", "debug_mode", "bool", "unit",
             "nonzero_vec", "fps", "usd_path", "usd_file", "snapshot", "world_file", "motor_speed", "non_negative",
             "world", "ray_world", "world_index", "ray_worlds", "world_set"}

# op name (Fuzzer.op_<name>) and weight
OPS = [
    ("create_body", 8), ("create_bodies", 4), ("destroy_body", 4), ("destroy_bodies", 3), ("churn", 2),
    ("set_batch", 7), ("body_attr", 5), ("body_get", 3), ("apply", 6), ("body_apply", 2), ("ignore_pair", 1), ("activation", 6),
    ("world_settings", 2), ("step", 16), ("ray_test", 4), ("ray_batch", 4), ("add_constraint", 4),
    ("remove_constraint", 2), ("constraint_edit", 3), ("picker", 5), ("shoot_destroy", 3), ("render", 1),
    ("debug_lines", 2), ("contacts", 1), ("getters", 2), ("handle", 1), ("snapshot", 4), ("usd", 0.4),
    ("spin_probe", 1),
]
# drawn only in the worlds profile (a World of several worlds)
WORLD_OPS = [("worlds", 8)]


def run_seed(seed, calls, verbose=False, call_timeout=CALL_TIMEOUT, progress=None, out=sys.stdout,
             profile="default", ops=None):
    """Fuzz one seed in this process; returns its result dict (``result`` "ok" or "FAIL" with
    ``failure``: kind, detail, index, call). ``ops``: only these entries of OPS."""
    return Fuzzer(seed, calls, verbose, call_timeout, progress, out, profile, ops).run()


# ---------------------------------------------------------------------------------------------
# the driver: each seed in its own process
def run_in_subprocess(seed, calls, timeout=SEED_TIMEOUT, call_timeout=CALL_TIMEOUT, env=None, profile="default",
                      ops=None):
    """Run one seed in a child process; a crash (signal), a hang (the per-call watchdog or the
    seed's timeout) or a bad exit is a failure naming the call it happened in."""
    progress = tempfile.NamedTemporaryFile("w+", prefix=f"wbfuzz{seed}_", suffix=".log", delete=False)
    progress.close()
    cmd = [sys.executable, "-m", "tests.fuzz", "--child", "--seed", str(seed), "--calls", str(calls),
           "--call-timeout", str(call_timeout), "--progress", progress.name, "--profile", profile]
    if ops:
        cmd += ["--ops", ",".join(ops)]
    e = dict(os.environ if env is None else env)
    e["PYTHONPATH"] = str(ROOT) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, cwd=ROOT, env=e, capture_output=True, text=True, timeout=timeout)
        out, err, rc, timed_out = p.stdout, p.stderr, p.returncode, False
    except subprocess.TimeoutExpired as x:
        out = x.stdout.decode() if isinstance(x.stdout, bytes) else (x.stdout or "")
        err = x.stderr.decode() if isinstance(x.stderr, bytes) else (x.stderr or "")
        rc, timed_out = None, True
    seconds = round(time.perf_counter() - t0, 3)
    lines = pathlib.Path(progress.name).read_text().splitlines()
    os.unlink(progress.name)
    for line in reversed(out.splitlines()):
        if line.startswith("FUZZ-RESULT "):
            res = json.loads(line[len("FUZZ-RESULT "):])
            res["process_seconds"] = seconds
            return res
    last = lines[-1].split("\t", 1) if lines else ["-1", "(before the first call)"]
    if timed_out:
        kind = "hang"
        detail = f"the seed ran past its {timeout:g} s timeout"
    elif "Timeout (" in err:
        kind, detail = "hang", f"a call ran past {call_timeout:g} s (faulthandler watchdog)"
    elif rc is not None and rc < 0:
        import signal

        try:
            name = signal.Signals(-rc).name
        except ValueError:
            name = str(-rc)
        kind, detail = "crash", f"killed by {name}"
    else:
        kind, detail = "crash", f"exit status {rc} without a result"
    return dict(seed=seed, calls=int(last[0]), accepted=None, rejected=None, steps=None, seconds=seconds,
                process_seconds=seconds, result="FAIL",
                failure=dict(kind=kind, detail=detail, index=int(last[0]), call=last[1], traceback=err[-3000:]))


def parse_seeds(text):
    if ":" in text:
        a, b = text.split(":")
        return list(range(int(a), int(b)))
    return [int(x) for x in text.split(",")]


def table(results, out=sys.stdout):
    print(f"{'seed':>5} {'world':>6} {'calls':>6} {'accepted':>8} {'rejected':>8} {'steps':>6} {'seconds':>8}  result",
          file=out)
    for r in results:
        fmt = lambda v: "-" if v is None else v  # noqa: E731
        print(f"{r['seed']:>5} {r.get('world', '-'):>6} {fmt(r['calls']):>6} {fmt(r['accepted']):>8} "
              f"{fmt(r['rejected']):>8} {fmt(r['steps']):>6} {r['seconds']:>8.1f}  {r['result']}", file=out)
    tot = totals(results)
    print(f"{'total':>5} {'':>6} {tot['calls']:>6} {tot['accepted']:>8} {tot['rejected']:>8} {tot['steps']:>6} "
          f"{tot['seconds']:>8.1f}  {tot['failures']} failure(s) in {tot['seeds']} seeds", file=out)
    for r in results:
        if r["failure"]:
            f = r["failure"]
            print(f"\nseed {r['seed']} call {f['index']}: {f['kind']}: {f['detail']}\n  call: {f['call']}\n"
                  f"  reproduce: python -m tests.fuzz --seed {r['seed']} --calls {f['index'] + 1} --verbose", file=out)


def totals(results):
    s = lambda k: sum(r[k] or 0 for r in results)  # noqa: E731
    return dict(seeds=len(results), calls=s("calls"), accepted=s("accepted"), rejected=s("rejected"),
                steps=s("steps"), fixed_steps=sum(r.get("fixed_steps") or 0 for r in results),
                seconds=round(sum(r.get("process_seconds", r["seconds"]) for r in results), 1),
                failures=sum(r["result"] != "ok" for r in results))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], prog="python -m tests.fuzz")
    ap.add_argument("--seeds", help="a range a:b (b excluded) or a list a,b,c: each in its own subprocess")
    ap.add_argument("--seed", type=int, help="one seed, in this process (with --verbose: every call printed)")
    ap.add_argument("--calls", type=int, default=1000, help="calls per seed (default 1000)")
    ap.add_argument("--json", help="write the results (per seed and totals) to this file")
    ap.add_argument("--timeout", type=float, default=SEED_TIMEOUT, help="seconds per seed's process")
    ap.add_argument("--call-timeout", type=float, default=CALL_TIMEOUT, help="seconds per call (watchdog)")
    ap.add_argument("--profile", choices=PROFILES, default="default",
                    help="default: the documented ranges, but dynamic bodies 1e-4 to 1e3 m (no needles), masses "
                         "1e-3 to 1e3 kg, speeds to 1e6, joints within 100 m; extreme: all of the ranges' ends at "
                         "once (a wb.SimulationError there is counted, and must leave the world finite)")
    ap.add_argument("--ops", help="only these ops of the table, comma-separated (e.g. apply,step)")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--progress", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    ops = a.ops.split(",") if a.ops else None
    faulthandler.enable()
    plant(os.environ.get("WARPBODY_FUZZ_PLANT", ""))
    if a.seed is not None:
        progress = open(a.progress, "w") if a.progress else None
        res = run_seed(a.seed, a.calls, verbose=a.verbose, call_timeout=a.call_timeout, progress=progress,
                       out=sys.stderr if a.child else sys.stdout, profile=a.profile, ops=ops)
        if a.child:
            print("FUZZ-RESULT " + json.dumps(res), flush=True)
        else:
            table([res])
            if a.json:
                pathlib.Path(a.json).write_text(json.dumps(dict(results=[res], totals=totals([res])), indent=1))
        return 0 if res["result"] == "ok" else 1
    if not a.seeds:
        ap.error("give --seeds a:b or --seed S")
    results = []
    t0 = time.perf_counter()
    for s in parse_seeds(a.seeds):
        r = run_in_subprocess(s, a.calls, a.timeout, a.call_timeout, profile=a.profile, ops=ops)
        results.append(r)
        f = r["failure"]
        print(f"seed {s}: {r['result']} ({r['calls']} calls, {r['seconds']:.1f} s)"
              + (f" {f['kind']} at call {f['index']}: {f['detail'][:200]}" if f else ""), flush=True)
    print()
    table(results)
    tot = totals(results)
    tot["wall_seconds"] = round(time.perf_counter() - t0, 1)
    if a.json:
        import platform

        info = dict(command="python -m tests.fuzz " + " ".join(argv if argv is not None else sys.argv[1:]),
                    python=platform.python_version(), machine=platform.machine(), cpus=os.cpu_count())
        pathlib.Path(a.json).write_text(json.dumps(dict(info=info, totals=tot, results=results), indent=1))
    return 1 if tot["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
