"""wb.Cone: mass properties against closed forms and a Monte Carlo integration, the centre of mass
where a solid cone's is (the tipping angle tells), resting on its base and on its side, rolling
about its apex, rays, drawing and rendering, USD both ways. (Its contacts with every other shape
run through tests/test_narrowphase.py's pair table, its rays through tests/test_raycast.py's
signed-distance reference.)"""

import math

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdPhysics

import warpbody as wb
from reference import rotation_matrix

DT = 1.0 / 60.0


def _inside(cone, p):
    r, h = cone.radius, cone.half_height
    rho, y = np.hypot(p[:, 0], p[:, 2]), p[:, 1]
    return (y >= -0.5 * h) & (y <= 1.5 * h) & (rho <= r * (1.5 * h - y) / (2 * h))


@pytest.mark.parametrize("r,h", [(0.5, 0.6), (0.2, 1.5), (1.3, 0.25)])
def test_volume_centroid_and_inertia_match_a_monte_carlo_integration(r, h):
    cone = wb.Cone(r, h)
    mass = 3.0
    rng = np.random.default_rng(11)
    n = 1_200_000
    box_lo, box_hi = np.array([-r, -0.5 * h, -r]), np.array([r, 1.5 * h, r])
    p = rng.uniform(box_lo, box_hi, (n, 3))
    inside = _inside(cone, p)
    q = p[inside]
    volume = np.prod(box_hi - box_lo) * inside.mean()
    assert cone.volume() == pytest.approx(volume, rel=5e-3)
    assert cone.volume() == pytest.approx(math.pi * r * r * 2 * h / 3, rel=1e-12)  # πr²H/3
    np.testing.assert_allclose(q.mean(0), 0.0, atol=4e-3 * max(r, h))  # the origin is the centroid
    mc = mass * np.array([np.mean(q[:, 1] ** 2 + q[:, 2] ** 2), np.mean(q[:, 0] ** 2 + q[:, 2] ** 2),
                          np.mean(q[:, 0] ** 2 + q[:, 1] ** 2)])
    np.testing.assert_allclose(cone.principal_inertia(mass), mc, rtol=1e-2)
    # the closed forms: 3/10 m r² about the axis, 3/20 m r² + 3/80 m H² across it at the centroid
    H = 2 * h
    np.testing.assert_allclose(cone.principal_inertia(mass),
                               [0.15 * mass * r * r + 3 / 80 * mass * H * H, 0.3 * mass * r * r,
                                0.15 * mass * r * r + 3 / 80 * mass * H * H], rtol=1e-12)
    world = wb.World()
    body = world.create_body(cone, mass=mass)
    np.testing.assert_allclose(body.inertia, cone.principal_inertia(mass), rtol=1e-6)


def _tilted(angle):
    """A cone (r 0.3, half height 0.3: the centroid 0.15 above the base) on the ground, tipped by
    ``angle`` about z around its base's rim point at +x, at rest."""
    world = wb.World(sleeping=False)
    wb.scenes.ground(world)
    cone = wb.Cone(0.3, 0.3)
    q = np.array([0.0, 0.0, -math.sin(angle / 2), math.cos(angle / 2)])  # turned towards +x
    R = rotation_matrix(q)
    rim = np.array([0.3, -0.15, 0.0])  # in the cone's frame, the point it tips over
    body = world.create_body(cone, mass=1.0, position=-R @ rim + (0.3, 0.0, 0.0), rotation=q)
    return world, body


@pytest.mark.parametrize("angle,falls", [(math.radians(60.0), False), (math.radians(66.0), True)])
def test_the_tipping_angle_is_the_solid_cones(angle, falls):
    """Tipped onto its base's rim, a cone rights itself below atan(r / (H/4)) and falls over beyond
    it: 63.4° for r = H/2 (with Bullet's centre at half height it would be 45°)."""
    world, body = _tilted(angle)
    for _ in range(180):
        world.step(DT)
    up = rotation_matrix(body.rotation)[:, 1]
    if falls:
        assert up[1] < 0.6  # on its side
    else:
        assert up[1] > 0.999 and body.position[1] == pytest.approx(0.15, abs=1e-3)  # back on its base


@pytest.mark.parametrize("ground", ["plane", "box"])
def test_a_cone_rests_on_its_base_and_on_its_side(ground):
    world = wb.World()
    if ground == "plane":
        world.create_body(wb.Plane(), mass=0.0)
    else:
        wb.scenes.ground(world)
    r, h = 0.3, 0.6
    upright = world.create_body(wb.Cone(r, h), mass=1.0, position=(0.0, 0.5 * h + 0.05, 0.0))
    tilt = math.atan2(r, 2 * h)
    side_q = (0.0, 0.0, math.sin((math.pi / 2 + tilt) / 2), math.cos((math.pi / 2 + tilt) / 2))
    side_height = 1.5 * h * math.sin(tilt)
    lying = world.create_body(wb.Cone(r, h), mass=1.0, position=(3.0, side_height + 0.05, 0.0), rotation=side_q)
    for _ in range(240):
        world.step(DT)
    assert upright.position[1] == pytest.approx(0.5 * h, abs=5e-4)
    assert lying.position[1] == pytest.approx(side_height, abs=1e-3)
    assert upright.is_sleeping and lying.is_sleeping


