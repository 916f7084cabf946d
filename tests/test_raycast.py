"""Ray tests, filters, picking, shoot_box and destroy_at (issue 5).

The reference for ray–shape hits is independent of the kernels' closed forms: sphere tracing of
each shape's exact signed distance function in numpy (float64), with the normal checked by moving
off the surface along it (the distance must grow by exactly the step).
"""

import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import warpbody as wb
from reference import hull_sdf, rotation_matrix


# ----------------------------------------------------------------------------------------------
# numpy reference
def _sdf_local(shape, p):
    if isinstance(shape, wb.Box):
        q = np.abs(p) - np.asarray(shape.half_extents)
        return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)
    if isinstance(shape, wb.Sphere):
        return np.linalg.norm(p, axis=-1) - shape.radius
    if isinstance(shape, wb.Capsule):
        c = np.zeros_like(p)
        c[..., 1] = np.clip(p[..., 1], -shape.half_height, shape.half_height)
        return np.linalg.norm(p - c, axis=-1) - shape.radius
    if isinstance(shape, wb.Cylinder):
        d = np.stack([np.hypot(p[..., 0], p[..., 2]) - shape.radius, np.abs(p[..., 1]) - shape.half_height], -1)
        return np.minimum(d.max(axis=-1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=-1)
    if isinstance(shape, wb.Cone):  # exact: distance in (ρ, y) to the base and the side segments
        r, h = shape.radius, shape.half_height
        rho, y = np.hypot(p[..., 0], p[..., 2]), p[..., 1]
        yb, ya = -0.5 * h, 1.5 * h
        d_base = np.hypot(np.maximum(rho - r, 0.0), y - yb)
        ex, ey = -r, ya - yb  # the side from the rim (r, yb) to the apex (0, ya)
        t = np.clip(((rho - r) * ex + (y - yb) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        d_side = np.hypot(rho - (r + t * ex), y - (yb + t * ey))
        inside = (y >= yb) & (y <= ya) & (rho <= r * (ya - y) / (ya - yb))
        return np.where(inside, -1.0, 1.0) * np.minimum(d_base, d_side)
    if isinstance(shape, wb.ConvexHull):
        return hull_sdf(shape.vertices, shape.faces, p)
    if isinstance(shape, wb.Plane):
        return p @ np.asarray(shape.normal) - shape.offset
    raise TypeError(shape)


def _sdf(shape, pos, rot, p):
    return _sdf_local(shape, (p - pos) @ rotation_matrix(rot))  # world -> body: R^T (p - x)


def _reference(shape, pos, rot, a, b, samples=3000):
    """Per ray: (clear, hit, fraction). ``clear`` drops grazing rays (they pass within 1 mm of the
    surface without entering 1 mm deep), where float32 and float64 may disagree."""
    d = b - a
    L = np.linalg.norm(d, axis=1)
    u = d / L[:, None]
    if isinstance(shape, wb.ConvexHull):
        return _hull_reference(shape, pos, rot, a, b)
    s = np.linspace(0.0, 1.0, samples)
    dense = np.stack([_sdf(shape, pos, rot, a + f * d) for f in s], 1)  # (n, samples)
    lo = dense.min(axis=1)
    clear = (np.abs(lo) > 1e-3) & (dense[:, 0] > 1e-3)
    hit = lo < 0.0
    t = np.zeros(len(a))
    for _ in range(4000):  # sphere tracing: never steps past the surface
        t = np.minimum(t + np.maximum(_sdf(shape, pos, rot, a + t[:, None] * u), 0.0), 2.0 * L)
    t = np.where(hit, t, np.inf)
    return clear, hit, t / L


def _hull_reference(shape, pos, rot, a, b, samples=3000):
    """``_reference`` for a hull, by its half spaces (no distance field: sphere tracing one would
    take minutes): the first inside sample along the ray, then bisection; ``clear`` where the ray
    goes 1 mm deep or stays 1 mm outside one face plane (a lower bound of the distance)."""
    R = rotation_matrix(rot)
    v = np.asarray(shape.vertices, dtype=np.float64)
    planes = []
    for f in shape.faces:
        q = v[list(f)]
        n = np.cross(q[1] - q[0], q[2] - q[0])
        n /= np.linalg.norm(n)
        planes.append((*(R @ n), n @ q[0] + (R @ n) @ pos))
    planes = np.array(planes)

    def height(x):  # max over faces of n·x - d: <= 0 inside, a lower bound of the distance outside
        return (x @ planes[:, :3].T - planes[:, 3]).max(axis=-1)

    f = np.linspace(0.0, 1.0, samples)
    x = a[:, None, :] + f[None, :, None] * (b - a)[:, None, :]
    h = height(x)
    hit = (h <= 0.0).any(axis=1)
    clear = (h[:, 0] > 1e-3) & ((h.min(axis=1) < -1e-3) | (h.min(axis=1) > 1e-3))
    first = np.argmax(h <= 0.0, axis=1)
    lo, hi = f[np.maximum(first - 1, 0)], f[first]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        inside = height(a + mid[:, None] * (b - a)) <= 0.0
        hi, lo = np.where(inside, mid, hi), np.where(inside, lo, mid)
    return clear, hit, np.where(hit, hi, np.inf)


SHAPES = [wb.Box((0.7, 0.3, 1.1)), wb.Sphere(0.8), wb.Capsule(0.4, 0.9), wb.Cylinder(0.6, 0.5),
          wb.Cone(0.7, 0.5), wb.ConvexHull(np.random.default_rng(5).normal(size=(24, 3)) * (0.8, 0.5, 0.6)),
          wb.Plane((0.3, 0.9, -0.2), 0.4)]


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_ray_vs_shape_at_random_rotations_matches_sdf_reference(shape, rng):
    n_poses, n = 4, 500
    checked_hits = checked_misses = 0
    for _ in range(n_poses):
        world = wb.World(gravity=(0, 0, 0))
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        pos = rng.uniform(-2, 2, 3)
        mass = 0.0 if isinstance(shape, wb.Plane) else 1.0
        body = world.create_body(shape, mass=mass, position=pos, rotation=q)
        dirs = rng.normal(size=(n, 3))
        a = pos + 4.0 * dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        aim = pos + rng.uniform(-1.5, 1.5, (n, 3))
        b = a + 8.0 * (aim - a) / np.linalg.norm(aim - a, axis=1, keepdims=True)
        res = world.ray_cast_batch(a, b)
        clear, hit, frac = _reference(shape, pos, q, a, b)
        k = clear
        assert np.array_equal(res.hit[k], hit[k])
        assert np.all(res.body[res.hit] == body.index) and np.all(res.body[~res.hit] == -1)
        h = k & hit
        L = np.linalg.norm(b - a, axis=1)
        assert np.allclose(res.fraction[h] * L[h], frac[h] * L[h], atol=5e-5)  # metres
        assert np.allclose(res.point[h], a[h] + res.fraction[h, None] * (b - a)[h], atol=1e-5)
        assert np.allclose(_sdf(shape, pos, q, res.point[h].astype(np.float64)), 0.0, atol=2e-5)
        nrm = res.normal[h].astype(np.float64)
        assert np.allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-5)
        assert np.all(np.einsum("ij,ij->i", nrm, b[h] - a[h]) < 0)  # faces the ray
        step = 1e-3  # the outward normal: stepping off along it adds exactly the step
        assert np.allclose(_sdf(shape, pos, q, res.point[h] + step * nrm), step, atol=1e-4)
        assert np.all(res.fraction[~res.hit] == 1.0)
        checked_hits += int(h.sum())
        checked_misses += int((k & ~hit).sum())
    assert checked_hits > 200 and checked_misses > 50  # both outcomes exercised


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_ray_starting_inside_does_not_hit_that_shape(shape, rng):
    """Documented behaviour (Bullet's): a ray that starts inside a shape reports no hit on it,
    and goes on to hit what lies beyond."""
    world = wb.World(gravity=(0, 0, 0))
    mass = 0.0 if isinstance(shape, wb.Plane) else 1.0
    body = world.create_body(shape, mass=mass, rotation=(0.0, 0.0, np.sin(0.3), np.cos(0.3)))
    p = rng.uniform(-1.2, 1.2, (4000, 3))
    inside = p[_sdf(shape, np.zeros(3), (0.0, 0.0, np.sin(0.3), np.cos(0.3)), p) < -0.01][:200]
    assert len(inside) >= 50
    d = rng.normal(size=inside.shape)
    ends = inside + 5.0 * d / np.linalg.norm(d, axis=1, keepdims=True)
    assert not world.ray_cast_batch(inside, ends).hit.any()
    r = world.ray_test(inside[0], ends[0])
    assert not r.has_hit and r.body is None and r.fraction == 1.0
    assert not world.ray_test_all(inside[0], ends[0])
    # the ray goes on to hit what lies beyond: a wall at x = 7.5
    wall = world.create_body(wb.Box((0.5, 10.0, 10.0)), mass=0.0, position=(8.0, 0.0, 0.0))
    res = world.ray_cast_batch(inside, inside + (12.0, 0.0, 0.0))
    assert np.all(res.body == wall.index)
    assert np.allclose(res.point[:, 0], 7.5, atol=1e-5)
    # from outside, the same segments reversed enter the shape (the plane: from above it)
    back = world.ray_cast_batch(inside + (12.0, 0.0, 0.0), inside, exclude=[wall])
    if not isinstance(shape, wb.Plane):
        assert np.all(back.body == body.index)


# points exactly on each unrotated shape's surface (exact in float32) and the outward normal there
ON_SURFACE = [
    (wb.Box((0.7, 0.3, 1.1)), [(0.7, 0.1, 0.2), (0.2, -0.3, 0.5), (0.1, 0.1, 1.1)],
     [(1, 0, 0), (0, -1, 0), (0, 0, 1)]),
    (wb.Sphere(0.8), [(0.8, 0.0, 0.0), (0.0, -0.8, 0.0)], [(1, 0, 0), (0, -1, 0)]),
    (wb.Capsule(0.4, 0.9), [(0.4, 0.5, 0.0), (0.0, -0.2, -0.4)], [(1, 0, 0), (0, 0, -1)]),
    (wb.Cylinder(0.6, 0.5), [(0.6, 0.2, 0.0), (0.1, 0.5, 0.2), (0.0, -0.5, 0.0)],
     [(1, 0, 0), (0, 1, 0), (0, -1, 0)]),
    # the cone r = h = 0.5: base at y = -0.25, apex at 0.75; the side at y = 0.25 has ρ = 0.25
    (wb.Cone(0.5, 0.5), [(0.25, 0.25, 0.0), (0.1, -0.25, 0.2)],
     [(2 / math.sqrt(5), 1 / math.sqrt(5), 0), (0, -1, 0)]),
    (wb.Plane((0.0, 1.0, 0.0), 0.4), [(1.0, 0.4, 2.0)], [(0, 1, 0)]),
]


@pytest.mark.parametrize("shape,points,normals", ON_SURFACE, ids=lambda s: type(s).__name__)
def test_ray_starting_exactly_on_a_surface_misses_that_shape(shape, points, normals):
    """The README's rule: a ray that starts on a shape's surface does not hit it, going in or out;
    one that starts 1 mm outside and goes in hits it 1 mm along."""
    world = wb.World(gravity=(0, 0, 0))
    body = world.create_body(shape, mass=0.0)
    p, n = np.asarray(points, np.float64), np.asarray(normals, np.float64)
    for ends in (p - 3.0 * n, p + 3.0 * n):  # into the shape and out of it
        res = world.ray_cast_batch(p, ends)
        assert not res.hit.any()
        r = world.ray_test(p[0], ends[0])
        assert not r.has_hit and r.body is None
        assert len(world.ray_test_all(p[0], ends[0])) == 0
    start = p + 1e-3 * n
    res = world.ray_cast_batch(start, start - 1.0 * n)
    assert np.all(res.hit) and np.all(res.body == body.index)
    np.testing.assert_allclose(res.fraction, 1e-3, atol=2e-5)
    np.testing.assert_allclose(res.normal, n, atol=1e-5)


def _mixed_world(rng, n=200):
    """Enough bodies for the closest-hit grid, plus what it leaves to its tree: a large slab and
    two far-flung bodies."""
    world = wb.World(gravity=(0, 0, 0))
    ground = world.create_body(wb.Plane((0, 1, 0), 0.0), mass=0.0)
    shapes = [[wb.Box((0.4, 0.3, 0.5)), wb.Sphere(0.4), wb.Capsule(0.25, 0.4), wb.Cylinder(0.35, 0.3)][k % 4]
              for k in range(n)]
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    bodies = world.create_bodies(shapes, masses=np.where(np.arange(n) % 7 == 0, 0.0, 1.0),
                                 positions=rng.uniform([-4, 0.5, -4], [4, 4, 4], (n, 3)), rotations=q)
    world.create_body(wb.Box((3.0, 0.1, 3.0)), mass=0.0, position=(1.0, 2.0, 0.5), rotation=(0.1, 0, 0, 0.995))
    world.create_body(wb.Sphere(0.5), position=(0.0, 300.0, 0.0))
    world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(-200.0, 3.0, 50.0))
    return world, ground, bodies


def test_closest_is_first_of_all_hits_and_batch_equals_single(rng):
    world, ground, bodies = _mixed_world(rng)
    n = 300
    a = rng.uniform([-6, 6, -6], [6, 8, 6], (n, 3))
    b = rng.uniform([-4, -1, -4], [4, 0.5, 4], (n, 3))
    closest = world.ray_cast_batch(a, b)
    allh = world.ray_cast_batch_all(a, b, max_hits=64)
    assert np.all(allh.overflow == 0)
    assert np.array_equal(closest.hit, allh.count > 0)
    h = closest.hit
    assert np.array_equal(closest.body[h], allh.body[h, 0])
    assert np.array_equal(closest.fraction[h], allh.fraction[h, 0])
    assert np.array_equal(closest.point[h], allh.point[h, 0])
    for i in range(n):  # sorted, each body once, padding past count
        c = allh.count[i]
        assert np.all(np.diff(allh.fraction[i, :c]) >= 0)
        assert len(set(allh.body[i, :c].tolist())) == c
        assert np.all(allh.body[i, c:] == -1)
    assert (allh.count >= 2).sum() > 30  # rays through several bodies exist
    rc = world.ray_caster
    assert rc.grid_on and 0 < rc.big_count < 10  # both the grid and its tree were used
    assert set(closest.body[h].tolist()) & set(rc.big_slots.numpy().tolist())
    up = world.ray_cast_batch([[0.0, 290.0, 0.0], [-200.0, 3.0, 40.0]], [[0.0, 310.0, 0.0], [-200.0, 3.0, 60.0]])
    assert up.hit.all() and np.allclose(up.point[:, [1, 2]], [[299.5, 0.0], [3.0, 49.5]], atol=1e-4)
    for i in range(0, n, 6):  # single calls give the batch's answers
        r = world.ray_test(a[i], b[i])
        assert r.has_hit == closest.hit[i]
        if r.has_hit:
            assert r.body == world.handle(closest.body[i]) and r.fraction == closest.fraction[i]
            assert np.array_equal(r.point, closest.point[i]) and np.array_equal(r.normal, closest.normal[i])
        hits = world.ray_test_all(a[i], b[i])
        assert [x.body.index for x in hits] == allh.body[i, :allh.count[i]].tolist()
        # peeling: excluding the hits so far, the closest hit is the next of the all-hits list
        seen = []
        for x in hits:
            r = world.ray_test(a[i], b[i], exclude=seen)
            assert r.body == x.body and r.fraction == pytest.approx(x.fraction, abs=0)
            seen.append(x.body)
        assert not world.ray_test(a[i], b[i], exclude=seen).has_hit


def test_all_hits_overflow_is_reported_and_ray_test_all_returns_every_hit():
    world = wb.World(gravity=(0, 0, 0))
    xs = np.arange(40) * 1.5
    row = world.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0,
                              positions=np.stack([xs, np.zeros(40), np.zeros(40)], 1))
    a, b = np.array([[-5.0, 0.1, 0.0], [-5.0, 5.0, 0.0]]), np.array([[70.0, 0.1, 0.0], [70.0, 5.0, 0.0]])
    r = world.ray_cast_batch_all(a, b, max_hits=4)
    assert r.count.tolist() == [4, 0] and r.overflow.tolist() == [36, 0]
    assert r.body[0].tolist() == row.indices[:4].tolist()  # the 4 nearest, in order
    assert np.allclose(r.point[0, :, 0], xs[:4] - 0.5, atol=1e-5)
    hits = world.ray_test_all(a[0], b[0])  # more than the default cap: grows and retries
    assert len(hits) == 40 > wb.raycast.DEFAULT_MAX_HITS
    assert [h.body for h in hits] == list(row)
    assert np.allclose([h.fraction for h in hits], (xs - 0.5 + 5.0) / 75.0, atol=1e-6)
    assert all(np.allclose(h.normal, (-1, 0, 0)) for h in hits)


