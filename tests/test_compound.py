"""wb.Compound: mass properties against closed forms and a Monte Carlo integration, the body's frame
(centre of mass, principal axes) and the compound's, contacts of every child against wb.collide's
pair routines (one manifold per pair of children), a dumbbell and a table that come to rest, a box
held between the walls of a U (opposite normals between one pair of bodies), a settling pile, rays
and images and debug lines against the same children as separate bodies, snapshots, USD both ways
(several colliders on one body authored by others), and the errors."""

import math

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdPhysics

import warpbody as wb
from reference import random_quat, rotation_matrix

DT = 1.0 / 60.0
Z90 = (0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))  # y onto -x: a y-axis shape along x


def dumbbell(r=0.15, d=0.45, bar_r=0.04, bar_h=0.35):
    """Two spheres of radius r at x = ±d on a bar (a cylinder along x)."""
    return wb.Compound([(wb.Cylinder(bar_r, bar_h), wb.Transform((0, 0, 0), Z90)),
                        (wb.Sphere(r), wb.Transform((-d, 0, 0))), (wb.Sphere(r), wb.Transform((d, 0, 0)))])


def _world_children(compound, position, rotation):
    """Each child as (shape, world position, world rotation) for a body at (position, rotation)."""
    from warpbody import quat

    return [(s, np.asarray(position) + quat.rotate(rotation, p), quat.mul(rotation, q))
            for s, p, q in compound.local_children]


def _hull_points(rng, n=12, size=0.15):
    return rng.normal(size=(n, 3)) * size


# -- mass properties and frames -------------------------------------------------------------------

def test_a_dumbbell_has_the_closed_form_mass_properties():
    r, d, br, bh = 0.15, 0.45, 0.04, 0.35
    c = dumbbell(r, d, br, bh)
    vs, vc = 4.0 / 3.0 * math.pi * r**3, math.pi * br**2 * 2 * bh
    assert c.volume() == pytest.approx(2 * vs + vc, rel=1e-12)
    m = 3.0
    ms, mc = m * vs / (2 * vs + vc), m * vc / (2 * vs + vc)
    ix = 2 * 0.4 * ms * r**2 + 0.5 * mc * br**2  # about the bar
    iy = 2 * (0.4 * ms * r**2 + ms * d**2) + mc * (3 * br**2 + 4 * bh**2) / 12.0
    np.testing.assert_allclose(c.center, 0.0, atol=1e-15)
    np.testing.assert_allclose(c.rotation, (0, 0, 0, 1), atol=1e-12)  # already principal: kept
    np.testing.assert_allclose(c.principal_inertia(m), (ix, iy, iy), rtol=1e-12)
    np.testing.assert_allclose(c.half_extents, (d + r, r, r), rtol=1e-12)


def test_an_asymmetric_compound_matches_a_monte_carlo_integration():
    """Two boxes in an L and a sphere beside them, none overlapping: centre of mass and inertia
    tensor from 10⁶ uniform points of their union."""
    parts = [(wb.Box((0.4, 0.1, 0.15)), wb.Transform((0.0, 0.0, 0.0))),
             (wb.Box((0.1, 0.3, 0.15)), wb.Transform((-0.3, 0.4, 0.0))),
             (wb.Sphere(0.2), wb.Transform((0.35, 0.35, 0.1)))]
    c = wb.Compound(parts)
    rng = np.random.default_rng(3)
    lo, hi = np.array([-0.45, -0.15, -0.2]), np.array([0.6, 0.75, 0.35])
    x = rng.uniform(lo, hi, size=(1_000_000, 3))
    inside = (np.all(np.abs(x) <= (0.4, 0.1, 0.15), axis=1) | np.all(np.abs(x - (-0.3, 0.4, 0)) <= (0.1, 0.3, 0.15), axis=1)
              | (np.linalg.norm(x - (0.35, 0.35, 0.1), axis=1) <= 0.2))
    pts = x[inside]
    volume = np.prod(hi - lo) * inside.mean()
    assert c.volume() == pytest.approx(volume, rel=5e-3)
    com = pts.mean(axis=0)
    np.testing.assert_allclose(c.center, com, atol=2e-3)
    d = pts - com
    tensor = np.eye(3) * np.mean(np.sum(d * d, axis=1)) - d.T @ d / len(d)  # per unit mass
    R = rotation_matrix(c.rotation)
    mine = R @ np.diag(c.principal_inertia(1.0)) @ R.T
    np.testing.assert_allclose(mine, tensor, atol=4e-3 * np.trace(tensor))
    assert np.max(np.abs(mine - np.diag(np.diag(mine)))) > 0.02 * np.trace(mine)  # not diagonal in the L's axes:
    assert abs(c.rotation[3]) < 0.999  # the body frame turned onto the principal axes


def test_body_pose_puts_every_child_where_the_compound_frame_says():
    rng = np.random.default_rng(4)
    c = wb.Compound([(wb.Box((0.3, 0.1, 0.2)), wb.Transform((0.2, 0.1, 0.0), random_quat(rng))),
                     (wb.ConvexHull(_hull_points(rng)), wb.Transform((-0.4, 0.0, 0.3), random_quat(rng))),
                     (wb.Cone(0.1, 0.2), wb.Transform((0.0, 0.5, 0.0)))])
    where, turn = np.array([1.0, 2.0, -3.0]), random_quat(rng)
    pos, rot = c.body_pose(where, turn)
    from warpbody import quat

    for (s, up, uq), (_, wp_, wq) in zip(c.children, _world_children(c, pos, rot)):
        np.testing.assert_allclose(wp_, where + quat.rotate(turn, up), atol=1e-12)
        assert abs(abs(np.dot(wq, quat.mul(turn, uq))) - 1.0) < 1e-12
    back_p, back_q = c.points_pose(pos, rot)
    np.testing.assert_allclose(back_p, where, atol=1e-12)
    assert abs(abs(np.dot(back_q, turn)) - 1.0) < 1e-12


