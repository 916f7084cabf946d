"""Joints: the generic 6-DOF constraint, its presets, Bullet's CFM/ERP, islands and filtering."""

import math

import numpy as np
import pytest
import warp as wp

import warpbody as wb
from warpbody.kernels import joints as jk
from reference import quat_mul, rotate, solid_inertia

FREE = (1.0, 1.0, 1.0), (-1.0, -1.0, -1.0)  # lower > upper frees an axis


def _run(world, seconds, every=None):
    out = []
    for _ in range(int(round(seconds * 60))):
        world.step(1 / 60)
        if every is not None:
            out.append(every())
    return np.array(out)


def test_pendulum_period_matches_small_angle_theory():
    world = wb.World(sleeping=False)
    L, th0, r = 1.0, math.radians(5.0), 0.05
    ball = world.create_body(wb.Sphere(r), mass=1.0, position=(L * math.sin(th0), 5 - L * math.cos(th0), 0))
    c = wb.Generic6DofConstraint(ball, wb.Transform(origin=(-L * math.sin(th0), L * math.cos(th0), 0)),
                                 None, wb.Transform(origin=(0, 5, 0)))
    c.set_angular_limits(*FREE)
    world.add_constraint(c)

    def energy():  # J, above the lowest point: 0.0373 J of swing at 5°
        v, w, p = ball.linear_velocity, ball.angular_velocity, ball.position
        return 0.5 * v @ v + 0.5 * (0.4 * r * r) * w @ w + 9.81 * (p[1] - (5 - L))

    e0 = energy()
    xs, es = [], []
    for _ in range(600):
        world.step(1 / 60)
        xs.append(ball.position)
        es.append(energy())
    xs, es = np.array(xs), np.array(es) / e0 - 1.0
    x, t = xs[:, 0], np.arange(1, len(xs) + 1) / 60
    up = [t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i]) for i in range(len(x) - 1) if x[i] < 0 <= x[i + 1]]
    period = np.diff(up).mean()
    simple = 2 * math.pi * math.sqrt(L / 9.81)
    physical = 2 * math.pi * math.sqrt((0.4 * r * r + L * L) / (9.81 * L))
    assert abs(period - simple) / simple < 0.02
    assert abs(period - physical) / physical < 0.005
    rod = np.linalg.norm(xs - [0, 5, 0], axis=1)
    assert np.abs(rod - L).max() < 1e-3  # the locked linear axes hold the length
    assert x[-60:].max() > 0.95 * x[:60].max()
    # energy over 10 s, both ways (measured: +0.32 % / -0.41 % of the swing energy, ending at
    # +0.01 %; bounds ~2.5x): the joint neither pumps nor damps the swing
    assert es.max() < 0.008
    assert es.min() > -0.01
    assert abs(es[-60:].mean()) < 0.005  # no trend either (measured -0.07 %)


def test_hinge_holds_its_angular_limit():
    world = wb.World(sleeping=False)
    # a plank hinged at one end about z; gravity swings it down through the -30° stop
    plank = world.create_body(wb.Box((0.5, 0.05, 0.05)), mass=2.0, position=(0.5, 3, 0))
    hinge = wb.HingeConstraint(plank, pivot_a=(-0.5, 0, 0), axis_a=(0, 0, 1), lower=math.radians(-30),
                               upper=math.radians(30))
    world.add_constraint(hinge)
    angles, pivots, off_axis = [], [], []
    for _ in range(180):
        world.step(1 / 60)
        q = plank.rotation
        x_axis = rotate(q, np.array([1.0, 0, 0]))
        angles.append(math.degrees(math.atan2(x_axis[1], x_axis[0])))
        pivots.append(plank.position + rotate(q, np.array([-0.5, 0, 0])))
        off_axis.append(abs(rotate(q, np.array([0, 0, 1.0]))[2]))
    angles = np.array(angles)
    assert angles.min() > -31.0  # the stop holds within 1°
    assert abs(angles[-1] + 30.0) < 1.0  # and it rests on it
    assert np.abs(np.array(pivots) - [0, 3, 0]).max() < 1e-3
    assert min(off_axis) > math.cos(math.radians(0.5))  # the hinge axis stays put


def test_locked_axes_drift_under_a_millimetre_in_ten_seconds():
    world = wb.World(sleeping=False)
    # a slider along x: y and z locked against gravity, rotation locked, x free and moving
    box = world.create_body(wb.Box((0.2, 0.2, 0.2)), mass=1.0, position=(0, 2, 0), linear_velocity=(0.5, 0, 0))
    slider = wb.SliderConstraint(box, lower=1.0, upper=-1.0)
    world.add_constraint(slider)
    traj = _run(world, 10.0, lambda: np.r_[box.position, box.rotation])
    assert np.abs(traj[:, 1] - 2.0).max() < 1e-3
    assert np.abs(traj[:, 2]).max() < 1e-3
    assert np.abs(traj[:, 3:6]).max() < 1e-3  # no rotation
    assert traj[-1, 0] == pytest.approx(5.0, abs=0.05)  # the free axis coasts
    # the locked rows are solved as one exact block: measured 0.0 m of sag; with the rotation rows
    # solved by sweeps instead (a 4.5 m lever arm, 0.1 % a sweep) it is 0.074 mm
    assert np.abs(traj[:, 1:3] - (2.0, 0.0)).max() < 1e-5


def _sag(cfm, erp=0.2):
    world = wb.World(sleeping=False)
    box = world.create_body(wb.Box((0.25, 0.25, 0.25)), mass=1.0, position=(0, 2, 0))
    c = wb.Generic6DofConstraint(box)
    c.set_param(wb.STOP_CFM, cfm)
    c.set_param(wb.STOP_ERP, erp)
    world.add_constraint(c)
    _run(world, 4.0)
    return 2.0 - box.position[1]