def test_filters_group_mask_exclude_static_and_exclude():
    world = wb.World(gravity=(0, 0, 0))
    ground = world.create_body(wb.Box((10, 1, 10)), mass=0.0, position=(0, -1, 0))
    low = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0, 1, 0))
    high = world.create_body(wb.Sphere(0.5), position=(0, 3, 0), collision_group=wb.DEBRIS_FILTER,
                             collision_mask=wb.ALL_FILTER ^ wb.CHARACTER_FILTER)
    assert (ground.collision_group, ground.collision_mask) == (wb.STATIC_FILTER, wb.ALL_FILTER ^ wb.STATIC_FILTER)
    assert (low.collision_group, low.collision_mask) == (wb.DEFAULT_FILTER, wb.ALL_FILTER)
    assert (high.collision_group, high.collision_mask) == (8, -1 ^ 32)
    a, b = (0.0, 10.0, 0.0), (0.0, -10.0, 0.0)
    assert world.ray_test(a, b).body == high
    # the ray's mask leaves out the debris group; a character ray is outside high's mask
    assert world.ray_test(a, b, collision_mask=wb.ALL_FILTER ^ wb.DEBRIS_FILTER).body == low
    assert world.ray_test(a, b, collision_group=wb.CHARACTER_FILTER).body == low
    assert world.ray_test(a, b, collision_mask=wb.STATIC_FILTER).body == ground
    assert not world.ray_test(a, b, collision_mask=wb.KINEMATIC_FILTER).has_hit
    assert world.ray_test(a, b, exclude=[high, low]).body == ground
    assert not world.ray_test(a, b, exclude=[high, low], exclude_static=True).has_hit
    assert world.ray_test((5.0, 10.0, 0.0), (5.0, -10.0, 0.0)).body == ground
    assert not world.ray_test((5.0, 10.0, 0.0), (5.0, -10.0, 0.0), exclude_static=True).has_hit
    # the exclusion lasts one call only; the batch filters the same way
    assert world.ray_test(a, b).body == high
    res = world.ray_cast_batch([a, a], [b, b], exclude=world.bodies[1:3])
    assert res.body.tolist() == [ground.index] * 2
    allh = world.ray_cast_batch_all([a], [b], collision_mask=wb.ALL_FILTER ^ wb.DEBRIS_FILTER)
    assert allh.body[0, :allh.count[0]].tolist() == [low.index, ground.index]
    # filters are settable per body, validated
    high.collision_group = wb.DEFAULT_FILTER
    assert world.ray_test(a, b, collision_mask=wb.ALL_FILTER ^ wb.DEBRIS_FILTER).body == high
    for bad in (1.5, "x", 2 ** 31, None, [1, 2]):
        with pytest.raises(wb.InvalidArgumentError):
            high.collision_mask = bad
    assert high.collision_mask == -1 ^ 32
    with pytest.raises(wb.InvalidArgumentError):
        world.create_body(wb.Sphere(1.0), collision_group=0.5)
    with pytest.raises(wb.InvalidArgumentError):
        world.create_bodies(wb.Sphere(1.0), masses=1.0, positions=np.zeros((3, 3)), collision_mask=[1, 2])
    assert world.body_count == 3
    arr = world.create_bodies(wb.Sphere(0.1), masses=[0.0, 1.0, 1.0], positions=np.ones((3, 3)) * 20,
                              collision_group=[4, 8, 16])
    assert [x.collision_group for x in arr] == [4, 8, 16]
    assert [x.collision_mask for x in arr] == [-1 ^ 2, -1, -1]  # None: the static/dynamic default


