"""The rasterizer (issue 7): pixel colors, depth order, body ids against analytic ray casts,
near-plane clipping, debug lines on top, warnings, and PNG / GIF output."""

import os
import warnings

import numpy as np
import pytest

import warpbody as wb
from warpbody.render import DEFAULT_AMBIENT, DEFAULT_BACKGROUND, DEFAULT_LIGHT_DIRECTION
from reference import rotation_matrix

LIGHT = np.asarray(DEFAULT_LIGHT_DIRECTION) / np.linalg.norm(DEFAULT_LIGHT_DIRECTION)


def shaded(color, normal):
    """The renderer's lighting model: color · (ambient + (1 - ambient) · max(n · l, 0)), in 0..255."""
    f = DEFAULT_AMBIENT + (1 - DEFAULT_AMBIENT) * max(float(np.dot(normal, LIGHT)), 0.0)
    return np.round(np.asarray(color) * f * 255)


def pixel_of(camera, point):
    return tuple(int(v) for v in np.floor(camera.project(np.asarray(point, dtype=float))))


def render_quiet(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error", wb.WarpbodyWarning)  # these scenes must not warn
        return wb.render(*args, **kw)


def test_box_faces_have_their_shaded_colors_and_the_background_elsewhere():
    world = wb.World(gravity=(0, 0, 0))
    colors = [(1.0, 0.2, 0.2), (0.2, 0.9, 0.3), (0.3, 0.4, 1.0)]
    xs = [-4.0, 0.0, 4.0]
    for x, col in zip(xs, colors):
        world.create_body(wb.Box((1.0, 1.0, 1.0)), mass=0.0, color=col, position=(x, 0, 0))
    cam = wb.Camera(position=(0, 0, 15), target=(0, 0, 0), width=160, height=120)
    img, ids = render_quiet(world, cam, return_ids=True)
    assert img.shape == (120, 160, 4) and img.dtype == np.uint8
    for slot, (x, col) in enumerate(zip(xs, colors)):
        px, py = pixel_of(cam, (x, 0, 1.0))  # centre of the face towards the camera (+z)
        np.testing.assert_allclose(img[py, px, :3], shaded(col, (0, 0, 1)), atol=1)
        assert img[py, px, 3] == 255 and ids[py, px] == slot
    bg = np.round(np.asarray(DEFAULT_BACKGROUND) * 255)
    for px, py in ((2, 2), (157, 3), (80, 110)):
        np.testing.assert_allclose(img[py, px, :3], bg, atol=1)
        assert ids[py, px] == -1
    # seen from above, the top face (normal +y) has its own shade
    cam2 = wb.Camera(position=(0.01, 15, 0), target=(0, 0, 0), up=(0, 0, -1), width=160, height=120)
    img2 = render_quiet(world, cam2)
    px, py = pixel_of(cam2, (4.0, 1.0, 0.0))
    np.testing.assert_allclose(img2[py, px, :3], shaded(colors[2], (0, 1, 0)), atol=1)
    # seen from below, the bottom face (normal -y) faces away from the light: ambient only
    cam3 = wb.Camera(position=(0.01, -15, 0), target=(0, 0, 0), up=(0, 0, 1), width=160, height=120)
    img3 = render_quiet(world, cam3)
    px, py = pixel_of(cam3, (-4.0, -1.0, 0.0))
    np.testing.assert_allclose(img3[py, px, :3], np.round(np.asarray(colors[0]) * DEFAULT_AMBIENT * 255), atol=1)


def test_near_box_occludes_far_box_whatever_the_creation_order():
    for near_first in (True, False):
        world = wb.World(gravity=(0, 0, 0))
        specs = [((0, 0, 2.0), (1.0, 0.0, 0.0), 0.5), ((0, 0, -3.0), (0.0, 0.0, 1.0), 1.5)]
        if not near_first:
            specs = specs[::-1]
        slots = {}
        for k, (p, col, h) in enumerate(specs):
            world.create_body(wb.Box((h, h, h)), mass=0.0, color=col, position=p)
            slots[p[2]] = k
        cam = wb.Camera(position=(0, 0, 12), target=(0, 0, 0), width=120, height=90)
        img, ids = render_quiet(world, cam, return_ids=True)
        px, py = pixel_of(cam, (0, 0, 2.5))
        assert ids[py, px] == slots[2.0]
        np.testing.assert_allclose(img[py, px, :3], shaded((1, 0, 0), (0, 0, 1)), atol=1)
        # beside the small near box, the far one shows
        px, py = pixel_of(cam, (1.0, 0.0, -1.5))
        assert ids[py, px] == slots[-3.0]


def first_hits(world, eye, dirs, shapes, poses, scale):
    """Analytic first hit (slot, or -1) of rays eye + t d against spheres and oriented boxes,
    every size multiplied by ``scale``."""
    best_t = np.full(len(dirs), np.inf)
    best = np.full(len(dirs), -1)
    for slot, (shape, (p, q)) in enumerate(zip(shapes, poses)):
        R = rotation_matrix(q)
        o = (eye - p) @ R  # local frame
        d = dirs @ R
        if isinstance(shape, wb.Sphere):
            r = shape.radius * scale
            b = d @ o
            a = np.einsum("ij,ij->i", d, d)
            disc = b * b - a * (o @ o - r * r)
            t = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / a, np.inf)
        else:
            h = np.asarray(shape.half_extents) * scale
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = (-h - o) / d
                t2 = (h - o) / d
            tmin = np.nanmax(np.minimum(t1, t2), axis=1)
            tmax = np.nanmin(np.maximum(t1, t2), axis=1)
            t = np.where((tmax >= tmin) & (tmax > 0), tmin, np.inf)
        t = np.where(t > 0, t, np.inf)
        closer = t < best_t
        best_t[closer] = t[closer]
        best[closer] = slot
    return best


