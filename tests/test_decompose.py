"""Convex decomposition (issue 19): wb.Compound.from_mesh / from_file through CoACD, and USD's
physics:approximation "convexDecomposition" on a dynamic body."""

import math
import os
import warnings

import numpy as np
import pytest

import warpbody as wb

from pxr import Usd  # noqa: E402,F401  (before coacd: see test_usd_text_output_survives...)

pytest.importorskip("coacd")

# a U, 1 m wide, 0.8 m tall, 0.4 m deep: a 0.6 m wide, 0.6 m deep slot between two 0.2 m arms
OUTLINE = np.array([(-0.5, 0.0), (0.5, 0.0), (0.5, 0.8), (0.3, 0.8), (0.3, 0.2), (-0.3, 0.2), (-0.3, 0.8),
                    (-0.5, 0.8)])
CAP = [(0, 1, 4), (0, 4, 5), (1, 2, 3), (1, 3, 4), (0, 5, 6), (0, 6, 7)]  # the outline's ears
U_VOLUME = (1.0 * 0.8 - 0.6 * 0.6) * 0.4


def u_mesh():
    """(vertices, triangles) of the U prism, closed and wound outwards."""
    n = len(OUTLINE)
    v = np.array([(x, y, z) for z in (-0.2, 0.2) for x, y in OUTLINE])
    tris = [(c, b, a) for a, b, c in CAP] + [(a + n, b + n, c + n) for a, b, c in CAP]
    for k in range(n):
        j = (k + 1) % n
        tris += [(k, j, j + n), (k, j + n, k + n)]
    return v, np.array(tris)


@pytest.fixture(scope="module")
def u_compound():
    v, t = u_mesh()
    return wb.Compound.from_mesh(v, t)


def test_a_u_decomposes_into_hulls_that_fill_it(u_compound):
    """At least a hull per arm and one for the base, each inside the U's box; their volumes add up
    to the U's within 5 % (CoACD approximates; overlapping parts count twice, as a compound's
    mass does); the result is the same for the same seed."""
    kids = u_compound.children
    assert len(kids) >= 3
    assert all(isinstance(s, wb.ConvexHull) for s, _, _ in kids)
    for s, _, _ in kids:
        p = np.asarray(s.points)
        assert np.all(p.min(axis=0) >= (-0.5 - 1e-3, -1e-3, -0.2 - 1e-3))
        assert np.all(p.max(axis=0) <= (0.5 + 1e-3, 0.8 + 1e-3, 0.2 + 1e-3))
        assert len(s.vertices) <= 32
    assert u_compound.volume() == pytest.approx(U_VOLUME, rel=0.05)
    v, t = u_mesh()
    again = wb.Compound.from_mesh(v, t)
    for (a, _, _), (b, _, _) in zip(kids, again.children):
        np.testing.assert_array_equal(a.points, b.points)


def test_a_box_dropped_into_the_u_rests_in_its_slot(u_compound):
    """The decomposed U keeps its slot: a box dropped into it lands on the base, 0.2 m up, between
    the arms. The hull of the U's points has no slot: the box stays on its top, 0.8 m up."""
    v, t = u_mesh()
    for shape, floor in ((u_compound, 0.2), (wb.ConvexHull(v), 0.8)):
        world = wb.World()
        world.create_body(wb.Plane(), 0.0)
        pos, rot = shape.body_pose((0.0, 0.0, 0.0))
        world.create_body(shape, 0.0, position=pos, rotation=rot)
        box = world.create_body(wb.Box((0.1, 0.1, 0.1)), 1.0, position=(0.0, 1.2, 0.0))
        for _ in range(120):
            world.step(1 / 60)
        assert box.position[1] == pytest.approx(floor + 0.1, abs=0.01)


def test_a_decomposed_body_tumbles_and_rests_on_the_ground(u_compound):
    """A dynamic U dropped tilted comes to rest on the ground, above it (no part sunk > 1 cm), asleep."""
    world = wb.World()
    world.create_body(wb.Plane(), 0.0)
    turn = (math.sin(0.3), 0.0, 0.0, math.cos(0.3))
    pos, rot = u_compound.body_pose((0.0, 1.0, 0.0), turn)
    u = world.create_body(u_compound, 2.0, position=pos, rotation=rot)
    for _ in range(600):
        world.step(1 / 60)
    assert u.is_sleeping
    for s, p, q in u_compound.children:
        frame_p, frame_q = u_compound.points_pose(u.position, u.rotation)
        from tests.reference import rotate
        lowest = min(float((frame_p + rotate(frame_q, x))[1]) for x in np.asarray(s.points))
        assert lowest > -0.01


