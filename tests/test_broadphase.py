"""Broadphase (issue 3): the pairs found equal a brute-force AABB test; static–static never."""

import numpy as np
import pytest

import warpbody as wb
from warpbody.broadphase import SPECULATIVE_DISTANCE


def _brute_pairs(world):
    bp, st = world.broadphase, world.bodies_storage
    lo, hi = bp.aabb_lower.numpy(), bp.aabb_upper.numpy()
    live = st.live_indices()
    inv_m = st.inv_mass.numpy()
    shape = st.shape_type.numpy()
    out = set()
    for i in live:
        for j in live:
            if j <= i or (inv_m[i] == 0 and inv_m[j] == 0):
                continue
            if shape[i] == 4 or shape[j] == 4:
                continue  # planes are tested separately
            if np.all(lo[i] <= hi[j]) and np.all(lo[j] <= hi[i]):
                out.add((int(i), int(j)))
    return out


def test_pairs_match_brute_force_and_skip_static_static(rng):
    w = wb.World(gravity=(0, 0, 0))
    n = 300
    pos = rng.uniform(-6, 6, (n, 3))
    shapes = [[wb.Box((0.4, 0.3, 0.5)), wb.Sphere(0.4), wb.Capsule(0.2, 0.4), wb.Cylinder(0.3, 0.3)][k % 4]
              for k in range(n)]
    masses = np.where(np.arange(n) % 5 == 0, 0.0, 1.0)  # a fifth static: static pairs must vanish
    w.create_bodies(shapes, masses=masses, positions=pos)
    w.step(1 / 60)
    c = w.contacts_buffers
    m = int(c.pair_count.numpy()[0])
    found = {tuple(sorted(map(int, p))) for p in c.pairs.numpy()[:m]}
    assert len(found) == m  # each pair once
    # the step moved nothing (zero gravity, at rest), so the AABBs of the step are still valid
    assert found == _brute_pairs(w)
    inv_m = w.bodies_storage.inv_mass.numpy()
    assert not any(inv_m[a] == 0 and inv_m[b] == 0 for a, b in found)


def test_planes_pair_with_bodies_near_them():
    w = wb.World()
    plane = w.create_body(wb.Plane((0, 1, 0), 0.0), mass=0.0)
    near = w.create_body(wb.Sphere(0.5), mass=1.0, position=(3, 0.5 + SPECULATIVE_DISTANCE / 2, 0))
    far = w.create_body(wb.Sphere(0.5), mass=1.0, position=(0, 5, 0))
    w.step(1 / 60)
    c = w.contacts_buffers
    pairs = {tuple(map(int, p)) for p in c.pairs.numpy()[: int(c.pair_count.numpy()[0])]}
    assert (near.index, plane.index) in pairs
    assert all(far.index not in p for p in pairs)


def test_rows_grow_when_a_body_has_many_neighbours():
    w = wb.World(gravity=(0, 0, 0))
    k = 6
    g = np.stack(np.meshgrid(*[np.arange(k)] * 3, indexing="ij"), -1).reshape(-1, 3) * 0.3
    # the box takes the lowest slot, so it owns (and its row holds) all 216 of its pairs
    w.create_body(wb.Box((2, 2, 2)), mass=1.0, position=(0.75, 0.75, 0.75))
    w.create_bodies(wb.Sphere(0.1), masses=1.0, positions=g)
    row0 = w.broadphase.row_capacity
    w.step(1 / 60)
    assert w.broadphase.row_capacity > row0 >= 16
    assert int(w.contacts_buffers.pair_count.numpy()[0]) >= k**3


def _support_half(shape, R):
    """Half extents of the world AABB of a shape turned by R, from its support function
    h_k = max over the shape of e_k · x (numpy, independent of the kernels)."""
    if isinstance(shape, wb.Box):
        return np.abs(R) @ np.asarray(shape.half_extents)
    if isinstance(shape, wb.Sphere):
        return np.full(3, shape.radius)
    ay = R[:, 1]  # the shape's y axis in the world
    if isinstance(shape, wb.Capsule):  # a segment of half length h swept by a ball
        return np.abs(ay) * shape.half_height + shape.radius
    if isinstance(shape, wb.Cylinder):  # the segment plus a disc of radius r normal to ay
        return np.abs(ay) * shape.half_height + shape.radius * np.sqrt(np.maximum(1.0 - ay**2, 0.0))
    raise TypeError(shape)