def test_a_nested_compound_is_flattened_and_shapes_are_shared():
    box = wb.Box((0.1, 0.2, 0.3))
    inner = wb.Compound([(box, wb.Transform((0.5, 0, 0))), (wb.Sphere(0.1), wb.Transform((0, 0.4, 0)))])
    outer = wb.Compound([(inner, wb.Transform((0, 0, 1.0), Z90)), (box, wb.Transform())])
    from warpbody import quat

    flat = wb.Compound([(box, wb.Transform(quat.rotate(Z90, (0.5, 0, 0)) + (0, 0, 1.0), Z90)),
                        (wb.Sphere(0.1), wb.Transform(quat.rotate(Z90, (0, 0.4, 0)) + (0, 0, 1.0), Z90)),
                        (box, wb.Transform())])
    assert len(outer.children) == 3 and outer.children[0][0] is box
    np.testing.assert_allclose(outer.center, flat.center, atol=1e-12)
    np.testing.assert_allclose(outer.principal_inertia(1.0), flat.principal_inertia(1.0), rtol=1e-12)


@pytest.mark.parametrize("children, words", [
    ([], "at least one child"),
    ([(wb.Plane(), wb.Transform())], "a Plane"),
    ([(wb.TriangleMesh([(0, 0, 0), (1, 0, 0), (0, 0, 1)], [(0, 1, 2)]), wb.Transform())], "a TriangleMesh"),
    ([wb.Box((1, 1, 1))], "(shape, wb.Transform) pair"),
    ([(wb.Box((1, 1, 1)), ((0, 0, 0), (0, 0, 0, 1)))], "wb.Transform"),
    ([("box", wb.Transform())], "shape"),
    ([(wb.Sphere(0.1), wb.Transform((k, 0, 0))) for k in range(65)], "more than 64"),
    (5, "sequence"),
])
def test_bad_children_are_refused_by_name(children, words):
    with pytest.raises(wb.InvalidArgumentError, match="Compound") as e:
        wb.Compound(children)
    assert words in str(e.value)


def test_a_compound_is_immutable_and_collide_refuses_it():
    c = dumbbell()
    with pytest.raises(AttributeError):
        c.center = (0, 0, 0)
    with pytest.raises(ValueError):
        c.center[0] = 1.0
    with pytest.raises(wb.InvalidArgumentError, match="local_children"):
        wb.collide(c, (0, 0, 0), (0, 0, 0, 1), wb.Plane(), (0, 0, 0), (0, 0, 0, 1))


# -- contacts ---------------------------------------------------------------------------------------

def test_each_pair_of_children_gets_the_manifold_collide_gives():
    """A compound of four kinds overlapping a box, a sphere, a cylinder and the ground at random
    poses: the step's contacts (at its start) are, pair of children by pair of children, those of
    wb.collide for that child at its world pose (the pair routines are checked against their own
    references in tests/test_narrowphase.py)."""
    rng = np.random.default_rng(7)
    for trial in range(4):
        c = wb.Compound([(wb.Box((0.2, 0.1, 0.15)), wb.Transform((0.0, 0.0, 0.0), random_quat(rng))),
                         (wb.Sphere(0.12), wb.Transform((0.35, 0.1, 0.0))),
                         (wb.Capsule(0.06, 0.15), wb.Transform((-0.3, 0.05, 0.1), random_quat(rng))),
                         (wb.ConvexHull(_hull_points(rng, 10, 0.1)), wb.Transform((0.0, 0.25, -0.2)))])
        world = wb.World(gravity=(0, 0, 0), sleeping=False)
        others = [(wb.Plane(), (0, 0, 0)), (wb.Box((0.2, 0.2, 0.2)), (0.3, 0.45, 0.1)),
                  (wb.Sphere(0.2), (-0.45, 0.35, 0.1)), (wb.Cylinder(0.15, 0.2), (0.05, 0.35, -0.45))]
        statics = [world.create_body(s, mass=0.0, position=p, rotation=random_quat(rng) if not isinstance(s, wb.Plane)
                                     else (0, 0, 0, 1)) for s, p in others]
        pos, rot = np.array([0.0, 0.13, 0.0]), random_quat(rng)
        body = world.create_body(c, mass=1.0, position=pos, rotation=rot)
        start = {b.index: (b.position.copy(), b.rotation.copy()) for b in statics + [body]}
        world.step(DT)
        got = world.contacts()
        expected = 0
        for sb in statics:
            mine = (got.body_a == body.index) & (got.body_b == sb.index)
            assert not np.any((got.body_a == sb.index) & (got.body_b == body.index))  # the dynamic body owns it
            sep_got = np.sort(got.separation[mine])
            want = []
            for s, p, q in _world_children(c, pos, rot):
                m = wb.collide(s, p, q, sb.shape, *start[sb.index], margin=0.02)
                want += list(m.separations)
                for k in range(len(m)):  # each of its points is one of the step's, normal and all
                    mid = 0.5 * (m.points_a[k] + m.points_b[k])
                    near = np.linalg.norm(got.position[mine] - mid, axis=1)
                    j = int(np.argmin(near))
                    # (the GJK pairs converge to 0.5° from float32 inputs a rounding apart: tests/test_narrowphase.py)
                    assert near[j] < 2e-3, (trial, type(s).__name__, type(sb.shape).__name__)
                    np.testing.assert_allclose(got.normal[mine][j], m.normal, atol=1e-2)
            np.testing.assert_allclose(sep_got, np.sort(want), atol=1e-4)
            expected += len(want)
        assert expected >= 3 and len(got) == expected  # nothing else touched


