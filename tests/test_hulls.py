"""wb.ConvexHull: mass properties against closed forms and a Monte Carlo integration, the body's
frame (centroid, principal axes) and the points' frame, faces merged from qhull's triangles,
errors, contacts (a cube hull collides as the box it is), a die that rolls and comes to rest on a
face, sliding and sticking on a slope, a settling pile, snapshots, drawing and rendering, USD both
ways (and the physics:approximation of meshes authored by others). Its contacts with every shape run
through tests/test_narrowphase.py's pair table, its rays through tests/test_raycast.py's reference."""

import math
import sys

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdPhysics

import warpbody as wb
from reference import hull_sdf, random_quat, rotation_matrix

DT = 1.0 / 60.0
CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)


def _random_rotation(rng):
    q = random_quat(rng)
    return q, rotation_matrix(q)


def test_a_box_of_points_is_the_box():
    h = np.array([0.3, 0.5, 0.7])
    hull = wb.ConvexHull(CORNERS * h + (1.0, -2.0, 3.0))
    assert hull.volume() == pytest.approx(8 * np.prod(h), rel=1e-12)
    np.testing.assert_allclose(hull.center, (1.0, -2.0, 3.0), atol=1e-12)
    np.testing.assert_allclose(hull.rotation, (0, 0, 0, 1), atol=1e-12)  # already principal: kept
    np.testing.assert_allclose(hull.principal_inertia(2.0), wb.Box(h).principal_inertia(2.0), rtol=1e-12)
    assert len(hull.faces) == 6 and all(len(f) == 4 for f in hull.faces) and len(hull.edges) == 12
    np.testing.assert_allclose(hull.half_extents, h, rtol=1e-12)


def test_a_tetrahedron_matches_its_closed_forms():
    """The regular tetrahedron of edge a: volume a³/(6√2), centroid the mean vertex, inertia
    m a²/20 about every axis through it."""
    a = 0.9
    p = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=np.float64) * a / (2 * math.sqrt(2))
    hull = wb.ConvexHull(p + 0.25)
    assert hull.volume() == pytest.approx(a**3 / (6 * math.sqrt(2)), rel=1e-12)
    np.testing.assert_allclose(hull.center, 0.25, atol=1e-12)
    np.testing.assert_allclose(hull.principal_inertia(3.0), 3.0 * a * a / 20.0, rtol=1e-9)
    assert len(hull.faces) == 4 and len(hull.edges) == 6


def test_a_random_hull_matches_a_monte_carlo_integration():
    rng = np.random.default_rng(3)
    q, R = _random_rotation(rng)
    pts = (rng.normal(size=(40, 3)) * (0.9, 0.4, 0.2)) @ R.T + (0.5, 1.0, -0.2)
    hull, mass = wb.ConvexHull(pts), 2.0
    # inside test in the points' frame, by qhull's own planes
    from scipy.spatial import ConvexHull as Qhull

    eq = Qhull(pts).equations
    lo, hi = pts.min(0), pts.max(0)
    x = rng.uniform(lo, hi, (1_000_000, 3))
    inside = np.all(x @ eq[:, :3].T + eq[:, 3] <= 0.0, axis=1)
    y = x[inside]
    assert hull.volume() == pytest.approx(np.prod(hi - lo) * inside.mean(), rel=5e-3)
    np.testing.assert_allclose(hull.center, y.mean(0), atol=3e-3)
    # the body frame: centroid at the origin, the inertia diagonal there, its moments the hull's
    Rh = rotation_matrix(hull.rotation)
    local = (y - y.mean(0)) @ Rh  # R_hᵀ (p - c)
    cov = local.T @ local / len(local)
    inertia = mass * (np.trace(cov) * np.eye(3) - cov)
    np.testing.assert_allclose(np.diag(inertia), hull.principal_inertia(mass), rtol=2e-2)
    assert np.max(np.abs(inertia - np.diag(np.diag(inertia)))) < 2e-2 * np.max(np.diag(inertia))
    # vertices: the points' hull vertices, in the body's frame
    np.testing.assert_allclose(np.asarray(hull.vertices) @ Rh.T + hull.center,
                               pts[Qhull(pts).vertices], atol=1e-12)


def test_body_pose_puts_the_points_where_they_were_meant():
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(20, 3)) * (0.5, 0.3, 0.2)
    hull = wb.ConvexHull(pts)
    q, R = _random_rotation(rng)
    t = np.array([1.0, 2.0, -3.0])
    pos, rot = hull.body_pose(t, q)
    world = wb.World(gravity=(0, 0, 0))
    body = world.create_body(hull, mass=1.0, position=pos, rotation=rot)
    world_vertices = np.asarray(hull.vertices) @ rotation_matrix(body.rotation).T + body.position
    expected = pts[[int(np.argmin(np.linalg.norm(pts - (rotation_matrix(hull.rotation) @ v + hull.center), axis=1)))
                    for v in hull.vertices]] @ R.T + t
    np.testing.assert_allclose(world_vertices, expected, atol=1e-5)
    back_p, back_q = hull.points_pose(body.position, body.rotation)
    np.testing.assert_allclose(back_p, t, atol=1e-5)
    assert abs(np.dot(back_q, q)) == pytest.approx(1.0, abs=1e-6)