def _tight_aabbs(world):
    """Each live body's AABB at rest, from its pose: the shape's support + the speculative margin."""
    from reference import rotation_matrix

    out = {}
    for b in world.bodies:
        if isinstance(b.shape, wb.Plane):
            continue
        half = _support_half(b.shape, rotation_matrix(b.rotation)) + SPECULATIVE_DISTANCE
        out[b.index] = (b.position - half, b.position + half)
    return out


def _surface_points(shape, R, x, k=400, rng=np.random.default_rng(7)):
    """Points on the shape's surface (world): a cross-check of _support_half that shares no formula."""
    u = rng.normal(size=(k, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if isinstance(shape, wb.Box):
        he = np.asarray(shape.half_extents)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * he
        local = np.concatenate([u / np.max(np.abs(u) / he, axis=1, keepdims=True), corners])
    elif isinstance(shape, wb.Sphere):
        local = shape.radius * u
    elif isinstance(shape, wb.Capsule):
        local = shape.radius * u + np.outer(np.sign(u[:, 1]) * shape.half_height, [0, 1, 0])
    else:
        ang = rng.uniform(0, 2 * np.pi, k)
        y = rng.choice([-1.0, 1.0], k) * shape.half_height
        local = np.stack([shape.radius * np.cos(ang), y, shape.radius * np.sin(ang)], 1)
    return local @ R.T + x


def test_aabbs_of_every_shape_at_any_rotation_equal_their_support(rng):
    """The broadphase's AABBs, body by body, against the numpy support function (not the engine
    against itself), checked in turn against points sampled on each surface."""
    from reference import rotation_matrix

    w = wb.World(gravity=(0, 0, 0))
    n = 80
    shapes = [[wb.Box((0.4, 0.3, 0.5)), wb.Sphere(0.4), wb.Capsule(0.2, 0.6), wb.Cylinder(0.35, 0.25)][k % 4]
              for k in range(n)]
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    grid = np.stack(np.meshgrid(np.arange(5), np.arange(4), np.arange(4), indexing="ij"), -1).reshape(-1, 3)
    pos = 3.0 * grid + rng.uniform(-0.5, 0.5, (n, 3))  # apart: no contact moves them
    w.create_bodies(shapes, masses=1.0, positions=pos, rotations=q)
    w.step(1 / 60)  # at rest in zero gravity: the step's AABBs are the bodies' own
    lo, hi = w.broadphase.aabb_lower.numpy(), w.broadphase.aabb_upper.numpy()
    for b in w.bodies:
        R = rotation_matrix(b.rotation)
        half = _support_half(b.shape, R) + SPECULATIVE_DISTANCE
        np.testing.assert_allclose(lo[b.index], b.position - half, atol=2e-5, err_msg=repr(b.shape))
        np.testing.assert_allclose(hi[b.index], b.position + half, atol=2e-5, err_msg=repr(b.shape))
        pts = _surface_points(b.shape, R, b.position)
        assert np.all(pts >= lo[b.index] + SPECULATIVE_DISTANCE - 1e-4)
        assert np.all(pts <= hi[b.index] - SPECULATIVE_DISTANCE + 1e-4)
        # tight: the sampled surface reaches within 3 % of the half extent on every side
        span = pts.max(axis=0) - pts.min(axis=0)
        assert np.all(span >= 0.94 * 2 * (half - SPECULATIVE_DISTANCE))


def test_sleeping_and_static_bodies_keep_tight_aabbs_without_recomputing():
    w = wb.World(gravity=(0.0, -9.81, 0.0))
    t = wb.scenes.tower(w, 3)
    ground = t.static[0]
    # a body far away that never sleeps keeps the broadphase running
    awake = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(40.0, 0.5, 40.0))
    awake.activation_state = wb.DISABLE_DEACTIVATION
    for _ in range(200):
        w.step(1 / 60)
    assert w.awake_count == 1
    bp = w.broadphase
    # only the awake body is on the list whose AABBs are recomputed each step
    assert bp.awake_list.numpy()[: int(bp.awake_count.numpy()[0])].tolist() == [awake.index]
    lo, hi = bp.aabb_lower.numpy(), bp.aabb_upper.numpy()
    for i, (want_lo, want_hi) in _tight_aabbs(w).items():
        if i == awake.index:
            continue
        np.testing.assert_allclose(lo[i], want_lo, atol=1e-5)
        np.testing.assert_allclose(hi[i], want_hi, atol=1e-5)
    # a static body moved by hand: its AABB follows at the next step
    ground.position = ground.position + np.array([0.0, -0.5, 0.0])
    w.step(1 / 60)
    want_lo, want_hi = _tight_aabbs(w)[ground.index]
    np.testing.assert_allclose(bp.aabb_lower.numpy()[ground.index], want_lo, atol=1e-5)
    np.testing.assert_allclose(bp.aabb_upper.numpy()[ground.index], want_hi, atol=1e-5)


def _owned_pairs_brute_force(lo, hi, inv_m, awake, shape, live):
    """Every pair the broadphase must report from these AABBs: some body awake and dynamic,
    overlapping boxes, never sleeping–sleeping, static–static or static–sleeping."""
    live = np.asarray([i for i in live if shape[i] != 4])  # planes are tested separately
    moving = (inv_m[live] > 0) & (awake[live] != 0)
    l, h = lo[live], hi[live]
    overlap = np.all((l[:, None, :] <= h[None, :, :]) & (l[None, :, :] <= h[:, None, :]), axis=2)
    wanted = overlap & (moving[:, None] | moving[None, :])
    a, b = np.nonzero(np.triu(wanted, 1))
    return {(int(min(live[x], live[y])), int(max(live[x], live[y]))) for x, y in zip(a, b)}


def test_pairs_stay_exact_while_the_tree_is_not_refitted():
    """A few awake bodies among sleeping ones: the tree is not refitted (its moved leaves are on
    the dirty list, tested by brute force), and every pair is still found exactly once, with
    bodies that moved and fell asleep since the last refit too; past the threshold the tree is
    refitted and the pairs stay exact."""
    rng = np.random.default_rng(7)
    w = wb.World(gravity=(0, 0, 0), use_graph=False)
    w.deactivation_time = 0.05
    g = np.stack(np.meshgrid(np.arange(10), np.arange(10), indexing="ij"), -1).reshape(-1, 2) * 1.3
    boxes = w.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0,
                            positions=np.c_[g[:, 0], np.zeros(len(g)), g[:, 1]])
    w.create_body(wb.Box((8, 0.5, 0.5)), mass=0.0, position=(6.0, 0.0, -2.0))  # a static wall
    # balls pass along the gaps between the rows: their boxes overlap the boxes' boxes all the way
    lanes = 0.65 + 1.3 * np.arange(5)
    balls = w.create_bodies(wb.Sphere(0.12), masses=1.0, positions=np.c_[np.full(5, -1.0), np.zeros(5), lanes],
                            linear_velocities=np.tile((3.0, 0.0, 0.0), (5, 1)))
    drifting, pushed, resting = boxes[:5], boxes[5:15], boxes[15:]
    w.set_activation_states(balls, wb.DISABLE_DEACTIVATION)
    w.set_activation_states(drifting, wb.DISABLE_DEACTIVATION)
    w.set_linear_velocities(drifting, np.tile((0.0, 0.02, 0.0), (5, 1)))  # out of the plane: no contacts
    w.set_linear_velocities(pushed, rng.normal(0.0, 0.05, (10, 3)))
    w.set_sleeping_thresholds(boxes, linear=5.0, angular=5.0)  # the pushed ones fall asleep at once
    w.set_activation_states(resting, wb.ISLAND_SLEEPING)
    bp, st, c = w.broadphase, w.bodies_storage, w.contacts_buffers
    find = bp.find_pairs
    checked = []

    def find_and_check(*args):
        find(*args)
        n = int(c.pair_count.numpy()[0])
        found = [tuple(sorted(map(int, p))) for p in c.pairs.numpy()[:n]]
        assert len(set(found)) == n  # each pair once
        want = _owned_pairs_brute_force(bp.aabb_lower.numpy(), bp.aabb_upper.numpy(), st.inv_mass.numpy(),
                                        st.awake.numpy(), st.shape_type.numpy(), st.live_indices())
        assert set(found) == want
        dirty = bp.leaf_dirty.numpy()
        asleep_and_stale = int(np.sum((st.awake.numpy()[pushed.indices] == 0) & (dirty[pushed.indices] != 0)))
        checked.append((n, int(bp.dirty_count.numpy()[0]), int(bp.refit_count.numpy()[0]), asleep_and_stale))

    bp.find_pairs = find_and_check
    for _ in range(90):
        w.step(1 / 60)
    assert all(refits == 0 for _, _, refits, _ in checked)  # the stale tree served every query
    assert max(d for _, d, _, _ in checked) >= 20  # balls, drifting and pushed boxes were dirty
    assert checked[-1][3] == len(pushed)  # the pushed boxes sleep with stale leaves
    assert min(n for n, _, _, _ in checked[10:90]) >= 10  # each ball pairs with the boxes on both sides
    # set every box moving: the dirty list outgrows the threshold and the tree is refitted
    w.set_linear_velocities(boxes, rng.normal(0.0, 0.05, (len(boxes), 3)))
    for _ in range(3):
        w.step(1 / 60)
    assert checked[-1][2] > 0