def test_broadphase_filters_let_disjoint_bodies_pass_through_each_other():
    world = wb.World(sleeping=False)  # so that the resting contacts are still reported at the end
    wb.scenes.ground(world)
    # the filter must hold both ways, (a.group & b.mask) and (b.group & a.mask): one ghost in a
    # lower slot than its base, one in a higher, so that neither order of a pair lets it through
    ghost_first = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(-4, 2.0, 0),
                                    collision_group=wb.DEBRIS_FILTER, collision_mask=wb.STATIC_FILTER)
    base_after = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(-4, 0.5, 0))
    base = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0, 0.5, 0))
    # ghost: its mask leaves out the default group; it still collides with the ground (static)
    ghost = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0, 2.0, 0), collision_group=wb.DEBRIS_FILTER,
                              collision_mask=wb.STATIC_FILTER)
    other = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(4, 0.5, 0))
    solid = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(4, 2.0, 0))
    for _ in range(150):
        world.step(1 / 60)
    assert ghost.position[1] == pytest.approx(0.5, abs=0.03)  # fell through base onto the ground
    assert ghost_first.position[1] == pytest.approx(0.5, abs=0.03)
    assert base_after.position[1] == pytest.approx(0.5, abs=0.03)
    assert base.position[1] == pytest.approx(0.5, abs=0.03)
    assert solid.position[1] == pytest.approx(1.5, abs=0.03)  # the default pair still collides
    c = world.contacts()
    pairs = {tuple(sorted(p)) for p in zip(c.body_a.tolist(), c.body_b.tolist())}
    assert tuple(sorted((base.index, ghost.index))) not in pairs
    assert tuple(sorted((other.index, solid.index))) in pairs