def test_coplanar_triangles_merge_into_faces_and_big_faces_keep_eight_contact_vertices():
    n = 32
    ang = 2 * np.pi * np.arange(n) / n
    prism = wb.ConvexHull([(0.5 * math.cos(a), y, 0.5 * math.sin(a)) for a in ang for y in (-0.1, 0.1)])
    sizes = sorted(len(f) for f in prism.faces)
    assert sizes == [4] * n + [n, n] and len(prism.edges) == 3 * n
    for f in prism.faces:  # counter-clockwise seen from outside: the Newell normal points out
        v = np.asarray(prism.vertices)[list(f)]
        nrm = sum(np.cross(v[k], v[(k + 1) % len(v)]) for k in range(len(v)))
        assert np.dot(nrm, v.mean(0)) > 0
    # lying on a cap on the ground: four contact points of the 32-gon, inside it
    m = wb.collide(prism, (0, 0.095, 0), (0, 0, 0, 1), wb.Plane(), (0, 0, 0), (0, 0, 0, 1))
    assert len(m) == 4
    np.testing.assert_allclose(m.separations, -0.005, atol=1e-6)
    assert np.all(np.hypot(m.points_b[:, 0], m.points_b[:, 2]) <= 0.5 + 1e-6)
    spread = np.ptp(m.points_b[:, [0, 2]], axis=0)
    assert np.all(spread > 0.6)  # an inscribed polygon of the cap, not one corner


def test_bad_hulls_raise_our_errors(tmp_path, monkeypatch):
    with pytest.raises(wb.InvalidArgumentError, match="at least 4"):
        wb.ConvexHull(CORNERS[:3])
    with pytest.raises(wb.InvalidArgumentError, match="no volume"):
        wb.ConvexHull(np.c_[CORNERS[:, :2], np.zeros(8)])
    sphere = np.random.default_rng(0).normal(size=(1500, 3))
    with pytest.raises(wb.InvalidArgumentError, match="more than 1024"):
        wb.ConvexHull(sphere / np.linalg.norm(sphere, axis=1, keepdims=True))
    bad = tmp_path / "bad.obj"
    bad.write_text("this is no mesh\n")
    with pytest.raises(wb.InvalidArgumentError, match="bad.obj"):
        wb.ConvexHull.from_file(bad)
    with pytest.raises(wb.InvalidArgumentError, match="no file"):
        wb.ConvexHull.from_file(tmp_path / "missing.stl")
    monkeypatch.setitem(sys.modules, "scipy.spatial", None)  # as if scipy were not installed
    with pytest.raises(wb.MissingDependencyError, match=r"warpbody\[assets\]"):
        wb.ConvexHull(CORNERS)


def test_hulls_load_from_mesh_files(tmp_path):
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=1, radius=0.5)
    for ext in ("stl", "obj", "glb"):
        path = tmp_path / f"ball.{ext}"
        mesh.export(path)
        hull = wb.ConvexHull.from_file(path)
        assert len(hull.vertices) == len(mesh.vertices) == 42
        assert hull.volume() == pytest.approx(mesh.volume, rel=1e-6)


SHAPES = {"box": wb.Box((0.4, 0.3, 0.5)), "sphere": wb.Sphere(0.35), "capsule": wb.Capsule(0.2, 0.4),
          "cylinder": wb.Cylinder(0.3, 0.4), "cone": wb.Cone(0.35, 0.4),
          "box as a hull": wb.ConvexHull(CORNERS * (0.4, 0.3, 0.5))}  # (against box-box's exact SAT)


@pytest.mark.parametrize("other", sorted(SHAPES))
def test_a_cube_hull_collides_as_the_box_it_is(other):
    """At random poses near touching (within 5 cm either way), a hull of a box's corners and the box
    give the same deepest separation and normal against every shape."""
    rng = np.random.default_rng(7)
    h = (0.3, 0.25, 0.35)
    box, hull = wb.Box(h), wb.ConvexHull(CORNERS * h)
    shape = SHAPES[other]
    other_box = wb.Box(shape.half_extents) if isinstance(shape, wb.ConvexHull) else shape
    compared = 0
    for _ in range(60):
        qa, qb = random_quat(rng), random_quat(rng)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        pb = d * 1.5
        far = wb.collide(box, (0, 0, 0), qa, other_box, pb, qb, margin=10.0)
        # moved along the normal to a gap in [-4, 4] cm
        pb = pb - far.normal * (far.separations.min() - rng.uniform(-0.04, 0.04))
        mb = wb.collide(box, (0, 0, 0), qa, other_box, pb, qb, margin=0.05)
        mh = wb.collide(hull, (0, 0, 0), qa, shape, pb, qb, margin=0.05)
        assert len(mb) > 0 or len(mh) == 0 or mh.separations.min() > 0.049
        if len(mb) == 0:
            continue
        assert len(mh) > 0
        sb, sh = mb.separations.min(), mh.separations.min()
        # the same depth; a deep overlap with a curved shape has several local maxima of s(n), and
        # the box's pairs polish theirs with closed forms (kernels/narrowphase/pairs.py): within 2 %
        assert sh == pytest.approx(sb, abs=2e-4 + 0.02 * max(-sb, 0.0))
        # the same normal where they agree on the depth (apart, a vertex's normal can turn some
        # degrees at no cost in distance: it is compared by the separation only)
        if sb < -0.002 and abs(sh - sb) < 5e-5:
            assert np.dot(mh.normal, mb.normal) > math.cos(math.radians(2.0))
        # points on the true surface, to within the feature tolerance: a face up to FEATURE_SIN
        # off the normal is clipped, and its points are measured along the normal (apart, along a
        # normal that may turn some degrees, as above, and tens of degrees between vertices less
        # than a millimetre apart: then within the gap)
        for p, sep in zip(mh.points_a, mh.separations):
            off = abs(hull_sdf(np.asarray(hull.vertices), hull.faces, rotation_matrix(qa).T @ p))
            assert off < 1e-4 + (0.05 * abs(sep) if sep < 0 else max(0.1 * sep, min(sep, 1e-3)))
        compared += 1
    assert compared >= 40


