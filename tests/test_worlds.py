"""Many worlds in one World (warpbody/worlds.py): each world steps exactly as it would alone, bit for
bit, while the others overlap it in space; contacts, islands, constraints and rays stay within a
world; sleeping is per world; worlds read world by world and reset from a snapshot without
touching the others."""

import numpy as np
import pytest

import warpbody as wb
from warpbody import scenes

BOX = wb.Box((0.5, 0.5, 0.5))
GROUND = wb.Box((20.0, 1.0, 20.0))


def _ground(w, **kw):
    return w.create_body(GROUND, mass=0.0, position=(0.0, -1.0, 0.0), **kw)


def _tower(world, n=6):
    return scenes.tower(world, n, with_ground=False)


def _pyramid(world):
    return scenes.pyramid(world, 3, with_ground=False)


def _tumbling(world):  # boxes dropped at angles onto the same spot: many contacts, changing pairs
    rng = np.random.default_rng(3)
    q = rng.normal(size=(5, 4))
    return world.create_bodies(BOX, 1.0, rng.uniform((-0.6, 1.0, -0.6), (0.6, 6.0, 0.6), (5, 3)),
                               rotations=q / np.linalg.norm(q, axis=1, keepdims=True))


def _pendulum(world):
    return scenes.pendulum(world, length=1.5, origin=(0.0, 3.0, 0.0))


BUILDERS = [_tower, _pyramid, _tumbling, _pendulum, lambda w: _tower(w, 9), _tumbling, _tower, _pyramid]


def _alone(builder, steps):
    """Positions of every dynamic body of ``builder``'s scene stepped in a World of its own."""
    w = wb.World()
    _ground(w)
    builder(w)
    out = []
    for _ in range(steps):
        w.step(1 / 60)
        out.append(w.get_positions(w.bodies_in_world(0, dynamic_only=True)))
    return out


def _together(builders, steps, sleeping=True):
    w = wb.World(worlds=len(builders), sleeping=sleeping)
    _ground(w, world=wb.SHARED_WORLD)
    for k, b in enumerate(builders):
        with w.in_world(k):
            b(w)
    out = []
    for _ in range(steps):
        w.step(1 / 60)
        out.append([w.get_positions(w.bodies_in_world(k, dynamic_only=True)) for k in range(len(builders))])
    return w, out


def test_a_world_steps_bit_for_bit_whatever_the_other_worlds_hold():
    """Eight worlds on one spot (a tower, a pyramid, tumbling boxes, a pendulum, ...; 60-odd bodies):
    run again with the scenes rotated three worlds on, every scene's trajectory is the same, bit for
    bit, every step, though its neighbours in the pair list, the colors and the solver's batches
    are others. Any pair across worlds, a shared island or an order that mixes worlds would change it."""
    steps = 90
    n = len(BUILDERS)
    _, a = _together(BUILDERS, steps)
    w, b = _together(BUILDERS[3:] + BUILDERS[:3], steps)
    assert w.body_count == 1 + sum(len(w.bodies_in_world(k)) for k in range(n))
    for k in range(n):
        for s in range(steps):
            assert np.array_equal(a[s][k], b[s][(k - 3) % n]), f"scene {k} differs at step {s}"
    # and the worlds overlap: without the separation, the two towers of 6 would be one pile
    assert np.allclose(a[-1][0], a[-1][6], atol=1e-6)


def test_a_world_moves_as_its_scene_in_a_world_of_its_own():
    """Against plain one-world Worlds: the steady scenes (towers, pyramid, pendulum) end within 1 mm
    of their lone runs after 1.5 s (a lone world's few contacts are solved in one serial color,
    many worlds' always colored: the same physics, another order of the same sums)."""
    steps = 90
    _, together = _together(BUILDERS, steps)
    for k, builder in enumerate(BUILDERS):
        if builder is _tumbling:
            continue  # chaotic: any other rounding takes another path
        alone = _alone(builder, steps)
        assert np.max(np.abs(together[-1][k] - alone[-1])) < 1e-3, k