def test_larger_cfm_sags_more():
    sags = [_sag(cfm) for cfm in (0.0, 0.01, 0.1, 0.5)]
    assert sags[0] < 1e-3
    assert all(b > a * 1.5 for a, b in zip(sags, sags[1:])), sags
    # the spring the CFM/ERP pair maps to: static sag = m g / k, k = m ERP / (CFM h²)
    h = 1 / 60
    assert sags[2] == pytest.approx(9.81 * 0.1 * h * h / 0.2, rel=0.05)


def _offset_after(erp, steps, substeps=8, max_force=None, ball=False):
    """The remaining x offset [m] of a box whose locked pivot starts 0.1 m from its target, and
    its speed after each step."""
    world = wb.World(gravity=(0, 0, 0), sleeping=False, solver_substeps=substeps)
    box = world.create_body(wb.Box((0.25, 0.25, 0.25)), mass=1.0, position=(0, 2, 0))
    if ball:  # the ball joint's world-frame fast path
        c = wb.PointToPointConstraint(box, (0, 0, 0), None, (0.1, 2, 0))
    else:
        c = wb.Generic6DofConstraint(box, wb.Transform(), None, wb.Transform(origin=(0.1, 2, 0)))
    c.set_param(wb.STOP_ERP, erp)
    if max_force is not None:
        c.max_force = max_force
    world.add_constraint(c)
    out, speed = [], []
    for _ in range(steps):
        world.step(1 / 60)
        out.append(0.1 - box.position[0])
        speed.append(np.linalg.norm(box.linear_velocity))
    return np.array(out), np.array(speed)


def test_erp_is_the_fraction_corrected_per_step():
    full, _ = _offset_after(1.0, 2)
    assert abs(full[0]) < 1e-5  # ERP 1: the whole offset in one step (measured 1.5e-9 m)
    assert abs(full[1]) < 1e-5  # and no overshoot after
    part, _ = _offset_after(0.2, 10)
    assert np.all(np.diff(part) < 0)
    # ERP is per step, whatever the substep count: the offset after k steps is 0.1 (1 - ERP)^k.
    # Measured within 2e-7 m (float32 at x = 0.1 m); bound 2e-6 m. ERP applied per substep would
    # leave 0.1·0.8^8 = 0.017 m after one step, ERP/n per substep 0.0817 m: both far outside.
    # A huge max_force takes the capped path (no position projection): there the velocity rows
    # alone must remove 1 - (1 - ERP)^(1/n) per substep.
    k = np.arange(1, 11)
    for erp in (0.2, 0.5):
        for substeps in (1, 2, 8):
            for kwargs in ({}, {"max_force": 1.0e6}, {"ball": True}):
                got, speed = _offset_after(erp, 10, substeps, **kwargs)
                assert np.abs(got - 0.1 * (1 - erp) ** k).max() < 2e-6, (erp, substeps, kwargs)
                # the relax pass takes the bias velocity back: the correction (up to 3 m/s of
                # it) leaves no momentum behind (measured exactly 0)
                assert speed.max() < 1e-4, (erp, substeps, kwargs)


def test_chain_of_twenty_links_stays_connected():
    world = wb.World(sleeping=False)
    n, half = 20, 0.1
    links = world.create_bodies(wb.Capsule(0.04, half), masses=0.2,
                                positions=[(2 * half * (k + 0.5), 10, 0) for k in range(n)],
                                rotations=np.tile([0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)], (n, 1)))
    # capsules along local y, turned to lie along x; the chain starts horizontal and falls
    world.add_constraint(wb.PointToPointConstraint(links[0], (0, half, 0), None, (0, 10, 0)))
    for k in range(n - 1):
        world.add_constraint(wb.PointToPointConstraint(links[k], (0, -half, 0), links[k + 1], (0, half, 0)),
                             disable_collisions_between_linked_bodies=True)
    inertia = solid_inertia(wb.Capsule(0.04, half), 0.2)  # closed form, not the engine's

    def energy():
        v, w, p, q = (world.get_linear_velocities(links), world.get_angular_velocities(links),
                      world.get_positions(links), world.get_rotations(links))
        w_body = np.array([rotate(qi * [-1, -1, -1, 1], wi) for qi, wi in zip(q, w)])
        return np.sum(0.5 * 0.2 * np.sum(v * v, axis=1) + 0.5 * w_body ** 2 @ inertia + 0.2 * 9.81 * p[:, 1])

    e0, worst, e_max = energy(), 0.0, -np.inf
    for _ in range(600):
        world.step(1 / 60)
        p, q = world.get_positions(links), world.get_rotations(links)
        ends_lo = np.array([p[k] + rotate(q[k], np.array([0, -half, 0])) for k in range(n)])
        ends_hi = np.array([p[k] + rotate(q[k], np.array([0, half, 0])) for k in range(n)])
        worst = max(worst, np.linalg.norm(ends_lo[:-1] - ends_hi[1:], axis=1).max(),
                    np.linalg.norm(ends_hi[0] - [0, 10, 0]))
        e_max = max(e_max, energy())
    assert worst < 0.01
    # energy both ways, against the 78 J the fall releases (4 kg, centre of mass 2 m down):
    # at most 0 J above the start (measured -0.007 J; +0.12 J with the bias on the whole error; bound
    # 0.5 J) and -34 J after 10 s (bound -50 J)
    assert e_max < e0 + 0.5  # no energy from nowhere: no explosion
    p = world.get_positions(links)
    assert p[-1][1] < 10 - 3.0  # and it hangs down
    assert e0 - 50.0 < energy() < e0  # the swing loses some (the solver damps, it never pumps)


def _pair_world(disable):
    world = wb.World(gravity=(0, 0, 0), sleeping=False)
    a = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 2, 0))
    b = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0.8, 2, 0))  # overlapping
    world.add_constraint(wb.FixedConstraint(a, b), disable_collisions_between_linked_bodies=disable)
    world.step(1 / 60)
    c = world.contacts()
    return np.sum(((c.body_a == a.index) & (c.body_b == b.index)) | ((c.body_a == b.index) & (c.body_b == a.index)))


