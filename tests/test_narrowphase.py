"""Narrowphase contact generation, checked through warpbody.narrowphase.collide against analytic
geometry: separations and normals from closed forms, points against each shape's signed distance
function (float64, written independently of the kernels)."""

import math

import numpy as np
import pytest
import warp as wp

import warpbody as wb
from warpbody.errors import InvalidArgumentError
from warpbody.narrowphase import ContactManifold, collide, launch_pairs
from warpbody.hulls import pack
from reference import hull_sdf, quat_mul, random_quat, rotation_matrix

TOL = 1.0e-4  # [m] float32 geometry on ~1 m shapes
IDENTITY = (0.0, 0.0, 0.0, 1.0)
SQRT2 = math.sqrt(2.0)


# ------------------------------------------------------------------------------------------------
# float64 reference geometry


def quat(axis, angle):
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    return np.array([*(axis * math.sin(0.5 * angle)), math.cos(0.5 * angle)])


def sdf(shape, pos, rot, p):
    """Signed distance of world point p to the shape's surface (negative inside)."""
    pl = rotation_matrix(rot).T @ (np.asarray(p, dtype=np.float64) - np.asarray(pos, dtype=np.float64))
    if isinstance(shape, wb.Box):
        q = np.abs(pl) - np.array(shape.half_extents)
        return np.linalg.norm(np.maximum(q, 0.0)) + min(q.max(), 0.0)
    if isinstance(shape, wb.Sphere):
        return np.linalg.norm(pl) - shape.radius
    if isinstance(shape, wb.Capsule):
        y = np.clip(pl[1], -shape.half_height, shape.half_height)
        return np.linalg.norm(pl - np.array([0.0, y, 0.0])) - shape.radius
    if isinstance(shape, wb.Cylinder):
        d = np.array([math.hypot(pl[0], pl[2]) - shape.radius, abs(pl[1]) - shape.half_height])
        return np.linalg.norm(np.maximum(d, 0.0)) + min(d.max(), 0.0)
    if isinstance(shape, wb.Cone):
        return cone_sdf_local(shape, pl)
    if isinstance(shape, wb.ConvexHull):
        return hull_sdf(shape.vertices, shape.faces, pl)
    if isinstance(shape, wb.Plane):
        return float(np.dot(shape.normal, pl) - shape.offset)
    raise TypeError(shape)


