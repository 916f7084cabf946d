"""wb.TriangleMesh: static level geometry. Sliding and sticking on a 10° mesh ramp at the Coulomb
rate, bodies of every kind resting on a bumpy height field, either side of a triangle solid,
contacts against the exact point-triangle distance, rays against a Möller–Trumbore reference,
images and debug lines, snapshots, USD both ways (a static mesh authored by others loads as one),
and the errors."""

import math

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdPhysics

import warpbody as wb
from reference import random_quat, rotation_matrix

DT = 1.0 / 60.0


def ramp(theta, half_length=4.0, half_width=2.0):
    """Two triangles of a plane through the origin tilted by theta about z (down towards +x)."""
    c, s = math.cos(theta), math.sin(theta)
    v = [(-half_length * c, half_length * s, -half_width), (half_length * c, -half_length * s, -half_width),
         (half_length * c, -half_length * s, half_width), (-half_length * c, half_length * s, half_width)]
    return wb.TriangleMesh(v, [(0, 1, 2), (0, 2, 3)])


def height_field(n=10, half=3.0, relief=0.25, seed=0):
    """(mesh, height(x, z)): a grid of n × n cells of random heights, each cell two triangles."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(-half, half, n + 1)
    h = rng.uniform(-relief, relief, (n + 1, n + 1))
    v = np.array([(x, h[i, j], z) for i, x in enumerate(xs) for j, z in enumerate(xs)])
    tris = []
    for i in range(n):
        for j in range(n):
            a, b, c, d = i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1
            tris += [(a, b, c), (a, c, d)]
    tris = np.array(tris)

    def height(x, z):  # the surface over (x, z): the triangle of its cell, barycentric
        out = np.empty(np.shape(x))
        for k, (px, pz) in enumerate(zip(np.ravel(x), np.ravel(z))):
            best = -np.inf
            for t in tris:
                p = v[t]
                m = np.array([[p[1, 0] - p[0, 0], p[2, 0] - p[0, 0]], [p[1, 2] - p[0, 2], p[2, 2] - p[0, 2]]])
                uv = np.linalg.solve(m, [px - p[0, 0], pz - p[0, 2]])
                if uv.min() >= -1e-9 and uv.sum() <= 1 + 1e-9:
                    best = p[0, 1] + uv[0] * (p[1, 1] - p[0, 1]) + uv[1] * (p[2, 1] - p[0, 1])
                    break
            out.flat[k] = best
        return out

    return wb.TriangleMesh(v, tris), height


@pytest.mark.parametrize("mu, slides", [(0.6, False), (0.1, True)])
def test_a_box_on_a_ten_degree_mesh_slope_sticks_or_slides_at_the_coulomb_rate(mu, slides):
    theta = math.radians(10.0)
    world = wb.World(sleeping=False)
    mesh = ramp(theta)
    world.create_body(mesh, mass=0.0, position=mesh.body_pose()[0], friction=mu)
    q = (0.0, 0.0, -math.sin(theta / 2), math.cos(theta / 2))
    R = rotation_matrix(q)
    start = R @ (-0.9, 0.1, 0.0)  # on the upper triangle, sliding over the diagonal (x = 2 z) in the run
    body = world.create_body(wb.Box((0.2, 0.1, 0.2)), mass=1.0, position=start, rotation=q, friction=mu)
    for _ in range(30):
        world.step(DT)
    x0, t0 = body.position.copy(), 0.5
    for _ in range(60):
        world.step(DT)
    down = R @ (1.0, 0.0, 0.0)
    moved = np.dot(body.position - x0, down)
    assert abs(np.dot(body.position, R @ (0, 1, 0)) - 0.1) < 2e-3  # on the surface throughout
    if not slides:
        assert abs(moved) < 1e-3
        return
    a = 9.81 * (math.sin(theta) - mu * math.cos(theta))
    assert moved == pytest.approx(a * (t0 + 0.5), rel=0.05)


def test_bodies_of_every_kind_come_to_rest_on_a_bumpy_height_field():
    mesh, height = height_field()
    world = wb.World()
    ground = world.create_body(mesh, mass=0.0, position=mesh.body_pose()[0])
    rng = np.random.default_rng(3)
    kinds = [wb.Box((0.15, 0.1, 0.2)), wb.Sphere(0.15), wb.Capsule(0.08, 0.15), wb.Cylinder(0.12, 0.1), wb.Cone(0.15, 0.1),
             wb.ConvexHull(rng.normal(size=(12, 3)) * 0.12),
             wb.Compound([(wb.Box((0.2, 0.04, 0.04)), wb.Transform()), (wb.Box((0.04, 0.15, 0.04)), wb.Transform())])]
    bodies = [world.create_body(kinds[k % len(kinds)], mass=1.0, position=(rng.uniform(-2, 2), 1.0 + 0.3 * k,
                                                                           rng.uniform(-2, 2)),
                                rotation=random_quat(rng)) for k in range(21)]
    for _ in range(400):
        world.step(DT)
    for b in bodies:
        if isinstance(b.shape, (wb.Sphere, wb.Capsule, wb.Cylinder)):
            continue  # round ones may roll on (no rolling friction): above the ground is checked below
        assert np.linalg.norm(b.linear_velocity) < 0.05, type(b.shape).__name__
    for b in bodies:
        if isinstance(b.shape, (wb.Sphere, wb.Capsule, wb.Cylinder)) and max(abs(b.position[0]), abs(b.position[2])) > 3:
            continue  # rolled off the edge (the field has no walls; with seeds 4, 5, 7 and 8 a ball or a capsule does)
        assert abs(b.position[0]) < 3 and abs(b.position[2]) < 3
        assert b.position[1] > height(b.position[0], b.position[2])  # not through it
    con = world.contacts()
    on_ground = (con.body_a == ground.index) | (con.body_b == ground.index)
    assert on_ground.sum() >= 10 and con.separation[on_ground].min() > -5e-3


def test_either_side_of_a_triangle_is_solid():
    """Gravity up: a box pushed against the underside of a horizontal mesh rests under it."""
    world = wb.World(gravity=(0.0, 9.81, 0.0))
    mesh = wb.TriangleMesh([(-2, 1, -2), (2, 1, -2), (2, 1, 2), (-2, 1, 2)], [(0, 1, 2), (0, 2, 3)])
    world.create_body(mesh, mass=0.0, position=mesh.body_pose()[0])
    box = world.create_body(wb.Box((0.2, 0.2, 0.2)), mass=1.0, position=(0.3, 0.5, -0.4))
    for _ in range(120):
        world.step(DT)
    assert box.position[1] == pytest.approx(0.8, abs=1.5e-3)
    assert np.linalg.norm(box.linear_velocity) < 0.02


def _closest_on_triangle(p, a, b, c):
    """The point of triangle abc nearest p (Ericson's regions), float64."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab @ ap, ac @ ap
    if d1 <= 0 and d2 <= 0:
        return a
    bp = p - b
    d3, d4 = ab @ bp, ac @ bp
    if d3 >= 0 and d4 <= d3:
        return b
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        return a + ab * (d1 / (d1 - d3))
    cp = p - c
    d5, d6 = ab @ cp, ac @ cp
    if d6 >= 0 and d5 <= d6:
        return c
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        return a + ac * (d2 / (d2 - d6))
    va = d3 * d6 - d5 * d4
    if va <= 0 and d4 - d3 >= 0 and d5 - d6 >= 0:
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
    denom = 1.0 / (va + vb + vc)
    return a + ab * (vb * denom) + ac * (vc * denom)


def test_a_sphere_touches_each_triangle_at_its_exact_distance():
    """Spheres over a bumpy mesh at random points (inside faces, near edges and corners), within the
    margin: each triangle pair's separation is the exact point-triangle distance minus the radius,
    its normal along the closest direction."""
    mesh, _ = height_field(n=4, half=1.0, relief=0.2, seed=5)
    rng = np.random.default_rng(8)
    world = wb.World(gravity=(0, 0, 0), sleeping=False)
    where, turn = np.array([0.3, 0.5, -0.2]), (math.sin(0.4), 0.0, 0.0, math.cos(0.4))  # 46° about x
    g = world.create_body(mesh, mass=0.0, position=mesh.body_pose(where, turn)[0], rotation=turn)
    R = rotation_matrix(turn)
    tris = np.asarray(mesh.triangles)
    up = R @ (0.0, 1.0, 0.0)
    centres = []
    for _ in range(12):  # over the mesh's own x-z grid, up its own y
        x, z = rng.uniform(-0.8, 0.8, 2)
        k = int(np.argmin(np.linalg.norm(np.asarray(mesh.points)[:, [0, 2]] - (x, z), axis=1)))
        local = np.array([x, np.asarray(mesh.points)[k, 1], z])
        centres.append(where + R @ local + up * (0.2 + rng.uniform(0.0, 0.1)))
    verts = np.asarray(mesh.points) @ R.T + where
    balls = [world.create_body(wb.Sphere(0.2), mass=1.0, position=c) for c in centres]
    world.step(DT)
    con = world.contacts()
    checked = 0
    for b, c in zip(balls, centres):
        mine = (con.body_a == b.index) & (con.body_b == g.index)
        c = np.asarray(c)
        dist = []
        for t in tris:
            q = _closest_on_triangle(c, *verts[t])
            dist.append((np.linalg.norm(c - q) - 0.2, (q - c) / np.linalg.norm(q - c)))
        want = sorted(d for d, _ in dist if d < 0.02)
        got = np.sort(con.separation[mine])
        assert len(got) == len(want)
        np.testing.assert_allclose(got, want, atol=2e-5)
        for sep, n in zip(con.separation[mine], con.normal[mine]):
            j = int(np.argmin([abs(d - sep) for d, _ in dist]))
            np.testing.assert_allclose(n, dist[j][1], atol=2e-3)
        checked += len(got)
    assert checked >= 12


def _moller_trumbore(o, d, a, b, c):
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = e1 @ p
    if abs(det) < 1e-12:
        return None
    s = o - a
    u = (s @ p) / det
    q = np.cross(s, e1)
    v = (d @ q) / det
    t = (e2 @ q) / det
    if u < 0 or v < 0 or u + v > 1 or t < 0:
        return None
    return t


def test_rays_hit_the_mesh_where_a_moller_trumbore_reference_does():
    mesh, _ = height_field(n=6, half=2.0, relief=0.4, seed=2)
    where, turn = np.array([0.5, 1.0, -0.3]), random_quat(np.random.default_rng(1))
    world = wb.World(gravity=(0, 0, 0))
    pos, rot = mesh.body_pose(where, turn)
    world.create_body(mesh, mass=0.0, position=pos, rotation=rot)
    R = rotation_matrix(turn)
    verts = np.asarray(mesh.points) @ R.T + where
    rng = np.random.default_rng(4)
    origins = where + rng.normal(size=(300, 3)) * 2.0
    ends = where + rng.normal(size=(300, 3)) * 1.0
    got = world.ray_cast_batch(origins, ends)
    hits = 0
    for k in range(len(origins)):
        d = ends[k] - origins[k]
        best, nbest = None, None
        for t in mesh.triangles:
            a, b, c = verts[t]
            s = _moller_trumbore(origins[k], d, a, b, c)
            if s is not None and s <= 1.0 and (best is None or s < best):
                best, nbest = s, np.cross(b - a, c - a)
        assert got.hit[k] == (best is not None), k
        if best is not None:
            hits += 1
            assert got.fraction[k] == pytest.approx(best, abs=1e-5)
            n = nbest / np.linalg.norm(nbest)
            n = -n if n @ d > 0 else n  # the side the ray comes from
            np.testing.assert_allclose(got.normal[k], n, atol=1e-4)
    assert hits > 60


def test_a_mesh_is_drawn_and_rendered_from_both_sides():
    mesh, _ = height_field(n=3, half=1.0, relief=0.1)
    world = wb.World(gravity=(0, 0, 0))
    world.create_body(mesh, mass=0.0, position=mesh.body_pose()[0], color=(0.2, 0.6, 0.3))
    s, e, c = world.debug_lines(wb.DBG_DRAW_WIREFRAME)
    assert len(s) == 3 * len(mesh.triangles)  # each triangle's edges
    s, e, c = world.debug_lines(wb.DBG_DRAW_NORMALS)
    assert len(s) == 2 * len(mesh.triangles)  # a normal a side
    for eye in ((0.5, 3.0, 2.0), (0.5, -3.0, 2.0)):
        img = wb.render(world, wb.Camera(position=eye, target=(0, 0, 0), width=80, height=60))
        drawn = np.any(img != img[0, 0], axis=-1)
        assert drawn.mean() > 0.1, eye


def test_errors_name_what_is_wrong():
    v = [(0, 0, 0), (1, 0, 0), (0, 0, 1)]
    with pytest.raises(wb.InvalidArgumentError, match="static only.*ConvexHull"):
        wb.World().create_body(wb.TriangleMesh(v, [(0, 1, 2)]), mass=1.0)
    with pytest.raises(wb.InvalidArgumentError, match=r"lie in \[0, 3\)"):
        wb.TriangleMesh(v, [(0, 1, 3)])
    with pytest.raises(wb.InvalidArgumentError, match="integers"):
        wb.TriangleMesh(v, [(0.0, 1.5, 2.0)])
    with pytest.raises(wb.InvalidArgumentError, match=r"\(m, 3\)"):
        wb.TriangleMesh(v, [(0, 1)])
    with pytest.raises(wb.InvalidArgumentError, match="no area"):
        wb.TriangleMesh([(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2)])
    with pytest.warns(wb.WarpbodyWarning, match="1 of 2 triangles"):
        m = wb.TriangleMesh(v + [(2, 0, 0)], [(0, 1, 2), (0, 1, 3)])
    assert len(m.triangles) == 1
    with pytest.raises(AttributeError):
        m.center = (0, 0, 0)
    with pytest.raises(wb.InvalidArgumentError, match="children"):
        wb.collide(m, (0, 0, 0), (0, 0, 0, 1), wb.Sphere(1.0), (0, 0, 0), (0, 0, 0, 1))
    with pytest.raises(wb.InvalidArgumentError, match="Compound children.0. is a TriangleMesh"):
        wb.Compound([(m, wb.Transform())])
    tall = wb.TriangleMesh([(0, 0, 0), (1e4, 0, 0), (0, 0, 1e4), (5, 0.01, 5), (6, 0, 5), (5, 0, 6)],
                           [(0, 1, 2), (3, 4, 5)])
    assert len(tall.triangles) == 2  # a small triangle of a large mesh is no sliver


def test_a_snapshot_with_a_mesh_replays_bit_for_bit(tmp_path):
    mesh, _ = height_field()
    world = wb.World()
    world.create_body(mesh, mass=0.0, position=mesh.body_pose()[0])
    rng = np.random.default_rng(6)
    for k in range(6):
        world.create_body(wb.Box((0.15, 0.15, 0.15)), mass=1.0, position=(rng.uniform(-1, 1), 1 + 0.4 * k, 0),
                          rotation=random_quat(rng))
    for _ in range(30):
        world.step(DT)
    world.save(tmp_path / "m.npz")
    for _ in range(60):
        world.step(DT)
    again = wb.load_world(tmp_path / "m.npz")
    for _ in range(60):
        again.step(DT)
    np.testing.assert_array_equal(again.get_positions(), world.get_positions())


def test_usd_both_ways_and_a_foreign_static_mesh(tmp_path):
    mesh, _ = height_field(n=4)
    world = wb.World()
    ground = world.create_body(mesh, mass=0.0, position=mesh.body_pose((0, 0.5, 0))[0])
    box = world.create_body(wb.Box((0.2, 0.2, 0.2)), mass=1.0, position=(0.3, 1.5, 0.2))
    for _ in range(120):
        world.step(DT)
    rec = wb.UsdRecorder(world, str(tmp_path / "m.usda"))
    rec.record()
    rec.save()
    stage = Usd.Stage.Open(str(tmp_path / "m.usda"))
    prim = stage.GetPrimAtPath(rec.geometry_path(ground))
    assert UsdPhysics.MeshCollisionAPI(prim).GetApproximationAttr().Get() == "none"
    loaded, handles = wb.load_usd(str(tmp_path / "m.usda"))
    g = handles[rec.geometry_path(ground)]
    assert isinstance(g.shape, wb.TriangleMesh) and len(g.shape.triangles) == len(mesh.triangles)
    np.testing.assert_allclose(g.position, ground.position, atol=1e-6)
    for _ in range(60):
        world.step(DT)
        loaded.step(DT)
    np.testing.assert_allclose(handles[rec.body_path(box)].position, box.position, atol=1e-3)

    one = wb.World()  # one triangle goes out and back as a triangle, not as a plane
    tri = wb.TriangleMesh([(0, 0, 0), (1, 0, 0), (0, 0, 1)], [(0, 1, 2)])
    body = one.create_body(tri, mass=0.0, position=tri.body_pose()[0])
    rec = wb.UsdRecorder(one, str(tmp_path / "one.usda"))
    rec.record()
    rec.save()
    _, got = wb.load_usd(str(tmp_path / "one.usda"))
    assert isinstance(got[rec.geometry_path(body)].shape, wb.TriangleMesh)

    st = Usd.Stage.CreateNew(str(tmp_path / "foreign.usda"))  # z up, centimetres, quads, scaled
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(st, 0.01)
    UsdPhysics.Scene.Define(st, "/scene")
    m = UsdGeom.Mesh.Define(st, "/floor")
    m.CreatePointsAttr([(-100, -100, 0), (100, -100, 0), (100, 100, 0), (-100, 100, 0), (0, 0, 20)])
    m.CreateFaceVertexCountsAttr([3, 3, 3, 3])
    m.CreateFaceVertexIndicesAttr([0, 1, 4, 1, 2, 4, 2, 3, 4, 3, 0, 4])  # a low pyramid
    m.AddScaleOp().Set(Gf.Vec3f(2.0, 2.0, 1.0))
    UsdPhysics.CollisionAPI.Apply(m.GetPrim())
    st.Save()
    w2, h2 = wb.load_usd(str(tmp_path / "foreign.usda"))
    floor = h2["/floor"]
    assert isinstance(floor.shape, wb.TriangleMesh) and len(floor.shape.triangles) == 4
    top = floor.position + wb.quat.rotate(floor.rotation, np.asarray(floor.shape.vertices)[4])
    np.testing.assert_allclose(top, (0.0, 0.2, 0.0), atol=1e-6)  # the apex 20 cm up (y up now)
    corners = floor.position + wb.quat.rotate(floor.rotation, np.asarray(floor.shape.vertices)[:4])
    np.testing.assert_allclose(np.abs(corners[:, [0, 2]]), 2.0, atol=1e-6)  # 2 m out: scaled by 2


def test_a_turning_box_keeps_its_triangle_manifolds_as_on_a_box_ground():
    """A frictionless box turning slowly (0.05 rad/s) on a flat mesh of 0.5 m cells whose middle is
    20 m away keeps its triangle manifolds for steps at a time, as on a box ground of a cell's size:
    reuse measures b's motion from the triangle's origin, not from the mesh's middle (there one
    step's turn, 8e-4 rad, is 17 mm). A kept point is where it would be recomputed: its separation
    is its box's lowest corners' height over the mesh."""
    xs, zs = np.arange(-2.0, 40.01, 0.5), np.arange(-2.0, 2.01, 0.5)
    v = np.array([(x, 0.0, z) for x in xs for z in zs])
    nz = len(zs)
    tris = [t for i in range(len(xs) - 1) for j in range(nz - 1)
            for t in ((i * nz + j, i * nz + j + 1, (i + 1) * nz + j + 1), (i * nz + j, (i + 1) * nz + j + 1, (i + 1) * nz + j))]
    mesh = wb.TriangleMesh(v, tris)
    half = 0.2
    kept = {}
    for name, shape in (("mesh", mesh), ("box", wb.Box((0.25, 0.25, 0.25)))):
        world = wb.World(sleeping=False)
        if name == "mesh":
            world.create_body(mesh, 0.0, position=mesh.body_pose()[0], friction=0.0)
        else:
            world.create_body(shape, 0.0, position=(0.0, -0.25, 0.0), friction=0.0)
        box = world.create_body(wb.Box((half, half, half)), 1.0, friction=0.0, position=(0.0, half, 0.0))
        for _ in range(30):
            world.step(DT)
        box.angular_velocity = (0.0, 0.05, 0.0)
        cb = world.contacts_buffers
        fractions = []
        for _ in range(60):
            world.step(DT)
            n = int(cb.pair_count.numpy()[0])
            touching = cb.manifold_point_count.numpy()[:n] > 0
            fractions.append(float(np.mean(cb.manifold_cached.numpy()[:n][touching])))
        kept[name] = float(np.mean(fractions))
        got = world.contacts()
        corners = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)])
        heights = np.sort((corners @ rotation_matrix(box.rotation).T + box.position)[:, 1])[:4]
        rows = got.body_a == box.index
        assert rows.sum() >= 4
        np.testing.assert_allclose(np.sort(got.separation[rows])[:4], heights, atol=3e-4)
    assert kept["mesh"] > 0.3 and kept["mesh"] > 0.7 * kept["box"], kept
