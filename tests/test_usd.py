"""USD export (UsdRecorder) and import (load_usd): the stage matches the simulation, passes usd-core's
validators, and a loaded stage simulates like the world it came from."""

import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade

import warpbody as wb
from reference import rotate, solid_inertia

FPS = 60.0
STEPS = 16
CREATE_AT, DESTROY_AT = 5, 9  # frames (frame 0 is recorded before the first step)
REUSE_AT = DESTROY_AT + 1  # a freed slot takes a new body after the next step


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
        if k == REUSE_AT:
            # the freed slot is reused as soon as a step has run: a new generation, a new prim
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
            expect = pos + rotate((x, y, z, w), local)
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
    assert samples(reused) == [(0.0, "invisible"), (REUSE_AT, "inherited")]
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
        if not body.is_static:  # the loaded body's inertia against the uniform solid's closed form
            np.testing.assert_allclose(other.inertia, solid_inertia(other.shape, other.mass), rtol=1e-5)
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
    np.testing.assert_allclose(rotate(c.rotation, [0, 1, 0]), [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(c.linear_velocity, [0, 2.0, 0], atol=1e-5)
    np.testing.assert_allclose(c.angular_velocity, [0, math.pi / 2, 0], atol=1e-5)
    volume = math.pi * 0.1**2 * 0.4 + 4 / 3 * math.pi * 0.1**3
    assert c.mass == pytest.approx(500.0 * volume, rel=1e-5)
    g = bodies["/World/ground"]
    assert isinstance(g.shape, wb.Plane) and g.is_static
    # UsdGeom.Plane's default axis Z is the stage's up: the ground's normal is warpbody's +y
    np.testing.assert_allclose(rotate(g.rotation, g.shape.normal), [0, 1, 0], atol=1e-6)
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

    st = _stage(tmp_path, "cone.usda")  # a cone squashed out of round is no cone warpbody has
    squashed = UsdGeom.Cone.Define(st, "/World/cone")
    squashed.AddScaleOp().Set(Gf.Vec3f(1.0, 2.0, 1.0))
    UsdPhysics.CollisionAPI.Apply(squashed.GetPrim())
    st.Save()
    with pytest.raises(wb.InvalidArgumentError, match="/World/cone"):
        wb.load_usd(st.GetRootLayer().realPath)

    st = _stage(tmp_path, "mesh.usda")  # a static mesh is a wb.TriangleMesh (tests/test_trimesh.py): of faces
    mesh = UsdGeom.Mesh.Define(st, "/World/tri")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)])
    mesh.CreateFaceVertexCountsAttr([3, 2])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 0, 2])
    UsdPhysics.CollisionAPI.Apply(mesh.GetPrim())
    st.Save()
    with pytest.raises(wb.InvalidArgumentError, match="/World/tri"):
        wb.load_usd(st.GetRootLayer().realPath)

    st = _stage(tmp_path, "compound.usda")  # several colliders make a compound (tests/test_compound.py), never of a plane
    body = UsdGeom.Xform.Define(st, "/World/body")
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    UsdPhysics.CollisionAPI.Apply(UsdGeom.Sphere.Define(st, "/World/body/s0").GetPrim())
    UsdPhysics.CollisionAPI.Apply(UsdGeom.Plane.Define(st, "/World/body/floor").GetPrim())
    st.Save()
    with pytest.raises(wb.InvalidArgumentError, match="/World/body/floor: a plane collider cannot be part of a body"):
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


def test_load_default_density(tmp_path):
    """Neither mass nor density authored: UsdPhysics' default 1000 kg/m³ (in a centimetre stage
    too); the stage's joint is loaded as a hinge to the world."""
    st = _stage(tmp_path, "density.usda", up="Y", mpu=0.01)
    cube = UsdGeom.Cube.Define(st, "/World/box")
    cube.CreateSizeAttr(100.0)  # 1 m
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    UsdPhysics.RigidBodyAPI.Apply(cube.GetPrim())
    UsdPhysics.RevoluteJoint.Define(st, "/World/hinge").CreateBody0Rel().SetTargets(["/World/box"])
    st.Save()
    world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    box = bodies["/World/box"]
    assert [(type(c), c.body_a, c.body_b) for c in world.constraints] == [(wb.HingeConstraint, box, None)]
    np.testing.assert_allclose(box.shape.half_extents, 0.5, rtol=1e-6)
    assert box.mass == pytest.approx(1000.0, rel=1e-5)


# ---------------------------------------------------------------------------------------------
# joints
DOFS = ("transX", "transY", "transZ", "rotX", "rotY", "rotZ")