def test_contacts_islands_and_the_tree_stay_within_a_world():
    w, _ = _together(BUILDERS, 40, sleeping=False)
    c = w.contacts()
    assert len(c) > 40
    owner = w.bodies_storage.read("world", np.arange(w.capacity)).astype(int)
    a, b = owner[c.body_a], owner[c.body_b]
    assert np.all((a == b) | (a < 0) | (b < 0))
    assert np.any(a < 0) or np.any(b < 0)  # the shared ground touches them
    live = w.bodies_storage.live_indices()
    dyn = live[w.bodies_storage.read("inv_mass", live) > 0]
    label = w.bodies_storage.read("island", dyn).astype(int)
    for lab in np.unique(label):
        assert len(np.unique(owner[dyn[label == lab]])) == 1, "an island spans two worlds"


def test_a_sleeping_world_sleeps_while_another_moves():
    """World 0's tower falls asleep; world 1's pendulum keeps swinging over the same spot."""
    w, _ = _together([lambda x: _tower(x, 3), _pendulum], 240)
    states0 = w.get_activation_states(w.bodies_in_world(0))
    assert np.all(states0 == wb.ISLAND_SLEEPING)
    bob = w.bodies_in_world(1)
    assert w.get_activation_states(bob)[0] == wb.ACTIVE_TAG
    assert w.awake_count == 1


def _boxes_per_world(n_worlds=4, per=6, seed=1):
    rng = np.random.default_rng(seed)
    return [rng.uniform((-2.0, 0.5, -2.0), (2.0, 4.0, 2.0), (per, 3)) for _ in range(n_worlds)]


def test_rays_see_their_own_world_and_the_shared_bodies():
    """Boxes of four worlds scattered over one spot: each ray's hits equal those of the same ray in
    a World holding only its world's boxes and the ground (the reference), through every query
    path: one ray, a few rays, a batch big enough for the grid, all hits."""
    places = _boxes_per_world()
    multi = wb.World(worlds=len(places))
    _ground(multi)  # a static body without a world is shared in a World of several
    for k, p in enumerate(places):
        multi.create_bodies(BOX, 1.0, p, worlds=k)
    alone = []
    for p in places:
        w = wb.World()
        _ground(w)
        w.create_bodies(BOX, 1.0, p)
        alone.append(w)
    rng = np.random.default_rng(7)
    n = 300
    origins = np.c_[rng.uniform(-3, 3, n), np.full(n, 8.0), rng.uniform(-3, 3, n)].astype(np.float32)
    ends = origins - np.float32([0.0, 12.0, 0.0]) + rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    worlds = rng.integers(0, len(places), n).astype(np.int32)

    def expected(i):
        r = alone[worlds[i]].ray_cast_batch(origins[i:i + 1], ends[i:i + 1])
        return r.fraction[0], r.point[0], r.hit[0]

    for count in (1, 3, n):  # one ray (its kept launch), a few (the tree), a batch (the grid)
        r = multi.ray_cast_batch(origins[:count], ends[:count], worlds=worlds[:count])
        for i in range(count):
            frac, point, hit = expected(i)
            assert r.hit[i] == hit and np.isclose(r.fraction[i], frac, atol=1e-6), (count, i)
            if hit:
                owner = int(multi.bodies_storage.read("world", [r.body[i]])[0])
                assert owner in (worlds[i], wb.SHARED_WORLD)
                assert np.allclose(r.point[i], point, atol=1e-5)
    for i in range(12):
        h = multi.ray_test(origins[i], ends[i], world=int(worlds[i]))
        frac, point, hit = expected(i)
        assert h.has_hit == hit and np.isclose(h.fraction, frac, atol=1e-6)
        hits = multi.ray_test_all(origins[i], ends[i], world=int(worlds[i]))
        ref = alone[worlds[i]].ray_test_all(origins[i], ends[i])
        assert np.allclose([x.fraction for x in hits], [x.fraction for x in ref], atol=1e-6)
    one = multi.ray_cast_batch_all(origins[:40], ends[:40], worlds=2)  # one world for every ray
    for i in range(40):
        ref = alone[2].ray_cast_batch_all(origins[i:i + 1], ends[i:i + 1])
        assert one.count[i] == ref.count[0]
        assert np.allclose(one.fraction[i, :one.count[i]], ref.fraction[0, :ref.count[0]], atol=1e-6)


