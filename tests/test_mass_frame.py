"""A body whose mass frame is not its shape's solid (issue 19: MassAPI's centerOfMass, principalAxes
and diagonalInertia; Bullet's localInertia): ``wb.Compound(..., center_of_mass=, principal_axes=)``
and ``create_body(..., inertia=)``, through the step, snapshots and USD both ways."""

import math
import warnings

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdPhysics

import warpbody as wb
from tests.reference import rotate, rotation_matrix

DT = 1.0 / 60.0
R, E = 0.5, 0.2  # the weighted ball: radius, centre of mass below its middle [m]


def _turn(axis, angle):
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    return np.array([*(a * math.sin(angle / 2)), math.cos(angle / 2)])


def _tensor(q, moments):
    r = rotation_matrix(q)
    return r @ np.diag(moments) @ r.T


def test_a_centre_of_mass_carries_the_solid_inertia_by_the_parallel_axis_theorem():
    """A ball and a box off its middle, the centre of mass at a given point: the body's origin is
    there and its inertia tensor (on the axes the compound chose) is the children's carried there."""
    ball, box = wb.Sphere(0.5), wb.Box((0.3, 0.1, 0.2))
    at = np.array([0.4, 0.0, 0.0])
    com = np.array([0.1, -0.2, 0.05])
    c = wb.Compound([(ball, wb.Transform()), (box, wb.Transform(at))], center_of_mass=com)
    np.testing.assert_array_equal(c.center, com)
    np.testing.assert_array_equal(c.center_of_mass, com)
    assert c.principal_axes is None and not c.needs_inertia
    vb, vx = ball.volume(), box.volume()
    wb_, wx = vb / (vb + vx), vx / (vb + vx)

    def carried(w, moments, p):
        d = p - com
        return np.diag(moments) * w + w * ((d @ d) * np.eye(3) - np.outer(d, d))

    want = carried(wb_, ball.principal_inertia(1.0), np.zeros(3)) + carried(wx, box.principal_inertia(1.0), at)
    got = _tensor(c.rotation, c.principal_inertia(1.0))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    plain = wb.Compound([(ball, wb.Transform()), (box, wb.Transform(at))])
    assert not np.allclose(_tensor(plain.rotation, plain.principal_inertia(1.0)), want, rtol=1e-3)


def _rocking_period(world, body, center_of):
    """Seconds between the tilt's zero crossings, three periods' worth, of a ball rocking in the x-y
    plane (``center_of(body)``: the ball's middle)."""
    crossings, last, t = [], None, 0.0
    for _ in range(int(9.0 / DT)):
        world.step(DT)
        t += DT
        d = body.position - center_of(body)
        tilt = math.atan2(d[0], -d[1])
        if last is not None and (last < 0) != (tilt < 0):
            crossings.append(t - DT * tilt / (tilt - last))  # linear between the two samples
        last = tilt
    assert len(crossings) >= 6, crossings
    return 2.0 * float(np.median(np.diff(crossings)))


@pytest.mark.parametrize("given", [None, (0.3, 0.2, 0.3)], ids=["solid", "inertia given"])
def test_a_weighted_ball_rocks_at_the_pendulum_period_of_its_mass_frame(given):
    """A ball of radius R whose centre of mass is E below its middle, tipped 6°, rolls back and forth
    on the ground about its contact point: ω² = m g E / (I + m (R − E)²), I about the centre of mass
    (the solid's carried there, or create_body's inertia). A ball centred on its middle does not rock."""
    c = wb.Compound([(wb.Sphere(R), wb.Transform())], center_of_mass=(0.0, -E, 0.0))
    world = wb.World()
    world.create_body(wb.Plane(), 0.0, friction=1.0)
    tip = _turn((0.0, 0.0, 1.0), math.radians(6.0))
    pos, rot = c.body_pose((0.0, R, 0.0), tip)  # the ball's middle R over the ground
    ball = world.create_body(c, 1.0, position=pos, rotation=rot, friction=1.0, inertia=given)
    ball.set_sleeping_thresholds(0.0, 0.0)
    inertia = (0.4 * R * R + E * E) if given is None else given[0]
    np.testing.assert_allclose(ball.inertia[0], inertia, rtol=1e-6)
    omega = math.sqrt(9.81 * E / (inertia + (R - E) ** 2))

    def middle(b):
        return c.points_pose(b.position, b.rotation)[0]

    period = _rocking_period(world, ball, middle)
    assert period == pytest.approx(2.0 * math.pi / omega, rel=0.02)