def test_id_image_matches_analytic_ray_casts(rng):
    world = wb.World(gravity=(0, 0, 0))
    shapes, poses = [], []
    for k in range(14):
        shape = wb.Sphere(rng.uniform(0.4, 1.0)) if k % 2 else wb.Box(rng.uniform(0.3, 1.0, 3))
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        p = rng.uniform(-4, 4, 3)
        world.create_body(shape, mass=0.0, position=p, rotation=q, color=rng.uniform(0.2, 1, 3))
        shapes.append(shape)
        poses.append((p, q))
    cam = wb.Camera(position=(1.5, 3.5, 10), target=(0, 0, 0), fov_y=60, width=200, height=150)
    img, ids = render_quiet(world, cam, return_ids=True)
    ys, xs = np.mgrid[0:150:2, 0:200:2]
    xs, ys = xs.ravel(), ys.ravel()
    ray_from, ray_to = cam.picking_ray(xs + 0.5, ys + 0.5)
    dirs = ray_to - ray_from
    eye = cam.position
    exact = first_hits(world, eye, dirs, shapes, poses, 1.0)
    # pixels whose answer does not depend on the tessellation (the sphere polyhedron is inscribed,
    # at most 6 % inside the surface) or on the rounding at an edge
    inner = first_hits(world, eye, dirs, shapes, poses, 0.93)
    outer = first_hits(world, eye, dirs, shapes, poses, 1.005)
    sure = (inner == exact) & (outer == exact)
    assert sure.mean() > 0.9 and (exact[sure] >= 0).sum() > 300
    got = ids[ys, xs]
    np.testing.assert_array_equal(got[sure], exact[sure])


def isolated_pixels(image):
    """Pixels whose 4 neighbours agree on a value that they do not have: cracks between triangles."""
    c = image[1:-1, 1:-1]
    n = [image[:-2, 1:-1], image[2:, 1:-1], image[1:-1, :-2], image[1:-1, 2:]]
    return int(np.sum((n[0] == n[1]) & (n[1] == n[2]) & (n[2] == n[3]) & (c != n[0])))


def test_no_cracks_along_shared_edges_of_large_clipped_triangles():
    # the stack example's view: the ground's top face (100 m) is cut by the near plane, and its
    # two triangles must agree on their shared diagonal (a float32 span left a hole here)
    world = wb.World()
    wb.scenes.tower(world, 20, origin=(-6.0, 0.0, 0.0))
    wb.scenes.pyramid(world, 20, origin=(12.0, 0.0, 0.0), with_ground=False)
    holes = 0
    for k in range(16):  # the cracks are single pixels that come and go with the exact view
        cam = wb.Camera(position=(8.0 + 0.37 * k, 17.5 - 0.21 * k, 30.2 + 0.13 * k), target=(8.0, 10.0, 0.0),
                        fov_y=45.0)
        img, ids = render_quiet(world, cam, return_ids=True)
        holes += isolated_pixels(ids) + isolated_pixels(img.view(np.uint32)[:, :, 0])
    assert holes == 0