def test_a_body_the_host_takes_out_of_the_simulation_keeps_an_aabb_around_it():
    """A box knocked 18 cm in one step (past the swept box it had at that step's start), then set
    DISABLE_SIMULATION: its AABB follows it there, so a probe still stops at its face."""
    w = wb.World(gravity=(0, 0, 0))
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0, 0))
    ball = w.create_body(wb.Sphere(0.25), mass=5.0, position=(-1.2, 0, 0), linear_velocity=(20.0, 0, 0))
    probe = w.create_body(wb.Sphere(0.1), mass=1.0, position=(1.4, 0, 0))
    w.set_activation_states([box, probe], wb.DISABLE_DEACTIVATION)
    for _ in range(2):
        w.step(1 / 60)
    assert box.position[0] > 0.15  # knocked within one step
    w.set_activation_states([box, ball], wb.DISABLE_SIMULATION)
    face = box.position[0] + 0.5
    probe.linear_velocity = (-1.0, 0, 0)
    deepest = 0.0
    for _ in range(60):
        w.step(1 / 60)
        deepest = max(deepest, face - (probe.position[0] - 0.1))
    assert deepest < 0.005


def _touching(world, a, b):
    c = world.contacts()
    return bool(np.any(((c.body_a == a.index) & (c.body_b == b.index)) | ((c.body_a == b.index) & (c.body_b == a.index))))


