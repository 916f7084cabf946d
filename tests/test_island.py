"""Activation states, islands and sleeping (issue 4)."""

import numpy as np
import pytest

import warpbody as wb
from warpbody import scenes


def run(world, seconds):
    for _ in range(int(round(seconds * 60))):
        world.step(1 / 60)


def test_box_sleeps_after_deactivation_time_with_zero_velocity():
    w = wb.World()
    scenes.ground(w)
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0))
    run(w, 1.5)
    assert box.activation_state in (wb.ACTIVE_TAG, wb.WANTS_DEACTIVATION)  # not before 2 s
    t_sleep = None
    for k in range(120):
        w.step(1 / 60)
        if box.activation_state == wb.ISLAND_SLEEPING:
            t_sleep = w.time
            break
    assert t_sleep is not None and 2.0 < t_sleep < 2.6
    np.testing.assert_array_equal(box.linear_velocity, 0.0)
    np.testing.assert_array_equal(box.angular_velocity, 0.0)
    p = box.position
    run(w, 1.0)
    np.testing.assert_array_equal(box.position, p)  # asleep: not integrated at all
    assert w.awake_count == 0


def _two_towers(w, h=4):
    t1 = scenes.tower(w, h, origin=(0, 0, 0))
    t2 = scenes.tower(w, h, origin=(5, 0, 0), with_ground=False)
    return t1, t2


def test_stack_sleeps_as_one_island_and_nudge_wakes_only_it():
    w = wb.World()
    t1, t2 = _two_towers(w)
    run(w, 3.0)
    assert np.all(w.get_activation_states(t1.dynamic) == wb.ISLAND_SLEEPING)
    assert np.all(w.get_activation_states(t2.dynamic) == wb.ISLAND_SLEEPING)
    labels = w.bodies_storage.island.numpy()
    assert len(set(labels[t1.dynamic.indices])) == 1 and len(set(labels[t2.dynamic.indices])) == 1
    assert labels[t1.dynamic.indices[0]] != labels[t2.dynamic.indices[0]]
    top = t1.dynamic[len(t1.dynamic) - 1]
    top.linear_velocity = (0.5, 0, 0)  # a nudge wakes the whole island ...
    assert np.all(w.get_activation_states(t1.dynamic) == wb.ACTIVE_TAG)
    assert np.all(w.get_activation_states(t2.dynamic) == wb.ISLAND_SLEEPING)  # ... and no other
    w.step(1 / 60)
    assert np.all(w.get_activation_states(t2.dynamic) == wb.ISLAND_SLEEPING)


def test_awake_body_landing_on_sleeping_stack_wakes_it():
    w = wb.World()
    t1, _ = _two_towers(w, 3)
    run(w, 3.0)
    assert np.all(w.get_activation_states(t1.dynamic) == wb.ISLAND_SLEEPING)
    w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 4.0, 0))  # drops 0.5 m on it
    woke = False
    for _ in range(60):
        w.step(1 / 60)
        woke |= bool(np.all(w.get_activation_states(t1.dynamic) != wb.ISLAND_SLEEPING))
    assert woke
    # and the grown stack, the new box included, falls asleep again as one island (no box keeps
    # waking the others)
    run(w, 4.0)
    assert w.awake_count == 0
    labels = w.bodies_storage.island.numpy()[np.r_[t1.dynamic.indices, w.bodies.indices[-1]]]
    assert len(set(labels.tolist())) == 1


def test_a_sleeping_box_hit_by_a_ball_is_pushed_in_the_same_step():
    """As in Bullet, the touched island wakes before the solver and shares the impact: the ball
    does not bounce off a sleeping box as if it were static (momentum is kept)."""
    w = wb.World(gravity=(0, 0, 0))
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0, 0))
    box.activation_state = wb.ISLAND_SLEEPING
    ball = w.create_body(wb.Sphere(0.25), mass=1.0, position=(-1.5, 0, 0), linear_velocity=(3.0, 0, 0))
    hit = None
    for k in range(40):
        w.step(1 / 60)
        if hit is None and box.activation_state != wb.ISLAND_SLEEPING:
            hit = k
            # the step that woke it already pushed it, and the pair's momentum is the ball's
            assert box.linear_velocity[0] > 1.0
            assert box.linear_velocity[0] + ball.linear_velocity[0] == pytest.approx(3.0, rel=1e-3)
    assert hit is not None
    assert box.linear_velocity[0] + ball.linear_velocity[0] == pytest.approx(3.0, rel=1e-3)


