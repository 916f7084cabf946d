"""The shared scene library: the same builders feed tests, examples and bench/.

Every builder takes a World, adds its bodies with batch calls and returns a Scene. Unit boxes are
1 m cubes (half extents 0.5) of 1 kg with friction 0.6 unless said otherwise; the ground is a static
box whose top face is the plane y = 0. Every argument is checked before the first body is made,
so a bad one raises InvalidArgumentError and leaves the world as it was.
"""

from dataclasses import dataclass, field

import numpy as np

from . import validation as _v
from .errors import InvalidArgumentError
from .shapes import Box, ConvexHull, Cylinder, Sphere, TriangleMesh

RED = (1.0, 0.2, 0.2)
BLUE = (0.2, 0.2, 1.0)
GROUND_COLOR = (0.2, 0.6, 0.6)
BOX_COLOR = (0.9, 0.6, 0.2)
UNIT_HALF = 0.5


@dataclass
class Scene:
    name: str
    dynamic: object  # BodyArray of the moving bodies
    static: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)

    @property
    def initial_positions(self):
        return self.extra["initial_positions"]

    def max_drift(self, world):
        """Largest displacement [m] of a dynamic body from where the scene placed it."""
        p = _v.world(world).get_positions(self.dynamic)
        return float(np.max(np.linalg.norm(p - self.initial_positions, axis=1))) if len(p) else 0.0


def ground(world, half_extents=(50.0, 1.0, 50.0), top=0.0, friction=0.6):
    """A static box whose top face lies at y = top."""
    _world(world)
    box, top = Box(half_extents), _v.scalar(top, "top", limit=_v.MAX_LENGTH)
    return world.create_body(box, mass=0.0, color=GROUND_COLOR, position=(0.0, top - box.half_extents[1], 0.0),
                             friction=_v.scalar(friction, "friction"))


def _boxes(world, name, positions, half=UNIT_HALF, mass=1.0, friction=0.6, color=BOX_COLOR, statics=()):
    positions = np.asarray(positions, dtype=np.float64)
    dyn = world.create_bodies(Box((half, half, half)), masses=mass, positions=positions,
                              colors=color, friction=friction)
    return Scene(name, dyn, list(statics), {"initial_positions": positions.copy()})


def chapter4(world):
    """The Bullet book's chapter-4 scene: ground box (50, 1, 50) at the origin, a red box of half extent 1
    at (0, 10, 0) and a blue one at (1.25, 20, 0), both 1 kg."""
    _world(world)
    g = world.create_body(Box((50.0, 1.0, 50.0)), mass=0.0, color=GROUND_COLOR, position=(0, 0, 0))
    red = world.create_body(Box((1.0, 1.0, 1.0)), mass=1.0, color=RED, position=(0.0, 10.0, 0.0))
    blue = world.create_body(Box((1.0, 1.0, 1.0)), mass=1.0, color=BLUE, position=(1.25, 20.0, 0.0))
    scene = Scene("chapter4", _array_of(world, [red, blue]), [g], {"red": red, "blue": blue})
    scene.extra["initial_positions"] = np.array([[0.0, 10.0, 0.0], [1.25, 20.0, 0.0]])
    scene.extra["red_rest"] = np.array([0.0, 2.0, 0.0])  # resting on the ground's top face y = 1
    return scene


def tower(world, n=20, origin=(0.0, 0.0, 0.0), with_ground=True, gap=0.0):
    """n unit boxes stacked on the ground at x, z = origin."""
    _world(world)
    n, with_ground = _count(n), _v.flag(with_ground, "with_ground")
    ox, oy, oz = _v.vec3(origin, "origin", _v.MAX_LENGTH, " m")
    gap = _v.scalar(gap, "gap", limit=_v.MAX_LENGTH)
    y = oy + UNIT_HALF + np.arange(n) * (2 * UNIT_HALF + gap)
    pos = np.stack([np.full(n, ox), y, np.full(n, oz)], axis=1)
    statics = [ground(world, top=oy)] if with_ground else []
    return _boxes(world, f"tower{n}", pos, statics=statics)