def test_a_cone_on_its_side_rolls_around_its_apex():
    """Pushed across its side line, a cone lying on its side rolls in a circle about its apex: the
    apex stays put while the centroid travels an arc around it at constant height."""
    r, h = 0.25, 0.5
    tilt = math.atan2(r, 2 * h)
    q = np.array([0.0, 0.0, math.sin((math.pi / 2 + tilt) / 2), math.cos((math.pi / 2 + tilt) / 2)])
    height = 1.5 * h * math.sin(tilt)
    world = wb.World(sleeping=False)
    world.create_body(wb.Plane(), mass=0.0)
    cone = world.create_body(wb.Cone(r, h), mass=1.0, position=(0.0, height, 0.0), rotation=q)
    for _ in range(10):
        world.step(DT)
    apex0 = cone.position + rotation_matrix(cone.rotation) @ (0.0, 1.5 * h, 0.0)
    cone.linear_velocity = (0.0, 0.0, 0.6)  # across the side line (which lies along x)
    start = cone.position.copy()
    heights, apex_moves = [], []
    for _ in range(120):
        world.step(DT)
        apex = cone.position + rotation_matrix(cone.rotation) @ (0.0, 1.5 * h, 0.0)
        apex_moves.append(np.linalg.norm((apex - apex0)[[0, 2]]))
        heights.append(cone.position[1])
    travelled = np.linalg.norm((cone.position - start)[[0, 2]])
    assert travelled > 0.3
    assert max(apex_moves) < 0.03 * travelled  # the apex is the pivot
    np.testing.assert_allclose(heights, height, atol=2e-3)
    # the centroid keeps its distance from the apex, on the ground circle around it
    d0 = np.linalg.norm((start - apex0)[[0, 2]])
    assert np.linalg.norm((cone.position - apex0)[[0, 2]]) == pytest.approx(d0, rel=0.04)


def test_a_cone_is_drawn_and_rendered():
    world = wb.World(gravity=(0.0, 0.0, 0.0))
    cone = wb.Cone(0.5, 0.6)
    q = np.array([0.3, -0.2, 0.1, 0.9])
    q /= np.linalg.norm(q)
    body = world.create_body(cone, mass=1.0, position=(0.5, 1.0, -0.3), rotation=q, color=(1.0, 0.0, 1.0))
    s, e, _ = world.debug_lines(wb.DBG_DRAW_WIREFRAME)
    assert len(s) == 16 + 4  # the base circle and four lines to the apex
    local = (np.concatenate([s, e]) - body.position) @ rotation_matrix(q)
    r, h = cone.radius, cone.half_height
    rho, y = np.hypot(local[:, 0], local[:, 2]), local[:, 1]
    on_base = np.isclose(y, -0.5 * h, atol=1e-5) & (rho <= r + 1e-5)
    on_side = np.isclose(rho, r * (1.5 * h - y) / (2 * h), atol=1e-5)
    assert np.all(on_base | on_side)
    # the AABB lines: the tight box of the rotated cone (sampled densely: the rim and the apex)
    lo, hi = (lambda a, b: (np.minimum(a, b).min(0), np.maximum(a, b).max(0)))(*world.debug_lines(wb.DBG_DRAW_AABB)[:2])
    ang = np.linspace(0, 2 * np.pi, 20001)
    hull = np.concatenate([np.stack([r * np.cos(ang), np.full_like(ang, -0.5 * h), r * np.sin(ang)], 1),
                           [(0.0, 1.5 * h, 0.0)]]) @ rotation_matrix(q).T + body.position
    np.testing.assert_allclose(lo, hull.min(0), atol=1e-5)
    np.testing.assert_allclose(hi, hull.max(0), atol=1e-5)
    cam = wb.Camera(position=(0.5, 1.5, 4.0), target=(0.5, 1.0, -0.3), width=96, height=72)
    img = np.asarray(wb.render(world, cam))[..., :3]
    magenta = (img[..., 0] > 150) & (img[..., 1] < 90) & (img[..., 2] > 150)
    x, y_px = cam.project(body.position)
    assert magenta[int(y_px), int(x)] and 40 < magenta.sum() < 0.5 * magenta.size