def test_a_woken_stack_keeps_its_ground_contact_in_the_wake_step():
    """The woken island's own pairs (with the ground, between its boxes) are found in the step
    that woke it: no box sinks under gravity for a step without its support."""
    w = wb.World()
    t = scenes.tower(w, 3)
    run(w, 3.0)
    assert w.awake_count == 0
    rest = w.get_positions(t.dynamic)[:, 1].copy()
    w.create_body(wb.Sphere(0.2), mass=0.2, position=(-2.0, rest[2], 0), linear_velocity=(8.0, 0, 0))
    lowest = rest.copy()
    woke = False
    for _ in range(30):
        w.step(1 / 60)
        woke |= bool(np.all(w.get_activation_states(t.dynamic) != wb.ISLAND_SLEEPING))
        lowest = np.minimum(lowest, w.get_positions(t.dynamic)[:, 1])
    assert woke
    assert np.all(rest - lowest < 1e-3)  # a step without support would sink them 2.7 mm


def test_a_disabled_body_set_active_again_falls():
    w = wb.World()
    b = w.create_body(wb.Sphere(0.5), mass=1.0, position=(0, 5, 0))
    w.set_activation_states([b], wb.DISABLE_SIMULATION)
    run(w, 0.25)
    assert b.position[1] == 5.0  # held where it is
    w.set_activation_states([b], wb.ACTIVE_TAG)
    y = b.position[1]
    run(w, 0.5)
    assert y - b.position[1] == pytest.approx(0.5 * 9.81 * 0.5**2, rel=0.02)


def _awake_list(w):
    bp = w.broadphase
    return bp.awake_list.numpy()[: int(bp.awake_count.numpy()[0])].tolist()


def test_a_stale_island_label_never_lists_a_body_twice():
    """A sleeping island whose label body (its lowest slot) leaves it takes another member's slot
    as label. Otherwise the label would name a freed slot, reused here by a box that falls asleep
    in the very step in which something wakes the first island: that box would be woken too and
    put on the awake list twice (integrated twice per substep)."""
    w = wb.World()
    w.deactivation_time = 0.09
    w.create_body(wb.Box((20, 0.5, 20)), mass=0.0, position=(0, -0.5, 0))
    keeper = w.create_body(wb.Sphere(0.2), mass=1.0, position=(8, 0.2, 8))  # keeps the world stepping
    keeper.activation_state = wb.DISABLE_DEACTIVATION
    r = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0))
    s_box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 1.5, 0))  # on r
    run(w, 1.0)
    st = w.bodies_storage
    assert st.island.numpy()[s_box.index] == r.index  # the island's label is r's slot
    w.set_activation_states([r], wb.DISABLE_SIMULATION)
    assert st.island.numpy()[s_box.index] == s_box.index  # relabelled: r is no island member now
    w.step(1 / 60)
    w.destroy_body(r)  # r was not asleep: s stays asleep
    w.step(1 / 60)  # r's slot is free for a new body from now on
    n = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(4, 0.5, 0))
    assert n.index == r.index
    x = w.create_body(wb.Box((0.3, 0.3, 0.3)), mass=1.0, position=(0, 2.3, 0))  # rests on s
    x.activation_state = wb.ISLAND_SLEEPING
    for _ in range(200):
        t = float(st.sleep_timer.numpy()[n.index])
        if n.activation_state == wb.ACTIVE_TAG and 0 < t and t + 1 / 60 > w.deactivation_time:
            break  # n falls asleep in the next step
        w.step(1 / 60)
    else:
        raise AssertionError("n never came to rest")
    w.set_activation_states([x], wb.WANTS_DEACTIVATION)  # awake on s: wakes s's island at the step end
    w.step(1 / 60)
    assert n.activation_state == wb.ISLAND_SLEEPING
    listed = _awake_list(w)
    assert len(listed) == len(set(listed))
    n.linear_velocity = (0.0, 3.0, 0.0)
    y = n.position[1]
    w.step(1 / 60)
    listed = _awake_list(w)
    assert len(listed) == len(set(listed))
    assert n.linear_velocity[1] == pytest.approx(3.0 - 9.81 / 60, rel=1e-4)  # one integration a substep
    assert n.position[1] - y == pytest.approx(3.0 / 60 - 9.81 / 60**2 * (1 + 1 / 8) / 2, rel=0.01)