def test_queries_are_never_stale():
    world = wb.World()
    wb.scenes.ground(world)
    a, b = (0.0, 10.0, 0.0), (0.0, -10.0, 0.0)
    far_a, far_b = (20.0, 10.0, 0.0), (20.0, -10.0, 0.0)
    assert world.ray_test(a, b).point[1] == pytest.approx(0.0, abs=1e-5)
    box = world.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0, 3, 0))  # created: seen at once
    assert world.ray_test(a, b).body == box
    box.position = (20.0, 3.0, 0.0)  # teleported: seen at once, at both places
    assert world.ray_test(a, b).body != box and world.ray_test(far_a, far_b).body == box
    assert world.ray_test(far_a, far_b).point[1] == pytest.approx(3.5, abs=1e-5)
    world.set_rotations([box], [[np.sin(np.pi / 8), 0.0, 0.0, np.cos(np.pi / 8)]])  # 45 deg about x
    assert world.ray_test(far_a, far_b).point[1] == pytest.approx(3.0 + np.sqrt(0.5), abs=1e-5)
    world.set_positions([box], [[0.0, 6.0, 0.0]])
    assert world.ray_cast_batch([a, far_a], [b, far_b]).point[:, 1] == pytest.approx([6.0 + np.sqrt(0.5), 0.0], abs=1e-5)
    world.destroy_body(box)  # destroyed: gone at once
    assert world.ray_test(a, b).point[1] == pytest.approx(0.0, abs=1e-5)
    # a falling body: the ray sees where the last step left it
    ball = world.create_body(wb.Sphere(0.5), position=(0, 8, 0))
    for _ in range(20):
        world.step(1 / 60)
    y = ball.position[1]
    assert y < 7.5
    assert world.ray_test(a, b).point[1] == pytest.approx(y + 0.5, abs=1e-5)
    for _ in range(40):  # many refits, then a rebuild: still exact
        world.step(1 / 60)
        assert world.ray_test(a, b).point[1] == pytest.approx(ball.position[1] + 0.5, abs=1e-5)


def test_batch_of_100k_rays_has_no_cap(rng):
    world = wb.World(gravity=(0, 0, 0))
    world.create_body(wb.Plane((0, 1, 0), 0.0), mass=0.0)
    balls = world.create_bodies(wb.Sphere(0.5), masses=1.0,
                                positions=np.stack([np.arange(10) * 3.0, np.ones(10), np.zeros(10)], 1))
    n = 100_000
    a = rng.uniform([-5, 5, -5], [35, 10, 5], (n, 3))
    b = a + rng.uniform([-2, -20, -2], [2, -12, 2], (n, 3))
    res = world.ray_cast_batch(a, b)
    assert len(res) == n and res.hit.all()  # every ray ends below the plane
    on_plane = res.body == 0
    frac = a[:, 1] / (a[:, 1] - b[:, 1])
    assert np.allclose(res.fraction[on_plane], frac[on_plane], atol=1e-6)
    assert (~on_plane).sum() > 500 and set(res.body[~on_plane].tolist()) <= set(balls.indices.tolist())
    idx = rng.choice(n, 300, replace=False)  # same answers in a small batch
    small = world.ray_cast_batch(a[idx], b[idx])
    assert np.array_equal(small.body, res.body[idx]) and np.array_equal(small.fraction, res.fraction[idx])
    # also from warp arrays
    import warp as wp

    wres = world.ray_cast_batch(wp.array(a[idx], dtype=wp.vec3), wp.array(b[idx], dtype=wp.vec3))
    assert np.array_equal(wres.body, small.body)
    assert len(world.ray_cast_batch(np.zeros((0, 3)), np.zeros((0, 3)))) == 0


def _picking_scene():
    world = wb.World(gravity=(0, 0, 0))
    ground = wb.scenes.ground(world)
    boxes = world.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0,
                                positions=[[-3.0, 0.5, 0.0], [0.0, 0.5, 0.0], [3.0, 0.5, 0.0], [0.0, 0.5, -4.0]])
    cam = wb.Camera(position=(0.0, 4.0, 12.0), target=(0.0, 0.5, 0.0), width=320, height=240)
    return world, ground, boxes, cam


def test_picking_ray_through_a_projected_body_hits_it():
    world, ground, boxes, cam = _picking_scene()
    pix = cam.project(world.get_positions(boxes))
    a, b = cam.picking_ray(pix[:, 0], pix[:, 1])
    res = world.ray_cast_batch(a, b)
    assert res.body[:3].tolist() == boxes.indices[:3].tolist()
    assert np.allclose(cam.project(res.point[:3]), pix[:3], atol=1e-3)  # the hit lies under the pixel
    hit = world.ray_test(*cam.picking_ray(*pix[1]))
    assert hit.body == boxes[1]
    assert world.ray_test(*cam.picking_ray(5.0, 5.0)).has_hit is False  # sky


