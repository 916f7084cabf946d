"""Contacts and the solver through the public API (issue 3). Sleeping is off where a test judges
the solver itself (a sleeping stack would stand trivially)."""

import numpy as np
import pytest

import warpbody as wb
from warpbody import scenes


def run(world, seconds, dt=1 / 60):
    for _ in range(int(round(seconds / dt))):
        world.step(dt)


def test_resting_box_penetration_and_jitter():
    w = wb.World(sleeping=False)
    scenes.ground(w)
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.6, 0))
    run(w, 2.0)
    c = w.contacts()
    assert len(c) == 4  # a face contact is a 4-point manifold
    assert np.all(c.separation > -0.01)
    assert np.linalg.norm(box.linear_velocity) < 1e-3 and np.linalg.norm(box.angular_velocity) < 1e-3
    assert abs(box.position[1] - 0.5) < 0.01
    # the ground carries the weight: Σ normal impulse over a step = m g dt
    assert c.normal_impulse.sum() == pytest.approx(9.81 / 60, rel=0.02)
    np.testing.assert_allclose(c.normal, np.tile([0, 1, 0], (4, 1)) * np.sign(c.normal[:, 1:2]), atol=1e-5)


def test_tower_of_20_stands():
    w = wb.World(sleeping=False)
    t = scenes.tower(w, 20)
    run(w, 20.0)
    assert t.max_drift(w) < 0.02


def test_pyramid_of_210_stands():
    w = wb.World(sleeping=False)
    p = scenes.pyramid(w, 20)
    assert len(p.dynamic) == 210
    run(w, 20.0)
    assert p.max_drift(w) < 0.02


def test_chapter4_blue_falls_off_red():
    w = wb.World(sleeping=False)
    s = scenes.chapter4(w)
    red, blue = s.extra["red"], s.extra["blue"]
    touched_red = False
    for _ in range(6 * 60):
        w.step(1 / 60)
        c = w.contacts()
        pair = {red.index, blue.index}
        touched_red |= any({a, b} == pair for a, b in zip(c.body_a, c.body_b))
    assert touched_red  # the blue box landed on the red one ...
    assert np.linalg.norm(red.position - s.extra["red_rest"]) < 0.05
    assert blue.position[1] < 2.2  # ... and ended on the ground, not on top of red (y = 4)
    assert abs(blue.position[0]) > 1.5
    for b in (red, blue):
        assert np.linalg.norm(b.linear_velocity) < 0.01 and np.linalg.norm(b.angular_velocity) < 0.01


def _slope(theta_deg, mu):
    w = wb.World(sleeping=False)
    th = np.radians(theta_deg)
    q = (0.0, 0.0, np.sin(th / 2), np.cos(th / 2))  # rotate about z: the slope descends towards -x
    w.create_body(wb.Box((20, 0.5, 5)), mass=0.0, rotation=q, friction=mu)
    n = np.array([-np.sin(th), np.cos(th), 0.0])
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, rotation=q, friction=mu,
                        position=tuple(n * (0.5 + 0.5 + 0.001)))
    return w, box, th


def test_friction_holds_on_20_degrees():
    w, box, _ = _slope(20, 0.5)
    run(w, 0.5)
    p0 = box.position
    run(w, 5.0)
    assert np.linalg.norm(box.position - p0) < 0.01


def test_friction_slides_on_35_degrees():
    w, box, th = _slope(35, 0.5)
    run(w, 0.5)
    d = np.array([-np.cos(th), -np.sin(th), 0.0])  # down the slope
    v0, t = box.linear_velocity @ d, 1.0
    run(w, t)
    a = (box.linear_velocity @ d - v0) / t
    expect = 9.81 * (np.sin(th) - 0.5 * np.cos(th))
    assert a == pytest.approx(expect, rel=0.05)


def test_restitution_rebound_height():
    w = wb.World(sleeping=False)
    scenes.ground(w)
    r, h0 = 0.25, 5.0
    ball = w.create_body(wb.Sphere(r), mass=1.0, position=(0, h0 + r, 0), restitution=0.5)
    peak, bounced = 0.0, False
    for _ in range(int(3.0 * 240)):
        w.step(1 / 240, max_substeps=1, fixed_dt=1 / 240)
        v = ball.linear_velocity[1]
        bounced |= v > 0.5
        if bounced:
            peak = max(peak, ball.position[1] - r)
            if v < 0:
                break
    assert peak == pytest.approx(0.25 * h0, rel=0.05)