def test_constraints_stay_within_a_world():
    w = wb.World(worlds=2)
    ground = _ground(w)
    a = w.create_body(BOX, position=(0.0, 2.0, 0.0), world=0)
    b = w.create_body(BOX, position=(0.0, 4.0, 0.0), world=1)
    c = w.create_body(BOX, position=(2.0, 4.0, 0.0), world=1)
    hash_before = w.state_hash()
    with pytest.raises(wb.InvalidArgumentError, match="worlds 0 and 1"):
        w.add_constraint(wb.PointToPointConstraint(a, (0.0, 1.0, 0.0), b, (0.0, -1.0, 0.0)))
    assert w.constraints == [] and w.state_hash() == hash_before
    w.add_constraint(wb.PointToPointConstraint(b, (1.0, 0.0, 0.0), c, (-1.0, 0.0, 0.0)))
    w.add_constraint(wb.FixedConstraint(a, body_b=ground))  # to the shared ground: any world may
    assert len(w.constraints) == 2


def test_replicated_pendulums_swing_as_one_alone():
    n = 64
    w = wb.World(worlds=n)
    made = scenes.replicate(w, scenes.pendulum)
    assert len(made) == n and len(w.constraints) == n
    one = wb.World()
    scenes.pendulum(one)
    for _ in range(60):
        w.step(1 / 60)
        one.step(1 / 60)
    p = w.get_positions(w.bodies_by_world()).reshape(n, -1, 3)
    assert np.array_equal(p, np.broadcast_to(one.get_positions(), p.shape))
    assert np.linalg.norm(p[0, 0] - (0.0, 2.0, 0.0)) == pytest.approx(1.0, abs=2e-3)  # on its circle


def test_bodies_by_world_read_world_by_world():
    w = wb.World(worlds=3)
    _ground(w)
    scenes.replicate(w, _tower, 4)
    b = w.bodies_by_world()
    assert len(b) == 12
    p = w.get_positions(b).reshape(3, 4, 3)
    for k in range(3):
        assert np.array_equal(p[k], w.get_positions(w.bodies_in_world(k)))
    assert len(w.bodies_in_world(1, dynamic_only=True)) == 4
    w.create_body(BOX, position=(0.0, 9.0, 0.0), world=2)
    with pytest.raises(wb.InvalidArgumentError, match="different numbers"):
        w.bodies_by_world()


def test_reset_worlds_takes_some_worlds_back_and_leaves_the_others():
    """Three towers with gaps (they settle: every step differs). After 60 steps world 1 is reset to
    the initial snapshot: its rows are the snapshot's, bit for bit; worlds 0 and 2 go on exactly as
    in a run without the reset; and world 1 then replays world 0's first 60 steps bit for bit (its
    pairs forgot their history, as at the start)."""
    def build():
        w = wb.World(worlds=3)
        _ground(w)
        scenes.replicate(w, scenes.tower, 6, gap=0.2, with_ground=False)
        return w

    w, ref = build(), build()
    start = w.save_state()
    one = w.bodies_in_world(1)
    initial = w.get_positions(one)
    first = []
    for _ in range(60):
        w.step(1 / 60)
        ref.step(1 / 60)
        first.append(w.get_positions(w.bodies_in_world(0)))
    assert not np.array_equal(w.get_positions(one), initial)
    w.reset_worlds(np.array([False, True, False]), start)
    assert np.array_equal(w.get_positions(one), initial)
    assert np.all(w.get_linear_velocities(one) == 0)
    for s in range(60):
        w.step(1 / 60)
        ref.step(1 / 60)
        for k in (0, 2):
            assert np.array_equal(w.get_positions(w.bodies_in_world(k)), ref.get_positions(ref.bodies_in_world(k)))
        assert np.array_equal(w.get_positions(one), first[s]), f"step {s}"


def test_reset_worlds_refuses_a_world_whose_bodies_changed():
    w = wb.World(worlds=2)
    _ground(w)
    scenes.replicate(w, _tower, 3)
    start = w.save_state()
    w.step(1 / 60)
    w.create_body(BOX, position=(5.0, 1.0, 0.0), world=1)
    before = w.state_hash()
    with pytest.raises(wb.InvalidArgumentError, match="world 1"):
        w.reset_worlds([0, 1], start)
    assert w.state_hash() == before
    w.reset_worlds(0, start)  # world 0 still holds the snapshot's bodies
    other = wb.World(worlds=2)
    with pytest.raises(wb.InvalidArgumentError, match="another world"):
        w.reset_worlds(0, other.save_state())