def test_near_plane_clipping_of_a_ground_that_passes_behind_the_eye():
    world = wb.World()
    world.create_body(wb.Box((100, 1, 100)), mass=0.0, color=(0.2, 0.6, 0.6), position=(0, -1, 0))
    world.create_body(wb.Plane((0, 1, 0), 0.0), mass=0.0, color=(0.9, 0.9, 0.9), position=(0, -5, 0))
    cam = wb.Camera(position=(0, 0.5, 0), target=(0, 0.3, -10), near=0.1, far=500, width=160, height=120)
    img, ids = render_quiet(world, cam, return_ids=True)
    ys, xs = np.mgrid[0:120, 0:160]
    ray_from, ray_to = cam.picking_ray(xs.ravel() + 0.5, ys.ravel() + 0.5)
    d = ray_to - ray_from
    eye = cam.position
    # analytic: the box top y = 0 within |x|, |z| <= 100, else the plane y = -5 (within far)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_box = np.where(d[:, 1] < 0, -eye[1] / d[:, 1], np.inf)
        hit = eye + t_box[:, None] * d
        t_box = np.where((np.abs(hit[:, 0]) <= 100) & (np.abs(hit[:, 2]) <= 100), t_box, np.inf)
        t_plane = np.where(d[:, 1] < 0, (-5 - eye[1]) / d[:, 1], np.inf)
    depth_plane = t_plane * (d @ cam.forward)
    want = np.where(np.isfinite(t_box), 0, np.where(depth_plane <= cam.far, 1, -1))
    got = ids.ravel()
    # the far end of the box and the plane's far cut are near-horizon rows: compare away from them
    row = ys.ravel()
    changes = np.flatnonzero(np.diff(want.reshape(120, 160)[:, 80]))
    keep = np.ones_like(row, dtype=bool)
    for c in changes:
        keep &= np.abs(row - c) > 1
    np.testing.assert_array_equal(got[keep], want[keep])
    assert (want == 0).sum() > 0.3 * want.size  # the ground fills the lower part
    # just in front of the eye, the ground (whose triangles reach behind the eye) is drawn
    px, py = pixel_of(cam, (0.0, 0.0, -1.0))
    assert ids[py, px] == 0
    np.testing.assert_allclose(img[py, px, :3], shaded((0.2, 0.6, 0.6), (0, 1, 0)), atol=1)


def test_debug_lines_are_drawn_on_top_and_depth_tested():
    world = wb.World(gravity=(0, 0, 0))
    world.create_body(wb.Box((1.0, 1.0, 1.0)), mass=1.0, color=(0.2, 0.2, 1.0), position=(0, 0, 0))
    cam = wb.Camera(position=(3, 4, 9), target=(0, 0, 0), width=200, height=150)
    plain = render_quiet(world, cam)
    img = render_quiet(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME)
    white = np.all(img[:, :, :3] == 255, axis=2)
    assert not np.any(np.all(plain[:, :, :3] == 255, axis=2))

    def near(p, r=1):
        px, py = pixel_of(cam, p)
        return white[py - r: py + r + 1, px - r: px + r + 1]

    # a front edge (top face, towards the camera) is drawn; the hidden back-bottom edge is not
    assert near((0.0, 1.0, 1.0)).any()
    assert near((1.0, 0.0, 1.0)).any()
    assert not near((0.0, -1.0, -1.0), r=2).any()
    assert white.sum() > 100
    # lines only change pixels they cover: elsewhere the image is the plain render
    same = np.all(img == plain, axis=2)
    assert np.all(same | white)


def test_sphere_centre_pixel_is_its_lit_color():
    world = wb.World(gravity=(0, 0, 0))
    world.create_body(wb.Sphere(1.0), mass=0.0, color=(0.9, 0.5, 0.1), position=(0, 0, 0))
    cam = wb.Camera(position=(0, 0, 8), target=(0, 0, 0), width=120, height=90)
    img = render_quiet(world, cam)
    px, py = pixel_of(cam, (0, 0, 1))
    # a facet near the view axis: its normal is within ~10 degrees of +z
    np.testing.assert_allclose(img[py, px, :3], shaded((0.9, 0.5, 0.1), (0, 0, 1)), atol=20)