def test_shoot_box_hits_the_box_under_the_cursor():
    world, ground, boxes, cam = _picking_scene()
    target = boxes[1]
    x, y = cam.project(target.position + (0.0, 0.2, 0.0))
    n0 = world.body_count
    shot = world.shoot_box(cam, x, y)
    assert world.body_count == n0 + 1 and shot.mass == 1.0 and shot.shape == wb.Box((0.5, 0.5, 0.5))
    assert np.allclose(shot.position, cam.position)
    a, b = cam.picking_ray(x, y)
    assert np.allclose(shot.linear_velocity, 40.0 * (b - a) / np.linalg.norm(b - a), atol=1e-4)
    assert np.allclose(shot.color, (0.5, 0.0, 1.0))
    touched = False
    for _ in range(40):
        world.step(1 / 60)
        c = world.contacts()
        touched |= bool(np.any(((c.body_a == shot.index) & (c.body_b == target.index)) |
                               ((c.body_b == shot.index) & (c.body_a == target.index))))
    assert touched
    assert target.linear_velocity[2] < -1.0 or target.position[2] < -0.5  # knocked away from the camera
    for other in (boxes[0], boxes[2]):
        assert np.allclose(other.position, (other.position[0], 0.5, 0.0), atol=1e-3)
    fast = world.shoot_box(cam, x, y, speed=5.0, half_extents=(0.2, 0.2, 0.2), mass=2.0, color=(0, 1, 0))
    assert np.linalg.norm(fast.linear_velocity) == pytest.approx(5.0, rel=1e-5) and fast.mass == 2.0


def test_destroy_at_removes_the_right_body_and_leaves_the_rest():
    world, ground, boxes, cam = _picking_scene()
    pix = cam.project(world.get_positions(boxes))
    assert world.destroy_at(cam, *pix[2]) is True
    assert not boxes[2].is_valid
    assert all(b.is_valid for b in (boxes[0], boxes[1], boxes[3], ground))
    gx, gy = cam.project([6.0, 0.0, 4.0])  # only the ground under this pixel
    assert world.ray_test(*cam.picking_ray(gx, gy)).body == ground
    assert world.destroy_at(cam, gx, gy) is False and ground.is_valid
    assert world.destroy_at(cam, 5.0, 5.0) is False  # sky
    assert world.destroy_at(cam, *pix[1]) is True and not boxes[1].is_valid
    assert world.destroy_at(cam, *pix[3]) is True and not boxes[3].is_valid  # now in front
    assert world.body_count == 2 and boxes[0].is_valid


def test_bad_inputs_raise_without_changing_the_world():
    world, ground, boxes, cam = _picking_scene()
    n0, p0 = world.body_count, world.positions.copy()
    E = wb.InvalidArgumentError
    bad_calls = [
        lambda: world.ray_test((0, 0, float("nan")), (0, 1, 0)),
        lambda: world.ray_test((0, 0), (0, 1, 0)),
        lambda: world.ray_test((1, 2, 3), (1, 2, 3)),
        lambda: world.ray_test((0, 5, 0), (0, -5, 0), collision_group=1.5),
        lambda: world.ray_test((0, 5, 0), (0, -5, 0), collision_mask="all"),
        lambda: world.ray_test_all((0, 5, 0), (0, 5, 0)),
        lambda: world.ray_cast_batch(np.zeros((3, 3)), np.ones((2, 3))),
        lambda: world.ray_cast_batch(np.zeros((3, 2)), np.ones((3, 2))),
        lambda: world.ray_cast_batch([[0, 0, np.inf]], [[0, 1, 0]]),
        lambda: world.ray_cast_batch(np.array([["a", "b", "c"]]), np.ones((1, 3))),
        lambda: world.ray_cast_batch_all(np.zeros((1, 3)), np.ones((1, 3)), max_hits=0),
        lambda: world.ray_cast_batch_all(np.zeros((1, 3)), np.ones((1, 3)), max_hits=2.5),
        lambda: world.ray_cast_batch_all(np.zeros((1, 3)), np.ones((1, 3)), max_hits=float("inf")),
        lambda: world.shoot_box("camera", 1, 1),
        lambda: world.shoot_box(cam, float("nan"), 1),
        lambda: world.shoot_box(cam, 1, 1, speed=-1.0),
        lambda: world.shoot_box(cam, 1, 1, mass=0.0),
        lambda: world.shoot_box(cam, 1, 1, half_extents=(0.5, -1, 0.5)),
        lambda: world.shoot_box(cam, 1, 1, color=(2, 0, 0)),
        lambda: world.destroy_at(None, 1, 1),
        lambda: world.destroy_at(cam, "x", 1),
    ]
    for call in bad_calls:
        with pytest.raises(E):
            call()
    gone = world.create_body(wb.Sphere(0.1), position=(9, 9, 9))
    world.destroy_body(gone)
    with pytest.raises(wb.InvalidHandleError):
        world.ray_test((0, 5, 0), (0, -5, 0), exclude=[gone])
    assert world.body_count == n0 and np.array_equal(world.positions, p0)
    world.ray_test((0, 5, 0), (0, -5, 0), exclude=list(boxes))
    assert int(world.ray_caster.excluded.numpy().sum()) == 0  # no exclusion left behind


def test_grid_closest_hits_equal_the_all_hits_tree_on_the_islands_scene(rng):
    """The closest-hit grid walk against the independent all-hits tree, on the benchmark scene:
    random rays (from outside and from inside the grid), axis-aligned rays (zero direction
    components) and rays along cell faces."""
    world = wb.World()
    wb.scenes.islands(world, 8, 4)
    for _ in range(30):  # let the towers settle a little, so nothing sits on exact cell faces
        world.step(1 / 60)
    n = 4000
    a = np.concatenate([rng.uniform([-20, 0, -20], [20, 12, 20], (n, 3)),
                        rng.uniform([-12, 0.1, -12], [12, 3.9, 12], (n, 3))])
    b = a + rng.normal(size=a.shape) * 15.0
    axis = rng.uniform([-12, 0.2, -12], [12, 3.8, 12], (600, 3))
    ends = axis.copy()
    k = np.arange(600) % 3
    ends[np.arange(600), k] += np.where(np.arange(600) % 2 == 0, 30.0, -30.0)
    rc = world.ray_caster
    world.ray_cast_batch(a[:64], b[:64])  # a batch builds the grid (a few rays use the tree)
    face = rc.grid_lower[0] + rc.cell_size * np.round(rng.uniform(0, 8, 200))
    fa = np.stack([face, np.full(200, 9.0), rng.uniform(-12, 12, 200)], 1)
    fb = fa + (0.0, -20.0, 0.0)
    a, b = np.concatenate([a, axis, fa]), np.concatenate([b, ends, fb])
    closest = world.ray_cast_batch(a, b)
    allh = world.ray_cast_batch_all(a, b, max_hits=8)
    assert rc.grid_on and rc.big_count == 1  # the ground is the tree's only body
    assert np.array_equal(closest.hit, allh.count > 0)
    h = closest.hit
    assert np.array_equal(closest.body[h], allh.body[h, 0])
    assert np.array_equal(closest.fraction[h], allh.fraction[h, 0])
    assert h.sum() > 3000 and (closest.body[h] != 0).sum() > 2000