def test_collisions_between_linked_bodies_off_only_when_asked():
    assert _pair_world(disable=True) == 0
    assert _pair_world(disable=False) > 0


def test_removing_a_constraint_frees_the_body():
    world = wb.World(sleeping=False)
    box = world.create_body(wb.Box((0.2,) * 3), mass=1.0, position=(0, 5, 0))
    c = world.add_constraint(wb.Generic6DofConstraint(box))
    _run(world, 0.5)
    assert box.position[1] == pytest.approx(5.0, abs=1e-3)
    assert np.linalg.norm(c.applied_force - [0, 9.81, 0]) < 0.05  # it carried the weight
    world.remove_constraint(c)
    assert not c.is_added and world.constraints == []
    _run(world, 0.5)
    assert box.linear_velocity[1] == pytest.approx(-9.81 * 0.5, rel=0.02)


def test_moving_frame_b_takes_effect_next_step():
    world = wb.World(gravity=(0, 0, 0), sleeping=False)
    box = world.create_body(wb.Box((0.2,) * 3), mass=1.0, position=(0, 1, 0))
    c = wb.Generic6DofConstraint(box)
    c.set_param(wb.STOP_ERP, 1.0)
    world.add_constraint(c)
    c.frame_b.origin = (0.3, 1, 0)
    world.step(1 / 60)
    assert box.position[0] == pytest.approx(0.3, abs=1e-3)


def test_linked_bodies_share_an_island_and_sleep_and_wake_together():
    world = wb.World()
    world.create_body(wb.Box((10, 0.5, 10)), mass=0.0, position=(0, -0.5, 0))
    a = world.create_body(wb.Box((0.25,) * 3), mass=1.0, position=(-1, 0.25, 0))
    b = world.create_body(wb.Box((0.25,) * 3), mass=1.0, position=(1, 0.25, 0))
    c = world.create_body(wb.Box((0.25,) * 3), mass=1.0, position=(4, 0.25, 0))  # not linked
    world.add_constraint(wb.PointToPointConstraint(a, (1, 0, 0), b, (-1, 0, 0)))
    _run(world, 3.0)
    assert all(x.is_sleeping for x in (a, b, c))
    world.apply_impulses([a], [(0, 0.5, 0)])
    assert not b.is_sleeping  # its island woke with a
    assert c.is_sleeping


def test_fixed_and_point_to_point_presets():
    world = wb.World(sleeping=False)
    anchor = world.create_body(wb.Box((0.2,) * 3), mass=1.0, position=(0, 3, 0))
    tip = world.create_body(wb.Box((0.2,) * 3), mass=1.0, position=(0.5, 3, 0))
    world.add_constraint(wb.FixedConstraint(anchor))  # welded to the world where it is
    world.add_constraint(wb.FixedConstraint(tip, anchor))  # a cantilever: torque through the weld
    _run(world, 2.0)
    assert np.linalg.norm(anchor.position - [0, 3, 0]) < 1e-3
    assert np.linalg.norm(tip.position - [0.5, 3, 0]) < 2e-3
    assert abs(tip.rotation[2]) < math.sin(math.radians(0.25))

    world2 = wb.World(sleeping=False)
    ball = world2.create_body(wb.Sphere(0.1), mass=1.0, position=(1, 3, 0))
    world2.add_constraint(wb.PointToPointConstraint(ball, (-1, 0, 0)))  # pivot B: where A is now
    path = _run(world2, 1.0, lambda: ball.position)
    assert np.abs(np.linalg.norm(path - [0, 3, 0], axis=1) - 1.0).max() < 1e-3
    assert path[:, 1].min() == pytest.approx(2.0, abs=0.01)  # it swung through the bottom


def _swing_twist_np(q):
    """Independent numpy swing–twist of q = swing · twist about x: (twist, swing y, swing z)."""
    n = math.hypot(q[0], q[3])
    twist = np.array([q[0] / n, 0.0, 0.0, q[3] / n])
    s = quat_mul(q, twist * [-1, -1, -1, 1])
    s = s if s[3] >= 0 else -s
    th = 2 * math.atan2(np.linalg.norm(s[:3]), s[3])
    sv = s[:3] / max(np.linalg.norm(s[:3]), 1e-12) * th
    alpha = (2 * math.atan2(q[0], q[3]) + math.pi) % (2 * math.pi) - math.pi
    return alpha, sv[1], sv[2]


def test_swing_twist_coordinates_have_no_gimbal_trap():
    """Swing y locked, twist and swing z free: the box turns 115° about its z axis (beyond the ±90°
    Euler XYZ allows), then spins about the twist axis and is pushed about the locked one."""
    world = wb.World(gravity=(0, 0, 0), sleeping=False)
    box = world.create_body(wb.Box((0.3, 0.2, 0.1)), mass=1.0, position=(0, 1, 0))
    c = wb.Generic6DofConstraint(box)  # frame A on the box, frame B the world
    c.set_angular_limits((1.0, 0.0, 1.0), (-1.0, 0.0, -1.0))
    world.add_constraint(c)
    box.angular_velocity = (0, 0, 2.0)
    coords = []
    for k in range(120):
        if k == 60:
            q = box.rotation
            # about world x (frame B's x: the twist axis seen from the box) and the box's own y
            box.angular_velocity = box.angular_velocity + [1.5, 0, 0] + rotate(q, np.array([0, 1.0, 0]))
        world.step(1 / 60)
        q_rel = box.rotation * [-1, -1, -1, 1]  # frame B relative to frame A
        coords.append(_swing_twist_np(q_rel))
    coords = np.degrees(np.array(coords))
    assert abs(coords[59, 2]) > 110.0  # the swing about z went past 90°
    assert np.abs(coords[:, 1]).max() < 1.0  # the locked swing axis held all along
    assert abs(coords[-1, 0] - coords[60, 0]) > 20.0  # the twist stayed free