def _die(r=0.25, bevel=0.06):
    """A cube with its corners cut off: 24 vertices, 6 octagons, 8 triangles, 36 edges."""
    pts = []
    for c in CORNERS:
        for k in range(3):
            p = c * r
            p[k] -= np.sign(c[k]) * bevel
            pts.append(p)
    return wb.ConvexHull(pts)


def test_a_thrown_die_rolls_and_comes_to_rest_on_a_face():
    die = _die()
    rng = np.random.default_rng(2)
    faces_up = set()
    for trial in range(3):
        world = wb.World()
        wb.scenes.ground(world)
        body = world.create_body(die, mass=0.03, position=(0.0, 0.6, 0.0), rotation=random_quat(rng),
                                 linear_velocity=(2.0, 0.0, 0.5), angular_velocity=rng.normal(size=3) * 15.0)
        travelled = 0.0
        for _ in range(360):
            x0 = body.position.copy()
            world.step(DT)
            travelled += np.linalg.norm((body.position - x0)[[0, 2]])
        assert travelled > 0.3  # it rolled, not just dropped
        assert body.activation_state == wb.ISLAND_SLEEPING
        R = rotation_matrix(body.rotation)
        axis_up = R.T @ (0, 1, 0)  # the world's up in the die's frame: along a face's axis
        k = int(np.argmax(np.abs(axis_up)))
        assert abs(axis_up[k]) > math.cos(math.radians(1.0))
        assert body.position[1] == pytest.approx(0.25, abs=1e-3)  # resting on that face
        faces_up.add((k, int(np.sign(axis_up[k]))))
    assert len(faces_up) >= 2  # not always the same face


@pytest.mark.parametrize("mu,slides", [(0.6, False), (0.1, True)])
def test_a_hull_on_a_ten_degree_slope_sticks_or_slides_at_the_coulomb_rate(mu, slides):
    theta = math.radians(10.0)
    world = wb.World(sleeping=False)
    q = (0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2))  # the ramp's surface tilted about z
    R = rotation_matrix(q)
    world.create_body(wb.Box((4.0, 0.5, 2.0)), mass=0.0, rotation=q, friction=mu)
    block = wb.ConvexHull(CORNERS * (0.2, 0.1, 0.2))
    start = R @ (0.0, 0.5 + 0.1, 0.0)
    body = world.create_body(block, mass=1.0, position=start, rotation=q, friction=mu)
    for _ in range(30):
        world.step(DT)
    x0, t0 = body.position.copy(), 0.5
    for _ in range(60):
        world.step(DT)
    down = R @ (-1.0, 0.0, 0.0)  # down the slope
    moved = np.dot(body.position - x0, down)
    if not slides:
        assert abs(moved) < 1e-3
        return
    a = 9.81 * (math.sin(theta) - mu * math.cos(theta))
    # from rest at t = 0: s(t) = a t² / 2, so from t0 to t0 + 1 it covers a (t0 + 1/2)
    assert moved == pytest.approx(a * (t0 + 0.5), rel=0.05)
    assert abs(np.dot(body.position - start, R @ (0, 1, 0))) < 2e-3  # on the surface throughout


def test_a_pile_of_random_hulls_settles_without_sinking():
    rng = np.random.default_rng(9)
    world = wb.World()
    wb.scenes.ground(world)
    hulls = [wb.ConvexHull(rng.normal(size=(16, 3)) * rng.uniform(0.1, 0.2, 3)) for _ in range(6)]
    bodies = []
    for i in range(24):
        bodies.append(world.create_body(hulls[i % 6], mass=1.0, position=(rng.uniform(-0.4, 0.4), 0.4 + 0.35 * i,
                                                                          rng.uniform(-0.4, 0.4)),
                                        rotation=random_quat(rng)))
    for _ in range(480):
        world.step(DT)
    speeds = np.array([np.linalg.norm(b.linear_velocity) for b in bodies])
    assert np.all(speeds < 0.05)
    for b in bodies:  # no vertex below the ground by more than the solver's slop
        v = np.asarray(b.shape.vertices) @ rotation_matrix(b.rotation).T + b.position
        assert v[:, 1].min() > -0.01
    contacts = world.contacts()
    assert np.all(contacts.separation > -0.02)