def test_disable_deactivation_never_sleeps():
    w = wb.World()
    scenes.ground(w)
    a = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0))
    b = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(3, 0.5, 0))
    a.activation_state = wb.DISABLE_DEACTIVATION
    run(w, 4.0)
    assert a.activation_state == wb.DISABLE_DEACTIVATION
    assert b.activation_state == wb.ISLAND_SLEEPING


def test_sleeping_stack_falls_when_middle_box_is_destroyed():
    w = wb.World()
    t = scenes.tower(w, 5)
    run(w, 3.0)
    assert np.all(w.get_activation_states(t.dynamic) == wb.ISLAND_SLEEPING)
    boxes = list(t.dynamic)
    w.destroy_body(boxes[2])
    run(w, 1.0)
    y = np.array([b.position[1] for b in boxes[3:]])
    assert np.all(y < t.initial_positions[3:, 1] - 0.5)  # the upper boxes fell onto box 1


def test_a_sleeping_stack_falls_when_the_static_platform_under_it_is_destroyed():
    """Static bodies belong to no island: destroying one must wake what touched it (Bullet
    activates the bodies in contact), or the stack sleeps on in mid-air."""
    w = wb.World()
    scenes.ground(w, top=-3.0)
    platform = w.create_body(wb.Box((2.0, 0.25, 2.0)), mass=0.0, position=(0, -0.25, 0))
    t = scenes.tower(w, 3, with_ground=False)
    run(w, 3.0)
    assert w.awake_count == 0
    w.destroy_body(platform)
    assert np.all(w.get_activation_states(t.dynamic) == wb.ACTIVE_TAG)
    run(w, 0.5)  # free fall for 0.5 s: 1.23 m down (the ground, 3 m below, is not reached yet)
    np.testing.assert_allclose(w.get_positions(t.dynamic)[:, 1], t.initial_positions[:, 1] - 0.5 * 9.81 * 0.25,
                               atol=0.05)


def test_contacts_of_a_destroyed_body_are_not_reported():
    w = wb.World(sleeping=False)
    t = scenes.tower(w, 4)
    run(w, 0.5)
    middle = t.dynamic[1]
    gone = middle.index
    assert gone in w.contacts().body_a or gone in w.contacts().body_b
    w.destroy_body(middle)
    c = w.contacts()  # the last step's points, less those of the destroyed box
    assert len(c) > 0 and gone not in c.body_a and gone not in c.body_b
    for slot in np.r_[c.body_a, c.body_b]:
        w.handle(slot)  # every reported body is alive
    starts, _, _ = w.debug_lines(wb.DBG_DRAW_CONTACT_POINTS)
    assert len(starts) == len(c)


def test_thresholds_per_body():
    w = wb.World(gravity=(0, 0, 0))
    slow = w.create_body(wb.Sphere(0.5), mass=1.0, position=(0, 0, 0), linear_velocity=(0.5, 0, 0))
    strict = w.create_body(wb.Sphere(0.5), mass=1.0, position=(0, 5, 0), linear_velocity=(0.5, 0, 0))
    strict.set_sleeping_thresholds(linear=0.1, angular=0.1)
    assert strict.sleeping_thresholds == pytest.approx((0.1, 0.1))
    run(w, 3.0)
    assert slow.is_sleeping  # 0.5 m/s is below Bullet's 0.8 m/s, and no gravity
    assert not strict.is_sleeping
    np.testing.assert_allclose(strict.linear_velocity, (0.5, 0, 0))


def test_sleeping_thresholds_are_speeds_compared_squared():
    """Bullet compares |v|² with threshold²: 0.85 m/s is above the 0.8 m/s default (0.72 < 0.8
    would freeze it if compared unsquared), 0.75 m/s below; with an angular threshold of 2 rad/s,
    1.6 rad/s is below (2.56 > 2 would keep it awake if unsquared)."""
    w = wb.World(gravity=(0, 0, 0))
    fast = w.create_body(wb.Sphere(0.3), mass=1.0, position=(0, 0, 0), linear_velocity=(0.6, 0.6, 0.1))
    slow = w.create_body(wb.Sphere(0.3), mass=1.0, position=(0, 5, 0), linear_velocity=(0.0, 0.0, 0.75))
    spin = w.create_body(wb.Box((0.3, 0.2, 0.1)), mass=1.0, position=(0, 10, 0), angular_velocity=(0, 1.6, 0))
    spin.set_sleeping_thresholds(linear=0.8, angular=2.0)
    fast_speed = float(np.linalg.norm(fast.linear_velocity))
    assert 0.8 < fast_speed < 0.9
    run(w, 3.0)
    assert not fast.is_sleeping and fast.activation_state == wb.ACTIVE_TAG
    np.testing.assert_allclose(fast.position, np.array([0.6, 0.6, 0.1]) * w.time, rtol=1e-4)  # still flying
    assert slow.is_sleeping and spin.is_sleeping
    np.testing.assert_array_equal(slow.linear_velocity, 0.0)
    # a spin just above the threshold keeps a body awake
    spin.set_sleeping_thresholds(linear=0.8, angular=1.5)
    spin.angular_velocity = (0, 1.6, 0)
    run(w, 3.0)
    assert not spin.is_sleeping


