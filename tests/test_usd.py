"""USD export (UsdRecorder) and import (load_usd): the stage matches the simulation, passes usd-core's
validators, and a loaded stage simulates like the world it came from."""

import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade

import warpbody as wb

FPS = 60.0
STEPS = 16
CREATE_AT, DESTROY_AT = 5, 9  # frames (frame 0 is recorded before the first step)


def _scene():
    """Every shape, some static, distinct colors / materials / velocities."""
    world = wb.World(gravity=(0.0, -9.81, 0.0))
    b = {}
    b["plane"] = world.create_body(wb.Plane((0.0, 1.0, 0.0), 0.0), mass=0.0, color=(0.2, 0.6, 0.6))
    b["wall"] = world.create_body(wb.Box((0.25, 1.0, 2.0)), mass=0.0, color=(0.5, 0.5, 0.5),
                                  position=(-3.0, 1.0, 0.0), rotation=(0, math.sin(0.2), 0, math.cos(0.2)))
    b["box"] = world.create_body(wb.Box((0.5, 0.3, 0.2)), mass=2.0, color=(1.0, 0.2, 0.2),
                                 position=(0.0, 0.8, 0.0), friction=0.4, restitution=0.1,
                                 angular_velocity=(0.0, 2.0, 0.0))
    b["sphere"] = world.create_body(wb.Sphere(0.3), mass=1.5, color=(0.2, 1.0, 0.2), position=(1.5, 0.5, 0.0),
                                    linear_velocity=(-1.0, 0.0, 0.5), restitution=0.5)
    b["capsule"] = world.create_body(wb.Capsule(0.2, 0.4), mass=1.0, color=(0.2, 0.2, 1.0),
                                     position=(3.0, 1.0, 0.0),
                                     rotation=(math.sin(0.4), 0.0, 0.0, math.cos(0.4)))
    b["cylinder"] = world.create_body(wb.Cylinder(0.3, 0.25), mass=0.7, color=(0.9, 0.9, 0.1),
                                      position=(4.5, 0.6, 1.0), friction=0.9)
    return world, b