def test_a_hull_world_replays_bit_for_bit_from_a_snapshot_file(tmp_path):
    rng = np.random.default_rng(1)
    world = wb.World()
    wb.scenes.ground(world)
    hull = _die()
    other = wb.ConvexHull(rng.normal(size=(12, 3)) * 0.2)
    heavy_foot = wb.ConvexHull(CORNERS * (0.1, 0.3, 0.1), center_of_mass=(0.0, -0.2, 0.02))
    for i in range(4):
        world.create_body(hull if i % 2 else other, mass=1.0, position=(0.3 * i, 0.5 + 0.4 * i, 0.0),
                          rotation=random_quat(rng))
    world.create_body(heavy_foot, mass=1.0, position=(-1.0, 0.6, 0.0), rotation=random_quat(rng))
    for _ in range(20):
        world.step(DT)
    path = str(tmp_path / "hulls.npz")
    world.save(path)
    for _ in range(40):
        world.step(DT)
    loaded = wb.load_world(path)
    for _ in range(40):
        loaded.step(DT)
    shapes = [b.shape for b in loaded.bodies][1:]
    assert all(isinstance(s, wb.ConvexHull) for s in shapes) and shapes[1] is shapes[3]
    np.testing.assert_array_equal(shapes[4].center_of_mass, heavy_foot.center_of_mass)
    np.testing.assert_array_equal(loaded.get_positions(), world.get_positions())
    np.testing.assert_array_equal(loaded.get_rotations(), world.get_rotations())
    # in memory, after another hull came: the rows stay valid
    snap = world.save_state()
    world.create_body(wb.ConvexHull(CORNERS * 0.1), mass=1.0, position=(3.0, 1.0, 0.0))
    world.restore_state(snap)
    a = world.get_positions()
    for _ in range(10):
        world.step(DT)
        loaded.step(DT)
    np.testing.assert_array_equal(loaded.get_positions(), world.get_positions())
    assert not np.array_equal(a, world.get_positions())


def test_a_hull_is_drawn_and_rendered():
    world = wb.World(gravity=(0.0, 0.0, 0.0))
    hull = _die()
    q = np.array([0.3, -0.2, 0.1, 0.9])
    q /= np.linalg.norm(q)
    body = world.create_body(hull, mass=1.0, position=(0.5, 1.0, -0.3), rotation=q, color=(1.0, 0.0, 1.0))
    world_v = np.asarray(hull.vertices) @ rotation_matrix(q).T + body.position
    s, e, _ = world.debug_lines(wb.DBG_DRAW_WIREFRAME)
    assert len(s) == len(hull.edges) == 36
    for p in np.concatenate([s, e]):
        assert np.min(np.linalg.norm(world_v - p, axis=1)) < 1e-5
    s, e, _ = world.debug_lines(wb.DBG_DRAW_NORMALS)
    assert len(s) == len(hull.faces) == 14
    assert np.allclose(np.linalg.norm(e - s, axis=1), np.linalg.norm(e - s, axis=1)[0])
    assert np.all(np.einsum("ij,ij->i", e - s, s - body.position) > 0)  # outward
    lo, hi = (lambda a, b: (np.minimum(a, b).min(0), np.maximum(a, b).max(0)))(*world.debug_lines(wb.DBG_DRAW_AABB)[:2])
    assert np.all(world_v.min(0) >= lo - 1e-5) and np.all(world_v.max(0) <= hi + 1e-5)
    cam = wb.Camera(position=(0.5, 1.5, 4.0), target=(0.5, 1.0, -0.3), width=96, height=72)
    img = np.asarray(wb.render(world, cam))[..., :3]
    magenta = (img[..., 0] > 150) & (img[..., 1] < 90) & (img[..., 2] > 150)
    x, y_px = cam.project(body.position)
    assert magenta[int(y_px), int(x)] and 40 < magenta.sum() < 0.5 * magenta.size
    hit = world.ray_test((0.5, 3.0, -0.3), (0.5, -1.0, -0.3))
    assert hit.body == body
    assert hull_sdf(np.asarray(hull.vertices), hull.faces, rotation_matrix(q).T @ (hit.point - body.position)) \
        == pytest.approx(0.0, abs=1e-5)


