"""Contacts and the solver through the public API (issue 3). Sleeping is off where a test judges
the solver itself (a sleeping stack would stand trivially)."""

import numpy as np
import pytest
import warp as wp

import warpbody as wb
from warpbody import scenes
from warpbody.kernels import contact_solver as contact_solver_kernels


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


def drift_history(world, scene, seconds, every=30):
    """(max drift, max lateral drift, max sink) [m] of any box over the run, sampled every 0.5 s.
    The tower sways (its top rocks 0-1.2 cm in x with a ~3 s period), so the drift at the last
    step depends on the phase: the bound is on the whole run."""
    drift = lateral = sink = 0.0
    for k in range(int(round(seconds * 60))):
        world.step(1 / 60)
        if (k + 1) % every == 0:
            d = world.get_positions(scene.dynamic) - scene.initial_positions
            drift = max(drift, float(np.linalg.norm(d, axis=1).max()))
            lateral = max(lateral, float(np.linalg.norm(d[:, [0, 2]], axis=1).max()))
            sink = max(sink, float(-d[:, 1].min()))
    return drift, lateral, sink


def test_tower_of_20_stands():
    w = wb.World(sleeping=False)
    t = scenes.tower(w, 20)
    drift, lateral, sink = drift_history(w, t, 20.0)
    assert drift < 0.02  # measured 1.32 cm (final 0.60 cm): a solver 3x worse fails
    assert lateral < 0.018  # measured 1.18 cm (4 substeps: 8.4 cm)
    # the projection pushes each of the 20 contacts back to its 0.5 mm slop: at most 1 cm in all
    assert sink < 0.01  # measured 0.61 cm


def test_pyramid_of_210_stands():
    w = wb.World(sleeping=False)
    p = scenes.pyramid(w, 20)
    assert len(p.dynamic) == 210
    drift, lateral, sink = drift_history(w, p, 20.0)
    assert drift < 0.005  # measured 0.26 cm (final 0.25 cm; 4 substeps 1.22 cm)
    assert lateral < 0.002  # measured 0.09 cm (4 substeps 0.35 cm)
    assert sink < 0.005  # measured 0.25 cm


def test_a_tower_of_50_stands_at_32_substeps():
    """Issue 18's taller stacks: at the default 8 substeps the tower falls from about 40 boxes; 32
    substeps hold 50 within 2 cm over 20 s (measured at most 1.01 cm; 24 substeps: 2.17, 16: 5.6)."""
    w = wb.World(sleeping=False, solver_substeps=32)
    t = scenes.tower(w, 50)
    drift, lateral, sink = drift_history(w, t, 20.0)
    assert drift < 0.02  # measured 1.01 cm
    assert sink < 0.01  # measured 0.24 cm


@pytest.mark.slow
def test_a_pyramid_of_base_60_stands_at_16_substeps():
    """1830 boxes (issue 18's pyramid of base 60): 39 cm of drift at 8 substeps, within 2 cm at 16
    (measured at most 1.46 cm, 23 ms a step: ~30 s, hence slow)."""
    w = wb.World(sleeping=False, solver_substeps=16)
    p = scenes.pyramid(w, 60)
    assert len(p.dynamic) == 1830
    drift, lateral, sink = drift_history(w, p, 20.0)
    assert drift < 0.02  # measured 1.46 cm
    assert sink < 0.01  # measured 0.70 cm


def test_tower_faces_share_their_load_evenly():
    """A box resting flat on a box carries the boxes above it, and each of the face's 4 points a
    quarter of that: an even spread is the symmetric equilibrium (equal penetration). Sweeping
    the points in one fixed order skews the spread to 25-100 % off a quarter (the statically
    indeterminate "diagonal" mode the alternating sweeps remove)."""
    w = wb.World(sleeping=False)
    t = scenes.tower(w, 20)
    run(w, 3.0)
    order = {b.index: k for k, b in enumerate(t.dynamic)}  # 0 = bottom box
    c = w.contacts()
    deviation = []
    for a, b in sorted({(int(a), int(b)) for a, b in zip(c.body_a, c.body_b)}):
        rows = (c.body_a == a) & (c.body_b == b)
        assert rows.sum() == 4
        imp = c.normal_impulse[rows]
        above = 20 - max(order.get(a, -1), order.get(b, -1))  # boxes resting on this face
        assert imp.sum() == pytest.approx(above * 9.81 / 60, rel=1e-3)  # measured within 2e-4
        deviation.append(np.abs(imp / imp.mean() - 1.0).max())
    assert len(deviation) == 20
    # measured: mean 0.037, max 0.105; one fixed order (forward or backward): mean 0.25-0.28
    assert np.mean(deviation) < 0.1
    assert np.max(deviation) < 0.2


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