def _pairs_between(world, a, b):
    c = world.contacts_buffers
    n = int(c.pair_count.numpy()[0])
    pairs, kids = c.pairs.numpy()[:n], c.pair_children.numpy()[:n]
    mine = ((pairs[:, 0] == a.index) & (pairs[:, 1] == b.index)) | ((pairs[:, 0] == b.index) & (pairs[:, 1] == a.index))
    return {tuple(k) for k in kids[mine]}


def test_two_compounds_pair_only_the_children_whose_boxes_meet():
    """Two dumbbells crossed, bar on bar (3 children each): of the 9 pairs of children, only the two
    bars' boxes meet, so the pair list holds that one pair and its manifold; the balls are 0.3 m
    from anything of the other."""
    world = wb.World(gravity=(0.0, 0.0, 0.0), sleeping=False)
    d = dumbbell()
    a = world.create_body(d, mass=1.0, position=(0.0, 0.0, 0.0))
    turn = (0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4))  # along z
    b = world.create_body(d, mass=1.0, position=(0.0, 0.079, 0.0), rotation=turn)
    world.step(DT)
    bar = [k for k, (s, _, _) in enumerate(d.local_children) if isinstance(s, wb.Cylinder)][0]
    assert _pairs_between(world, a, b) == {(bar, bar)}
    got = world.contacts()
    between = (got.body_a == a.index) & (got.body_b == b.index) | (got.body_a == b.index) & (got.body_b == a.index)
    assert between.sum() >= 1 and np.all(got.separation[between] < 0.0)


def test_a_fast_compound_meets_another_through_the_speculative_margin():
    """A dumbbell thrown down at 12 m/s (20 cm a step, more than the bars' 8 cm) onto another's bar:
    the bars' pair is made while they are still apart (the children's boxes grown by the step's
    motion), so the bar stops on the bar instead of passing through it."""
    world = wb.World(gravity=(0.0, 0.0, 0.0), sleeping=False)
    d = dumbbell()
    a = world.create_body(d, mass=0.0, position=(0.0, 0.0, 0.0))
    turn = (0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4))
    b = world.create_body(d, mass=1.0, position=(0.0, 0.5, 0.0), rotation=turn, linear_velocity=(0.0, -12.0, 0.0),
                          restitution=0.0)
    lowest = math.inf
    for _ in range(20):
        world.step(DT)
        lowest = min(lowest, float(b.position[1]))
    assert lowest > 0.08 - 0.01  # the bars' radii: 4 cm each


def test_a_box_between_the_walls_of_a_u_is_held_by_opposite_normals():
    """A static U of three boxes holds a box a little narrower than its gap, pushed at 2 m/s: it
    bounces between the two walls (manifolds of one pair of bodies with opposite normals) and never
    leaves, and comes to rest on the floor."""
    world = wb.World(sleeping=False)
    wb.scenes.ground(world)
    u = wb.Compound([(wb.Box((0.5, 0.05, 0.3)), wb.Transform((0, 0.05, 0))),
                     (wb.Box((0.05, 0.3, 0.3)), wb.Transform((-0.45, 0.4, 0))),
                     (wb.Box((0.05, 0.3, 0.3)), wb.Transform((0.45, 0.4, 0)))])
    ub = world.create_body(u, mass=0.0, position=u.body_pose()[0])
    box = world.create_body(wb.Box((0.3, 0.15, 0.15)), mass=1.0, position=(0, 0.26, 0), linear_velocity=(2.0, 0, 0),
                            restitution=0.5, friction=0.1)
    normals = set()
    for _ in range(240):
        world.step(DT)
        con = world.contacts()
        pair = ((con.body_a == box.index) & (con.body_b == ub.index)) | ((con.body_a == ub.index) & (con.body_b == box.index))
        sign = np.where(con.body_a[pair] == box.index, 1.0, -1.0)
        for n in con.normal[pair] * sign[:, None]:  # from the box to the U
            if abs(n[0]) > 0.9:
                normals.add(int(np.sign(n[0])))
        assert abs(box.position[0]) < 0.1 + 1e-3  # inside: the walls are 0.1 m beyond its ends
    assert normals == {-1, 1}
    assert box.position[1] == pytest.approx(0.25, abs=1.5e-3)  # on the U's floor (top at 0.1)
    assert np.linalg.norm(box.linear_velocity) < 0.05


def test_a_dropped_dumbbell_comes_to_rest_on_both_balls_and_sleeps():
    """Thrown tilted (its bar 17° from level), it lands on one ball, tips onto the other, slides to
    a stop and sleeps. (Spun about the vertical or rolled about its bar it would roll on for ever,
    as in Bullet: there is no rolling friction.)"""
    world = wb.World()
    wb.scenes.ground(world)
    b = world.create_body(dumbbell(), mass=2.0, position=(0, 1.0, 0), rotation=(0.0, 0.0, math.sin(0.15), math.cos(0.15)),
                          linear_velocity=(1.0, 0, 0), angular_velocity=(0, 0, 2.0))
    for _ in range(600):
        world.step(DT)
        if b.activation_state == wb.ISLAND_SLEEPING:
            break
    assert b.activation_state == wb.ISLAND_SLEEPING
    axis = rotation_matrix(b.rotation)[:, 0]  # the bar
    assert abs(axis[1]) < 2e-3  # level: both balls down
    assert b.position[1] == pytest.approx(0.15, abs=1e-3)


