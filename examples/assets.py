"""Convex hulls from points and from mesh files, and compounds, tumble onto a terrain mesh.

    python examples/assets.py [--seconds 6] [--count 40] [--tiles] [--png PATH] [--size 640x480] [--usd PATH]

Needs the assets extra (``pip install '.[assets]'``: scipy's qhull computes the hulls, trimesh
writes and reads the mesh file). The ground is ``wb.scenes.terrain``: a 6 x 6 m height field, one
static ``wb.TriangleMesh`` of two triangles a cell (``--tiles``: a static convex hull a cell, its
four corners at their heights and four below), inside four low walls; onto it fall ``--count`` hulls thrown in turn: dice (cubes with their corners cut off),
rocks (the hulls of random points), wedges, and a gem read from an OBJ file that trimesh wrote
(an icosahedron), and compounds (``wb.Compound``): dumbbells (two blocks on a bar), hammers (a
rock's hull for a head on a box handle) and rings (a torus's convex decomposition,
``wb.Compound.from_mesh``, with the decomposition extra). Printed at the end: how many came to rest, the deepest a
vertex sank below the ground, and which faces the dice show. ``--usd`` writes the run (hulls as Mesh
prims with physics:approximation "convexHull", the terrain with "none", a compound as a collider
per child).
"""

import os
import tempfile

import numpy as np

import warpbody as wb
from _common import add_image_options, bounds, frame, parser as _parser

TERRAIN_HALF = 3.0  # m, half the side of the ground (wb.scenes.terrain)


def die(r=0.12, cut=0.03):
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
    pts = []
    for c in corners:
        for k in range(3):
            p = c * r
            p[k] -= np.sign(c[k]) * cut
            pts.append(p)
    return wb.ConvexHull(pts)


def shapes(rng, folder):
    """The kinds thrown: (name, hull, color)."""
    import trimesh

    gem_path = os.path.join(folder, "gem.obj")
    trimesh.creation.icosphere(subdivisions=0, radius=0.15).export(gem_path)  # an icosahedron
    kinds = [("die", die(), (0.95, 0.95, 0.9)),
             ("wedge", wb.ConvexHull([(0, 0, 0), (0.4, 0, 0), (0, 0.2, 0), (0, 0, 0.2), (0.4, 0, 0.2),
                                      (0, 0.2, 0.2)]), (0.9, 0.5, 0.1)),
             ("gem", wb.ConvexHull.from_file(gem_path), (0.3, 0.6, 0.95))]
    for j in range(3):
        pts = rng.normal(size=(14, 3)) * rng.uniform(0.06, 0.14, 3)
        kinds.append((f"rock{j}", wb.ConvexHull(pts), (0.5 + 0.1 * j, 0.45, 0.4)))
    # (balls for weights would roll on for ever: there is no rolling friction, as in Bullet)
    kinds.append(("dumbbell", wb.Compound([(wb.Box((0.16, 0.02, 0.02)), wb.Transform()),
                                           (wb.Box((0.04, 0.07, 0.07)), wb.Transform((-0.2, 0, 0))),
                                           (wb.Box((0.04, 0.07, 0.07)), wb.Transform((0.2, 0, 0)))]), (0.8, 0.8, 0.3)))
    head = wb.ConvexHull(rng.normal(size=(12, 3)) * (0.06, 0.05, 0.05))
    kinds.append(("hammer", wb.Compound([(head, wb.Transform((0.18, 0, 0))),
                                         (wb.Box((0.14, 0.015, 0.02)), wb.Transform((0.0, 0, 0)))]), (0.6, 0.3, 0.7)))
    try:  # a ring: a torus is not convex, so it is its convex decomposition (the decomposition extra)
        ring = trimesh.creation.torus(0.15, 0.04, major_sections=20, minor_sections=8)
        kinds.append(("ring", wb.Compound.from_mesh(ring.vertices, ring.faces, threshold=0.1), (0.9, 0.75, 0.2)))
    except wb.MissingDependencyError:
        print("(no rings: their convex decomposition needs pip install '.[decomposition]')")
    return kinds