def _joint_scene():
    """Each preset and two generic 6-DOF constraints, between two bodies and to the world (and to
    a static body); the hinge chain swings from the start so that the round trip is tested moving."""
    world = wb.World(sleeping=False)
    ground = world.create_body(wb.Box((3.0, 0.1, 3.0)), mass=0.0, position=(0.0, -0.1, 0.0))
    link1 = world.create_body(wb.Box((0.05, 0.25, 0.05)), mass=1.0, position=(0.0, 2.75, 0.0),
                              linear_velocity=(0.8, 0.0, 0.3))
    link2 = world.create_body(wb.Capsule(0.05, 0.2), mass=0.8, position=(0.0, 2.25, 0.0))
    plank = world.create_body(wb.Box((0.5, 0.05, 0.05)), mass=2.0, position=(2.0, 2.0, 0.0))
    slider = world.create_body(wb.Box((0.1, 0.1, 0.1)), mass=0.5, position=(-1.5, 1.0, 0.0),
                               linear_velocity=(0.0, 0.0, 0.4))
    welded = world.create_body(wb.Sphere(0.1), mass=0.3, position=(-1.5, 1.3, 0.0))
    weld = world.create_body(wb.Sphere(0.08), mass=0.2, position=(0.15, 2.1, 0.0))
    free6 = world.create_body(wb.Box((0.1, 0.2, 0.3)), mass=1.2, position=(1.0, 0.5, 1.0),
                              rotation=(0.0, math.sin(0.3), 0.0, math.cos(0.3)),
                              angular_velocity=(0.5, 0.0, 0.8))
    buddy = world.create_body(wb.Sphere(0.1), mass=0.4, position=(1.0, 0.5, 1.8))
    bent = world.create_body(wb.Cylinder(0.1, 0.1), mass=0.6, position=(-3.0, 1.0, 0.0))
    c = {}
    c["p2p_world"] = wb.PointToPointConstraint(link1, (0.0, 0.25, 0.0))  # top of the chain
    c["p2p"] = wb.PointToPointConstraint(link2, (0.0, 0.25, 0.0), link1, (0.0, -0.25, 0.0))
    c["hinge_world"] = wb.HingeConstraint(plank, (-0.5, 0.0, 0.0), (0.0, 0.0, 1.0),
                                          lower=math.radians(-40.0), upper=math.radians(10.0))
    c["hinge"] = wb.HingeConstraint(welded, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), slider,
                                    (0.0, 0.3, 0.0), (1.0, 0.0, 0.0))  # free angle
    turn = (0.0, math.sin(-math.pi / 4), 0.0, math.cos(-math.pi / 4))  # frame x along world z
    c["slider"] = wb.SliderConstraint(slider, wb.Transform((0.0, 0.0, 0.0), turn), ground, None,
                                      lower=-0.2, upper=0.3)
    c["fixed"] = wb.FixedConstraint(weld, link2)
    g6 = wb.Generic6DofConstraint(free6, wb.Transform((0.0, 0.2, 0.0), (math.sin(0.1), 0.0, 0.0, math.cos(0.1))))
    g6.set_linear_limits((0.0, -0.1, 1.0), (0.0, 0.2, -1.0))  # x locked, y limited, z free
    g6.set_angular_limits((0.05, -0.3, 1.0), (0.05, 0.4, -1.0))  # twist locked at 0.05, swing y limited, z free
    g6.set_param(wb.STOP_CFM, 0.01, 1)
    g6.set_param(wb.STOP_ERP, 0.5, 4)
    g6.max_force = 500.0
    c["generic_world"] = g6
    g2 = wb.Generic6DofConstraint(buddy, wb.Transform(), free6, None)  # between two bodies
    g2.set_linear_limits((1.0, 1.0, 1.0), (-1.0, -1.0, -1.0))
    g2.set_angular_limits((-0.5, 0.0, 0.0), (0.5, 0.0, 0.0))
    c["generic"] = g2
    bent_hinge = wb.HingeConstraint(bent, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    bent_hinge.set_limit(1, -0.1, 0.1)  # no longer a revolute joint: exported as a generic one
    c["bent_hinge"] = bent_hinge
    c["static_a"] = wb.PointToPointConstraint(ground, (1.0, 0.9, 1.8), buddy)  # body a static, b hangs
    for name, cn in c.items():
        world.add_constraint(cn, disable_collisions_between_linked_bodies=name in ("p2p", "fixed", "slider"))
    bodies = {"ground": ground, "link1": link1, "link2": link2, "plank": plank, "slider": slider,
              "welded": welded, "weld": weld, "free6": free6, "buddy": buddy, "bent": bent}
    return world, bodies, c


def _free_normalised(lo, hi):
    """Limits with every free axis (lower > upper) written the same way."""
    lo, hi = np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)
    free = lo > hi
    return np.where(free, 1.0, lo), np.where(free, -1.0, hi)


def _quat_close(p, q, atol=1e-6):
    return abs(abs(float(np.dot(p, q))) - 1.0) < atol