def test_many_large_bodies_go_through_the_small_tree(rng):
    """Past BIG_LINEAR bodies outside the grid, they are found through their tree: same answers."""
    world = wb.World(gravity=(0, 0, 0))
    world.create_bodies(wb.Sphere(0.3), masses=1.0, positions=rng.uniform(-5, 5, (150, 3)))
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    world.create_bodies(wb.Box((4.0, 0.05, 3.0)), masses=0.0, positions=rng.uniform(-5, 5, (20, 3)), rotations=q)
    a = rng.uniform(-9, 9, (3000, 3))
    b = a + rng.normal(size=(3000, 3)) * 10.0
    closest = world.ray_cast_batch(a, b)
    rc = world.ray_caster
    assert rc.grid_on and rc.big_count > wb.raycast.BIG_LINEAR
    allh = world.ray_cast_batch_all(a, b, max_hits=64)
    assert np.all(allh.overflow == 0) and np.array_equal(closest.hit, allh.count > 0)
    h = closest.hit
    assert np.array_equal(closest.body[h], allh.body[h, 0]) and h.sum() > 600
    assert np.isin(closest.body[h], rc.big_slots.numpy()).sum() > 200


def test_empty_world_and_planes_only():
    world = wb.World()
    assert not world.ray_test((0, 1, 0), (0, -1, 0)).has_hit
    assert world.ray_test_all((0, 1, 0), (0, -1, 0)) == []
    assert world.ray_cast_batch_all([[0, 1, 0]], [[0, -1, 0]]).count.tolist() == [0]
    plane = world.create_body(wb.Plane((0, 1, 0), 0.5), mass=0.0)
    hit = world.ray_test((0, 1, 0), (0, -1, 0))
    assert hit.body == plane and hit.fraction == pytest.approx(0.25) and np.allclose(hit.normal, (0, 1, 0))
    assert len(world.ray_test_all((0, 1, 0), (0, -1, 0))) == 1
    world.destroy_body(plane)
    assert not world.ray_test((0, 1, 0), (0, -1, 0)).has_hit


# ---- issue 17: huge and far bodies, overlong rays (each check in a fresh interpreter: a crash or a
# hang of the kernels fails the test instead of killing pytest) ----------------------------------
ROOT = pathlib.Path(__file__).resolve().parent.parent


def _run_isolated(code, timeout=900):
    """``python -c code`` from the repository root; returns (exit status, stdout + stderr)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    try:
        r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired as e:
        return "timeout", f"{e.stdout or ''}{e.stderr or ''}"
    return r.returncode, r.stdout + r.stderr


_FAR_BODIES = r'''
import numpy as np
import warpbody as wb

rng = np.random.default_rng(17)
cluster = rng.uniform(-5, 5, (70, 3))          # radius 0.6; >= 64 bodies: the closest-hit grid is on
a = rng.uniform(-6, 6, (2000, 3))              # rays through the cluster
b = a + rng.normal(size=a.shape) * 8.0


def make(extra):
    w = wb.World(gravity=(0, 0, 0))
    w.create_bodies(wb.Sphere(0.6), masses=1.0, positions=cluster)
    return w, extra(w)


def check(name, extra, probes):
    w, outliers = make(extra)
    plain, _ = make(lambda w: [])
    rc = w.ray_caster
    near = w.ray_cast_batch(a, b)
    ref = plain.ray_cast_batch(a, b)
    allh = w.ray_cast_batch_all(a, b, max_hits=8)
    assert rc.grid_on, name
    dims = np.array([rc.grid_dims[0], rc.grid_dims[1], rc.grid_dims[2]], dtype=np.int64)
    n = rc.tree_count
    assert np.prod(dims) <= min(wb.raycast.GRID_CELLS_PER_BODY * n, wb.raycast.GRID_MAX_CELLS), (name, dims)
    ext = np.array(rc.grid_upper) - np.array(rc.grid_lower)
    assert np.all(ext < 100.0), (name, ext)     # the grid covers the cluster, not the outliers
    assert set(o.index for o in outliers) <= set(rc.big_slots.numpy()[:rc.big_count].tolist()), name
    assert near.hit.sum() > 300, (name, near.hit.sum())
    assert np.array_equal(near.body, ref.body), name
    assert np.array_equal(near.fraction, ref.fraction), name
    assert np.array_equal(near.hit, allh.count > 0) and np.array_equal(near.body[near.hit], allh.body[near.hit, 0])
    for (p, q), body, fraction in probes(outliers):
        hit = w.ray_test(p, q)
        assert hit.body == body and abs(hit.fraction - fraction) < 1e-5, (name, p, q, hit, fraction)
        every = w.ray_test_all(p, q)
        assert every and every[0].body == body, (name, every)
    print("ok", name, flush=True)
    return w


def spheres_at(d):
    return lambda w: list(w.create_bodies(wb.Sphere(0.3), masses=1.0,
                                          positions=[[d, 0, 0], [-d, 0, 0], [0, d, 0]]))


def sphere_probes(d):
    def probes(o):
        return [(((6, 0, 0), (1.5 * d, 0, 0)), o[0], (d - 0.3 - 6) / (1.5 * d - 6)),
                (((-6, 0, 0), (-1.5 * d, 0, 0)), o[1], (d - 0.3 - 6) / (1.5 * d - 6)),
                (((0, 6, 0), (0, 1.5 * d, 0)), o[2], (d - 0.3 - 6) / (1.5 * d - 6))]
    return probes


huge = lambda w: [w.create_body(wb.Cylinder(1e15, 1e15), mass=0.0, position=(3e15, 0, 0))]
check("huge cylinder", huge, lambda o: [(((6, 0, 0), (5e15, 0, 0)), o[0], (2e15 - 6) / (5e15 - 6))])
for d in (1e7, 1e15, 1e17):
    w = check(f"spheres at {d:g} m", spheres_at(d), sphere_probes(d))
cam = wb.Camera(position=(0, 0, 30), target=(0, 0, 0), width=320, height=240)
x, y = cam.project(cluster[0])
assert wb.Picker(w, cam).pick(x, y)
assert w.destroy_at(cam, x, y) is True
print("ok picking", flush=True)
'''


def test_huge_and_far_bodies_leave_the_grid_bounded_and_hits_right():
    """Issue 17.1: one huge body or a few far ones made the closest-hit grid's cell count overflow
    (a ValueError, an IndexError or a SIGSEGV in every ray query). The grid now covers the bulk
    of the bodies with a bounded number of cells; the outliers go to the small tree, and every
    answer equals the one without them (the cluster) or the all-hits tree's (the outliers)."""
    rc, out = _run_isolated(_FAR_BODIES)
    assert rc == 0, f"exit {rc}:\n{out[-4000:]}"
    for name in ("huge cylinder", "spheres at 1e+07 m", "spheres at 1e+15 m", "spheres at 1e+17 m", "picking"):
        assert f"ok {name}" in out, out[-4000:]