def test_hulls_go_through_usd_both_ways(tmp_path):
    rng = np.random.default_rng(6)
    world = wb.World()
    wb.scenes.ground(world)
    hull = wb.ConvexHull(rng.normal(size=(20, 3)) * (0.3, 0.2, 0.15))
    bodies = [world.create_body(hull, mass=1.5, position=(0.6 * i, 0.5 + 0.3 * i, 0.0), rotation=random_quat(rng),
                                color=(0.2, 0.7, 0.3)) for i in range(3)]
    fixed = world.create_body(_die(), mass=0.0, position=(-1.0, 0.25, 0.0))
    for _ in range(150):  # at rest on the ground
        world.step(DT)
    path = str(tmp_path / "hulls.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    stage = Usd.Stage.Open(path)
    prim = stage.GetPrimAtPath(rec.geometry_path(bodies[0]))
    assert prim.IsA(UsdGeom.Mesh)
    assert UsdPhysics.MeshCollisionAPI(prim).GetApproximationAttr().Get() == "convexHull"
    loaded, got = wb.load_usd(path)
    for b in bodies:
        g = got[rec.body_path(b)]
        assert isinstance(g.shape, wb.ConvexHull) and g.mass == pytest.approx(1.5)
        assert g.shape.volume() == pytest.approx(hull.volume(), rel=1e-5)
        np.testing.assert_allclose(g.position, b.position, atol=1e-5)
        assert abs(np.dot(g.rotation, b.rotation)) == pytest.approx(1.0, abs=1e-6)
    assert isinstance(got[rec.geometry_path(fixed)].shape, wb.ConvexHull)
    for _ in range(60):  # and they simulate alike: resting where they rest
        world.step(DT)
        loaded.step(DT)
    for b in bodies:
        np.testing.assert_allclose(got[rec.body_path(b)].position, b.position, atol=1e-3)


def _foreign_stage(tmp_path, approximation, dynamic=True, faces="box"):
    """A z-up centimetre stage with a scaled, rotated, offset mesh rigid body over a ground cube."""
    st = Usd.Stage.CreateNew(str(tmp_path / f"mesh_{approximation}.usda"))
    UsdGeom.SetStageUpAxis(st, "Z")
    UsdGeom.SetStageMetersPerUnit(st, 0.01)
    UsdPhysics.SetStageKilogramsPerUnit(st, 1.0)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/World").GetPrim())
    UsdPhysics.Scene.Define(st, "/World/scene")
    ground = UsdGeom.Cube.Define(st, "/World/ground")
    ground.CreateSizeAttr(400.0)
    ground.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, -200.0))
    UsdPhysics.CollisionAPI.Apply(ground.GetPrim())
    body = UsdGeom.Xform.Define(st, "/World/body")
    body.AddTranslateOp().Set(Gf.Vec3d(10.0, 20.0, 50.0))
    body.AddRotateXYZOp().Set(Gf.Vec3f(20.0, -30.0, 40.0))
    if dynamic:
        UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
        UsdPhysics.MassAPI.Apply(body.GetPrim()).CreateMassAttr(1.0)
    mesh = UsdGeom.Mesh.Define(st, "/World/body/mesh")
    pts = CORNERS * 10.0 + (5.0, 0.0, 0.0)  # a 20 cm cube, offset 5 cm in the body's frame ...
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in pts.tolist()])
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    mesh.CreateFaceVertexCountsAttr([4] * 6)
    mesh.CreateFaceVertexIndicesAttr([i for f in quads for i in f])
    mesh.AddScaleOp().Set(Gf.Vec3f(1.0, 2.0, 0.5))  # ... and scaled to 20 x 40 x 10 cm, non-uniformly
    UsdPhysics.CollisionAPI.Apply(mesh.GetPrim())
    if approximation is not None:
        UsdPhysics.MeshCollisionAPI.Apply(mesh.GetPrim()).CreateApproximationAttr(approximation)
    st.Save()
    xf = np.array(UsdGeom.Xformable(mesh.GetPrim()).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    world_pts = np.c_[pts, np.ones(8)] @ xf  # USD's row vectors
    world_pts = world_pts[:, :3] * 0.01
    return st.GetRootLayer().realPath, world_pts[:, [0, 2, 1]] * (1, 1, -1)  # z-up → warpbody's y-up


def test_a_mesh_authored_by_others_loads_as_its_hull_where_it_is(tmp_path):
    path, expected = _foreign_stage(tmp_path, "convexHull")
    world, bodies = wb.load_usd(path)
    body = bodies["/World/body"]
    hull = body.shape
    assert isinstance(hull, wb.ConvexHull)
    assert hull.volume() == pytest.approx(0.2 * 0.4 * 0.1, rel=1e-5)  # the scale is exact on points
    got = np.asarray(hull.vertices) @ rotation_matrix(body.rotation).T + body.position
    for p in expected:  # every authored corner is a vertex of the body where the stage puts it
        assert np.min(np.linalg.norm(got - p, axis=1)) < 1e-5
    for _ in range(180):
        world.step(DT)
    assert body.position[1] == pytest.approx(0.05, abs=2e-3)  # on its 40 x 20 cm face: centre 5 cm up


@pytest.mark.parametrize("approximation,shape,warns", [
    ("boundingCube", wb.Box, False), ("boundingSphere", wb.Sphere, False),
    ("convexDecomposition", wb.Compound, False), ("none", wb.ConvexHull, True),
    ("meshSimplification", wb.ConvexHull, True), (None, wb.ConvexHull, True)])
def test_mesh_approximations_load_as_documented(tmp_path, approximation, shape, warns, recwarn):
    path, expected = _foreign_stage(tmp_path, approximation)
    world, bodies = wb.load_usd(path)
    body = bodies["/World/body"]
    assert isinstance(body.shape, shape)
    said = [str(w.message) for w in recwarn if issubclass(w.category, wb.WarpbodyWarning)]
    assert bool([m for m in said if "physics:approximation" in m and "/World/body/mesh" in m]) == warns
    if shape is wb.Box:  # the box around the points, in the mesh's axes: 20 x 40 x 10 cm
        np.testing.assert_allclose(sorted(body.shape.half_extents), [0.05, 0.1, 0.2], rtol=1e-5)
        np.testing.assert_allclose(body.position, expected.mean(0), atol=1e-5)
    if shape is wb.Sphere:
        np.testing.assert_allclose(body.position, expected.mean(0), atol=1e-5)
        assert body.shape.radius == pytest.approx(0.5 * math.sqrt(0.2**2 + 0.4**2 + 0.1**2), rel=1e-5)


def test_a_static_mesh_is_a_triangle_mesh_where_the_stage_puts_it(tmp_path):
    """A static mesh with approximation "none" (scaled non-uniformly, turned, offset, z up, in cm)
    loads as a wb.TriangleMesh of its quads as fans, every corner where the stage puts it; with
    "convexHull" it is a static hull."""
    path, expected = _foreign_stage(tmp_path, "none", dynamic=False)
    world, bodies = wb.load_usd(path)
    body = bodies["/World/body/mesh"]
    assert isinstance(body.shape, wb.TriangleMesh) and len(body.shape.triangles) == 12 and body.mass == 0.0
    got = np.asarray(body.shape.vertices) @ rotation_matrix(body.rotation).T + body.position
    np.testing.assert_allclose(got, expected, atol=1e-5)
    path, _ = _foreign_stage(tmp_path, "convexHull", dynamic=False)
    world, bodies = wb.load_usd(path)  # as a hull, it loads: a static hull
    assert isinstance(bodies["/World/body/mesh"].shape, wb.ConvexHull) and bodies["/World/body/mesh"].mass == 0.0


def test_a_centre_of_mass_off_the_centroid_moves_the_origin_and_the_inertia():
    h = np.array([0.1, 0.5, 0.1])
    com = np.array([0.02, -0.4, 0.0])
    hull = wb.ConvexHull(CORNERS * h, center_of_mass=com)
    np.testing.assert_allclose(hull.center, com, atol=1e-12)
    np.testing.assert_allclose(hull.centroid, 0.0, atol=1e-12)
    box = np.diag(wb.Box(h).principal_inertia(2.0))
    shifted = box + 2.0 * (com @ com * np.eye(3) - np.outer(com, com))  # the parallel-axis theorem
    R = rotation_matrix(hull.rotation)
    np.testing.assert_allclose(R @ np.diag(hull.principal_inertia(2.0)) @ R.T, shifted, atol=1e-12)
    # the vertices are the corners, relative to the centre of mass, on the shifted tensor's axes
    got = np.asarray(hull.vertices) @ R.T + com
    for c in CORNERS * h:
        assert np.min(np.linalg.norm(got - c, axis=1)) < 1e-12
    assert hull.volume() == pytest.approx(8 * np.prod(h))


def _tilted_block(center_of_mass, angle):
    """A 0.2 x 1.0 x 0.2 m block on the ground, tipped by ``angle`` about its bottom edge at +x, at rest;
    returns the world and the block."""
    world = wb.World(sleeping=False)
    wb.scenes.ground(world)
    h = np.array([0.1, 0.5, 0.1])
    hull = wb.ConvexHull(CORNERS * h, center_of_mass=center_of_mass)
    q = np.array([0.0, 0.0, -math.sin(angle / 2), math.cos(angle / 2)])  # towards +x
    edge = np.array([0.1, -0.5, 0.0])  # in the block's frame (points' coordinates)
    frame_pos = -rotation_matrix(q) @ edge  # the edge on the ground at the origin
    pos, rot = hull.body_pose(frame_pos + (0, 1e-3, 0), q)
    return world, world.create_body(hull, mass=1.0, position=pos, rotation=rot)


@pytest.mark.parametrize("com,falls", [(None, True), ((0.0, -0.4, 0.0), False)])
def test_a_bottom_heavy_block_rights_itself_where_a_uniform_one_falls(com, falls):
    """Tipped 30 degrees onto an edge: the uniform block's centre (0.5 m up) is beyond the edge
    (it tips past atan(0.1 / 0.5) = 11 degrees) and it falls; with its centre of mass 0.1 m above
    the base the tipping angle is 45 degrees and it rights itself."""
    world, block = _tilted_block(com, math.radians(30.0))
    most = 0.0
    for _ in range(540):  # it rocks on its base for seconds (little damping) before it stands
        world.step(DT)
        most = max(most, math.degrees(math.acos(min(1.0, rotation_matrix(block.rotation)[1, 1]))))
    up = rotation_matrix(block.rotation)[:, 1]
    if falls:
        assert up[1] < math.cos(math.radians(60.0))  # lying on its side
    else:
        assert most <= 30.5 and up[1] > math.cos(math.radians(1.0))  # never tipped further; standing
        assert block.position[1] == pytest.approx(0.1, abs=2e-3)  # its centre of mass 0.1 m up


def test_a_box_centre_of_mass_authored_in_usd_is_honoured_and_goes_back_out(tmp_path):
    """A foreign cube rigid body (2 x 10 x 2 dm) with MassAPI centerOfMass 0.4 m below its middle,
    tipped 30 degrees: it loads as the hull of its corners with its origin at that point, and rights
    itself; the recorder writes it back (the body frame's origin is the centre of mass: centerOfMass
    0) and it loads again with the same pose and inertia."""
    st = Usd.Stage.CreateNew(str(tmp_path / "com.usda"))
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/World").GetPrim())
    UsdPhysics.Scene.Define(st, "/World/scene")
    ground = UsdGeom.Cube.Define(st, "/World/ground")
    ground.CreateSizeAttr(20.0)
    ground.AddTranslateOp().Set(Gf.Vec3d(0.0, -10.0, 0.0))
    UsdPhysics.CollisionAPI.Apply(ground.GetPrim())
    cube = UsdGeom.Cube.Define(st, "/World/block")
    cube.CreateSizeAttr(2.0)
    angle = math.radians(30.0)
    edge = np.array([0.1, -0.5, 0.0])
    q = np.array([0.0, 0.0, -math.sin(angle / 2), math.cos(angle / 2)])
    cube.AddTranslateOp().Set(Gf.Vec3d(*(-rotation_matrix(q) @ edge + (0, 1e-3, 0)).tolist()))
    cube.AddRotateZOp().Set(-30.0)
    cube.AddScaleOp().Set(Gf.Vec3f(0.1, 0.5, 0.1))
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    UsdPhysics.RigidBodyAPI.Apply(cube.GetPrim())
    mass = UsdPhysics.MassAPI.Apply(cube.GetPrim())
    mass.CreateMassAttr(1.0)
    mass.CreateCenterOfMassAttr(Gf.Vec3f(0.0, -0.8, 0.0))  # in the cube's own (unscaled) units
    st.Save()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", wb.WarpbodyWarning)  # honoured: nothing to warn about
        world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    block = bodies["/World/block"]
    assert isinstance(block.shape, wb.ConvexHull)
    np.testing.assert_allclose(block.shape.center, (0.0, -0.4, 0.0), atol=1e-6)  # scaled with the prim
    for _ in range(540):
        world.step(DT)
    assert rotation_matrix(block.rotation)[1, 1] > math.cos(math.radians(1.0))
    assert block.position[1] == pytest.approx(0.1, abs=2e-3)
    path = str(tmp_path / "again.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    again, got = wb.load_usd(path)
    b2 = got[rec.body_path(block)]
    np.testing.assert_allclose(b2.position, block.position, atol=1e-5)
    np.testing.assert_allclose(b2.inertia, block.inertia, rtol=1e-4)


def test_faces_are_convex_and_their_planes_hold_the_hull_for_nearly_coplanar_points():
    """A point 1e-10 m over a face's middle is a qhull vertex, not a face corner; a rotated prism's
    float32 points merge into its true faces; every face plane holds every vertex, and the
    centroid lies inside every one (the packed planes feed rays and the resting contacts)."""
    from scipy.spatial.transform import Rotation

    from warpbody.hulls import pack

    bump = wb.ConvexHull(np.vstack([CORNERS, [(0.3, 0.2, 1.0 + 1e-10)]]))
    R = Rotation.random(random_state=6).as_matrix()
    cube = wb.ConvexHull((np.vstack([CORNERS, np.eye(3), -np.eye(3)]) @ R.T).astype(np.float32))
    ang = 2 * np.pi * np.arange(24) / 24
    prism = wb.ConvexHull((np.array([(0.5 * np.cos(t), y, 0.5 * np.sin(t)) for t in ang for y in (-0.1, 0.1)])
                           @ R.T).astype(np.float32))
    for hull, faces in ((bump, [4] * 6), (cube, [4] * 6), (prism, [4] * 24 + [24, 24])):
        assert sorted(len(f) for f in hull.faces) == faces
        planes = pack([hull], "cpu").face_plane.numpy().astype(np.float64)
        v = np.asarray(hull.vertices)
        assert np.all(v @ planes[:, :3].T - planes[:, 3] <= 1e-6)  # every vertex on or inside
        assert np.all(planes[:, 3] > 0.05)  # the centroid (the origin) well inside every plane
        assert len({tuple(np.round(p, 5)) for p in planes}) == len(planes)  # no face has another's plane


def test_a_snapshot_file_from_before_hulls_loads_its_planes_as_planes(tmp_path):
    """Version 1 files (planes were shape type 5, now a hull's) load with their planes; a file whose
    slot types disagree with its shapes is refused."""
    import json

    from reference import snapshot_checksum as checksum

    world = wb.World()
    world.create_body(wb.Plane(), mass=0.0)
    box = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0.0, 2.0, 0.0))
    path = str(tmp_path / "new.npz")
    world.save(path)
    with np.load(path) as z:
        entries = {k: z[k] for k in z.files}
    old = dict(entries)
    old["header"] = np.frombuffer(json.dumps({"format": "warpbody-snapshot", "version": 1}).encode(), np.uint8)
    st = old["a/bodies/shape_type"]
    old["a/bodies/shape_type"] = np.where(st == 6, 5, st).astype(st.dtype)
    for name in ("h/bodies/hull_index", "h/bodies/compound_index", "a/contacts/pair_children",
                 "a/contacts/prev_pair_children"):  # none of them was in a version 1 file
        del old[name]
    old["checksum"] = checksum(old)
    np.savez(str(tmp_path / "old.npz"), **old)
    loaded = wb.load_world(str(tmp_path / "old.npz"))
    for _ in range(90):
        loaded.step(DT)
        world.step(DT)
    np.testing.assert_array_equal(loaded.get_positions(), world.get_positions())
    assert box.position[1] == pytest.approx(0.5, abs=0.01)  # on the plane, in both
    bad = dict(entries)
    st = bad["a/bodies/shape_type"]
    bad["a/bodies/shape_type"] = np.where(st == 6, 5, st).astype(st.dtype)  # a plane typed as a hull
    bad["checksum"] = checksum(bad)
    np.savez(str(tmp_path / "bad.npz"), **bad)
    with pytest.raises(wb.InvalidArgumentError, match="shape type"):
        wb.load_world(str(tmp_path / "bad.npz"))