def test_a_saved_file_keeps_the_worlds(tmp_path):
    w, _ = _together(BUILDERS[:4], 20)
    path = str(tmp_path / "worlds.npz")
    w.save(path)
    copy = wb.load_world(path)
    assert copy.num_worlds == 4
    for _ in range(30):
        w.step(1 / 60)
        copy.step(1 / 60)
    assert copy.state_hash() == w.state_hash()
    with pytest.raises(wb.InvalidArgumentError, match="4 worlds"):
        wb.World(worlds=3).restore_state(path)


def test_bad_world_arguments_raise_and_change_nothing():
    w = wb.World(worlds=3)
    _ground(w)
    count = w.body_count
    for call, words in [
        (lambda: w.create_body(BOX), "needs world="),
        (lambda: w.create_body(BOX, world=3), "world"),
        (lambda: w.create_body(BOX, world=wb.SHARED_WORLD), "static bodies only"),
        (lambda: w.create_bodies(BOX, 1.0, np.zeros((2, 3))), "needs worlds="),
        (lambda: w.create_bodies(BOX, 1.0, np.zeros((2, 3)), worlds=[0, 1, 2]), "worlds"),
        (lambda: w.create_bodies(BOX, [1.0, 0.0], np.zeros((2, 3)), worlds=[-1, 0]), "static bodies only"),
        (lambda: w.in_world(3), "world"),
        (lambda: w.ray_test((0, 5, 0), (0, -5, 0)), "world="),
        (lambda: w.ray_cast_batch(np.zeros((2, 3)), np.ones((2, 3)), worlds=[0, 5]), "worlds"),
        (lambda: w.bodies_in_world(-1), "world"),
        (lambda: w.reset_worlds([4], w.save_state()), "worlds"),
        (lambda: wb.World(worlds=0), "worlds"),
    ]:
        with pytest.raises(wb.InvalidArgumentError, match=words):
            call()
    assert w.body_count == count
    statics = w.create_bodies(BOX, 0.0, np.zeros((2, 3)))  # static bodies without a world are shared
    assert list(w.bodies_storage.read("world", statics.indices)) == [wb.SHARED_WORLD] * 2
    with w.in_world(2):
        assert w.bodies_storage.read("world", [w.create_body(BOX).index])[0] == 2
        assert w.bodies_storage.read("world", [w.create_body(BOX, mass=0.0).index])[0] == 2
    assert w.default_world is None