def test_inertia_given_to_create_body_is_the_response_to_an_angular_impulse():
    """Without gravity, an impulse off the centre turns a body by I⁻¹ (r × J), I = R diag(moments) Rᵀ:
    create_body's moments on a box's axes, and on a compound's given principal axes."""
    world = wb.World(gravity=(0.0, 0.0, 0.0))
    moments = np.array([1.0, 2.0, 3.0])
    q = _turn((1.0, 2.0, 0.5), 0.7)
    axes = _turn((0.0, 1.0, 1.0), -0.4)
    box = wb.Box((0.5, 0.3, 0.2))
    turned = wb.Compound([(box, wb.Transform((0.1, 0.0, 0.0)))], principal_axes=axes)
    assert turned.needs_inertia
    np.testing.assert_array_equal(turned.rotation, axes)
    a = world.create_body(box, 2.0, position=(0.0, 0.0, 0.0), rotation=q, inertia=moments)
    pos, rot = turned.body_pose((5.0, 0.0, 0.0), q)
    b = world.create_body(turned, 2.0, position=pos, rotation=rot, inertia=moments)
    np.testing.assert_allclose(b.rotation, _quat_mul(q, axes), atol=1e-6)
    impulse, lever = np.array([0.0, 0.3, -0.2]), np.array([0.2, 0.1, 0.4])
    for body in (a, b):
        body.apply_impulse(impulse, body.position + lever)
        want = np.linalg.solve(_tensor(body.rotation, moments), np.cross(lever, impulse))
        np.testing.assert_allclose(body.angular_velocity, want, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(body.linear_velocity, impulse / 2.0, rtol=1e-6)


def _quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def test_a_bad_inertia_is_refused_and_changes_nothing():
    world = wb.World()
    world.create_body(wb.Box((1.0, 1.0, 1.0)), 1.0)
    turned = wb.Compound([(wb.Box((0.5, 0.3, 0.2)), wb.Transform())], principal_axes=(0.0, 0.0, 0.0, 1.0))
    before = (world.body_count, world.state_hash())
    for call, words in (
            (lambda: world.create_body(turned, 1.0), "inertia"),  # its axes are given: so must its moments be
            (lambda: world.create_bodies(turned, 1.0, [(0, 3, 0)]), "inertia"),
            (lambda: world.create_body(wb.Box((1, 1, 1)), 0.0, inertia=(1, 1, 1)), "static"),
            (lambda: world.create_body(wb.Box((1, 1, 1)), 1.0, inertia=(1, -1, 1)), ">= 0"),
            (lambda: world.create_body(wb.Box((1, 1, 1)), 1.0, inertia=(1e-40, 1, 1)), "float32"),
            (lambda: world.create_bodies(wb.Box((1, 1, 1)), [1.0, 0.0], [(0, 3, 0), (0, 6, 0)], inertias=(1, 1, 1)),
             "static"),
            (lambda: wb.Compound([(wb.Sphere(1.0), wb.Transform())], principal_axes=(0, 0, 0, 2)), "principal_axes"),
            (lambda: wb.Compound([(wb.Sphere(1.0), wb.Transform())], center_of_mass=(0, math.nan, 0)),
             "center_of_mass"),
            (lambda: wb.Compound([(turned, wb.Transform()), (wb.Sphere(0.1), wb.Transform((1, 0, 0)))]),
             "mass frame")):  # a child compound's own frame would be lost in the flattening
        with pytest.raises(wb.InvalidArgumentError, match=words):
            call()
    assert (world.body_count, world.state_hash()) == before
    world.create_body(turned, 0.0)  # a static one needs no inertia
    world.create_bodies([turned, wb.Box((1, 1, 1))], [1.0, 0.0], [(0, 3, 0), (0, 6, 0)],
                        inertias=[(1, 2, 3), (0, 0, 0)])


def test_mass_frames_replay_bit_for_bit_from_a_snapshot_file(tmp_path):
    world = wb.World()
    world.create_body(wb.Plane(), 0.0)
    weighted = wb.Compound([(wb.Sphere(R), wb.Transform())], center_of_mass=(0.05, -E, 0.0))
    turned = wb.Compound([(wb.Box((0.4, 0.2, 0.1)), wb.Transform((0.1, 0.0, 0.0))),
                          (wb.Sphere(0.2), wb.Transform((-0.3, 0.0, 0.0)))], principal_axes=_turn((1, 1, 0), 0.3))
    world.create_body(weighted, 1.0, position=(0.0, 1.0, 0.0), angular_velocity=(0.0, 0.0, 2.0))
    world.create_body(turned, 3.0, position=(2.0, 1.0, 0.0), inertia=(0.2, 0.5, 0.4), angular_velocity=(1, 2, 3))
    for _ in range(20):
        world.step(DT)
    path = str(tmp_path / "frames.npz")
    world.save(path)
    again = wb.load_world(path)
    shapes = {type(s).__name__ + str(k): s for k, s in enumerate(b.shape for b in again.bodies)}
    got = [s for s in shapes.values() if isinstance(s, wb.Compound)]
    np.testing.assert_array_equal(got[0].center_of_mass, weighted.center_of_mass)
    np.testing.assert_array_equal(got[1].principal_axes, turned.principal_axes)
    assert got[1].needs_inertia
    for _ in range(60):
        world.step(DT)
        again.step(DT)
    assert again.state_hash() == world.state_hash()


# ---- USD -------------------------------------------------------------------------------------

def _stage(tmp_path, name, up="Y", kg=1.0):
    st = Usd.Stage.CreateNew(str(tmp_path / name))
    UsdGeom.SetStageUpAxis(st, up)
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(st, kg)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/World").GetPrim())
    UsdPhysics.Scene.Define(st, "/World/scene")
    return st


def _quiet_load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", wb.WarpbodyWarning)  # honoured: nothing to warn about
        return wb.load_usd(path)


def test_a_foreign_ball_centre_of_mass_is_honoured_and_it_rocks(tmp_path):
    """A sphere rigid body whose MassAPI centerOfMass is E below its middle, tipped 6° on a ground
    plane: it loads as a compound of the ball with that centre (no warning), and rocks at the
    weighted ball's period."""
    st = _stage(tmp_path, "ball.usda")
    ground = UsdGeom.Plane.Define(st, "/World/ground")
    ground.CreateAxisAttr("Y")
    UsdPhysics.CollisionAPI.Apply(ground.GetPrim())
    ball = UsdGeom.Sphere.Define(st, "/World/ball")
    ball.CreateRadiusAttr(R)
    ball.AddTranslateOp().Set(Gf.Vec3d(0.0, R, 0.0))
    ball.AddRotateZOp().Set(6.0)
    UsdPhysics.CollisionAPI.Apply(ball.GetPrim())
    UsdPhysics.RigidBodyAPI.Apply(ball.GetPrim())
    mass = UsdPhysics.MassAPI.Apply(ball.GetPrim())
    mass.CreateMassAttr(1.0)
    mass.CreateCenterOfMassAttr(Gf.Vec3f(0.0, -E, 0.0))
    from pxr import UsdShade
    mat = UsdShade.Material.Define(st, "/World/grip")
    UsdPhysics.MaterialAPI.Apply(mat.GetPrim()).CreateDynamicFrictionAttr(1.0)
    for prim in (ball.GetPrim(), ground.GetPrim()):
        UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat, UsdShade.Tokens.weakerThanDescendants, "physics")
    st.Save()
    world, bodies = _quiet_load(st.GetRootLayer().realPath)
    body = bodies["/World/ball"]
    assert isinstance(body.shape, wb.Compound)
    tip = _turn((0.0, 0.0, 1.0), math.radians(6.0))
    np.testing.assert_allclose(body.position, np.array([0.0, R, 0.0]) + rotate(tip, (0.0, -E, 0.0)), atol=1e-6)
    np.testing.assert_allclose(np.sort(body.inertia), [0.1, 0.14, 0.14], rtol=1e-5)
    body.set_sleeping_thresholds(0.0, 0.0)
    omega = math.sqrt(9.81 * E / (0.14 + (R - E) ** 2))

    def middle(b):
        return b.shape.points_pose(b.position, b.rotation)[0]

    assert _rocking_period(world, body, middle) == pytest.approx(2.0 * math.pi / omega, rel=0.02)


