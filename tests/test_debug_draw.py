"""Debug drawing (issue 7): the kernel-generated lines against independent numpy geometry."""

import numpy as np
import pytest

import warpbody as wb
from warpbody.debug_draw import CONTACT_NORMAL_LENGTH
from reference import random_quat, rotation_matrix


def canonical_edges(starts, ends, decimals=4):
    """Lines as a sorted array of (lower endpoint, higher endpoint), so that sets compare."""
    a = [tuple(r) for r in np.round(np.asarray(starts), decimals) + 0.0]
    b = [tuple(r) for r in np.round(np.asarray(ends), decimals) + 0.0]
    return np.array(sorted(tuple(sorted(pair)) for pair in zip(a, b)))


def box_edges(centre, axes_half):
    """The 12 edges of the box centre ± e0 ± e1 ± e2 (rows of axes_half are half-edge vectors)."""
    corners = {}
    for s in np.ndindex(2, 2, 2):
        sign = np.array(s) * 2 - 1
        corners[s] = centre + sign @ axes_half
    starts, ends = [], []
    for s in corners:
        for d in range(3):
            if s[d] == 0:
                t = list(s)
                t[d] = 1
                starts.append(corners[s])
                ends.append(corners[tuple(t)])
    return np.array(starts), np.array(ends)


def mixed_world(rng):
    world = wb.World(gravity=(0.0, 0.0, 0.0))
    shapes = [wb.Box((0.3, 0.7, 1.1)), wb.Sphere(0.6), wb.Capsule(0.25, 0.8), wb.Cylinder(0.45, 0.35),
              wb.Box((1.0, 0.2, 0.5))]
    pos = rng.uniform(-5, 5, (len(shapes), 3))
    rot = np.array([random_quat(rng) for _ in shapes])
    bodies = world.create_bodies(shapes, masses=1.0, positions=pos, rotations=rot)
    return world, shapes, bodies, pos, rot


def independent_aabb(shape, p, q):
    R = rotation_matrix(q)
    if isinstance(shape, wb.Box):
        c = np.array([np.array(s) * 2 - 1 for s in np.ndindex(2, 2, 2)]) * shape.half_extents
        w = c @ R.T + p
        return w.min(0), w.max(0)
    if isinstance(shape, wb.Sphere):
        return p - shape.radius, p + shape.radius
    if isinstance(shape, wb.Capsule):
        ends = np.array([R @ [0, shape.half_height, 0], R @ [0, -shape.half_height, 0]]) + p
        return ends.min(0) - shape.radius, ends.max(0) + shape.radius
    # cylinder: the extremes lie on the two rim circles; sample them densely
    t = np.linspace(0, 2 * np.pi, 20001)
    rim = np.stack([shape.radius * np.cos(t), np.zeros_like(t), shape.radius * np.sin(t)], 1)
    pts = np.concatenate([rim + [0, shape.half_height, 0], rim - [0, shape.half_height, 0]]) @ R.T + p
    return pts.min(0), pts.max(0)


def test_flags_have_bullets_values():
    assert (wb.DBG_DRAW_WIREFRAME, wb.DBG_DRAW_AABB, wb.DBG_DRAW_CONTACT_POINTS, wb.DBG_NO_DEACTIVATION,
            wb.DBG_DRAW_CONSTRAINTS, wb.DBG_DRAW_CONSTRAINT_LIMITS, wb.DBG_DRAW_NORMALS,
            wb.DBG_DRAW_FRAMES) == (1, 2, 8, 16, 2048, 4096, 16384, 32768)