def pyramid(world, base=20, origin=(0.0, 0.0, 0.0), with_ground=True):
    """A 2-D pyramid of unit boxes in the x-y plane: rows of base, base-1, …, 1 boxes."""
    _world(world)
    base, with_ground = _count(base, "base"), _v.flag(with_ground, "with_ground")
    ox, oy, oz = _v.vec3(origin, "origin", _v.MAX_LENGTH, " m")
    rows = []
    for r in range(base):
        k = base - r
        x = ox + (np.arange(k) - (k - 1) / 2.0) * 2 * UNIT_HALF
        rows.append(np.stack([x, np.full(k, oy + UNIT_HALF + r * 2 * UNIT_HALF), np.full(k, oz)], 1))
    statics = [ground(world, top=oy)] if with_ground else []
    return _boxes(world, f"pyramid{base}", np.concatenate(rows), statics=statics)


def pen(world, inner_half=4.0, wall_height=6.0, thickness=0.5):
    """A ground and four static walls around [-inner_half, inner_half]² (the pile's box)."""
    _world(world)
    h, t = _v.size(inner_half, "inner_half"), _v.size(thickness, "thickness")
    w = _v.size(wall_height, "wall_height") / 2
    walls = [(pos, Box(he)) for pos, he in (  # every shape checked before the first body is made
        ((h + t, w, 0.0), (t, w, h + 2 * t)), ((-h - t, w, 0.0), (t, w, h + 2 * t)),
        ((0.0, w, h + t), (h, w, t)), ((0.0, w, -h - t), (h, w, t)),
    )]
    g = ground(world)
    return [g] + [world.create_body(box, mass=0.0, color=GROUND_COLOR, position=pos) for pos, box in walls]