def test_all_shapes_render_without_gaps_and_capsule_cylinder_ids():
    world = wb.World(gravity=(0, 0, 0))
    world.create_body(wb.Capsule(0.5, 1.0), mass=0.0, position=(-2, 0, 0), color=(1, 1, 0))
    world.create_body(wb.Cylinder(0.6, 0.8), mass=0.0, position=(2, 0, 0), color=(1, 0, 1))
    cam = wb.Camera(position=(0, 0, 10), target=(0, 0, 0), width=160, height=120)
    img, ids = render_quiet(world, cam, return_ids=True)
    for slot, (x, top) in enumerate(((-2, 1.4), (2, 0.7))):
        # a column through the body's axis is covered without holes from bottom to top
        px = pixel_of(cam, (x, 0, 0))[0]
        _, y_top = pixel_of(cam, (x, top, 0.6))
        _, y_bot = pixel_of(cam, (x, -top, 0.6))
        assert np.all(ids[y_top:y_bot + 1, px] == slot)


def test_warnings_and_invalid_arguments():
    world = wb.World(gravity=(0, 0, 0))
    cam = wb.Camera(position=(0, 0, 10), target=(0, 0, 0), width=64, height=48)
    with pytest.warns(wb.WarpbodyWarning, match="nothing in view"):
        wb.render(world, cam)  # empty world
    world.create_body(wb.Box((1, 1, 1)), mass=0.0, position=(0, 0, 0))
    away = wb.Camera(position=(0, 0, 10), target=(0, 0, 20), width=64, height=48)
    with pytest.warns(wb.WarpbodyWarning, match="nothing in view"):
        img = wb.render(world, away)
    assert img.shape == (48, 64, 4)
    world.create_body(wb.Sphere(1.0), mass=0.0, position=(0, 0, -8))  # seen from inside the box
    inside = wb.Camera(position=(0.2, 0.1, 0.3), target=(0, 0, -10), width=64, height=48)
    with pytest.warns(wb.WarpbodyWarning, match="inside body slot 0"):
        wb.render(world, inside)
    for kw in ({"width": 0}, {"height": -3}, {"width": 2.5}, {"debug_mode": -1}, {"ambient": 1.5},
               {"background": (2, 0, 0)}, {"light_direction": (0, 0, 0)}):
        with pytest.raises(wb.InvalidArgumentError):
            wb.render(world, cam, **kw)
    with pytest.raises(wb.InvalidArgumentError):
        wb.render(world, "camera")
    with pytest.raises(wb.InvalidArgumentError):
        wb.render(cam, world)
    with pytest.raises(wb.InvalidArgumentError):
        wb.save_png(np.zeros((4, 4)), "x.png")
    small = render_quiet(world, cam, width=40, height=30)
    assert small.shape == (30, 40, 4)