def cone_sdf_local(shape, pl):
    """Exact signed distance to the cone about its centroid (base at -h/2, apex at 1.5 h): in the
    half plane (ρ, y) of the point, the distance to the base segment and the slant segment."""
    r, h = shape.radius, shape.half_height
    rho, y = math.hypot(pl[0], pl[2]), pl[1]
    yb, ya = -0.5 * h, 1.5 * h
    d_base = math.hypot(max(rho - r, 0.0), y - yb)
    a, b, q = np.array([r, yb]), np.array([0.0, ya]), np.array([rho, y])
    t = np.clip(np.dot(q - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    d_side = float(np.linalg.norm(q - (a + t * (b - a))))
    inside = yb <= y <= ya and rho <= r * (ya - y) / (ya - yb)
    return -min(d_base, d_side) if inside else min(d_base, d_side)


def sdf_gradient(shape, pos, rot, p, h=1.0e-6):
    g = np.array([
        sdf(shape, pos, rot, p + h * e) - sdf(shape, pos, rot, p - h * e) for e in np.eye(3)
    ]) / (2 * h)
    return g / np.linalg.norm(g)


def check_manifold(m, shape_a, pos_a, rot_a, shape_b, pos_b, rot_b, tol=TOL):
    """Invariants of every manifold: unit normal, point_b - point_a = separation * normal, points
    on their shapes' surfaces, finite values."""
    assert isinstance(m, ContactManifold)
    k = len(m)
    assert m.points_a.shape == (k, 3) and m.points_b.shape == (k, 3) and m.features.shape == (k,)
    assert np.all(np.isfinite(m.normal)) and np.all(np.isfinite(m.points_a))
    assert np.all(np.isfinite(m.points_b)) and np.all(np.isfinite(m.separations))
    if k == 0:
        return
    assert abs(np.linalg.norm(m.normal) - 1.0) < 1.0e-5
    for pa, pb, s in zip(m.points_a, m.points_b, m.separations):
        np.testing.assert_allclose(pb - pa, s * m.normal, atol=tol)
        assert abs(sdf(shape_a, pos_a, rot_a, pa)) < tol, "point_a is not on a's surface"
        assert abs(sdf(shape_b, pos_b, rot_b, pb)) < tol, "point_b is not on b's surface"
    assert len(set(m.features.tolist())) == k, "feature ids within a manifold must be distinct"


def run(shape_a, pos_a, rot_a, shape_b, pos_b, rot_b, margin=0.02, tol=TOL):
    m = collide(shape_a, pos_a, rot_a, shape_b, pos_b, rot_b, margin=margin)
    check_manifold(m, shape_a, pos_a, rot_a, shape_b, pos_b, rot_b, tol)
    return m


def assert_normal(m, expected, tol=TOL):
    expected = np.asarray(expected, dtype=np.float64)
    np.testing.assert_allclose(m.normal, expected / np.linalg.norm(expected), atol=tol)


def assert_same_points(got, expected, tol=TOL):
    """The same set of points, in any order."""
    got, expected = np.asarray(got, dtype=np.float64), np.asarray(expected, dtype=np.float64)
    assert got.shape == expected.shape
    d = np.linalg.norm(got[:, None, :] - expected[None, :, :], axis=2)
    assert np.all(d.min(axis=0) < tol) and np.all(d.min(axis=1) < tol), f"{got} != {expected}"


BOX = wb.Box((0.5, 0.5, 0.5))
BIG_BOX = wb.Box((2.0, 0.5, 2.0))
SMALL_BOX = wb.Box((0.3, 0.2, 0.25))
CUBE = wb.Box((0.2, 0.2, 0.2))
SPHERE = wb.Sphere(0.4)
CAPSULE = wb.Capsule(0.25, 0.5)
CYLINDER = wb.Cylinder(0.4, 0.5)
CONE = wb.Cone(0.4, 0.6)  # base at y = -0.3, apex at 0.9 about its centroid
# an octagonal prism of circumradius 0.4 and half height 0.3: symmetric, so its body frame is its points'
HULL = wb.ConvexHull([(0.4 * math.cos(a), y, 0.4 * math.sin(a)) for a in np.arange(8) * math.pi / 4 + math.pi / 8
                      for y in (-0.3, 0.3)])
GROUND = wb.Plane((0.0, 1.0, 0.0), 0.0)

# ------------------------------------------------------------------------------------------------
# sphere pairs


def test_sphere_sphere_random_poses():
    rng = np.random.default_rng(1)
    a, b = wb.Sphere(0.3), wb.Sphere(0.45)
    for _ in range(12):
        pa = rng.uniform(-2, 2, 3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        dist = rng.uniform(0.4, 0.8)  # from deep overlap to apart
        pb = pa + dist * d
        m = run(a, pa, random_quat(rng), b, pb, random_quat(rng), margin=0.1)
        assert len(m) == 1
        assert m.separations[0] == pytest.approx(dist - 0.75, abs=TOL)
        assert_normal(m, d)


def test_sphere_sphere_coincident_centres():
    m = run(SPHERE, (1, 2, 3), IDENTITY, wb.Sphere(0.2), (1, 2, 3), IDENTITY)
    assert len(m) == 1 and m.separations[0] == pytest.approx(-0.6, abs=TOL)


@pytest.mark.parametrize("plane_first", [False, True])
def test_sphere_plane_rotated_plane(plane_first):
    # plane body rotated 30 degrees about z and shifted: world normal R n, level d + n_w . x
    q = quat((0, 0, 1), math.radians(30))
    plane = wb.Plane((0, 1, 0), 0.25)
    x_plane = np.array([0.3, -0.2, 0.0])
    n_w = rotation_matrix(q) @ np.array([0.0, 1.0, 0.0])
    level = 0.25 + n_w @ x_plane
    c = np.array([1.0, 0.7, 0.4])
    expected = n_w @ c - level - SPHERE.radius
    if plane_first:
        m = run(plane, x_plane, q, SPHERE, c, IDENTITY, margin=1.0)
        assert_normal(m, n_w)  # from the plane towards the sphere
    else:
        m = run(SPHERE, c, IDENTITY, plane, x_plane, q, margin=1.0)
        assert_normal(m, -n_w)
    assert len(m) == 1 and m.separations[0] == pytest.approx(expected, abs=TOL)


@pytest.mark.parametrize(
    "centre",
    [
        (0.0, 0.9, 0.1),  # above a face
        (0.75, 0.75, 0.0),  # beside an edge
        (0.7, 0.7, 0.7),  # beside a corner
        (0.1, 0.35, -0.05),  # centre inside: leaves through the nearest face (+y)
    ],
)
def test_sphere_box(centre):
    rot_box = quat((0.3, 1, 0.2), 0.7)
    pos_box = np.array([0.2, -0.1, 0.3])
    c_world = pos_box + rotation_matrix(rot_box) @ np.array(centre)
    m = run(SPHERE, c_world, IDENTITY, BOX, pos_box, rot_box, margin=0.5)
    d = sdf(BOX, pos_box, rot_box, c_world)
    assert len(m) == 1 and m.separations[0] == pytest.approx(d - SPHERE.radius, abs=TOL)
    assert_normal(m, -sdf_gradient(BOX, pos_box, rot_box, c_world))  # sphere -> box


def test_sphere_capsule_random_poses():
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = random_quat(rng)
        pos_c = rng.uniform(-1, 1, 3)
        c = pos_c + rng.uniform(-0.8, 0.8, 3)
        m = run(SPHERE, c, random_quat(rng), CAPSULE, pos_c, q, margin=2.0)
        d = sdf(CAPSULE, pos_c, q, c)
        assert len(m) == 1 and m.separations[0] == pytest.approx(d - SPHERE.radius, abs=TOL)
        assert_normal(m, -sdf_gradient(CAPSULE, pos_c, q, c))


@pytest.mark.parametrize(
    "centre",
    [
        (0.1, 1.0, 0.0),  # over the cap
        (0.8, 0.1, 0.2),  # beside the side
        (0.6, 0.75, 0.3),  # off the rim (closest point on the edge circle)
        (0.05, 0.4, 0.1),  # inside, nearer the cap
        (0.3, 0.0, 0.1),  # inside, nearer the side
    ],
)
def test_sphere_cylinder(centre):
    rng = np.random.default_rng(3)
    q = random_quat(rng)
    pos_c = np.array([-0.3, 0.2, 0.5])
    c = pos_c + rotation_matrix(q) @ np.array(centre)
    m = run(SPHERE, c, IDENTITY, CYLINDER, pos_c, q, margin=1.0)
    d = sdf(CYLINDER, pos_c, q, c)
    assert len(m) == 1 and m.separations[0] == pytest.approx(d - SPHERE.radius, abs=TOL)
    assert_normal(m, -sdf_gradient(CYLINDER, pos_c, q, c))


# ------------------------------------------------------------------------------------------------
# capsules


def test_capsule_capsule_crossed():
    # a along x at y = 0, b along z at height 0.6: closest points on the common perpendicular (y)
    qa = quat((0, 0, 1), math.pi / 2)
    qb = quat((1, 0, 0), math.pi / 2)
    m = run(CAPSULE, (0, 0, 0), qa, CAPSULE, (0.1, 0.48, -0.2), qb)
    assert len(m) == 1
    assert m.separations[0] == pytest.approx(0.48 - 0.5, abs=TOL)
    assert_normal(m, (0, 1, 0))


def test_capsule_capsule_parallel_lying_on_each_other():
    q = quat((0, 0, 1), math.pi / 2)  # both along x
    m = run(CAPSULE, (0, 0, 0), q, CAPSULE, (0.3, 0.49, 0), q)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    assert_normal(m, (0, 1, 0))
    # the contact spans the overlap of the two segments, x in [-0.2, 0.5]
    np.testing.assert_allclose(np.sort(m.points_b[:, 0]), [-0.2, 0.5], atol=TOL)


def test_capsule_capsule_tilted():
    # b tilted 30 degrees about z: its lower end sphere touches a's top
    qa = quat((0, 0, 1), math.pi / 2)
    qb = quat((0, 0, 1), math.radians(30))
    end = np.array([0.0, 0.505, 0.0])
    pos_b = end + rotation_matrix(qb) @ np.array([0.0, 0.5, 0.0])  # lower end point above a's axis
    m = run(CAPSULE, (0, 0, 0), qa, CAPSULE, pos_b, qb)
    assert len(m) == 1
    assert m.separations[0] == pytest.approx(0.005, abs=TOL)
    assert_normal(m, (0, 1, 0))


@pytest.mark.parametrize("plane_first", [False, True])
def test_capsule_plane(plane_first):
    lying = quat((0, 0, 1), math.pi / 2)
    if plane_first:
        m = run(GROUND, (0, 0, 0), IDENTITY, CAPSULE, (0.2, 0.24, 0.1), lying)
        assert_normal(m, (0, 1, 0))
    else:
        m = run(CAPSULE, (0.2, 0.24, 0.1), lying, GROUND, (0, 0, 0), IDENTITY)
        assert_normal(m, (0, -1, 0))
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    np.testing.assert_allclose(np.sort(m.points_a[:, 0] if not plane_first else m.points_b[:, 0]),
                               [-0.3, 0.7], atol=TOL)


@pytest.mark.parametrize("tilt_deg", [1.0, 60.0])
def test_capsule_plane_tilted(tilt_deg):
    t = math.radians(tilt_deg)
    q = quat((0, 0, 1), math.pi / 2 - t)  # axis t above the horizontal
    pos = np.array([0.0, 0.25 + 0.5 * math.sin(t) - 0.003, 0.0])  # low end 3 mm deep
    m = run(CAPSULE, pos, q, GROUND, (0, 0, 0), IDENTITY, margin=0.01)
    assert len(m) == 1 and m.separations[0] == pytest.approx(-0.003, abs=TOL)
    # with a large margin the upper end is a speculative point while the capsule lies almost flat
    m = run(CAPSULE, pos, q, GROUND, (0, 0, 0), IDENTITY, margin=2.0)
    expected = [-0.003, -0.003 + math.sin(t)] if tilt_deg < 2.0 else [-0.003]
    np.testing.assert_allclose(np.sort(m.separations), expected, atol=TOL)


def test_capsule_box_lying_flat():
    lying = quat((0, 0, 1), math.pi / 2)
    pos = (0.3, 0.5 + 0.25 - 0.01, 0.1)  # along x over the top face, overhanging at x = 0.5
    m = run(BOX, (0, 0, 0), IDENTITY, CAPSULE, pos, lying)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    assert_normal(m, (0, 1, 0))
    np.testing.assert_allclose(np.sort(m.points_b[:, 0]), [-0.2, 0.5], atol=TOL)


def test_capsule_box_tilted_end_on_face():
    q = quat((1, 0, 0), math.radians(40))
    low_end = np.array([0.1, 0.5 + 0.25 + 0.004, 0.0])  # end sphere 4 mm above the top face
    pos = low_end + rotation_matrix(q) @ np.array([0.0, 0.5, 0.0])
    m = run(BOX, (0, 0, 0), IDENTITY, CAPSULE, pos, q)
    assert len(m) == 1 and m.separations[0] == pytest.approx(0.004, abs=TOL)
    assert_normal(m, (0, 1, 0))


def test_capsule_box_along_and_across_an_edge():
    # capsule along z beside the box edge x = y = 0.5, offset diagonally: a line contact along the
    # edge with the diagonal normal
    q = quat((1, 0, 0), math.pi / 2)
    gap = 0.03
    pos = np.array([0.5, 0.5, 0.0]) + (0.25 + gap) * np.array([1.0, 1.0, 0.0]) / SQRT2
    m = run(BOX, (0, 0, 0), IDENTITY, CAPSULE, pos, q, margin=0.05)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, gap, atol=TOL)
    assert_normal(m, (1, 1, 0))
    # crossing the edge at 90 degrees (capsule along x): one point on the edge
    q = quat((0, 0, 1), math.pi / 2)
    pos = np.array([0.5, 0.5, 0.2]) + (0.25 + gap) * np.array([0.0, 1.0, 0.0])
    pos[0] = 0.5 + 0.45  # the capsule's lower end hangs over the edge
    m = run(BOX, (0, 0, 0), IDENTITY, CAPSULE, pos, q, margin=0.05)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, gap, atol=TOL)
    assert_normal(m, (0, 1, 0))
    # the capsule's segment (x in [0.45, 1.45]) where it is over the top face (x <= 0.5)
    assert_same_points(m.points_a, [[0.45, 0.5, 0.2], [0.5, 0.5, 0.2]])


def test_capsule_piercing_box():
    # a vertical capsule through the box, 0.3 off centre in x: it leaves sideways along +x
    m = run(BOX, (0, 0, 0), IDENTITY, wb.Capsule(0.1, 1.0), (0.3, 0.0, 0.05), IDENTITY)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, -(0.5 - 0.3) - 0.1, atol=TOL)
    assert_normal(m, (1, 0, 0))
    assert_same_points(m.points_a, [[0.5, -0.5, 0.05], [0.5, 0.5, 0.05]])  # the segment within y = ±0.5


def test_capsule_cylinder_lying_on_cap():
    lying = quat((0, 0, 1), math.pi / 2)
    m = run(CAPSULE, (0.0, 0.5 + 0.25 - 0.01, 0.0), lying, CYLINDER, (0, 0, 0), IDENTITY)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    assert_normal(m, (0, -1, 0))


def test_capsule_cylinder_side_by_side():
    # both upright, axes 0.64 apart: line contact along the sides
    m = run(CAPSULE, (0, 0, 0), IDENTITY, CYLINDER, (0.64 / SQRT2, 0.1, 0.64 / SQRT2), IDENTITY)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, 0.64 - 0.25 - 0.4, atol=TOL)
    assert_normal(m, (1, 0, 1))


def test_capsule_cylinder_end_against_side():
    # horizontal capsule along x whose end sphere touches the cylinder side
    lying = quat((0, 0, 1), math.pi / 2)
    m = run(CAPSULE, (-(0.4 + 0.25 + 0.5 + 0.005), 0.1, 0.0), lying, CYLINDER, (0, 0, 0), IDENTITY)
    assert len(m) == 1 and m.separations[0] == pytest.approx(0.005, abs=TOL)
    assert_normal(m, (1, 0, 0))


# ------------------------------------------------------------------------------------------------
# boxes


