"""Save and restore (issue 17): ``world.save_state()`` / ``world.restore_state(snapshot)`` replay bit
for bit, ``world.save(path)`` / ``wb.load_world(path)`` round-trip through one versioned file, bad
files and foreign snapshots are refused with the world unchanged, and freed slots are recycled in a
sleeping world too (the slot leak of item 8).

The scenes are tests/test_determinism.py's: a pile and islands that sleep and wake, a hinge chain
with limits, a held picked body, boxes shot mid-run, bodies created and destroyed.
"""

import copy
import dataclasses
import time

import numpy as np
import pytest

import warpbody as wb
from warpbody.buffers import fields
from warpbody.contacts import ContactBuffers
from warpbody.handles import Body, BodyArray

import test_determinism as td

DT = td.DT

# where each scene is saved (after that step's act, before the step), and which saves find it asleep
SAVES = {
    "pile": ((100, 300, 420), (300,)),  # falling; asleep; just nudged (the wake pending)
    "islands": ((100, 150, 180), (150,)),  # settling; asleep; a tower just knocked, another woken
    "chain": ((100, 500, 630), (500,)),  # swinging on its stops; asleep; just pushed
    "picking": ((20, 40, 100, 260), ()),  # before the pick; just picked; held and dragged; just released
    "shooting": ((50, 100, 300), ()),  # between shots; a box just shot; boxes flying
    "churn": ((100, 200, 260, 261), ()),  # churning; a force pending; just made and destroyed one; after
}


POINT_BUFFERS = [f.name for f in fields(ContactBuffers) if f.per == "point"]


def _live(buffers):
    """The buffers with each contact point slot a manifold does not use left out (a world loaded
    from a file starts with zeros there, the saved one with older points; no kernel reads them)."""
    out = dict(buffers)
    for name in POINT_BUFFERS:
        counts = buffers["contacts/" + ("prev_point_count" if name.startswith("prev_") else "manifold_point_count")]
        used = (np.arange(4)[None, :] < counts[:, None]).ravel()
        out["contacts/" + name] = buffers["contacts/" + name][used]
    return out


def _same_buffers(a, b):
    """The two snapshots' buffers are equal bit for bit (names of those that differ)."""
    A, B = _live(a.buffers), _live(b.buffers)
    assert A.keys() == B.keys()
    return [k for k in A if A[k].shape != B[k].shape or A[k].tobytes() != B[k].tobytes()]


def _copy_ctx(ctx):
    return {k: copy.copy(v) for k, v in ctx.items()}


@pytest.mark.parametrize("name", list(SAVES))
def test_restore_then_step_is_bit_identical(name):
    """Each save point is restored in the same world (whose buffers, scratch included, hold the
    later steps by then) and the scene replayed from it: every step's state_hash equals the
    uninterrupted run's, for 600 steps and more from the first save, across sleep and wake; at
    the end every buffer a snapshot holds is equal too."""
    saves, asleep = SAVES[name]
    steps = td.SCENES[name][2]
    w, ctx = td.make(name)
    saved = {}
    ref = td.run(w, ctx, name, 0, steps, saves=saves, saved=saved)
    final = w.save_state()
    assert steps - min(saves) >= 600
    for s in sorted(saves, reverse=True):
        snap, ctx_s = saved[s]
        w.restore_state(snap)
        assert (w.step_count, w.time, w.body_count) == (s, snap.time, snap.body_count)
        assert (w.awake_count == 0) == (s in asleep)
        if name == "churn":  # bodies made after the snapshot are stale now, those from before valid
            before = set(ctx_s["made"])
            assert before and all(b.is_valid for b in before)
            later = [b for b in ctx["made"] if b not in before]
            assert later and not any(b.is_valid for b in later)
            with pytest.raises(wb.InvalidHandleError):
                later[0].position
        replay = td.run(w, _copy_ctx(ctx_s), name, s, steps, acted=True)
        bad = [i for i in replay if replay[i] != ref[i]]
        assert not bad, f"{name}: restored at step {s}, the state differs from step {bad[0]} on"
        assert not _same_buffers(w.save_state(), final), name
        assert w.local_time == 0.0