def test_a_table_on_four_legs_stands_level_and_tipped_over_rests_on_its_top():
    top = wb.Box((0.5, 0.03, 0.3))
    leg = wb.Box((0.03, 0.25, 0.03))
    table = wb.Compound([(top, wb.Transform((0, 0.53, 0)))] + [
        (leg, wb.Transform((sx * 0.45, 0.25, sz * 0.25))) for sx in (-1, 1) for sz in (-1, 1)])
    world = wb.World(sleeping=False)  # (a sleeping pair lists no contacts)
    wb.scenes.ground(world)
    pos, rot = table.body_pose((0, 0.02, 0))
    upright = world.create_body(table, mass=5.0, position=pos, rotation=rot)
    pos, rot = table.body_pose((3, 0.6, 0), (1.0, 0.0, 0.0, 0.0))  # upside down, dropped
    flipped = world.create_body(table, mass=5.0, position=pos, rotation=rot)
    for _ in range(300):
        world.step(DT)
    for body, want_y, want_up in ((upright, 0.0, 1.0), (flipped, 0.56, -1.0)):
        frame_p, frame_q = table.points_pose(body.position, body.rotation)
        assert frame_p[1] == pytest.approx(want_y, abs=1.5e-3)
        assert rotation_matrix(frame_q)[1, 1] == pytest.approx(want_up, abs=1e-3)
        assert np.linalg.norm(body.linear_velocity) < 0.02
    con = world.contacts()
    feet = (con.body_a == upright.index) | (con.body_b == upright.index)
    frame_p, frame_q = table.points_pose(upright.position, upright.rotation)
    local = (con.position[feet] - frame_p) @ rotation_matrix(frame_q)  # in the table's frame
    quadrants = {(int(np.sign(x)), int(np.sign(z))) for x, _, z in local}
    assert quadrants == {(-1, -1), (-1, 1), (1, -1), (1, 1)}  # every leg touches: a manifold each
    assert np.all(np.abs(local[:, 0]) > 0.4) and np.all(np.abs(local[:, 2]) > 0.2)  # under the legs only


def test_a_pile_of_compounds_settles_without_sinking():
    rng = np.random.default_rng(11)
    world = wb.World()
    wb.scenes.ground(world)
    kinds = [wb.Compound([(wb.Box((0.2, 0.04, 0.04)), wb.Transform()), (wb.Box((0.04, 0.2, 0.04)), wb.Transform()),
                          (wb.Box((0.04, 0.04, 0.2)), wb.Transform())]),  # a jack (dumbbells roll on for ever)
             wb.Compound([(wb.Box((0.2, 0.05, 0.05)), wb.Transform()), (wb.Box((0.05, 0.2, 0.05)), wb.Transform((0, 0.15, 0)))]),
             wb.Compound([(wb.ConvexHull(_hull_points(rng, 10, 0.08)), wb.Transform((0.1, 0, 0))),
                          (wb.Capsule(0.05, 0.1), wb.Transform((-0.1, 0, 0), Z90))])]
    bodies = [world.create_body(kinds[i % 3], mass=1.0, position=(rng.uniform(-0.3, 0.3), 0.3 + 0.3 * i,
                                                                  rng.uniform(-0.3, 0.3)), rotation=random_quat(rng))
              for i in range(18)]
    for _ in range(600):
        world.step(DT)
    assert np.all(np.isfinite(world.get_positions()))
    speeds = np.array([np.linalg.norm(b.linear_velocity) for b in bodies])
    assert np.all(speeds < 0.05)
    con = world.contacts()
    assert len(con) and con.separation.min() > -5e-3


# -- rays, images, lines ---------------------------------------------------------------------------

def _children_as_bodies(world, compound, pos, rot, **kw):
    return [world.create_body(s, position=p, rotation=q, **kw) for s, p, q in _world_children(compound, pos, rot)]


def test_rays_hit_a_compound_where_they_hit_its_children_as_separate_bodies():
    rng = np.random.default_rng(5)
    c = wb.Compound([(wb.Box((0.3, 0.1, 0.2)), wb.Transform((0.2, 0.1, 0.0), random_quat(rng))),
                     (wb.Sphere(0.2), wb.Transform((-0.3, 0.0, 0.1))),
                     (wb.ConvexHull(_hull_points(rng)), wb.Transform((0.0, 0.3, -0.3), random_quat(rng))),
                     (wb.Cone(0.15, 0.15), wb.Transform((0.0, -0.3, 0.2), random_quat(rng)))])
    pos, rot = np.array([0.5, 1.0, -0.2]), random_quat(rng)
    one, many = wb.World(gravity=(0, 0, 0)), wb.World(gravity=(0, 0, 0))
    body = one.create_body(c, mass=0.0, position=pos, rotation=rot)
    _children_as_bodies(many, c, pos, rot, mass=0.0)
    origins = pos + rng.normal(size=(400, 3)) * 2.0
    ends = pos + rng.normal(size=(400, 3)) * 0.3
    a, b = one.ray_cast_batch(origins, ends), many.ray_cast_batch(origins, ends)
    np.testing.assert_array_equal(a.hit, b.hit)
    assert a.hit.sum() > 80
    assert np.all(a.body[a.hit] == body.index)
    np.testing.assert_allclose(a.fraction[a.hit], b.fraction[b.hit], atol=1e-5)
    np.testing.assert_allclose(a.normal[a.hit], b.normal[b.hit], atol=2e-4)