def test_box_resting_on_box_face_down():
    small = SMALL_BOX
    yaw = quat((0, 1, 0), 0.4)
    m = run(BIG_BOX, (0, 0, 0), IDENTITY, small, (0.2, 0.5 + 0.2 - 0.01, -0.1), yaw)
    assert len(m) == 4
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    assert_normal(m, (0, 1, 0))
    # the four points are the small box's bottom corners
    corners = np.array([[sx * 0.3, -0.2, sz * 0.25] for sx in (-1, 1) for sz in (-1, 1)])
    corners = corners @ rotation_matrix(yaw).T + np.array([0.2, 0.69, -0.1])
    for c in corners:
        assert np.min(np.linalg.norm(m.points_b - c, axis=1)) < TOL


def test_equal_boxes_stacked():
    m = run(BOX, (0, 0, 0), IDENTITY, BOX, (0, 0.995, 0), IDENTITY)
    assert len(m) == 4
    np.testing.assert_allclose(m.separations, -0.005, atol=TOL)
    assert_normal(m, (0, 1, 0))


def test_box_edge_down_on_box():
    # rotated 45 degrees about z, resting on its lower edge (along z) 1 cm deep
    q = quat((0, 0, 1), math.pi / 4)
    m = run(BIG_BOX, (0, 0, 0), IDENTITY, BOX, (0.3, 0.5 + 0.5 * SQRT2 - 0.01, 0.2), q)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    assert_normal(m, (0, 1, 0))
    np.testing.assert_allclose(np.sort(m.points_b[:, 2]), [-0.3, 0.7], atol=TOL)
    np.testing.assert_allclose(m.points_b[:, 0], 0.3, atol=TOL)


def test_box_vertex_down_on_box():
    # a corner down: rotate the body diagonal (1, 1, 1) onto -y
    axis = np.cross([1.0, 1.0, 1.0], [0.0, -1.0, 0.0])
    q = quat(axis, math.acos(-1.0 / math.sqrt(3.0)))
    m = run(BIG_BOX, (0, 0, 0), IDENTITY, BOX, (0.1, 0.5 + 0.5 * math.sqrt(3.0) - 0.01, 0.0), q)
    assert len(m) == 1 and m.separations[0] == pytest.approx(-0.01, abs=TOL)
    assert_normal(m, (0, 1, 0))


def test_box_box_edge_edge():
    # a's top edge runs along z at height 0.5 sqrt2, b's bottom edge along x: one crossing point
    qa = quat((0, 0, 1), math.pi / 4)
    qb = quat((1, 0, 0), math.pi / 4)
    gap = -0.02
    m = run(BOX, (0, 0, 0), qa, BOX, (0.05, SQRT2 + gap, -0.05), qb)
    assert len(m) == 1 and m.separations[0] == pytest.approx(gap, abs=TOL)
    assert_normal(m, (0, 1, 0))
    # where a's edge (x = 0) crosses b's edge (z = -0.05)
    np.testing.assert_allclose(m.points_b[0], [0.0, 0.5 * SQRT2 + gap, -0.05], atol=TOL)


def test_box_box_apart_corner_to_corner():
    # the gap between two corners is larger than the separation along any of the 15 SAT axes
    g = 0.01
    pos_b = np.full(3, 1.0 + g)
    m = run(BOX, (0, 0, 0), IDENTITY, BOX, pos_b, IDENTITY, margin=0.1)
    assert len(m) == 1 and m.separations[0] == pytest.approx(math.sqrt(3.0) * g, abs=TOL)
    assert_normal(m, (1, 1, 1))


def test_box_box_random_rotations_against_sat():
    """Overlapping random boxes: the depth is the SAT optimum over the 15 axes (up to the face bias)."""
    rng = np.random.default_rng(4)
    a, b = wb.Box((0.5, 0.3, 0.4)), wb.Box((0.35, 0.45, 0.25))
    for _ in range(10):
        qa, qb = random_quat(rng), random_quat(rng)
        pb = rng.normal(size=3)
        pb *= 0.6 / np.linalg.norm(pb)
        m = collide(a, (0, 0, 0), qa, b, pb, qb, margin=0.0)
        assert len(m) >= 1
        for pa_, pb_, s in zip(m.points_a, m.points_b, m.separations):
            np.testing.assert_allclose(pb_ - pa_, s * m.normal, atol=TOL)
        Ra, Rb = rotation_matrix(qa), rotation_matrix(qb)
        axes = [Ra[:, i] for i in range(3)] + [Rb[:, i] for i in range(3)]
        axes += [np.cross(Ra[:, i], Rb[:, j]) for i in range(3) for j in range(3)]
        best = -np.inf
        for L in axes:
            if np.linalg.norm(L) < 1e-6:
                continue
            L = L / np.linalg.norm(L)
            s = abs(L @ pb) - np.abs(Ra.T @ L) @ a.half_extents - np.abs(Rb.T @ L) @ b.half_extents
            best = max(best, s)
        # separation along the reported normal equals the deepest point, and is the SAT optimum
        # up to the face bias of 2 % + 1e-4 * size
        assert m.separations.min() <= best + TOL
        assert m.separations.min() >= best - 0.02 * abs(best) - 2e-4


# regression: a small box resting on a large static box with one corner (the chapter-4 scene).
# The reference face was the large box's, and the contact point was taken from that face's support
# point, i.e. a far corner of the large box (x, z = 50, 50): lever arms of ~60 m, and the box tunnels.

GROUND_BOX = wb.Box((50.0, 1.0, 50.0))  # top face at y = 1


def box_corners(half_extents, pos, rot):
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return (c * np.asarray(half_extents, float)) @ rotation_matrix(rot).T + np.asarray(pos, float)


def collide_both_orders(shape, pos, rot, other, other_pos, other_rot, margin):
    """(manifold, points on shape, points on other) for shape first and, unless other is a plane,
    for other first."""
    m = collide(shape, pos, rot, other, other_pos, other_rot, margin=margin)
    out = [(m, m.points_a, m.points_b)]
    if not isinstance(other, wb.Plane):
        m = collide(other, other_pos, other_rot, shape, pos, rot, margin=margin)
        out.append((m, m.points_b, m.points_a))
    return out


@pytest.mark.parametrize("pos", [(3.803, 2.19, -0.047), (4.368, 1.308, -0.583)])
@pytest.mark.parametrize("small_first", [True, False])
def test_box_on_one_corner_on_large_box(pos, small_first):
    q = np.array([-0.26525867, -0.33059821, -0.90384996, 0.05829278])
    q /= np.linalg.norm(q)
    corners = box_corners((1, 1, 1), pos, q)
    low = corners[np.argmin(corners[:, 1])]
    unit = wb.Box((1, 1, 1))
    if small_first:
        m = collide(unit, pos, q, GROUND_BOX, (0, 0, 0), IDENTITY, margin=0.1)
        pa, pb, normal = m.points_a, m.points_b, (0, -1, 0)
    else:
        m = collide(GROUND_BOX, (0, 0, 0), IDENTITY, unit, pos, q, margin=0.1)
        pa, pb, normal = m.points_b, m.points_a, (0, 1, 0)
    assert len(m) == 1
    assert_normal(m, normal)
    assert m.separations[0] == pytest.approx(low[1] - 1.0, abs=TOL)
    np.testing.assert_allclose(pa[0], low, atol=TOL)  # the corner itself ...
    np.testing.assert_allclose(pb[0], [low[0], 1.0, low[2]], atol=TOL)  # ... and below it


@pytest.mark.parametrize("ground", ["large box", "plane"])
@pytest.mark.parametrize("feature", ["vertex", "edge", "face"])
def test_small_box_resting_on_large_box_and_plane(ground, feature):
    """Random poses of a small box whose lowest corner, edge or face is 0-0.3 m into a large box
    (either order) or a plane: the deepest separation is the lowest corner's depth, every point lies
    on both surfaces and under the small box, and the deepest point is a lowest corner."""
    shape_g, top = (GROUND_BOX, 1.0) if ground == "large box" else (GROUND, 0.0)
    margin = 0.1
    rng = np.random.default_rng({"vertex": 11, "edge": 12, "face": 13}[feature])
    for _ in range(25):
        h = rng.uniform(0.3, 1.0, 3)
        yaw = quat((0, 1, 0), rng.uniform(0.0, 2.0 * math.pi))
        if feature == "vertex":
            q = random_quat(rng)
        elif feature == "edge":  # about a box axis: that axis' lowest edge is level
            q = quat_mul(yaw, quat(np.eye(3)[rng.integers(3)], rng.uniform(0.2, 1.3)))
        else:
            q = yaw
        depth = rng.uniform(0.0, 0.3)
        c0 = box_corners(h, (0, 0, 0), q)
        pos = np.array([rng.uniform(-10, 10), top - depth - c0[:, 1].min(), rng.uniform(-10, 10)])
        corners = c0 + pos
        lowest = corners[corners[:, 1] <= corners[:, 1].min() + 1.0e-4]
        lo, hi = corners[:, [0, 2]].min(axis=0) - 1.0e-3, corners[:, [0, 2]].max(axis=0) + 1.0e-3
        small = wb.Box(tuple(h))
        for m, p_small, p_ground in collide_both_orders(small, pos, q, shape_g, (0, 0, 0), IDENTITY,
                                                        margin):
            assert len(m) >= 1
            assert m.separations.min() == pytest.approx(-depth, abs=TOL)
            for x in p_small:
                assert abs(sdf(small, pos, q, x)) < 1.0e-3, "point off the small box's surface"
                assert np.all(x[[0, 2]] >= lo) and np.all(x[[0, 2]] <= hi), "outside the footprint"
                assert x[1] <= top + margin + 1.0e-3
            for x in p_ground:
                assert abs(sdf(shape_g, (0, 0, 0), IDENTITY, x)) < 1.0e-3, "point off the ground"
            deepest = p_small[np.argmin(m.separations)]
            assert np.min(np.linalg.norm(lowest - deepest, axis=1)) < 1.0e-3


