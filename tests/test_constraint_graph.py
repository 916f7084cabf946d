"""Graph coloring invariants (issue 3): a color never holds two constraints on one dynamic body."""

import numpy as np

import warpbody as wb
from warpbody import scenes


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