def test_a_compound_renders_and_draws_as_its_children_do():
    rng = np.random.default_rng(6)
    c = wb.Compound([(wb.Box((0.4, 0.1, 0.2)), wb.Transform((0.1, 0.0, 0.0), random_quat(rng))),
                     (wb.ConvexHull(_hull_points(rng, 12, 0.2)), wb.Transform((-0.4, 0.3, 0.0))),
                     (wb.Box((0.1, 0.3, 0.1)), wb.Transform((0.3, 0.4, 0.1)))])
    pos, rot = np.array([0.0, 0.5, 0.0]), random_quat(rng)
    one, many = wb.World(gravity=(0, 0, 0)), wb.World(gravity=(0, 0, 0))
    one.create_body(c, mass=0.0, position=pos, rotation=rot, color=(0.8, 0.3, 0.2))
    _children_as_bodies(many, c, pos, rot, mass=0.0, color=(0.8, 0.3, 0.2))
    cam = wb.Camera(position=(1.5, 1.5, 2.5), target=(0, 0.5, 0), width=160, height=120)
    ia, ib = wb.render(one, cam), wb.render(many, cam)
    differ = np.any(ia != ib, axis=-1)
    background = np.all(ib == ib[0, 0], axis=-1)
    assert (~background).mean() > 0.02
    assert differ.mean() < 0.005  # edge pixels of float rounding at most
    flags = wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_NORMALS
    sa, ea, ca = one.debug_lines(flags)
    sb, eb, cb = many.debug_lines(flags)
    assert len(sa) == len(sb) > 0
    # the compound draws each child's wireframe, then each child's normals; the bodies draw one body
    # at a time: the same lines, in another order
    key = lambda s, e: np.lexsort(np.round(np.c_[s, e], 4).T)  # noqa: E731
    np.testing.assert_allclose(sa[key(sa, ea)], sb[key(sb, eb)], atol=1e-5)
    np.testing.assert_allclose(ea[key(sa, ea)], eb[key(sb, eb)], atol=1e-5)


# -- snapshots and USD ---------------------------------------------------------------------------

def _compound_scene(rng):
    world = wb.World()
    wb.scenes.ground(world)
    hull = wb.ConvexHull(_hull_points(rng, 10, 0.15))
    c = wb.Compound([(wb.Box((0.25, 0.08, 0.1)), wb.Transform()), (wb.Sphere(0.12), wb.Transform((0.35, 0.1, 0))),
                     (hull, wb.Transform((-0.35, 0.0, 0.0), random_quat(rng))), (wb.Cone(0.1, 0.1), wb.Transform((0, 0.2, 0)))])
    bodies = [world.create_body(c, mass=2.0, position=(0.2 * i, 0.6 + 0.5 * i, 0), rotation=random_quat(rng))
              for i in range(3)]
    world.create_body(c, mass=0.0, position=(3, 0.3, 0))
    world.create_body(hull, mass=1.0, position=(3, 1.2, 0))
    return world, bodies


def test_a_snapshot_file_of_compounds_replays_bit_for_bit(tmp_path):
    world, _ = _compound_scene(np.random.default_rng(2))
    for _ in range(40):
        world.step(DT)
    path = tmp_path / "c.npz"
    world.save(path)
    for _ in range(60):
        world.step(DT)
    want = world.get_positions().copy(), world.get_rotations().copy()
    again = wb.load_world(path)
    for _ in range(60):
        again.step(DT)
    np.testing.assert_array_equal(again.get_positions(), want[0])
    np.testing.assert_array_equal(again.get_rotations(), want[1])
    world.restore_state(path)
    for _ in range(60):
        world.step(DT)
    np.testing.assert_array_equal(world.get_positions(), want[0])


def test_usd_export_then_load_gives_the_same_bodies_and_motion(tmp_path):
    world, bodies = _compound_scene(np.random.default_rng(8))
    for _ in range(200):  # at rest (a flying body's next steps depend on the warm start a file leaves out)
        world.step(DT)
    rec = wb.UsdRecorder(world, str(tmp_path / "c.usda"))
    rec.record()
    rec.save()
    loaded, handles = wb.load_usd(str(tmp_path / "c.usda"))
    assert loaded.body_count == world.body_count
    for b in world.bodies:
        other = handles[rec.body_path(b)] if b.mass > 0 or isinstance(b.shape, wb.Compound) else \
            handles[rec.geometry_path(b)]
        np.testing.assert_allclose(other.position, b.position, atol=1e-5)
        assert abs(abs(np.dot(other.rotation, b.rotation)) - 1.0) < 1e-6
        assert other.mass == pytest.approx(b.mass, rel=1e-6)
        if isinstance(b.shape, wb.Compound):
            assert isinstance(other.shape, wb.Compound) and len(other.shape.children) == 4
            np.testing.assert_allclose(other.shape.principal_inertia(1.0), b.shape.principal_inertia(1.0), rtol=1e-5)
    for _ in range(60):
        world.step(DT)
        loaded.step(DT)
    np.testing.assert_allclose(loaded.get_positions(), world.get_positions(), atol=1e-3)


