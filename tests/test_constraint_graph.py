"""Graph coloring invariants (issue 3): a color never holds two constraints on one dynamic body."""

import math

import numpy as np
import pytest

import warpbody as wb
from warpbody import scenes
from warpbody.kernels.constraint_graph import BATCH_LANES, NO_COLOR, OVERFLOW_COLOR


def _check_independent(w):
    g, c = w.constraint_graph, w.contacts_buffers
    n = int(c.pair_count.numpy()[0])
    color = g.constraint_color.numpy()[:n]
    active = c.constraint_active.numpy()[:n] != 0
    pairs = c.pairs.numpy()[:n]
    inv_m = w.bodies_storage.inv_mass.numpy()
    for k in np.unique(color[active]):
        bodies = pairs[active & (color == k)].ravel()
        bodies = bodies[inv_m[bodies] > 0]
        assert len(bodies) == len(np.unique(bodies)), f"color {k} shares a body"
    assert g.color_count.numpy()[:33].sum() == active.sum()
    return {tuple(sorted(p)): int(k) for p, k, a in zip(pairs, color, active) if a}


def test_colors_are_independent_sets_and_cover_everything():
    w = wb.World()
    scenes.pyramid(w, 12)
    for _ in range(3):
        w.step(1 / 60)
    colors = _check_independent(w)
    from warpbody.kernels.constraint_graph import OVERFLOW_COLOR

    assert all(0 <= k < OVERFLOW_COLOR for k in colors.values())  # a pyramid needs no overflow color
    used = int(w.constraint_graph.graph_state.numpy()[2])
    assert used <= 12  # near the graph's max degree, not one color per constraint


def test_pairs_keep_their_color_and_new_pairs_fit_around_them():
    w = wb.World(sleeping=False)
    scenes.pyramid(w, 10)
    top = max(b.position[1] for b in w.bodies)
    w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0.3, top + 3.0, 0.0))  # falls in later
    for _ in range(5):
        w.step(1 / 60)
    before = _check_independent(w)
    w.step(1 / 60)
    assert _check_independent(w) == before  # at rest: every pair keeps its color
    for _ in range(60):  # the box lands: its new pairs are colored around the kept ones
        w.step(1 / 60)
        now = _check_independent(w)
    assert len(now) > len(before)
    kept = [p for p in before if p in now]
    assert len(kept) > 0.9 * len(before)
    assert sum(before[p] == now[p] for p in kept) > 0.9 * len(kept)
    # bodies coming or going: colored afresh, and still independent
    w.destroy_body(w.bodies[-1])
    w.step(1 / 60)
    _check_independent(w)


# ------------------------------------------------------------------------------------------------
# The invariant every scene must keep: within one color (and within one pass of a batch's lanes)
# no two constraints move the same dynamic body. On the CPU a break is silent (threads of a color
# run one after another); on CUDA it is a data race. Checked in numpy over the engine's buffers.


def _shares_a_body(bodies, dynamic):
    """Whether a dynamic body appears twice among the (k, 2) ``bodies`` (``dynamic`` masks them)."""
    b = bodies[dynamic]
    return len(b) != len(np.unique(b))