def run(seconds=6.0, count=40, verbose=True, png=None, size=(640, 480), usd=None, seed=0, tiles=False):
    """Returns (world, the terrain's Scene, [(name, body)]): the thrown hulls after ``seconds``."""
    rng = np.random.default_rng(seed)
    world = wb.World()
    ground = wb.scenes.terrain(world, half=TERRAIN_HALF, mesh=not tiles)
    tiles, surface = ground.extra["tiles"], ground.extra["surface"]
    with tempfile.TemporaryDirectory() as folder:
        kinds = shapes(rng, folder)
    thrown = []
    recorder = wb.UsdRecorder(world, usd) if usd else None
    steps = int(round(seconds * 60))
    every = max(1, int(0.6 * steps / max(count, 1)))  # all thrown within the first 60 % of the run
    for k in range(steps):
        if len(thrown) < count and k % every == 0:
            name, hull, color = kinds[len(thrown) % len(kinds)]
            x, z = rng.uniform(-0.7, 0.7, 2) * TERRAIN_HALF
            q = rng.normal(size=4)
            body = world.create_body(hull, mass=0.3, position=(x, 1.2 + 0.3 * rng.random(), z),
                                     rotation=q / np.linalg.norm(q), color=color,
                                     angular_velocity=rng.normal(size=3) * 4.0)
            thrown.append((name, body))
        world.step(1 / 60)
        if recorder and k % 2 == 0:
            recorder.record()
    if verbose:
        resting = sum(b.is_sleeping or np.linalg.norm(b.linear_velocity) < 0.05 for _, b in thrown)
        faces = sorted({up_face(b) for name, b in thrown if name == "die"})
        on = f"{len(tiles)} terrain tiles" if len(tiles) > 1 else "a terrain mesh"
        print(f"{len(thrown)} hulls and compounds on {on}: {resting} at rest, deepest vertex "
              f"{sink(thrown, surface) * 1000:.1f} mm below the ground, dice show faces {faces}")
    if png:
        cam = frame(*bounds(tiles), *size, view=(0.45, 1.3, 1.0))  # from above: the walls hide a low view
        wb.save_png(wb.render(world, cam), png)
    if recorder:
        recorder.save()
    return world, ground, thrown


def up_face(body):
    """The die's face that looks up: its axis (0 x, 1 y, 2 z) and sign, as '+y'."""
    up = wb.quat.rotate(wb.quat.conj(body.rotation), (0.0, 1.0, 0.0))
    k = int(np.argmax(np.abs(up)))
    return ("+" if up[k] > 0 else "-") + "xyz"[k]


def points_of(shape):
    """The corners of a shape in its body's frame: a hull's vertices, a box's, a compound's
    children's."""
    if isinstance(shape, wb.Compound):
        return np.concatenate([wb.quat.rotate(q, points_of(s)) + p for s, p, q in shape.local_children])
    if isinstance(shape, wb.ConvexHull):
        return np.asarray(shape.vertices)
    return np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * np.asarray(shape.half_extents)


def sink(thrown, surface):
    """[m] the deepest any thrown body's surface point lies below the ground's surface under it (> 0: sunk)."""
    deepest = 0.0
    for _, b in thrown:
        r = np.array([wb.quat.rotate(b.rotation, e) for e in np.eye(3)]).T
        v = points_of(b.shape) @ r.T + b.position
        inside = np.all(np.abs(v[:, [0, 2]]) < TERRAIN_HALF, axis=1)
        if np.any(inside):
            deepest = max(deepest, float(np.max(surface(v[inside, 0], v[inside, 2]) - v[inside, 1])))
    return deepest


def parser():
    ap = _parser(__doc__)
    ap.add_argument("--seconds", type=float, default=6.0, help="simulated time [s] (default 6)")
    ap.add_argument("--count", type=int, default=40, help="hulls and compounds to throw (default 40)")
    ap.add_argument("--tiles", action="store_true", help="the ground as static hull tiles, not a triangle mesh")
    ap.add_argument("--usd", metavar="PATH", help="write the run as a USD file")
    add_image_options(ap)
    return ap


def main(argv=None):
    a = parser().parse_args(argv)
    run(a.seconds, a.count, png=a.png, size=a.size, usd=a.usd, tiles=a.tiles)
    for path in (a.png, a.usd):
        if path:
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