def test_constraints_export_as_usd_physics_joints(tmp_path):
    world, b, c = _joint_scene()
    path = str(tmp_path / "joints.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    assert wb.validate_usd(path) == []
    st = Usd.Stage.Open(path)
    joints = st.GetPrimAtPath("/World/joints").GetChildren()
    assert [p.GetName() for p in joints] == [f"joint_{k}" for k in range(len(c))]
    prim = dict(zip(c, joints))  # the world's constraint order
    expected_type = {"p2p_world": "PhysicsSphericalJoint", "p2p": "PhysicsSphericalJoint",
                     "hinge_world": "PhysicsRevoluteJoint", "hinge": "PhysicsRevoluteJoint",
                     "slider": "PhysicsPrismaticJoint", "fixed": "PhysicsFixedJoint",
                     "generic_world": "PhysicsJoint", "generic": "PhysicsJoint", "bent_hinge": "PhysicsJoint",
                     "static_a": "PhysicsSphericalJoint"}
    cache = UsdGeom.XformCache(0.0)
    for name, cn in c.items():
        p = prim[name]
        assert p.GetTypeName() == expected_type[name], name
        j = UsdPhysics.Joint(p)
        assert j.GetBody0Rel().GetTargets() == [Sdf.Path(rec.body_path(cn.body_a))]
        assert j.GetBody1Rel().GetTargets() == ([] if cn.body_b is None else [Sdf.Path(rec.body_path(cn.body_b))])
        assert j.GetCollisionEnabledAttr().HasAuthoredValue()
        assert j.GetCollisionEnabledAttr().Get() is (not cn.disable_collisions)
        np.testing.assert_allclose(j.GetLocalPos0Attr().Get(), cn.frame_a.origin, atol=1e-6)
        r0 = j.GetLocalRot0Attr().Get()
        assert _quat_close([*r0.GetImaginary(), r0.GetReal()], cn.frame_a.rotation)
        # every constraint starts satisfied, so the two joint frames composed with the stage's
        # body transforms land on one world pose (the UsdPhysics meaning of localPos/localRot)
        poses = []
        for rel, pos_attr, rot_attr in ((j.GetBody0Rel(), j.GetLocalPos0Attr(), j.GetLocalRot0Attr()),
                                        (j.GetBody1Rel(), j.GetLocalPos1Attr(), j.GetLocalRot1Attr())):
            targets = rel.GetTargets()
            m = cache.GetLocalToWorldTransform(st.GetPrimAtPath(targets[0])) if targets else Gf.Matrix4d(1.0)
            r = rot_attr.Get()
            local = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Quatd(r.GetReal(), Gf.Vec3d(r.GetImaginary()))))
            local.SetTranslateOnly(Gf.Vec3d(pos_attr.Get()))
            poses.append(local * m)  # row vectors: local first
        np.testing.assert_allclose(np.array(poses[0]), np.array(poses[1]), atol=1e-5, err_msg=name)
        assert p.GetAttribute("warpbody:constraintType").Get() == type(cn).__name__
        np.testing.assert_array_equal(p.GetAttribute("warpbody:stopCfm").Get(), cn.stop_cfm)
        np.testing.assert_array_equal(p.GetAttribute("warpbody:stopErp").Get(), cn.stop_erp)
        assert p.GetAttribute("warpbody:maxForce").Get() == cn.max_force
    # limits: revolute in degrees, free = none authored; prismatic in metres
    hw = UsdPhysics.RevoluteJoint(prim["hinge_world"])
    assert hw.GetAxisAttr().Get() == "X"
    assert hw.GetLowerLimitAttr().Get() == pytest.approx(-40.0, abs=1e-4)
    assert hw.GetUpperLimitAttr().Get() == pytest.approx(10.0, abs=1e-4)
    h = UsdPhysics.RevoluteJoint(prim["hinge"])
    assert not h.GetLowerLimitAttr().HasAuthoredValue() and h.GetLowerLimitAttr().Get() == -math.inf
    assert not h.GetUpperLimitAttr().HasAuthoredValue() and h.GetUpperLimitAttr().Get() == math.inf
    s = UsdPhysics.PrismaticJoint(prim["slider"])
    assert s.GetAxisAttr().Get() == "X"
    assert (s.GetLowerLimitAttr().Get(), s.GetUpperLimitAttr().Get()) == (pytest.approx(-0.2), pytest.approx(0.3))
    sph = UsdPhysics.SphericalJoint(prim["p2p"])
    assert not sph.GetConeAngle0LimitAttr().HasAuthoredValue()

    def limits(p):
        out = {}
        for dof in DOFS:
            api = UsdPhysics.LimitAPI(p, dof)
            if p.HasAPI(UsdPhysics.LimitAPI, dof):
                out[dof] = (api.GetLowAttr().Get(), api.GetHighAttr().Get())
        return out

    gw = limits(prim["generic_world"])
    assert set(gw) == {"transX", "transY", "rotX", "rotY"}  # free axes carry no LimitAPI
    assert gw["transX"][0] > gw["transX"][1]  # UsdPhysics' lock: low > high
    assert gw["transY"] == (pytest.approx(-0.1), pytest.approx(0.2))
    assert gw["rotX"] == (pytest.approx(math.degrees(0.05), abs=1e-4),) * 2  # locked at 0.05 rad
    assert gw["rotY"] == (pytest.approx(math.degrees(-0.3), abs=1e-4), pytest.approx(math.degrees(0.4), abs=1e-4))
    g = limits(prim["generic"])
    assert set(g) == {"rotX", "rotY", "rotZ"}
    assert g["rotX"] == (pytest.approx(math.degrees(-0.5), abs=1e-4), pytest.approx(math.degrees(0.5), abs=1e-4))
    assert g["rotY"][0] > g["rotY"][1] and g["rotZ"][0] > g["rotZ"][1]
    assert set(limits(prim["bent_hinge"])) == {"transX", "transY", "transZ", "rotY", "rotZ"}
    assert prim["bent_hinge"].GetAttribute("warpbody:constraintType").Get() == "HingeConstraint"
    # usd-core's own parser reads them as the joints they are
    parsed = UsdPhysics.UsdPhysicsLoadStageFromPrimRange(st, [Sdf.Path.absoluteRootPath])
    counts = {k.name: len(v[0]) for k, v in parsed.items() if k.name.endswith("Joint")}
    assert counts == {"SphericalJoint": 3, "RevoluteJoint": 2, "PrismaticJoint": 1, "FixedJoint": 1, "D6Joint": 3}