def test_render_draws_one_world_or_a_tile_per_world():
    w = wb.World(worlds=2)
    ground = _ground(w)
    a = w.create_body(BOX, position=(-1.5, 0.5, 0.0), world=0, color=(1.0, 0.0, 0.0))
    b = w.create_body(BOX, position=(1.5, 0.5, 0.0), world=1, color=(0.0, 0.0, 1.0))
    cam = wb.Camera(position=(0.0, 3.0, 8.0), target=(0.0, 0.5, 0.0), width=96, height=64)
    everything, ids = wb.render(w, cam, debug_mode=0, return_ids=True)
    assert {a.index, b.index, ground.index} <= set(np.unique(ids).tolist())
    for k, (mine, other) in enumerate(((a, b), (b, a))):
        img, ids = wb.render(w, cam, debug_mode=0, return_ids=True, world_index=k)
        seen = set(np.unique(ids).tolist())
        assert mine.index in seen and ground.index in seen and other.index not in seen
    tiles = wb.render_worlds(w, cam, columns=2)
    assert tiles.shape == (64, 192, 4)
    for k in range(2):
        assert np.array_equal(tiles[:, 96 * k:96 * (k + 1)], wb.render(w, cam, debug_mode=0, world_index=k))
    # debug lines of one world: its boxes' wireframes and contacts, and the shared ground's
    mode = wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_CONTACT_POINTS
    w.step(1 / 60)
    every = w.debug_lines(mode)
    mine = [w.debug_lines(mode, world_index=k) for k in range(2)]
    assert len(mine[0][0]) + len(mine[1][0]) - 12 == len(every[0])  # the ground's 12 edges in both
    for k, sign in ((0, -1.0), (1, 1.0)):  # (the ground's edges are at x = ±20)
        near = mine[k][0][np.abs(mine[k][0][:, 0]) < 19.0]
        assert len(near) >= 12 + 4 and np.all(near[:, 0] * sign > 0.9)  # a box's 12 edges, its 4 contacts
    img0 = wb.render(w, cam, debug_mode=mode, world_index=0)
    img1 = wb.render(w, cam, debug_mode=mode, world_index=1)
    assert not np.array_equal(img0, img1)

    class Drawer(wb.DebugDrawer):  # Bullet's debugDrawWorld of one world: its lines and its points
        def __init__(self):
            self.lines, self.points = [], []

        def draw_line(self, from_, to, color):
            self.lines.append(np.array(from_))

        def draw_contact_point(self, point, normal, distance, lifetime, color):
            self.points.append(np.array(point))

    w.set_debug_mode(mode)
    for k, sign in ((0, -1.0), (1, 1.0)):
        d = Drawer()
        w.set_debug_drawer(d)
        n = w.debug_draw_world(world_index=k)
        assert n == len(mine[k][0]) == len(d.lines) + len(d.points)
        assert len(d.points) == 4 and all(p[0] * sign > 0.9 for p in d.points)  # its box's, not the other's
    with pytest.raises(wb.InvalidArgumentError, match="world_index"):
        w.debug_draw_world(world_index=2)


def test_usd_export_of_one_world_loads_as_that_world_alone(tmp_path):
    """A stage holds one world: UsdRecorder(world_index=k) writes world k's bodies, the shared
    ground and world k's constraints; loaded into a plain World, it steps as world k did (a
    World of several refuses a recorder without world_index)."""
    pytest.importorskip("pxr")
    w, _ = _together([_tower, _pendulum, _pyramid], 1)
    with pytest.raises(wb.InvalidArgumentError, match="world_index"):
        wb.UsdRecorder(w, str(tmp_path / "all.usda"))
    for k, joints in ((0, 0), (1, 1)):
        path = str(tmp_path / f"w{k}.usda")
        rec = wb.UsdRecorder(w, path, world_index=k)
        rec.record()
        rec.save()
        loaded, _ = wb.load_usd(path)
        assert loaded.body_count == 1 + len(w.bodies_in_world(k)) and len(loaded.constraints) == joints
        mine = w.bodies_in_world(k, with_shared=True)
        assert np.allclose(np.sort(loaded.get_positions()[:, 1]), np.sort(w.get_positions(mine)[:, 1]), atol=1e-6)
        saved = w.save_state()  # world k stepped on, here and loaded alone: the same motion
        for _ in range(30):
            w.step(1 / 60)
            loaded.step(1 / 60)
        assert np.allclose(np.sort(loaded.get_positions()[:, 1]), np.sort(w.get_positions(mine)[:, 1]), atol=1e-3)
        w.restore_state(saved)


def test_a_world_built_among_others_steps_as_it_does_alone_among_empty_worlds():
    """Bodies of three worlds made interleaved (a box of world 0, then of 1, then of 2, ...) and
    then pushed now and then: world 0 steps bit for bit as in a run where only its own calls were
    made (its coloring priorities come from its bodies' ranks within it, not from their slots)."""
    rng = np.random.default_rng(11)
    drops = [(int(rng.integers(0, 3)), rng.uniform((-0.8, 0.6, -0.8), (0.8, 5.0, 0.8))) for _ in range(36)]
    pushes = {int(s): (int(rng.integers(0, 3)), rng.uniform(-2, 2, 3)) for s in rng.integers(10, 80, 8)}

    def run(only=None):
        w = wb.World(worlds=3)
        _ground(w)
        for k, p in drops:
            if only is None or k == only:
                w.create_body(BOX, position=p, world=k)
        out = []
        for s in range(90):
            if s in pushes and (only is None or pushes[s][0] == only):
                k, v = pushes[s]
                w.set_linear_velocities(w.bodies_in_world(k)[:1], v[None])
            w.step(1 / 60)
            out.append(w.get_positions(w.bodies_in_world(0)))
        return out

    together, alone = run(), run(only=0)
    for s in range(90):
        assert np.array_equal(together[s], alone[s]), f"step {s}"