def test_a_fast_moment_restarts_the_sleep_timer():
    """The timer resets whenever a body is above its thresholds (Bullet's m_deactivationTime = 0):
    a box resting on frictionless ground for 1.5 s, then sliding at 2 m/s for a step, then at rest
    again sleeps 2 s after the fast step, not 0.5 s after it. It touches the ground throughout
    (the mid-air rule never applies), and the fast step comes from a sideways gravity, not from a
    host write (which wakes anyway)."""
    w = wb.World()
    scenes.ground(w, friction=0.0)
    b = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0), friction=0.0)
    run(w, 1.5)
    assert b.activation_state == wb.ACTIVE_TAG
    w.gravity = (120.0, -9.81, 0)  # one step sliding at 2 m/s ...
    w.step(1 / 60)
    assert b.linear_velocity[0] == pytest.approx(2.0, rel=1e-3)
    w.gravity = (-120.0, -9.81, 0)  # ... and back to rest
    w.step(1 / 60)
    w.gravity = (0, -9.81, 0)
    assert np.linalg.norm(b.linear_velocity) < 1e-3
    assert len(w.contacts()) == 4  # on the ground all along
    t_fast = w.time
    t_sleep = None
    for _ in range(240):
        w.step(1 / 60)
        if b.is_sleeping:
            t_sleep = w.time
            break
    assert t_sleep is not None and 1.95 < t_sleep - t_fast < 2.1


def test_slow_throw_under_weak_gravity_never_sleeps_in_flight():
    w = wb.World(gravity=(0, -0.3, 0))
    scenes.ground(w)
    ball = w.create_body(wb.Sphere(0.2), mass=1.0, position=(0, 1.0, 0), linear_velocity=(0, 1.0, 0))
    # up for 3.3 s and down again: everything below 0.8 m/s, far longer than 2 s, never touching
    for _ in range(int(6.0 * 60)):
        w.step(1 / 60)
        if ball.position[1] > 0.25:
            assert ball.activation_state != wb.ISLAND_SLEEPING


def test_a_ball_under_very_weak_gravity_never_sleeps_in_mid_air():
    """Under 0.02 m/s² a released ball's velocity changes by under 0.1 m/s in 5 s, too little for
    the drift rule below: only the support rule (under gravity a body must touch something, or
    hang from a joint) keeps it from freezing in mid-air."""
    w = wb.World(gravity=(0, -0.02, 0))
    scenes.ground(w)
    ball = w.create_body(wb.Sphere(0.2), mass=1.0, position=(0, 1.0, 0))
    for _ in range(4 * 60):  # falls 0.16 m
        w.step(1 / 60)
        assert ball.activation_state == wb.ACTIVE_TAG


def test_activate_and_bad_states():
    w = wb.World(gravity=(0, 0, 0))
    b = w.create_body(wb.Sphere(0.5), mass=1.0)
    run(w, 2.5)
    assert b.is_sleeping
    b.activate()
    assert b.activation_state == wb.ACTIVE_TAG
    with pytest.raises(wb.InvalidArgumentError):
        b.activation_state = 9
    b.activation_state = wb.DISABLE_SIMULATION
    b.apply_impulse((1, 0, 0))
    run(w, 0.5)
    assert b.activation_state == wb.DISABLE_SIMULATION
    np.testing.assert_allclose(b.position, 0.0)  # not simulated


def test_sleeping_off():
    w = wb.World(sleeping=False)
    scenes.ground(w)
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0))
    run(w, 3.0)
    assert box.activation_state != wb.ISLAND_SLEEPING and w.awake_count == 1