def test_hulls_registered_one_at_a_time_pack_as_all_at_once():
    """The world's hull rows grow by appending (create_body after create_body); they must be the
    rows a single pack of the same hulls gives, and a repeated hull gets no second row."""
    from warpbody.hulls import pack

    rng = np.random.default_rng(12)
    hulls = [wb.ConvexHull(rng.normal(size=(8 + 3 * k, 3)) * 0.2) for k in range(5)] + [_die()]
    world = wb.World()
    for k, h in enumerate(hulls + hulls[:2]):
        world.create_body(h, mass=1.0, position=(float(k), 1.0, 0.0))
    library = world.bodies_storage.hulls
    assert library.hulls == hulls
    grown, whole = library.arrays, pack(hulls, "cpu")
    for name in ("span", "edge_span", "vertex", "face_plane", "face_size", "face_vertex", "edge"):
        np.testing.assert_array_equal(getattr(grown, name).numpy(), getattr(whole, name).numpy(), err_msg=name)


def test_slivers_and_far_float32_points_still_make_clean_faces():
    """A cube with an edge bevelled by 1e-7 m (a face narrower than the tolerance) has no
    two-corner face and no NaN plane; a rotated cube's float32 points 20 m from the origin merge
    into its six faces."""
    from scipy.spatial.transform import Rotation

    from warpbody.hulls import pack

    keep = ~((CORNERS[:, 0] == 1) & (CORNERS[:, 1] == 1))
    bevel = np.vstack([CORNERS[keep], [(1, 1 - 1e-7, -1), (1, 1 - 1e-7, 1), (1 - 1e-7, 1, -1), (1 - 1e-7, 1, 1)]])
    hull = wb.ConvexHull(bevel)
    assert min(len(f) for f in hull.faces) >= 3
    assert np.all(np.isfinite(pack([hull], "cpu").face_plane.numpy()))
    for k in range(10):
        R = Rotation.random(random_state=k).as_matrix()
        assert len(wb.ConvexHull(((CORNERS * 0.3) @ R.T + 20.0).astype(np.float32)).faces) == 6