def test_png_gif_and_numbered_frames(tmp_path):
    from PIL import Image

    world = wb.World()
    wb.scenes.ground(world)
    box = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, color=(1, 0.2, 0.2), position=(0, 3, 0))
    cam = wb.Camera(position=(0, 2, 6), target=(0, 1.5, 0), width=48, height=36)
    img = render_quiet(world, cam)
    path = wb.save_png(img, tmp_path / "a.png")
    with Image.open(path) as im:
        assert im.size == (48, 36) and im.mode == "RGBA"
        np.testing.assert_array_equal(np.asarray(im), img)
    gif = wb.Recorder(world, cam, tmp_path / "run.gif", fps=20, debug_mode=wb.DBG_DRAW_WIREFRAME)
    pngs = wb.Recorder(world, cam, tmp_path / "frames")
    pattern = wb.Recorder(world, cam, str(tmp_path / "p" / "f{:03d}.png"), width=24, height=18)
    with pytest.raises(wb.InvalidArgumentError):
        wb.Recorder(world, cam, tmp_path / "x.gif", return_ids=True)  # render options checked up front
    for _ in range(4):
        world.step(0.1, max_substeps=6)
        for r in (gif, pngs, pattern):
            r.capture()
    assert gif.save() == os.fspath(tmp_path / "run.gif")
    with Image.open(tmp_path / "run.gif") as im:
        assert im.n_frames == 4 and im.size == (48, 36)
        assert im.info["duration"] == 50
    assert sorted(os.listdir(tmp_path / "frames")) == [f"frame_{k:05d}.png" for k in range(4)]
    assert pattern.save() == [str(tmp_path / "p" / f"f{k:03d}.png") for k in range(4)]
    with Image.open(tmp_path / "p" / "f003.png") as im:
        assert im.size == (24, 18)
    # the box fell between the first and the last frame: the frames differ
    with Image.open(tmp_path / "frames" / "frame_00000.png") as a, \
            Image.open(tmp_path / "frames" / "frame_00003.png") as b:
        assert np.any(np.asarray(a) != np.asarray(b))
    assert box.position[1] < 3
    with pytest.raises(wb.InvalidArgumentError):
        wb.Recorder(world, cam, tmp_path / "x.gif").save()  # nothing captured
    with pytest.raises(wb.InvalidArgumentError):
        wb.Recorder(world, cam, tmp_path / "y.gif", fps=0)