def test_a_world_that_sleeps_skips_its_steps_until_something_wakes():
    """Everything asleep: the step runs neither the broadphase nor the solver (poses stay bit for
    bit); a nudge wakes the stack and the simulation carries on."""
    w = wb.World()
    t = wb.scenes.tower(w, 3)
    for _ in range(200):
        w.step(1 / 60)
    assert w.awake_count == 0
    assert int(w.pipeline.maybe_awake.numpy()[0]) == 0
    before = w.get_positions()
    for _ in range(10):
        assert w.step(1 / 60) == 1
    assert np.array_equal(w.get_positions(), before)
    t.dynamic[2].linear_velocity = (0.5, 0.0, 0.0)
    assert int(w.pipeline.maybe_awake.numpy()[0]) == 1
    w.step(1 / 60)
    assert w.awake_count == 3
    assert t.dynamic[2].position[0] > before[3][0]  # it moved (slot 3: ground is slot 0)


@pytest.mark.parametrize("how", ["velocity", "impulse", "force", "pose", "activate", "constraint"])
def test_every_host_wake_restarts_a_skipped_sleeping_world(how):
    w = wb.World()
    t = wb.scenes.tower(w, 2)
    for _ in range(200):
        w.step(1 / 60)
    assert w.awake_count == 0 and int(w.pipeline.maybe_awake.numpy()[0]) == 0
    top = t.dynamic[1]
    if how == "velocity":
        top.linear_velocity = (0.0, 2.0, 0.0)
    elif how == "impulse":
        top.apply_impulse((0.0, 2.0, 0.0))
    elif how == "force":
        top.apply_force((0.0, 200.0, 0.0))
    elif how == "pose":
        top.position = top.position + np.array([0.0, 0.5, 0.0])
    elif how == "activate":
        top.activate()
    else:
        w.add_constraint(wb.PointToPointConstraint(top, (0.0, 0.5, 0.0)))
    assert int(w.pipeline.maybe_awake.numpy()[0]) == 1  # the next step runs
    w.step(1 / 60)
    assert w.awake_count == 2
    # it was simulated, not skipped: one step of gravity (and of what the host did) on the top box,
    # closed forms for a free body (it leaves the lower box, or was placed above it)
    h, g, m = 1 / 60, 9.81, top.mass
    want_vy = {"velocity": 2.0 - g * h, "impulse": 2.0 / m - g * h, "force": (200.0 / m - g) * h,
               "pose": -g * h}.get(how)
    if want_vy is not None:
        assert top.linear_velocity[1] == pytest.approx(want_vy, abs=1e-4)
    else:  # woken in place: it stays resting on the lower box, and the step ran its islands stage
        assert abs(top.linear_velocity[1]) < 0.05
        # (a wake resets the sleep timer to 0; a simulated step adds its dt, a skipped one nothing)
        timers = w.bodies_storage.sleep_timer.numpy()[t.dynamic.indices]
        np.testing.assert_allclose(timers, 1 / 60, rtol=1e-5)


def test_a_resting_box_wants_deactivation_while_its_island_waits():
    """Bullet's order: ACTIVE_TAG, then WANTS_DEACTIVATION (drawn cyan) once the box's own timer
    passes the deactivation time, for as long as a touching ball that keeps spinning holds their
    island awake, then ISLAND_SLEEPING with the ball, 2 s after the ball stops. The static ground
    is ISLAND_SLEEPING throughout (Bullet's addRigidBody) and joins no island."""
    w = wb.World()
    ground = scenes.ground(w)
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0))
    # frictionless, it spins in place about the axis through its contact with the box
    ball = w.create_body(wb.Sphere(0.5), mass=1.0, position=(1.0, 0.5, 0), angular_velocity=(3.0, 0, 0),
                         friction=0.0)
    assert ground.activation_state == wb.ISLAND_SLEEPING and ground.activation_state.name == "ISLAND_SLEEPING"
    order, wanting = [], []
    for k in range(7 * 60):
        if k == 4 * 60:
            ball.angular_velocity = (0, 0, 0)  # now the ball comes to rest too
        w.step(1 / 60)
        s = box.activation_state
        if not order or order[-1] != s:
            order.append(s)
        assert ground.activation_state == wb.ISLAND_SLEEPING
        if s == wb.WANTS_DEACTIVATION:
            wanting.append(w.time)
            assert ball.activation_state == wb.ACTIVE_TAG  # what the island waits for
            assert len(w.contacts()) > 0 and np.linalg.norm(box.linear_velocity) < 1e-3
            if len(wanting) == 1:
                _, _, c = w.debug_lines(wb.DBG_DRAW_WIREFRAME)
                colors = {tuple(x) for x in c.tolist()}
                assert colors == {(0.0, 1.0, 0.0), (0.0, 1.0, 1.0), (1.0, 1.0, 1.0)}  # ground, box, ball
                assert int(np.sum(np.all(c == (0, 1, 1), axis=1))) == 12  # the box's edges are cyan
    assert [s.name for s in order] == ["ACTIVE_TAG", "WANTS_DEACTIVATION", "ISLAND_SLEEPING"]
    assert wanting[0] == pytest.approx(2.0, abs=0.05)  # its own 2 s at rest
    assert wanting[-1] == pytest.approx(6.0, abs=0.05)  # until the ball's 2 s at rest, from t = 4 s
    assert len(wanting) == pytest.approx(4 * 60, abs=2)  # every step of the wait
    assert ball.activation_state == wb.ISLAND_SLEEPING and w.awake_count == 0


