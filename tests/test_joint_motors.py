"""Motors (Bullet's, on the generic 6-DOF constraint) and drives (UsdPhysics' / PhysX's), against
analytic results: the target velocity reached, the acceleration a capped torque gives, a servo
that reaches its target and holds it, a drive's damped oscillation, CFM as a damper; and the
rules (a stop wins over its motor, a locked axis cannot be driven), snapshots, USD both ways."""

import math

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdPhysics

import warpbody as wb

DT = 1.0 / 60.0
BAR = (0.5, 0.1, 0.1)  # half extents of the arms below


def _bar_inertia_z(mass, half=BAR):
    """About a z axis through the centre."""
    return mass * ((2 * half[0]) ** 2 + (2 * half[1]) ** 2) / 12.0


def _angle_z(body):
    q = body.rotation
    return 2.0 * math.atan2(q[2], q[3])


def _hinge_world(gravity=(0.0, 0.0, 0.0), mass=2.0, pivot=(0.0, 0.0, 0.0), **kw):
    """A bar hinged to the world about z through its point ``pivot`` (its local frame)."""
    world = wb.World(gravity=gravity, sleeping=False, **kw)
    bar = world.create_body(wb.Box(BAR), mass=mass, position=(0.0, 2.0, 0.0))
    hinge = wb.HingeConstraint(bar, pivot, (0.0, 0.0, 1.0))
    world.add_constraint(hinge)
    return world, bar, hinge


def test_a_motor_spins_a_hinge_at_its_target_velocity_against_gravity():
    """A bar hinged at its end, in gravity (a load torque that changes with the angle): after the
    first step its angular velocity is the motor's target within 1 % at every step."""
    world, bar, hinge = _hinge_world(gravity=(0.0, -9.81, 0.0), pivot=(-0.5, 0.0, 0.0))
    hinge.set_motor(3, 3.0, 200.0)  # m g l = 9.8 N m at most
    assert list(hinge.motor_enabled) == [False, False, False, True, False, False]
    for _ in range(120):
        world.step(DT)
        w = bar.angular_velocity
        assert w[2] == pytest.approx(3.0, rel=0.01)  # a's velocity relative to the world: Bullet's sign
        assert abs(w[0]) < 1e-4 and abs(w[1]) < 1e-4
    # the pivot held: the bar's end stays at the hinge
    end = bar.position + wb.quat.rotate(bar.rotation, (-0.5, 0.0, 0.0))
    np.testing.assert_allclose(end, (-0.5, 2.0, 0.0), atol=2e-3)


def test_a_motor_between_two_bodies_drives_their_relative_velocity_and_conserves_momentum():
    world = wb.World(gravity=(0.0, 0.0, 0.0), sleeping=False)
    a = world.create_body(wb.Box(BAR), mass=2.0, position=(0.0, 2.0, 0.0))
    b = world.create_body(wb.Box(BAR), mass=6.0, position=(0.0, 2.0, 0.5))
    hinge = wb.HingeConstraint(a, (0.0, 0.0, 0.25), (0.0, 0.0, 1.0), b)
    world.add_constraint(hinge, disable_collisions_between_linked_bodies=True)
    hinge.set_motor(3, -2.0, 50.0)
    for _ in range(60):
        world.step(DT)
    wa, wb_ = a.angular_velocity[2], b.angular_velocity[2]
    assert wa - wb_ == pytest.approx(-2.0, rel=0.01)
    # no outside torque: the two angular momenta cancel (a's inertia a third of b's)
    assert _bar_inertia_z(2.0) * wa + _bar_inertia_z(6.0) * wb_ == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("substeps", [1, 4])
def test_a_capped_motor_accelerates_as_its_max_torque_over_the_inertia(substeps):
    """Far from its target the motor pushes with exactly its cap: ω(t) = τ t / I, v(t) = F t / m."""
    world, bar, hinge = _hinge_world(solver_substeps=substeps)
    hinge.set_motor(3, 100.0, 0.5)
    box = world.create_body(wb.Box((0.2, 0.2, 0.2)), mass=4.0, position=(0.0, 5.0, 0.0))
    slider = wb.SliderConstraint(box)
    world.add_constraint(slider)
    slider.set_motor(0, -50.0, 2.0)  # a's velocity relative to the world: −x at up to 2 N
    for step in range(1, 61):
        world.step(DT)
        t = step * DT
        assert bar.angular_velocity[2] == pytest.approx(0.5 * t / _bar_inertia_z(2.0), rel=1e-4)
        assert box.linear_velocity[0] == pytest.approx(-2.0 * t / 4.0, rel=1e-4)
    # the applied torque is the cap: on body a, about the axis
    assert hinge.applied_torque[2] == pytest.approx(0.5, rel=1e-3)


