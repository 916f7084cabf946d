"""Graph coloring invariants (issue 3): a color never holds two constraints on one dynamic body."""

import numpy as np

import warpbody as wb
from warpbody import scenes


def test_colors_are_independent_sets_and_cover_everything():
    w = wb.World()
    scenes.pyramid(w, 12)
    for _ in range(3):
        w.step(1 / 60)
    g, c = w.constraint_graph, w.contacts_buffers
    n = int(c.pair_count.numpy()[0])
    color = g.constraint_color.numpy()[:n]
    active = c.constraint_active.numpy()[:n] != 0
    pairs = c.pairs.numpy()[:n]
    inv_m = w.bodies_storage.inv_mass.numpy()
    from warpbody.kernels.constraint_graph import OVERFLOW_COLOR

    assert np.all(color[active] >= 0) and np.all(color[active] <= OVERFLOW_COLOR)
    assert np.sum(color == OVERFLOW_COLOR) == 0  # a pyramid needs no overflow color
    for k in np.unique(color[active]):
        bodies = pairs[active & (color == k)].ravel()
        bodies = bodies[inv_m[bodies] > 0]
        assert len(bodies) == len(np.unique(bodies)), f"color {k} shares a body"
    used = int(g.graph_state.numpy()[2])
    assert used <= 12  # near the graph's max degree, not one color per constraint
    counts = g.color_count.numpy()
    assert counts[:used].sum() == active.sum()
