"""Nothing in a UsdPhysics file is silently ignored: every attribute of every UsdPhysics schema in the
installed usd-core is classified (warpbody/usd/report.py: honoured, warns, raises), every "warns"
one authored gives a WarpbodyWarning naming its prim and attribute, every "raises" one an
InvalidArgumentError naming the prim."""

import math
import warnings

import pytest
from pxr import Gf, Tf, Usd, UsdGeom, UsdPhysics

import warpbody as wb
from warpbody.usd.report import ATTRIBUTES


def _registry():
    """{schema name: set of property names (multiple-apply: without the instance prefix)}."""
    reg = Usd.SchemaRegistry()
    out = {}
    for t in Tf.Type.Find(Usd.SchemaBase).GetAllDerivedTypes():
        if not str(t.typeName).startswith("UsdPhysics"):
            continue
        name = reg.GetSchemaTypeName(t)
        d = reg.FindConcretePrimDefinition(name) or reg.FindAppliedAPIPrimDefinition(name)
        if d is None:
            continue
        props = {p.split(":", 2)[2] if p.startswith(("drive:__INSTANCE_NAME__", "limit:__INSTANCE_NAME__")) else p
                 for p in d.GetPropertyNames()}
        out[name] = props or {""}
    return out


def test_every_usdphysics_attribute_is_classified():
    reg = _registry()
    assert len(reg) >= 17  # the schemas of usd-core 26.11
    missing = sorted((s, a) for s, props in reg.items() for a in props if a not in ATTRIBUTES.get(s, {}))
    assert not missing, f"UsdPhysics attributes warpbody does not classify: {missing}"
    stale = sorted((s, a) for s, props in ATTRIBUTES.items() for a in props if a not in reg.get(s, set()))
    assert not stale, f"classified but not in usd-core's schemas: {stale}"


def _stage(tmp_path, name):
    st = Usd.Stage.CreateNew(str(tmp_path / name))
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(st, 1.0)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/World").GetPrim())
    UsdPhysics.Scene.Define(st, "/World/scene")
    return st


def _body(st, path, pos=(0.0, 1.0, 0.0), dynamic=True):
    cube = UsdGeom.Cube.Define(st, path)
    cube.AddTranslateOp().Set(Gf.Vec3d(*pos))
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    if dynamic:
        UsdPhysics.RigidBodyAPI.Apply(cube.GetPrim())
    return cube.GetPrim()


def _two_collider_body(st, path):
    """A rigid body of two cubes; returns its first collider (a collider of a body, not the body)."""
    body = UsdGeom.Xform.Define(st, path)
    body.AddTranslateOp().Set(Gf.Vec3d(0.0, 1.0, 0.0))
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    for k, x in enumerate((-1.0, 1.0)):
        cube = UsdGeom.Cube.Define(st, f"{path}/c{k}")
        cube.AddTranslateOp().Set(Gf.Vec3d(x, 0.0, 0.0))
        UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    return st.GetPrimAtPath(f"{path}/c0")