def test_a_servo_reaches_its_target_and_holds_it_under_gravity_with_enough_torque():
    world, bar, hinge = _hinge_world(gravity=(0.0, -9.81, 0.0), pivot=(-0.5, 0.0, 0.0))
    hinge.set_motor(3, 2.0, 40.0)
    hinge.set_servo(3)
    hinge.set_servo_target(3, -0.7)  # the coordinate is the world's frame relative to the bar's: bar at +0.7
    angles = []
    for _ in range(180):
        world.step(DT)
        angles.append(_angle_z(bar))
    rates = np.diff(angles) / DT
    assert np.max(np.abs(rates)) <= 2.0 * 1.01  # at most the servo's speed on the way
    assert angles[-1] == pytest.approx(0.7, abs=1e-3)
    assert abs(bar.angular_velocity[2]) < 1e-3
    # too weak for the load (m g l cos 0.7 = 7.5 N m): it cannot hold the bar up
    hinge.set_max_motor_force(3, 3.0)
    for _ in range(60):
        world.step(DT)
    assert _angle_z(bar) < 0.5


def test_a_drive_is_the_damped_spring_it_describes():
    """A slider's drive k = 200 N/m, c = 8 N s/m on a 2 kg body (ζ = 0.2), target 0.5 m: the
    analytic step response within 4 % of the target over 3 s, its first peak at the analytic time
    and within 10 % of its overshoot; the same drive per unit mass
    ("acceleration") gives the same motion; a velocity drive (k = 0) settles at its target
    velocity."""
    m, k, c, target = 2.0, 200.0, 8.0, 0.5
    runs = []
    for acceleration in (False, True):
        world = wb.World(gravity=(0.0, 0.0, 0.0), sleeping=False)
        body = world.create_body(wb.Sphere(0.1), mass=m, position=(0.0, 1.0, 0.0))
        slider = wb.SliderConstraint(body)
        world.add_constraint(slider)
        gain = 1.0 / m if acceleration else 1.0
        slider.set_drive(0, stiffness=k * gain, damping=c * gain, target_position=target,
                         acceleration=acceleration)
        assert slider.drive(0)["acceleration"] is acceleration
        xs = []
        for _ in range(180):
            world.step(DT)
            xs.append(-body.position[0])  # the coordinate: the world's pivot relative to the body's
        runs.append(np.array(xs))
    w0 = math.sqrt(k / m)
    zeta = c / (2.0 * math.sqrt(k * m))
    wd = w0 * math.sqrt(1.0 - zeta ** 2)
    t = DT * np.arange(1, 181)
    exact = target * (1.0 - np.exp(-zeta * w0 * t) * (np.cos(wd * t) + zeta * w0 / wd * np.sin(wd * t)))
    # (the implicit substeps damp a little more than the spring: the overshoot 7 % low at 8 substeps)
    assert np.max(np.abs(runs[0] - exact)) < 0.04 * target
    assert t[np.argmax(runs[0])] == pytest.approx(t[np.argmax(exact)], abs=DT)  # the period
    assert runs[0].max() - target == pytest.approx(exact.max() - target, rel=0.1)  # the overshoot
    np.testing.assert_allclose(runs[1], runs[0], atol=1e-5)
    # a velocity drive: F = c (v_target − v)
    world = wb.World(gravity=(0.0, 0.0, 0.0), sleeping=False)
    body = world.create_body(wb.Sphere(0.1), mass=m, position=(0.0, 1.0, 0.0))
    slider = wb.SliderConstraint(body)
    world.add_constraint(slider)
    slider.set_drive(0, damping=20.0, target_velocity=1.5)
    for _ in range(120):
        world.step(DT)
    assert -body.linear_velocity[0] == pytest.approx(1.5, rel=1e-3)


def test_motor_cfm_makes_it_a_damper_of_time_constant_cfm_h():
    """With CFM the motor's row is a damper of m / (CFM h) per unit effective mass: from rest the
    velocity approaches the target as 1 − exp(−t / (CFM h))."""
    cfm = 6.0
    world, bar, hinge = _hinge_world()
    hinge.set_motor(3, 2.0, 1.0e6)
    hinge.set_param(wb.CFM, cfm, 3)
    assert hinge.get_param(wb.CFM, 3) == cfm and hinge.get_param(wb.ERP, 3) == 0.9  # the default
    tau = cfm * DT
    for step in range(1, 61):
        world.step(DT)
        assert bar.angular_velocity[2] == pytest.approx(2.0 * (1.0 - math.exp(-step * DT / tau)), rel=0.03)