def straddle_point_count(h, pos, q, margin):
    """The manifold size a small box straddling the large box's edge x = 50 (top y = 1) must get,
    from the geometry alone. Face down: its bottom face clipped by x <= 50 is a polygon of the k
    corners over the large box plus the 2 points where the outline crosses x = 50 (k + 2, or 4 when
    k = 4), of which at most 4 are kept. Edge down: the edge (or, when it overhangs, the large box's
    edge against the small box's lower face) clipped to a segment: 2 points, if within the margin."""
    corners = box_corners(h, pos, q)
    if sat_separation(np.asarray(h), pos, q, np.array(GROUND_BOX.half_extents), (0, 0, 0), IDENTITY) > margin:
        return 0
    face_down = abs(rotation_matrix(q)[:, np.argmax(np.abs(rotation_matrix(q)[1]))][1]) > 0.99
    if not face_down:
        return 2
    bottom = corners[np.argsort(corners[:, 1])[:4]]
    k = int(np.sum(bottom[:, 0] < 50.0))
    return 4 if k == 4 else min(k + 2, 4)


def test_small_box_straddling_large_box_edge():
    """Edge or face down, tilted within the feature tolerance, over the large box's edge x = 50: the
    deepest end overhangs, and no point may jump to the large box's corner."""
    rng = np.random.default_rng(14)
    counts = []
    for i in range(30):
        h = rng.uniform(0.3, 1.0, 3)
        base = quat((0, 0, 1), math.pi / 4) if i % 2 else quat((0, 1, 0), rng.uniform(0, 6))
        q = quat_mul(quat(rng.normal(size=3), rng.uniform(0.0, 0.04)), base)
        c0 = box_corners(h, (0, 0, 0), q)
        pos = np.array([50.0 + rng.uniform(-0.5, 0.5), 1.0 - rng.uniform(0.0, 0.3) - c0[:, 1].min(),
                        rng.uniform(-10, 10)])
        corners = c0 + pos
        lo, hi = corners[:, [0, 2]].min(axis=0) - 1.0e-3, corners[:, [0, 2]].max(axis=0) + 1.0e-3
        small = wb.Box(tuple(h))
        expected = straddle_point_count(h, pos, q, 0.1)
        counts.append(expected)
        for m, p_small, p_ground in collide_both_orders(small, pos, q, GROUND_BOX, (0, 0, 0),
                                                        IDENTITY, 0.1):
            # (a box whose corners all overhang may hang beside the large box, out of reach)
            assert len(m) == expected, f"case {i}"
            for x, y in zip(p_small, p_ground):
                assert abs(sdf(small, pos, q, x)) < 1.0e-3
                assert abs(sdf(GROUND_BOX, (0, 0, 0), IDENTITY, y)) < 1.0e-3
                assert np.all(x[[0, 2]] >= lo) and np.all(x[[0, 2]] <= hi)
    assert sorted(set(counts)) == [0, 2, 3, 4]  # every case occurs: out of reach, edge, 1-3 corners over


def sat_separation(ha, pa, qa, hb, pb, qb):
    Ra, Rb = rotation_matrix(qa), rotation_matrix(qb)
    d = np.asarray(pb, float) - np.asarray(pa, float)
    axes = [Ra[:, i] for i in range(3)] + [Rb[:, i] for i in range(3)]
    axes += [np.cross(Ra[:, i], Rb[:, j]) for i in range(3) for j in range(3)]
    best = -np.inf
    for L in axes:
        if np.linalg.norm(L) > 1.0e-6:
            L = L / np.linalg.norm(L)
            best = max(best, abs(L @ d) - np.abs(Ra.T @ L) @ ha - np.abs(Rb.T @ L) @ hb)
    return best


def test_two_small_rotated_boxes_points_within_both():
    """Random small boxes touching or 0-0.3 m into each other (both orders): points on both
    surfaces and within both boxes, deepest separation the SAT optimum (up to the face bias)."""
    rng = np.random.default_rng(15)
    for _ in range(40):
        ha, hb = rng.uniform(0.3, 1.0, 3), rng.uniform(0.3, 1.0, 3)
        qa, qb = random_quat(rng), random_quat(rng)
        pa = rng.uniform(-5, 5, 3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        lo, hi = 0.0, 4.0  # bisect the distance along d at which the boxes just touch
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if sat_separation(ha, pa, qa, hb, pa + mid * d, qb) > 0 else (mid, hi)
        pb = pa + (hi - rng.uniform(0.0, 0.3)) * d
        best = sat_separation(ha, pa, qa, hb, pb, qb)
        A, B = wb.Box(tuple(ha)), wb.Box(tuple(hb))
        for m, p_a, p_b in collide_both_orders(A, pa, qa, B, pb, qb, 0.05):
            assert len(m) >= 1
            assert best - 0.02 * abs(best) - 2.0e-4 <= m.separations.min() <= best + TOL
            for x, y, s in zip(p_a, p_b, m.separations):
                assert abs(sdf(A, pa, qa, x)) < 1.0e-3 and abs(sdf(B, pb, qb, y)) < 1.0e-3
                # within the other box: a clipped end of an incident edge tilted by up to
                # FEATURE_SIN (0.05) is carried |s| along n, so up to 0.05 |s| past its side
                slack = 1.0e-3 + 0.05 * abs(s)
                assert sdf(B, pb, qb, x) < max(s, 0.0) + slack
                assert sdf(A, pa, qa, y) < max(s, 0.0) + slack


@pytest.mark.parametrize("ground", ["large box", "plane", "large cylinder"])
def test_round_shapes_and_box_resting_on_large_grounds(ground):
    """The same failure looked for in the other pairs: capsules and cylinders at random poses
    0-0.3 m into a large box or a plane, and small boxes on a large cylinder's cap."""
    shape_g, top = {"large box": (GROUND_BOX, 1.0), "plane": (GROUND, 0.0),
                    "large cylinder": (wb.Cylinder(30.0, 1.0), 1.0)}[ground]
    rng = np.random.default_rng(16)
    for i in range(20):
        q = random_quat(rng)
        if i % 4 == 0:
            q = quat((0, 1, 0), rng.uniform(0, 6))  # upright
        elif i % 4 == 1:
            q = quat((rng.normal(), 0.0, rng.normal()), math.pi / 2)  # lying
        u = rotation_matrix(q)[:, 1]
        depth = rng.uniform(0.0, 0.3)
        shapes = [wb.Box(tuple(rng.uniform(0.3, 1.0, 3)))]
        if ground != "large cylinder":
            shapes += [wb.Capsule(rng.uniform(0.1, 0.5), rng.uniform(0.3, 1.0)),
                       wb.Cylinder(rng.uniform(0.3, 1.0), rng.uniform(0.3, 1.0))]
        for shape in shapes:
            if isinstance(shape, wb.Box):
                c0 = box_corners(shape.half_extents, (0, 0, 0), q)
                ext = np.abs(c0).max(axis=0)
            elif isinstance(shape, wb.Capsule):
                ext = shape.half_height * np.abs(u) + shape.radius
            else:
                ext = shape.half_height * np.abs(u) + shape.radius * np.sqrt(np.maximum(0, 1 - u * u))
            pos = np.array([rng.uniform(-10, 10), top - depth + ext[1], rng.uniform(-10, 10)])
            for m, p_s, p_g in collide_both_orders(shape, pos, q, shape_g, (0, 0, 0), IDENTITY, 0.1):
                assert len(m) >= 1
                assert m.separations.min() == pytest.approx(-depth, abs=2.0e-4)
                for x in p_s:
                    assert abs(sdf(shape, pos, q, x)) < 1.0e-3
                    assert np.all(np.abs(x - pos)[[0, 2]] <= ext[[0, 2]] + 1.0e-3)
                for x in p_g:
                    assert abs(sdf(shape_g, (0, 0, 0), IDENTITY, x)) < 1.0e-3


def test_box_plane_face_down_and_tilted():
    m = run(BOX, (0.3, 0.49, -0.2), quat((0, 1, 0), 0.3), GROUND, (0, 0, 0), IDENTITY)
    assert len(m) == 4
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    assert_normal(m, (0, -1, 0))
    # tilted 30 degrees about x: two vertices of the lowest edge touch
    q = quat((1, 0, 0), math.radians(30))
    low = 0.5 * (math.cos(math.radians(30)) + math.sin(math.radians(30)))
    m = run(BOX, (0, low - 0.002, 0), q, GROUND, (0, 0, 0), IDENTITY)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, -0.002, atol=TOL)


def test_box_plane_many_vertices_within_margin():
    # a tilted box with a huge margin: all 8 vertices qualify, 4 are kept: the deepest plus extremes
    q = quat((1, 0.3, 0), 0.2)
    pos = np.array([0.0, 0.6, 0.0])
    m = run(BOX, pos, q, GROUND, (0, 0, 0), IDENTITY, margin=5.0)
    assert len(m) == 4
    corners = np.array([[sx, sy, sz] for sx in (-.5, .5) for sy in (-.5, .5) for sz in (-.5, .5)])
    heights = (corners @ rotation_matrix(q).T + pos)[:, 1]
    assert m.separations.min() == pytest.approx(heights.min(), abs=TOL)
    # extremes: the kept points span a large part of the footprint (not 4 points of one edge)
    xz = m.points_b[:, [0, 2]]
    span = np.ptp(xz, axis=0)
    assert span.min() > 0.8