def test_a_rigid_body_with_several_colliders_authored_by_hand_loads_as_a_compound(tmp_path):
    """A body Xform with two cubes and a sphere under it (one cube turned), density 1000: one
    compound body at their centre of mass, mass density × volume, resting on the ground on its
    lowest child."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "hand.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.Scene.Define(stage, "/scene")
    ground = UsdGeom.Cube.Define(stage, "/ground")
    ground.CreateSizeAttr(2.0)
    ground.AddScaleOp().Set(Gf.Vec3f(5, 0.5, 5))
    ground.AddTranslateOp().Set(Gf.Vec3d(0, -1, 0))  # (applied first: top at y = 0)
    UsdPhysics.CollisionAPI.Apply(ground.GetPrim())
    body = UsdGeom.Xform.Define(stage, "/body")
    body.AddTranslateOp().Set(Gf.Vec3d(0.0, 1.0, 0.0))
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    UsdPhysics.MassAPI.Apply(body.GetPrim()).CreateDensityAttr(1000.0)
    for name, at, size in (("a", (-0.3, 0, 0), 0.2), ("b", (0.3, 0, 0), 0.2)):
        cube = UsdGeom.Cube.Define(stage, f"/body/{name}")
        cube.CreateSizeAttr(size)
        cube.AddTranslateOp().Set(Gf.Vec3d(*at))
        cube.AddRotateYOp().Set(30.0 if name == "b" else 0.0)
        UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    ball = UsdGeom.Sphere.Define(stage, "/body/ball")
    ball.CreateRadiusAttr(0.15)
    ball.AddTranslateOp().Set(Gf.Vec3d(0, 0.25, 0))
    UsdPhysics.CollisionAPI.Apply(ball.GetPrim())
    stage.Save()
    world, handles = wb.load_usd(str(tmp_path / "hand.usda"))
    b = handles["/body"]
    assert isinstance(b.shape, wb.Compound) and len(b.shape.children) == 3
    turns = [float(np.degrees(2 * math.asin(min(1.0, abs(q[1]))))) for _, _, q in b.shape.children]
    assert turns == pytest.approx([0.0, 30.0, 0.0], abs=1e-4)  # cube b turned 30° about y, in stage order
    np.testing.assert_allclose([p for _, p, _ in b.shape.children], [(-0.3, 0, 0), (0.3, 0, 0), (0, 0.25, 0)],
                               atol=1e-6)
    volume = 2 * 0.2**3 + 4 / 3 * math.pi * 0.15**3
    assert b.mass == pytest.approx(1000.0 * volume, rel=1e-5)
    com_y = (4 / 3 * math.pi * 0.15**3) * 0.25 / volume
    np.testing.assert_allclose(b.position, (0.0, 1.0 + com_y, 0.0), atol=1e-6)
    for _ in range(120):
        world.step(DT)
    frame_p, frame_q = b.shape.points_pose(b.position, b.rotation)
    assert frame_p[1] == pytest.approx(0.1, abs=1.5e-3)  # the cubes' bottoms on the ground
    assert rotation_matrix(frame_q)[1, 1] == pytest.approx(1.0, abs=1e-3)


def test_a_scaled_body_places_its_colliders_in_metres(tmp_path):
    """A body prim scaled by 2 with a cube at (0.25, 0, 0) in its frame and a sphere at (-0.25, 0, 0):
    the children sit 0.5 m either side in the world (the scale applies to offsets as to sizes);
    a body with one collider off its origin is that shape, placed where the collider is."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "scaled.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.Scene.Define(stage, "/scene")
    body = UsdGeom.Xform.Define(stage, "/body")
    body.AddTranslateOp().Set(Gf.Vec3d(1.0, 2.0, 3.0))
    body.AddScaleOp().Set(Gf.Vec3f(2.0, 2.0, 2.0))
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    cube = UsdGeom.Cube.Define(stage, "/body/cube")
    cube.CreateSizeAttr(0.2)
    cube.AddTranslateOp().Set(Gf.Vec3d(0.25, 0, 0))
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    ball = UsdGeom.Sphere.Define(stage, "/body/ball")
    ball.CreateRadiusAttr(0.1)
    ball.AddTranslateOp().Set(Gf.Vec3d(-0.25, 0, 0))
    UsdPhysics.CollisionAPI.Apply(ball.GetPrim())
    one = UsdGeom.Xform.Define(stage, "/one")
    one.AddTranslateOp().Set(Gf.Vec3d(5.0, 2.0, 0.0))
    one.AddScaleOp().Set(Gf.Vec3f(2.0, 2.0, 2.0))
    UsdPhysics.RigidBodyAPI.Apply(one.GetPrim())
    off = UsdGeom.Cube.Define(stage, "/one/cube")
    off.CreateSizeAttr(0.2)
    off.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, 0.5))
    off.AddRotateXOp().Set(90.0)
    UsdPhysics.CollisionAPI.Apply(off.GetPrim())
    stage.Save()
    world, handles = wb.load_usd(str(tmp_path / "scaled.usda"))
    b = handles["/body"]
    world_children = sorted((type(s).__name__, tuple(np.round(p, 6))) for s, p, _ in
                            _world_children(b.shape, b.position, b.rotation))
    assert world_children == [("Box", (1.5, 2.0, 3.0)), ("Sphere", (0.5, 2.0, 3.0))]
    np.testing.assert_allclose(b.shape.children[0][0].half_extents, 0.2, rtol=1e-6)  # 0.2 / 2, scaled by 2
    assert b.shape.children[1][0].radius == pytest.approx(0.2)
    o = handles["/one"]
    assert isinstance(o.shape, wb.Box)
    np.testing.assert_allclose(o.position, (5.0, 2.0, 1.0), atol=1e-6)
    assert abs(abs(np.dot(o.rotation, (math.sin(math.pi / 4), 0, 0, math.cos(math.pi / 4)))) - 1) < 1e-6


def test_a_version_2_snapshot_file_loads_without_children(tmp_path):
    """A file from before compounds (version 2: no compound rows, no pair children) loads and steps
    on as the world it was saved from."""
    import json

    from reference import snapshot_checksum

    world = wb.World()
    wb.scenes.ground(world)
    for k in range(3):
        world.create_body(wb.Box((0.2, 0.2, 0.2)), position=(0.1 * k, 0.3 + 0.45 * k, 0))
    for _ in range(30):
        world.step(DT)
    world.save(tmp_path / "new.npz")
    with np.load(tmp_path / "new.npz") as z:
        old = {k: z[k] for k in z.files}
    old["header"] = np.frombuffer(json.dumps({"format": "warpbody-snapshot", "version": 2}).encode(), np.uint8)
    for name in ("h/bodies/compound_index", "a/contacts/pair_children", "a/contacts/prev_pair_children"):
        del old[name]
    old["checksum"] = snapshot_checksum(old)
    np.savez(tmp_path / "old.npz", **old)
    loaded = wb.load_world(tmp_path / "old.npz")
    for _ in range(60):
        world.step(DT)
        loaded.step(DT)
    np.testing.assert_array_equal(loaded.get_positions(), world.get_positions())