@pytest.mark.parametrize("up_axis", ["Y", "Z"])
def test_joints_round_trip_restores_the_constraints(tmp_path, up_axis):
    world, b, c = _joint_scene()
    path = str(tmp_path / "joints.usda")
    rec = wb.UsdRecorder(world, path, up_axis=up_axis)
    rec.record()
    rec.save()
    loaded, bodies = wb.load_usd(path)

    def key(body):
        return rec.geometry_path(body) if body.is_static else rec.body_path(body)

    assert len(loaded.constraints) == len(c)
    for cn, other in zip(c.values(), loaded.constraints):
        assert type(other) is type(cn)
        assert other.is_added and other.disable_collisions == cn.disable_collisions
        assert other.body_a == bodies[key(cn.body_a)]
        assert (other.body_b is None) == (cn.body_b is None)
        if cn.body_b is not None:
            assert other.body_b == bodies[key(cn.body_b)]
        for fo, fc in ((other.frame_a, cn.frame_a), (other.frame_b, cn.frame_b)):
            np.testing.assert_allclose(fo.origin, fc.origin, atol=2e-6)
            assert _quat_close(fo.rotation, fc.rotation)
        for got, want in zip(_free_normalised(other.lower_limits, other.upper_limits), _free_normalised(cn.lower_limits, cn.upper_limits)):
            np.testing.assert_allclose(got, want, atol=1e-6)
        np.testing.assert_array_equal(other.lower_limits == other.upper_limits, cn.lower_limits == cn.upper_limits)
        np.testing.assert_array_equal(other.stop_cfm, cn.stop_cfm)
        np.testing.assert_array_equal(other.stop_erp, cn.stop_erp)
        assert other.max_force == cn.max_force