def _shape_check(geom_prim, shape):
    """The prim's type and sizes against the warpbody shape, and its local bound (an independent
    check of the size convention: Cube size 2 scaled by the half extents spans ±h)."""
    bound = UsdGeom.BBoxCache(Usd.TimeCode.Default(), ["default"]).ComputeLocalBound(geom_prim).ComputeAlignedRange()
    lo, hi = np.array(bound.GetMin()), np.array(bound.GetMax())
    if isinstance(shape, wb.Box):
        assert geom_prim.IsA(UsdGeom.Cube)
        h = np.array(shape.half_extents)
        np.testing.assert_allclose(hi, h, rtol=1e-6)
        np.testing.assert_allclose(lo, -h, rtol=1e-6)
    elif isinstance(shape, wb.Sphere):
        assert geom_prim.IsA(UsdGeom.Sphere)
        assert UsdGeom.Sphere(geom_prim).GetRadiusAttr().Get() == pytest.approx(shape.radius)
        np.testing.assert_allclose(hi, shape.radius, rtol=1e-6)
    elif isinstance(shape, (wb.Capsule, wb.Cylinder)):
        schema = UsdGeom.Capsule if isinstance(shape, wb.Capsule) else UsdGeom.Cylinder
        assert geom_prim.IsA(schema)
        g = schema(geom_prim)
        assert g.GetRadiusAttr().Get() == pytest.approx(shape.radius)
        assert g.GetHeightAttr().Get() == pytest.approx(2 * shape.half_height)
        assert g.GetAxisAttr().Get() == "Y"
        cap = shape.radius if isinstance(shape, wb.Capsule) else 0.0
        np.testing.assert_allclose(hi, [shape.radius, shape.half_height + cap, shape.radius], rtol=1e-6)
    else:
        assert isinstance(shape, wb.Plane) and geom_prim.IsA(UsdGeom.Mesh)
        mesh = UsdGeom.Mesh(geom_prim)
        p = np.array(mesh.GetPointsAttr().Get(), dtype=np.float64)
        n = np.array(shape.normal)
        assert list(mesh.GetFaceVertexCountsAttr().Get()) == [4]
        np.testing.assert_allclose(p @ n, shape.offset, atol=1e-5)
        face_n = np.cross(p[1] - p[0], p[2] - p[1])
        np.testing.assert_allclose(face_n / np.linalg.norm(face_n), n, atol=1e-6)  # winding faces +n
        assert np.ptp(p, axis=0).max() >= 2 * wb.usd.PLANE_HALF_SIZE - 1e-3


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A short run with one body created and one destroyed mid-run, and a reused slot; the
    simulation's poses are kept per frame next to the recorder's."""
    path = str(tmp_path_factory.mktemp("usd") / "run.usda")
    world, b = _scene()
    rec = wb.UsdRecorder(world, path, fps=FPS)
    frames = []  # per frame: {(slot, generation): (pos, rot, lin, ang)}
    extra = {}
    for k in range(STEPS + 1):
        if k == CREATE_AT:
            extra["created"] = world.create_body(wb.Sphere(0.2), mass=0.5, color=(1.0, 0.5, 0.0),
                                                 position=(0.0, 3.0, 2.0))
        if k == DESTROY_AT:
            extra["destroyed"] = b["cylinder"]
            world.destroy_body(b["cylinder"])
            # the freed slot is reused at once: a new generation, a new prim
            extra["reused"] = world.create_body(wb.Box((0.1, 0.1, 0.1)), mass=0.1, color=(0.0, 0.0, 0.0),
                                                position=(6.0, 0.1, 0.0))
        if k > 0:
            world.step(1.0 / FPS)
        rec.record()
        live = world.bodies
        data = [world.get_positions(live), world.get_rotations(live), world.get_linear_velocities(live),
                world.get_angular_velocities(live)]
        frames.append({(int(i), int(g)): tuple(d[j] for d in data)
                       for j, (i, g) in enumerate(zip(live.indices, live.generations))})
    rec.save()
    return {"path": path, "world": world, "bodies": b, "rec": rec, "frames": frames, "extra": extra,
            "stage": Usd.Stage.Open(path)}


def test_stage_metadata_and_physics_scene(recording):
    st = recording["stage"]
    assert UsdGeom.GetStageUpAxis(st) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(st) == 1.0
    assert UsdPhysics.GetStageKilogramsPerUnit(st) == 1.0
    assert st.GetTimeCodesPerSecond() == FPS
    assert st.GetStartTimeCode() == 0.0 and st.GetEndTimeCode() == STEPS
    assert st.GetDefaultPrim().GetPath() == Sdf.Path("/World")
    scene = UsdPhysics.Scene(st.GetPrimAtPath("/World/PhysicsScene"))
    np.testing.assert_allclose(scene.GetGravityDirectionAttr().Get(), [0, -1, 0])
    assert scene.GetGravityMagnitudeAttr().Get() == pytest.approx(9.81)
    np.testing.assert_allclose(recording["rec"].time_codes, np.arange(STEPS + 1))


def test_one_prim_per_body_with_shape_color_mass_and_material(recording):
    st, rec, b = recording["stage"], recording["rec"], recording["bodies"]
    prims = st.GetPrimAtPath("/World/bodies").GetChildren()
    all_bodies = list(b.values()) + [recording["extra"]["created"], recording["extra"]["reused"]]
    assert len(prims) == len(all_bodies)
    for name, body in b.items():
        prim = st.GetPrimAtPath(rec.body_path(body))
        assert prim.IsA(UsdGeom.Xform), name
        geom = st.GetPrimAtPath(rec.geometry_path(body))
        shape = {"plane": wb.Plane(), "wall": wb.Box((0.25, 1.0, 2.0)), "box": wb.Box((0.5, 0.3, 0.2)),
                 "sphere": wb.Sphere(0.3), "capsule": wb.Capsule(0.2, 0.4),
                 "cylinder": wb.Cylinder(0.3, 0.25)}[name]
        _shape_check(geom, shape)
        color = UsdGeom.Gprim(geom).GetDisplayColorPrimvar()
        assert color.GetInterpolation() == UsdGeom.Tokens.constant
        expected_color = {"plane": (0.2, 0.6, 0.6), "wall": (0.5, 0.5, 0.5), "box": (1, 0.2, 0.2),
                          "sphere": (0.2, 1, 0.2), "capsule": (0.2, 0.2, 1), "cylinder": (0.9, 0.9, 0.1)}[name]
        np.testing.assert_allclose(color.Get()[0], expected_color, atol=1e-6)
        assert geom.HasAPI(UsdPhysics.CollisionAPI)
        static = name in ("plane", "wall")
        assert prim.HasAPI(UsdPhysics.RigidBodyAPI) is not static
        assert prim.HasAPI(UsdPhysics.MassAPI) is not static
        mat, rel = UsdShade.MaterialBindingAPI(geom).ComputeBoundMaterial("physics")
        api = UsdPhysics.MaterialAPI(mat.GetPrim())
        fr, re = {"box": (0.4, 0.1), "sphere": (0.6, 0.5), "cylinder": (0.9, 0.0)}.get(name, (0.6, 0.0))
        assert api.GetDynamicFrictionAttr().Get() == pytest.approx(fr)
        assert api.GetStaticFrictionAttr().Get() == pytest.approx(fr)
        assert api.GetRestitutionAttr().Get() == pytest.approx(re)
    box = st.GetPrimAtPath(rec.body_path(b["box"]))
    mass = UsdPhysics.MassAPI(box)
    assert mass.GetMassAttr().Get() == pytest.approx(2.0)
    hx, hy, hz = 0.5, 0.3, 0.2  # uniform solid box: m/3 (hy² + hz², …)
    np.testing.assert_allclose(mass.GetDiagonalInertiaAttr().Get(),
                               2.0 / 3.0 * np.array([hy**2 + hz**2, hx**2 + hz**2, hx**2 + hy**2]), rtol=1e-6)
    np.testing.assert_allclose(mass.GetCenterOfMassAttr().Get(), [0, 0, 0])


def test_sampled_poses_and_velocities_match_the_simulation(recording):
    st, rec, frames = recording["stage"], recording["rec"], recording["frames"]
    checked = 0
    for k, frame in enumerate(frames):
        cache = UsdGeom.XformCache(Usd.TimeCode(float(k)))
        for (slot, gen), (pos, rot, lin, ang) in frame.items():
            prim = st.GetPrimAtPath(f"/World/bodies/body_{slot}_{gen}")
            xf = UsdGeom.Xformable(prim)
            ops = {op.GetOpName(): op for op in xf.GetOrderedXformOps()}
            np.testing.assert_allclose(ops["xformOp:translate"].Get(k), pos, atol=1e-6)
            q = ops["xformOp:orient"].Get(k)  # GfQuatf: real part first
            assert isinstance(q, Gf.Quatf)
            np.testing.assert_allclose([*q.GetImaginary(), q.GetReal()], rot, atol=1e-6)
            # and the composed world matrix: a body-frame point lands where the simulation puts it
            m = cache.GetLocalToWorldTransform(prim)
            local = np.array([0.3, -0.2, 0.1])
            x, y, z, w = rot
            expect = pos + _rotate((x, y, z, w), local)
            np.testing.assert_allclose(m.Transform(Gf.Vec3d(*local)), expect, atol=1e-5)
            if prim.HasAPI(UsdPhysics.RigidBodyAPI):
                rb = UsdPhysics.RigidBodyAPI(prim)
                np.testing.assert_allclose(rb.GetVelocityAttr().Get(k), lin, atol=1e-5)
                np.testing.assert_allclose(rb.GetAngularVelocityAttr().Get(k), np.degrees(ang), atol=1e-3)
            checked += 1
    assert checked >= 6 * len(frames)
    # the motion is real: the sphere moved and the box spun
    sphere = rec.body_path(recording["bodies"]["sphere"])
    op = UsdGeom.Xformable(st.GetPrimAtPath(sphere)).GetOrderedXformOps()[0]
    assert np.linalg.norm(np.array(op.Get(STEPS)) - np.array(op.Get(0))) > 0.1


def _rotate(q, v):
    u, w = np.array(q[:3]), q[3]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def test_created_destroyed_and_reused_slots_have_visibility_samples(recording):
    st, rec, ex = recording["stage"], recording["rec"], recording["extra"]
    created, destroyed, reused = ex["created"], ex["destroyed"], ex["reused"]
    assert reused.index == destroyed.index and reused.generation != destroyed.generation
    assert rec.body_path(reused) != rec.body_path(destroyed)

    def vis(body):
        return UsdGeom.Imageable(st.GetPrimAtPath(rec.body_path(body))).GetVisibilityAttr()

    def samples(body):
        a = vis(body)
        return [(t, a.Get(t)) for t in a.GetTimeSamples()]

    assert samples(created) == [(0.0, "invisible"), (CREATE_AT, "inherited")]
    assert samples(destroyed) == [(0.0, "inherited"), (DESTROY_AT, "invisible")]
    assert samples(reused) == [(0.0, "invisible"), (DESTROY_AT, "inherited")]
    assert not vis(recording["bodies"]["box"]).HasAuthoredValue()  # alive throughout
    # visible exactly on the frames the body was alive
    for k, frame in enumerate(recording["frames"]):
        for body in (created, destroyed, reused, recording["bodies"]["box"]):
            alive = (body.index, body.generation) in frame
            v = UsdGeom.Imageable(st.GetPrimAtPath(rec.body_path(body))).ComputeVisibility(k)
            assert (v == UsdGeom.Tokens.inherited) == alive, (k, body)
    # the destroyed body's samples stop at its last frame, the created one's start at its first
    op = UsdGeom.Xformable(st.GetPrimAtPath(rec.body_path(destroyed))).GetOrderedXformOps()[0]
    assert op.GetTimeSamples() == list(map(float, range(DESTROY_AT)))
    op = UsdGeom.Xformable(st.GetPrimAtPath(rec.body_path(created))).GetOrderedXformOps()[0]
    assert op.GetTimeSamples() == list(map(float, range(CREATE_AT, STEPS + 1)))


def test_exported_stage_passes_usd_validators(recording, tmp_path):
    assert wb.validate_usd(recording["path"]) == []
    # the validators are not vacuous: missing metadata, a stretched sphere collider and a rigid
    # body on a non-xformable prim are each reported
    src = Usd.Stage.Open(recording["path"])  # held: the copy below reads its layer
    st = Usd.Stage.CreateInMemory()
    st.GetRootLayer().TransferContent(src.GetRootLayer())
    st.GetRootLayer().pseudoRoot.ClearInfo("metersPerUnit")
    rec, b = recording["rec"], recording["bodies"]
    UsdGeom.Xformable(st.GetPrimAtPath(rec.geometry_path(b["sphere"]))).AddScaleOp().Set(Gf.Vec3f(1, 2, 1))
    scope = UsdGeom.Scope.Define(st, rec.body_path(b["box"]) + "/scope")
    UsdPhysics.RigidBodyAPI.Apply(scope.GetPrim())
    errors = wb.validate_usd(st)
    assert any(e.startswith("MissingMetersPerUnitMetadata") for e in errors), errors
    assert any(e.startswith("ColliderNonUniformScale") for e in errors), errors
    assert any(e.startswith("RigidBodyNonXformable") for e in errors), errors


def test_round_trip_export_load_simulate_matches(tmp_path):
    """Export at t0, load, then step both: the trajectories agree."""
    world, b = _scene()
    path = str(tmp_path / "t0.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    loaded, bodies = wb.load_usd(path)
    assert len(bodies) == world.body_count == loaded.body_count
    np.testing.assert_allclose(loaded.gravity, world.gravity, atol=1e-6)
    pairs = []
    for name, body in b.items():
        key = rec.geometry_path(body) if body.is_static else rec.body_path(body)
        other = bodies[key]
        pairs.append((body, other))
        assert type(other.shape) is type(body.shape)
        np.testing.assert_allclose(other.shape.params(), body.shape.params(), atol=1e-6)
        assert other.mass == pytest.approx(body.mass, rel=1e-6)
        np.testing.assert_allclose(other.inertia, body.inertia, rtol=1e-5)
        assert other.friction == pytest.approx(body.friction) and other.restitution == pytest.approx(body.restitution)
        np.testing.assert_allclose(other.color, body.color, atol=1e-6)
        np.testing.assert_allclose(other.linear_velocity, body.linear_velocity, atol=1e-6)
        np.testing.assert_allclose(other.angular_velocity, body.angular_velocity, atol=1e-5)
    a = wb.BodyArray(world, [p[0].index for p in pairs], [p[0].generation for p in pairs])
    c = wb.BodyArray(loaded, [p[1].index for p in pairs], [p[1].generation for p in pairs])
    for _ in range(45):
        world.step(1 / 60)
        loaded.step(1 / 60)
        pa, pc = world.get_positions(a), loaded.get_positions(c)
        assert np.abs(pa - pc).max() < 1e-4
        ra, rc = world.get_rotations(a), loaded.get_rotations(c)
        assert np.abs(np.abs(np.sum(ra * rc, axis=1)) - 1.0).max() < 1e-5
    assert np.linalg.norm(b["sphere"].position - [1.5, 0.5, 0.0]) > 0.3  # it really moved


def test_load_at_a_later_time_code(recording):
    """load_usd(time=k) restores frame k: the poses then, and only the bodies alive then."""
    k = DESTROY_AT + 2
    loaded, bodies = wb.load_usd(recording["path"], time=k)
    frame = recording["frames"][k]
    assert loaded.body_count == len(frame)
    rec = recording["rec"]
    for (slot, gen), (pos, rot, lin, ang) in frame.items():
        key = f"/World/bodies/body_{slot}_{gen}"
        body = bodies.get(key) or bodies[key + "/geom"]
        np.testing.assert_allclose(body.position, pos, atol=1e-6)
        assert abs(abs(np.dot(body.rotation, rot)) - 1) < 1e-6
        np.testing.assert_allclose(body.linear_velocity, lin, atol=1e-5)
        np.testing.assert_allclose(body.angular_velocity, ang, atol=1e-5)
    assert rec.body_path(recording["extra"]["destroyed"]) not in bodies


def test_z_up_export_and_load(tmp_path):
    world, b = _scene()
    path = str(tmp_path / "z.usda")
    rec = wb.UsdRecorder(world, path, up_axis="Z")
    rec.record()
    rec.save()
    st = Usd.Stage.Open(path)
    assert UsdGeom.GetStageUpAxis(st) == UsdGeom.Tokens.z
    np.testing.assert_allclose(UsdPhysics.Scene(st.GetPrimAtPath("/World/PhysicsScene"))
                               .GetGravityDirectionAttr().Get(), [0, 0, -1], atol=1e-6)
    m = UsdGeom.XformCache(0.0).GetLocalToWorldTransform(st.GetPrimAtPath(rec.body_path(b["box"])))
    x, y, z = b["box"].position
    np.testing.assert_allclose(m.ExtractTranslation(), [x, -z, y], atol=1e-6)  # y up → z up
    assert wb.validate_usd(path) == []
    loaded, bodies = wb.load_usd(path)
    np.testing.assert_allclose(loaded.gravity, [0, -9.81, 0], atol=1e-5)
    box = bodies[rec.body_path(b["box"])]
    np.testing.assert_allclose(box.position, b["box"].position, atol=1e-6)
    assert abs(abs(np.dot(box.rotation, b["box"].rotation)) - 1) < 1e-6
    np.testing.assert_allclose(box.angular_velocity, b["box"].angular_velocity, atol=1e-5)


def test_interpolated_poses_are_recorded_at_their_time(tmp_path):
    world, b = _scene()
    rec = wb.UsdRecorder(world, str(tmp_path / "i.usda"), fps=120.0, interpolated=True)
    for _ in range(5):
        world.step(1 / 120, max_substeps=1, fixed_dt=1 / 60)  # every other call takes a step
        rec.record()
    # interpolated poses lag one fixed step: time = world.time - fixed_dt + leftover
    assert rec.time_codes[-1] == pytest.approx(120 * (world.time - 1 / 60 + world.local_time))
    rec.save()
    st = Usd.Stage.Open(rec.path)
    op = UsdGeom.Xformable(st.GetPrimAtPath(rec.body_path(b["sphere"]))).GetOrderedXformOps()[0]
    np.testing.assert_allclose(op.Get(rec.time_codes[-1]), b["sphere"].interpolated_position, atol=1e-6)


def _stage(tmp_path, name="foreign.usda", up="Z", mpu=0.01):
    st = Usd.Stage.CreateNew(str(tmp_path / name))
    UsdGeom.SetStageUpAxis(st, up)
    UsdGeom.SetStageMetersPerUnit(st, mpu)
    UsdPhysics.SetStageKilogramsPerUnit(st, 1.0)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/World").GetPrim())
    UsdPhysics.Scene.Define(st, "/World/scene")  # gravity unauthored: down the up axis, 9.81 m/s²
    return st


def test_load_a_foreign_stage_units_axes_and_density(tmp_path):
    """A z-up, centimetre stage written with usd-core directly: units, axes, density-based mass,
    a UsdGeom.Plane ground and a z-axis capsule."""
    st = _stage(tmp_path)
    cap = UsdGeom.Capsule.Define(st, "/World/capsule")
    cap.CreateRadiusAttr(10.0)  # cm
    cap.CreateHeightAttr(40.0)
    cap.CreateAxisAttr("Z")
    cap.AddTranslateOp().Set(Gf.Vec3d(100.0, 0.0, 50.0))
    UsdPhysics.CollisionAPI.Apply(cap.GetPrim())
    rb = UsdPhysics.RigidBodyAPI.Apply(cap.GetPrim())
    rb.CreateVelocityAttr(Gf.Vec3f(0.0, 0.0, 200.0))  # 2 m/s up
    rb.CreateAngularVelocityAttr(Gf.Vec3f(0.0, 0.0, 90.0))  # deg/s about the up axis
    UsdPhysics.MassAPI.Apply(cap.GetPrim()).CreateDensityAttr(0.5e-3)  # kg/cm³ = 500 kg/m³
    ground = UsdGeom.Plane.Define(st, "/World/ground")
    UsdPhysics.CollisionAPI.Apply(ground.GetPrim())
    st.Save()
    world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    np.testing.assert_allclose(world.gravity, [0, -9.81, 0], atol=1e-5)
    c = bodies["/World/capsule"]
    assert isinstance(c.shape, wb.Capsule)
    assert c.shape.radius == pytest.approx(0.1) and c.shape.half_height == pytest.approx(0.2)
    np.testing.assert_allclose(c.position, [1.0, 0.5, 0.0], atol=1e-6)  # (x, z, -y)
    # the capsule's axis (stage z = warpbody y) is the body's local y axis
    np.testing.assert_allclose(_rotate(c.rotation, [0, 1, 0]), [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(c.linear_velocity, [0, 2.0, 0], atol=1e-5)
    np.testing.assert_allclose(c.angular_velocity, [0, math.pi / 2, 0], atol=1e-5)
    volume = math.pi * 0.1**2 * 0.4 + 4 / 3 * math.pi * 0.1**3
    assert c.mass == pytest.approx(500.0 * volume, rel=1e-5)
    g = bodies["/World/ground"]
    assert isinstance(g.shape, wb.Plane) and g.is_static
    # UsdGeom.Plane's default axis Z is the stage's up: the ground's normal is warpbody's +y
    np.testing.assert_allclose(_rotate(g.rotation, g.shape.normal), [0, 1, 0], atol=1e-6)
    for _ in range(30):
        world.step(1 / 60)
    assert c.position[1] < 0.5  # it fell back down onto the plane
    assert c.position[1] > 0.25


def test_bad_inputs_raise_our_errors(tmp_path, recording):
    world, _ = _scene()
    with pytest.raises(wb.InvalidArgumentError):
        wb.UsdRecorder(world, str(tmp_path / "run.txt"))
    with pytest.raises(wb.InvalidArgumentError):
        wb.UsdRecorder(world, str(tmp_path / "missing" / "run.usda"))
    with pytest.raises(wb.InvalidArgumentError):
        wb.UsdRecorder(world, str(tmp_path / "run.usda"), fps=0)
    with pytest.raises(wb.InvalidArgumentError):
        wb.UsdRecorder(world, str(tmp_path / "run.usda"), up_axis="X")
    rec = wb.UsdRecorder(world, str(tmp_path / "run.usda"))
    with pytest.raises(wb.InvalidArgumentError):
        rec.save()  # nothing recorded
    rec.record()
    with pytest.raises(wb.InvalidArgumentError):
        rec.record(time=-1.0)  # before the last frame
    rec.record()  # the same time again replaces the frame
    assert rec.frame_count == 1

    with pytest.raises(wb.InvalidArgumentError, match="does not exist"):
        wb.load_usd(str(tmp_path / "nope.usda"))
    bad = tmp_path / "garbage.usda"
    bad.write_text("this is not usd\n")
    with pytest.raises(wb.InvalidArgumentError):
        wb.load_usd(str(bad))

    st = _stage(tmp_path, "cone.usda")
    UsdPhysics.CollisionAPI.Apply(UsdGeom.Cone.Define(st, "/World/cone").GetPrim())
    st.Save()
    with pytest.raises(wb.InvalidArgumentError, match="/World/cone"):
        wb.load_usd(st.GetRootLayer().realPath)

    st = _stage(tmp_path, "mesh.usda")
    mesh = UsdGeom.Mesh.Define(st, "/World/tri")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)])
    mesh.CreateFaceVertexCountsAttr([3, 3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 0, 2, 3])
    UsdPhysics.CollisionAPI.Apply(mesh.GetPrim())
    st.Save()
    with pytest.raises(wb.InvalidArgumentError, match="/World/tri"):
        wb.load_usd(st.GetRootLayer().realPath)

    st = _stage(tmp_path, "compound.usda")
    body = UsdGeom.Xform.Define(st, "/World/body")
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    for k in range(2):
        s = UsdGeom.Sphere.Define(st, f"/World/body/s{k}")
        UsdPhysics.CollisionAPI.Apply(s.GetPrim())
    st.Save()
    with pytest.raises(wb.InvalidArgumentError, match="/World/body"):
        wb.load_usd(st.GetRootLayer().realPath)


def test_stack_example_writes_a_usd_file(tmp_path, capsys):
    import os
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))
    import stack

    path = str(tmp_path / "stack.usda")
    assert stack.main(["--seconds", "0.25", "--tower", "3", "--base", "2", "--usd", path]) == 0
    assert path in capsys.readouterr().out
    st = Usd.Stage.Open(path)
    bodies = st.GetPrimAtPath("/World/bodies").GetChildren()
    assert len(bodies) == 1 + 3 + 3  # ground, tower, pyramid
    assert st.GetEndTimeCode() == 15  # 0.25 s at 60 Hz, frame 0 included
    assert wb.validate_usd(path) == []


def test_load_default_density_and_joint_warning(tmp_path):
    """Neither mass nor density authored: UsdPhysics' default 1000 kg/m³ (in a centimetre stage
    too); a joint in the stage is reported, not silently dropped."""
    st = _stage(tmp_path, "density.usda", up="Y", mpu=0.01)
    cube = UsdGeom.Cube.Define(st, "/World/box")
    cube.CreateSizeAttr(100.0)  # 1 m
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    UsdPhysics.RigidBodyAPI.Apply(cube.GetPrim())
    UsdPhysics.RevoluteJoint.Define(st, "/World/hinge").CreateBody0Rel().SetTargets(["/World/box"])
    st.Save()
    with pytest.warns(UserWarning, match="RevoluteJoint"):
        world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    box = bodies["/World/box"]
    np.testing.assert_allclose(box.shape.half_extents, 0.5, rtol=1e-6)
    assert box.mass == pytest.approx(1000.0, rel=1e-5)