_LONG_RAYS = r'''
import faulthandler
import numpy as np
import warpbody as wb

w = wb.World(gravity=(0, 0, 0))
rng = np.random.default_rng(3)
w.create_bodies(wb.Sphere(0.3), masses=1.0, positions=rng.uniform(-5, 5, (80, 3)))
target = w.create_body(wb.Sphere(1.0), mass=1.0, position=(4e17, 0, 0))
assert len(w.ray_cast_batch([(0, 20, 0)] * 17, [(0, -20, 0)] * 17)) and w.ray_caster.grid_on   # compiled, grid on
L = getattr(wb.raycast, "MAX_RAY_LENGTH", 1e18)
faulthandler.dump_traceback_later(120, exit=True)   # a hang from here on fails in 2 minutes
bad = [((0, 0, 0), (2e19, 0, 0)), ((-1e11, 0, 0), (L, 0, 0)), ((-3e38, 0, 0), (3e38, 0, 0)),
       ((0, 0, 0), (1e19, 1e19, 1e19))]
for p, q in bad:
    for call in (lambda: w.ray_test(p, q), lambda: w.ray_test_all(p, q),
                 lambda: w.ray_cast_batch([[0, 1, 0], p], [[0, -1, 0], q]),
                 lambda: w.ray_cast_batch_all([[0, 1, 0], p], [[0, -1, 0], q])):
        try:
            call()
        except wb.InvalidArgumentError as e:
            assert "MAX_RAY_LENGTH" in str(e) and "1e+18" in str(e), str(e)
        else:
            raise AssertionError(f"a ray {p} -> {q} was accepted")
print("ok rejected", flush=True)
hit = w.ray_test((4.5e17, 0, 0), (4.5e17 - 0.99 * L, 0, 0))   # just within the limit: accepted, and right
assert hit.body == target and abs(hit.fraction - (5e16 - 1.0) / (0.99 * L)) < 1e-6, hit
print("ok limit", flush=True)
# the kernels bound their own loops: rays that overflow float32 on the device side end (as misses)
q = w.ray_caster.parse(w, np.zeros((3, 3), np.float32), np.zeros((3, 3), np.float32), wb.DEFAULT_FILTER,
                       wb.ALL_FILTER, False, ())
q.origins[:] = [[0, 0, 0], [-3e38, 0, 0], [1, 1, 1]]
q.ends[:] = [[2e19, 0, 0], [3e38, 0, 0], [1, 1, 1 + 3e19]]
r = w.ray_caster.cast_closest(w, q)
assert r.hit.tolist() == [False, False, False], r
print("ok kernel", flush=True)
'''


def test_overlong_rays_are_refused_and_the_kernels_loops_are_bounded():
    """Issue 17.2: a segment longer than ~1.8e19 m overflowed float32 in the kernel (length inf,
    direction 0) and the grid walk never ended. Segments longer than MAX_RAY_LENGTH (1e18 m) are an
    InvalidArgumentError naming the limit; the kernels' loops are bounded even for such a ray."""
    rc, out = _run_isolated(_LONG_RAYS, timeout=900)
    assert rc == 0, f"exit {rc}:\n{out[-4000:]}"
    for name in ("rejected", "limit", "kernel"):
        assert f"ok {name}" in out, out[-4000:]


# ---- found by the fuzz (tests/fuzz.py) ---------------------------------------------------------
def test_a_far_ray_through_a_round_shape_gets_a_unit_normal():
    """The fuzz's seed 1 (a 2e17 m ray through a spinning cylinder): the entry point o + t·u of a
    far ray cancelled in float32, to (0, 0) in the cylinder's xz plane, whose normal was NaN (the
    sphere's a zero vector). The normals come from the closest approach now, which does not cancel."""
    import warp as wp
    from warpbody.kernels import raycast as rk

    @wp.kernel
    def entry(o: wp.array(dtype=wp.vec3), u: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec4)):
        i = wp.tid()
        if i == 0:
            out[i] = rk.ray_cylinder(o[0], u[0], 0.4, 0.75)
        elif i == 1:
            out[i] = rk.ray_capsule(o[0], u[0], 0.4, 0.75)
        else:
            out[i] = rk.ray_sphere(o[0], u[0], 0.4)

    d = np.array([1.0, 0.0, 0.0])
    o = wp.array([(-7.0e16, 0.1, 0.0)], dtype=wp.vec3)  # through the axis: the closest approach is exact
    out = wp.zeros(3, dtype=wp.vec4)
    wp.launch(entry, dim=3, inputs=[o, wp.array([d], dtype=wp.vec3)], outputs=[out])
    hits = out.numpy()
    assert np.all(hits[:, 0] > 0), hits  # each is entered ...
    normals = hits[:, 1:]
    assert np.all(np.isfinite(normals)), hits  # ... with a finite unit normal facing the ray
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    assert np.all(normals @ d < 0), hits


def test_rays_among_far_bodies_whose_boxes_are_points_in_float32():
    """70 boxes near 1e17 m: float32 has no room for their 0.5 m half extents, every box is a point
    and the grid's median cell size was 0 (a division by zero, then OverflowError from int(inf));
    such bodies now go to the small tree, and a ray is answered."""
    w = wb.World()
    pos = np.random.default_rng(0).uniform(-10, 10, (70, 3)) + 1e17
    w.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0, positions=pos)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hit = w.ray_test((0.0, 0.0, 0.0), (1e17, 1e17, 1e17))
        res = w.ray_cast_batch(np.zeros((4, 3)), np.full((4, 3), 1e17))
    assert hit.fraction <= 1.0 and len(res.body) == 4