def test_shooting_picking_and_destroying_in_one_world():
    """The book's mouse tools take the world they act in: a box shot into world 1, a picker and a
    destroy_at of world 1 find it; world 0's picker over the same pixel finds nothing."""
    w = wb.World(worlds=2)
    _ground(w)
    cam = wb.Camera(position=(0.0, 2.0, 10.0), target=(0.0, 2.0, 0.0), width=64, height=48)
    with pytest.raises(wb.InvalidArgumentError, match="world"):
        w.shoot_box(cam, 32, 24)
    with pytest.raises(wb.InvalidArgumentError, match="world_index"):
        wb.Picker(w, cam)
    box = w.shoot_box(cam, 32, 24, speed=0.0, world=1)
    w.set_positions(box, [(0.0, 2.0, 0.0)])
    assert wb.Picker(w, cam, world_index=0).pick(32, 24) is None
    picker = wb.Picker(w, cam, world_index=1)
    assert picker.pick(32, 24) == box
    picker.release()
    assert not w.destroy_at(cam, 32, 24, world=0) and w.destroy_at(cam, 32, 24, world=1)
    assert not box.is_valid


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5, 6, 7, 8, 9])
def test_worlds_stay_apart_under_random_calls(seed):
    """A small fuzz of four worlds on one spot: random creations (one by one and in batches of
    mixed worlds), destructions, pushes, teleports, joints, resets from a snapshot and steps. After
    every call: no contact pairs two worlds, no island spans two (it found a removed joint's stale
    row linking the reused slots of two worlds), every ray hit is of the ray's world or shared, the
    worlds partition the live bodies, every pose is finite, and a refused call (a joint across
    worlds, a reset of worlds whose bodies changed) changes nothing."""
    rng = np.random.default_rng(seed)
    n = 4
    w = wb.World(worlds=n)
    _ground(w)
    shapes = [BOX, wb.Sphere(0.4), wb.Box((0.3, 0.6, 0.3))]
    snap = w.save_state()

    def place(k):
        return rng.uniform((-1.0, 0.6, -1.0), (1.0, 4.0, 1.0), (k, 3))

    done = {"reset": 0, "hits": 0, "joints": 0}
    for call in range(120):
        live = [w.bodies_in_world(k, dynamic_only=True) for k in range(n)]
        op = rng.choice(["one", "many", "destroy", "push", "teleport", "joint", "reset", "snap", "step", "step"])
        if op == "one":
            w.create_body(shapes[rng.integers(3)], position=place(1)[0], world=int(rng.integers(n)))
        elif op == "many":
            m = int(rng.integers(1, 6))
            w.create_bodies(shapes[rng.integers(3)], 1.0, place(m), worlds=rng.integers(0, n, m))
        elif op == "destroy":
            k = int(rng.integers(n))
            if len(live[k]) > 1 and rng.random() < 0.5:  # a batch (the batch path), else one (the one-body path)
                w.destroy_bodies(live[k][:2])
            elif len(live[k]):
                w.destroy_body(live[k][int(rng.integers(len(live[k])))])
        elif op in ("push", "teleport"):
            k = int(rng.integers(n))
            if len(live[k]):
                if op == "push":
                    w.set_linear_velocities(live[k], rng.uniform(-3, 3, (len(live[k]), 3)))
                else:
                    w.set_positions(live[k][:1], place(1))
        elif op == "joint":
            a = int(rng.integers(n))
            b = a if rng.random() < 0.5 else int(rng.integers(n))
            if len(live[a]) and len(live[b]):
                c = wb.PointToPointConstraint(live[a][0], (0.0, 0.8, 0.0), live[b][-1], (0.0, -0.8, 0.0)) \
                    if live[a][0] != live[b][-1] else None
                if c is not None and a != b:
                    before = w.state_hash()
                    with pytest.raises(wb.InvalidArgumentError, match="worlds"):
                        w.add_constraint(c)
                    assert w.state_hash() == before
                elif c is not None:
                    w.add_constraint(c, disable_collisions_between_linked_bodies=True)
                    done["joints"] += 1
        elif op == "reset":
            if rng.random() < 0.4:  # a fresh snapshot and a step: this reset must succeed
                snap = w.save_state()
                w.step(1 / 60)
            chosen = rng.random(n) < 0.5
            before = w.state_hash()
            try:
                w.reset_worlds(chosen, snap)
                done["reset"] += 1
            except wb.InvalidArgumentError as e:
                assert "holds other bodies" in str(e) and w.state_hash() == before
        elif op == "snap":
            snap = w.save_state()
        else:
            w.step(1 / 60)
        # the invariants
        owner = w.bodies_storage.read("world", np.arange(w.capacity)).astype(int)
        c = w.contacts()
        if len(c):
            oa, ob = owner[c.body_a], owner[c.body_b]
            assert np.all((oa == ob) | (oa < 0) | (ob < 0)), (seed, call, op)
        everyone = w.bodies_storage.live_indices()
        parts = sum(len(w.bodies_in_world(k)) for k in range(n))
        assert parts + int(np.sum(owner[everyone] < 0)) == w.body_count == len(everyone)
        dyn = everyone[w.bodies_storage.read("inv_mass", everyone) > 0]
        # islands: after a step every awake island was found afresh; a sleeping island's label is
        # always a live body of its own world (a destroy wakes the island, a new body takes a free slot)
        awake = dyn[w.bodies_storage.read("awake", dyn).astype(bool)] if op == "step" else dyn[:0]
        asleep = dyn[w.bodies_storage.read("activation_state", dyn) == wb.ISLAND_SLEEPING]
        held = w.bodies_storage.read("island", asleep).astype(int)
        assert np.all(w.bodies_storage.alive[held]) and np.all(owner[held] == owner[asleep]), (seed, call, op)
        labels = w.bodies_storage.read("island", awake).astype(int)
        for lab in np.unique(labels):
            assert len(np.unique(owner[awake[labels == lab]])) == 1, (seed, call, op)
        p = w.positions
        assert np.all(np.isfinite(p))
        rays = rng.uniform((-1.5, 6.0, -1.5), (1.5, 6.0, 1.5), (8, 3)).astype(np.float32)
        worlds = rng.integers(0, n, 8).astype(np.int32)
        hit = w.ray_cast_batch(rays, rays - np.float32([0, 10, 0]), worlds=worlds)
        for i in np.flatnonzero(hit.hit):
            assert owner[hit.body[i]] in (worlds[i], wb.SHARED_WORLD), (seed, call, op)
            done["hits"] += int(owner[hit.body[i]] >= 0)
    assert done["reset"] >= 1 and done["hits"] > 50 and done["joints"] >= 1, done


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_world_steps_alike_while_other_worlds_churn(seed):
    """Boxes dropped one by one into three worlds while worlds 1 and 2 lose bodies now and then (so
    world 0's boxes take freed slots in another order than alone): world 0 steps bit for bit as in
    a run of world 0's calls only. A pair's owner is its body of lower rank in the world, not of
    lower slot, so its manifold is computed from the same side in both runs."""
    def run(only=None):
        rng = np.random.default_rng(seed)
        w = wb.World(worlds=3)
        _ground(w)
        out = []
        for s in range(120):
            k, p = int(rng.integers(3)), rng.uniform((-0.8, 0.6, -0.8), (0.8, 5.0, 0.8))
            r, kk, pick = rng.random(), int(rng.integers(1, 3)), rng.random()
            if s % 3 == 0 and (only is None or k == only):
                w.create_body(BOX, position=p, world=k)
            if r < 0.15 and only is None:
                gone = w.bodies_in_world(kk, dynamic_only=True)
                if len(gone):
                    w.destroy_body(gone[int(pick * len(gone))])
            w.step(1 / 60)
            mine = w.bodies_in_world(0)
            out.append(w.get_positions(mine)[np.argsort(w.bodies_storage.read("world_rank", mine.indices))])
        return out

    together, alone = run(), run(only=0)
    assert len(together[-1]) >= 8
    for s in range(120):
        assert np.array_equal(together[s], alone[s]), f"step {s}"