def test_a_stop_wins_over_its_motor():
    world, bar, hinge = _hinge_world(pivot=(-0.5, 0.0, 0.0))
    hinge.set_limit(3, -0.5, 0.5)
    hinge.set_motor(3, 5.0, 1000.0)  # the bar turns +z: the coordinate goes down to its lower stop
    for _ in range(120):
        world.step(DT)
        assert _angle_z(bar) <= 0.5 + 2e-3
    assert _angle_z(bar) == pytest.approx(0.5, abs=2e-3)
    assert abs(bar.angular_velocity[2]) < 1e-3  # held by the stop's row, not only put back by the projection


def test_bad_motor_and_drive_inputs_raise_and_change_nothing():
    world, bar, hinge = _hinge_world()
    hinge.set_motor(3, 1.0, 5.0)
    for bad in (lambda: hinge.enable_motor(0),  # locked
                lambda: hinge.set_motor(4, 1.0, 5.0),  # locked
                lambda: hinge.set_drive(1, stiffness=1.0),  # locked
                lambda: hinge.set_drive(3, stiffness=1.0),  # has a motor
                lambda: hinge.set_limit(3, 0.0, 0.0),  # would lock a motorised axis
                lambda: hinge.set_angular_limits((0, 0, 0), (0, 0, 0)),
                lambda: hinge.set_servo(2),  # no motor there
                lambda: hinge.set_max_motor_force(3, -1.0),
                lambda: hinge.set_target_velocity(3, math.nan),
                lambda: hinge.set_target_velocity(3, 1e9),
                lambda: hinge.set_servo_target(3, 4.0),  # an angle past pi
                lambda: hinge.set_motor(6, 1.0, 1.0),
                lambda: hinge.set_motor(3, 1.0, -2.0),
                lambda: hinge.enable_motor(3, "yes"),
                lambda: hinge.set_param(wb.ERP, 1.5, 3),
                lambda: hinge.set_param(wb.CFM, -1.0, 3)):
        with pytest.raises(wb.InvalidArgumentError):
            bad()
    assert list(hinge.motor_enabled) == [False, False, False, True, False, False]
    assert hinge.target_velocities[3] == 1.0 and hinge.max_motor_forces[3] == 5.0
    assert hinge.lower_limits[3] > hinge.upper_limits[3]  # still free
    assert all(hinge.drive(a) is None for a in range(6)) and not any(hinge.servo_enabled)
    hinge.enable_motor(3, False)
    hinge.set_drive(3, damping=1.0)  # now it may
    with pytest.raises(wb.InvalidArgumentError):
        hinge.enable_motor(3)
    hinge.disable_drive(3)
    hinge.enable_motor(3)


def _motor_world():
    world = wb.World(sleeping=False)
    wb.scenes.ground(world)
    arm = world.create_body(wb.Box(BAR), mass=2.0, position=(0.0, 3.0, 0.0))
    hinge = wb.HingeConstraint(arm, (-0.5, 0.0, 0.0), (0.0, 0.0, 1.0))
    world.add_constraint(hinge)
    hinge.set_motor(3, 1.5, 30.0)
    hinge.set_servo(3)
    hinge.set_servo_target(3, -1.0)
    hinge.set_param(wb.ERP, 0.5, 3)
    box = world.create_body(wb.Box((0.2, 0.2, 0.2)), mass=1.0, position=(2.0, 0.2, 0.0))
    slider = wb.SliderConstraint(box)
    world.add_constraint(slider)
    slider.set_drive(0, stiffness=40.0, damping=2.0, target_position=0.8, max_force=30.0)
    return world


def _poses(world):
    return [(b.position.copy(), b.rotation.copy(), b.linear_velocity.copy(), b.angular_velocity.copy())
            for b in world.bodies]


def test_motors_and_drives_replay_bit_for_bit_from_a_snapshot(tmp_path):
    world = _motor_world()
    for _ in range(20):
        world.step(DT)
    state = world.save_state()
    path = str(tmp_path / "motors.npz")
    world.save(path)
    for _ in range(30):
        world.step(DT)
    expected = _poses(world)
    world.restore_state(state)
    for _ in range(30):
        world.step(DT)
    loaded = wb.load_world(path)
    for _ in range(30):
        loaded.step(DT)
    for got in (_poses(world), _poses(loaded)):
        for e, g in zip(expected, got):
            for x, y in zip(e, g):
                np.testing.assert_array_equal(x, y)
    hinge = loaded.constraints[0]
    assert hinge.servo_enabled[3] and hinge.get_param(wb.ERP, 3) == 0.5 and hinge.servo_targets[3] == -1.0
    assert loaded.constraints[1].drive(0)["max_force"] == 30.0