def test_a_foreign_diagonal_inertia_on_principal_axes_is_honoured(tmp_path):
    """A z-up stage in half-kilogram units: a turned box whose MassAPI gives diagonalInertia on
    principalAxes and a centerOfMass. The body sits at that centre, its axes the prim's turned by
    principalAxes, its moments the authored ones in kg m²; an impulse turns it by I⁻¹ (r × J)."""
    st = _stage(tmp_path, "inertia.usda", up="Z", kg=0.5)
    cube = UsdGeom.Cube.Define(st, "/World/box")
    cube.AddTranslateOp().Set(Gf.Vec3d(1.0, 2.0, 3.0))
    cube.AddRotateXYZOp().Set(Gf.Vec3f(20.0, -35.0, 50.0))
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    UsdPhysics.RigidBodyAPI.Apply(cube.GetPrim())
    mass = UsdPhysics.MassAPI.Apply(cube.GetPrim())
    mass.CreateMassAttr(4.0)  # 2 kg
    mass.CreateCenterOfMassAttr(Gf.Vec3f(0.1, -0.2, 0.3))
    axes = _turn((1.0, -1.0, 2.0), 0.9)
    mass.CreatePrincipalAxesAttr(Gf.Quatf(float(axes[3]), *map(float, axes[:3])))
    mass.CreateDiagonalInertiaAttr(Gf.Vec3f(1.0, 3.0, 2.5))  # in 0.5 kg m²
    st.Save()
    world, bodies = _quiet_load(st.GetRootLayer().realPath)
    body = bodies["/World/box"]
    assert isinstance(body.shape, wb.Compound) and body.shape.needs_inertia  # on the given axes
    np.testing.assert_allclose(body.inertia, [0.5, 1.5, 1.25], rtol=1e-6)
    assert body.mass == pytest.approx(2.0)
    # the prim's frame in warpbody's y-up world, from the prim itself
    m = np.array(UsdGeom.Xformable(cube.GetPrim()).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    to_y = _turn((1.0, 0.0, 0.0), -math.pi / 2)
    r_prim = rotation_matrix(to_y) @ m[:3, :3].T
    origin = rotation_matrix(to_y) @ m[3, :3]
    np.testing.assert_allclose(body.position, origin + r_prim @ np.array([0.1, -0.2, 0.3]), atol=1e-5)
    np.testing.assert_allclose(rotation_matrix(body.rotation), r_prim @ rotation_matrix(axes), atol=1e-5)
    world.gravity = (0.0, 0.0, 0.0)
    impulse, lever = np.array([0.0, 0.3, -0.2]), np.array([0.2, 0.1, 0.4])
    body.apply_impulse(impulse, body.position + lever)
    want = np.linalg.solve(_tensor(body.rotation, body.inertia), np.cross(lever, impulse))
    np.testing.assert_allclose(body.angular_velocity, want, rtol=1e-4, atol=1e-7)


def test_mass_frames_go_through_the_recorder_and_back(tmp_path):
    """A weighted ball, a compound on given axes with its inertia, and a box with create_body's
    inertia: export, load (no warning), and the loaded world steps as the first one did."""
    world = wb.World(gravity=(0.0, -9.81, 0.0))
    world.create_body(wb.Plane(), 0.0)
    weighted = wb.Compound([(wb.Sphere(R), wb.Transform())], center_of_mass=(0.05, -E, 0.0))
    turned = wb.Compound([(wb.Box((0.4, 0.2, 0.1)), wb.Transform((0.1, 0.0, 0.0))),
                          (wb.Sphere(0.2), wb.Transform((-0.3, 0.0, 0.0)))], principal_axes=_turn((1, 1, 0), 0.3))
    made = [world.create_body(weighted, 1.0, position=(0.0, 1.0, 0.0), angular_velocity=(0.0, 0.0, 2.0)),
            world.create_body(turned, 3.0, position=(2.0, 1.0, 0.0), inertia=(0.2, 0.5, 0.4),
                              angular_velocity=(1.0, 2.0, 3.0)),
            world.create_body(wb.Box((0.3, 0.3, 0.3)), 2.0, position=(-2.0, 1.0, 0.0), inertia=(0.1, 0.3, 0.2),
                              angular_velocity=(0.0, 3.0, 0.0))]
    path = str(tmp_path / "frames.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    again, got = _quiet_load(path)
    loaded = [got[rec.body_path(b)] for b in made]
    for a, b in zip(made, loaded):
        np.testing.assert_allclose(b.inertia, a.inertia, rtol=1e-6)
        np.testing.assert_allclose(b.position, a.position, atol=1e-6)
        np.testing.assert_allclose(np.abs(np.dot(b.rotation, a.rotation)), 1.0, atol=1e-6)
    for _ in range(60):
        world.step(DT)
        again.step(DT)
    for a, b in zip(made, loaded):
        np.testing.assert_allclose(b.position, a.position, atol=2e-3)
        np.testing.assert_allclose(b.angular_velocity, a.angular_velocity, atol=2e-2)


def test_what_warpbody_does_not_take_from_a_mass_frame_is_reported(tmp_path):
    """principalAxes without diagonalInertia (the solid's axes are used) and a collider's own mass
    frame in a two-collider body warn by prim and attribute; a body's own centre of mass there does not."""
    st = _stage(tmp_path, "reported.usda")
    lone = UsdGeom.Cube.Define(st, "/World/lone")
    UsdPhysics.CollisionAPI.Apply(lone.GetPrim())
    UsdPhysics.RigidBodyAPI.Apply(lone.GetPrim())
    UsdPhysics.MassAPI.Apply(lone.GetPrim()).CreatePrincipalAxesAttr(Gf.Quatf(math.cos(0.3), 0.0, math.sin(0.3), 0.0))
    body = UsdGeom.Xform.Define(st, "/World/pair")
    body.AddTranslateOp().Set(Gf.Vec3d(5.0, 0.0, 0.0))
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    UsdPhysics.MassAPI.Apply(body.GetPrim()).CreateCenterOfMassAttr(Gf.Vec3f(0.5, 0.0, 0.0))
    for k, x in enumerate((-1.0, 1.0)):
        cube = UsdGeom.Cube.Define(st, f"/World/pair/c{k}")
        cube.AddTranslateOp().Set(Gf.Vec3d(x, 0.0, 0.0))
        UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    UsdPhysics.MassAPI.Apply(st.GetPrimAtPath("/World/pair/c1")).CreateCenterOfMassAttr(Gf.Vec3f(0.1, 0.0, 0.0))
    st.Save()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _, bodies = wb.load_usd(st.GetRootLayer().realPath)
    said = sorted(" ".join(str(w.message).split(": ")[1:3]).split(" is ")[0] for w in caught
                  if issubclass(w.category, wb.WarpbodyWarning))
    assert said == ["/World/lone physics:principalAxes", "/World/pair/c1 physics:centerOfMass"]
    pair = bodies["/World/pair"]
    np.testing.assert_allclose(pair.position, (5.5, 0.0, 0.0), atol=1e-6)  # its own centre is honoured


@pytest.mark.parametrize("value", [(math.nan, 1.0, 1.0), (1.0, math.nan, 1.0), (1.0, -2.0, 3.0)])
def test_a_bad_authored_diagonal_inertia_raises_naming_the_prim(tmp_path, value):
    st = _stage(tmp_path, "bad.usda")
    cube = UsdGeom.Cube.Define(st, "/World/box")
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    UsdPhysics.RigidBodyAPI.Apply(cube.GetPrim())
    UsdPhysics.MassAPI.Apply(cube.GetPrim()).CreateDiagonalInertiaAttr(Gf.Vec3f(*value))
    st.Save()
    with pytest.raises(wb.InvalidArgumentError, match="/World/box"):
        wb.load_usd(st.GetRootLayer().realPath)



def test_a_zero_moment_locks_its_axis_as_bullets_zero_local_inertia():
    """create_body(..., inertia=...) with a moment of 0 gives that axis no inverse inertia, as
    Bullet's zero localInertia and PhysX's zero mass-space inertia do: a capsule "character" of
    inertia (0, 0, 0) kicked at its head slides off upright where the solid one tips over, and a box
    of inertia (2, 0, 3) turns about x by the impulse's moment / 2 and not at all about its locked y."""
    def kicked(inertia):
        world = wb.World()
        wb.scenes.ground(world)
        body = world.create_body(wb.Capsule(0.3, 0.6), 80.0, position=(0.0, 0.9, 0.0), inertia=inertia)
        for _ in range(10):
            world.step(1 / 60)
        body.apply_impulse((120.0, 0.0, 0.0), body.position + (0.0, 0.8, 0.0))
        for _ in range(60):
            world.step(1 / 60)
        tilt = math.degrees(2.0 * math.acos(min(1.0, abs(float(body.rotation[3])))))
        return tilt, float(body.position[0])

    tilt, x = kicked((0.0, 0.0, 0.0))
    assert tilt < 1e-3 and x > 0.15  # slid off upright (1.5 m/s against μ 0.6: ~0.19 m)
    tilt, _ = kicked(None)
    assert tilt > 20.0  # the solid capsule tips
    world = wb.World(gravity=(0.0, 0.0, 0.0))
    box = world.create_body(wb.Box((0.5, 0.5, 0.5)), 1.0, inertia=(2.0, 0.0, 3.0))
    box.apply_impulse((0.0, 0.0, 1.0), box.position + (1.0, 0.0, 0.0))  # moment (0, -1, 0): about the locked y
    np.testing.assert_allclose(box.angular_velocity, (0.0, 0.0, 0.0), atol=1e-7)
    box.apply_impulse((0.0, 1.0, 0.0), box.position + (0.0, 0.0, 1.0))  # moment (-1, 0, 0)
    np.testing.assert_allclose(box.angular_velocity, (-0.5, 0.0, 0.0), atol=1e-6)
    for _ in range(30):  # a free spin about x stays (no gyroscopic term turns it onto the locked axis)
        world.step(1 / 60)
    np.testing.assert_allclose(box.angular_velocity, (-0.5, 0.0, 0.0), atol=1e-5)
    assert np.all(np.isfinite(world.get_rotations()))


def test_zero_moments_go_through_usd_and_all_three_zero_warns_on_export(tmp_path):
    """A foreign body's diagonalInertia with a 0 loads as that locked axis (PhysX reads a zero
    moment so); a recorded body with every moment 0 warns, as UsdPhysics reads (0, 0, 0) as not set."""
    st = _stage(tmp_path, "locked.usda")
    cube = UsdGeom.Cube.Define(st, "/World/b")
    cube.AddTranslateOp().Set(Gf.Vec3d(0.0, 5.0, 0.0))
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    UsdPhysics.RigidBodyAPI.Apply(cube.GetPrim())
    mass = UsdPhysics.MassAPI.Apply(cube.GetPrim())
    mass.CreateMassAttr(2.0)
    mass.CreateDiagonalInertiaAttr(Gf.Vec3f(0.0, 0.5, 0.0))
    st.Save()
    world, handles = _quiet_load(str(tmp_path / "locked.usda"))
    b = handles["/World/b"]
    np.testing.assert_allclose(b.inertia, (0.0, 0.5, 0.0), atol=1e-7)
    b.apply_impulse((0.0, 0.0, 1.0), b.position + (0.0, 1.0, 0.0))  # a moment about x: locked
    np.testing.assert_allclose(b.angular_velocity, 0.0, atol=1e-7)
    locked = world.create_body(wb.Sphere(0.5), 1.0, position=(3.0, 5.0, 0.0), inertia=(0.0, 0.0, 0.0))
    rec = wb.UsdRecorder(world, str(tmp_path / "out.usda"))
    rec.record()
    with pytest.warns(wb.WarpbodyWarning, match="every moment of inertia is 0"):
        rec.save()
    assert locked.is_valid


# ------------------------------------------------------------------------------------------------
# A compound of several densities: wb.Compound(..., masses=) and a collider's own MassAPI mass or
# density in USD (UsdPhysics: its mass, else its volume times its density, the body's, its material's).

HEAD, HANDLE = (0.2, 0.1, 0.1), (0.03, 0.5, 0.03)  # box half extents [m]: a steel head on a wooden handle
HEAD_Y = 0.6


def _box_moments(h, m):
    hx, hy, hz = h
    return m / 3.0 * np.array([hy * hy + hz * hz, hx * hx + hz * hz, hx * hx + hy * hy])


def _hammer_frame(m_head, m_handle):
    """Centre of mass (y) and principal moments of the hammer, in closed form."""
    m = m_head + m_handle
    c = HEAD_Y * m_head / m
    shift = m_head * (HEAD_Y - c) ** 2 + m_handle * c * c  # parallel axis, about x and z
    moments = _box_moments(HEAD, m_head) + _box_moments(HANDLE, m_handle) + np.array([shift, 0.0, shift])
    return c, moments


def _hammer(masses=None):
    return wb.Compound([(wb.Box(HEAD), wb.Transform((0.0, HEAD_Y, 0.0))), (wb.Box(HANDLE), wb.Transform())],
                       masses=masses)


def test_a_compound_of_given_masses_has_their_centre_and_inertia():
    """10:1 head to handle: the centre of mass and the moments are the closed form's; shares equal to
    the volumes' are the uniform solid; a compound child's share is split by its own masses."""
    c, moments = _hammer_frame(10.0, 1.0)
    ham = _hammer([10.0, 1.0])
    np.testing.assert_allclose(ham.center, (0.0, c, 0.0), atol=1e-12)
    np.testing.assert_allclose(ham.mass_fractions, (10 / 11, 1 / 11), rtol=1e-12)
    np.testing.assert_allclose(np.sort(ham.principal_inertia(11.0)), np.sort(moments), rtol=1e-9)
    uniform = _hammer()
    assert uniform.masses is None
    volumes = [np.prod(HEAD), np.prod(HANDLE)]
    np.testing.assert_allclose(_hammer(volumes).principal_inertia(2.0), uniform.principal_inertia(2.0), rtol=1e-12)
    np.testing.assert_allclose(_hammer(volumes).center, uniform.center, atol=1e-12)
    nested = wb.Compound([(ham, wb.Transform()), (wb.Sphere(0.1), wb.Transform((0.0, -1.0, 0.0)))], masses=[11.0, 5.0])
    np.testing.assert_allclose(nested.mass_fractions, np.array([10.0, 1.0, 5.0]) / 16.0, rtol=1e-12)
    # a hammer balanced on its handle's end falls head-heavy: its body starts at the centre of mass
    w = wb.World()
    body = w.create_body(ham, 11.0, position=(0.0, 2.0, 0.0))
    np.testing.assert_allclose(body.position, (0.0, 2.0, 0.0))
    np.testing.assert_allclose(np.sort(body.inertia), np.sort(moments), rtol=1e-6)


def _hammer_stage(tmp_path, name, head, handle, body_density=None, material_density=None):
    """The hammer as a UsdPhysics body of two cube colliders; ``head``/``handle``: ("mass" | "density"
    | None, value) of each collider's MassAPI."""
    from pxr import UsdShade

    st = _stage(tmp_path, name)
    body = UsdGeom.Xform.Define(st, "/World/hammer")
    body.AddTranslateOp().Set(Gf.Vec3d(0.0, 2.0, 0.0))
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    if body_density is not None:
        UsdPhysics.MassAPI.Apply(body.GetPrim()).CreateDensityAttr(body_density)
    for part, h, y, (kind, value) in (("head", HEAD, HEAD_Y, head), ("handle", HANDLE, 0.0, handle)):
        cube = UsdGeom.Cube.Define(st, f"/World/hammer/{part}")
        cube.CreateSizeAttr(2.0)
        cube.AddTranslateOp().Set(Gf.Vec3d(0.0, y, 0.0))
        cube.AddScaleOp().Set(Gf.Vec3f(*h))
        UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
        if kind is not None:
            api = UsdPhysics.MassAPI.Apply(cube.GetPrim())
            (api.CreateMassAttr if kind == "mass" else api.CreateDensityAttr)(value)
        if material_density is not None and part == "handle":
            mat = UsdShade.Material.Define(st, "/World/wood")
            UsdPhysics.MaterialAPI.Apply(mat.GetPrim()).CreateDensityAttr(material_density)
            UsdShade.MaterialBindingAPI.Apply(cube.GetPrim()).Bind(mat, UsdShade.Tokens.weakerThanDescendants,
                                                                   "physics")
    st.Save()
    return st.GetRootLayer().realPath


V_HEAD, V_HANDLE = 8 * np.prod(HEAD), 8 * np.prod(HANDLE)


@pytest.mark.parametrize("head,handle,body_density,material_density,m_head,m_handle", [
    (("density", 7800.0), ("density", 700.0), None, None, 7800 * V_HEAD, 700 * V_HANDLE),  # steel and wood
    (("mass", 30.0), ("density", 700.0), None, None, 30.0, 700 * V_HANDLE),  # a mass and a density
    (("density", 7800.0), (None, None), 500.0, None, 7800 * V_HEAD, 500 * V_HANDLE),  # the body's density
    (("density", 7800.0), (None, None), None, 650.0, 7800 * V_HEAD, 650 * V_HANDLE),  # the handle's material
    (("density", 7800.0), (None, None), None, None, 7800 * V_HEAD, 1000 * V_HANDLE),  # UsdPhysics' 1000 kg/m³
], ids=["densities", "a mass", "the body's density", "a material's density", "the default density"])
def test_a_colliders_own_mass_or_density_weights_its_share(tmp_path, head, handle, body_density, material_density,
                                                           m_head, m_handle):
    """Each collider's mass by UsdPhysics' rules sets its share: the loaded body's mass, centre of
    mass and moments are the closed form's, with no warning (it was a uniform solid before)."""
    path = _hammer_stage(tmp_path, "hammer.usda", head, handle, body_density, material_density)
    _, bodies = _quiet_load(path)
    body = bodies["/World/hammer"]
    c, moments = _hammer_frame(m_head, m_handle)
    np.testing.assert_allclose(body.mass, m_head + m_handle, rtol=1e-6)
    np.testing.assert_allclose(body.position, (0.0, 2.0 + c, 0.0), atol=1e-6)
    np.testing.assert_allclose(np.sort(body.inertia), np.sort(moments), rtol=1e-5)


def test_a_compound_of_masses_goes_through_the_recorder_a_snapshot_and_back(tmp_path):
    """Exported, each collider carries its MassAPI mass: loaded back the hammer has its shares, its
    pose and inertia, and it tumbles as the first one did; a snapshot file keeps the shares."""
    world = wb.World(gravity=(0.0, -9.81, 0.0))
    world.create_body(wb.Plane(), 0.0)
    made = world.create_body(_hammer([10.0, 1.0]), 11.0, position=(0.0, 1.5, 0.0), angular_velocity=(1.0, 0.0, 3.0))
    path = str(tmp_path / "hammer_out.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    again, got = _quiet_load(path)
    loaded = got[rec.body_path(made)]
    assert loaded.shape.masses is not None
    np.testing.assert_allclose(loaded.shape.mass_fractions, (10 / 11, 1 / 11), rtol=1e-6)
    np.testing.assert_allclose(loaded.inertia, made.inertia, rtol=1e-5)
    np.testing.assert_allclose(loaded.position, made.position, atol=1e-6)
    world.save(str(tmp_path / "hammer.npz"))
    kept = wb.load_world(str(tmp_path / "hammer.npz"))
    assert np.array_equal(kept.bodies[1].shape.mass_fractions, made.shape.mass_fractions)
    for _ in range(60):
        world.step(DT)
        again.step(DT)
        kept.step(DT)
    np.testing.assert_allclose(loaded.position, made.position, atol=2e-3)
    assert np.array_equal(kept.bodies[1].position, made.position)  # the file replays bit for bit