@pytest.mark.parametrize("z0", [3.0, 3.13, 3.27, 3.33, 3.4])
def test_no_tunneling_at_30_m_per_s(z0):
    """0.5 m a step against a 0.2 m wall: at some starting distances the last step before the wall
    ends with the ball clear of it and the next one beyond it; only the swept AABB (and the
    speculative contact) stops it there."""
    w = wb.World(gravity=(0, 0, 0), sleeping=False)
    w.create_body(wb.Box((2, 2, 0.1)), mass=0.0, position=(0, 0, 0))  # 0.2 m thick wall
    ball = w.create_body(wb.Sphere(0.1), mass=1.0, position=(0, 0, z0), linear_velocity=(0, 0, -30))
    run(w, 0.5)
    assert ball.position[2] > 0.2 - 5e-3  # in front of the wall, touching it (without the swept
    # AABB, starts 3.27-3.4 end 11.6 m behind it)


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


# ------------------------------------------------------------------------------------------------
# restitution threshold, the 2-D friction disk, friction mixing, substeps and iterations

G = 9.81


def _thrown_at_ground(shape, speed, restitution):
    """shape 5 mm above the ground moving down at speed: the first step closes the gap."""
    w = wb.World(sleeping=False)
    scenes.ground(w)
    h = shape.radius if isinstance(shape, wb.Sphere) else shape.half_extents[1]
    body = w.create_body(shape, mass=1.0, position=(0, h + 0.005, 0), linear_velocity=(0, -speed, 0),
                         restitution=restitution)
    return w, body, h


@pytest.mark.parametrize("speed", [0.6, 0.9])
@pytest.mark.parametrize("shape", [wb.Sphere(0.25), wb.Box((0.5, 0.5, 0.5))], ids=["sphere", "box"])
def test_no_bounce_below_1_m_per_s(shape, speed):
    # restitution 1, approach below the 1 m/s threshold: the contact stops it dead
    w, body, h = _thrown_at_ground(shape, speed, 1.0)
    top = 0.0
    for _ in range(30):
        w.step(1 / 60)
        assert body.linear_velocity[1] < 1e-3  # measured <= 2e-4 (box), 0 (sphere)
        top = max(top, body.position[1] - h)
    assert top < 1e-4  # never rises: a bounce at 0.6 m/s would rise 1.8 cm
    # ... and stays on the ground, at rest (not sinking into it)
    assert body.position[1] - h == pytest.approx(0.0, abs=1e-3)
    assert abs(body.linear_velocity[1]) < 1e-3


@pytest.mark.parametrize("speed, e", [(1.1, 1.0), (3.0, 1.0), (3.0, 0.5), (5.0, 0.8)])
def test_bounce_above_1_m_per_s_rebounds_at_e_times_the_approach(speed, e):
    w, ball, _ = _thrown_at_ground(wb.Sphere(0.25), speed, e)
    w.step(1 / 60)  # the impact step: restitution takes the approach speed at its start
    assert ball.linear_velocity[1] == pytest.approx(e * speed, rel=1e-4)  # measured exact
    # a box landing flat (4 points) comes straight back: one restitution pass over the points in
    # a fixed order gave 0.965 e v and ~1 rad/s of spin; 8 alternating sweeps: 0.99999 e v and
    # 3e-4 to 8e-4 rad/s (what is left does not depend on the sweep count)
    w, box, _ = _thrown_at_ground(wb.Box((0.5, 0.5, 0.5)), speed, e)
    w.step(1 / 60)
    assert box.linear_velocity[1] == pytest.approx(e * speed, rel=1e-3)
    assert np.linalg.norm(box.angular_velocity) < 0.01 * e * speed