def test_aabb_lines_match_independent_aabbs(rng):
    world, shapes, bodies, pos, rot = mixed_world(rng)
    s, e, c = world.debug_lines(wb.DBG_DRAW_AABB)
    assert s.shape == e.shape == c.shape == (12 * len(shapes), 3)
    assert np.all(c == [1.0, 0.0, 0.0])
    for k, shape in enumerate(shapes):  # bodies in slot order, 12 lines each
        lo, hi = independent_aabb(shape, pos[k], rot[k])
        tol = 2e-3 * shape_size(shape) if isinstance(shape, wb.Cylinder) else 1e-5
        got_lo = np.minimum(s[12 * k: 12 * k + 12], e[12 * k: 12 * k + 12]).min(0)
        got_hi = np.maximum(s[12 * k: 12 * k + 12], e[12 * k: 12 * k + 12]).max(0)
        np.testing.assert_allclose(got_lo, lo, atol=tol)
        np.testing.assert_allclose(got_hi, hi, atol=tol)
        # and the 12 lines are exactly the edges of that box
        centre, half = (got_lo + got_hi) / 2, np.diag((got_hi - got_lo) / 2)
        want = canonical_edges(*box_edges(centre, half))
        np.testing.assert_allclose(canonical_edges(s[12 * k: 12 * k + 12], e[12 * k: 12 * k + 12]), want, atol=2e-4)


def shape_size(shape):
    return max(shape.radius, shape.half_height)


def test_box_wireframe_is_the_12_edges_of_the_rotated_box(rng):
    world = wb.World(gravity=(0, 0, 0))
    q = random_quat(rng)
    h = np.array([0.4, 0.9, 1.3])
    p = np.array([1.0, 2.0, -3.0])
    world.create_body(wb.Box(h), mass=2.0, position=p, rotation=q)
    s, e, c = world.debug_lines(wb.DBG_DRAW_WIREFRAME)
    R = rotation_matrix(q)
    want = canonical_edges(*box_edges(p, (R * h).T))
    assert len(s) == 12
    np.testing.assert_allclose(canonical_edges(s, e), want, atol=2e-4)
    assert np.all(c == 1.0)  # active: white


def test_round_shapes_wireframes_lie_on_their_surfaces(rng):
    world, shapes, bodies, pos, rot = mixed_world(rng)
    s, e, c = world.debug_lines(wb.DBG_DRAW_WIREFRAME)
    counts = [12, 48, 68, 36, 12]  # box, sphere (3 circles of 16), capsule, cylinder, box
    assert len(s) == sum(counts)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    for k, shape in enumerate(shapes):
        pts = np.concatenate([s[offsets[k]:offsets[k + 1]], e[offsets[k]:offsets[k + 1]]])
        local = (pts - pos[k]) @ rotation_matrix(rot[k])  # R^T (x - p)
        if isinstance(shape, wb.Sphere):
            np.testing.assert_allclose(np.linalg.norm(local, axis=1), shape.radius, rtol=1e-5)
        elif isinstance(shape, wb.Capsule):
            y = np.clip(local[:, 1], -shape.half_height, shape.half_height)
            d = np.linalg.norm(local - np.stack([0 * y, y, 0 * y], 1), axis=1)
            np.testing.assert_allclose(d, shape.radius, rtol=1e-5)
            assert local[:, 1].max() == pytest.approx(shape.half_height + shape.radius, rel=1e-5)
        elif isinstance(shape, wb.Cylinder):
            np.testing.assert_allclose(np.abs(local[:, 1]), shape.half_height, rtol=1e-5)
            np.testing.assert_allclose(np.linalg.norm(local[:, [0, 2]], axis=1), shape.radius, rtol=1e-5)


def test_plane_grid_lies_in_the_plane_around_the_point_nearest_the_origin():
    world = wb.World()
    n = np.array([0.0, 1.0, 1.0]) / np.sqrt(2)
    world.create_body(wb.Plane(n, 0.5), mass=0.0, position=(0.0, 1.0, 0.0))
    s, e, c = world.debug_lines(wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_NORMALS)
    d = 0.5 + n @ [0, 1, 0]  # world offset
    grid = np.concatenate([s[:22], e[:22]])
    np.testing.assert_allclose(grid @ n, d, atol=1e-5)
    np.testing.assert_allclose(grid.mean(0), n * d, atol=1e-4)
    assert np.all(c[:22] == [0, 1, 0])  # static: green
    np.testing.assert_allclose(s[22], n * d, atol=1e-5)  # the normal, 1 m
    np.testing.assert_allclose(e[22] - s[22], n, atol=1e-5)