def test_joint_round_trip_simulates_the_same(tmp_path):
    """A swinging chain, a hinge falling onto its stop, a slider and a weld: export at t0, load, and
    step both worlds; the trajectories agree within 0.1 mm."""
    world, b, c = _joint_scene()
    path = str(tmp_path / "t0.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    loaded, bodies = wb.load_usd(path)
    names = [n for n in b if n != "ground"]
    a = wb.BodyArray(world, [b[n].index for n in names], [b[n].generation for n in names])
    o = wb.BodyArray(loaded, [bodies[rec.body_path(b[n])].index for n in names],
                     [bodies[rec.body_path(b[n])].generation for n in names])
    start = world.get_positions(a)
    for _ in range(90):
        world.step(1 / 60)
        loaded.step(1 / 60)
        assert np.abs(world.get_positions(a) - loaded.get_positions(o)).max() < 1e-4
        assert np.abs(np.abs(np.sum(world.get_rotations(a) * loaded.get_rotations(o), axis=1)) - 1).max() < 1e-5
    # the run is not trivial: the bodies moved, and the joints held them
    assert np.linalg.norm(world.get_positions(a) - start, axis=1).max() > 0.3
    plank = bodies[rec.body_path(b["plank"])]
    x_axis = rotate(plank.rotation, [1.0, 0.0, 0.0])
    # on its stop: the hinge angle is frame B's (the world's) relative to frame A's (the plank's),
    # so the plank falling clockwise raises it to the upper stop, 10°
    assert math.degrees(math.atan2(x_axis[1], x_axis[0])) == pytest.approx(-10.0, abs=1.0)
    pivot = plank.position + rotate(plank.rotation, [-0.5, 0.0, 0.0])
    np.testing.assert_allclose(pivot, [1.5, 2.0, 0.0], atol=2e-3)


def test_joints_are_exported_as_they_stand_at_the_last_frame(tmp_path):
    """UsdPhysics joints are not time-sampled: a constraint added mid-run is in the file, one
    removed before the last frame is not, and one added after it neither."""
    world = wb.World(sleeping=False)
    p = world.create_body(wb.Sphere(0.1), mass=1.0, position=(0.0, 2.0, 0.0))
    q = world.create_body(wb.Sphere(0.1), mass=1.0, position=(1.0, 2.0, 0.0))
    early = world.add_constraint(wb.PointToPointConstraint(p, (0.0, 0.5, 0.0)))
    rec = wb.UsdRecorder(world, str(tmp_path / "mid.usda"))
    rec.record()
    world.step(1 / 60)
    world.remove_constraint(early)
    late = world.add_constraint(wb.HingeConstraint(q, (0.0, 0.5, 0.0), (0.0, 0.0, 1.0)))
    world.step(1 / 60)
    rec.record()
    world.add_constraint(wb.FixedConstraint(p))  # after the last frame
    rec.save()
    st = Usd.Stage.Open(rec.path)
    joints = st.GetPrimAtPath("/World/joints").GetChildren()
    assert len(joints) == 1 and joints[0].GetTypeName() == "PhysicsRevoluteJoint"
    assert UsdPhysics.Joint(joints[0]).GetBody0Rel().GetTargets() == [Sdf.Path(rec.body_path(late.body_a))]


def test_load_foreign_joints(tmp_path):
    """Joints written with usd-core directly, in a z-up centimetre stage: a revolute joint about the
    stage's y axis with only body1 (warpbody swaps the sides and mirrors the limits), a spherical
    joint to a static collider's Xform, a generic joint with UsdPhysics' lock (low > high), and
    collisionEnabled left at UsdPhysics' default (off)."""
    st = _stage(tmp_path, "joints.usda")  # z up, cm
    ground = UsdGeom.Xform.Define(st, "/World/ground")
    ground.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, -10.0))
    UsdPhysics.CollisionAPI.Apply(UsdGeom.Cube.Define(st, "/World/ground/geom").GetPrim())
    UsdGeom.Cube(st.GetPrimAtPath("/World/ground/geom")).CreateSizeAttr(20.0)

    def box(path, pos, half):
        xf = UsdGeom.Xform.Define(st, path)
        xf.AddTranslateOp().Set(Gf.Vec3d(*pos))
        UsdPhysics.RigidBodyAPI.Apply(xf.GetPrim())
        UsdPhysics.MassAPI.Apply(xf.GetPrim()).CreateMassAttr(1.0)
        cube = UsdGeom.Cube.Define(st, path + "/geom")
        cube.CreateSizeAttr(2.0)
        cube.AddScaleOp().Set(Gf.Vec3f(*half))
        UsdPhysics.CollisionAPI.Apply(cube.GetPrim())

    box("/World/plank", (50.0, 0.0, 300.0), (50.0, 5.0, 5.0))  # along x, 3 m up (stage z)
    box("/World/ball", (0.0, 200.0, 50.0), (5.0, 5.0, 5.0))
    hinge = UsdPhysics.RevoluteJoint.Define(st, "/World/hinge")
    hinge.CreateBody1Rel().SetTargets(["/World/plank"])
    hinge.CreateAxisAttr("Y")  # the stage's y: horizontal, warpbody's -z
    hinge.CreateLocalPos0Attr(Gf.Vec3f(0.0, 0.0, 300.0))  # world space, cm
    hinge.CreateLocalPos1Attr(Gf.Vec3f(-50.0, 0.0, 0.0))
    # the plank's x falls towards −z: a rotation about +y by a positive angle; stop at 40°
    hinge.CreateLowerLimitAttr(-10.0)
    hinge.CreateUpperLimitAttr(40.0)
    ball = UsdPhysics.SphericalJoint.Define(st, "/World/ball_joint")
    ball.CreateBody0Rel().SetTargets(["/World/ball"])
    ball.CreateBody1Rel().SetTargets(["/World/ground"])
    ball.CreateLocalPos0Attr(Gf.Vec3f(0.0, 0.0, 20.0))
    ball.CreateLocalPos1Attr(Gf.Vec3f(0.0, 200.0, 80.0))  # in the ground's frame (10 cm below the world's)
    d6 = UsdPhysics.Joint.Define(st, "/World/d6")
    d6.CreateBody0Rel().SetTargets(["/World/ball"])
    d6.CreateBody1Rel().SetTargets(["/World/plank"])
    d6.CreateLocalPos1Attr(Gf.Vec3f(-50.0, 200.0, -250.0))
    d6.CreateCollisionEnabledAttr(True)
    for dof, lo, hi in (("transX", 1.0, -1.0), ("rotZ", -45.0, 45.0), ("transY", -math.inf, 30.0)):
        lim = UsdPhysics.LimitAPI.Apply(d6.GetPrim(), dof)
        lim.CreateLowAttr(lo)
        lim.CreateHighAttr(hi)
    # body0 the world, a limited linear axis and free rotation: mirroring is not exact, and says so
    loose = UsdPhysics.Joint.Define(st, "/World/loose")
    loose.CreateBody1Rel().SetTargets(["/World/ball"])
    loose.CreateLocalPos0Attr(Gf.Vec3f(0.0, 200.0, 50.0))
    lim = UsdPhysics.LimitAPI.Apply(loose.GetPrim(), "transY")
    lim.CreateLowAttr(-5.0)
    lim.CreateHighAttr(5.0)
    st.Save()
    with pytest.warns(UserWarning, match="/World/loose") as caught:
        world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    assert len(caught) == 1  # the hinge's mirror is exact: no warning
    h, sph, g, loose_c = world.constraints
    assert loose_c.body_a == bodies["/World/ball"] and loose_c.body_b is None
    np.testing.assert_allclose([loose_c.linear_lower_limit[1], loose_c.linear_upper_limit[1]], [-0.05, 0.05])
    plank, ball_body, ground_body = bodies["/World/plank"], bodies["/World/ball"], bodies["/World/ground/geom"]
    assert type(h) is wb.HingeConstraint and h.body_a == plank and h.body_b is None
    assert h.disable_collisions  # collisionEnabled unauthored: False in UsdPhysics
    # frame A: the plank's end, hinge axis (frame x) along the stage's y = warpbody's -z
    np.testing.assert_allclose(h.frame_a.origin, [-0.5, 0.0, 0.0], atol=1e-6)
    world_axis = rotate(plank.rotation, rotate(h.frame_a.rotation, [1.0, 0.0, 0.0]))
    np.testing.assert_allclose(world_axis, [0.0, 0.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(rotate(h.frame_b.rotation, [1.0, 0.0, 0.0]), [0.0, 0.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(h.frame_b.origin, [0.0, 3.0, 0.0], atol=1e-6)
    # mirrored: warpbody's angle is the world's frame relative to the plank's
    np.testing.assert_allclose([h.angular_lower_limit[0], h.angular_upper_limit[0]],
                               np.radians([-40.0, 10.0]), atol=1e-6)
    assert type(sph) is wb.PointToPointConstraint and sph.body_a == ball_body and sph.body_b == ground_body
    # both pivots at the stage's (0, 200, 70) cm = warpbody's (0, 0.7, -2.0) m, y up
    for body, frame in ((ground_body, sph.frame_b), (ball_body, sph.frame_a)):
        np.testing.assert_allclose(body.position + rotate(body.rotation, frame.origin), [0.0, 0.7, -2.0], atol=1e-6)
    assert type(g) is wb.Generic6DofConstraint and not g.disable_collisions
    np.testing.assert_allclose(g.linear_lower_limit[:2], [0.0, -wb.usd.LIMIT_INFINITY])
    np.testing.assert_allclose(g.linear_upper_limit[:2], [0.0, 0.3])
    assert g.linear_lower_limit[2] > g.linear_upper_limit[2]  # no LimitAPI: free
    np.testing.assert_allclose([g.angular_lower_limit[2], g.angular_upper_limit[2]], np.radians([-45, 45]))
    world.remove_constraint(g)
    world.remove_constraint(loose_c)
    for _ in range(150):
        world.step(1 / 60)
    # the plank swung down about the stage's y axis and rests on the 40° stop
    x_axis = rotate(plank.rotation, [1.0, 0.0, 0.0])
    assert math.degrees(math.atan2(-x_axis[1], x_axis[0])) == pytest.approx(40.0, abs=1.5)
    np.testing.assert_allclose(plank.position + rotate(plank.rotation, [-0.5, 0, 0]), [0, 3, 0], atol=2e-3)


def _drive_on_a_locked_axis(st):
    j = UsdPhysics.Joint.Define(st, "/World/j")
    lim = UsdPhysics.LimitAPI.Apply(j.GetPrim(), "transX")
    lim.CreateLowAttr(1.0)  # UsdPhysics' lock
    lim.CreateHighAttr(-1.0)
    UsdPhysics.DriveAPI.Apply(j.GetPrim(), "transX").CreateStiffnessAttr(10.0)


def test_unsupported_joints_raise_naming_the_prim(tmp_path):
    for name, make in (
            ("distance", lambda st: UsdPhysics.DistanceJoint.Define(st, "/World/j")),
            ("drive_on_a_locked_axis", _drive_on_a_locked_axis),
            ("drive_on_a_ball", lambda st: UsdPhysics.DriveAPI.Apply(
                UsdPhysics.SphericalJoint.Define(st, "/World/j").GetPrim(), "rotX").CreateDampingAttr(1.0)),
            ("linear_drive_on_a_hinge", lambda st: UsdPhysics.DriveAPI.Apply(
                UsdPhysics.RevoluteJoint.Define(st, "/World/j").GetPrim(), "linear").CreateDampingAttr(1.0)),
            ("cone", lambda st: (lambda j: (j.CreateConeAngle0LimitAttr(30.0), j.CreateConeAngle1LimitAttr(20.0)))(
                UsdPhysics.SphericalJoint.Define(st, "/World/j"))),
            ("break", lambda st: UsdPhysics.FixedJoint.Define(st, "/World/j").CreateBreakForceAttr(100.0))):
        st = _stage(tmp_path, f"{name}.usda", up="Y", mpu=1.0)
        s = UsdGeom.Sphere.Define(st, "/World/ball")
        UsdPhysics.CollisionAPI.Apply(s.GetPrim())
        UsdPhysics.RigidBodyAPI.Apply(s.GetPrim())
        make(st)
        UsdPhysics.Joint(st.GetPrimAtPath("/World/j")).CreateBody0Rel().SetTargets(["/World/ball"])
        st.Save()
        with pytest.raises(wb.InvalidArgumentError, match="/World/j"):
            wb.load_usd(st.GetRootLayer().realPath)


# ---- found by the fuzz (tests/fuzz.py) ---------------------------------------------------------
def test_far_fast_and_heavy_bodies_round_trip(tmp_path):
    """A body 2.6e13 m out: UsdPhysics finds its collider through the body's world matrix, 5 mm off
    in doubles, which the loader took for an offset collider; a mass of 1e30 and a speed of 1e18
    (the ranges' ends) came back past the ends in float64. All three load now."""
    w = wb.World()
    far = w.create_body(wb.Box((0.92, 0.29, 0.58)), mass=1.6, position=(2.66e13, -1.95e13, -1.27e13),
                        rotation=(-0.60665417, 0.41571236, -0.485643, -0.47255147))
    heavy = w.create_body(wb.Sphere(0.5), mass=1e30, position=(0.0, 3.0, 0.0),
                          angular_velocity=(0.0, 1e18, 1e18))
    path = str(tmp_path / "far.usda")
    rec = wb.UsdRecorder(w, path)
    rec.record()
    rec.save()
    loaded, bodies = wb.load_usd(path)
    assert loaded.body_count == 2
    got = bodies[rec.body_path(far)]
    np.testing.assert_allclose(got.position, far.position, rtol=1e-6)
    assert bodies[rec.body_path(heavy)].mass == pytest.approx(1e30, rel=1e-6)


def test_collision_groups_become_filter_bits_and_filtered_pairs_ignore_each_other(tmp_path):
    """PhysicsCollisionGroups authored with usd-core: a group that filters itself (its two boxes
    fall through each other and land on the ground), a group filtered by another (its box falls
    through that one's), an inverted group that collides only with one listed group (its box falls
    through the ground but lands on that group's slab), ungrouped bodies unchanged; a FilteredPairsAPI
    pair ignores each other."""
    st = _stage(tmp_path, "groups.usda", up="Y", mpu=1.0)
    ground = UsdGeom.Cube.Define(st, "/World/ground")
    ground.CreateSizeAttr(2.0)
    ground.AddTranslateOp().Set(Gf.Vec3d(0.0, -1.0, 0.0))
    ground.AddScaleOp().Set(Gf.Vec3f(20.0, 1.0, 20.0))
    UsdPhysics.CollisionAPI.Apply(ground.GetPrim())

    def box(path, pos, scale=(0.5, 0.5, 0.5), static=False):
        cube = UsdGeom.Cube.Define(st, path)
        cube.CreateSizeAttr(2.0)
        cube.AddTranslateOp().Set(Gf.Vec3d(*pos))
        cube.AddScaleOp().Set(Gf.Vec3f(*scale))
        UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
        if not static:
            UsdPhysics.RigidBodyAPI.Apply(cube.GetPrim())
        return cube.GetPrim()

    box("/World/self_a", (0.0, 0.5, 0.0))
    box("/World/self_b", (0.0, 3.0, 0.0))  # falls through self_a onto the ground
    box("/World/under", (5.0, 0.5, 0.0))
    box("/World/over", (5.0, 3.0, 0.0))  # in a group filtered by under's: through it
    box("/World/slab", (-5.0, -2.0, 0.0), (1.5, 0.1, 1.5), static=True)  # below the ground's top
    box("/World/picky", (-5.0, 2.0, 0.0))  # inverted, listing the slab's group only
    box("/World/plain", (0.0, 0.5, 5.0))
    box("/World/pair_a", (8.0, 0.5, 0.0))

    def group(path, members, filtered=(), invert=False):
        g = UsdPhysics.CollisionGroup.Define(st, path)
        g.GetCollidersCollectionAPI().CreateIncludesRel().SetTargets(members)
        g.CreateFilteredGroupsRel().SetTargets(filtered)
        if invert:
            g.CreateInvertFilteredGroupsAttr(True)

    group("/World/selfish", ["/World/self_a", "/World/self_b"], ["/World/selfish"])
    group("/World/lower", ["/World/under"])
    group("/World/upper", ["/World/over"], ["/World/lower"])
    group("/World/slabs", ["/World/slab"])
    group("/World/only_slabs", ["/World/picky"], ["/World/slabs"], invert=True)
    UsdPhysics.FilteredPairsAPI.Apply(st.GetPrimAtPath("/World/pair_a")).CreateFilteredPairsRel().SetTargets(
        ["/World/plain"])
    st.Save()
    world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    assert not bodies["/World/pair_a"].check_collide_with(bodies["/World/plain"])  # the filtered pair
    assert bodies["/World/pair_a"].check_collide_with(bodies["/World/self_a"])
    for _ in range(150):
        world.step(1 / 60)
    y = {k.split("/")[-1]: float(b.position[1]) for k, b in bodies.items()}
    assert y["self_a"] == pytest.approx(0.5, abs=0.02) and y["self_b"] == pytest.approx(0.5, abs=0.02)
    assert y["under"] == pytest.approx(0.5, abs=0.02) and y["over"] == pytest.approx(0.5, abs=0.02)
    assert y["picky"] == pytest.approx(-1.4, abs=0.02)  # on the slab (top at -1.9 + 0.5 half height)
    assert y["plain"] == pytest.approx(0.5, abs=0.02)
    # the bits: Bullet's defaults where no group is involved
    plain = bodies["/World/plain"]
    assert plain.collision_group == wb.DEFAULT_FILTER and plain.collision_mask & wb.STATIC_FILTER


def test_a_double_sided_ground_quad_holds_whatever_its_winding(tmp_path):
    """A ground quad wound to face down: double-sided (UsdGeom's default is single), the box rests on
    top of it instead of falling through the plane that faced away."""
    st = _stage(tmp_path, "quad.usda", up="Z", mpu=1.0)
    quad = UsdGeom.Mesh.Define(st, "/World/ground")
    quad.CreatePointsAttr([(-10, -10, 0), (-10, 10, 0), (10, 10, 0), (10, -10, 0)])  # clockwise from above
    quad.CreateFaceVertexCountsAttr([4])
    quad.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    quad.CreateDoubleSidedAttr(True)
    UsdPhysics.CollisionAPI.Apply(quad.GetPrim())
    cube = UsdGeom.Cube.Define(st, "/World/box")
    cube.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, 2.0))
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    UsdPhysics.RigidBodyAPI.Apply(cube.GetPrim())
    st.Save()
    world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    ground = bodies["/World/ground"]
    np.testing.assert_allclose(rotate(ground.rotation, ground.shape.normal), (0.0, 1.0, 0.0), atol=1e-6)
    for _ in range(90):
        world.step(1 / 60)
    assert bodies["/World/box"].position[1] == pytest.approx(1.0, abs=0.01)  # the 2 m cube on the quad


def test_a_body_mass_frame_is_honoured_whatever_its_shape(tmp_path):
    """A ball's centre of mass off its centre makes a compound of the ball with that centre, a
    diagonal inertia other than the solid's is the body's (on the prim's axes), a box's centre of mass
    makes the hull of its corners (tests/test_hulls.py), an unset centre changes nothing; no warning
    (tests/test_mass_frame.py has the physics)."""
    import warnings

    st = _stage(tmp_path, "com.usda", up="Y", mpu=1.0)
    for name, attr, value in (("com", "CreateCenterOfMassAttr", Gf.Vec3f(0.1, 0.0, 0.0)),
                              ("inertia", "CreateDiagonalInertiaAttr", Gf.Vec3f(1.0, 2.0, 3.0)),
                              ("unset", "CreateCenterOfMassAttr", Gf.Vec3f(-math.inf, -math.inf, -math.inf)),
                              ("box_com", "CreateCenterOfMassAttr", Gf.Vec3f(0.1, 0.0, 0.0))):
        geom = (UsdGeom.Cube if name != "com" else UsdGeom.Sphere).Define(st, f"/World/{name}")
        UsdPhysics.CollisionAPI.Apply(geom.GetPrim())
        UsdPhysics.RigidBodyAPI.Apply(geom.GetPrim())
        getattr(UsdPhysics.MassAPI.Apply(geom.GetPrim()), attr)(value)
    st.Save()
    with warnings.catch_warnings():
        warnings.simplefilter("error", wb.WarpbodyWarning)
        _, bodies = wb.load_usd(st.GetRootLayer().realPath)
    assert isinstance(bodies["/World/com"].shape, wb.Compound)
    np.testing.assert_allclose(bodies["/World/com"].position, (0.1, 0.0, 0.0), atol=1e-6)
    np.testing.assert_allclose(bodies["/World/inertia"].inertia, (1.0, 2.0, 3.0), rtol=1e-6)
    assert isinstance(bodies["/World/unset"].shape, wb.Box)
    assert isinstance(bodies["/World/box_com"].shape, wb.ConvexHull)
    np.testing.assert_allclose(bodies["/World/box_com"].position, (0.1, 0.0, 0.0), atol=1e-6)


def test_filter_bits_go_through_usd_and_back(tmp_path):
    """Bullet's group/mask bits other than the defaults travel as warpbody:collisionGroup/Mask on
    the collider: two boxes that filter each other still pass through each other after the round
    trip, and the others keep Bullet's defaults."""
    world = wb.World()
    wb.scenes.ground(world)
    low = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0, 0.5, 0), collision_group=64,
                            collision_mask=wb.ALL_FILTER ^ 128)
    high = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0, 2.0, 0), collision_group=128,
                             collision_mask=wb.ALL_FILTER ^ 64)
    plain = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(3, 0.5, 0))
    path = str(tmp_path / "filters.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    loaded, bodies = wb.load_usd(path)
    l, h, p = (bodies[rec.body_path(b)] for b in (low, high, plain))
    assert (l.collision_group, l.collision_mask, h.collision_group, h.collision_mask) == (
        64, wb.ALL_FILTER ^ 128, 128, wb.ALL_FILTER ^ 64)
    assert (p.collision_group, p.collision_mask) == (wb.DEFAULT_FILTER, wb.ALL_FILTER)
    for _ in range(90):
        loaded.step(1 / 60)
    assert h.position[1] == pytest.approx(0.5, abs=0.02)  # through the other box, onto the ground
    stage = Usd.Stage.Open(path)
    assert not stage.GetPrimAtPath(rec.geometry_path(plain)).GetAttribute("warpbody:collisionGroup")


def test_a_velocity_at_the_limit_in_float32_loads(tmp_path):
    """Found by the fuzz (seed 51, --profile extreme): a body at the speed limit (1e18 m/s,
    wb.validation.MAX_SPEED) in float32 can be one float32 step past it, -1.00000005e18, which a
    recorder writes and load_usd refused; it now reads such a value as the limit (larger ones are
    still refused)."""
    past = float(np.nextafter(np.float32(-1e18), np.float32(-np.inf)))  # -1.0000000530e18
    for v, ok in ((past, True), (-1.1e18, False)):
        st = _stage(tmp_path, f"fast{ok}.usda", up="Y", mpu=1.0)
        ball = UsdGeom.Sphere.Define(st, "/World/ball")
        UsdPhysics.CollisionAPI.Apply(ball.GetPrim())
        UsdPhysics.RigidBodyAPI.Apply(ball.GetPrim()).CreateVelocityAttr(Gf.Vec3f(0.0, 0.0, v))
        st.Save()
        if ok:
            _, bodies = wb.load_usd(st.GetRootLayer().realPath)
            assert bodies["/World/ball"].linear_velocity[2] == pytest.approx(-1e18, rel=1e-7)
        else:
            with pytest.raises(wb.InvalidArgumentError, match="1e\\+18"):
                wb.load_usd(st.GetRootLayer().realPath)