def test_no_tunneling_at_30_m_per_s():
    w = wb.World(gravity=(0, 0, 0), sleeping=False)
    w.create_body(wb.Box((2, 2, 0.1)), mass=0.0, position=(0, 0, 0))  # 0.2 m thick wall
    ball = w.create_body(wb.Sphere(0.1), mass=1.0, position=(0, 0, 3.0), linear_velocity=(0, 0, -30))
    run(w, 0.5)
    assert ball.position[2] > 0.1 - 1e-3


def test_combined_friction_and_restitution_rules():
    w = wb.World(sleeping=False)
    scenes.ground(w, friction=0.9)
    w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0), friction=0.4,
                      restitution=0.3)
    w.step(1 / 60)
    c = w.contacts_buffers
    n = int(c.pair_count.numpy()[0])
    assert n == 1
    assert c.manifold_friction.numpy()[0] == pytest.approx(np.sqrt(0.9 * 0.4))
    assert c.manifold_restitution.numpy()[0] == pytest.approx(0.3)


def test_mixed_shapes_come_to_rest():
    w = wb.World(sleeping=False)
    s = scenes.spheres_and_cylinders(w, 6)
    caps = w.create_body(wb.Capsule(0.3, 0.5), mass=1.0, position=(-3, 2, 0),
                         rotation=(0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)))  # lying along x
    run(w, 4.0)
    assert np.max(np.abs(w.linear_velocities)) < 0.01
    assert caps.position[1] == pytest.approx(0.3, abs=0.01)
    np.testing.assert_allclose(w.get_positions(s.dynamic)[:, 1], s.initial_positions[:, 1], atol=0.01)


def test_buffers_grow_and_never_drop_contacts():
    """A step that overflows the pair buffers is re-run after growing them: it finds exactly the
    contacts a world with room to spare finds."""

    def dense(initial_capacity):
        w = wb.World(gravity=(0, 0, 0), initial_capacity=initial_capacity)
        # 125 spheres of radius 0.3 on a 0.25 m lattice: each overlaps ~30 others, far more than
        # the 16-slot rows and the 4-pairs-per-body buffer hold at first
        g = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3) * 0.25
        w.create_bodies(wb.Sphere(0.3), masses=1.0, positions=g)
        w.step(1 / 60)
        c = w.contacts()
        return w, sorted(zip(c.body_a.tolist(), c.body_b.tolist(), np.round(c.separation, 5).tolist()))

    small, s_contacts = dense(8)
    big, b_contacts = dense(8192)
    assert small.broadphase.row_capacity > 16  # the rows grew ...
    assert small.contacts_buffers.capacity > 4 * small.capacity  # ... and so did the pair buffer
    assert len(s_contacts) == len(b_contacts) > 10 * 125
    assert s_contacts == b_contacts


def test_overflow_batches_run_lanes_together_only_when_they_share_no_body():
    """A lone tower (≤ 32 manifolds: the serial overflow color) is a chain ground-1-2-3-4: its
    lanes go in two passes, and no pass holds two manifolds on one dynamic body."""
    w = wb.World(sleeping=False)
    scenes.tower(w, 4)
    w.step(1 / 60)
    c, g = w.contacts_buffers, w.constraint_graph
    start = g.batch_start.numpy()
    assert start[32] == 0 and start[33] == 1  # no colors, one overflow batch of 4 lanes
    from warpbody.kernels.constraint_graph import BATCH_LANES
    lanes = g.batch_constraint.numpy()[:BATCH_LANES]
    passes = c.batch_lane_pass.numpy()[0]
    assert int(c.batch_passes.numpy()[0]) == 2
    pairs = c.pairs.numpy()
    inv_m = w.bodies_storage.inv_mass.numpy()
    for k in range(2):
        bodies = pairs[lanes[passes == k]].ravel()
        bodies = bodies[inv_m[bodies] > 0]
        assert len(bodies) == len(np.unique(bodies))