def test_each_hull_keeps_to_its_vertex_cap_and_a_convex_mesh_is_one_hull():
    """A 642-vertex icosphere is convex: one hull, decimated to max_hull_vertices (CoACD caps a
    part's vertices only when asked to decimate). Decimation cuts inside the mesh: the ball keeps
    86 % of its volume at 64 vertices, 74 % at 32, 42 % at 12."""
    trimesh = pytest.importorskip("trimesh")
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    ball_volume = 4 / 3 * math.pi * 0.5**3
    for cap, kept in ((64, 0.86), (32, 0.74), (12, 0.42)):
        c = wb.Compound.from_mesh(ball.vertices, ball.faces, max_hull_vertices=cap)
        assert len(c.children) == 1 and len(c.children[0][0].vertices) <= cap
        assert c.volume() == pytest.approx(kept * ball_volume, abs=0.03 * ball_volume)


def test_bad_input_is_refused():
    v, t = u_mesh()
    for kw, words in ((dict(threshold=0.0), "threshold"), (dict(threshold=math.nan), "threshold"),
                      (dict(max_hulls=0), "max_hulls"), (dict(max_hulls=65), "max_hulls"),
                      (dict(max_hull_vertices=3), "max_hull_vertices"),
                      (dict(seed=-1), "seed")):
        with pytest.raises(wb.InvalidArgumentError, match=words):
            wb.Compound.from_mesh(v, t, **kw)
    with pytest.raises(wb.InvalidArgumentError, match="indices"):
        wb.Compound.from_mesh(v, t + 100)


def test_without_coacd_the_error_names_the_extra(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_coacd(name, *a, **k):
        if name == "coacd":
            raise ImportError("no coacd")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_coacd)
    v, t = u_mesh()
    with pytest.raises(wb.MissingDependencyError, match=r"warpbody\[decomposition\]"):
        wb.Compound.from_mesh(v, t, seed=7)


def test_usd_text_output_survives_a_decomposition_in_a_fresh_process():
    """coacd imported before usd-core breaks USD's text output of int arrays; warpbody loads usd-core
    first, so a decomposition before any USD use leaves it whole."""
    import subprocess
    import sys

    v, t = u_mesh()
    code = (f"import warpbody as wb; wb.Compound.from_mesh({v.tolist()}, {t.tolist()}); "
            "from pxr import Usd, UsdGeom; st = Usd.Stage.CreateInMemory(); "
            "UsdGeom.Mesh.Define(st, '/m').CreateFaceVertexCountsAttr([3, 4, 5]); "
            "print(st.GetRootLayer().ExportToString())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert out.returncode == 0, out.stderr
    assert "faceVertexCounts = [3, 4, 5]" in out.stdout


def test_from_file_reads_the_mesh(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    v, t = u_mesh()
    path = str(tmp_path / "u.obj")
    trimesh.Trimesh(v, t, process=False).export(path)
    c = wb.Compound.from_file(path)
    assert len(c.children) >= 3 and c.volume() == pytest.approx(U_VOLUME, rel=0.05)


def test_usd_convex_decomposition_loads_as_a_compound_and_goes_back_out(tmp_path):
    """A dynamic mesh with physics:approximation convexDecomposition: a wb.Compound of hulls (no
    warning), which the recorder writes as its hull colliders and which loads back the same."""
    from pxr import Gf, Usd, UsdGeom, UsdPhysics

    st = Usd.Stage.CreateNew(str(tmp_path / "u.usda"))
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/World").GetPrim())
    UsdPhysics.Scene.Define(st, "/World/scene")
    v, t = u_mesh()
    mesh = UsdGeom.Mesh.Define(st, "/World/u")
    mesh.CreatePointsAttr([Gf.Vec3f(*map(float, p)) for p in v])
    mesh.CreateFaceVertexCountsAttr([3] * len(t))
    mesh.CreateFaceVertexIndicesAttr([int(i) for i in t.ravel()])
    mesh.AddTranslateOp().Set(Gf.Vec3d(0.0, 2.0, 0.0))
    UsdPhysics.CollisionAPI.Apply(mesh.GetPrim())
    UsdPhysics.MeshCollisionAPI.Apply(mesh.GetPrim()).CreateApproximationAttr("convexDecomposition")
    UsdPhysics.RigidBodyAPI.Apply(mesh.GetPrim())
    st.Save()
    with warnings.catch_warnings():
        warnings.simplefilter("error", wb.WarpbodyWarning)
        world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    body = bodies["/World/u"]
    assert isinstance(body.shape, wb.Compound) and len(body.shape.children) >= 3
    assert body.shape.volume() == pytest.approx(U_VOLUME, rel=0.05)
    frame_p, _ = body.shape.points_pose(body.position, body.rotation)
    np.testing.assert_allclose(frame_p, (0.0, 2.0, 0.0), atol=1e-5)
    path = str(tmp_path / "again.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    with warnings.catch_warnings():
        warnings.simplefilter("error", wb.WarpbodyWarning)
        again, got = wb.load_usd(path)
    b2 = got[rec.body_path(body)]
    assert len(b2.shape.children) == len(body.shape.children)
    np.testing.assert_allclose(b2.position, body.position, atol=1e-5)
    np.testing.assert_allclose(b2.inertia, body.inertia, rtol=1e-4)