@wp.kernel
def _decompose(qs: wp.array(dtype=wp.quat), out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    alpha, sigma = jk.swing_twist(qs[i])
    out[i] = wp.vec3(alpha, sigma[1], sigma[2])


def test_swing_twist_decomposition_reconstructs_the_rotation(rng):
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    out = wp.zeros(200, dtype=wp.vec3)
    wp.launch(_decompose, dim=200, inputs=[wp.array(q, dtype=wp.quat)], outputs=[out])
    ang = out.numpy().astype(np.float64)
    for qi, (alpha, sy, sz) in zip(q, ang):
        swing = np.array([0.0, sy, sz])
        th = np.linalg.norm(swing)
        s = np.r_[np.sin(th / 2) * swing / max(th, 1e-12), np.cos(th / 2)]
        t = np.array([math.sin(alpha / 2), 0, 0, math.cos(alpha / 2)])
        r = quat_mul(s, t)
        assert min(np.abs(r - qi).max(), np.abs(r + qi).max()) < 1e-4


def test_frequency_description_is_the_same_spring():
    # a soft linear axis set as a 2 Hz undamped spring oscillates at 2 Hz
    world = wb.World(gravity=(0, 0, 0), sleeping=False)
    box = world.create_body(wb.Box((0.2,) * 3), mass=3.0, position=(0.1, 1, 0))
    c = wb.Generic6DofConstraint(box, wb.Transform(), None, wb.Transform(origin=(0, 1, 0)))
    c.set_frequency(0, 2.0, 0.0)
    world.add_constraint(c)
    x = _run(world, 3.0, lambda: box.position[0])
    t = np.arange(1, len(x) + 1) / 60
    down = [t[i] for i in range(len(x) - 1) if x[i] > 0 >= x[i + 1]]
    assert 1.0 / np.diff(down).mean() == pytest.approx(2.0, rel=0.05)
    # conversions invert each other
    cfm, erp = wb.cfm_erp_from_frequency(2.0, 0.7, 1 / 60)
    f, z = wb.frequency_from_cfm_erp(cfm, erp, 1 / 60)
    assert (f, z) == pytest.approx((2.0, 0.7))
    k, d = wb.spring_from_cfm_erp(cfm, erp, 1 / 60, effective_mass=3.0)
    assert k == pytest.approx(3.0 * (2 * math.pi * 2.0) ** 2)
    assert d == pytest.approx(2 * 0.7 * math.sqrt(k * 3.0))
    assert wb.cfm_erp_from_spring(k, d, 1 / 60, effective_mass=3.0) == pytest.approx((cfm, erp))


def test_bad_constraint_inputs_raise_and_change_nothing():
    world = wb.World()
    ground = world.create_body(wb.Box((5, 0.5, 5)), mass=0.0)
    box = world.create_body(wb.Box((0.2,) * 3), mass=1.0, position=(0, 2, 0))
    other = wb.World().create_body(wb.Sphere(0.1), mass=1.0)
    with pytest.raises(wb.InvalidArgumentError):
        world.add_constraint(wb.Generic6DofConstraint(ground))  # nothing dynamic
    with pytest.raises(wb.InvalidHandleError):
        wb.Generic6DofConstraint(box, None, other)
    with pytest.raises(wb.InvalidArgumentError):
        wb.Generic6DofConstraint(box, None, box)
    c = wb.Generic6DofConstraint(box)
    for bad in (lambda: c.set_param(wb.STOP_ERP, 1.5, 0), lambda: c.set_param(wb.STOP_CFM, -1, 0),
                lambda: c.set_param(wb.STOP_CFM, 0.1, 6), lambda: c.set_param(wb.CFM, -0.1, 0),
                lambda: c.set_param(wb.ERP, 0.0, 0),
                lambda: c.set_angular_limits((-4, 0, 0), (4, 0, 0)), lambda: c.set_linear_limits((0, 0), (1, 1)),
                lambda: setattr(c.frame_b, "origin", (np.nan, 0, 0)), lambda: world.add_constraint("hinge")):
        with pytest.raises(wb.InvalidArgumentError):
            bad()
    assert c.get_param(wb.STOP_ERP, 0) == 0.2 and c.get_param(wb.STOP_CFM, 5) == 0.0  # Bullet's
    world.add_constraint(c)
    with pytest.raises(wb.InvalidArgumentError):
        world.add_constraint(c)
    assert world.constraints == [c]
    world.destroy_body(box)  # a constraint does not outlive its body
    assert world.constraints == [] and not c.is_added
    with pytest.raises(wb.InvalidArgumentError):
        world.remove_constraint(c)
    world.step(1 / 60)


def test_debug_lines_draw_constraint_frames_and_limits():
    world = wb.World(gravity=(0, 0, 0))
    box = world.create_body(wb.Box((0.5, 0.1, 0.1)), mass=1.0, position=(0.5, 2, 0))
    hinge = world.add_constraint(wb.HingeConstraint(box, pivot_a=(-0.5, 0, 0), axis_a=(0, 0, 1),
                                                    lower=-math.pi / 4, upper=math.pi / 3))
    s, e, c = world.debug_lines(wb.DBG_DRAW_CONSTRAINTS)
    assert len(s) == 7
    pivot = np.array([0.0, 2.0, 0.0])
    assert np.allclose(s, pivot, atol=1e-5)  # every frame line starts at the (coincident) pivots
    # frame A's x axis is the hinge axis (world z), drawn red
    red = np.all(np.isclose(c, [1, 0, 0]), axis=1)
    assert np.allclose(e[red][0] - pivot, [0, 0, 0.3], atol=1e-5)
    s, e, c = world.debug_lines(wb.DBG_DRAW_CONSTRAINT_LIMITS)
    assert len(s) == 12  # the twist range as an arc; no linear travel (all locked)
    r = np.linalg.norm(np.r_[s, e] - pivot, axis=1)
    assert np.allclose(r, 0.25, atol=1e-5)
    assert np.allclose(np.r_[s, e][:, 2], 0.0, atol=1e-5)  # in the plane normal to the hinge axis
    ang = np.arctan2(np.r_[s, e][:, 1] - 2.0, np.r_[s, e][:, 0])
    span = np.degrees(ang.max() - ang.min())
    assert span == pytest.approx(105.0, abs=0.5)  # from -45° to +60°
    hinge.frame_b.origin = (1.0, 2.0, 0.0)  # moved between steps: drawn where it now is
    s, e, c = world.debug_lines(wb.DBG_DRAW_CONSTRAINTS)
    gap = np.all(np.isclose(c, [1, 0, 1]), axis=1)
    assert np.allclose(e[gap][0], [1.0, 2.0, 0.0], atol=1e-5)


def test_reusing_a_removed_joints_slot_starts_from_zero_impulses():
    world = wb.World(sleeping=False)
    bs = world.create_bodies(wb.Sphere(0.1), masses=1.0, positions=[(0, 1, 0), (1, 1, 0), (2, 1, 0)])
    a = world.add_constraint(wb.Generic6DofConstraint(bs[0]))
    b = world.add_constraint(wb.Generic6DofConstraint(bs[1]))
    world.step(1 / 60)  # b now stores the impulse that holds its sphere up
    world.remove_constraint(b)
    c = world.add_constraint(wb.Generic6DofConstraint(bs[2]))  # takes b's old slot ...
    world.remove_constraint(a)  # ... and then moves into a's
    world.joint_storage.sync()
    assert np.all(world.joint_storage.impulse_lower.numpy()[c.slot] == 0.0)
    with pytest.raises(wb.InvalidArgumentError):
        c.disable_collisions = True  # set through add_constraint
    for bad in (lambda: c.set_limit("x", 0, 0), lambda: world.add_constraints(c), lambda: world.add_constraints(5)):
        with pytest.raises(wb.InvalidArgumentError):
            bad()


def test_a_replaced_frame_no_longer_touches_the_constraint():
    world = wb.World(gravity=(0, 0, 0))
    box = world.create_body(wb.Box((0.2,) * 3), mass=1.0, position=(0, 1, 0))
    c = world.add_constraint(wb.Generic6DofConstraint(box))
    _run(world, 3.0)
    assert box.is_sleeping  # a joint counts as support: it sleeps in place
    old = c.frame_b
    c.frame_b = old.copy()  # the same pose, a new Transform
    _run(world, 3.0)
    assert box.is_sleeping
    old.origin = (5.0, 1.0, 0.0)  # an edit of the detached frame neither wakes nor moves the box
    assert box.is_sleeping
    c.frame_b.origin = (0.1, 1.0, 0.0)  # the attached one does, at the next step
    assert not box.is_sleeping
    c.set_param(wb.STOP_ERP, 1.0)
    world.step(1 / 60)
    assert box.position[0] == pytest.approx(0.1, abs=1e-3)


def _free_fall(accel, steps, substeps=8, h=1 / 60):
    """Distance [m] after each step from rest under ``accel``: semi-implicit Euler per substep
    (v += a hs, then x += v hs), i.e. a hs² N(N+1)/2 after N substeps."""
    hs, n = h / substeps, substeps * np.arange(1, steps + 1)
    return accel * hs * hs * n * (n + 1) / 2


def test_a_limited_linear_axis_falls_freely_then_rests_on_its_stops():
    world = wb.World(sleeping=False)
    box = world.create_body(wb.Box((0.1,) * 3), mass=1.0, position=(0, 2, 0))
    c = wb.Generic6DofConstraint(box, wb.Transform(), None, wb.Transform(origin=(0, 2, 0)))
    # axis 1 = pivot B − pivot A along y = how far the box has dropped: limited to [-0.2, 0.5]
    c.set_linear_limits((0, -0.2, 0), (0, 0.5, 0))
    world.add_constraint(c)
    ys = _run(world, 2.0, lambda: box.position[1])
    drop = _free_fall(9.81, len(ys))
    inside = drop < 0.5
    assert inside.sum() >= 15
    # inside the range the axis is free: a free fall (measured within 2e-7 m)
    assert np.abs(ys[inside] - (2.0 - drop[inside])).max() < 1e-5
    # then it rests on the upper stop, to the mm (measured exact to float32), never past it
    assert ys.min() > 1.5 - 1e-3
    assert ys[-1] == pytest.approx(1.5, abs=1e-3)
    assert np.linalg.norm(c.applied_force - [0, 9.81, 0]) < 0.01  # the stop carries the weight
    # thrown up at 6 m/s (1.83 m of rise unchecked) it stops at the lower stop, y = 2.2
    box.linear_velocity = (0, 6.0, 0)
    ys = _run(world, 3.0, lambda: box.position[1])
    assert ys.max() == pytest.approx(2.2, abs=1e-3)  # measured 2.19996
    assert ys[-1] == pytest.approx(1.5, abs=1e-3)  # and falls back onto the upper one
    assert np.abs(box.position[[0, 2]]).max() < 1e-4  # the locked axes held (measured 0)

    # the limits are along frame A's axes: frame A turned so its x axis points down (world -y)
    down = np.array([0, 0, -math.sin(math.pi / 4), math.cos(math.pi / 4)])  # -90° about z
    world = wb.World(sleeping=False)
    box = world.create_body(wb.Box((0.1,) * 3), mass=1.0, position=(0, 2, 0))
    c = wb.Generic6DofConstraint(box, wb.Transform(rotation=down), None,
                                 wb.Transform(origin=(0, 2, 0), rotation=down))
    c.set_linear_limits((-0.4, 0, 0), (0.3, 0, 0))  # x = (pb − pa)·(−y) = −drop ≥ −0.4
    world.add_constraint(c)
    _run(world, 2.0)
    assert np.abs(box.position - [0, 1.6, 0]).max() < 1e-3  # measured 1e-7


def test_slider_limits_stop_the_travel_along_its_axis():
    th = math.radians(30)
    tilt = np.array([0, 0, -math.sin(th / 2), math.cos(th / 2)])  # the rail: x turned 30° down
    rail = rotate(tilt, np.array([1.0, 0, 0]))
    world = wb.World(sleeping=False)
    box = world.create_body(wb.Box((0.1,) * 3), mass=1.0, position=(0, 2, 0))
    # the coordinate is pivot B − pivot A: sliding s down the rail makes it −s, so s ∈ [-0.2, 0.6]
    slider = wb.SliderConstraint(box, wb.Transform(rotation=tilt), lower=-0.6, upper=0.2)
    world.add_constraint(slider)
    p0 = box.position
    path = _run(world, 2.0, lambda: box.position - p0)
    s = path @ rail
    slide = _free_fall(9.81 * math.sin(th), len(s))
    inside = slide < 0.6
    assert inside.sum() >= 20
    assert np.abs(s[inside] - slide[inside]).max() < 1e-5  # a frictionless rail (measured 3e-7 m)
    assert s.max() < 0.6 + 1e-3 and s[-1] == pytest.approx(0.6, abs=1e-3)  # rests on the stop
    off_rail = path - np.outer(s, rail)
    assert np.abs(off_rail).max() < 1e-3  # measured 5e-5 m
    box.linear_velocity = -3.0 * rail  # 0.92 m of climb unchecked: the other stop at s = -0.2
    s = (_run(world, 3.0, lambda: box.position - p0)) @ rail
    assert s.min() == pytest.approx(-0.2, abs=1e-3)  # measured -0.19996
    assert s[-1] == pytest.approx(0.6, abs=1e-3)
    assert np.abs(box.rotation[:3]).max() < 1e-4  # rotation locked


@pytest.mark.parametrize("mass", [1.0, 2.0])
def test_max_force_lets_a_locked_axis_slip_under_a_heavier_load(mass):
    def hold(f):
        world = wb.World(sleeping=False)
        box = world.create_body(wb.Box((0.1,) * 3), mass=mass, position=(0, 2, 0))
        c = world.add_constraint(wb.Generic6DofConstraint(box))  # every axis locked
        c.max_force = f
        v = _run(world, 1.0, lambda: box.linear_velocity[1])
        return box, c, v

    def drop(box):
        return 2.0 - box.position[1]

    weight = mass * 9.81
    # F < m g: the box accelerates at (m g − F)/m (measured to 0.01 %), the pull stays F
    box, c, v = hold(6.0)
    accel = np.diff(v) * 60
    assert np.abs(accel[5:] + (weight - 6.0) / mass).max() < 0.01 * (weight - 6.0) / mass
    assert np.linalg.norm(c.applied_force - [0, 6.0, 0]) < 0.01 * 6.0
    # and its position is that of the free slip (no projection pulls a capped row back): measured
    # within 1e-5 relative of the closed form
    assert drop(box) == pytest.approx(_free_fall((weight - 6.0) / mass, 60)[-1], rel=1e-3)
    assert np.abs(box.position[[0, 2]]).max() < 1e-4 and np.abs(box.rotation[:3]).max() < 1e-4
    # F > m g: it holds (measured: not a micrometre of drop) and carries exactly the weight
    box, c, v = hold(1.5 * weight)
    assert abs(drop(box)) < 1e-4
    assert np.linalg.norm(c.applied_force - [0, weight, 0]) < 1e-3 * weight


def test_applied_torque_is_what_holds_the_beam():
    g = 9.81
    # a vertical hinge holds a horizontal beam: the swing rows carry m g L about z
    m, L = 2.0, 0.5
    world = wb.World(sleeping=False)
    beam = world.create_body(wb.Box((L, 0.05, 0.05)), mass=m, position=(L, 3, 0))
    hinge = world.add_constraint(wb.HingeConstraint(beam, pivot_a=(-L, 0, 0), axis_a=(0, 1, 0)))
    _run(world, 1.0)
    # measured exact to 1e-6 relative; bound 0.5 %
    assert np.abs(hinge.applied_torque - [0, 0, m * g * L]).max() < 0.005 * m * g * L
    assert np.linalg.norm(hinge.applied_force - [0, m * g, 0]) < 0.005 * m * g
    # a hinge about z resting on a stop: that stop's row carries m g L cos 30°, with the sign of
    # the side the plank hangs on (the lower stop for a plank right of its pivot, the upper left)
    for side, stop in ((1.0, -30.0), (-1.0, 30.0)):
        world = wb.World(sleeping=False)
        plank = world.create_body(wb.Box((L, 0.05, 0.05)), mass=m, position=(side * L, 3, 0))
        hinge = world.add_constraint(wb.HingeConstraint(plank, pivot_a=(-side * L, 0, 0), axis_a=(0, 0, 1),
                                                        lower=math.radians(-30), upper=math.radians(30)))
        _run(world, 3.0)
        x_axis = rotate(plank.rotation, np.array([1.0, 0, 0]))
        assert math.degrees(math.atan2(x_axis[1], x_axis[0])) == pytest.approx(stop, abs=0.5)
        expect = side * m * g * L * math.cos(math.radians(30))
        assert np.abs(hinge.applied_torque - [0, 0, expect]).max() < 0.005 * m * g * L  # measured 1e-7


def test_joint_grid_swings_down_connected_without_gaining_energy():
    world = wb.World(sleeping=False)
    n, m, r = 10, 1.0, 0.1
    scene = wb.scenes.joint_grid(world, n, radius=r, mass=m)
    joints = scene.extra["constraints"]
    assert len(joints) == 2 * n * (n - 1) + n
    ia = np.array([j.body_a.index for j in joints])
    ib = np.array([-1 if j.body_b is None else j.body_b.index for j in joints])
    fa, fb = np.array([j.frame_a.origin for j in joints]), np.array([j.frame_b.origin for j in joints])
    slots = scene.dynamic.indices

    def gap():
        p, q = np.zeros((world.capacity, 3)), np.zeros((world.capacity, 4))
        p[slots], q[slots] = world.get_positions(scene.dynamic), world.get_rotations(scene.dynamic)
        pa = p[ia] + rotate(q[ia], fa)
        bi = np.maximum(ib, 0)
        pb = np.where((ib >= 0)[:, None], p[bi] + rotate(q[bi], fb), fb)
        return np.linalg.norm(pa - pb, axis=1).max()

    def energy():
        v, w = world.get_linear_velocities(scene.dynamic), world.get_angular_velocities(scene.dynamic)
        y = world.get_positions(scene.dynamic)[:, 1]
        return np.sum(0.5 * m * np.sum(v * v, axis=1) + 0.2 * m * r * r * np.sum(w * w, axis=1) + m * 9.81 * y)

    e0 = energy()  # at rest at 40 m
    gaps, es = [], []
    for _ in range(240):
        world.step(1 / 60)
        gaps.append(gap())
        es.append(energy() - e0)
    gaps, es = np.array(gaps), np.array(es)
    # the first 2 s (the sheet swings down): gaps under 1.7 mm (measured 1.66 mm); then the free
    # edge whips and the worst gap is 13.1 mm (at 2.5 s); bounds ~1.5-2x
    assert gaps[:120].max() < 3e-3
    assert gaps.max() < 0.02
    # energy: never above the start (measured -0.16 J at most, against ~1300 J released), and the
    # solver's loss bounded: -24 J by 2 s, -566 J by 4 s (the whip of the free edge)
    assert es.max() < 1.0
    assert es[:120].min() > -60.0
    assert es.min() > -850.0
    assert world.get_positions(scene.dynamic)[:, 1].min() < 40.0 - 2.5  # it did swing down (37.2)


# ------------------------------------------------------------------------------------------------
# issue 17: tiny steps, and a weld that fights a contact


def _pile_with_an_off_target_weld():
    """60 boxes resting in 3 layers, two of the top ones welded 0.2 m off the weld's target (their
    own contact off, so that the weld only pulls against the boxes around them)."""
    world = wb.World()
    wb.scenes.ground(world)
    rng = np.random.default_rng(0)
    boxes = [world.create_body(wb.Box((0.3, 0.3, 0.3)), mass=1.0,
                               position=(0.62 * i + rng.uniform(-0.02, 0.02), 0.3 + 0.61 * layer,
                                         0.62 * k + rng.uniform(-0.02, 0.02)))
             for layer in range(3) for i in range(4) for k in range(5)]
    weld = wb.FixedConstraint(boxes[40], boxes[41])
    weld.frame_b.origin = (0.2, 0.0, 0.0)
    world.add_constraint(weld, disable_collisions_between_linked_bodies=True)
    for _ in range(60):
        world.step(1 / 60)
    return world


def test_a_tiny_step_leaves_a_pile_with_an_off_target_weld_finite_and_calm():
    """A 1e-7 s step in a resting pile whose weld is off target: the step changes no velocity by
    more than the contacts' warm start of the last step can, and the steps after it stay calm. The
    weld's bias rate, ERP / h, made a correction velocity of ~1e5 m/s in the tiny step that the
    contacts around it could not take back: 178 m/s after it, 207 m/s in the next second (and, in
    a looser pile, 60 of 61 bodies NaN after the next step)."""
    world = _pile_with_an_off_target_weld()
    v0 = world.get_linear_velocities()
    assert np.linalg.norm(v0, axis=1).max() < 0.01  # at rest (measured 2e-5 m/s)
    world.step(1e-7, max_substeps=0)
    v1 = world.get_linear_velocities()
    assert np.all(np.isfinite(v1)) and np.all(np.isfinite(world.get_positions()))
    assert np.abs(v1 - v0).max() < 0.1  # measured 0.026 m/s: last step's contact impulses, re-applied
    for _ in range(60):
        world.step(1 / 60)
        v = world.get_linear_velocities()
        assert np.all(np.isfinite(v)) and np.all(np.isfinite(world.get_positions()))
        assert np.linalg.norm(v, axis=1).max() < 0.1  # measured 0.0063 m/s


def _one_of_each_joint(world):
    """A ball, a weld, a hinge on its stop, a slider, a spring and a force-capped pick, all loaded."""
    bodies = [world.create_body(wb.Box((0.1, 0.2, 0.1)), mass=1.0, position=(2.0 * k, 3.0, 0.0)) for k in range(7)]
    cs = [wb.PointToPointConstraint(bodies[0], (0.0, 0.25, 0.0)),  # a little off: the pivot is pulled in
          wb.FixedConstraint(bodies[1], bodies[2]),
          wb.HingeConstraint(bodies[3], pivot_a=(0.0, 0.2, 0.0), axis_a=(0, 0, 1), lower=-0.1, upper=0.1),
          wb.SliderConstraint(bodies[4], lower=-0.05, upper=0.05),
          wb.Generic6DofConstraint(bodies[5]),
          wb.Generic6DofConstraint(bodies[6])]
    cs[1].frame_b.origin = (0.0, 0.3, 0.0)  # the weld's target is off too
    cs[4].set_frequency(None, 2.0, 0.5)
    cs[5].max_force = 50.0  # holds its 9.81 N, pulled 0.5 m off
    cs[5].frame_b.origin = (12.5, 3.0, 0.0)
    world.add_constraints(cs)
    return bodies, cs


@pytest.mark.parametrize("dt", [1e-7, 1e-20, 1e-38, 1e-40, 1e-45])
def test_every_joint_kind_takes_a_tiny_step_and_stays_finite(dt):
    """Coefficients stay finite for any dt > 0: with a joint, dt ≤ 1e-40 gave NaN at once (the
    rigid rows' bias rate, 1 / h in float32, overflowed to inf and met a zero error)."""
    world = wb.World()
    bodies, cs = _one_of_each_joint(world)
    for _ in range(20):
        world.step(1 / 60)
    v0 = world.get_linear_velocities()
    w0 = world.get_angular_velocities()
    world.step(dt, max_substeps=0)
    for getter in (world.get_positions, world.get_rotations, world.get_linear_velocities,
                   world.get_angular_velocities):
        assert np.all(np.isfinite(getter())), getter.__name__
    for c in cs:
        assert np.all(np.isfinite(c.applied_force)) and np.all(np.isfinite(c.applied_torque))
    # nothing can happen in so short a step but the joints' warm start of the last one (g·h at most)
    assert np.abs(world.get_linear_velocities() - v0).max() < 0.5
    assert np.abs(world.get_angular_velocities() - w0).max() < 5.0
    for _ in range(30):
        world.step(1 / 60)
        assert np.all(np.isfinite(world.get_linear_velocities()))
    # the welded pair has nothing to hang from: it falls freely (8.2 m/s after these 50 steps)
    assert np.linalg.norm(world.get_linear_velocities(), axis=1).max() < 10.0


def test_a_weld_fighting_a_contact_does_not_pump_energy():
    """Two overlapping boxes welded where they overlap, collisions on, no gravity: the contact
    pushes them apart and the weld pulls them back, and neither may turn that into motion (no
    external force acts: any speed is energy from nowhere). Before, 20 random pairs reached
    100-240 m/s; the joint and contact impulses grew by the same amount every step."""
    world = wb.World(gravity=(0, 0, 0), sleeping=False)
    rng = np.random.default_rng(0)
    welds = []
    for k in range(20):
        centre = np.array([20.0 * k, 0.0, 0.0])
        qa, qb = (q / np.linalg.norm(q) for q in rng.normal(size=(2, 4)))
        offset = rng.normal(size=3)
        offset *= rng.uniform(0.2, 0.6) / np.linalg.norm(offset)
        a = world.create_body(wb.Box(rng.uniform(0.2, 0.6, 3)), mass=1.0, position=centre, rotation=qa)
        b = world.create_body(wb.Box(rng.uniform(0.2, 0.6, 3)), mass=rng.uniform(0.5, 2.0),
                              position=centre + offset, rotation=qb)
        welds.append(wb.FixedConstraint(a, b))
    world.add_constraints(welds)
    worst = 0.0
    for _ in range(600):
        world.step(1 / 60)
        v, w = world.get_linear_velocities(), world.get_angular_velocities()
        assert np.all(np.isfinite(v)) and np.all(np.isfinite(w))
        worst = max(worst, np.linalg.norm(v, axis=1).max())
    assert len(world.contacts()) >= 20  # they do touch
    assert worst < 1e-3, worst  # measured 0: the contact holds them apart, the weld holds still


# ---- found by the fuzz (tests/fuzz.py) ---------------------------------------------------------
@pytest.mark.parametrize("distance", [1e12, 1e15, 1e18])
def test_a_ball_joint_with_a_far_pivot_stays_finite(distance):
    """A ball joint whose pivot lies 1e12 m from body b's centre: its 3×3 block has entries of
    1e24, and the adjugate inverse's determinant (their cube) overflowed float32: NaN. The block is
    inverted at unit scale now."""
    w = wb.World()
    a = w.create_body(wb.Box((0.4, 0.3, 0.4)), mass=2.0, position=(0.0, 3.0, 0.0))
    b = w.create_body(wb.Cylinder(0.9, 0.76), mass=3.5, position=(-distance, 3.0, 0.0))
    w.add_constraint(wb.PointToPointConstraint(a, (0.0, 0.0, 0.0), b))
    for _ in range(10):
        w.step(1 / 60)
    for body in (a, b):
        assert np.all(np.isfinite(body.position)) and np.all(np.isfinite(body.linear_velocity))
    assert a.position[1] == pytest.approx(2.862, abs=1e-2)  # falls as the welded pair does


def test_ball_joints_of_one_pass_keep_their_own_erp():
    """Ball joints of three ERPs solved in one color (each box on its own world pivot, swinging):
    each box moves bit for bit as its joint alone in a World of its own. The solve takes a joint's
    bias rate from the last ERP it computed one for, so a stale one would show."""
    setups = [(0.2, (0.0, 2.0, 0.0)), (0.8, (3.0, 2.0, 0.0)), (0.2, (6.0, 2.0, 0.0)), (0.05, (9.0, 2.0, 0.0))]

    def build(world, erp, pivot):
        box = world.create_body(wb.Box((0.1, 0.2, 0.3)), mass=1.0, position=np.add(pivot, (0.6, 0.0, 0.2)),
                                angular_velocity=(1.0, 2.0, 3.0))
        c = wb.PointToPointConstraint(box, (-0.6, 0.0, -0.2), None, pivot)
        c.set_param(wb.STOP_ERP, erp)
        world.add_constraint(c)
        return box

    together = wb.World(sleeping=False)
    boxes = [build(together, *s) for s in setups]
    alone = []
    for s in setups:
        w = wb.World(sleeping=False)
        alone.append((w, build(w, *s)))
    for _ in range(40):
        together.step(1 / 60)
        for w, _b in alone:
            w.step(1 / 60)
    for b, (_w, a) in zip(boxes, alone):
        assert np.array_equal(b.position, a.position) and np.array_equal(b.rotation, a.rotation)
    assert not np.allclose(alone[0][1].position - setups[0][1], alone[1][1].position - setups[1][1])