def _pairs(world):
    c = world.contacts_buffers
    return c.pairs.numpy()[: int(c.pair_count.numpy()[0])].copy()


def _each_step_twice(w, steps, act=lambda i: None):
    """Steps w, each twice from the same state: with the rows the world kept, and after a restore
    (which makes every body find its row again); the two must agree bit for bit."""
    for i in range(steps):
        act(i)
        snap = w.save_state()
        w.step(1 / 60)
        kept, kept_pairs = w.state_hash(), _pairs(w)
        w.restore_state(snap)
        w.step(1 / 60)
        assert w.state_hash() == kept, f"step {i}"
        np.testing.assert_array_equal(_pairs(w), kept_pairs, err_msg=f"step {i}")


def test_rows_kept_from_step_to_step_give_the_step_fresh_rows_give():
    """Each awake body keeps its row of candidate pairs while no box or awake state near it
    changed. A pile of 60 falls and settles (enough moving bodies that the tree is refitted, so
    neighbours are found through it as well as through the dirty list), then a ball hits it."""
    w = wb.World()
    wb.scenes.pile(w, 60, inner_half=2.0)
    _each_step_twice(w, 260, lambda i: i == 170 and w.create_body(
        wb.Sphere(0.3), mass=5.0, position=(0.0, 3.0, -1.5), linear_velocity=(0.0, -2.0, 8.0)))


def test_kept_rows_follow_a_wake_in_place():
    """A sleeping pile woken by a dropped ball: its bodies wake where they slept (their boxes do
    not change), and their rows and their neighbours' must be found again. 25 boxes kept awake on
    a stand nearby make the wake a minority of the awake bodies (when most bodies changed, every
    row is found again instead)."""
    w = wb.World()
    scene = wb.scenes.pile(w, 20, inner_half=2.0)
    w.create_body(wb.Box((4.0, 0.5, 4.0)), mass=0.0, position=(20.0, -0.5, 0.0))
    grid = np.stack(np.meshgrid(np.arange(5), np.arange(5), indexing="ij"), -1).reshape(-1, 2) * 1.5
    others = w.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0,
                             positions=np.column_stack([17.0 + grid[:, 0], np.full(25, 0.5), -3.0 + grid[:, 1]]))
    w.set_activation_states(others, wb.DISABLE_DEACTIVATION)
    for _ in range(340):
        w.step(1 / 60)
    assert np.all(w.get_activation_states(scene.dynamic) == wb.ISLAND_SLEEPING)
    w.create_body(wb.Sphere(0.3), mass=5.0, position=(0.3, 8.0, 0.2), linear_velocity=(0.0, -6.0, 0.0))
    _each_step_twice(w, 80)
    assert np.any(w.get_activation_states(scene.dynamic) == wb.ACTIVE_TAG)