def test_one_ray_after_a_step_agrees_with_the_grid(rng):
    """A few rays after the bodies moved go through the refitted all-hits tree and one recorded
    launch (warpbody/raycast.py's SMALL_QUERY, _one_ray) instead of a new grid: the same hits as
    a batch through the grid, ray by ray, for every filter and exclusion the call takes, and the
    recorded launch follows a world that grew and lost bodies."""
    from warpbody.raycast import SMALL_QUERY

    world = wb.World(sleeping=False)
    scene = wb.scenes.islands(world, 8, 4)
    a = np.concatenate([rng.uniform([-12, 0.1, -12], [12, 3.9, 12], (40, 3)),
                        rng.uniform([-20, 6, -20], [20, 12, 20], (40, 3))])
    b = a + rng.normal(size=a.shape) * 15.0
    checked = 0
    for step in range(6):
        world.step(1 / 60)
        if step == 3:  # the buffers grow and slots are freed: the recorded launch must follow
            world.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0,
                                positions=[(x, 8.0, 0.0) for x in range(-300, 300, 2)])
            world.destroy_body(scene.dynamic[5])
        builds = world.ray_caster.grid_builds
        single = [world.ray_test(a[i], b[i]) for i in range(len(a))]
        assert world.ray_caster.grid_builds == builds  # no grid was built for them
        batch = world.ray_cast_batch(a, b)
        for i, r in enumerate(single):
            assert r.has_hit == batch.hit[i]
            if r.has_hit:
                checked += 1
                assert r.body.index == batch.body[i]
                assert r.fraction == pytest.approx(batch.fraction[i], abs=1e-6)
                assert np.allclose(r.point, batch.point[i], atol=1e-5)
                assert np.allclose(r.normal, batch.normal[i], atol=1e-5)
    assert checked > 100
    world.step(1 / 60)
    few = world.ray_cast_batch(a[:SMALL_QUERY], b[:SMALL_QUERY])
    excl = world.ray_test(a[0], b[0], exclude=[world.handle(int(few.body[0]))]) if few.hit[0] else None
    world.ray_cast_batch(a, b)  # the grid now
    full = world.ray_cast_batch(a[:SMALL_QUERY], b[:SMALL_QUERY])
    assert np.array_equal(few.body, full.body) and np.array_equal(few.fraction, full.fraction)
    if excl is not None:
        again = world.ray_test(a[0], b[0], exclude=[world.handle(int(few.body[0]))])
        assert (excl.has_hit, excl.fraction) == (again.has_hit, again.fraction)
        assert not excl.has_hit or excl.body.index != few.body[0]
    grouped = world.ray_test(a[0], b[0], collision_mask=0)
    assert not grouped.has_hit


def test_the_first_rays_after_a_step_skip_the_structures_and_hit_the_same(rng):
    """Right after the bodies moved, up to BRUTE_RAYS closest-hit rays test every body's bounding
    sphere from its pose (no box refreshed, no tree refitted): over every shape kind, rotated,
    static and dynamic, a plane, a slab and far-flung bodies, with filters and exclusions, each
    gives bit for bit the hit the grid and trees give the same ray in a batch."""
    from warpbody.raycast import BRUTE_RAYS

    world, ground, bodies = _mixed_world(rng)
    dyn = [b for b in bodies if b.mass > 0]
    world.set_linear_velocities(dyn, rng.normal(size=(len(dyn), 3)))
    world.set_angular_velocities(dyn, rng.normal(size=(len(dyn), 3)) * 3)
    a = np.concatenate([rng.uniform([-5, 0.2, -5], [5, 5, 5], (60, 3)), rng.uniform(-8, 8, (20, 3)) + (0, 10, 0)])
    b = a + rng.normal(size=a.shape) * 8.0
    b[::9] = a[::9] + (0.0, -50.0, 0.0)  # some straight down, onto the plane
    b[70] = (0.0, 320.0, 0.0)  # one to the far sphere
    a[70] = (0.0, 5.0, 0.0)
    compared = hits = 0
    for step in range(12):
        world.step(1 / 60)
        picks = rng.choice(len(a), BRUTE_RAYS, replace=False)
        kw = [dict(), dict(exclude_static=True), dict(exclude=[bodies[int(rng.integers(len(bodies)))]]),
              dict(collision_group=2, collision_mask=-1)][step % 4]
        brute = world.ray_caster.brute_rays
        single = [world.ray_test(a[i], b[i], **kw) for i in picks]
        assert world.ray_caster.brute_rays == brute + BRUTE_RAYS  # they took the path under test
        batch = world.ray_cast_batch(a[picks], b[picks], **kw)  # the grid and trees
        for k, r in enumerate(single):
            assert r.has_hit == batch.hit[k]
            compared += 1
            if r.has_hit:
                hits += 1
                assert r.body.index == batch.body[k]
                assert r.fraction == batch.fraction[k]
                np.testing.assert_array_equal(r.point, batch.point[k])
                np.testing.assert_array_equal(r.normal, batch.normal[k])
        over = world.ray_test(a[0], b[0])  # one more at the same poses: the structures again
        assert world.ray_caster.brute_rays == brute + BRUTE_RAYS
        again = world.ray_cast_batch(a[:1], b[:1])
        assert over.has_hit == again.hit[0] and (not over.has_hit or over.fraction == again.fraction[0])
    assert compared == 12 * BRUTE_RAYS and hits > compared // 3


def test_a_repeated_ray_test_replays_its_launch_and_sees_every_change(rng):
    """ray_test with plain filters and no exclusions replays the last ray's launch while no body
    moved, came or went (RayCaster.repeat_one): along a random run of teleports, creations,
    destructions, filter changes on bodies and in the call, and steps, every ray test gives the hit
    a batch through the grid gives, bit for bit, and most of them took the replay."""
    world = wb.World()
    wb.scenes.ground(world)
    boxes = list(world.create_bodies(wb.Box((0.5, 0.5, 0.5)), 1.0, rng.uniform([-4, 0.5, -4], [4, 6, 4], (30, 3))))
    a = np.c_[rng.uniform(-4, 4, 200), np.full(200, 20.0), rng.uniform(-4, 4, 200)]
    b = a + np.c_[rng.normal(size=200), np.full(200, -40.0), rng.normal(size=200)]
    repeats, compared = world.ray_caster.repeats, 0
    for k in range(200):
        op = k % 7
        if op == 1:
            boxes[int(rng.integers(len(boxes)))].position = rng.uniform([-4, 0.5, -4], [4, 6, 4])
        elif op == 2:
            boxes.append(world.create_body(wb.Box((0.4, 0.4, 0.4)), position=rng.uniform([-4, 0.5, -4], [4, 6, 4])))
        elif op == 3 and len(boxes) > 10:
            world.destroy_body(boxes.pop(int(rng.integers(len(boxes)))))
        elif op == 4:
            boxes[int(rng.integers(len(boxes)))].collision_group = int(rng.choice([1, 4]))
        elif op == 5:
            world.step(1 / 60)
        kw = dict(collision_mask=int(rng.choice([-1, -1, 1 | 2, 4 | 2])))
        for i in rng.choice(200, 3, replace=False):
            r = world.ray_test(a[i], b[i], **kw)
            batch = world.ray_cast_batch(a[i:i + 1], b[i:i + 1], **kw)
            assert r.has_hit == batch.hit[0]
            if r.has_hit:
                compared += 1
                assert r.body.index == batch.body[0] and r.fraction == batch.fraction[0]
                np.testing.assert_array_equal(r.point, batch.point[0])
                np.testing.assert_array_equal(r.normal, batch.normal[0])
    assert compared > 400 and world.ray_caster.repeats - repeats > 150  # (after a change the first rays are brute ones)