def test_frames_and_box_face_normals(rng):
    world = wb.World(gravity=(0, 0, 0))
    q = random_quat(rng)
    p = np.array([0.5, 1.5, 2.5])
    h = np.array([0.2, 0.4, 0.6])
    world.create_body(wb.Box(h), position=p, rotation=q)
    R = rotation_matrix(q)
    s, e, c = world.debug_lines(wb.DBG_DRAW_FRAMES)
    np.testing.assert_allclose(s, np.tile(p, (3, 1)), atol=1e-6)
    # rows: the body's x, y, z axes, each twice the half extent along it (issue 15: no longer 1 m
    # whatever the body, which hid them inside a box of half extent 1), half of it outside
    np.testing.assert_allclose(e - s, R.T * (2 * h)[:, None], atol=1e-5)
    np.testing.assert_allclose(c, np.eye(3))  # red, green, blue
    s, e, c = world.debug_lines(wb.DBG_DRAW_NORMALS)
    assert len(s) == 6
    want_start = np.concatenate([[p + R[:, a] * h[a], p - R[:, a] * h[a]] for a in range(3)])
    want_dir = np.concatenate([[R[:, a], -R[:, a]] for a in range(3)])
    np.testing.assert_allclose(s, want_start, atol=1e-5)
    np.testing.assert_allclose(e - s, want_dir, atol=1e-5)


def resting_box_world():
    world = wb.World()
    wb.scenes.ground(world)
    box = world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, color=(0.2, 0.2, 1.0), position=(0, 0.6, 0))
    for _ in range(30):
        world.step(1 / 60)
    return world, box


def test_contact_lines_match_world_contacts():
    world, box = resting_box_world()
    con = world.contacts()
    assert len(con) >= 4
    s, e, c = world.debug_lines(wb.DBG_DRAW_CONTACT_POINTS)
    assert len(s) == len(con)
    np.testing.assert_allclose(s, con.position, atol=1e-5)
    # Bullet's normalWorldOnB: out of b (the ground) towards a (issue 15: it was drawn from a to b,
    # into the ground, where depth hid it); World.contacts().normal runs from a to b
    np.testing.assert_allclose(e, con.position - con.normal * CONTACT_NORMAL_LENGTH, atol=1e-5)
    assert np.all(e[:, 1] > s[:, 1] + 0.29)  # up, out of the ground
    assert np.all(c == [1.0, 1.0, 0.0])
    # body lines come first, contacts after them
    s2, _, _ = world.debug_lines(wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_CONTACT_POINTS)
    np.testing.assert_allclose(s2[24:], s)


def body_colors(world, flags=wb.DBG_DRAW_WIREFRAME):
    """Wireframe color of each box (12 lines each) in slot order."""
    s, e, c = world.debug_lines(flags)
    return c.reshape(-1, 12, 3)[:, 0]


def test_activation_colors_change_when_a_body_sleeps():
    world, box = resting_box_world()
    ground_color, box_color = body_colors(world)
    np.testing.assert_array_equal(ground_color, [0, 1, 0])  # static
    np.testing.assert_array_equal(box_color, [1, 1, 1])  # active
    for _ in range(240):
        world.step(1 / 60)
        if box.activation_state == wb.ISLAND_SLEEPING:
            break
    assert box.activation_state == wb.ISLAND_SLEEPING
    np.testing.assert_array_equal(body_colors(world)[1], [0, 1, 0])  # sleeping: green
    for state, color in ((wb.WANTS_DEACTIVATION, [0, 1, 1]), (wb.DISABLE_DEACTIVATION, [1, 0, 0]),
                         (wb.DISABLE_SIMULATION, [1, 1, 0]), (wb.ACTIVE_TAG, [1, 1, 1])):
        box.activation_state = state
        np.testing.assert_array_equal(body_colors(world)[1], color)