def test_the_body_drawn_at_a_pixel_is_the_one_the_picking_ray_hits():
    """The rasterizer and the ray tests share wb.Camera: over a stack scene, the id image equals
    world.ray_cast_batch through camera.picking_ray at every pixel centre, boxes (exact
    tessellation) away from silhouette edges."""
    world = wb.World()
    wb.scenes.pyramid(world, base=6)
    wb.scenes.tower(world, n=5, origin=(6.0, 0.0, 0.0), with_ground=False)
    cam = wb.Camera(position=(3, 6, 16), target=(3, 2, 0), width=160, height=120)
    _, ids = render_quiet(world, cam, return_ids=True)
    ys, xs = np.mgrid[0:120, 0:160]
    xs, ys = xs.ravel(), ys.ravel()
    res = world.ray_cast_batch(*cam.picking_ray(xs + 0.5, ys + 0.5))
    rays = np.where(res.hit, res.body, -1)
    got = ids[ys, xs]
    # a pixel whose 8 neighbours show the same body is away from any silhouette edge
    grid = ids.astype(np.int64)
    pad = np.pad(grid, 1, mode="edge")
    same = np.ones_like(grid, dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            same &= pad[1 + dy:121 + dy, 1 + dx:161 + dx] == grid
    inner = same.ravel()
    assert inner.mean() > 0.8 and (got[inner] >= 0).sum() > 3000
    np.testing.assert_array_equal(got[inner], rays[inner])
    assert (got == rays).mean() > 0.99  # edges included


# ---------------------------------------------------------------------------------------------
# issue 15: warnings only where something is wrong, once; images draw the world's debug mode
def rendered_warnings(world, cam, frames, before_frame=None, dt=1 / 60):
    """Render ``frames`` frames (stepping between them); the WarpbodyWarning texts they gave."""
    got = []
    for k in range(frames):
        if before_frame is not None:
            before_frame(k)
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            wb.render(world, cam)
        got += [str(x.message) for x in w if issubclass(x.category, wb.WarpbodyWarning)]
        world.step(dt)
    return got


def test_an_empty_view_warns_once_over_30_frames():
    world = wb.World()
    world.create_body(wb.Box((1, 1, 1)), mass=1.0, position=(0, 5, 0))
    away = wb.Camera(position=(0, 0, 10), target=(0, 0, 20), width=64, height=48)
    got = rendered_warnings(world, away, 30)
    assert len(got) == 1 and "nothing in view" in got[0]
    # something drawn again re-arms it
    cam = wb.Camera(position=(0, 0, 10), target=(0, 0, 0), width=64, height=48)
    assert rendered_warnings(world, cam, 1) == []
    assert len(rendered_warnings(world, away, 3)) == 1


def test_shooting_boxes_from_the_eye_warns_zero_times():
    """The book shoots each box from the eye: its box contains the eye when the frame right after
    the shot is drawn, but it is leaving."""
    world = wb.World()
    wb.scenes.ground(world)
    wb.scenes.tower(world, 3, with_ground=False)
    cam = wb.Camera(position=(0, 3, 14), target=(0, 1.5, 0), width=96, height=72)
    shots = []
    got = rendered_warnings(world, cam, 20, before_frame=lambda k: shots.append(
        world.shoot_box(cam, 48 + 2 * (k % 5), 36)))
    assert got == []
    assert len(shots) == 20
    # the shot box did contain the eye in its frame (faces culled from inside): the case is real
    box = world.shoot_box(cam, 48, 36)
    assert np.all(np.abs(cam.position - box.position) < 1e-3)
    assert rendered_warnings(world, cam, 1) == []


def test_an_eye_inside_a_resting_box_warns_once():
    world = wb.World()
    wb.scenes.ground(world)
    box = world.create_body(wb.Box((1, 1, 1)), mass=1.0, position=(0, 1, 0))
    world.create_body(wb.Sphere(0.5), mass=0.0, position=(0, 1, -6))  # something to see beyond it
    for _ in range(30):
        world.step(1 / 60)
    cam = wb.Camera(position=(0.2, 1.2, 0.3), target=(0, 1, -10), width=64, height=48)
    got = rendered_warnings(world, cam, 5)
    assert len(got) == 1 and f"inside body slot {box.index}" in got[0]
    # a box shot at speed 0 stays around the eye: not leaving, so it warns (once)
    world = wb.World(gravity=(0, 0, 0))
    world.create_body(wb.Sphere(0.5), mass=0.0, position=(0, 1, -6))
    assert rendered_warnings(world, cam, 2) == []
    still = world.shoot_box(cam, 32, 24, speed=0.0)
    got = rendered_warnings(world, cam, 3)
    assert len(got) == 1 and f"inside body slot {still.index}" in got[0]


def test_render_and_recorder_draw_the_worlds_debug_mode_by_default(tmp_path):
    world = wb.World(gravity=(0, 0, 0))
    world.create_body(wb.Box((1.0, 1.0, 1.0)), mass=1.0, color=(0.2, 0.2, 1.0), position=(0, 0, 0))
    cam = wb.Camera(position=(3, 4, 9), target=(0, 0, 0), width=120, height=90)

    def white(img):
        return int(np.all(img[:, :, :3] == 255, axis=2).sum())

    assert white(render_quiet(world, cam)) == 0
    world.set_debug_mode(wb.DBG_DRAW_WIREFRAME)
    assert white(render_quiet(world, cam)) > 50  # the world's mode
    assert white(render_quiet(world, cam, debug_mode=0)) == 0  # an explicit mode overrides it
    follows = wb.Recorder(world, cam, tmp_path / "a")
    none = wb.Recorder(world, cam, tmp_path / "b", debug_mode=0)
    assert white(follows.capture()) > 50 and white(none.capture()) == 0
    world.set_debug_mode(0)
    assert white(follows.capture()) == 0  # the mode at each capture
    thick = wb.Recorder(world, cam, tmp_path / "c", debug_mode=wb.DBG_DRAW_WIREFRAME, line_width=3)
    assert white(thick.capture()) > 2 * white(render_quiet(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME))
    with pytest.raises(wb.InvalidArgumentError):
        wb.Recorder(world, cam, tmp_path / "d", line_width=0)  # checked up front


# ---------------------------------------------------------------------------------------------
# issue 16: smooth shading of spheres, capsules and cylinder sides; flat boxes, planes and caps
def lambert(colors, normals, light, ambient=DEFAULT_AMBIENT):
    """``shaded`` for arrays: colors and normals (n, 3) → expected RGB (n, 3) in 0..255."""
    light = np.asarray(light, dtype=float) / np.linalg.norm(light)
    f = ambient + (1 - ambient) * np.maximum(np.asarray(normals) @ light, 0.0)
    return np.round(np.asarray(colors) * f[:, None] * 255)


def interior(ids):
    """Pixels whose 8 neighbours show the same body (away from every silhouette)."""
    H, W = ids.shape
    pad = np.pad(ids, 1, mode="edge")
    same = ids >= 0
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            same &= pad[1 + dy:H + 1 + dy, 1 + dx:W + 1 + dx] == ids
    return same


def unit_quat(*q):
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q)


