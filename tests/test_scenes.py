"""The shared scene library (warpbody.scenes): each builder makes what its docstring says, and the
pile (the benchmarks' scene) settles into a stable, resting heap inside its pen."""

import numpy as np

import warpbody as wb
from warpbody import scenes


def test_builders_make_the_documented_bodies_and_joints():
    w = wb.World()
    t = scenes.tower(w, 7, origin=(3.0, 0.0, 0.0))
    assert len(t.dynamic) == 7 and len(t.static) == 1
    np.testing.assert_allclose(w.get_positions(t.dynamic)[:, 1], 0.5 + np.arange(7))  # unit boxes, touching
    np.testing.assert_allclose(w.get_positions(t.dynamic)[:, [0, 2]], [[3.0, 0.0]] * 7)
    p = scenes.pyramid(w, 6, origin=(0.0, 0.0, 20.0), with_ground=False)
    assert len(p.dynamic) == 6 * 7 // 2 and p.static == []
    isl = scenes.islands(w, k=3, h=2)
    assert len(isl.dynamic) == 18 and len(set(isl.extra["tower_of_body"].tolist())) == 9
    g = scenes.joint_grid(w, n=4, height=10.0)
    # right and back neighbours, plus the pinned row: 2 n (n - 1) + n point-to-point joints
    assert len(g.extra["constraints"]) == 2 * 4 * 3 + 4 == len(w.constraints)
    pile = scenes.pile(w, n=30, inner_half=3.0)
    assert len(pile.dynamic) == 30 and len(pile.static) == 5  # a ground and four walls
    r = np.linalg.norm(w.get_rotations(pile.dynamic), axis=1)
    np.testing.assert_allclose(r, 1.0, atol=1e-6)


def _settle_pile(seed, max_steps=540):
    """(world, scene, steps until every box slept) of 200 unit boxes rained into a 6 × 6 m pen."""
    w = wb.World()
    s = scenes.pile(w, n=200, inner_half=3.0, seed=seed)
    for k in range(max_steps):
        w.step(1 / 60)
        if w.awake_count == 0:
            return w, s, k + 1
    return w, s, None


def test_pile_settles_inside_its_pen_and_sleeps():
    """200 unit boxes rained into a 6 × 6 m pen, four seeds (sleeping on, 60 Hz). A pile is
    chaotic: any change to the order of the solver's work gives another heap, so its figures are
    a distribution, bounded here per pile and by their median. Measured over seeds 0-7 (2026-12-17,
    with the kept broadphase rows): every box asleep by step 240-435 (before them: 247-445),
    worst resting penetration 0.59-3.48 mm, median 0.97 mm (before: 0.66-4.25 mm, median 1.4 mm);
    centres at most 2.4995 m from the pen's middle along x or z (2.5 m = pressed against a wall),
    lowest centre 0.4992 m (0.5 m = on the ground)."""
    asleep, deepest = [], []
    for seed in range(4):
        w, s, steps = _settle_pile(seed)
        assert steps is not None, f"seed {seed}: boxes still awake after 9 s"
        p = w.get_positions(s.dynamic)
        assert np.all(np.isfinite(p)) and w.body_count == 200 + 5
        np.testing.assert_array_equal(w.get_linear_velocities(s.dynamic), 0.0)
        assert np.abs(p[:, [0, 2]]).max() < 3.0 - 0.5 + 0.002  # inside the walls (a unit box's half is 0.5)
        assert p[:, 1].min() > 0.5 - 0.002  # on the ground, not in it
        c = w.contacts()
        assert len(c.separation) > 200  # a heap: every box rests on something
        assert c.separation.min() > -0.006, f"seed {seed}"  # no box sunk into another or the ground
        # a heap, not a tower of the initial lattice: the boxes fell and packed (tallest centre 8.2 m of
        # the lattice's 12.5 m)
        assert p[:, 1].max() < 9.0
        asleep.append(steps)
        deepest.append(-c.separation.min())
    assert np.median(asleep) <= 400 and np.median(deepest) < 0.0025, (asleep, deepest)