def test_motors_and_drives_go_through_usd_and_back(tmp_path):
    world = _motor_world()
    path = str(tmp_path / "motors.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    stage = Usd.Stage.Open(path)
    drives = [p for p in stage.Traverse() if p.HasAPI(UsdPhysics.DriveAPI, "linear")]
    assert len(drives) == 1  # the slider's drive, as UsdPhysics writes it
    drive = UsdPhysics.DriveAPI(drives[0], "linear")
    assert drive.GetStiffnessAttr().Get() == pytest.approx(40.0) and drive.GetMaxForceAttr().Get() == 30.0
    loaded, _ = wb.load_usd(path)
    h, s = loaded.constraints
    assert s.drive(0) == pytest.approx(world.constraints[1].drive(0))
    assert h.servo_enabled[3] and h.target_velocities[3] == 1.5 and h.max_motor_forces[3] == 30.0
    assert h.get_param(wb.ERP, 3) == 0.5 and h.servo_targets[3] == pytest.approx(-1.0)
    for _ in range(90):
        world.step(DT)
        loaded.step(DT)
    for e, g in zip(_poses(world), _poses(loaded)):
        np.testing.assert_allclose(e[0], g[0], atol=1e-4)


def test_drives_authored_by_others_load_in_their_units(tmp_path):
    """A z-up centimetre stage written with usd-core: a revolute joint's angular velocity drive
    (degrees per second, a damping per degree) spins its wheel at the target; a prismatic joint's
    position drive (centimetres) brings its block to the target; the body0-less joint's drive is
    mirrored with it."""
    st = Usd.Stage.CreateNew(str(tmp_path / "drives.usda"))
    UsdGeom.SetStageUpAxis(st, "Z")
    UsdGeom.SetStageMetersPerUnit(st, 0.01)
    UsdPhysics.SetStageKilogramsPerUnit(st, 1.0)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/World").GetPrim())
    UsdPhysics.Scene.Define(st, "/World/scene").CreateGravityMagnitudeAttr(0.0)

    def body(path, pos):
        cube = UsdGeom.Cube.Define(st, path)
        cube.CreateSizeAttr(20.0)
        cube.AddTranslateOp().Set(Gf.Vec3d(*pos))
        UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
        UsdPhysics.RigidBodyAPI.Apply(cube.GetPrim())
        UsdPhysics.MassAPI.Apply(cube.GetPrim()).CreateMassAttr(1.0)

    body("/World/wheel", (0.0, 0.0, 100.0))
    body("/World/block", (300.0, 0.0, 100.0))
    hinge = UsdPhysics.RevoluteJoint.Define(st, "/World/hinge")
    hinge.CreateBody0Rel().SetTargets(["/World/wheel"])
    hinge.CreateAxisAttr("Z")  # the stage's up: warpbody's y
    hinge.CreateLocalPos1Attr(Gf.Vec3f(0.0, 0.0, 100.0))
    wheel_drive = UsdPhysics.DriveAPI.Apply(hinge.GetPrim(), "angular")
    wheel_drive.CreateTargetVelocityAttr(90.0)  # deg/s: body1 (the world) relative to the wheel
    wheel_drive.CreateDampingAttr(1.0e3)
    slide = UsdPhysics.PrismaticJoint.Define(st, "/World/slide")
    slide.CreateBody1Rel().SetTargets(["/World/block"])  # body0 the world: swapped on load
    slide.CreateAxisAttr("X")
    slide.CreateLocalPos0Attr(Gf.Vec3f(300.0, 0.0, 100.0))
    block_drive = UsdPhysics.DriveAPI.Apply(slide.GetPrim(), "linear")
    block_drive.CreateTargetPositionAttr(50.0)  # cm: the block 0.5 m along +x
    block_drive.CreateStiffnessAttr(50.0)  # (kg cm / s²) / cm: 50 N/m
    block_drive.CreateDampingAttr(20.0)  # 20 N s/m: overdamped
    st.Save()
    world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    h, s = world.constraints
    assert h.drive(3)["damping"] == pytest.approx(1.0e3 * math.degrees(1.0) * 1e-4)  # N m s/rad
    assert s.drive(0)["stiffness"] == pytest.approx(50.0) and s.drive(0)["target_position"] == pytest.approx(-0.5)
    wheel, block = bodies["/World/wheel"], bodies["/World/block"]
    x0 = block.position[0]
    for _ in range(300):
        world.step(DT)
    # the world turns at +90°/s about +y relative to the wheel: the wheel at −90°/s
    assert wheel.angular_velocity[1] == pytest.approx(-math.pi / 2, rel=0.01)
    assert block.position[0] - x0 == pytest.approx(0.5, abs=5e-3)