def _box_on_flat_ground(mu_box=0.5, mu_ground=0.5):
    w = wb.World(sleeping=False)
    scenes.ground(w, friction=mu_ground)
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0), friction=mu_box)
    run(w, 0.5)  # settled: warm-started normal impulses
    return w, box


DIAGONAL = np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0)  # 45 degrees between the tangents x and z


def test_friction_disk_holds_a_diagonal_push_below_mu_m_g():
    mu = 0.5
    w, box = _box_on_flat_ground()
    p0 = box.position
    for _ in range(60):
        w.apply_forces([box], [0.9 * mu * G * DIAGONAL])
        w.step(1 / 60)
    assert np.linalg.norm(box.position - p0) < 1e-4  # measured 1.1e-5 m in 1 s
    assert np.linalg.norm(box.linear_velocity) < 1e-4


@pytest.mark.parametrize("angle_deg", [45.0, 30.0, 0.0])
def test_friction_disk_lets_a_push_above_mu_m_g_slide_at_the_excess(angle_deg):
    """|F| = 1.1 mu m g: a = (|F| - mu m g) / m along F at any angle. A pyramid (each tangent
    clamped to mu N separately) holds 1.1 mu m g at 45 degrees (0.78 mu N per axis)."""
    mu, T = 0.5, 1.0
    w, box = _box_on_flat_ground()
    th = np.radians(angle_deg)
    d = np.array([np.cos(th), 0.0, np.sin(th)])
    for _ in range(int(T * 60)):
        w.apply_forces([box], [1.1 * mu * G * d])
        w.step(1 / 60)
    v = box.linear_velocity
    assert v @ d / T == pytest.approx(0.1 * mu * G, rel=0.01)  # measured within 0.1 %
    assert np.linalg.norm(v - (v @ d) * d) < 1e-3 * np.linalg.norm(v)  # along F: measured 6e-7
    assert np.linalg.norm(box.angular_velocity) < 1e-3  # measured 1e-6


def _slide(v0, direction, mu_box, mu_ground, seconds):
    w, box = _box_on_flat_ground(mu_box, mu_ground)
    p0 = box.position
    box.linear_velocity = tuple(v0 * direction)
    speeds = []
    for _ in range(int(round(seconds * 60))):
        w.step(1 / 60)
        speeds.append(box.linear_velocity @ direction)
    return w, box, box.position - p0, np.array(speeds)


def test_diagonal_slide_decelerates_at_mu_g_and_travels_straight():
    """Kinetic friction opposes the velocity: at 45 degrees |a| = mu g (a pyramid gives sqrt 2 mu g)
    and the box stops after v0^2 / (2 mu g), on its line."""
    mu, v0 = 0.5, 3.0
    w, box, dp, speeds = _slide(v0, DIAGONAL, mu, mu, 3.0)
    assert (v0 - speeds[29]) / 0.5 == pytest.approx(mu * G, rel=0.005)  # measured to 1e-5
    # semi-implicit Euler at the substep h stops v0 h / 2 short of the continuous distance
    h = (1 / 60) / w.solver_substeps
    assert dp @ DIAGONAL == pytest.approx(v0 ** 2 / (2 * mu * G) - v0 * h / 2, abs=1e-3)  # measured 1e-5
    assert np.linalg.norm(dp - (dp @ DIAGONAL) * DIAGONAL) < 1e-3  # measured 3e-6 m off the line
    assert np.linalg.norm(box.linear_velocity) < 1e-6


@pytest.mark.parametrize("mu_box, mu_ground", [(0.9, 0.1), (0.1, 0.9), (0.4, 0.9)])
def test_unequal_friction_combines_as_the_geometric_mean(mu_box, mu_ground):
    # (0.9, 0.1) slides at 0.3 g; max would give 0.9 g, min 0.1 g, the mean 0.5 g
    mu = np.sqrt(mu_box * mu_ground)
    _, _, _, speeds = _slide(2.0, np.array([1.0, 0.0, 0.0]), mu_box, mu_ground, 0.25)  # still sliding
    assert (2.0 - speeds[-1]) / 0.25 == pytest.approx(mu * G, rel=0.01)  # measured to 1e-5


