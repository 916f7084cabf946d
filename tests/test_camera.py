"""Camera (issue 5): picking rays, projection, OpenGL matrices, orbit/zoom, validation."""

import math

import numpy as np
import pytest

import warpbody as wb


def _cam(**kw):
    args = dict(position=(3.0, 4.0, 12.0), target=(0.5, 1.0, -1.0), up=(0.0, 1.0, 0.0), fov_y=55.0,
                near=0.2, far=300.0, width=640, height=400)
    args.update(kw)
    return wb.Camera(**args)


def test_ray_through_image_centre_is_the_forward_axis():
    cam = _cam()
    a, b = cam.picking_ray(cam.width / 2, cam.height / 2)
    fwd = (cam.target - cam.position) / np.linalg.norm(cam.target - cam.position)
    assert np.allclose(a, cam.position)
    assert np.allclose(b, cam.position + cam.far * fwd)
    assert np.allclose(cam.forward, fwd)
    right, up, f = cam.basis
    assert np.allclose(np.array([right, up, f]) @ np.array([right, up, f]).T, np.eye(3), atol=1e-12)
    assert np.dot(up, [0, 1, 0]) > 0 and np.allclose(np.cross(right, up), -f)  # right-handed: looks down -z


def test_edge_rays_span_the_field_of_view():
    cam = _cam()
    for x, y, half_angle in ((cam.width / 2, 0.0, cam.fov_y / 2),
                             (0.0, cam.height / 2, math.degrees(math.atan(cam.tan_half_fov[0])))):
        a, b = cam.picking_ray(x, y)
        d = (b - a) / np.linalg.norm(b - a)
        assert math.degrees(math.acos(np.dot(d, cam.forward))) == pytest.approx(half_angle, abs=1e-9)
    # top edge is up, left edge is left (pixel y grows downward)
    right, up, _ = cam.basis
    assert np.dot(cam.picking_ray(cam.width / 2, 0)[1] - cam.position, up) > 0
    assert np.dot(cam.picking_ray(0, cam.height / 2)[1] - cam.position, right) < 0
    assert cam.tan_half_fov[0] == pytest.approx(cam.tan_half_fov[1] * 640 / 400)


def test_project_inverts_picking_ray(rng):
    cam = _cam()
    x = rng.uniform(0, cam.width, 500)
    y = rng.uniform(0, cam.height, 500)
    a, b = cam.picking_ray(x, y)
    assert a.shape == b.shape == (500, 3)
    s = rng.uniform(0.01, 1.0, (500, 1))  # any point along the ray projects to the same pixel
    pix, depth = cam.project(a + s * (b - a), return_depth=True)
    assert np.allclose(pix, np.stack([x, y], 1), atol=1e-6)
    assert np.allclose(depth, s[:, 0] * cam.far, rtol=1e-9)
    _, d_behind = cam.project(cam.position - cam.forward, return_depth=True)
    assert d_behind < 0


def test_opengl_matrices_agree_with_project(rng):
    cam = _cam()
    right, up, fwd = cam.basis
    depth = rng.uniform(cam.near, cam.far, 300)
    p = cam.position + depth[:, None] * fwd + rng.uniform(-0.3, 0.3, (300, 1)) * depth[:, None] * right \
        + rng.uniform(-0.3, 0.3, (300, 1)) * depth[:, None] * up
    clip = (cam.projection_matrix() @ cam.view_matrix() @ np.c_[p, np.ones(300)].T).T
    ndc = clip[:, :3] / clip[:, 3:4]
    pix = np.stack([(ndc[:, 0] + 1) * 0.5 * cam.width, (1 - ndc[:, 1]) * 0.5 * cam.height], 1)
    assert np.allclose(pix, cam.project(p), atol=1e-6)
    assert np.allclose(clip[:, 3], depth)  # w = depth along the view axis
    # depth maps to [-1, 1]: near -> -1, far -> +1, monotonic
    for d, z in ((cam.near, -1.0), (cam.far, 1.0)):
        c = cam.projection_matrix() @ cam.view_matrix() @ np.r_[cam.position + d * fwd, 1.0]
        assert c[2] / c[3] == pytest.approx(z, abs=1e-9)
    order = np.argsort(depth)
    assert np.all(np.diff(ndc[order, 2]) > 0)
    v = cam.view_matrix()
    assert np.allclose(v[:3, :3] @ v[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.allclose(v @ np.r_[cam.position, 1.0], [0, 0, 0, 1])


def test_orbit_and_zoom_keep_target_and_distance():
    cam = _cam()
    t0, d0, p0 = cam.target, cam.distance, cam.position
    cam.orbit(yaw=37.0, pitch=12.0)
    assert np.allclose(cam.target, t0) and cam.distance == pytest.approx(d0)
    assert not np.allclose(cam.position, p0)
    cam.orbit(pitch=-12.0)
    cam.orbit(yaw=-37.0)
    assert np.allclose(cam.position, p0, atol=1e-9)
    # yaw turns about up: the height above the target stays
    h0 = cam.position[1]
    cam.orbit(yaw=90.0)
    assert cam.position[1] == pytest.approx(h0)
    # pitch is clamped short of the pole: the view never flips
    cam.orbit(pitch=500.0)
    off = cam.position - cam.target
    elev = math.degrees(math.asin(off[1] / np.linalg.norm(off)))
    assert elev == pytest.approx(89.0, abs=1e-6) and np.dot(cam.basis[1], [0, 1, 0]) > 0
    cam.zoom(0.5)
    assert cam.distance == pytest.approx(0.5 * d0) and np.allclose(cam.target, t0)


def test_bad_parameters_raise_and_leave_the_camera_unchanged():
    bad = [dict(fov_y=0.0), dict(fov_y=180.0), dict(fov_y=float("nan")), dict(near=0.0), dict(near=-1.0),
           dict(far=0.1, near=0.2), dict(width=0), dict(height=2.5), dict(width=True),
           dict(position=(0, 0, 0), target=(0, 0, 0)), dict(position=(0, 5, 0), target=(0, 0, 0)),
           dict(up=(0, 0, 0)), dict(position=(1, float("inf"), 0)), dict(target=(1, 2))]
    for kw in bad:
        with pytest.raises(wb.InvalidArgumentError):
            _cam(**kw)
    cam = _cam()
    p, t = cam.position, cam.target
    with pytest.raises(wb.InvalidArgumentError):
        cam.look_at(target=cam.position)
    with pytest.raises(wb.InvalidArgumentError):
        cam.zoom(0.0)
    with pytest.raises(wb.InvalidArgumentError):
        cam.orbit(yaw=float("nan"))
    with pytest.raises(wb.InvalidArgumentError):
        cam.picking_ray(float("nan"), 3.0)
    with pytest.raises(wb.InvalidArgumentError):
        cam.project([[1.0, 2.0]])
    assert np.allclose(cam.position, p) and np.allclose(cam.target, t)


def test_lens_and_image_settings_are_validated_on_assignment():
    cam = wb.Camera(near=0.1, far=100.0)
    for name, value in (("near", 200.0), ("far", 0.05), ("width", 0), ("height", 1.5), ("fov_y", 180.0),
                        ("width", float("nan")), ("height", "a")):
        with pytest.raises(wb.InvalidArgumentError):
            setattr(cam, name, value)
    assert (cam.near, cam.far, cam.width, cam.height, cam.fov_y) == (0.1, 100.0, 640, 480, 60.0)
    cam.far, cam.width = 50.0, 320
    assert cam.aspect == 320 / 480 and cam.far == 50.0