def test_a_resting_world_finds_no_pair_again():
    """Bodies at rest keep their boxes (they jitter inside them), so no row is found again."""
    w = wb.World(sleeping=False)
    wb.scenes.islands(w, 4, 4)
    for _ in range(90):
        w.step(1 / 60)
    pairs = _pairs(w)
    for _ in range(30):
        w.step(1 / 60)
        assert int(w.broadphase.change_count.numpy()[0]) == 0
    np.testing.assert_array_equal(_pairs(w), pairs)


def test_filters_and_joint_links_changed_between_steps_reach_kept_rows():
    w = wb.World(gravity=(0, 0, 0), sleeping=False)
    a = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 2, 0))
    b = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(1.0, 2, 0))  # faces touching
    for _ in range(5):
        w.step(1 / 60)
    assert _touching(w, a, b)
    b.collision_mask = 0
    w.step(1 / 60)
    assert not _touching(w, a, b)
    b.collision_mask = wb.ALL_FILTER
    w.step(1 / 60)
    assert _touching(w, a, b)
    c = w.add_constraint(wb.Generic6DofConstraint(a, wb.Transform((0.5, 0, 0)), b, wb.Transform((-0.5, 0, 0))),
                         disable_collisions_between_linked_bodies=True)
    w.step(1 / 60)
    assert not _touching(w, a, b)
    w.remove_constraint(c)
    w.step(1 / 60)
    assert _touching(w, a, b)


def test_ignore_collision_check_lets_a_pair_pass_through_and_follows_the_slots():
    """Bullet's setIgnoreCollisionCheck: the pair forms no contacts (the upper box falls through the
    lower onto the ground), every other pair still does, it can be undone, it is kept by a
    snapshot and it goes with either body (a new body in a freed slot collides as usual)."""
    world = wb.World()
    wb.scenes.ground(world)
    low = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0, 0.5, 0))
    high = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0, 2.0, 0))
    third = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0, 4.0, 0))
    low.set_ignore_collision_check(high)
    assert not low.check_collide_with(high) and not high.check_collide_with(low)
    assert low.check_collide_with(third)
    state = world.save_state()
    for _ in range(120):
        world.step(1 / 60)
    assert high.position[1] == pytest.approx(0.5, abs=0.02)  # through low, onto the ground
    assert third.position[1] == pytest.approx(1.5, abs=0.02)  # on both, which overlap
    world.restore_state(state)
    assert not low.check_collide_with(high)
    low.set_ignore_collision_check(high, False)
    assert low.check_collide_with(high)
    for _ in range(120):
        world.step(1 / 60)
    assert high.position[1] == pytest.approx(1.5, abs=0.02)  # on low now
    world.restore_state(state)  # ignoring again, as saved
    assert not low.check_collide_with(high)
    slot = low.index
    world.destroy_body(low)
    world.step(1 / 60)
    again = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(3.0, 0.5, 0.0))
    assert again.index == slot and again.check_collide_with(high)
    for bad, err in ((lambda: high.set_ignore_collision_check(high), wb.InvalidArgumentError),
                     (lambda: high.set_ignore_collision_check("box"), wb.InvalidHandleError),
                     (lambda: high.set_ignore_collision_check(wb.World().create_body(wb.Sphere(1.0))),
                      wb.InvalidHandleError),
                     (lambda: high.set_ignore_collision_check(third, "yes"), wb.InvalidArgumentError),
                     (lambda: high.check_collide_with(low), wb.InvalidHandleError)):
        with pytest.raises(err):
            bad()
    assert high.check_collide_with(third)
    weld = world.add_constraint(wb.FixedConstraint(high, third), disable_collisions_between_linked_bodies=True)
    assert not high.check_collide_with(third) and not third.check_collide_with(high)  # a joint's pair
    world.remove_constraint(weld)
    assert high.check_collide_with(third)