def test_restore_after_the_tree_was_refitted_to_other_poses():
    """The broadphase tree is not copied: restoring refits it to the restored AABBs. Here, after
    the snapshot, 30 towers are thrown far and the tree is refitted to where they fly; resting in
    the snapshot, their leaves are clean, so a query would miss them if the tree kept those
    bounds (the replay's towers would fall through each other)."""
    w = wb.World()
    scene = wb.scenes.islands(w, 8, 3)
    for _ in range(40):
        w.step(DT)
    snap = w.save_state()
    ref = []
    for _ in range(100):
        w.step(DT)
        ref.append(w.state_hash())
    w.restore_state(snap)
    thrown = scene.dynamic[: 90]
    w.set_linear_velocities(thrown, np.tile([0.0, 9.0, 6.0], (90, 1)))
    refits = 0
    for _ in range(60):
        w.step(DT)
        refits += int(w.broadphase.refit_count.numpy()[0] > 0)
    assert refits > 0
    w.restore_state(snap)
    replay = []
    for _ in range(100):
        w.step(DT)
        replay.append(w.state_hash())
    assert replay == ref


def test_the_scenes_sleep_wake_hold_and_shoot_as_the_saves_assume():
    """What the save points rely on: the pile sleeps before step 300 and wakes at the nudge, the
    picker holds its box at step 100, shot boxes exist."""
    w, ctx = td.make("pile")
    td.run(w, ctx, "pile", 0, 300)
    assert w.awake_count == 0
    td.run(w, ctx, "pile", 300, 421)
    assert w.awake_count > 0
    w, ctx = td.make("picking")
    td.run(w, ctx, "picking", 0, 100)
    assert ctx["picker"].is_holding and ctx["picker"].body == ctx["boxes"][2]
    w, ctx = td.make("shooting")
    td.run(w, ctx, "shooting", 0, 300)
    assert w.body_count == 6 + 3


def test_the_picker_and_its_constraint_come_back_as_they_were():
    w, ctx = td.make("picking")
    saved = {}
    td.run(w, ctx, "picking", 0, 300, saves=(100,), saved=saved)  # released at 260
    picker = ctx["picker"]
    assert not picker.is_holding and w.constraints == []
    snap, ctx_s = saved[100]
    held = ctx_s["picker"].constraint
    w.restore_state(snap)
    assert w.constraints == [held] and held.is_added  # the same object, added again
    assert ctx_s["picker"].is_holding and ctx_s["picker"].body.activation_state == wb.DISABLE_DEACTIVATION


def test_handles_made_after_a_snapshot_are_stale_after_restore_and_stay_so():
    w = wb.World()
    wb.scenes.ground(w)
    boxes = w.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0, positions=[(0, 0.5, 0), (3, 0.5, 0), (6, 0.5, 0)])
    a, b = boxes[0], boxes[1]
    for _ in range(10):
        w.step(DT)
    snap = w.save_state()
    where = b.position
    w.destroy_body(b)
    w.step(DT)
    c = w.create_body(wb.Sphere(0.3), mass=1.0, position=(3, 2, 0))  # takes b's slot
    assert c.index == b.index and c.generation != b.generation
    fresh = w.create_body(wb.Sphere(0.3), mass=1.0, position=(9, 2, 0))  # a slot never used before
    w.restore_state(snap)
    assert a.is_valid and b.is_valid  # from before the snapshot: valid, b back where it was
    np.testing.assert_array_equal(b.position, where)
    for stale in (c, fresh):
        assert not stale.is_valid
        with pytest.raises(wb.InvalidHandleError):
            stale.position
    assert w.body_count == 4 and len(w.bodies) == 4
    # the slots take new bodies again, never with a generation an old handle holds
    w.destroy_body(b)
    w.step(DT)
    d = w.create_body(wb.Box((0.2, 0.2, 0.2)), mass=1.0, position=(3, 1, 0))
    e = w.create_body(wb.Box((0.2, 0.2, 0.2)), mass=1.0, position=(9, 1, 0))
    assert (d.index, e.index) == (c.index, fresh.index)
    assert d.generation not in (b.generation, c.generation) and e.generation != fresh.generation
    assert not c.is_valid and not fresh.is_valid and not b.is_valid and d.is_valid and e.is_valid