def test_box_cylinder_upright_on_box_face():
    for yaw in (0.0, 0.37):
        pos = (0.2, 0.5 + 0.5 - 0.01, 0.1)
        q = quat((0, 1, 0), yaw)
        m = run(CYLINDER, pos, q, BIG_BOX, (0, 0, 0), IDENTITY)
        assert len(m) == 4
        np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
        assert_normal(m, (0, -1, 0))
        # the points are the rim's ends of the cylinder's local x and z axes
        rim = np.array([[0.4, -0.5, 0], [-0.4, -0.5, 0], [0, -0.5, 0.4], [0, -0.5, -0.4]])
        assert_same_points(m.points_a, rim @ rotation_matrix(q).T + pos)


def test_box_standing_on_cylinder_cap():
    small = CUBE
    pos, q = (0.05, 0.5 + 0.2 - 0.01, 0.0), quat((0, 1, 0), 0.3)
    m = run(small, pos, q, CYLINDER, (0, 0, 0), IDENTITY)
    assert len(m) == 4
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    assert_normal(m, (0, -1, 0))
    corners = box_corners(small.half_extents, pos, q)
    assert_same_points(m.points_a, corners[corners[:, 1] < pos[1]])  # within the cap's radius 0.4


def test_box_cylinder_lying_on_its_side():
    side = quat((1, 0, 0), math.pi / 2)  # axis along z
    m = run(BIG_BOX, (0, 0, 0), IDENTITY, CYLINDER, (0.3, 0.5 + 0.4 - 0.01, 0.2), side)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    assert_normal(m, (0, 1, 0))
    np.testing.assert_allclose(np.sort(m.points_b[:, 2]), [-0.3, 0.7], atol=TOL)


def test_box_cylinder_tilted_on_rim():
    # tilted 30 degrees about x, resting on the lowest rim point 3 mm deep
    t = math.radians(30)
    q = quat((1, 0, 0), t)
    low = 0.5 * math.cos(t) + 0.4 * math.sin(t)
    m = run(BIG_BOX, (0, 0, 0), IDENTITY, CYLINDER, (0, 0.5 + low - 0.003, 0), q)
    assert len(m) == 1 and m.separations[0] == pytest.approx(-0.003, abs=TOL)
    assert_normal(m, (0, 1, 0))


def test_box_cylinder_side_beside_face_and_edge():
    # upright cylinder beside the box's +x face: the side line meets the face, 2 points
    gap = 0.01
    m = run(BOX, (0, 0, 0), IDENTITY, CYLINDER, (0.5 + 0.4 + gap, 0.3, 0.1), IDENTITY, margin=0.05)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, gap, atol=TOL)
    assert_normal(m, (1, 0, 0))
    # beside the vertical edge x = z = 0.5: the normal bisects the two faces
    c = np.array([0.5, 0.3, 0.5]) + (0.4 + gap) * np.array([1.0, 0.0, 1.0]) / SQRT2
    m = run(BOX, (0, 0, 0), IDENTITY, CYLINDER, c, IDENTITY, margin=0.05)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, gap, atol=TOL)
    assert_normal(m, (1, 0, 1))
    # the edge x = z = 0.5 where the cylinder (y in [-0.2, 0.8]) and the box (y <= 0.5) overlap
    assert_same_points(m.points_a, [[0.5, -0.2, 0.5], [0.5, 0.5, 0.5]])


# ------------------------------------------------------------------------------------------------
# cylinders


def test_cylinder_cylinder_stacked():
    small = wb.Cylinder(0.3, 0.2)
    m = run(small, (0.05, 0.5 + 0.2 - 0.01, 0.0), quat((0, 1, 0), 0.2), CYLINDER, (0, 0, 0), IDENTITY)
    assert len(m) == 4
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    assert_normal(m, (0, -1, 0))
    # the small rim lies inside the large cap: 4 points on it, two perpendicular diameters
    r = m.points_a[:, [0, 2]] - [0.05, 0.0]
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 0.3, atol=TOL)
    np.testing.assert_allclose(np.sort(np.abs(r @ r.T).ravel())[:8], 0.0, atol=1e-3)  # 4 right angles
    np.testing.assert_allclose(r.sum(axis=0), 0.0, atol=TOL)


def test_cylinder_cylinder_side_by_side():
    side = quat((1, 0, 0), math.pi / 2)
    m = run(CYLINDER, (0, 0, 0), side, CYLINDER, (0.56, 0.56, 0.1), side)
    d = math.hypot(0.56, 0.56)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, d - 0.8, atol=TOL)
    assert_normal(m, (1, 1, 0))


def test_cylinder_cylinder_crossed():
    qa = quat((1, 0, 0), math.pi / 2)  # along z
    qb = quat((0, 0, 1), math.pi / 2)  # along x
    m = run(CYLINDER, (0, 0, 0), qa, CYLINDER, (0.1, 0.79, 0.05), qb)
    assert len(m) == 1 and m.separations[0] == pytest.approx(-0.01, abs=TOL)
    assert_normal(m, (0, 1, 0))


def test_cylinder_plane_upright_and_on_side():
    m = run(CYLINDER, (0.1, 0.49, 0.2), quat((0, 1, 0), 0.5), GROUND, (0, 0, 0), IDENTITY)
    assert len(m) == 4
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    np.testing.assert_allclose(np.linalg.norm(m.points_a[:, [0, 2]] - [0.1, 0.2], axis=1), 0.4, atol=TOL)
    assert_normal(m, (0, -1, 0))
    m = run(CYLINDER, (0.1, 0.39, 0.2), quat((1, 0, 0), math.pi / 2), GROUND, (0, 0, 0), IDENTITY)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, -0.01, atol=TOL)
    np.testing.assert_allclose(np.sort(m.points_a[:, 2]), [-0.3, 0.7], atol=TOL)


def test_cylinder_plane_tilted():
    t = math.radians(20)
    q = quat((0, 0, 1), t)
    low = 0.5 * math.cos(t) + 0.4 * math.sin(t)
    m = run(GROUND, (0, 0, 0), IDENTITY, CYLINDER, (0, low - 0.004, 0), q)
    assert len(m) == 1 and m.separations[0] == pytest.approx(-0.004, abs=TOL)
    assert_normal(m, (0, 1, 0))


def test_plane_plane_and_free_slots_give_nothing():
    m = collide(GROUND, (0, 0, 0), IDENTITY, wb.Plane((0, -1, 0), 1.0), (0, 0, 0), IDENTITY, margin=1.0)
    assert len(m) == 0
    # a free slot (type -1) through the batch launch
    out = _launch_batch(
        [(0, 1), (0, 2)], types=[0, -1, 1],
        params=[(0.5, 0.5, 0.5, 0), (0, 0, 0, 0), (0.5, 0, 0, 0)],
        positions=[(0, 0, 0), (0, 0, 0), (0, 0.9, 0)], margin=0.1,
    )
    assert out["count"][0] == 0 and out["count"][1] == 1


# ------------------------------------------------------------------------------------------------
# properties over every pair

ON_SIDE = tuple(quat((1, 0, 0), math.pi / 2))
LYING = tuple(quat((0, 0, 1), math.pi / 2))
TILT = tuple(quat((1, 1, 0), 0.4))