def _check_contact_colors(w):
    """Contacts: colors 0..31 and each batch pass are independent sets, everything active has a
    color. Returns how many constraints sit in real (parallel) colors."""
    g, c = w.constraint_graph, w.contacts_buffers
    n = int(c.pair_count.numpy()[0])
    color = g.constraint_color.numpy()[:n]
    active = c.constraint_active.numpy()[:n] != 0
    pairs = c.pairs.numpy()[:n]
    dyn = w.bodies_storage.inv_mass.numpy()[pairs] > 0
    assert np.all((color[active] >= 0) & (color[active] <= OVERFLOW_COLOR))
    assert np.all(color[~active] == NO_COLOR)
    for k in np.unique(color[active & (color < OVERFLOW_COLOR)]):
        sel = active & (color == k)
        assert not _shares_a_body(pairs[sel], dyn[sel]), f"color {k} shares a body"
    counts = g.color_count.numpy()
    assert np.array_equal(counts, np.bincount(color[active], minlength=OVERFLOW_COLOR + 1))
    # the solver's view: each batch holds constraints of one color, and the lanes of one pass
    # (every lane, outside the overflow color) share no body this step
    bstart = g.batch_start.numpy()
    lanes = g.batch_constraint.numpy()[:bstart[-1] * BATCH_LANES].reshape(-1, BATCH_LANES)
    lane_pass = c.batch_lane_pass.numpy()[:bstart[-1]]
    ba, bb = c.batch_body_a.numpy()[:bstart[-1]], c.batch_body_b.numpy()[:bstart[-1]]
    ma, mb = c.batch_inv_mass_a.numpy()[:bstart[-1]], c.batch_inv_mass_b.numpy()[:bstart[-1]]
    size = c.manifold_point_count.numpy()
    points = c.batch_point_count.numpy()
    seen = []
    for col in range(OVERFLOW_COLOR + 1):
        in_color = lanes[bstart[col]:bstart[col + 1]].ravel()
        in_color = in_color[in_color >= 0]
        if col < OVERFLOW_COLOR:  # largest manifolds first, so that a batch's lanes have alike sizes
            assert np.all(np.diff(size[in_color]) <= 0), f"color {col} is not ordered by size"
        for bt in range(bstart[col], bstart[col + 1]):
            full = lanes[bt] >= 0
            seen.extend(lanes[bt][full])
            assert points[bt] == size[lanes[bt][full]].max()  # the solver runs a batch to its largest lane
            assert np.all(color[lanes[bt][full]] == col)
            assert np.array_equal(ba[bt][full], pairs[lanes[bt][full], 0])
            assert np.array_equal(bb[bt][full], pairs[lanes[bt][full], 1])
            if col < OVERFLOW_COLOR:
                assert np.all(lane_pass[bt][full] == 0)
            for p in np.unique(lane_pass[bt][full]):
                sel = full & (lane_pass[bt] == p)
                bodies = np.stack([ba[bt][sel], bb[bt][sel]], axis=1)
                dynamic = np.stack([ma[bt][sel] > 0, mb[bt][sel] > 0], axis=1)
                assert not _shares_a_body(bodies, dynamic), f"batch {bt} pass {p} shares a body"
    assert sorted(seen) == sorted(np.flatnonzero(active))  # every active constraint is solved once
    return int(np.sum(active & (color < OVERFLOW_COLOR)))


def test_a_serial_chain_of_contacts_runs_each_batch_in_one_pass():
    """A tower of 20 (20 contacts: one serial color): its contacts are packed so that no batch holds
    two sharing a box (in constraint order every other lane did, and each batch took two passes),
    every contact still solved once."""
    w = wb.World(sleeping=False)
    scenes.tower(w, 20)
    for _ in range(3):
        w.step(1 / 60)
    g, c = w.constraint_graph, w.contacts_buffers
    bstart = g.batch_start.numpy()
    assert bstart[OVERFLOW_COLOR] == 0 and bstart[-1] == 2  # everything serial: 20 contacts in 2 batches
    lanes = g.batch_constraint.numpy()[:2 * BATCH_LANES].reshape(2, BATCH_LANES)
    assert sorted(lanes[lanes >= 0]) == list(range(20))
    assert list(c.batch_passes.numpy()[:2]) == [1, 1]
    _check_contact_colors(w)


def _check_joint_colors(w):
    """Joints: the host's greedy colors, as the solver reads them (``order`` grouped by color,
    ``bodies`` per row), share no dynamic body within a color. Returns the number of colors."""
    js = w.joint_storage
    js.sync()  # rows edited since the last step reach the device at the next one; upload them now
    n = js.count
    if n == 0:
        assert js.colors == []
        return 0
    bodies = js.bodies.numpy()[:n]
    host = [(cn.body_a.index, -1 if cn.body_b is None else cn.body_b.index) for cn in js.constraints]
    assert np.array_equal(bodies, np.array(host))  # the rows the solver reads are the constraints'
    inv_m = w.bodies_storage.inv_mass.numpy()
    dyn = (bodies >= 0) & (inv_m[np.maximum(bodies, 0)] > 0)
    order = js.order.numpy()[:n]
    assert sorted(order) == list(range(n))  # every joint in exactly one color
    begin = 0
    for start, count in js.colors:
        assert start == begin and count > 0  # colors tile the order array
        sel = order[start:start + count]
        assert not _shares_a_body(bodies[sel], dyn[sel]), f"joint color at {start} shares a body"
        begin += count
    assert begin == n
    ranges = js.color_ranges.numpy()  # what the kernels read: the colors, then empty slots
    assert js.color_slots == len(ranges) >= len(js.colors)
    assert np.array_equal(ranges[: len(js.colors)], np.array(js.colors).reshape(-1, 2))
    assert not ranges[len(js.colors):].any()
    return len(js.colors)


def _push_first_domino(w, s):
    s.dynamic[0].angular_velocity = (0.0, 0.0, -3.0)