def _com_stage(tmp_path, name, approximation=None, child_offset=0.0):
    """A y-up metre stage: a rigid body Xform at (0, 2, 0) whose collider is a child (a cube or a
    mesh of points x in [1, 2]) and whose MassAPI centerOfMass is (0.1, 0, 0) in the body's frame."""
    st = Usd.Stage.CreateNew(str(tmp_path / f"{name}.usda"))
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/World").GetPrim())
    UsdPhysics.Scene.Define(st, "/World/scene")
    body = UsdGeom.Xform.Define(st, "/World/body")
    body.AddTranslateOp().Set(Gf.Vec3d(0.0, 2.0, 0.0))
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    mass = UsdPhysics.MassAPI.Apply(body.GetPrim())
    mass.CreateMassAttr(1.0)
    mass.CreateCenterOfMassAttr(Gf.Vec3f(0.1, 0.0, 0.0))
    if approximation is None:
        geom = UsdGeom.Cube.Define(st, "/World/body/geom")
        geom.CreateSizeAttr(0.2)
        geom.AddTranslateOp().Set(Gf.Vec3d(child_offset, 0.0, 0.0))
    else:
        geom = UsdGeom.Mesh.Define(st, "/World/body/geom")
        pts = CORNERS * 0.5 + (1.5, 0.0, 0.0)
        geom.CreatePointsAttr([Gf.Vec3f(*p) for p in pts.tolist()])
        quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
        geom.CreateFaceVertexCountsAttr([4] * 6)
        geom.CreateFaceVertexIndicesAttr([i for f in quads for i in f])
        UsdPhysics.MeshCollisionAPI.Apply(geom.GetPrim()).CreateApproximationAttr(approximation)
    UsdPhysics.CollisionAPI.Apply(geom.GetPrim())
    st.Save()
    return st.GetRootLayer().realPath