def test_a_first_compound_after_steps_and_a_restore_to_before_it_replay_bit_for_bit():
    """Steps without compounds, a snapshot, a compound added (the pairs become pairs of children),
    steps, a restore to before it: the run from the snapshot repeats to the bit."""
    world = wb.World()
    wb.scenes.ground(world)
    world.create_bodies(wb.Box((0.2, 0.2, 0.2)), masses=1.0, positions=[(0.05 * k, 0.3 + 0.45 * k, 0) for k in range(4)])
    for _ in range(20):
        world.step(DT)
    snap = world.save_state()
    for _ in range(40):
        world.step(DT)
    want = world.get_positions().copy()
    world.restore_state(snap)
    world.create_body(dumbbell(), mass=1.0, position=(2, 1, 0))
    for _ in range(40):
        world.step(DT)
    world.restore_state(snap)
    for _ in range(40):
        world.step(DT)
    np.testing.assert_array_equal(world.get_positions()[:len(want)], want)


def test_a_static_compound_of_twelve_children_goes_through_usd_in_order(tmp_path):
    world = wb.World()
    kids = [(wb.Box((0.05, 0.05 + 0.01 * k, 0.05)), wb.Transform((0.2 * k, 0.0, 0.0))) for k in range(12)]
    c = wb.Compound(kids)
    body = world.create_body(c, mass=0.0, position=(0, 1, 0))
    rec = wb.UsdRecorder(world, str(tmp_path / "twelve.usda"))
    rec.record()
    rec.save()
    loaded, handles = wb.load_usd(str(tmp_path / "twelve.usda"))
    got = handles[rec.body_path(body)]
    assert got.mass == 0.0 and isinstance(got.shape, wb.Compound)
    np.testing.assert_allclose([s.half_extents for s, _, _ in got.shape.local_children],
                               [s.half_extents for s, _, _ in c.local_children], rtol=1e-6)
    np.testing.assert_allclose([p for _, p, _ in got.shape.local_children], [p for _, p, _ in c.local_children],
                               atol=1e-6)


# -- per-child materials ----------------------------------------------------------------------------
SLOPE = math.radians(10.0)


def _sled_on_a_slope(materials, body_friction, ground_friction=0.1):
    """A compound sled (two 0.5 m runners 0.6 m apart) resting on a 10° static slope; returns the
    distance it moves down the slope between t = 0.5 s and 1.5 s (sleeping off)."""
    world = wb.World(sleeping=False)
    turn = (0.0, 0.0, math.sin(SLOPE / 2), math.cos(SLOPE / 2))  # about z: downhill is -x
    world.create_body(wb.Box((20.0, 0.5, 5.0)), mass=0.0, rotation=turn, friction=ground_friction)
    runners = [(wb.Box((0.25, 0.25, 0.5)), wb.Transform((x, 0.0, 0.0)), m) for x, m in zip((-0.3, 0.3), materials)]
    normal = np.array([-math.sin(SLOPE), math.cos(SLOPE), 0.0])
    sled = world.create_body(wb.Compound(runners), mass=2.0, position=tuple(normal * 0.751), rotation=turn,
                             friction=body_friction)
    for _ in range(30):
        world.step(DT)
    start = sled.position.copy()
    for _ in range(60):
        world.step(DT)
    return float(np.linalg.norm(sled.position - start))


def test_a_compound_childs_own_friction_decides_its_slide():
    """Runners of μ 0.1 on a μ 0.1 slope slide at a = g(sin θ − μ cos θ) (pair μ sqrt(0.1·0.1)) within
    5 %, though the body's own friction (0.9) would hold it; runners of μ 0.9 hold a body of μ 0.1,
    and a sled without materials takes its body's either way."""
    a = 9.81 * (math.sin(SLOPE) - 0.1 * math.cos(SLOPE))
    want = 0.5 * a * (1.5**2 - 0.5**2)
    icy = wb.Material(0.1)
    assert _sled_on_a_slope((icy, icy), body_friction=0.9) == pytest.approx(want, rel=0.05)
    assert _sled_on_a_slope((None, None), body_friction=0.1) == pytest.approx(want, rel=0.05)
    grippy = wb.Material(0.9)
    assert _sled_on_a_slope((grippy, grippy), body_friction=0.1) < 1e-4
    assert _sled_on_a_slope((None, None), body_friction=0.9) < 1e-4
    # one runner icy, one grippy (pair μ sqrt(0.9·0.1) = 0.3 > tan 10°): the grippy one holds while the
    # icy one creeps round it, far less far than two icy runners go
    assert 1e-3 < _sled_on_a_slope((icy, grippy), body_friction=0.1) < 0.2 * want