def test_constraints_come_back_as_the_same_objects_with_their_parameters():
    w = wb.World()
    wb.scenes.ground(w)
    a, b = w.create_bodies(wb.Box((0.5, 0.1, 0.1)), masses=1.0, positions=[(0.5, 3, 0), (1.5, 3, 0)])
    hinge = wb.HingeConstraint(a, (-0.5, 0, 0), (0, 0, 1), lower=-0.3, upper=0.3)
    ball = wb.PointToPointConstraint(a, (0.5, 0, 0), b, (-0.5, 0, 0))
    w.add_constraints([hinge, ball], disable_collisions_between_linked_bodies=True)
    for _ in range(20):
        w.step(DT)
    snap = w.save_state()
    frame = hinge.frame_b
    origin, impulses = frame.origin, ball.applied_force
    # after the snapshot: parameters and frames change, one goes, another comes
    hinge.set_limit(3, -0.1, 0.1)
    hinge.max_force = 5.0
    frame.origin = origin + (0, 0.5, 0)
    w.remove_constraint(ball)
    extra = w.add_constraint(wb.FixedConstraint(b))
    for _ in range(5):
        w.step(DT)
    w.restore_state(snap)
    assert w.constraints == [hinge, ball] and hinge.is_added and ball.is_added and not extra.is_added
    assert hinge.lower_limits[3] == -0.3 and hinge.upper_limits[3] == 0.3 and hinge.max_force == np.inf
    assert hinge.frame_b is frame
    np.testing.assert_array_equal(frame.origin, origin)
    np.testing.assert_array_equal(ball.applied_force, impulses)
    assert ball.disable_collisions and ball.body_b == b
    frame.origin = origin + (0, 0.1, 0)  # the restored frame is still the constraint's own
    w.step(DT)
    assert hinge.is_added


def test_a_snapshot_at_another_capacity_reallocates_back():
    """Taken at capacity 64, restored after the world grew to 256: the buffers go back to the
    snapshot's sizes and the replay is bit-identical; a snapshot of the grown world goes forward
    again."""
    w, ctx = td.make("churn")
    saved = {}
    ref = td.run(w, ctx, "churn", 0, 350, saves=(50,), saved=saved)
    snap64, ctx64 = saved[50]
    assert snap64.capacity == 64
    w.restore_state(snap64)
    grid = np.stack(np.meshgrid(np.arange(10.0), [8.0], np.arange(15.0), indexing="ij"), -1).reshape(-1, 3)
    many = w.create_bodies(wb.Sphere(0.2), masses=1.0, positions=grid - (20, 0, 20))
    for _ in range(10):
        w.step(DT)
    assert w.capacity == 256
    big = w.save_state()
    ahead = td.run(w, {"base": ctx64["base"], "made": []}, "churn", 60, 80)
    w.restore_state(snap64)
    assert w.capacity == 64 and w.body_count == snap64.body_count and not many[0].is_valid
    assert w.contacts_buffers.capacity == 4 * 64
    replay = td.run(w, _copy_ctx(ctx64), "churn", 50, 350, acted=True)
    assert replay == {i: h for i, h in ref.items() if i > 50}
    w.restore_state(big)
    assert w.capacity == 256 and many[0].is_valid
    assert td.run(w, {"base": ctx64["base"], "made": []}, "churn", 60, 80) == ahead


def _rebind(value, world):
    """Handles (and scenes, lists of them) of one world as handles of ``world``."""
    if isinstance(value, Body):
        return Body(world, value.index, value.generation)
    if isinstance(value, BodyArray):
        return BodyArray(world, value.indices, value.generations)
    if isinstance(value, wb.scenes.Scene):
        return dataclasses.replace(value, dynamic=_rebind(value.dynamic, world), static=_rebind(value.static, world))
    if isinstance(value, list):
        return [_rebind(v, world) for v in value]
    return value


@pytest.mark.parametrize("name,at", [("pile", 300), ("chain", 100), ("churn", 260)])
def test_a_saved_file_loads_into_a_world_that_steps_on_identically(tmp_path, name, at):
    steps = td.SCENES[name][2]
    w, ctx = td.make(name)
    saved = {}
    ref = td.run(w, ctx, name, 0, steps, saves=(at,), saved=saved)
    snap, ctx_s = saved[at]
    path = tmp_path / f"{name}.npz"
    snap.save(path)
    w2 = wb.load_world(path)
    assert (w2.step_count, w2.time, w2.body_count, w2.capacity) == (at, snap.time, snap.body_count, snap.capacity)
    assert [type(c) for c in w2.constraints] == [type(c) for c in ctx_s.get("constraints", [])]
    replay = td.run(w2, {k: _rebind(v, w2) for k, v in ctx_s.items()}, name, at, steps, acted=True)
    assert replay == {i: h for i, h in ref.items() if i > at}
    assert not _same_buffers(w2.save_state(), w.save_state())
    # the same file takes the saved world itself back (a world restores its own files)
    w.restore_state(path)
    assert w.step_count == at and not _same_buffers(w.save_state(), snap)