def test_static_bodies_sleep_from_creation_and_nothing_wakes_them():
    """Bullet's addRigidBody makes a static body ISLAND_SLEEPING; activate() leaves static bodies
    alone. Islands, contact wakes and the host's wakes skip them: a box falling on a static
    ground, resting, being woken and put to sleep again behaves as before."""
    w = wb.World()
    ground = w.create_body(wb.Box((5, 0.5, 5)), mass=0.0, position=(0, -0.5, 0))
    plane = w.create_body(wb.Plane((0, 1, 0), -3.0), mass=0.0)
    statics = [ground, plane]
    assert all(s.activation_state is wb.ISLAND_SLEEPING and s.is_sleeping for s in statics)
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 2.0, 0))
    assert box.activation_state is wb.ACTIVE_TAG and w.awake_count == 1

    def sleeps_within(seconds):
        for _ in range(int(seconds * 60)):
            w.step(1 / 60)
            assert all(s.activation_state == wb.ISLAND_SLEEPING for s in statics)
            assert w.awake_count <= 1
            if box.is_sleeping:
                return w.time
        return None

    t = sleeps_within(4.0)  # falls 1.5 m (0.55 s), then rests 2 s
    assert t is not None and 2.5 < t < 3.0
    assert abs(box.position[1] - 0.5) < 0.01
    # host wakes of a static body change nothing
    ground.activate()
    w.set_activation_states(statics, wb.ACTIVE_TAG)  # static bodies keep theirs
    assert all(s.activation_state == wb.ISLAND_SLEEPING for s in statics)
    assert box.is_sleeping and w.awake_count == 0
    w.sleeping = False  # wakes every body, the static ones excepted
    assert box.activation_state == wb.ACTIVE_TAG
    assert all(s.activation_state == wb.ISLAND_SLEEPING for s in statics)
    w.sleeping = True
    t0 = w.time
    t = sleeps_within(3.0)
    assert t is not None and 1.95 < t - t0 < 2.1
    box.linear_velocity = (0.0, 1.0, 0.0)  # woken by the host: hops, lands, sleeps again
    assert box.activation_state == wb.ACTIVE_TAG
    t0 = w.time
    t = sleeps_within(3.0)
    assert t is not None and 2.0 < t - t0 < 2.6
    w.destroy_body(box)  # what it touched (the ground) is woken: a static body stays asleep
    assert all(s.activation_state == wb.ISLAND_SLEEPING for s in statics)
    w.step(1 / 60)
    assert w.awake_count == 0


# -- sleeping never freezes a motion (issue 17): below Bullet's speed thresholds, a body also has to
# stop accelerating (its velocities stay within 0.1 m/s and 0.05 rad/s of those its sleep timer
# started with) before the timer may run out

def _quat_z(angle):
    return (0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2))


def _tilt_deg(body):
    q = body.rotation  # a rotation about z only
    return float(np.degrees(2 * np.arctan2(q[2], q[3])))