def test_a_world_steps_alike_when_another_world_overflows_the_buffers():
    """Found by the fuzz's worlds profile: a step whose pairs overflow the pair buffer grows it and
    runs again, and growing dropped every pair's history (warm start, reused manifolds, kept
    colors), as did a body capacity that grew. A pile of 300 overlapping boxes made in world 1 (past
    the body capacity; ~2 000 new pairs, past the pair buffer) must leave world 0 (a tower, boxes
    tumbling onto it) stepping bit for bit as in the run where world 1 stays empty."""
    w = wb.World(worlds=2, initial_capacity=16)
    _ground(w)
    with w.in_world(0):  # (and boxes tumbling onto it: pairs that came in another order than fresh colors)
        _tower(w, 8)
        _tumbling(w)
    tower = w.bodies_in_world(0, dynamic_only=True)
    for _ in range(30):
        w.step(1 / 60)
    start = w.save_state()
    capacity, pairs = w.capacity, w.contacts_buffers.capacity

    def run(pile):
        w.restore_state(start)
        if pile:
            g = np.stack(np.meshgrid(np.arange(10), np.arange(3), np.arange(10), indexing="ij"), -1).reshape(-1, 3)
            w.create_bodies(BOX, 1.0, g * 0.8 + (20.0, 0.6, 20.0), worlds=1)
        out = []
        for _ in range(20):
            w.step(1 / 60)
            out.append(w.get_positions(tower))
        return out

    alone = run(False)
    crowded = run(True)
    assert w.capacity > capacity and w.contacts_buffers.capacity > pairs  # both grew during the run
    assert len(w.contacts()) > 1500
    for s in range(20):
        assert np.array_equal(alone[s], crowded[s]), f"step {s}"