def _resting_sink(substeps=8, iterations=1):
    """How far the top of a tower of 10 sinks [m]: the velocity solve leaves each contact a
    residual penetration of order g h^2 per substep h (settled after 0.5 s)."""
    w = wb.World(sleeping=False, solver_substeps=substeps)
    w.solver_iterations = iterations
    t = scenes.tower(w, 10)
    run(w, 1.0)
    return float(t.initial_positions[-1, 1] - w.get_positions(t.dynamic)[-1, 1])


def test_substeps_shrink_the_resting_sink_as_h_squared():
    s4, s8, s16 = (_resting_sink(substeps=n) for n in (4, 8, 16))
    # measured 4.52, 1.08, 0.272 mm: ratios 4.19 and 3.97, as h^2
    assert 0.5e-3 < s8 < 2e-3
    assert 3.0 < s4 / s8 < 5.5 and 3.0 < s8 / s16 < 5.5


def test_solver_iterations_reduce_the_resting_sink():
    s1, s2, s4 = (_resting_sink(iterations=n) for n in (1, 2, 4))
    # measured 1.08, 0.708, 0.413 mm: ratios 0.66 and 0.38 of one iteration
    assert 0.55 < s2 / s1 < 0.8
    assert 0.28 < s4 / s1 < 0.5


# ---- found by the fuzz (tests/fuzz.py) ---------------------------------------------------------
@pytest.mark.parametrize("gap", [0.5, 2.0, 15.0])
def test_a_fast_impact_with_friction_rolls_as_a_touching_one(gap):
    """A 0.1 m ball at 1000 m/s with 100 m/s sideways, `gap` metres from a wall at the step's start:
    its contact is speculative, and the midpoint lever arm held half the gap, so friction spun it
    about a point metres away (ω 13 rad/s at 15 m instead of rolling at 714). Each body's own point
    now: it leaves the wall rolling, v = 5/7 of the sideways speed, ω r = v, whatever the gap."""
    w = wb.World(gravity=(0.0, 0.0, 0.0))
    w.create_body(wb.Box((0.5, 20.0, 20.0)), mass=0.0, friction=1.0)
    r = 0.1
    ball = w.create_body(wb.Sphere(r), mass=1.0, position=(-0.5 - r - gap, 0.0, 0.0), friction=1.0,
                         linear_velocity=(1000.0, 0.0, 100.0))
    w.step(1 / 60)
    v, om = ball.linear_velocity, ball.angular_velocity
    assert abs(v[0]) < 1e-3 and v[2] == pytest.approx(500.0 / 7.0, rel=1e-3)
    assert om[1] * r == pytest.approx(v[2], rel=1e-3)


def test_a_body_deep_inside_a_huge_static_one_stays_finite():
    """A thin capsule deep inside a sphere of 1e15 m (the fuzz's seed 12): the midpoint of its
    contact lay 5e14 m from the capsule, whose angular rows (lever arm × inverse inertia 1.3e24)
    overflowed float32."""
    w = wb.World()
    w.create_body(wb.Sphere(1e15), mass=9.3, position=(4.0093349e12, 2.2916859e11, 7.2778854e9),
                  rotation=(-0.10133529, 0.8925637, -0.01693349, 0.43906105))
    cap = w.create_body(wb.Capsule(1e-12, 0.3146532864177202), mass=1.513379, position=(-1.6221817, 6.9254704, 13.165772))
    for _ in range(5):
        w.step(1 / 60)
    assert np.all(np.isfinite(cap.position)) and np.all(np.isfinite(cap.angular_velocity))


@wp.kernel
def _cap_wide_probe(rows: wp.array(dtype=contact_solver_kernels.wide3), write: wp.array(dtype=contact_solver_kernels.wide),
                    out: wp.array(dtype=wp.vec3)):
    ids = contact_solver_kernels.widei()
    for lane in range(contact_solver_kernels.LANES):
        ids[lane] = lane
    contact_solver_kernels.scatter3_capped(out, ids, write[0], rows[0])