# (shape a, pose a, shape b, pose b, unit direction from a to b along which b is moved to set a gap)
PAIRS = {
    "sphere-sphere": (SPHERE, (0, 0, 0), TILT, wb.Sphere(0.3), (0.0, 0.7, 0.0), IDENTITY, (0, 1, 0)),
    "sphere-plane": (SPHERE, (0, 0.4, 0), TILT, GROUND, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "sphere-box": (SPHERE, (0.1, 0.9, 0), IDENTITY, BOX, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "sphere-capsule": (SPHERE, (0, 0.65, 0), IDENTITY, CAPSULE, (0, 0, 0), LYING, (0, -1, 0)),
    "sphere-cylinder": (SPHERE, (0.8, 0.1, 0), IDENTITY, CYLINDER, (0, 0, 0), IDENTITY, (-1, 0, 0)),
    "capsule-capsule": (CAPSULE, (0, 0, 0), LYING, CAPSULE, (0.2, 0.5, 0), LYING, (0, 1, 0)),
    "capsule-plane": (CAPSULE, (0, 0.25, 0), LYING, GROUND, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "capsule-box": (CAPSULE, (0.2, 0.75, 0), LYING, BIG_BOX, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "capsule-cylinder": (CAPSULE, (0, 0, 0), IDENTITY, CYLINDER, (0.65, 0, 0), IDENTITY, (1, 0, 0)),
    "box-box": (SMALL_BOX, (0.2, 0.7, 0), IDENTITY, BIG_BOX, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "box-plane": (BOX, (0, 0.5, 0), IDENTITY, GROUND, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "box-cylinder": (BOX, (0, 1.0, 0), IDENTITY, CYLINDER, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "cylinder-cylinder": (CYLINDER, (0, 0, 0), ON_SIDE, CYLINDER, (0, 0.8, 0), ON_SIDE, (0, 1, 0)),
    "cylinder-plane": (CYLINDER, (0, 0.5, 0), IDENTITY, GROUND, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "cone-plane": (CONE, (0, 0.3, 0), IDENTITY, GROUND, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "cone-box": (CONE, (0.1, 0.8, 0), IDENTITY, BIG_BOX, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "sphere-cone": (SPHERE, (0.1, -0.7, 0), IDENTITY, CONE, (0, 0, 0), IDENTITY, (0, 1, 0)),
    "capsule-cone": (CAPSULE, (0, -0.55, 0), LYING, CONE, (0, 0, 0), IDENTITY, (0, 1, 0)),
    "cylinder-cone": (CYLINDER, (0, 0, 0), IDENTITY, CONE, (0, 0.8, 0), IDENTITY, (0, 1, 0)),
    "cone-cone": (CONE, (0, 0, 0), (1.0, 0.0, 0.0, 0.0), CONE, (0, 0.6, 0), IDENTITY, (0, 1, 0)),
    "hull-plane": (HULL, (0, 0.3, 0), IDENTITY, GROUND, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "hull-box": (HULL, (0.1, 0.8, 0), IDENTITY, BIG_BOX, (0, 0, 0), IDENTITY, (0, -1, 0)),
    "sphere-hull": (SPHERE, (0.1, -0.7, 0), IDENTITY, HULL, (0, 0, 0), IDENTITY, (0, 1, 0)),
    "capsule-hull": (CAPSULE, (0, -0.55, 0), LYING, HULL, (0, 0, 0), IDENTITY, (0, 1, 0)),
    "cylinder-hull": (CYLINDER, (0, 0, 0), IDENTITY, HULL, (0, 0.8, 0), IDENTITY, (0, 1, 0)),
    "cone-hull": (CONE, (0, 0, 0), IDENTITY, HULL, (0.05, 1.2, 0), IDENTITY, (0, 1, 0)),
    "hull-hull": (HULL, (0, 0, 0), IDENTITY, HULL, (0.1, 0.6, 0), IDENTITY, (0, 1, 0)),
    "hull-hull on a side face": (HULL, (0, 0, 0), IDENTITY, HULL, (0.4 * math.cos(math.pi / 8) * 2, 0.1, 0),
                                 IDENTITY, (1, 0, 0)),
}


# points per manifold at the touching poses: one for a sphere, a segment's two ends for a capsule's
# side or two cylinders lying side by side, a face's (or a cap's) four for the rest
PAIR_POINTS = {
    "sphere-sphere": 1, "sphere-plane": 1, "sphere-box": 1, "sphere-capsule": 1, "sphere-cylinder": 1,
    "capsule-capsule": 2, "capsule-plane": 2, "capsule-box": 2, "capsule-cylinder": 2, "box-box": 4,
    "box-plane": 4, "box-cylinder": 4, "cylinder-cylinder": 2, "cylinder-plane": 4, "cone-plane": 4,
    "cone-box": 4, "sphere-cone": 1, "capsule-cone": 2, "cylinder-cone": 4, "cone-cone": 4,
    "hull-plane": 4, "hull-box": 4, "sphere-hull": 1, "capsule-hull": 2, "cylinder-hull": 4, "cone-hull": 1,
    "hull-hull": 4, "hull-hull on a side face": 4,
}


def _posed(name, gap):
    sa, pa, qa, sb, pb, qb, d = PAIRS[name]
    return sa, np.array(pa, float), qa, sb, np.array(pb, float) + gap * np.array(d, float), qb


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_margin_rule_and_gap(name):
    """Touching poses moved 1 cm apart along the contact normal: points only when the margin
    exceeds the gap, and then with separation = gap and the normal along the move."""
    gap = 0.01
    sa, pa, qa, sb, pb, qb = _posed(name, gap)
    assert len(run(sa, pa, qa, sb, pb, qb, margin=0.005)) == 0
    assert len(run(sa, pa, qa, sb, pb, qb, margin=0.0)) == 0
    m = run(sa, pa, qa, sb, pb, qb, margin=0.02)
    assert len(m) >= 1
    np.testing.assert_allclose(m.separations, gap, atol=TOL)
    assert_normal(m, PAIRS[name][6])
    # and pushed 1 cm into each other: penetration, found with a zero margin
    sa, pa, qa, sb, pb, qb = _posed(name, -gap)
    m = run(sa, pa, qa, sb, pb, qb, margin=0.0)
    assert len(m) >= 1
    np.testing.assert_allclose(m.separations, -gap, atol=TOL)
    assert_normal(m, PAIRS[name][6])


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_swap_symmetry(name):
    sa, pa, qa, sb, pb, qb = _posed(name, -0.005)
    m1 = run(sa, pa, qa, sb, pb, qb)
    m2 = run(sb, pb, qb, sa, pa, qa)
    # both against the closed form (pushed 5 mm together along d), then against each other
    assert len(m1) == len(m2) == PAIR_POINTS[name]
    assert_normal(m1, PAIRS[name][6])
    assert_normal(m2, -np.asarray(PAIRS[name][6], float))
    np.testing.assert_allclose(m1.separations, -0.005, atol=TOL)
    np.testing.assert_allclose(m2.separations, -0.005, atol=TOL)
    for p in m1.points_a:  # a's points of the first call are b's points of the second
        assert np.min(np.linalg.norm(m2.points_b - p, axis=1)) < TOL
    for p in m1.points_b:
        assert np.min(np.linalg.norm(m2.points_a - p, axis=1)) < TOL


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_rotated_pair_follows_the_frame(name):
    """The whole scene rotated and moved: the same separations, the normal rotated with it."""
    sa, pa, qa, sb, pb, qb = _posed(name, -0.005)
    q = quat((0.2, 1.0, -0.4), 1.1)
    R = rotation_matrix(q)
    t = np.array([3.0, -2.0, 5.0])
    # against the closed form in the moved frame (run() checks the points on both surfaces there)
    m1 = run(sa, R @ pa + t, quat_mul(q, qa), sb, R @ pb + t, quat_mul(q, qb))
    assert len(m1) == PAIR_POINTS[name]
    np.testing.assert_allclose(m1.separations, -0.005, atol=TOL)
    assert_normal(m1, R @ np.asarray(PAIRS[name][6], float))


# a cone lying on its side: turned about z so that its side line (rim (r, -h/2) to apex (0, 1.5 h))
# lies along x, the centroid that line's distance above the ground
_tilt = math.atan2(CONE.radius, 2 * CONE.half_height)  # the side's angle to the axis
CONE_ON_SIDE = tuple(quat((0, 0, 1), math.pi / 2 + _tilt))
CONE_SIDE_HEIGHT = 1.5 * CONE.half_height * math.sin(_tilt)  # the apex's distance times sin of the side's angle


def test_cone_lying_on_its_side_touches_along_the_side_line():
    m = run(CONE, (0, CONE_SIDE_HEIGHT - 0.005, 0), CONE_ON_SIDE, GROUND, (0, 0, 0), IDENTITY)
    assert len(m) == 2
    np.testing.assert_allclose(m.separations, -0.005, atol=TOL)
    apex = rotation_matrix(CONE_ON_SIDE) @ (0, 1.5 * CONE.half_height, 0) + (0, CONE_SIDE_HEIGHT - 0.005, 0)
    assert np.min(np.linalg.norm(m.points_a - apex, axis=1)) < TOL  # one end at the apex, one at the rim
    assert_normal(m, (0, -1, 0))


STABILITY_CASES = {
    "box on box": (SMALL_BOX, (0.2, 0.69, 0), IDENTITY, BIG_BOX, (0, 0, 0), IDENTITY),
    "equal boxes stacked": (BOX, (0, 0.995, 0), IDENTITY, BOX, (0, 0, 0), IDENTITY),
    "box edge down": (BOX, (0.3, 0.5 + 0.5 * SQRT2 - 0.01, 0), tuple(quat((0, 0, 1), math.pi / 4)),
                      BIG_BOX, (0, 0, 0), IDENTITY),
    "box on plane": (BOX, (0, 0.49, 0), IDENTITY, GROUND, (0, 0, 0), IDENTITY),
    "capsule on plane": (CAPSULE, (0, 0.24, 0), LYING, GROUND, (0, 0, 0), IDENTITY),
    "capsule on box": (CAPSULE, (0.2, 0.74, 0), LYING, BIG_BOX, (0, 0, 0), IDENTITY),
    "capsules parallel": (CAPSULE, (0.2, 0.49, 0), LYING, CAPSULE, (0, 0, 0), LYING),
    "cylinder upright on box": (CYLINDER, (0.1, 0.99, 0), IDENTITY, BIG_BOX, (0, 0, 0), IDENTITY),
    "cylinder on its side on box": (CYLINDER, (0.1, 0.89, 0), ON_SIDE, BIG_BOX, (0, 0, 0), IDENTITY),
    "box on cylinder cap": (CUBE, (0, 0.69, 0), IDENTITY, CYLINDER, (0, 0, 0), IDENTITY),
    "cylinder upright on plane": (CYLINDER, (0, 0.49, 0), IDENTITY, GROUND, (0, 0, 0), IDENTITY),
    "cylinder on its side on plane": (CYLINDER, (0, 0.39, 0), ON_SIDE, GROUND, (0, 0, 0), IDENTITY),
    "cone upright on plane": (CONE, (0, 0.29, 0), IDENTITY, GROUND, (0, 0, 0), IDENTITY),
    "cone on box": (CONE, (0.1, 0.79, 0), IDENTITY, BIG_BOX, (0, 0, 0), IDENTITY),
    "cone on its side on plane": (CONE, (0, CONE_SIDE_HEIGHT - 0.01, 0), CONE_ON_SIDE, GROUND, (0, 0, 0), IDENTITY),
}


@pytest.mark.parametrize("name", sorted(STABILITY_CASES))
def test_feature_ids_stable_under_tiny_perturbation(name):
    sa, pa, qa, sb, pb, qb = STABILITY_CASES[name]
    m0 = run(sa, pa, qa, sb, pb, qb)
    assert len(m0) >= 2
    rng = np.random.default_rng(5)
    for _ in range(4):
        dq = quat(rng.normal(size=3), 2.0e-5)
        m1 = run(sa, np.array(pa) + rng.uniform(-2e-6, 2e-6, 3), quat_mul(dq, qa), sb, pb, qb)
        assert sorted(m1.features.tolist()) == sorted(m0.features.tolist())


def test_manifold_sizes():
    assert len(run(SMALL_BOX, (0.2, 0.69, 0), IDENTITY, BIG_BOX, (0, 0, 0), IDENTITY)) == 4
    assert len(run(BOX, (0, 0.49, 0), IDENTITY, GROUND, (0, 0, 0), IDENTITY)) == 4
    assert len(run(CAPSULE, (0, 0.24, 0), LYING, GROUND, (0, 0, 0), IDENTITY)) == 2
    assert len(run(CYLINDER, (0.1, 0.99, 0), IDENTITY, BIG_BOX, (0, 0, 0), IDENTITY)) == 4


def test_far_from_origin():
    # geometry is computed relative to body a, so 1 km away a 1 cm overlap still reads as 1 cm
    base = np.array([1000.0, 20.0, -1000.0])
    m = collide(CYLINDER, base + (0.1, 0.99, 0), IDENTITY, BIG_BOX, base, IDENTITY, margin=0.02)
    assert len(m) == 4
    np.testing.assert_allclose(m.separations, -0.01, atol=2e-4)
    rim = np.array([[0.5, 0.49, 0], [-0.3, 0.49, 0], [0.1, 0.49, 0.4], [0.1, 0.49, -0.4]])
    assert_same_points(m.points_a, rim + base, tol=2e-4)  # float32 at 1 km (ulp 6e-5): measured 4.9e-5


def test_deep_random_overlaps_stay_finite():
    """Deep overlaps, coincident centres, parallel axes: finite, consistent output. (Points of deep
    overlaps need not lie on both surfaces, so only the invariants are checked.)"""
    rng = np.random.default_rng(6)
    shapes = [BOX, SPHERE, CAPSULE, CYLINDER, GROUND, wb.Box((0.05, 1.0, 0.3))]
    for _ in range(60):
        sa, sb = shapes[rng.integers(len(shapes))], shapes[rng.integers(len(shapes))]
        # centres within 2.5 cm (inside every shape's inscribed ball), sometimes coincident
        pa = rng.uniform(-0.025, 0.025, 3) * rng.integers(0, 2)
        qb = random_quat(rng) if rng.random() < 0.7 else IDENTITY
        qa = random_quat(rng) if rng.random() < 0.7 else IDENTITY
        m = collide(sa, pa, qa, sb, np.zeros(3), qb, margin=0.1)
        for arr in (m.normal, m.points_a, m.points_b, m.separations):
            assert np.all(np.isfinite(arr))
        if isinstance(sa, wb.Plane) and isinstance(sb, wb.Plane):
            assert len(m) == 0
            continue
        assert len(m) >= 1, "overlapping shapes must touch"
        assert abs(np.linalg.norm(m.normal) - 1.0) < 1e-5
        assert np.all(m.separations < 0.1)
        for pa_, pb_, s in zip(m.points_a, m.points_b, m.separations):
            np.testing.assert_allclose(pb_ - pa_, s * m.normal, atol=TOL)


# ------------------------------------------------------------------------------------------------
# host API


def test_collide_validates_input():
    with pytest.raises(InvalidArgumentError):
        collide("box", (0, 0, 0), IDENTITY, BOX, (0, 0, 0), IDENTITY)
    with pytest.raises(InvalidArgumentError):
        collide(BOX, (0, 0), IDENTITY, BOX, (0, 0, 0), IDENTITY)
    with pytest.raises(InvalidArgumentError):
        collide(BOX, (0, 0, float("nan")), IDENTITY, BOX, (0, 0, 0), IDENTITY)
    with pytest.raises(InvalidArgumentError):
        collide(BOX, (0, 0, 0), (0, 0, 0, 2), BOX, (0, 0, 0), IDENTITY)
    with pytest.raises(InvalidArgumentError):
        collide(BOX, (0, 0, 0), IDENTITY, BOX, (0, 0, 0), IDENTITY, margin=-1.0)


def _launch_batch(pairs, types, params, positions, margin, rotations=None, capacity=None, count=None):
    n = len(pairs)
    capacity = capacity or n
    rotations = rotations or [IDENTITY] * len(types)
    pair_buf = np.zeros((capacity, 2), np.int32)
    pair_buf[:n] = pairs
    arrays = dict(
        manifold_point_count=wp.full(capacity, -7, dtype=int, device="cpu"),
        manifold_normal=wp.zeros(capacity, dtype=wp.vec3, device="cpu"),
        contact_point_a=wp.zeros(4 * capacity, dtype=wp.vec3, device="cpu"),
        contact_point_b=wp.zeros(4 * capacity, dtype=wp.vec3, device="cpu"),
        contact_separation=wp.zeros(4 * capacity, dtype=float, device="cpu"),
        contact_feature=wp.zeros(4 * capacity, dtype=int, device="cpu"),
    )
    launch_pairs(
        wp.array([n if count is None else count], dtype=int, device="cpu"),
        wp.array(pair_buf, dtype=wp.vec2i, device="cpu"),
        wp.full(capacity, margin, dtype=float, device="cpu"),
        wp.array(np.array(positions, np.float32), dtype=wp.vec3, device="cpu"),
        wp.array(np.array(rotations, np.float32), dtype=wp.quat, device="cpu"),
        wp.array(np.array(types, np.int32), dtype=int, device="cpu"),
        wp.array(np.array(params, np.float32), dtype=wp.vec4, device="cpu"),
        pack([], "cpu"),
        **arrays,
    )
    return {
        "count": arrays["manifold_point_count"].numpy(),
        "normal": arrays["manifold_normal"].numpy(),
        "separation": arrays["contact_separation"].numpy().reshape(capacity, 4),
        "point_a": arrays["contact_point_a"].numpy().reshape(capacity, 4, 3),
    }


def test_batch_launch_matches_the_closed_forms_and_respects_pair_count():
    shapes = [BIG_BOX, SMALL_BOX, CYLINDER, SPHERE, GROUND]
    positions = [(0, 0, 0), (0.2, 0.69, 0), (1.5, 0.99, 0), (-1.0, 0.85, 0.5), (0, -0.5, 0)]
    yaw = quat((0, 1, 0), 0.3)
    rotations = [IDENTITY, tuple(yaw), IDENTITY, IDENTITY, IDENTITY]
    pairs = [(0, 1), (2, 0), (0, 3), (4, 0), (1, 2)]
    out = _launch_batch(pairs, [s.type_id for s in shapes], [s.params() for s in shapes], positions,
                        0.02, rotations=rotations, capacity=8, count=4)
    small = box_corners(SMALL_BOX.half_extents, positions[1], yaw)
    expected = [  # (points, normal a -> b, separation, points on a), from the poses
        (4, (0, 1, 0), -0.01, small[small[:, 1] < 0.6] * [1, 0, 1] + [0, 0.5, 0]),  # small box's corners
        (4, (0, -1, 0), -0.01, [[1.9, 0.49, 0], [1.1, 0.49, 0], [1.5, 0.49, 0.4], [1.5, 0.49, -0.4]]),  # rim
        (1, (0, 1, 0), -0.05, [[-1.0, 0.5, 0.5]]),  # under the sphere's centre
        (4, (0, 1, 0), 0.0, None),  # the plane's points under the big box's corners
    ]
    for p, (k, normal, sep, points_a) in enumerate(expected):
        assert out["count"][p] == k
        np.testing.assert_allclose(out["normal"][p], normal, atol=TOL)
        np.testing.assert_allclose(out["separation"][p, :k], sep, atol=TOL)
        if points_a is not None:
            assert_same_points(out["point_a"][p, :k], points_a)
    corners = box_corners(BIG_BOX.half_extents, (0, 0, 0), IDENTITY)
    assert_same_points(out["point_a"][3, :4], corners[corners[:, 1] < 0])  # (plane level = box bottom)
    # threads at and beyond pair_count leave their slots alone
    assert np.all(out["count"][4:] == -7)


# ---------------------------------------------------------------------------------------------
# Manifold reuse inside a world step (kernels/narrowphase/dispatch.reuse_manifolds)

def _fresh_manifold(world, ia, ib):
    """The narrowphase run afresh on the bodies' current poses (the world's own margin is not
    needed: the resting points have separation <= 0)."""
    shapes = {b.index: b.shape for b in world.bodies}
    pos, rot = world.get_positions(), world.get_rotations()
    slot = {b.index: k for k, b in enumerate(world.bodies)}
    return collide(shapes[ia], pos[slot[ia]], rot[slot[ia]], shapes[ib], pos[slot[ib]], rot[slot[ib]], margin=0.01)


def test_resting_manifolds_are_reused_and_match_a_fresh_narrowphase():
    w = wb.World(sleeping=False)
    t = wb.scenes.tower(w, 5)
    for _ in range(120):
        w.step(1 / 60)
    c = w.contacts_buffers
    n = int(c.pair_count.numpy()[0])
    active = c.manifold_point_count.numpy()[:n] > 0
    assert active.sum() == 5
    assert np.all(c.manifold_cached.numpy()[:n][active] == 1)  # at rest: nothing recomputed
    # what the step used (measured at the step start) against the narrowphase at those poses
    got = w.contacts()
    for a, b in {(int(a), int(b)) for a, b in zip(got.body_a, got.body_b)}:
        rows = (got.body_a == a) & (got.body_b == b)
        fresh = _fresh_manifold(w, a, b)
        assert len(fresh) == rows.sum() == 4
        np.testing.assert_allclose(np.sort(got.separation[rows]), np.sort(fresh.separations), atol=2e-4)
        np.testing.assert_allclose(got.normal[rows][0], fresh.normal, atol=2e-3)
    assert t.max_drift(w) < 0.01


def test_moving_pairs_are_recomputed_and_slots_reused_by_another_shape_are_not_stale():
    w = wb.World(sleeping=False)
    wb.scenes.ground(w)
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0))
    for _ in range(30):
        w.step(1 / 60)
    box.linear_velocity = (3.0, 0.0, 0.0)  # slides 5 cm a step: past the 1 mm tolerance
    w.step(1 / 60)  # measured at the step start, before it moved
    w.step(1 / 60)
    c = w.contacts_buffers
    n = int(c.pair_count.numpy()[0])
    assert np.all(c.manifold_cached.numpy()[:n] == 0)
    # a sphere takes the destroyed box's slot at the same pose: its contact is a sphere's
    box.linear_velocity = (0.0, 0.0, 0.0)
    for _ in range(30):
        w.step(1 / 60)
    assert np.all(c.manifold_cached.numpy()[:int(c.pair_count.numpy()[0])] == 1)
    slot, where, turn = box.index, box.position, box.rotation
    w.destroy_body(box)
    fresh = w.create_body(wb.Sphere(0.5), mass=1.0, position=(-5.0, 3.0, 0.0))  # falls far away
    assert fresh.index != slot  # a freed slot takes a new body only after a step stored the pairs ...
    w.step(1 / 60)
    ball = w.create_body(wb.Sphere(0.5), mass=1.0, position=where, rotation=turn)
    assert ball.index == slot  # ... after which the same slot and pose must not serve the box's manifold
    w.step(1 / 60)
    got = w.contacts()
    assert len(got) == 1
    assert got.separation[0] == pytest.approx(0.0, abs=2e-3)


def test_a_slot_freed_while_nothing_is_awake_never_serves_its_old_manifold():
    """A step with nothing awake stores no pair history, so the last stored pairs still name the
    destroyed box's slot: a sphere created at its pose afterwards must get a sphere's contact."""
    w = wb.World()
    wb.scenes.ground(w)
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0))
    for _ in range(240):
        w.step(1 / 60)
    assert w.awake_count == 0
    where, turn = box.position, box.rotation
    w.destroy_body(box)
    w.step(1 / 60)  # nothing is awake: no pairs are stored
    ball = w.create_body(wb.Sphere(0.5), mass=1.0, position=where, rotation=turn)
    w.step(1 / 60)
    got = w.contacts()
    assert len(got) == 1 and got.body_a[0] == ball.index
    assert got.separation[0] == pytest.approx(0.0, abs=2e-3)


def test_apart_pairs_skipped_by_the_cache_never_miss_a_contact():
    """A box creeping (and turning) toward a static one: whenever the narrowphase, run afresh on
    the step-start poses, finds a point within the speculative distance, the step's contacts (apart
    pairs are skipped while they provably cannot be that close) hold that pair too."""
    w = wb.World(gravity=(0.0, 0.0, 0.0), sleeping=False)
    wall = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=0.0, position=(0.0, 0.0, 0.0))
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(1.06, 0.0, 0.0))
    box.linear_velocity = (-0.03, 0.0, 0.0)
    box.angular_velocity = (0.0, 0.0, 0.05)
    skipped, seen = 0, 0
    for _ in range(150):
        fresh = collide(box.shape, box.position, box.rotation, wall.shape, wall.position, wall.rotation,
                        margin=0.02)
        gap = box_corners(box.shape.half_extents, box.position, box.rotation)[:, 0].min() - 0.5
        w.step(1 / 60)
        c = w.contacts_buffers
        n = int(c.pair_count.numpy()[0])
        got = w.contacts()
        if n and c.manifold_point_count.numpy()[0] == 0:
            skipped += int(c.manifold_cached.numpy()[0])
        if len(fresh):
            seen += 1
            # the box turns about z only: its lowest-x edge against the wall's face x = 0.5
            assert fresh.separations.min() == pytest.approx(gap, abs=1e-4)
            assert len(got) > 0, "a contact the narrowphase finds was skipped"
            assert got.separation.min() == pytest.approx(fresh.separations.min(), abs=1e-4)
    assert skipped > 10 and seen > 10  # the cache did skip the pair while apart, and it touched


def test_a_ball_spinning_in_place_on_a_body_does_not_keep_its_contact_points():
    """The ball (b of the pair: the box owns it) turns in place: its centre stays put, but cached
    points fixed in the ball would swing with it and pump its spin. Reuse must measure how far
    b's points moved (|Δx| + Δθ·lever), not only b's centre."""
    w = wb.World(sleeping=False)
    wb.scenes.ground(w, friction=0.0)
    w.create_body(wb.Box((2.0, 0.5, 2.0)), mass=10.0, position=(0.0, 0.5, 0.0), friction=0.0)
    ball = w.create_body(wb.Sphere(0.5), mass=1.0, position=(0.0, 1.5, 0.0), friction=0.0)
    for _ in range(60):
        w.step(1 / 60)
    ball.angular_velocity = (0.0, 0.0, 1.0)
    for _ in range(240):
        w.step(1 / 60)
    assert ball.angular_velocity[2] == pytest.approx(1.0, abs=0.01)  # frictionless: spin is kept
    assert ball.position[1] == pytest.approx(1.5, abs=1e-3)


def test_a_reused_manifold_keeps_every_point_within_the_margin():
    """Reusing a resting pair's manifold re-measures each point along a normal turned with body a
    and puts a's point back on b's: the small turns of a resting pile ratcheted the separation up
    (measured: a point past the margin after 71 steps of this pile; in the 10^5-step soak a pair of
    boxes drifted to 1e37 m and overflowed the solver rows to NaN). A reused manifold must hold
    what the narrowphase's does: every point closer than the pair's margin."""
    w = wb.World(sleeping=False)
    wb.scenes.pile(w, 300, inner_half=5.0, seed=0)
    reused = 0
    for k in range(600):
        w.step(1 / 60)
        if k % 5:
            continue
        cb = w.contacts_buffers
        n = int(cb.pair_count.numpy()[0])
        count = cb.manifold_point_count.numpy()[:n]
        valid = (np.arange(4 * n) % 4) < np.repeat(count, 4)
        sep = cb.contact_separation.numpy()[: 4 * n][valid]
        margin = np.repeat(cb.pair_margin.numpy()[:n], 4)[valid]
        assert np.all(sep < margin + 1e-5), f"step {k + 1}: a point {sep.max():.5f} m apart, margin {margin.max()}"
        reused += int(cb.manifold_cached.numpy()[:n].sum())
    assert reused > 1000  # the reuse path ran


@pytest.mark.parametrize("inside", ["box", "sphere"])
def test_a_small_body_deep_inside_a_huge_one_keeps_its_points_on_itself(inside):
    """A small body deep inside a huge static one gets its point as the huge one's surface point
    minus the depth, both ~1e17 m (float32 spacing 1e10 m): the point came out 2.5e11 m from a
    needle's centre, and the angular rows of that lever arm overflowed the solver to NaN (fuzz seed
    23: a 1 mm × 2.4 m needle at 5e10 m inside a 1e18 m box). Each point must lie on its own body:
    within its bounding sphere."""
    w = wb.World(sleeping=False)
    big = wb.Box((5.4e17, 1e18, 1e18)) if inside == "box" else wb.Sphere(1e18)
    w.create_body(big, mass=0.0, position=(-0.27, 2.5, 5.7))
    needle = w.create_body(wb.Cylinder(0.001, 1.1758), mass=1.0, position=(2.33e9, 3.90e10, -5.34e10),
                           rotation=(0.629, -0.194, 0.328, -0.678), linear_velocity=(1.8e3, 1.9e4, 2.8e4))
    for _ in range(10):
        w.step(1 / 60)
        cb = w.contacts_buffers
        n = int(cb.pair_count.numpy()[0])
        assert n == 1 and cb.manifold_point_count.numpy()[0] > 0
        pairs = cb.pairs.numpy()[0]
        own = cb.contact_point_a if pairs[0] == needle.index else cb.contact_point_b
        points = own.numpy()[: cb.manifold_point_count.numpy()[0]].astype(np.float64)
        reach = np.linalg.norm(points - np.asarray(needle.position, np.float64), axis=1)
        # float32 spacing of the needle's own coordinates (5e10 m) is 4 km: that is the precision
        assert reach.max() < 1.2 + 1e4, reach
        assert np.all(np.isfinite(needle.linear_velocity)) and np.all(np.isfinite(needle.angular_velocity))