@pytest.mark.parametrize("joint", ["point_to_point", "hinge"])
def test_a_slow_pendulum_swings_on_for_30_s(joint):
    """A 1 m pendulum released at 5° swings at 0.27 m/s and 0.27 rad/s at most, under Bullet's
    0.8 m/s and 1 rad/s: on speed alone it fell asleep after 2 s and hung tilted."""
    w = wb.World()
    anchor = w.create_body(wb.Box((0.05, 0.05, 0.05)), mass=0.0, position=(0, 2, 0))
    a = np.radians(5.0)
    bob = w.create_body(wb.Sphere(0.1), mass=1.0, position=(np.sin(a), 2 - np.cos(a), 0))
    pivot = (-np.sin(a), np.cos(a), 0.0)  # the anchor's centre, in the bob's frame
    if joint == "hinge":
        w.add_constraint(wb.HingeConstraint(bob, pivot, (0, 0, 1), anchor, (0, 0, 0), (0, 0, 1)))
    else:
        w.add_constraint(wb.PointToPointConstraint(bob, pivot, anchor, (0, 0, 0)))
    angles = []
    for _ in range(30 * 60):
        w.step(1 / 60)
        assert bob.activation_state == wb.ACTIVE_TAG
        p = bob.position
        angles.append(np.degrees(np.arctan2(p[0], 2.0 - p[1])))
    last = np.array(angles[-5 * 60:])  # the last 5 s: 2.5 periods of 2.0 s
    assert np.sum(np.diff(np.sign(last)) != 0) >= 4  # still swinging through the bottom
    assert 4.5 < np.max(np.abs(last)) < 5.5  # with the amplitude it started with (measured: 5.00°)


def test_a_rocking_plank_sleeps_only_once_it_rests():
    """A plank rocking on a static ball from 5° (angular damping 0.5, so that it dies out) turns at
    0.3 rad/s at most: on speed alone it fell asleep after 2 s, tilted 1.7°. Now it rocks on and
    sleeps once its swing is under ~0.05 rad/s (measured: after 8.1 s, tilted 0.34°, its last second
    within 0.64°: a dense pile's contact kicks reach that too, see SLEEP_DRIFT_STEPS)."""
    w = wb.World()
    scenes.ground(w)
    r, h = 0.5, 0.05
    w.create_body(wb.Sphere(r), mass=0.0, position=(0, r, 0))
    a = np.radians(5.0)  # rolled 5° off the balance on top of the ball
    centre = (-(r + h) * np.sin(a) + r * a * np.cos(a), r + (r + h) * np.cos(a) + r * a * np.sin(a), 0.0)
    plank = w.create_body(wb.Box((1.0, h, 0.3)), mass=1.0, position=centre, rotation=_quat_z(a))
    plank.angular_damping = 0.5
    tilts = []
    for _ in range(15 * 60):
        w.step(1 / 60)
        if plank.is_sleeping:
            break
        tilts.append(_tilt_deg(plank))
    assert plank.is_sleeping
    assert len(tilts) > 6 * 60  # it rocked (1° and more until 5.5 s) ...
    assert np.max(np.abs(tilts[-60:])) < 0.8  # ... and fell asleep nearly at rest, not mid-rock
    assert abs(_tilt_deg(plank)) < 0.5


def test_a_box_sliding_to_a_stop_sleeps_where_it_stops():
    """On friction 0.02 a box sent at 0.7 m/s decelerates at 0.2 m/s² for 3.6 s (1.25 m): on speed
    alone it fell asleep after 2 s, 0.25 m short. Now it sleeps where a world without sleeping
    has it stop, within 2 s of the stop."""
    def world(sleeping):
        w = wb.World(sleeping=sleeping)
        scenes.ground(w, friction=0.02)
        box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0), linear_velocity=(0.7, 0, 0),
                            friction=0.02)
        return w, box

    free_world, free = world(False)
    stopped = None
    for k in range(6 * 60):
        free_world.step(1 / 60)
        if stopped is None and np.linalg.norm(free.linear_velocity) < 1e-3:
            stopped = k + 1
    rest = free.position
    assert stopped is not None and rest[0] > 1.2
    w, box = world(True)
    for k in range(6 * 60):
        w.step(1 / 60)
        if box.is_sleeping:
            break
    assert box.is_sleeping and stopped < k + 1 <= stopped + 2 * 60 + 1
    np.testing.assert_allclose(box.position, rest, atol=1e-3)  # the same steps until then, no freeze


def test_resting_stacks_still_sleep_within_2_s_of_coming_to_rest():
    """A tower placed at rest sleeps after 2 s (121 steps, before and after the rule); four boxes
    dropped on each other rattle after the last lands (up to 0.14 m/s, 1.5 mm) and sleep 2 s after
    they stay within 1 mm of where they rest (measured: rest at step 117, asleep at 236; on speed
    alone it was 150, mid-rattle)."""
    w = wb.World()
    scenes.tower(w, 4)
    run(w, 2.0)
    assert w.awake_count == 4
    w.step(1 / 60)
    assert w.awake_count == 0

    def dropped(sleeping):
        w = wb.World(sleeping=sleeping)
        scenes.ground(w)
        w.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0, positions=[(0, 1.0 + 1.2 * i, 0) for i in range(4)])
        return w

    free = dropped(False)
    poses = []
    for _ in range(8 * 60):
        free.step(1 / 60)
        poses.append(free.get_positions())
    poses = np.array(poses)
    rest = next(s for s in range(len(poses)) if np.max(np.linalg.norm(poses[s:] - poses[s], axis=2)) < 1e-3)
    w = dropped(True)
    steps = 0
    while w.awake_count and steps < 8 * 60:
        w.step(1 / 60)
        steps += 1
    assert w.awake_count == 0 and steps <= rest + int(2.25 * 60)