# (builder, steps, check every, least constraints in parallel colors); sizes chosen so most scenes
# have more than SERIAL_LIMIT (32) contacts, which the coloring then really colors
_SCENES = {
    "tower": (lambda w: scenes.tower(w, 40), 40, 10, 33),
    "pyramid": (lambda w: scenes.pyramid(w, 12), 20, 5, 33),
    "pile": (lambda w: scenes.pile(w, 200), 90, 10, 33),
    "islands": (lambda w: scenes.islands(w, 4, 4), 30, 10, 33),
    "dominoes": (lambda w: scenes.dominoes(w, 40), 150, 15, 33),
    "chapter4": (lambda w: scenes.chapter4(w), 120, 20, 0),  # 2 contacts at most: solved serially
    "joint_grid": (lambda w: scenes.joint_grid(w, 10), 30, 10, 0),  # no contacts, 190 joints
    "spheres_and_cylinders": (lambda w: scenes.spheres_and_cylinders(w, 40), 30, 10, 33),
}


@pytest.mark.parametrize("name", sorted(_SCENES))
def test_every_scene_keeps_colors_independent(name):
    build, steps, every, least = _SCENES[name]
    w = wb.World(sleeping=False)
    s = build(w)
    if name == "dominoes":
        _push_first_domino(w, s)
    parallel = 0
    for k in range(steps):
        w.step(1 / 60)
        if (k + 1) % every == 0:
            parallel = max(parallel, _check_contact_colors(w))
            _check_joint_colors(w)
    assert parallel >= least  # the check saw colored constraints, not only the serial path
    if name == "joint_grid":
        assert _check_joint_colors(w) >= 4  # a grid node has 4 joints: at least 4 colors


def _hub_world(hub_as):
    """Five bodies jointed to one hub (hub as body a or as body b), plus the hub welded to the
    world: six joints on one body, so six colors."""
    w = wb.World(gravity=(0, 0, 0), sleeping=False)
    hub = w.create_body(wb.Sphere(0.2), mass=1.0, position=(0, 2, 0))
    spokes = [w.create_body(wb.Sphere(0.1), mass=1.0, position=(math.cos(t), 2, math.sin(t)))
              for t in np.linspace(0, 2 * math.pi, 5, endpoint=False)]
    joints = [wb.FixedConstraint(hub)]
    for s in spokes:
        joints.append(wb.PointToPointConstraint(hub, (0, 0, 0), s) if hub_as == "a"
                      else wb.PointToPointConstraint(s, (0, 0, 0), hub))
    w.add_constraints(joints, disable_collisions_between_linked_bodies=True)
    return w, hub, spokes, joints


@pytest.mark.parametrize("hub_as", ["a", "b"])
def test_joints_on_one_hub_get_one_color_each(hub_as):
    w, hub, spokes, joints = _hub_world(hub_as)
    assert _check_joint_colors(w) == 6  # every joint touches the hub
    w.step(1 / 60)
    assert _check_joint_colors(w) == 6
    # removing one recolors, still independent; a chain off a spoke adds no color
    w.remove_constraint(joints[2])
    tip = w.create_body(wb.Sphere(0.1), mass=1.0, position=(2, 2, 0))
    w.add_constraint(wb.PointToPointConstraint(tip, (0, 0, 0), spokes[0]))
    assert _check_joint_colors(w) == 5
    w.step(1 / 60)
    _check_joint_colors(w)


def test_random_joint_graph_colors_are_independent_and_statics_never_conflict(rng):
    w = wb.World(gravity=(0, 0, 0), sleeping=False)
    bodies = w.create_bodies(wb.Sphere(0.1), masses=1.0, positions=rng.uniform(-3, 3, (40, 3)))
    joints = []
    for _ in range(120):  # random endpoints: either side may be the busy one
        i, k = rng.choice(40, 2, replace=False)
        joints.append(wb.PointToPointConstraint(bodies[int(i)], (0, 0, 0), bodies[int(k)]))
    w.add_constraints(joints, disable_collisions_between_linked_bodies=True)
    degree = np.bincount(np.array([(j.body_a.index, j.body_b.index) for j in joints]).ravel())
    colors = _check_joint_colors(w)
    assert degree.max() <= colors <= 2 * degree.max() - 1  # greedy: at most 2Δ − 1
    w.step(1 / 60)
    _check_joint_colors(w)

    # joints to a static body (or the world) do not conflict there: one color holds them all
    w2 = wb.World(gravity=(0, 0, 0), sleeping=False)
    anchor = w2.create_body(wb.Box((0.5,) * 3), mass=0.0, position=(0, -5, 0))
    balls = w2.create_bodies(wb.Sphere(0.1), masses=1.0, positions=rng.uniform(-3, 3, (10, 3)))
    w2.add_constraints([wb.PointToPointConstraint(b, (0, 0, 0), anchor) for b in balls]
                       + [wb.PointToPointConstraint(b) for b in balls[:5]])
    assert _check_joint_colors(w2) == 2