def _crowd(world, k, seed):
    """60 boxes overlapping in a 2 m cube (in world k): more than 32 colors' worth of contacts."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(60, 4))
    return world.create_bodies(BOX, 1.0, rng.uniform((-1.0, 0.6, -1.0), (1.0, 2.6, 1.0), (60, 3)),
                               rotations=q / np.linalg.norm(q, axis=1, keepdims=True), worlds=k)


def test_a_world_of_overflowing_colors_steps_alike_whatever_the_other_worlds_overflow():
    """Found by the fuzz's worlds profile: constraints past the 32 colors share the overflow
    color's batches with the other worlds', and a batch ran a lane in the first pass it fit, so a
    later constraint could run before an earlier one it shares a body with, as the batch boundaries
    fell. With many worlds a lane now runs after every earlier lane it shares a body with (and the
    one-world packing is not used): world 0's crowd steps bit for bit whether world 1 holds a crowd
    that overflows too or a quieter one."""
    def run(seed1):
        w = wb.World(worlds=2, sleeping=False)
        _ground(w)
        mine = _crowd(w, 0, 5)
        _crowd(w, 1, seed1)
        out, overflow = [], 0
        for _ in range(12):
            w.step(1 / 60)
            overflow += int(w.constraint_graph.color_count.numpy()[-1])
            out.append(w.get_positions(mine))
            cb, g = w.contacts_buffers, w.constraint_graph
            first, end = g.batch_start.numpy()[-2:]
            lanes, passes = g.batch_constraint.numpy()[first * 16:end * 16].reshape(-1, 16), cb.batch_lane_pass.numpy()[first:end]
            pairs, dyn = cb.pairs.numpy(), w.bodies_storage.inv_mass.numpy() > 0
            for b in range(end - first):  # every lane after each earlier one it shares a dynamic body with
                for j in range(16):
                    for i in range(j):
                        if lanes[b, i] >= 0 and lanes[b, j] >= 0:
                            shared = {x for x in pairs[lanes[b, i]] if dyn[x]} & set(pairs[lanes[b, j]].tolist())
                            assert not shared or passes[b, j] > passes[b, i], (b, i, j)
        return out, overflow

    a, overflow_a = run(6)
    b, overflow_b = run(7)
    assert overflow_a > 0 and overflow_b > 0 and overflow_a != overflow_b  # both overflow, differently
    for s in range(len(a)):
        assert np.array_equal(a[s], b[s]), f"step {s}"