def test_a_world_restores_its_own_file(tmp_path):
    w, ctx = td.make("churn")
    td.run(w, ctx, "churn", 0, 120)
    w.step(DT / 3)  # the accumulator keeps a leftover
    path = tmp_path / "own.npz"
    w.save(path)
    snap = w.save_state()
    td.run(w, ctx, "churn", 120, 160)
    w.restore_state(path)
    assert w.step_count == snap.step_count and w.local_time == pytest.approx(DT / 3)
    assert not _same_buffers(w.save_state(), snap)


def test_a_version_5_file_with_the_old_scatter_cursor_loads(tmp_path):
    """Version 6 dropped the coloring's scatter cursor (scratch, reset every step): a version-5 file
    still carries it, and loads as the same state."""
    from reference import snapshot_checksum

    w, ctx = td.make("churn")
    td.run(w, ctx, "churn", 0, 60)
    new, old = tmp_path / "v6.npz", tmp_path / "v5.npz"
    w.save(new)
    with np.load(new) as z:
        entries = {k: z[k] for k in z.files}
    assert "a/graph/color_cursor" not in entries
    entries["a/graph/color_cursor"] = np.arange(33, dtype=np.int32)
    entries["header"] = np.frombuffer(b'{"format": "warpbody-snapshot", "version": 5}', np.uint8)
    entries["checksum"] = snapshot_checksum(entries)
    np.savez(old, **entries)
    h = w.state_hash()
    td.run(w, ctx, "churn", 60, 90)
    w.restore_state(old)
    assert w.state_hash() == h
    assert wb.load_world(old).state_hash() == wb.load_world(new).state_hash()