def test_cones_go_through_usd_both_ways(tmp_path):
    world = wb.World()
    wb.scenes.ground(world)
    cone = world.create_body(wb.Cone(0.4, 0.6), mass=2.0, position=(0.0, 0.3, 0.0), color=(0.9, 0.2, 0.2))
    fixed = world.create_body(wb.Cone(0.5, 0.5), mass=0.0, position=(-2.0, 0.25, 0.0))
    path = str(tmp_path / "cones.usda")
    rec = wb.UsdRecorder(world, path)
    rec.record()
    rec.save()
    loaded, bodies = wb.load_usd(path)
    got = bodies[rec.body_path(cone)]
    assert isinstance(got.shape, wb.Cone) and got.mass == pytest.approx(2.0)
    assert (got.shape.radius, got.shape.half_height) == pytest.approx((0.4, 0.6), rel=1e-6)  # (float attributes)
    np.testing.assert_allclose(got.position, cone.position, atol=1e-6)
    assert isinstance(bodies[rec.geometry_path(fixed)].shape, wb.Cone)
    np.testing.assert_allclose(bodies[rec.geometry_path(fixed)].position, fixed.position, atol=1e-6)
    # UsdGeom's cone is centred at half height: the geom sits h/2 above the body's centroid
    stage = Usd.Stage.Open(path)
    geom = UsdGeom.Cone(stage.GetPrimAtPath(rec.geometry_path(cone)))
    assert geom.GetHeightAttr().Get() == pytest.approx(1.2) and geom.GetAxisAttr().Get() == "Y"


def test_a_cone_authored_by_others_loads_at_its_centroid(tmp_path):
    """A z-up centimetre stage: a UsdGeom.Cone rigid body (axis Z, centred at its half height)
    becomes a body at its centroid, h/2 below the prim's origin along the axis, and falls onto its
    base on the ground."""
    st = Usd.Stage.CreateNew(str(tmp_path / "cone.usda"))
    UsdGeom.SetStageUpAxis(st, "Z")
    UsdGeom.SetStageMetersPerUnit(st, 0.01)
    UsdPhysics.SetStageKilogramsPerUnit(st, 1.0)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/World").GetPrim())
    UsdPhysics.Scene.Define(st, "/World/scene")
    ground = UsdGeom.Cube.Define(st, "/World/ground")
    ground.CreateSizeAttr(200.0)
    ground.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, -100.0))
    UsdPhysics.CollisionAPI.Apply(ground.GetPrim())
    cone = UsdGeom.Cone.Define(st, "/World/cone")
    cone.CreateRadiusAttr(20.0)
    cone.CreateHeightAttr(60.0)
    cone.CreateAxisAttr("Z")
    cone.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, 100.0))
    UsdPhysics.CollisionAPI.Apply(cone.GetPrim())
    UsdPhysics.RigidBodyAPI.Apply(cone.GetPrim())
    UsdPhysics.MassAPI.Apply(cone.GetPrim()).CreateMassAttr(1.0)
    st.Save()
    world, bodies = wb.load_usd(st.GetRootLayer().realPath)
    body = bodies["/World/cone"]
    assert (body.shape.radius, body.shape.half_height) == pytest.approx((0.2, 0.3), rel=1e-6)
    np.testing.assert_allclose(body.position, (0.0, 1.0 - 0.15, 0.0), atol=1e-6)  # y up in warpbody
    for _ in range(120):
        world.step(DT)
    assert body.position[1] == pytest.approx(0.15, abs=1e-3)  # on its base: centroid H/4 up
    np.testing.assert_allclose(rotation_matrix(body.rotation)[:, 1], (0.0, 1.0, 0.0), atol=1e-3)


def test_a_cone_world_replays_bit_for_bit_from_a_snapshot_file(tmp_path):
    world = wb.World()
    wb.scenes.ground(world)
    cones = [world.create_body(wb.Cone(0.3, 0.4), mass=1.0, position=(x, 1.0 + 0.3 * x, 0.0),
                               rotation=(0.0, 0.0, math.sin(0.2 * x), math.cos(0.2 * x))) for x in range(4)]
    for _ in range(20):
        world.step(DT)
    path = str(tmp_path / "cones.npz")
    world.save(path)
    for _ in range(40):
        world.step(DT)
    loaded = wb.load_world(path)
    for _ in range(40):
        loaded.step(DT)
    assert [b.shape for b in loaded.bodies][1:] == [c.shape for c in cones]
    np.testing.assert_array_equal(loaded.get_positions(), world.get_positions())
    np.testing.assert_array_equal(loaded.get_rotations(), world.get_rotations())


def test_a_ball_dropped_on_the_apex_meets_it_where_it_is():
    """The cone's box reaches its apex (1.5 half heights above the centroid): a ball dropped onto
    the apex touches it there, never sinks into the cone, and balances on it."""
    world = wb.World(sleeping=False)
    wb.scenes.ground(world)
    h, R = 0.6, 0.1
    world.create_body(wb.Cone(0.4, h), mass=0.0, position=(0.0, 0.5 * h, 0.0))
    apex_y = 0.5 * h + 1.5 * h
    ball = world.create_body(wb.Sphere(R), mass=0.1, position=(0.0, apex_y + 1.0, 0.0))
    lowest = math.inf
    for _ in range(120):
        world.step(DT)
        lowest = min(lowest, ball.position[1])
    assert lowest > apex_y + R - 0.005
    assert ball.position[1] == pytest.approx(apex_y + R, abs=2e-3)