def test_debug_mode_flags_toggle():
    world, box = resting_box_world()
    assert world.get_debug_mode() == wb.DBG_NO_DEBUG
    assert len(world.debug_lines()[0]) == 0
    world.set_debug_mode(wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_AABB)
    assert len(world.debug_lines()[0]) == 2 * 12 + 2 * 12
    world.toggle_debug_flag(wb.DBG_DRAW_AABB)
    assert world.get_debug_mode() == wb.DBG_DRAW_WIREFRAME
    assert len(world.debug_lines()[0]) == 24
    world.toggle_debug_flag(wb.DBG_DRAW_CONTACT_POINTS)
    assert len(world.debug_lines()[0]) == 24 + len(world.contacts())
    # Bullet's DBG_NoDeactivation turns deactivation off while set
    assert world.sleeping
    world.toggle_debug_flag(wb.DBG_NO_DEACTIVATION)
    assert not world.sleeping
    for _ in range(200):
        world.step(1 / 60)
    assert box.activation_state == wb.ACTIVE_TAG  # would sleep after ~2 s otherwise
    world.toggle_debug_flag(wb.DBG_NO_DEACTIVATION)
    assert world.sleeping
    for bad in (-1, 1.0, True, "1", 1 << 16):
        with pytest.raises(wb.InvalidArgumentError):
            world.set_debug_mode(bad)
    with pytest.raises(wb.InvalidArgumentError):
        world.debug_lines(-2)
    assert world.get_debug_mode() == wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_CONTACT_POINTS  # unchanged


class Recording(wb.DebugDrawer):
    def __init__(self):
        self.lines, self.contacts = [], []

    def draw_line(self, from_, to, color):
        self.lines.append((np.array(from_), np.array(to), np.array(color)))

    def draw_contact_point(self, point, normal, distance, lifetime, color):
        self.contacts.append((point, normal, distance, lifetime))
        super().draw_contact_point(point, normal, distance, lifetime, color)


def test_debug_drawer_receives_exactly_the_lines_of_debug_lines():
    world, box = resting_box_world()
    with pytest.raises(wb.InvalidArgumentError):
        world.debug_draw_world()  # no drawer
    with pytest.raises(wb.InvalidArgumentError):
        world.set_debug_drawer(object())
    d = Recording()
    world.set_debug_drawer(d)
    assert world.get_debug_drawer() is d
    mode = (wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_AABB | wb.DBG_DRAW_CONTACT_POINTS | wb.DBG_DRAW_FRAMES
            | wb.DBG_DRAW_NORMALS)
    world.set_debug_mode(mode)
    n = world.debug_draw_world()
    s, e, c = world.debug_lines()
    assert n == len(s) == len(d.lines)
    np.testing.assert_allclose(np.array([x[0] for x in d.lines]), s, atol=1e-5)
    np.testing.assert_allclose(np.array([x[1] for x in d.lines]), e, atol=1e-5)
    np.testing.assert_allclose(np.array([x[2] for x in d.lines]), c)
    con = world.contacts()
    assert len(d.contacts) == len(con) > 0
    np.testing.assert_allclose(np.array([x[0] for x in d.contacts]), con.position)
    np.testing.assert_allclose(np.array([x[2] for x in d.contacts]), con.separation)


def test_constraint_lines_follow_the_body_lines_only_when_asked():
    world, box = resting_box_world()
    world.add_constraint(wb.PointToPointConstraint(box, (0.0, 0.5, 0.0), None, (0.0, 1.5, 0.0)))
    s, e, c = world.debug_lines(wb.DBG_DRAW_WIREFRAME)
    assert len(s) == 24  # constraint flags off: only the two boxes' wireframes
    s, e, c = world.debug_lines(wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_CONSTRAINTS)
    assert len(s) == 24 + 7  # then the joint's frames and pivot gap, after the body lines
    pivot_a = box.position + [0.0, 0.5, 0.0]
    np.testing.assert_allclose([s[-1], e[-1], c[-1]], [pivot_a, [0, 1.5, 0], [1, 0, 1]], atol=1e-5)
    s, e, c = world.debug_lines(wb.DBG_DRAW_CONSTRAINT_LIMITS)
    assert len(s) == 0  # a ball joint has no limited axis