def test_the_1024_towers_all_sleep_after_2_s():
    """bench/islands.py's scene (32×32 towers of 4 boxes, placed at rest): every box asleep after
    2 s, as on speed alone (121 steps)."""
    w = wb.World()
    wb.scenes.islands(w, 32, 4)
    run(w, 2.0)
    assert w.awake_count == 4096
    w.step(1 / 60)
    assert w.awake_count == 0


def test_woken_teleported_and_weightless_bodies_sleep_again():
    """A body's window starts with its timer: one woken by a touch or teleported by the host is
    compared with its velocities after the wake, never with those it fell asleep with, so it sleeps
    2 s after it is at rest again. Without gravity a body drifting in a straight line sleeps (no
    acceleration), one circling on a tether at 0.5 m/s does not."""
    w = wb.World()
    scenes.ground(w)
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0))
    run(w, 2.5)
    assert box.is_sleeping
    box.position = (3.0, 0.5, 0.0)  # teleported, at rest on the ground: 121 steps again
    run(w, 2.0)
    assert box.activation_state == wb.ACTIVE_TAG
    w.step(1 / 60)
    assert box.is_sleeping
    ball = w.create_body(wb.Sphere(0.25), mass=1.0, position=(0.5, 0.25, 0), linear_velocity=(2.0, 0, 0))
    woke = False
    for _ in range(6 * 60):  # rolls into the box, which wakes, is pushed and stops again
        w.step(1 / 60)
        woke |= not box.is_sleeping
    assert woke and w.awake_count == 0 and box.position[0] > 3.01

    space = wb.World(gravity=(0, 0, 0))
    drifter = space.create_body(wb.Sphere(0.2), mass=1.0, position=(0, 5, 0), linear_velocity=(0.5, 0, 0))
    anchor = space.create_body(wb.Sphere(0.05), mass=0.0, position=(0, 0, 0))
    circler = space.create_body(wb.Sphere(0.2), mass=1.0, position=(1, 0, 0), linear_velocity=(0, 0, 0.5),
                                angular_velocity=(0, -0.5, 0))
    space.add_constraint(wb.PointToPointConstraint(circler, (-1, 0, 0), anchor, (0, 0, 0)))
    run(space, 6.0)
    assert drifter.is_sleeping and not circler.is_sleeping
    assert np.linalg.norm(circler.linear_velocity) == pytest.approx(0.5, rel=0.05)


def test_a_removed_joint_no_longer_links_its_bodies_islands():
    """Removing a joint re-captures no step; the islands' kernels read the joint count on the
    device, so the removed row (the last slot's, left behind by the swap-remove) links nothing:
    its two bodies, apart on the ground, are two islands again (before the fix they stayed one,
    and a destroyed body's reused slot could join another world's island)."""
    w = wb.World()
    w.create_body(wb.Box((20.0, 1.0, 20.0)), mass=0.0, position=(0.0, -1.0, 0.0))
    b = w.create_bodies(wb.Box((0.5, 0.5, 0.5)), 1.0, [[-6, 0.5, 0], [-4, 0.5, 0], [4, 0.5, 0], [6, 0.5, 0]])
    w.add_constraint(wb.PointToPointConstraint(b[0], (1.0, 0.0, 0.0), b[1], (-1.0, 0.0, 0.0)))
    last = w.add_constraint(wb.PointToPointConstraint(b[2], (1.0, 0.0, 0.0), b[3], (-1.0, 0.0, 0.0)))
    for _ in range(5):
        w.step(1 / 60)
    label = w.bodies_storage.read("island", b.indices)
    assert label[0] == label[1] and label[2] == label[3] and label[0] != label[2]
    w.remove_constraint(last)
    for _ in range(5):
        w.step(1 / 60)
    label = w.bodies_storage.read("island", b.indices)
    assert label[0] == label[1] and label[2] != label[3]