def _bad_files(tmp_path, good):
    """{name: (path, what the message must say)} of files that must be refused."""
    raw = good.read_bytes()
    out = {}

    def put(name, data, says):
        p = tmp_path / f"{name}.npz"
        p.write_bytes(data) if isinstance(data, bytes) else np.savez(p, **data)
        out[name] = (p, says)

    put("truncated", raw[: len(raw) // 2], "truncated or corrupted")
    with np.load(good) as z:
        entries = {k: z[k] for k in z.files}
    # a byte of the bodies' positions flipped (the archive's middle byte may be one no check reads,
    # such as a member's timestamp: then the file is as good as the original)
    data = entries["a/bodies/position"].tobytes()
    at = raw.find(data) + len(data) // 2
    assert at >= len(data) // 2
    flipped = bytearray(raw)
    flipped[at] ^= 0x5A
    put("corrupted", bytes(flipped), "corrupted")
    tampered = dict(entries)
    pos = tampered["a/bodies/position"].copy()
    pos[1, 1] += 1.0
    tampered["a/bodies/position"] = pos
    put("tampered", tampered, "corrupted (checksum mismatch)")
    put("wrong_version", dict(entries, header=np.frombuffer(b'{"format": "warpbody-snapshot", "version": 99}',
                                                             np.uint8)), "version 99; this warpbody reads versions 1, 2, 3, 4")
    put("not_a_snapshot", b"hello, world\n" * 10, "not a warpbody snapshot")
    put("other_npz", {"x": np.zeros(3)}, "not a warpbody snapshot (no header)")
    return out


def test_bad_files_and_foreign_snapshots_raise_and_leave_the_world_unchanged(tmp_path):
    w, ctx = td.make("churn")
    td.run(w, ctx, "churn", 0, 120)
    good = tmp_path / "good.npz"
    w.save(good)
    td.run(w, ctx, "churn", 120, 150)
    other = wb.World()
    wb.scenes.tower(other, n=3)
    other.step(DT)
    other_file = tmp_path / "other.npz"
    other.save(other_file)
    before, hash_before = w.save_state(), w.state_hash()
    cases = _bad_files(tmp_path, good)
    cases["other_world"] = (other_file, "the snapshot is from another world")
    for name, (path, says) in cases.items():
        with pytest.raises(wb.InvalidArgumentError) as e:
            w.restore_state(path)
        assert says in str(e.value), (name, str(e.value))
        assert w.state_hash() == hash_before and w.step_count == 150, name
        assert not _same_buffers(w.save_state(), before), name
        if name != "other_world":
            with pytest.raises(wb.InvalidArgumentError):
                wb.load_world(path)
    with pytest.raises(wb.InvalidArgumentError, match="another world"):
        w.restore_state(other.save_state())
    with pytest.raises(wb.InvalidArgumentError, match="takes a wb.Snapshot"):
        w.restore_state(42)
    with pytest.raises(wb.InvalidArgumentError, match="cannot be read"):
        w.restore_state(tmp_path / "missing.npz")
    assert w.state_hash() == hash_before and not _same_buffers(w.save_state(), before)
    # the good file still works, and a file loads as a new world of its own
    w.restore_state(good)
    assert w.step_count == 120
    loaded = wb.load_world(other_file)
    assert loaded.state_hash() == other.state_hash() and loaded.body_count == 4
    with pytest.raises(wb.InvalidArgumentError, match="another world"):
        other.restore_state(loaded.save_state())


def test_save_and_restore_of_the_4096_body_islands_take_milliseconds():
    """Medians of 10 on the project's 2-core machine, one CPU thread: save 1.8 ms, restore 1.3 ms
    (6.6 MB of buffers; a process's first few saves take 4-5 ms while the allocator maps fresh
    memory). The bound is the issue's 5 ms on the best of 10, as other work on the machine may
    slow single calls."""
    w = wb.World()
    wb.scenes.islands(w, 32, 4)
    for _ in range(3):
        w.step(DT)
    saves, restores = [], []
    for _ in range(10):
        t0 = time.perf_counter()
        snap = w.save_state()
        saves.append(time.perf_counter() - t0)
    for _ in range(10):
        t0 = time.perf_counter()
        w.restore_state(snap)
        restores.append(time.perf_counter() - t0)
    print(f"islands 32x32x4: save {np.median(saves) * 1e3:.2f} ms, restore {np.median(restores) * 1e3:.2f} ms "
          f"(medians of 10), {snap.nbytes / 1e6:.1f} MB")
    assert min(saves) < 5e-3 and min(restores) < 5e-3
    assert w.pipeline.graph is not None  # same buffers, same settings: the step graph is kept
    assert w.step(DT) == 1 and w.step_count == 4


# -- slot recycling (item 8) ------------------------------------------------------------------------

def test_create_destroy_cycles_in_a_sleeping_world_keep_the_capacity():
    """A step with nothing awake stores no pair history; freed slots used to wait for one, so
    bodies made and destroyed while the world slept took a fresh slot each time (1000 bodies,
    20 000 cycles: capacity 1024 → 32 768). Now a slot no stored pair names is recycled after
    any step."""
    w = wb.World()
    wb.scenes.ground(w)
    w.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0, positions=[(2.0 * k, 0.5, 0.0) for k in range(20)])
    for _ in range(150):
        w.step(DT)
    assert w.awake_count == 0
    cap = w.capacity
    for _ in range(300):  # made and destroyed between two steps that find nothing awake
        w.destroy_body(w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0.0, 20.0, 0.0)))
        w.step(DT)
        assert w.awake_count == 0
    for _ in range(100):  # resting on the ground for a step first: the stored pairs name its slot
        b = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(45.0, 0.5, 0.0))
        w.step(DT)
        w.destroy_body(b)
        w.step(DT)
    assert w.capacity == cap and w.body_count == 21
    assert w.bodies_storage.high_water <= 23


# ---- found by the fuzz (tests/fuzz.py) ---------------------------------------------------------
def test_a_corrupted_file_is_refused_without_leaking_its_handle(tmp_path):
    """numpy's np.load left the file it opened unclosed when the zip was corrupted (a
    ResourceWarning at collection): the snapshot reader opens the file itself now."""
    import gc
    import sys
    import warnings

    w = wb.World()
    w.create_body(wb.Box((1.0, 1.0, 1.0)))
    path = tmp_path / "s.npz"
    w.save(str(path))
    bad = tmp_path / "bad.npz"
    bad.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    leaked = []
    hook, sys.unraisablehook = sys.unraisablehook, lambda u: leaked.append(str(u.exc_value))
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ResourceWarning)
            for call in (lambda: wb.load_world(str(bad)), lambda: w.restore_state(str(bad))):
                with pytest.raises(wb.InvalidArgumentError, match="truncated or corrupted"):
                    call()
            gc.collect()
    finally:
        sys.unraisablehook = hook
    leaked += [str(x.message) for x in caught if issubclass(x.category, ResourceWarning)]
    assert not [x for x in leaked if "bad.npz" in x], leaked