# ---------------------------------------------------------------------------------------------
# what the images show (issue 15): each flag alone over red boxes on a ground, counted in pixels
RED = (0.9, 0.15, 0.12)
IMAGE_FLAGS = {
    # flag: fewer pixels than measured (320 × 240, the camera below; measured count in the comment)
    wb.DBG_DRAW_WIREFRAME: 750,  # 1074 (box edges, the ground's outline)
    wb.DBG_DRAW_AABB: 1600,  # 2388 (with their outlines; 918 without)
    wb.DBG_DRAW_CONTACT_POINTS: 40,  # 58 (0.3 m up the boxes' bottom corners; ~0 when drawn into the ground)
    wb.DBG_DRAW_FRAMES: 110,  # 163 (half of each axis outside its box; 1 m axes hid in the unit boxes)
    wb.DBG_DRAW_NORMALS: 170,  # 248
    wb.DBG_DRAW_CONSTRAINTS: 35,  # 53 (0.6 m axes at the hinge on the left box; 0.3 m before)
    wb.DBG_DRAW_CONSTRAINT_LIMITS: 10,  # 16 (the hinge's arc, radius 0.5 m)
}


@pytest.fixture(scope="module")
def red_boxes():
    """Three red boxes resting on the ground (scenes.ground), the left one hinged to the world at
    its top face, and a camera that sees them from the front, above."""
    world = wb.World()
    wb.scenes.ground(world)
    boxes = [world.create_body(wb.Box((1, 1, 1)), mass=1.0, color=RED, position=(x, 1.0, z))
             for x, z in ((-2.5, 0.0), (2.5, 0.5))]
    boxes.append(world.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, color=RED, position=(0.0, 0.5, 2.0)))
    world.add_constraint(wb.HingeConstraint(boxes[0], pivot_a=(0, 1, 0), axis_a=(0, 0, 1), lower=-0.5, upper=0.8))
    for _ in range(30):
        world.step(1 / 60)
    cam = wb.Camera(position=(2, 4.5, 9), target=(0, 0.8, 0), width=320, height=240)
    plain, ids = wb.render(world, cam, debug_mode=0, return_ids=True)
    return world, cam, plain, ids


def visibly_changed(image, plain):
    """Pixels whose color is more than 80 / 255 (RGB distance) from the image without lines: a red
    line on a lit red face (about 60 away) does not count."""
    return np.linalg.norm(image[:, :, :3].astype(float) - plain[:, :, :3], axis=2) > 80


@pytest.mark.parametrize("flag", list(IMAGE_FLAGS), ids=lambda f: str(f))
def test_each_flag_alone_visibly_draws_its_lines(red_boxes, flag):
    world, cam, plain, ids = red_boxes
    img = wb.render(world, cam, debug_mode=flag)
    assert visibly_changed(img, plain).sum() > IMAGE_FLAGS[flag]


def test_ground_outline_has_no_gaps(red_boxes):
    """The far top edge of the ground, seen at a grazing angle: every column it crosses has its
    green (static) line pixel (the face's depth at the pixel centre hid every other stretch)."""
    world, cam, plain, ids = red_boxes
    img = wb.render(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME)
    green = np.all(img[:, :, :3] == (0, 255, 0), axis=2)
    (x0, y0), (x1, y1) = cam.project(np.array([-50.0, 0.0, -50.0])), cam.project(np.array([50.0, 0.0, -50.0]))
    cols = range(max(0, int(np.ceil(x0))), min(cam.width, int(np.floor(x1))))
    assert len(cols) > 250  # the edge crosses the image
    gaps = [x for x in cols if not green[max(0, int(y0 + (y1 - y0) * (x + 0.5 - x0) / (x1 - x0)) - 2):
                                         int(y0 + (y1 - y0) * (x + 0.5 - x0) / (x1 - x0)) + 3, x].any()]
    assert gaps == []
    # and the front box's 4 top-face edges (on their faces, seen from above) are drawn along at
    # least 90 % of their length: no dashes
    s, e, c = world.debug_lines(wb.DBG_DRAW_WIREFRAME)
    white = np.all(img[:, :, :3] == 255, axis=2)
    box = slice(12 * 3, 12 * 4)  # the small front box (slot 3), 12 lines
    for a, b in zip(s[box], e[box]):
        if min(a[1], b[1]) < 0.9:  # its top face's edges only (y = 1)
            continue
        pts = np.array([cam.project(a + (b - a) * t) for t in np.linspace(0.05, 0.95, 40)])
        near = [white[max(0, int(y) - 1):int(y) + 2, max(0, int(x) - 1):int(x) + 2].any() for x, y in pts]
        assert np.mean(near) > 0.9