@pytest.mark.parametrize("case", ["boundingCube", "offset cube", "convexHull"])
def test_an_authored_centre_of_mass_is_in_the_body_frame_whatever_the_collider(tmp_path, case):
    """The centre of mass is authored in the body prim's frame: the body's origin lands there
    (0.1 m along x from the body prim), and the collider stays where the stage puts it (a
    boundingCube around x in [1, 2], a cube child offset by 1.5 m)."""
    approximation = {"boundingCube": "boundingCube", "offset cube": None, "convexHull": "convexHull"}[case]
    path = _com_stage(tmp_path, case.replace(" ", "_"), approximation, child_offset=1.5 if case == "offset cube" else 0.0)
    world, bodies = wb.load_usd(path)
    body = bodies["/World/body"]
    np.testing.assert_allclose(body.position, (0.1, 2.0, 0.0), atol=1e-6)
    v = np.asarray(body.shape.vertices) @ rotation_matrix(body.rotation).T + body.position
    lo, hi = v.min(0), v.max(0)
    if case == "offset cube":
        np.testing.assert_allclose(lo, (1.4, 1.9, -0.1), atol=1e-6)
        np.testing.assert_allclose(hi, (1.6, 2.1, 0.1), atol=1e-6)
    else:
        np.testing.assert_allclose(lo, (1.0, 1.5, -0.5), atol=1e-6)
        np.testing.assert_allclose(hi, (2.0, 2.5, 0.5), atol=1e-6)