def pile(world, n=1000, inner_half=6.0, seed=0):
    """n unit boxes rained into a pen: a jittered lattice (10×10 per layer for the default pen)
    from 2 m up, at random orientations; the walls are 14 m high."""
    _world(world)
    n, inner_half = _count(n), _v.size(inner_half, "inner_half")
    if inner_half < 0.6:
        raise InvalidArgumentError(f"inner_half must be >= 0.6 m (room for a row of one box), got {inner_half}")
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidArgumentError(f"seed must be a non-negative integer, got {seed!r:.60}")
    statics = pen(world, inner_half=inner_half, wall_height=14.0)
    spacing = 1.2
    per_row = int(np.floor(2 * inner_half / spacing))
    layer = per_row * per_row
    k = np.arange(n)
    ix, iz, iy = k % per_row, (k // per_row) % per_row, k // layer
    rng = np.random.default_rng(seed)
    spacing = 2 * inner_half / per_row
    pos = np.stack([
        -inner_half + (ix + 0.5) * spacing + rng.uniform(-0.05, 0.05, n),
        2.0 + iy * 1.5,
        -inner_half + (iz + 0.5) * spacing + rng.uniform(-0.05, 0.05, n),
    ], axis=1)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    dyn = world.create_bodies(Box((UNIT_HALF,) * 3), masses=1.0, positions=pos, rotations=q,
                              colors=BOX_COLOR, friction=0.6)
    return Scene(f"pile{n}", dyn, statics, {"initial_positions": pos, "inner_half": inner_half})


def islands(world, k=32, h=4, spacing=3.0):
    """k×k separate towers of h unit boxes on one ground (the many-islands scene)."""
    _world(world)
    k, h, spacing = _count(k, "k"), _count(h, "h"), _v.scalar(spacing, "spacing", limit=_v.MAX_LENGTH)
    g = ground(world, half_extents=(k * spacing / 2 + 10, 1.0, k * spacing / 2 + 10))
    c = (np.arange(k) - (k - 1) / 2.0) * spacing
    gx, gz, gy = np.meshgrid(c, c, UNIT_HALF + np.arange(h) * 2 * UNIT_HALF, indexing="ij")
    pos = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    scene = _boxes(world, f"islands{k}x{k}x{h}", pos, statics=[g])
    scene.extra["tower_of_body"] = np.repeat(np.arange(k * k), h)
    return scene


def dominoes(world, n=40, spacing=0.6, half_extents=(0.05, 0.5, 0.25)):
    """A row of n dominoes along +x on the ground; push the first to start the wave (an impulse
    near its top, as ``examples/dominoes.py`` does)."""
    _world(world)
    n, spacing, box = _count(n), _v.scalar(spacing, "spacing", limit=_v.MAX_LENGTH), Box(half_extents)
    g = ground(world)
    x = np.arange(n) * spacing
    pos = np.stack([x, np.full(n, box.half_extents[1]), np.zeros(n)], axis=1)
    dyn = world.create_bodies(box, masses=0.2, positions=pos,
                              colors=(0.9, 0.9, 0.9), friction=0.6)
    return Scene(f"dominoes{n}", dyn, [g], {"initial_positions": pos})


def spheres_and_cylinders(world, n=8):
    """A row of spheres and upright cylinders on the ground (a mixed-shape scene)."""
    _world(world)
    n = _count(n)
    g = ground(world)
    shapes = [Sphere(0.4) if i % 2 == 0 else Cylinder(0.4, 0.5) for i in range(n)]
    y = np.array([0.4 if i % 2 == 0 else 0.5 for i in range(n)])
    pos = np.stack([np.arange(n) * 1.5, y, np.zeros(n)], axis=1)
    dyn = world.create_bodies(shapes, masses=1.0, positions=pos, colors=BOX_COLOR)
    return Scene(f"mixed{n}", dyn, [g], {"initial_positions": pos})


def joint_grid(world, n=100, spacing=0.3, radius=0.1, height=40.0, mass=1.0):
    """An n×n sheet of spheres in the horizontal plane at ``height``, each linked to its right and
    back neighbours by point-to-point joints at the midpoint (collisions between linked spheres
    off), the row z = 0 pinned to the world: the sheet swings down like a curtain (Box2D's
    joint_grid, in 3-D)."""
    from .joints import PointToPointConstraint

    _world(world)
    n, spacing, sphere = _count(n), _v.scalar(spacing, "spacing", limit=_v.MAX_LENGTH), Sphere(radius)
    height, mass = _v.scalar(height, "height", limit=_v.MAX_LENGTH), _v.positive(mass, "mass")
    c = np.arange(n) * spacing
    gx, gz = np.meshgrid(c, c, indexing="ij")
    pos = np.stack([gx.ravel(), np.full(n * n, height), gz.ravel()], axis=1)
    dyn = world.create_bodies(sphere, masses=mass, positions=pos, colors=BOX_COLOR)
    idx = np.arange(n * n).reshape(n, n)  # [i, k]: x index i, z index k
    half = spacing / 2.0
    joints = []
    for i in range(n):
        for k in range(n):
            a = dyn[int(idx[i, k])]
            if i + 1 < n:
                joints.append(PointToPointConstraint(a, (half, 0, 0), dyn[int(idx[i + 1, k])], (-half, 0, 0)))
            if k + 1 < n:
                joints.append(PointToPointConstraint(a, (0, 0, half), dyn[int(idx[i, k + 1])], (0, 0, -half)))
            if k == 0:
                joints.append(PointToPointConstraint(a, (0, 0, -half)))
    world.add_constraints(joints, disable_collisions_between_linked_bodies=True)
    return Scene(f"joint_grid{n}", dyn, [], {"initial_positions": pos, "constraints": joints})


def terrain(world, half=3.0, cells=12, relief=0.25, walls=True, mesh=False):
    """Uneven ground: a height field of 2·half m square, two gentle waves of ``relief`` m, as
    cells × cells static convex hulls, one per cell (its four corners at their heights and four
    0.5 m below the lowest), or with ``mesh`` one static wb.TriangleMesh of two triangles a cell;
    inside four low walls (``walls``; round hulls roll). Needs the ``assets`` extra (scipy) for the
    tiles. ``extra["surface"](x, z)``: the ground's top at (x, z) [m] (numpy); ``extra["tiles"]``
    the tiles (or the one mesh body)."""
    _world(world)
    half, relief = _v.size(half, "half"), _v.scalar(relief, "relief", limit=_v.MAX_LENGTH)
    cells, walls = _v.integer(cells, "cells", lo=1, hi=256), _v.flag(walls, "walls")
    mesh = _v.flag(mesh, "mesh")
    if relief < 0:
        raise InvalidArgumentError(f"relief must be >= 0, got {relief}")
    edges = np.linspace(-half, half, cells + 1)

    def height(x, z):
        return relief * (0.5 * np.sin(1.3 * x) * np.cos(0.9 * z) + 0.3 * np.sin(0.7 * x + 1.1 * z))

    def surface(x, z):  # a tile's top: the higher of a cell's two triangulations (its hull is convex)
        x, z = np.asarray(x, dtype=np.float64), np.asarray(z, dtype=np.float64)
        i = np.clip(np.searchsorted(edges, x) - 1, 0, cells - 1)
        k = np.clip(np.searchsorted(edges, z) - 1, 0, cells - 1)
        x0, x1, z0, z1 = edges[i], edges[i + 1], edges[k], edges[k + 1]
        h00, h01, h10, h11 = height(x0, z0), height(x0, z1), height(x1, z0), height(x1, z1)
        u, w = (x - x0) / (x1 - x0), (z - z0) / (z1 - z0)
        a = np.where(u + w <= 1, h00 + u * (h10 - h00) + w * (h01 - h00),
                     h11 + (1 - u) * (h01 - h11) + (1 - w) * (h10 - h11))
        if mesh:  # each cell split along its (x1, z0)-(x0, z1) diagonal
            return a
        b = np.where(u >= w, h00 + u * (h10 - h00) + w * (h11 - h10), h00 + w * (h01 - h00) + u * (h11 - h01))
        return np.maximum(a, b)

    bottom_y = -0.8 * relief - 0.5
    if mesh:
        gx, gz = np.meshgrid(edges, edges, indexing="ij")
        v = np.stack([gx.ravel(), height(gx, gz).ravel(), gz.ravel()], axis=1)
        i, k = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
        v00 = (i * (cells + 1) + k).ravel()
        v10, v01, v11 = v00 + cells + 1, v00 + 1, v00 + cells + 2
        tris = np.concatenate([np.stack([v00, v01, v10], 1), np.stack([v11, v10, v01], 1)])
        ground = TriangleMesh(v, tris)
        tiles = [world.create_body(ground, mass=0.0, position=ground.body_pose()[0], color=(0.5, 0.55, 0.35))]
    else:
        tiles = _tiles(world, edges, cells, height, bottom_y)
    statics = list(tiles)
    if walls:
        t, h = 0.1, 0.5 * (relief + 1.0 - bottom_y)
        for sx, sz in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            wall = Box((t, h, half + 2 * t) if sx else (half + 2 * t, h, t))
            statics.append(world.create_body(wall, mass=0.0, position=(sx * (half + t), bottom_y + h, sz * (half + t)),
                                             color=(0.5, 0.5, 0.55)))
    return Scene(f"terrain{cells}", _array_of(world, []), statics,
                 {"initial_positions": np.zeros((0, 3)), "tiles": tiles, "surface": surface, "half": half})


def _tiles(world, edges, cells, height, bottom_y):
    """terrain's cells as static hulls: each the hull of its four corners and four below them."""
    hulls, poses, colors = [], [], []
    for i in range(cells):
        for k in range(cells):
            xs, zs = edges[i:i + 2], edges[k:k + 2]
            hull = ConvexHull([(x, height(x, z), z) for x in xs for z in zs] + [(x, bottom_y, z) for x in xs for z in zs])
            hulls.append(hull)
            poses.append(hull.body_pose())  # the points are world coordinates
            shade = 0.45 + 0.1 * ((i + k) % 2)
            colors.append((shade, 0.55, 0.35))
    return world.create_bodies(hulls, masses=0.0, positions=np.array([p for p, _ in poses]),
                               rotations=np.array([q for _, q in poses]), colors=np.array(colors))


def hull_pile(world, n=1000, points=24, seed=0, mesh=False):
    """n convex hulls (each the hull of ``points`` random points, at most 32 of them vertices: normal
    with a standard deviation of 0.06-0.1 m per axis, ~0.2-0.4 m across; 0.3 kg) rained onto ``terrain(world, half=6, cells=24)`` from a
    jittered lattice 1 m up, at random orientations: the hull benchmark's scene (``mesh``: the
    terrain a triangle mesh)."""
    _world(world)
    n, points = _count(n), _v.integer(points, "points", lo=4, hi=32)
    rng = np.random.default_rng(_v.integer(seed, "seed", lo=0))
    ground_scene = terrain(world, half=6.0, cells=24, mesh=mesh)
    kinds = [ConvexHull(rng.normal(size=(points, 3)) * rng.uniform(0.06, 0.1, 3)) for _ in range(16)]
    per_row, spacing = 20, 0.55
    k = np.arange(n)
    ix, iz, iy = k % per_row, (k // per_row) % per_row, k // (per_row * per_row)
    pos = np.stack([(ix - (per_row - 1) / 2) * spacing + rng.uniform(-0.05, 0.05, n), 1.0 + 0.45 * iy,
                    (iz - (per_row - 1) / 2) * spacing + rng.uniform(-0.05, 0.05, n)], axis=1)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    dyn = world.create_bodies([kinds[i % len(kinds)] for i in range(n)], masses=0.3, positions=pos, rotations=q,
                              colors=BOX_COLOR, friction=0.6)
    return Scene(f"hull_pile{n}", dyn, ground_scene.static, {"initial_positions": pos, **{
        key: ground_scene.extra[key] for key in ("tiles", "surface", "half")}})


def pendulum(world, length=1.0, origin=(0.0, 2.0, 0.0), half_extents=(0.1, 0.1, 0.1), mass=1.0):
    """A box bob on a 6-DOF ball joint (``PointToPointConstraint``) to the world point ``origin``,
    released from the horizontal: it starts ``length`` m along +x from the pivot, at rest."""
    from .joints import PointToPointConstraint  # (the joints module imports the world's parts)

    _world(world)
    length = _v.scalar(length, "length", limit=_v.MAX_LENGTH)
    if length <= 0:
        raise InvalidArgumentError(f"length must be > 0 m, got {length}")
    ox, oy, oz = _v.vec3(origin, "origin", _v.MAX_LENGTH, " m")
    mass = _v.scalar(mass, "mass")
    if mass <= 0:
        raise InvalidArgumentError(f"the bob's mass must be > 0 kg (it swings), got {mass}")
    box = Box(half_extents)
    bob = world.create_body(box, mass=mass, color=BOX_COLOR, position=(ox + length, oy, oz))
    joint = world.add_constraint(PointToPointConstraint(bob, pivot_a=(-length, 0.0, 0.0)))
    scene = Scene("pendulum", _array_of(world, [bob]), [], {"joint": joint, "pivot": np.array([ox, oy, oz])})
    scene.extra["initial_positions"] = np.array([[ox + length, oy, oz]])
    return scene


def replicate(world, builder, *args, **kwargs):
    """Build ``builder(world, *args, **kwargs)`` (any builder of this module, or one of yours) into
    every world of a ``World(worlds=n)``, world 0 first; returns the n Scenes. Each world's bodies,
    statics included, belong to it (build one shared ground with ``world=wb.SHARED_WORLD`` and pass
    ``with_ground=False`` where the builder takes it)."""
    _world(world)
    if not callable(builder):
        raise InvalidArgumentError(f"builder must be a scene builder (callable), got {builder!r:.60}")
    scenes = []
    for k in range(world.num_worlds):
        with world.in_world(k):
            scenes.append(builder(world, *args, **kwargs))
    return scenes


def _world(world):
    return _v.world(world)


def _count(n, name="n"):
    return _v.integer(n, name, lo=0)


def _array_of(world, handles):
    from .handles import BodyArray

    return BodyArray(world, [h.index for h in handles], [h.generation for h in handles])