def test_the_contact_passes_cap_every_lane_at_max_speed():
    """Fuzz seed 45 (issue 17): a 10 g, 1 mm box under a 2e5 N m torque spun at 2e12 rad/s in a
    pile; within one Gauss–Seidel pass the contacts concentrated its momentum to 1e27 m/s and the
    next rows overflowed to NaN (the step rolled back). Each contact pass now stores velocities
    capped as the integrator's (no component past MAX_SPEED, direction kept, inf to ±MAX_SPEED,
    NaN left for the step's check), lane by lane; lanes within the range are untouched."""
    lanes = contact_solver_kernels.LANES
    m = np.zeros((3, lanes), np.float32)
    m[:, 0] = (1.0, -2.0, 3.0)  # in range: as is
    m[:, 1] = (4e18, -2e18, 1e18)  # scaled by 1e18 / 4e18
    m[:, 2] = (np.inf, 5.0, -np.inf)  # inf: ±MAX_SPEED, the finite ones 0
    m[:, 3] = (np.nan, 0.0, 0.0)  # left for check_finite
    m[:, 4] = (1e18, 1e18, -1e18)  # exactly at the range's end: as is
    m[:, 6] = (9e18, 0.0, 0.0)  # a lane this pass does not write: its slot keeps what it held
    rows = wp.array([m], dtype=contact_solver_kernels.wide3)
    write = np.ones(lanes, np.float32)
    write[6] = 0.0
    out = wp.array(np.full((lanes, 3), 7.0, np.float32), dtype=wp.vec3)
    wp.launch(_cap_wide_probe, dim=1, inputs=[rows, wp.array([write], dtype=contact_solver_kernels.wide)],
              outputs=[out])
    r = out.numpy().T  # (3, lanes), as m
    cap = np.float32(1e18)
    assert np.array_equal(r[:, 0], m[:, 0]) and np.array_equal(r[:, 4], m[:, 4])
    assert np.allclose(r[:, 1], m[:, 1] * (cap / np.float32(4e18)), rtol=1e-6)
    assert np.array_equal(r[:, 2], np.array([cap, 0.0, -cap], np.float32))
    assert np.isnan(r[0, 3])
    assert np.array_equal(r[:, 6], [7.0, 7.0, 7.0])
    assert np.array_equal(r[:, 7:], m[:, 7:]) and np.array_equal(r[:, 5], m[:, 5])


def test_pair_buffers_are_sized_from_the_pairs_found_and_grow_without_dropping_any():
    """Issue 18: the pair buffers were sized from the body capacity (4 pairs a slot: 8× the pairs
    of resting towers, 11.5 of 12.6 KB a body at 65 536 bodies). They keep their size when bodies
    come now; a step that finds more pairs grows them to 1.5× what it found and runs again. The
    world that grew steps bit-exactly as one whose buffers were big enough from the start."""
    small = wb.World(sleeping=False)
    big = wb.World(sleeping=False, initial_capacity=4096)  # 16 384 pairs from the start
    for w in (small, big):
        scenes.islands(w, 16, 4)
    for _ in range(30):
        small.step(1 / 60)
        big.step(1 / 60)
    pairs = int(small.contacts_buffers.pair_count.numpy()[0])
    assert pairs == int(big.contacts_buffers.pair_count.numpy()[0]) >= 1024
    assert small.contacts_buffers.capacity <= 2 * pairs < big.contacts_buffers.capacity
    for getter in ("get_positions", "get_rotations", "get_linear_velocities", "get_angular_velocities"):
        assert np.array_equal(getattr(small, getter)(), getattr(big, getter)()), getter


def test_an_elastic_impact_at_max_speed_leaves_every_speed_in_range():
    """The same cap end to end: a 1000 kg box at MAX_SPEED (1e18 m/s, the documented end) hits a
    1 g one elastically; the restitution pass gives the light one twice that (measured without
    the contact passes' cap: 2.0e18 m/s after an accepted step, outside what every setter, snapshot
    and USD round trip takes). With it, every speed stays within ±MAX_SPEED and finite."""
    w = wb.World(gravity=(0, 0, 0), sleeping=False)
    light = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1e-3, position=(0, 0, 0), restitution=1.0)
    heavy = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1e3, position=(-1.01, 0, 0), restitution=1.0,
                          linear_velocity=(wb.validation.MAX_SPEED, 0, 0))
    w.step(1 / 60)
    assert light.linear_velocity[0] > 0.9 * wb.validation.MAX_SPEED  # it was hit, and hard
    for b in (light, heavy):
        v = np.concatenate([b.linear_velocity, b.angular_velocity])
        assert np.all(np.isfinite(v)) and np.all(np.abs(v) <= wb.validation.MAX_SPEED), v