def test_every_pixel_is_shaded_with_the_normal_where_its_picking_ray_hits():
    """Smooth shading is exact: each pixel of a sphere, capsule or cylinder (caps included) and of a
    box has the Lambert shade of the normal that world.ray_cast_batch reports for its picking ray;
    the flat-shaded tessellation (smooth_shading=False, the renderer before issue 16) misses it by
    tens of levels on the curved shapes."""
    world = wb.World(gravity=(0, 0, 0))
    specs = [(wb.Sphere(0.8), (-2.2, 0.6, 0.0), (0, 0, 0, 1), (0.9, 0.6, 0.2)),
             (wb.Capsule(0.45, 0.6), (0.0, 0.7, 0.3), unit_quat(0.3, 0.1, 0.5, 0.8), (0.3, 0.8, 0.4)),
             (wb.Cylinder(0.7, 0.5), (2.2, 0.4, 0.0), unit_quat(0.3, 0.0, 0.15, 0.94), (0.8, 0.3, 0.8)),
             (wb.Box((0.9, 0.4, 0.6)), (0.0, -1.4, 0.0), unit_quat(0.2, 0.4, 0.1, 0.9), (0.3, 0.4, 1.0))]
    for shape, p, q, col in specs:
        world.create_body(shape, mass=0.0, position=p, rotation=q, color=col)
    colors = np.array([s[3] for s in specs])
    light = (0.6, 0.8, 0.5)
    cam = wb.Camera(position=(0.5, 1.5, 7), target=(0, 0, 0), width=240, height=180)
    ys, xs = np.mgrid[0:180, 0:240]
    res = world.ray_cast_batch(*cam.picking_ray(xs.ravel() + 0.5, ys.ravel() + 0.5))
    for smooth in (True, False):
        img, ids = render_quiet(world, cam, return_ids=True, light_direction=light, ambient=0.25,
                                smooth_shading=smooth)
        ok = interior(ids).ravel() & (res.body == ids.ravel())
        err = np.abs(img.reshape(-1, 4)[:, :3] - lambert(colors[np.maximum(res.body, 0)], res.normal, light, 0.25))
        err = err.max(axis=1)
        for slot in range(4):
            mine = ok & (res.body == slot)
            assert mine.sum() > 400
            if smooth:
                assert err[mine].max() <= 1, (slot, err[mine].max())  # float32 against float64 rounding
            elif slot < 3:
                assert err[mine].max() > 15  # the flat facets this test tells apart
            else:
                assert err[mine].max() <= 1  # a box's faces are flat either way


def test_boxes_and_cylinder_caps_stay_flat():
    """Each face of a box and each cap of a cylinder is one uniform color, while the cylinder's side
    next to the cap is not (it is curved)."""
    world = wb.World(gravity=(0, 0, 0))
    qs = [unit_quat(0.2, 0.4, 0.1, 0.9), unit_quat(0.3, 0.0, 0.15, 0.94)]
    world.create_body(wb.Box((0.9, 0.7, 0.6)), mass=0.0, position=(-1.5, 0, 0), rotation=qs[0], color=(0.3, 0.4, 1.0))
    world.create_body(wb.Cylinder(0.8, 0.6), mass=0.0, position=(1.5, 0, 0), rotation=qs[1], color=(0.8, 0.3, 0.8))
    cam = wb.Camera(position=(0.3, 2.0, 6), target=(0, 0, 0), width=240, height=180)
    img, ids = render_quiet(world, cam, return_ids=True)
    ys, xs = np.mgrid[0:180, 0:240]
    res = world.ray_cast_batch(*cam.picking_ray(xs.ravel() + 0.5, ys.ravel() + 0.5))
    ok = interior(ids).ravel() & (res.body == ids.ravel())
    rgb = img.reshape(-1, 4)[:, :3].astype(int)
    faces = []
    for slot, axes in ((0, range(3)), (1, (1,))):
        R = rotation_matrix(qs[slot])
        mine = ok & (res.body == slot)
        on_face = np.zeros(len(mine), dtype=bool)
        for axis in axes:
            for sign in (-1, 1):
                face = mine & (np.linalg.norm(res.normal - sign * R[:, axis], axis=1) < 1e-4)
                if face.sum() > 50:
                    assert np.all(rgb[face] == rgb[face][0]), (slot, axis, sign)
                    faces.append((slot, axis))
                on_face |= face
        if slot == 1:
            side = rgb[mine & ~on_face]
            assert len(side) > 400 and len(np.unique(side, axis=0)) > 20  # smooth: many shades
    assert len(faces) == 4  # three box faces and one cap in view