def test_contact_normals_point_out_of_the_ground_and_show(red_boxes):
    world, cam, plain, ids = red_boxes
    s, e, c = world.debug_lines(wb.DBG_DRAW_CONTACT_POINTS)
    assert len(s) >= 12 and np.all(e[:, 1] - s[:, 1] > 0.29)  # up, out of the ground (body b)
    img = wb.render(world, cam, debug_mode=wb.DBG_DRAW_CONTACT_POINTS)
    yellow = np.all(img[:, :, :3] == (255, 255, 0), axis=2)
    assert yellow.sum() > 40  # measured 58
    # each yellow pixel lies on the projection of a contact line, mostly away from its foot on the
    # ground: t = 0 at the contact point, 1 at the line's upper end
    ps, pe = np.array([cam.project(p) for p in s]), np.array([cam.project(p) for p in e])
    ts = []
    for y, x in zip(*np.nonzero(yellow)):
        c = np.array([x + 0.5, y + 0.5])
        d = pe - ps
        t = np.clip(np.einsum("ij,ij->i", c - ps, d) / np.einsum("ij,ij->i", d, d), 0, 1)
        dist = np.linalg.norm(ps + t[:, None] * d - c, axis=1)
        k = np.argmin(dist)
        assert dist[k] < 1.5
        ts.append(t[k])
    assert np.mean(np.array(ts) > 0.1) > 0.8


def test_outlines_keep_red_aabbs_readable_on_red_boxes(red_boxes):
    world, cam, plain, ids = red_boxes
    on_boxes = ids >= 1
    img = wb.render(world, cam, debug_mode=wb.DBG_DRAW_AABB)
    bare = wb.render(world, cam, debug_mode=wb.DBG_DRAW_AABB, line_outline=False)
    seen = (visibly_changed(img, plain) & on_boxes).sum()
    seen_bare = (visibly_changed(bare, plain) & on_boxes).sum()
    assert seen > 900 and seen_bare < 0.5 * seen  # measured 1244 and 324
    # Bullet's color stays: the AABB's own pixels are pure red
    assert np.all(img[:, :, :3] == (255, 0, 0), axis=2).sum() > 500
    # the white wireframe stands out by itself: no outline is added to it
    wire = wb.render(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME)
    wire_bare = wb.render(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME, line_outline=False)
    assert np.array_equal(np.all(wire[:, :, :3] == 0, axis=2), np.all(wire_bare[:, :, :3] == 0, axis=2))


def test_line_width_and_lines_on_top(red_boxes):
    world, cam, plain, ids = red_boxes
    one = visibly_changed(wb.render(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME), plain).sum()
    three = visibly_changed(wb.render(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME, line_width=3), plain).sum()
    assert three > 2.5 * one  # measured 3361 against 1074
    top = wb.render(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME, lines_on_top=True)
    # the front box's hidden back-bottom corner edge shows only on top
    p = np.array([0.0, 0.0, 1.5])  # the middle of its back bottom edge
    x, y = (int(v) for v in cam.project(p))
    depth_tested = wb.render(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME)
    window = (slice(y - 1, y + 2), slice(x - 1, x + 2))
    assert np.all(top[window][:, :, :3] == 255, axis=2).any()
    assert not np.all(depth_tested[window][:, :, :3] == 255, axis=2).any()
    for kw in ({"line_width": 0}, {"line_width": 33}, {"line_width": 1.5}, {"line_depth_bias": -1e-3},
               {"lines_on_top": "yes"}, {"line_outline": 1}):
        with pytest.raises(wb.InvalidArgumentError):
            wb.render(world, cam, **kw)