def _quad(st, path):
    mesh = UsdGeom.Mesh.Define(st, path)
    mesh.CreatePointsAttr([(-5, 0, -5), (-5, 0, 5), (5, 0, 5), (5, 0, -5)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    UsdPhysics.CollisionAPI.Apply(mesh.GetPrim())
    return mesh.GetPrim()


def _material(st, body, static, dynamic):
    from pxr import UsdShade

    mat = UsdShade.Material.Define(st, "/World/material")
    api = UsdPhysics.MaterialAPI.Apply(mat.GetPrim())
    api.CreateStaticFrictionAttr(static)
    api.CreateDynamicFrictionAttr(dynamic)
    UsdShade.MaterialBindingAPI.Apply(body).Bind(mat, UsdShade.Tokens.weakerThanDescendants, "physics")
    return mat.GetPrim()


# per "warns" entry: author it on a fresh stage; returns the prim path the warning must name
WARNS = {
    ("PhysicsArticulationRootAPI", ""): lambda st: UsdPhysics.ArticulationRootAPI.Apply(_body(st, "/World/b")),
    ("PhysicsCollisionAPI", "physics:simulationOwner"): lambda st: UsdPhysics.CollisionAPI(
        _body(st, "/World/b", dynamic=False)).CreateSimulationOwnerRel().SetTargets(["/World/scene"]),
    ("PhysicsRigidBodyAPI", "physics:simulationOwner"): lambda st: UsdPhysics.RigidBodyAPI(
        _body(st, "/World/b")).CreateSimulationOwnerRel().SetTargets(["/World/scene"]),
    # (a rigid body's own centre of mass and inertia are honoured, tests/test_usd_mass.py; a
    # collider's own warn, as principal axes without an inertia do)
    ("PhysicsMassAPI", "physics:centerOfMass"): lambda st: UsdPhysics.MassAPI.Apply(
        _two_collider_body(st, "/World/b")).CreateCenterOfMassAttr(Gf.Vec3f(0.2, 0.0, 0.0)),
    ("PhysicsMassAPI", "physics:principalAxes"): lambda st: UsdPhysics.MassAPI.Apply(
        _body(st, "/World/b")).CreatePrincipalAxesAttr(Gf.Quatf(math.cos(0.3), 0.0, math.sin(0.3), 0.0)),
    ("PhysicsMassAPI", "physics:diagonalInertia"): lambda st: UsdPhysics.MassAPI.Apply(
        _two_collider_body(st, "/World/b")).CreateDiagonalInertiaAttr(Gf.Vec3f(1.0, 2.0, 3.0)),
    ("PhysicsMaterialAPI", "physics:staticFriction"): lambda st: _material(st, _body(st, "/World/b"), 0.9, 0.5),
}
WARN_PRIM = {("PhysicsMaterialAPI", "physics:staticFriction"): "/World/material"}


@pytest.mark.parametrize("key", sorted(WARNS), ids=lambda k: f"{k[0]}|{k[1] or 'applied'}")
def test_an_unhonoured_attribute_is_reported_by_prim_and_name(tmp_path, key):
    schema, attr = key
    st = _stage(tmp_path, "warns.usda")
    WARNS[key](st)
    st.Save()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        wb.load_usd(st.GetRootLayer().realPath)
    said = [str(w.message) for w in caught if issubclass(w.category, wb.WarpbodyWarning)]
    prim = WARN_PRIM.get(key, "/World/b")
    assert any(prim in m and (attr or schema) in m for m in said), said


def test_a_face_subsets_own_physics_material_is_reported(tmp_path):
    """UsdPhysics binds materials per face through a GeomSubset of the mesh; warpbody has one material
    per collider (or compound child), so a subset's binding warns by prim, and the mesh loads with its
    own material."""
    from pxr import UsdShade

    st = _stage(tmp_path, "subset.usda")
    ground = _quad(st, "/World/ground")
    UsdPhysics.MeshCollisionAPI.Apply(ground).CreateApproximationAttr("none")
    mat = _material(st, ground, 0.3, 0.3)
    subset = UsdGeom.Subset.Define(st, "/World/ground/ice")
    subset.CreateElementTypeAttr("face")
    subset.CreateIndicesAttr([0])
    UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(UsdShade.Material(mat), UsdShade.Tokens.weakerThanDescendants,
                                                             "physics")
    _body(st, "/World/b")
    st.Save()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        world, handles = wb.load_usd(st.GetRootLayer().realPath)
    said = [str(w.message) for w in caught if issubclass(w.category, wb.WarpbodyWarning)]
    assert any("/World/ground/ice" in m and "material:binding:physics" in m for m in said), said
    assert handles["/World/ground"].friction == pytest.approx(0.3)


def test_every_warns_entry_has_its_test_and_nothing_honoured_warns(tmp_path):
    classified = {(s, a) for s, props in ATTRIBUTES.items() for a, how in props.items() if how == "warns"}
    assert classified == set(WARNS)
    # the same attributes at the values warpbody uses anyway (what UsdRecorder writes) say nothing
    st = _stage(tmp_path, "quiet.usda")
    b = _body(st, "/World/b")
    mass = UsdPhysics.MassAPI.Apply(b)
    mass.CreateMassAttr(8.0)
    mass.CreateCenterOfMassAttr(Gf.Vec3f(0.0))
    mass.CreateDiagonalInertiaAttr(Gf.Vec3f(*[8.0 * 8.0 / 12.0] * 3))  # the 2 m cube's
    _material(st, b, 0.5, 0.5)
    UsdPhysics.MeshCollisionAPI.Apply(_quad(st, "/World/ground")).CreateApproximationAttr("none")
    st.Save()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        wb.load_usd(st.GetRootLayer().realPath)
    assert not [str(w.message) for w in caught if issubclass(w.category, wb.WarpbodyWarning)]


def _joint(st, schema):
    _body(st, "/World/b")
    j = schema.Define(st, "/World/j")
    j.CreateBody0Rel().SetTargets(["/World/b"])
    return j


# per "raises" entry, as (schema, attribute) → authoring; the joint-wide ones on every joint kind
_JOINT_SCHEMAS = {"PhysicsFixedJoint": UsdPhysics.FixedJoint, "PhysicsJoint": UsdPhysics.Joint,
                  "PhysicsPrismaticJoint": UsdPhysics.PrismaticJoint, "PhysicsRevoluteJoint": UsdPhysics.RevoluteJoint,
                  "PhysicsSphericalJoint": UsdPhysics.SphericalJoint, "PhysicsDistanceJoint": UsdPhysics.DistanceJoint}
RAISES = {
    ("PhysicsCollisionAPI", "physics:collisionEnabled"): lambda st: UsdPhysics.CollisionAPI(
        _body(st, "/World/j")).CreateCollisionEnabledAttr(False),
    ("PhysicsRigidBodyAPI", "physics:kinematicEnabled"): lambda st: UsdPhysics.RigidBodyAPI(
        _body(st, "/World/j")).CreateKinematicEnabledAttr(True),
    ("PhysicsSphericalJoint", "physics:coneAngle0Limit"): lambda st: (lambda j: (
        j.CreateConeAngle0LimitAttr(30.0), j.CreateConeAngle1LimitAttr(30.0)))(_joint(st, UsdPhysics.SphericalJoint)),
    ("PhysicsSphericalJoint", "physics:coneAngle1Limit"): lambda st: (lambda j: (
        j.CreateConeAngle0LimitAttr(20.0), j.CreateConeAngle1LimitAttr(40.0)))(_joint(st, UsdPhysics.SphericalJoint)),
}
for _name, _schema in _JOINT_SCHEMAS.items():
    RAISES[(_name, "physics:breakForce")] = lambda st, s=_schema: _joint(st, s).CreateBreakForceAttr(100.0)
    RAISES[(_name, "physics:breakTorque")] = lambda st, s=_schema: _joint(st, s).CreateBreakTorqueAttr(100.0)
RAISES[("PhysicsDistanceJoint", "physics:maxDistance")] = lambda st: _joint(
    st, UsdPhysics.DistanceJoint).CreateMaxDistanceAttr(1.0)
RAISES[("PhysicsDistanceJoint", "physics:minDistance")] = lambda st: _joint(
    st, UsdPhysics.DistanceJoint).CreateMinDistanceAttr(0.5)


@pytest.mark.parametrize("key", sorted(RAISES), ids=lambda k: f"{k[0]}|{k[1]}")
def test_what_warpbody_cannot_simulate_raises_naming_the_prim(tmp_path, key):
    st = _stage(tmp_path, "raises.usda")
    RAISES[key](st)
    st.Save()
    with pytest.raises(wb.InvalidArgumentError, match="/World/j"):
        wb.load_usd(st.GetRootLayer().realPath)


def test_every_raises_entry_has_its_test():
    classified = {(s, a) for s, props in ATTRIBUTES.items() for a, how in props.items() if how == "raises"}
    # a distance joint raises whatever it holds: its other attributes are not tested one by one
    assert classified - {k for k in classified if k[0] == "PhysicsDistanceJoint"} <= set(RAISES)
    assert {k for k in set(RAISES) if k[0] != "PhysicsDistanceJoint"} <= classified


def test_starts_asleep_is_honoured(tmp_path):
    st = _stage(tmp_path, "asleep.usda")
    _quad(st, "/World/ground")
    high = _body(st, "/World/high", (0.0, 5.0, 0.0))
    UsdPhysics.RigidBodyAPI(high).CreateStartsAsleepAttr(True)
    _body(st, "/World/awake", (4.0, 5.0, 0.0))
    st.Save()
    world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    assert bodies["/World/high"].activation_state == wb.ISLAND_SLEEPING
    for _ in range(10):
        world.step(1 / 60)
    assert bodies["/World/high"].position[1] == 5.0  # asleep in mid-air until something wakes it
    assert bodies["/World/awake"].position[1] < 4.9
    bodies["/World/high"].activate()
    world.step(1 / 60)
    assert bodies["/World/high"].position[1] < 5.0


def test_filtered_pairs_ignore_each_other(tmp_path):
    """PhysicsFilteredPairsAPI on a body naming another body and a collider of a third: those pairs
    pass through each other; a target that is no loaded body is reported by name."""
    st = _stage(tmp_path, "pairs.usda")
    _quad(st, "/World/ground")
    low = _body(st, "/World/low", (0.0, 1.0, 0.0))
    _body(st, "/World/high", (0.0, 3.5, 0.0))
    xf = UsdGeom.Xform.Define(st, "/World/other")
    xf.AddTranslateOp().Set(Gf.Vec3d(0.0, 6.0, 0.0))
    UsdPhysics.RigidBodyAPI.Apply(xf.GetPrim())
    UsdPhysics.CollisionAPI.Apply(UsdGeom.Cube.Define(st, "/World/other/geom").GetPrim())
    UsdPhysics.FilteredPairsAPI.Apply(low).CreateFilteredPairsRel().SetTargets(
        ["/World/high", "/World/other/geom", "/World/nothing"])
    st.Save()
    with pytest.warns(wb.WarpbodyWarning, match="/World/low.*filteredPairs.*/World/nothing"):
        world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    low_b, high_b, other_b = bodies["/World/low"], bodies["/World/high"], bodies["/World/other"]
    assert not low_b.check_collide_with(high_b) and not low_b.check_collide_with(other_b)
    assert high_b.check_collide_with(other_b)
    for _ in range(150):
        world.step(1 / 60)
    # high falls through low onto the ground; other lands on high (they do collide)
    assert high_b.position[1] == pytest.approx(1.0, abs=0.02) and low_b.position[1] == pytest.approx(1.0, abs=0.02)
    assert other_b.position[1] == pytest.approx(3.0, abs=0.02)


def test_ignored_pairs_go_out_as_filtered_pairs_and_come_back(tmp_path):
    world = wb.World()
    wb.scenes.ground(world)
    a = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0.0, 0.5, 0.0))
    b = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0.0, 2.0, 0.0))
    c = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(3.0, 0.5, 0.0))
    a.set_ignore_collision_check(b)
    path = str(tmp_path / "ignored.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    stage = Usd.Stage.Open(path)
    prim = stage.GetPrimAtPath(rec.body_path(a))
    assert [str(t) for t in UsdPhysics.FilteredPairsAPI(prim).GetFilteredPairsRel().GetTargets()] == [rec.body_path(b)]
    loaded, bodies = wb.load_usd(path)
    la, lb, lc = (bodies[rec.body_path(x)] for x in (a, b, c))
    assert not la.check_collide_with(lb) and la.check_collide_with(lc) and lb.check_collide_with(lc)
