"""World(solver_substeps="auto"): each step's substeps from the deepest stack (warpbody/substeps.py)."""

import numpy as np
import pytest

import warpbody as wb
from warpbody import scenes
from warpbody import substeps as S
from warpbody.kernels.substeps import UNSUPPORTED

from test_contact_solver import drift_history


def test_support_depth_counts_the_contacts_down_to_a_static_body():
    """A tower of n boxes: depths 1..n from the bottom; a box falling far from everything has
    none; the deepest is what the next step's substeps follow."""
    w = wb.World(sleeping=False, solver_substeps="auto")
    t = scenes.tower(w, 7)
    loose = w.create_body(wb.Box((0.5, 0.5, 0.5)), position=(20.0, 30.0, 0.0))
    for _ in range(3):
        w.step(1 / 60)
    depth = w.pipeline.substep_control.support_depths()
    np.testing.assert_array_equal(depth[t.dynamic.indices], np.arange(1, 8))
    assert depth[loose.index] == UNSUPPORTED
    assert w.pipeline.substep_control.deepest(w.pipeline.host_view) == 7
    assert w.solver_substeps == S.substeps_for_depth(7) == 4


@pytest.mark.parametrize("n,expected", [(3, 2), (4, 2), (5, 4), (10, 4), (11, 8), (20, 8), (30, 16), (40, 24),
                                        (50, 32)])
def test_the_table_gives_each_tower_its_substeps(n, expected):
    w = wb.World(sleeping=False, solver_substeps="auto")
    scenes.tower(w, n)
    assert w.solver_substeps == S.AUTO_FIRST  # nothing measured before the first step
    for _ in range(2):
        w.step(1 / 60)
    assert w.solver_substeps == expected


def test_auto_holds_a_tower_of_50_and_steps_short_towers_cheaply():
    """The tower of 50 takes 32 substeps and stands within 2 cm over 20 s (the same as a fixed 32:
    at most 1.01 cm); 16 towers of 4 take 2 and stay within 0.5 cm (measured 0.21 cm on 1024)."""
    w = wb.World(sleeping=False, solver_substeps="auto")
    t = scenes.tower(w, 50)
    drift, lateral, sink = drift_history(w, t, 20.0)
    assert w.solver_substeps == 32
    assert drift < 0.02 and sink < 0.01
    w = wb.World(sleeping=False, solver_substeps="auto")
    s = scenes.islands(w, 4, 4)
    drift, lateral, sink = drift_history(w, s, 20.0)
    assert w.solver_substeps == 2
    assert drift < 0.005


def test_auto_follows_a_stack_as_it_grows_and_replays_bit_exactly():
    """Boxes dropped one by one onto a tower of 4: the count rises with the stack (2, then 4, then
    8), and a snapshot taken in between replays bit for bit through the changes, its count too."""
    w = wb.World(sleeping=False, solver_substeps="auto")
    scenes.tower(w, 4)
    box = wb.Box((0.5, 0.5, 0.5))
    seen = []

    def drop(k):
        w.create_body(box, position=(0.0, 4.6 + k, 0.0))
        for _ in range(60):
            w.step(1 / 60)
            seen.append(w.solver_substeps)

    drop(0)
    snap = w.save_state()
    counts = []
    for k in range(1, 8):
        drop(k)
        counts.append(w.solver_substeps)
    after = (w.positions.copy(), list(seen[-420:]))
    assert counts == [4, 4, 4, 4, 4, 8, 8]  # towers of 6 to 12 (the table: ≤ 10 → 4, ≤ 20 → 8)
    assert seen[0] == 8 and 2 in seen[:60]  # the first step's default, then the tower of 4's
    w.restore_state(snap)
    seen.clear()
    for k in range(1, 8):
        drop(k)
    np.testing.assert_array_equal(w.positions, after[0])
    assert seen == after[1]


def test_the_setting_is_checked_and_a_saved_world_loads_as_auto(tmp_path):
    for bad in ("Auto", "fast", 0, 2.5, True):
        with pytest.raises(wb.InvalidArgumentError, match="solver_substeps"):
            wb.World(solver_substeps=bad)
    w = wb.World(solver_substeps="auto")
    scenes.tower(w, 5)
    w.step(1 / 60)
    path = tmp_path / "auto.npz"
    w.save(path)
    again = wb.load_world(path)  # an "auto" world again, at the saved step's count
    assert again.pipeline.auto_substeps and again.solver_substeps == w.solver_substeps
    for _ in range(5):
        w.step(1 / 60)
        again.step(1 / 60)
    assert again.solver_substeps == w.solver_substeps == S.substeps_for_depth(5) == 4
    np.testing.assert_array_equal(again.positions, w.positions)