@pytest.mark.parametrize("name", ["sphere", "capsule", "cylinder"])
def test_a_row_across_a_lit_curved_shape_brightens_smoothly(name):
    """Lit from +x and seen from +z, an upright sphere, capsule or cylinder brightens monotonically
    from left to right along a row of pixels, by steps no larger than the analytic normal's, and
    each pixel has the Lambert shade of the analytic normal where its ray enters the shape (today's
    flat shading, smooth_shading=False, has steps of ~45 levels at the facet edges)."""
    shape, rows = {"sphere": (wb.Sphere(1.0), (0.0, 0.5)), "capsule": (wb.Capsule(0.7, 0.6), (0.0, 0.95)),
                   "cylinder": (wb.Cylinder(0.9, 0.8), (0.0, 0.4))}[name]
    world = wb.World(gravity=(0, 0, 0))
    color = (0.9, 0.6, 0.2)
    world.create_body(shape, mass=0.0, color=color)
    cam = wb.Camera(position=(0, 0, 5), target=(0, 0, 0), fov_y=40, width=200, height=150)
    light = (1.0, 0.0, 0.0)
    img, ids = render_quiet(world, cam, return_ids=True, light_direction=light)
    flat = render_quiet(world, cam, light_direction=light, smooth_shading=False)
    r = shape.radius
    h = getattr(shape, "half_height", 0.0)
    for y in rows:
        py = int(cam.project(np.array([0.0, y, 0.0]))[1])
        xs = np.flatnonzero(ids[py] == 0)[1:-1]  # the silhouette pixels aside
        assert len(xs) > 40
        a, b = cam.picking_ray(xs + 0.5, np.full(len(xs), py + 0.5))
        d = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
        e = cam.position
        # analytic entry: the side x² + z² = r² (|y| <= h), else a capsule's hemisphere of centre (0, ±h, 0)
        A = d[:, 0] ** 2 + d[:, 2] ** 2
        B = e[0] * d[:, 0] + e[2] * d[:, 2]
        t = (-B - np.sqrt(B * B - A * (e[0] ** 2 + e[2] ** 2 - r * r))) / A
        p = e + t[:, None] * d
        n = p * [1.0, 0.0, 1.0] / r
        if not isinstance(shape, wb.Cylinder):
            c = np.zeros_like(p)
            c[:, 1] = np.clip(p[:, 1], -h, h)  # a sphere: h = 0
            cap = np.abs(p[:, 1]) > h
            if cap.any():
                o = e - c[cap]
                bb = np.einsum("ij,ij->i", o, d[cap])
                tc = -bb - np.sqrt(bb * bb - np.einsum("ij,ij->i", o, o) + r * r)
                n[cap] = (o + tc[:, None] * d[cap]) / r
        want = lambert(np.tile(color, (len(xs), 1)), n, light)
        got = img[py, xs, :3].astype(int)
        assert np.abs(got - want).max() <= 1
        steps = np.diff(got[:, 0])
        assert steps.min() >= -1 and steps.max() <= np.diff(want[:, 0]).max() + 1 <= 12
        assert np.diff(flat[py, xs, 0].astype(int)).max() > 30  # what this test tells apart


def test_smooth_shading_option():
    world = wb.World(gravity=(0, 0, 0))
    world.create_body(wb.Sphere(1.0), mass=0.0, color=(0.9, 0.5, 0.1))
    world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=0.0, position=(2.5, 0, 0))
    cam = wb.Camera(position=(1, 0, 8), target=(1, 0, 0), width=96, height=72)
    smooth, ids = render_quiet(world, cam, return_ids=True)
    flat, flat_ids = render_quiet(world, cam, return_ids=True, smooth_shading=False)
    np.testing.assert_array_equal(ids, flat_ids)  # the same bodies at the same pixels
    assert np.any(smooth[ids == 0] != flat[ids == 0]) and np.array_equal(smooth[ids == 1], flat[ids == 1])
    with pytest.raises(wb.InvalidArgumentError):
        wb.render(world, cam, smooth_shading=1)