def test_a_compound_childs_own_restitution_bounces_it():
    """A one-child compound ball with Material(restitution=0.8) on a body of restitution 0 bounces
    as a plain ball of restitution 0.8 does (pairs take max(a, b)); without the material it does not."""
    def apex(shape, restitution):
        world = wb.World()
        wb.scenes.ground(world)
        ball = world.create_body(shape, mass=1.0, position=(0.0, 2.0, 0.0), restitution=restitution)
        top, landed, prev = 0.0, False, 0.0
        for _ in range(150):
            world.step(DT)
            v = ball.linear_velocity[1]
            landed = landed or ball.position[1] < 0.6
            if landed and v < 0 < prev:
                top = max(top, ball.position[1])
            prev = v
        return top

    sphere = wb.Sphere(0.5)
    plain = apex(sphere, 0.8)
    assert plain > 1.3  # (1.5 m of fall: e² · 1.5 + 0.5 ≈ 1.46)
    bouncy = wb.Compound([(sphere, wb.Transform(), wb.Material(0.6, 0.8))])
    assert apex(bouncy, 0.0) == pytest.approx(plain, abs=0.02)
    assert apex(wb.Compound([(sphere, wb.Transform())]), 0.0) < 0.6


def test_materials_survive_nesting_snapshots_and_usd(tmp_path):
    """A nested compound keeps its children's materials (the outer item's fills the ones without);
    a snapshot file and a UsdRecorder file bring them back, and the loaded sled slides as the first."""
    icy, grippy = wb.Material(0.1, 0.25), wb.Material(0.9)
    inner = wb.Compound([(wb.Box((0.1, 0.1, 0.1)), wb.Transform(), icy), (wb.Sphere(0.1), wb.Transform((0.3, 0, 0)))])
    outer = wb.Compound([(inner, wb.Transform((0.0, 0.5, 0.0)), grippy), (wb.Box((0.2, 0.1, 0.2)), wb.Transform())])
    assert outer.materials == (icy, grippy, None)
    world = wb.World()
    wb.scenes.ground(world)
    b = world.create_body(outer, mass=1.0, position=(0.0, 1.0, 0.0))
    world.save(tmp_path / "m.npz")
    again = wb.load_world(tmp_path / "m.npz")
    assert again.handle(b.index).shape.materials == (icy, grippy, None)
    rec = wb.UsdRecorder(world, str(tmp_path / "m.usda"))
    rec.record()
    rec.save()
    loaded, handles = wb.load_usd(str(tmp_path / "m.usda"))
    got = handles[rec.body_path(b)].shape.materials
    # the colliders' materials differ, so each child has its own; the one without had the body's (0.6, 0)
    np.testing.assert_allclose([(m.friction, m.restitution) for m in got], [(0.1, 0.25), (0.9, 0.0), (0.6, 0.0)],
                               rtol=1e-6)


def test_a_hand_authored_body_of_two_differently_bound_colliders_keeps_both(tmp_path):
    """UsdPhysics: one rigid body, a collider bound to an icy material and one to a rubber one: each
    child keeps its collider's friction and restitution (it was one material, the first's, with a
    warning); a body whose colliders share a material has no per-child ones."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "mat.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdPhysics.Scene.Define(stage, "/scene")
    from pxr import UsdShade

    mats = {}
    for name, (f, e) in (("ice", (0.05, 0.1)), ("rubber", (0.95, 0.7))):
        m = UsdShade.Material.Define(stage, f"/mats/{name}")
        api = UsdPhysics.MaterialAPI.Apply(m.GetPrim())
        api.CreateDynamicFrictionAttr(f)
        api.CreateStaticFrictionAttr(f)
        api.CreateRestitutionAttr(e)
        mats[name] = m
    for body_name, binds in (("mixed", ("ice", "rubber")), ("same", ("ice", "ice"))):
        body = UsdGeom.Xform.Define(stage, f"/{body_name}")
        body.AddTranslateOp().Set(Gf.Vec3d(0.0 if body_name == "mixed" else 3.0, 1.0, 0.0))
        UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
        for k, bind in enumerate(binds):
            cube = UsdGeom.Cube.Define(stage, f"/{body_name}/c{k}")
            cube.CreateSizeAttr(0.2)
            cube.AddTranslateOp().Set(Gf.Vec3d(-0.2 + 0.4 * k, 0, 0))
            UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
            UsdShade.MaterialBindingAPI.Apply(cube.GetPrim()).Bind(mats[bind], UsdShade.Tokens.weakerThanDescendants,
                                                                   "physics")
    stage.Save()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", wb.WarpbodyWarning)
        world, handles = wb.load_usd(str(tmp_path / "mat.usda"))
    mixed = handles["/mixed"].shape.materials
    np.testing.assert_allclose([(m.friction, m.restitution) for m in mixed], [(0.05, 0.1), (0.95, 0.7)], rtol=1e-6)
    assert handles["/same"].shape.materials == (None, None)
    assert handles["/same"].friction == pytest.approx(0.05)


def test_a_collider_material_out_of_range_is_refused_naming_the_collider(tmp_path):
    """A body whose colliders' materials differ, one of them with a restitution of 1.5: the error names
    the collider and its material (and nothing is loaded)."""
    from pxr import UsdShade

    stage = Usd.Stage.CreateNew(str(tmp_path / "bad.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdPhysics.Scene.Define(stage, "/scene")
    body = UsdGeom.Xform.Define(stage, "/body")
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    for k, e in enumerate((0.2, 1.5)):
        m = UsdShade.Material.Define(stage, f"/mats/m{k}")
        UsdPhysics.MaterialAPI.Apply(m.GetPrim()).CreateRestitutionAttr(e)
        cube = UsdGeom.Cube.Define(stage, f"/body/c{k}")
        cube.CreateSizeAttr(0.2)
        cube.AddTranslateOp().Set(Gf.Vec3d(0.3 * k, 0, 0))
        UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
        UsdShade.MaterialBindingAPI.Apply(cube.GetPrim()).Bind(m, UsdShade.Tokens.weakerThanDescendants, "physics")
    stage.Save()
    with pytest.raises(wb.InvalidArgumentError, match=r"/body/c1: its physics material /mats/m1: .*restitution"):
        wb.load_usd(str(tmp_path / "bad.usda"))