def test_adding_and_removing_joints_recolors_only_them_and_recaptures_nothing(rng):
    """Issue 18: add_constraint colored the whole joint graph again on the host (60 ms on the
    19 900-joint grid) and the step after it re-captured the graph (2× a step). A joint added now
    takes the lowest color free on its bodies, the others keep theirs, and the colors' ranges and
    the linked pairs are device buffers written in place. Random adds and removes on a grid: the
    colors stay independent, the linked pairs' collisions stay off (and come back when the joint
    goes), the captured graph is the same object throughout, and a snapshot taken after the edits
    replays bit-exactly."""
    w = wb.World(sleeping=False)
    s = scenes.joint_grid(w, 12)
    w.step(1 / 60)
    graph = w.pipeline.graph
    colors0 = _check_joint_colors(w)
    nodes = [b for b in s.dynamic]
    added = []
    for k in range(40):
        if added and rng.random() < 0.4:
            w.remove_constraint(added.pop(rng.integers(len(added))))
        else:
            a, b = rng.choice(len(nodes), 2, replace=False)
            pa, pb = np.asarray(nodes[a].position), np.asarray(nodes[b].position)
            c = wb.PointToPointConstraint(nodes[a], tuple(0.5 * (pb - pa)), nodes[b], tuple(0.5 * (pa - pb)))
            w.add_constraint(c, disable_collisions_between_linked_bodies=True)
            added.append(c)
        n = _check_joint_colors(w)
        assert n <= colors0 + 4
        w.step(1 / 60)
        assert w.pipeline.graph is graph, f"edit {k} re-captured the step"
    js = w.joint_storage
    keys = js.linked_keys.numpy()[: js.linked_count]
    cap = w.capacity
    want = sorted(min(c.body_a.index, c.body_b.index) * cap + max(c.body_a.index, c.body_b.index)
                  for c in js.constraints if c.disable_collisions and c.body_b is not None)
    assert keys.tolist() == want and int(js.linked_counts.numpy()[0]) == len(want)
    snap = w.save_state()
    for _ in range(10):
        w.step(1 / 60)
    h = w.state_hash()
    w.restore_state(snap)
    for _ in range(10):
        w.step(1 / 60)
    assert w.state_hash() == h


def test_the_overflow_color_is_in_constraint_order_whatever_order_the_scatter_left():
    """60 boxes overlapping in a 2 m cube need more than 32 colors. The overflow color's constraints
    are solved one pass after another in their batches' order, so that order must not depend on
    the scatter's atomic cursor (on CUDA it varies from run to run): order_overflow puts them back
    in constraint order from any permutation, batches included."""
    w = wb.World(sleeping=False)
    scenes.ground(w)
    rng = np.random.default_rng(5)
    q = rng.normal(size=(60, 4))
    w.create_bodies(wb.Box((0.5, 0.5, 0.5)), 1.0, rng.uniform((-1.0, 0.6, -1.0), (1.0, 2.6, 1.0), (60, 3)),
                    rotations=q / np.linalg.norm(q, axis=1, keepdims=True))
    w.step(1 / 60)
    g, cb = w.constraint_graph, w.contacts_buffers
    n = int(g.color_count.numpy()[OVERFLOW_COLOR])
    assert n > 64  # (past pack_overflow's limit: the lanes keep the color's order)
    start = int(g.color_start.numpy()[OVERFLOW_COLOR])
    first, end = (int(x) for x in g.batch_start.numpy()[OVERFLOW_COLOR:OVERFLOW_COLOR + 2])
    order = g.color_order.numpy()[start:start + n].copy()
    lanes = g.batch_constraint.numpy()[first * BATCH_LANES:end * BATCH_LANES].copy()
    color = g.constraint_color.numpy()
    assert np.all(np.diff(order) > 0) and np.all(color[order] == OVERFLOW_COLOR)
    assert np.array_equal(lanes[:n], order) and np.all(lanes[n:] == -1)
    scrambled = rng.permutation(order)  # what a GPU's atomics may leave
    o, b = g.color_order.numpy(), g.batch_constraint.numpy()
    o[start:start + n] = scrambled
    b[first * BATCH_LANES:first * BATCH_LANES + n] = scrambled
    g.color_order.assign(o)
    g.batch_constraint.assign(b)
    g.order_overflow(cb.pair_count)
    assert np.array_equal(g.color_order.numpy()[start:start + n], order)
    assert np.array_equal(g.batch_constraint.numpy()[first * BATCH_LANES:end * BATCH_LANES], lanes)
