"""Collision shapes. Capsule, cylinder and cone run along the local y axis, as in Bullet.

Each shape knows its encoding for the kernels (``type_id``, ``params``; see kernels/common.py)
and the analytic mass properties of a uniform solid about its centre, on its principal axes.
Every size (half extent, radius, half height) lies in [1e-18, 1e18] m and a plane's offset within
±1e18 m (``wb.validation.MIN_SIZE`` / ``MAX_LENGTH``: squares stay finite and non-zero in float32).
"""

import math
from dataclasses import dataclass

import numpy as np

from . import validation as _v
from .errors import InvalidArgumentError, MissingDependencyError

BOX, SPHERE, CAPSULE, CYLINDER, CONE, HULL, PLANE, COMPOUND, MESH = 0, 1, 2, 3, 4, 5, 6, 7, 8  # (the plane last
# of the pair table: pairs order by it; a compound's children, a mesh's triangles, are its pairs)
MAX_HULL_VERTICES = 1024  # the support function loops over them (feature ids are unique up to 256)
FACE_CONTACT_VERTICES = 8  # a face's contact polygon (kernels/hulls.py)
MAX_COMPOUND_CHILDREN = 64  # two compounds touching make up to 64² child pairs
MAX_MESH_TRIANGLES = 1 << 22  # ~400 bytes of device arrays each


class Shape:
    """A collision shape: its parameters, volume and inertia. Shapes are immutable values; one
    Shape may be shared by any number of bodies (``create_bodies(shape, ...)``)."""

    type_id: int = -1
    can_be_dynamic = True
    needs_inertia = False  # True: a body of it takes its principal moments from create_body's inertia

    def params(self) -> np.ndarray:
        """The 4 floats the kernels read (``BodyStorage.shape_params``; see kernels/common.py)."""
        raise NotImplementedError

    def volume(self) -> float:
        """[m³] (infinite for a plane)."""
        raise NotImplementedError

    def principal_inertia(self, mass: float) -> np.ndarray:
        """Diagonal inertia tensor [kg m²] about the centre for a uniform solid of ``mass``."""
        raise NotImplementedError


@dataclass(frozen=True, init=False)
class Box(Shape):
    half_extents: tuple

    type_id = BOX

    def __init__(self, half_extents):
        h = _v.vec3(half_extents, "Box half_extents")
        if np.any(h <= 0):
            raise InvalidArgumentError(f"Box half_extents must all be > 0, got {h.tolist()}")
        for x in h:
            _v.size(x, "Box half_extents")
        object.__setattr__(self, "half_extents", tuple(float(x) for x in h))

    def params(self):
        return np.array([*self.half_extents, 0.0])

    def volume(self):
        hx, hy, hz = self.half_extents
        return 8.0 * hx * hy * hz

    def principal_inertia(self, mass):
        mass = _v.non_negative(mass, "mass")
        hx, hy, hz = self.half_extents
        return mass / 3.0 * np.array([hy * hy + hz * hz, hx * hx + hz * hz, hx * hx + hy * hy])


@dataclass(frozen=True, init=False)
class Sphere(Shape):
    radius: float

    type_id = SPHERE

    def __init__(self, radius):
        object.__setattr__(self, "radius", _v.size(radius, "Sphere radius"))

    def params(self):
        return np.array([self.radius, 0.0, 0.0, 0.0])

    def volume(self):
        return 4.0 / 3.0 * math.pi * self.radius**3

    def principal_inertia(self, mass):
        mass = _v.non_negative(mass, "mass")
        return np.full(3, 0.4 * mass * self.radius**2)


@dataclass(frozen=True, init=False)
class Capsule(Shape):
    """A segment of length 2·half_height along y, swept by a sphere of ``radius``."""

    radius: float
    half_height: float

    type_id = CAPSULE

    def __init__(self, radius, half_height):
        object.__setattr__(self, "radius", _v.size(radius, "Capsule radius"))
        object.__setattr__(self, "half_height", _v.size(half_height, "Capsule half_height"))

    def params(self):
        return np.array([self.radius, self.half_height, 0.0, 0.0])

    def volume(self):
        r, h = self.radius, self.half_height
        return math.pi * r * r * 2.0 * h + 4.0 / 3.0 * math.pi * r**3

    def principal_inertia(self, mass):
        mass = _v.non_negative(mass, "mass")
        r, h = self.radius, self.half_height
        length = 2.0 * h
        v_cyl = math.pi * r * r * length
        v_caps = 4.0 / 3.0 * math.pi * r**3
        m_cyl = mass * v_cyl / (v_cyl + v_caps)
        m_caps = mass - m_cyl  # both hemispheres together
        iy = m_cyl * r * r / 2.0 + m_caps * 0.4 * r * r
        # hemisphere about its own centroid (3r/8 from the flat face), shifted to the body centre
        ix = m_cyl * (length * length / 12.0 + r * r / 4.0) + m_caps * (
            0.4 * r * r + length * length / 4.0 + 3.0 * length * r / 8.0
        )
        return np.array([ix, iy, ix])


@dataclass(frozen=True, init=False)
class Cylinder(Shape):
    radius: float
    half_height: float

    type_id = CYLINDER

    def __init__(self, radius, half_height):
        object.__setattr__(self, "radius", _v.size(radius, "Cylinder radius"))
        object.__setattr__(self, "half_height", _v.size(half_height, "Cylinder half_height"))

    def params(self):
        return np.array([self.radius, self.half_height, 0.0, 0.0])

    def volume(self):
        return math.pi * self.radius**2 * 2.0 * self.half_height

    def principal_inertia(self, mass):
        mass = _v.non_negative(mass, "mass")
        r, h = self.radius, self.half_height
        ix = mass * (3.0 * r * r + 4.0 * h * h) / 12.0
        return np.array([ix, 0.5 * mass * r * r, ix])


@dataclass(frozen=True, init=False)
class Cone(Shape):
    """A solid cone of base ``radius`` and height 2·half_height along y, apex up (Bullet's
    btConeShape). The body's origin is the cone's centre of mass, a quarter of the height above
    the base: the base disc lies at y = −half_height / 2 and the apex at y = 1.5·half_height.
    (Bullet centres the shape at half height and treats that point as the centre of mass, which a
    cone's is not: a cone there tips and rolls about the wrong point.)"""

    radius: float
    half_height: float

    type_id = CONE

    def __init__(self, radius, half_height):
        object.__setattr__(self, "radius", _v.size(radius, "Cone radius"))
        object.__setattr__(self, "half_height", _v.size(half_height, "Cone half_height"))

    def params(self):
        return np.array([self.radius, self.half_height, 0.0, 0.0])

    def volume(self):
        return math.pi * self.radius**2 * 2.0 * self.half_height / 3.0

    def principal_inertia(self, mass):
        mass = _v.non_negative(mass, "mass")
        r, h = self.radius, self.half_height
        ix = 3.0 / 20.0 * mass * (r * r + h * h)  # about the centroid: 3/20 m r² + 3/80 m (2h)²
        return np.array([ix, 0.3 * mass * r * r, ix])


@dataclass(frozen=True, init=False)
class Plane(Shape):
    """The half space n·x ≤ offset (in the body's frame); static only."""

    normal: tuple
    offset: float

    type_id = PLANE
    can_be_dynamic = False

    def __init__(self, normal=(0.0, 1.0, 0.0), offset=0.0):
        n = _v.vec3(normal, "Plane normal")
        length = float(np.linalg.norm(n))
        if length < 1e-9:
            raise InvalidArgumentError("Plane normal must be non-zero")
        object.__setattr__(self, "normal", tuple(float(x) for x in n / length))
        object.__setattr__(self, "offset", _v.scalar(offset, "Plane offset", limit=_v.MAX_LENGTH))

    def params(self):
        return np.array([*self.normal, self.offset])

    def volume(self):
        return math.inf

    def principal_inertia(self, mass):
        mass = _v.non_negative(mass, "mass")
        return np.zeros(3)


class _SolidFrame(Shape):
    """A computed shape whose body frame is its solid's (a centre of mass on principal axes: a
    hull's, a compound's), given in the user's frame by ``center`` and ``rotation``; immutable, its
    params its holding box plus a row the world adds."""

    def body_pose(self, position=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0, 1.0)):
        """(position, rotation) of the body whose shape sits where its own frame (the points', the
        children's) is at ``position``, ``rotation``: pass them to ``create_body``."""
        from . import quat as _quat

        p = _v.vec3(position, "position")
        q = _v.quat(rotation, "rotation")
        return p + _quat.rotate(q, self.center), _quat.mul(q, self.rotation)

    def points_pose(self, position, rotation):
        """The inverse of ``body_pose``: where the shape's own frame is for a body at this pose."""
        from . import quat as _quat

        p = _v.vec3(position, "position")
        q = _quat.mul(_v.quat(rotation, "rotation"), _quat.conj(self.rotation))
        return p - _quat.rotate(q, self.center), q

    def params(self):
        return np.array([*self.half_extents, 0.0])  # the world's row is added by the world

    def volume(self):
        return self._volume

    def principal_inertia(self, mass):
        mass = _v.non_negative(mass, "mass")
        return mass * self._unit_inertia

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is immutable: cannot assign {name!r}")


class ConvexHull(_SolidFrame):
    """The convex hull of ``points`` (an (n, 3) array, n >= 4, not all in one plane), computed by
    qhull (scipy, the ``assets`` extra), as a solid of uniform density; dynamic or static.

    The body's frame is the solid's: its origin is the hull's centroid (``centroid``) and its axes
    the principal axes of its inertia (the inertia is diagonal there, as every body's is). ``center`` and
    ``rotation`` give that frame in the points' coordinates, so that a hull meant to sit at
    (position, rotation) in the points' frame is created with ``hull.body_pose(position,
    rotation)``; ``vertices`` are the hull's vertices in the body's frame, ``faces`` its planar
    faces (indices into ``vertices``, counter-clockwise seen from outside).

    ``center_of_mass`` (a point in the points' coordinates; default the centroid) puts the body's
    centre of mass elsewhere, as a non-uniform body's (UsdPhysics' MassAPI centerOfMass): the body's
    origin is then that point, and its inertia the solid's carried there by the parallel-axis theorem
    (UsdPhysics' rule when only the centre is given), on that tensor's principal axes. A box whose
    centre of mass is off its middle is the hull of its corners with ``center_of_mass``.

    Mass properties are exact for the polyhedron (signed tetrahedra). Up to MAX_HULL_VERTICES
    vertices (contacts cost a loop over them: keep hulls of real-time scenes to ~32, as in
    Bullet and PhysX). A hull is a value shared by any number of bodies; equality is identity.
    """

    type_id = HULL

    def __init__(self, points, center_of_mass=None):
        pts = _v.batch(points, None, 3, "ConvexHull points", limit=_v.MAX_LENGTH, unit=" m")
        com = None if center_of_mass is None else _v.vec3(center_of_mass, "ConvexHull center_of_mass",
                                                          _v.MAX_LENGTH, " m")
        if len(pts) < 4:
            raise InvalidArgumentError(f"ConvexHull needs at least 4 points, got {len(pts)}")
        try:
            from scipy.spatial import ConvexHull as _Qhull, QhullError
        except ImportError as e:
            raise MissingDependencyError("wb.ConvexHull computes the hull with scipy's qhull: "
                                         "pip install 'warpbody[assets]' (or scipy)") from e
        try:
            qh = _Qhull(pts)
        except (QhullError, ValueError) as e:
            raise InvalidArgumentError("ConvexHull points span no volume (all in one plane or line, or "
                                       f"repeated): {str(e).splitlines()[0]}") from e
        if len(qh.vertices) > MAX_HULL_VERTICES:
            raise InvalidArgumentError(f"ConvexHull has {len(qh.vertices)} vertices, more than "
                                       f"{MAX_HULL_VERTICES}: simplify the mesh (e.g. trimesh's "
                                       "simplify_quadric_decimation) before taking its hull")
        object.__setattr__(self, "points", _v.read_only(pts))
        volume, centroid, inertia = _polyhedron_mass(pts, qh)
        if com is not None:
            d = com - centroid  # the parallel-axis theorem, per unit mass
            inertia = inertia + (d @ d) * np.eye(3) - np.outer(d, d)
            origin = com
        else:
            origin = centroid
        moments, axes = _principal_axes(inertia)
        object.__setattr__(self, "center_of_mass", None if com is None else _v.read_only(com))
        object.__setattr__(self, "centroid", _v.read_only(centroid))
        object.__setattr__(self, "center", _v.read_only(origin))
        object.__setattr__(self, "rotation", _v.read_only(_matrix_to_quat(axes)))
        object.__setattr__(self, "_volume", volume)
        object.__setattr__(self, "_unit_inertia", moments)
        local = (pts[qh.vertices] - origin) @ axes  # body frame: R^T (p - c)
        order = {int(v): k for k, v in enumerate(qh.vertices)}
        object.__setattr__(self, "vertices", _v.read_only(local))
        object.__setattr__(self, "faces", tuple(tuple(order[v] for v in f) for f in _merged_faces(pts, qh)))
        edges = set()
        for f in self.faces:
            for k in range(len(f)):
                a, b = f[k], f[(k + 1) % len(f)]
                edges.add((min(a, b), max(a, b)))
        object.__setattr__(self, "edges", tuple(sorted(edges)))
        object.__setattr__(self, "half_extents", tuple(float(x) for x in np.max(np.abs(local), axis=0)))
        for x in self.half_extents:
            _v.size(x, "ConvexHull points: the half extents")

    @classmethod
    def from_file(cls, path):
        """The hull of the vertices of a mesh file (OBJ, STL, PLY, glTF/GLB, OFF, ... through
        trimesh, the ``assets`` extra), in the file's units and frame."""
        vertices, _ = _read_mesh_file(path, "ConvexHull.from_file")
        return cls(vertices)

    def __repr__(self):
        return (f"ConvexHull({len(self.vertices)} vertices, {len(self.faces)} faces, "
                f"half_extents={tuple(round(x, 6) for x in self.half_extents)})")


@dataclass(frozen=True, init=False)
class Material:
    """A compound child's own surface (PhysX's per-shape material; in USD, a physics material bound
    to one collider of a body of several): Coulomb ``friction`` and ``restitution``, combined with
    what it touches as a body's are (sqrt(a·b), max(a, b)). A child without one has its body's."""

    friction: float
    restitution: float

    def __init__(self, friction, restitution=0.0):
        f = _v.scalar(friction, "Material friction")
        e = _v.scalar(restitution, "Material restitution")
        if not 0.0 <= f <= _v.FRICTION_MAX:
            raise InvalidArgumentError(f"Material friction must be in [0, {_v.FRICTION_MAX:g}], got {f}")
        if not 0.0 <= e <= _v.RESTITUTION_MAX:
            raise InvalidArgumentError(f"Material restitution must be in [0, {_v.RESTITUTION_MAX:g}], got {e}")
        object.__setattr__(self, "friction", f)
        object.__setattr__(self, "restitution", e)


class Compound(_SolidFrame):
    """One body made of several convex child shapes at fixed offsets (Bullet's btCompoundShape),
    by default as a solid of uniform density: each child's share of the body's mass is its
    volume's (children that overlap count twice, as in Bullet's ``calculatePrincipalAxisTransform``).
    ``masses`` (one positive number per item of ``children``) gives each child's share instead,
    relative (scaled to the body's mass: Bullet's per-child masses, PhysX's per-shape densities,
    UsdPhysics' per-collider mass or density): a hammer of a steel head on a wooden handle. A
    Compound item's share is split among its children as that compound splits its own.
    ``mass_fractions`` holds each (flattened) child's share.

    ``children`` is a sequence of ``(shape, wb.Transform)`` or ``(shape, wb.Transform, wb.Material)``
    (a child's own friction and restitution; without one, or with None, the body's): each transform places the child's own
    body frame (its origin at its centre of mass: a hull's centroid, a cone's a quarter up) in the
    compound's frame, the frame the user builds it in. A child is a Box, Sphere, Capsule,
    Cylinder, Cone or ConvexHull; a Compound child is flattened into its children; planes are
    refused. At most MAX_COMPOUND_CHILDREN children.

    The body's frame is the compound's solid: its origin the children's centre of mass, its axes
    their principal axes (the inertia is diagonal there, as every body's is). As for a hull,
    ``center`` and ``rotation`` give that frame in the compound's frame, ``body_pose(position,
    rotation)`` the body pose that puts the compound's frame at (position, rotation), and
    ``points_pose`` the inverse (where the compound's frame is for a body at a pose); ``children``
    holds each child as (shape, position, rotation) in the compound's frame, ``local_children``
    in the body's. Contacts, rays, drawing and images treat each child as the shape it is; a
    pair of bodies has a manifold per pair of children that touch. A compound is a value shared by
    any number of bodies; equality is identity.

    A body that is not a uniform solid (UsdPhysics' MassAPI, PhysX's mass-space pose, MuJoCo's
    inertial frame) gives its own mass frame, in the compound's frame. ``center_of_mass`` puts the
    body's origin there (default the children's centre of mass); its inertia is the children's
    carried there by the parallel-axis theorem, on that tensor's principal axes, as for a hull.
    ``principal_axes`` (a unit quaternion) fixes the body's axes. The solid's inertia is not
    diagonal on given axes in general, so a body of such a compound takes its principal moments from
    ``create_body(..., inertia=...)`` (``needs_inertia`` is True). A single shape whose centre of mass is
    off its middle is a compound of that one child: ``wb.Compound([(wb.Sphere(0.5), wb.Transform())],
    center_of_mass=(0.0, -0.2, 0.0))``.
    """

    type_id = COMPOUND

    def __init__(self, children, center_of_mass=None, principal_axes=None, masses=None):
        from . import quat as _quat
        from .joints import Transform

        try:
            items = list(children)
        except TypeError:
            raise InvalidArgumentError(f"Compound children must be a sequence of (shape, wb.Transform), "
                                       f"got {children!r}") from None
        shares = None
        if masses is not None:
            shares = _v.batch(masses, len(items), None, "Compound masses")
            if not np.all((shares > 0.0) & (shares < 1e30)):
                raise InvalidArgumentError(f"Compound masses must be > 0 and < 1e30 (relative shares), "
                                           f"got {shares.tolist()}")
        flat, materials, weights = [], [], []
        for k, item in enumerate(items):
            if not (isinstance(item, tuple) and len(item) in (2, 3)):
                raise InvalidArgumentError(f"Compound children[{k}] must be a (shape, wb.Transform) pair or a (shape, "
                                           f"wb.Transform, wb.Material) triple, got {item!r}")
            shape, t, material = item if len(item) == 3 else (*item, None)
            if not isinstance(t, Transform):
                raise InvalidArgumentError(f"Compound children[{k}]'s transform must be a wb.Transform, got {t!r}")
            if material is not None and not isinstance(material, Material):
                raise InvalidArgumentError(f"Compound children[{k}]'s material must be a wb.Material or None, "
                                           f"got {material!r}")
            p, q = t.origin.astype(np.float64), t.rotation.astype(np.float64)
            if isinstance(shape, Compound):  # flattened: its children in this compound's frame
                if shape.center_of_mass is not None or shape.principal_axes is not None:
                    raise InvalidArgumentError(f"Compound children[{k}] is a compound with its own mass frame "
                                               "(center_of_mass or principal_axes): give the outer compound's instead")
                for (s, cp, cq), m, f in zip(shape.children, shape.materials, shape.mass_fractions):
                    flat.append((s, p + _quat.rotate(q, cp), _quat.mul(q, cq)))
                    materials.append(m if m is not None else material)  # its own, else the item's
                    weights.append(None if shares is None else shares[k] * f)
                continue
            check_shape(shape, f"Compound children[{k}]'s shape")
            if not shape.can_be_dynamic:
                raise InvalidArgumentError(f"Compound children[{k}] is a {type(shape).__name__}: a compound's children "
                                           "are convex solids (a plane or a triangle mesh is a static body of its own)")
            flat.append((shape, p, q))
            materials.append(material)
            weights.append(None if shares is None else shares[k])
        if not flat:
            raise InvalidArgumentError("Compound needs at least one child")
        if len(flat) > MAX_COMPOUND_CHILDREN:
            raise InvalidArgumentError(f"Compound has {len(flat)} children, more than {MAX_COMPOUND_CHILDREN}")
        com = None if center_of_mass is None else _v.vec3(center_of_mass, "Compound center_of_mass",
                                                          _v.MAX_LENGTH, " m")
        axes = None if principal_axes is None else _v.quat(principal_axes, "Compound principal_axes")
        self._build(flat, com, axes, materials, None if shares is None else np.array(weights))

    def _build(self, flat, center_of_mass=None, principal_axes=None, materials=None, masses=None):
        from . import quat as _quat

        volumes = np.array([s.volume() for s, _, _ in flat])
        total = float(volumes.sum())
        w = volumes / total if masses is None else masses / float(np.sum(masses))  # mass fractions
        com = sum(wi * p for wi, (_, p, _) in zip(w, flat)) if center_of_mass is None else center_of_mass
        inertia = np.zeros((3, 3))  # per unit mass, about com, in the compound's frame
        for wi, (s, p, q) in zip(w, flat):
            r = _quat_matrix(q)
            d = p - com
            inertia += r @ np.diag(s.principal_inertia(wi)) @ r.T + wi * ((d @ d) * np.eye(3) - np.outer(d, d))
        if principal_axes is None:
            moments, axes = _principal_axes(inertia)
            rot = _matrix_to_quat(axes)
        else:  # the body's own axes: its moments come from create_body's inertia
            moments, rot = None, principal_axes
            axes = _quat_matrix(rot)
        local = []
        for s, p, q in flat:  # body frame: R^T (p - com), R^T q
            local.append((s, _v.read_only(axes.T @ (p - com)), _v.read_only(_quat.mul(_quat.conj(rot), q))))
        lo = np.full(3, np.inf)
        hi = -lo
        for s, p, q in local:
            clo, chi = _local_box(s, p, q)
            lo, hi = np.minimum(lo, clo), np.maximum(hi, chi)
        object.__setattr__(self, "children", tuple((s, _v.read_only(p), _v.read_only(q)) for s, p, q in flat))
        # per child its wb.Material, or None (the body's)
        object.__setattr__(self, "materials", tuple(materials) if materials is not None else (None,) * len(flat))
        object.__setattr__(self, "local_children", tuple(local))
        object.__setattr__(self, "center", _v.read_only(np.array(com, dtype=np.float64)))
        object.__setattr__(self, "rotation", _v.read_only(np.array(rot, dtype=np.float64)))
        object.__setattr__(self, "mass_fractions", _v.read_only(np.array(w, dtype=np.float64)))
        # the given shares (None: by volume), as snapshots and USD write them
        object.__setattr__(self, "masses", None if masses is None else _v.read_only(np.array(w, dtype=np.float64)))
        object.__setattr__(self, "center_of_mass", None if center_of_mass is None else self.center)
        object.__setattr__(self, "principal_axes", None if principal_axes is None else self.rotation)
        object.__setattr__(self, "needs_inertia", principal_axes is not None)
        object.__setattr__(self, "_volume", total)
        object.__setattr__(self, "_unit_inertia", moments)
        object.__setattr__(self, "half_extents", tuple(float(x) for x in np.maximum(np.abs(lo), np.abs(hi))))
        for x in self.half_extents:
            _v.size(x, "Compound: the half extents")

    @classmethod
    def from_mesh(cls, vertices, indices, threshold=0.05, max_hulls=None, max_hull_vertices=32, seed=0):
        """A dynamic body for a closed triangle mesh that is not convex: its convex decomposition
        (CoACD, the ``decomposition`` extra; Bullet's and PhysX's V-HACD role) as a compound of
        hulls. ``vertices`` and ``indices`` as wb.TriangleMesh takes them; ``threshold`` CoACD's
        concavity bound (a fraction of the mesh's size, in [0.01, 1]: smaller is closer and more
        hulls), ``max_hulls`` a cap on their number (None: MAX_COMPOUND_CHILDREN, a compound's most;
        CoACD merges parts down to it),
        ``max_hull_vertices`` on each one's vertices (contacts loop over them), ``seed`` CoACD's
        (the same seed gives the same hulls). Takes seconds for a mesh of thousands of triangles;
        a decomposition is remembered for the process (a stage that reuses a mesh pays once)."""
        from .decompose import decompose

        mesh = TriangleMesh(vertices, indices)  # validates (slivers left out, with a warning)
        parts = decompose(mesh.points, mesh.triangles, threshold, max_hulls, max_hull_vertices, seed)
        hulls, flat = [], 0
        for p in parts:
            try:
                hulls.append(ConvexHull(p))
            except InvalidArgumentError as e:
                if "volume" not in str(e):
                    raise InvalidArgumentError(f"Compound.from_mesh: a convex part: {e}") from e
                flat += 1  # a part of (almost) no volume: no solid to add
        if not hulls:
            raise InvalidArgumentError("Compound.from_mesh: the mesh's convex parts span no volume")
        if flat:
            import warnings

            from .errors import WarpbodyWarning

            warnings.warn(f"Compound.from_mesh: {flat} of CoACD's {len(parts)} parts span (almost) no volume and are "
                          "left out", WarpbodyWarning, stacklevel=2)
        from .joints import Transform

        return cls([(h, Transform(h.center, h.rotation)) for h in hulls])

    @classmethod
    def from_file(cls, path, threshold=0.05, max_hulls=None, max_hull_vertices=32, seed=0):
        """``from_mesh`` of a mesh file's triangles (OBJ, STL, PLY, glTF/GLB, ... through trimesh)."""
        vertices, faces = _read_mesh_file(path, "Compound.from_file")
        if faces.ndim != 2 or len(faces) == 0:
            raise InvalidArgumentError(f"Compound.from_file: path {path!r} holds no triangles")
        return cls.from_mesh(vertices, faces, threshold, max_hulls, max_hull_vertices, seed)

    def principal_inertia(self, mass):
        if self.needs_inertia:
            raise InvalidArgumentError("this Compound fixes its principal_axes, so its inertia is not the solid's: "
                                       "give the body's principal moments (create_body(..., inertia=...))")
        return super().principal_inertia(mass)

    def __repr__(self):
        kinds = ", ".join(type(s).__name__ for s, _, _ in self.children)
        return f"Compound({len(self.children)} children: {kinds})"


class TriangleMesh(Shape):
    """A static triangle mesh (Bullet's btBvhTriangleMeshShape): level geometry and terrain, as
    ``vertices`` (an (n, 3) array [m]) and ``indices`` ((m, 3) vertex indices, or a flat list of
    3·m), double-sided (a shape touches either side of a triangle, whatever its winding). Static
    only: a dynamic body needs a solid (``wb.ConvexHull`` of the mesh's points, or hulls of its
    parts). Triangles of (almost) no area have no normal and are left out with a warning naming how
    many. At most MAX_MESH_TRIANGLES triangles.

    The body's frame is the centre of the mesh's bounding box (``center``; its axes the points'
    own, ``rotation`` the identity), so that its box is tight: ``body_pose(position, rotation)``
    gives the body pose that puts the points' frame at a pose, ``points_pose`` the inverse, as a
    hull's do. ``vertices`` are in the body's frame, ``triangles`` the kept index triples, ``points``
    the vertices as given. In the engine each triangle is a flat convex child (a two-faced hull)
    found through a ``wp.Mesh`` BVH: a body touching the mesh has a manifold per triangle it
    reaches, and rays query the BVH. A mesh is a value shared by any number of bodies; equality is
    identity.
    """

    type_id = MESH
    can_be_dynamic = False

    def __init__(self, vertices, indices):
        import warnings

        from .errors import WarpbodyWarning

        pts = _v.batch(vertices, None, 3, "TriangleMesh vertices", limit=_v.MAX_LENGTH, unit=" m")
        try:
            idx = np.asarray(indices)
        except Exception as e:  # ragged lists and the like
            raise InvalidArgumentError(f"TriangleMesh indices must be an (m, 3) array of vertex indices: {e}") from e
        if idx.dtype == bool or not (np.issubdtype(idx.dtype, np.integer) or (
                np.issubdtype(idx.dtype, np.floating) and np.all(np.isfinite(idx)) and np.all(idx == np.round(idx)))):
            raise InvalidArgumentError(f"TriangleMesh indices must be integers, got dtype {idx.dtype}")
        if idx.ndim == 1 and idx.size % 3 == 0:
            idx = idx.reshape(-1, 3)
        if idx.ndim != 2 or idx.shape[1] != 3 or len(idx) == 0:
            raise InvalidArgumentError(f"TriangleMesh indices must be (m, 3) with m >= 1 (or 3·m flat), got shape "
                                       f"{np.shape(indices)}")
        if idx.min() < 0 or idx.max() >= len(pts):
            raise InvalidArgumentError(f"TriangleMesh indices must lie in [0, {len(pts)}) (the vertices), got "
                                       f"{int(idx.min())}..{int(idx.max())}")
        idx = idx.astype(np.int64)
        if len(idx) > MAX_MESH_TRIANGLES:
            raise InvalidArgumentError(f"TriangleMesh has {len(idx)} triangles, more than {MAX_MESH_TRIANGLES}")
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        center = 0.5 * (lo + hi)
        local = pts - center
        size = float(np.max(hi - lo))
        a, b, c = local[idx[:, 0]], local[idx[:, 1]], local[idx[:, 2]]
        area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
        longest = np.max(np.stack([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                                   np.linalg.norm(a - c, axis=1)]), axis=0)
        # a sliver's height (2 area / longest side) under 1e-6 of its longest side: no normal to trust
        keep = area2 > 1e-6 * longest * longest
        if not np.any(keep):
            raise InvalidArgumentError("TriangleMesh vertices and indices: every triangle has (almost) no area")
        if not np.all(keep):
            warnings.warn(f"TriangleMesh: {int(np.sum(~keep))} of {len(idx)} triangles have (almost) no area "
                          "and are left out", WarpbodyWarning, stacklevel=2)
        object.__setattr__(self, "points", _v.read_only(pts))
        object.__setattr__(self, "vertices", _v.read_only(local))
        object.__setattr__(self, "triangles", _v.read_only(idx[keep]))
        object.__setattr__(self, "center", _v.read_only(center))
        object.__setattr__(self, "rotation", _v.read_only(np.array([0.0, 0.0, 0.0, 1.0])))
        h = np.maximum(0.5 * (hi - lo), 1e-6 * size)  # a flat mesh's box keeps a thickness
        object.__setattr__(self, "half_extents", tuple(float(x) for x in h))
        for x in self.half_extents:
            _v.size(x, "TriangleMesh vertices: the half extents")

    @classmethod
    def from_file(cls, path):
        """The triangles of a mesh file (OBJ, STL, PLY, glTF/GLB, OFF, ... through trimesh, the
        ``assets`` extra), in the file's units and frame."""
        vertices, faces = _read_mesh_file(path, "TriangleMesh.from_file")
        if faces.ndim != 2 or len(faces) == 0:
            raise InvalidArgumentError(f"TriangleMesh.from_file: path {path!r} holds no triangles")
        return cls(vertices, faces)

    body_pose = ConvexHull.body_pose
    points_pose = ConvexHull.points_pose

    def params(self):
        return np.array([*self.half_extents, 0.0])  # the world's row is added by the world

    def volume(self):
        return 0.0  # a surface

    def principal_inertia(self, mass):
        mass = _v.non_negative(mass, "mass")
        return np.zeros(3)

    def __setattr__(self, name, value):
        raise AttributeError(f"TriangleMesh is immutable: cannot assign {name!r}")

    def __repr__(self):
        return f"TriangleMesh({len(self.points)} vertices, {len(self.triangles)} triangles)"


def _read_mesh_file(path, who):
    """(vertices (n, 3), faces (m, 3)) of a mesh file read through trimesh (the ``assets`` extra);
    ``who`` names the caller in the errors."""
    path = _v.path(path, f"{who} path", must_exist=True)
    try:
        import trimesh
    except ImportError as e:
        raise MissingDependencyError(f"wb.{who} reads meshes with trimesh: "
                                     "pip install 'warpbody[assets]' (or trimesh)") from e
    try:
        mesh = trimesh.load(path, force="mesh")
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
    except Exception as e:  # trimesh raises many kinds for a file it cannot read
        raise InvalidArgumentError(f"{who}: cannot read a mesh from path {path!r}: {e}") from e
    if vertices.ndim != 2 or len(vertices) == 0:
        raise InvalidArgumentError(f"{who}: path {path!r} holds no mesh vertices")
    return vertices, faces


def compound_of(children, center_of_mass=None, principal_axes=None, materials=None, masses=None):
    """The Compound of ``children``: (shape, origin, rotation) triples as ``Compound.children``
    holds them (convex shapes, unit quaternions taken as they are: a snapshot's compound is the
    saved one to the bit), with its mass frame as ``Compound.center_of_mass`` and
    ``principal_axes`` hold them, its children's materials as ``Compound.materials`` and their
    shares as ``Compound.masses`` (None: by volume)."""
    c = Compound.__new__(Compound)
    c._build([(s, np.asarray(p, dtype=np.float64), np.asarray(q, dtype=np.float64)) for s, p, q in children],
             None if center_of_mass is None else np.asarray(center_of_mass, dtype=np.float64),
             None if principal_axes is None else np.asarray(principal_axes, dtype=np.float64), materials,
             None if masses is None else np.asarray(masses, dtype=np.float64))
    return c


def _quat_matrix(q):
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    from . import quat as _quat

    return np.stack([_quat.rotate(q, e) for e in np.eye(3)], axis=1)


def _local_box(shape, p, q):
    """(lo, hi) of a child's box in its compound's body frame, at position p, rotation q: tight for
    every kind (a box's or hull's from its corners, a round shape's from its axis)."""
    r = _quat_matrix(q)
    if isinstance(shape, (Box, ConvexHull)):
        if isinstance(shape, Box):
            h = np.asarray(shape.half_extents)
            pts = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        else:
            pts = np.asarray(shape.vertices)
        w = pts @ r.T + p
        return w.min(axis=0), w.max(axis=0)
    ay = r[:, 1]
    side = np.sqrt(np.maximum(1.0 - ay * ay, 0.0))
    if isinstance(shape, Sphere):
        e = np.full(3, shape.radius)
        return p - e, p + e
    if isinstance(shape, Capsule):
        e = np.abs(ay) * shape.half_height + shape.radius
        return p - e, p + e
    if isinstance(shape, Cylinder):
        e = np.abs(ay) * shape.half_height + shape.radius * side
        return p - e, p + e
    rad, h = shape.radius, shape.half_height  # a cone: the apex and the base disc
    apex, base = p + ay * (1.5 * h), p - ay * (0.5 * h)
    return np.minimum(apex, base - rad * side), np.maximum(apex, base + rad * side)


def _polyhedron_mass(pts, qh):
    """(volume, centroid, inertia per unit mass about the centroid (3, 3)) of the solid hull: a
    sum over signed tetrahedra from a point inside (the mean vertex, for conditioning)."""
    ref = pts[qh.vertices].mean(axis=0)
    tri = pts[qh.simplices] - ref  # (m, 3 vertices, 3)
    # outward order: qhull's equations give each facet's outward normal
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", n, qh.equations[:, :3]) < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    volume = float(v.sum())
    size = float(np.max(np.ptp(pts, axis=0)))
    if not volume > 1e-12 * size**3:  # a sliver: its inertia would not be a solid's
        raise InvalidArgumentError(f"ConvexHull points span (almost) no volume: {volume:g} m³")
    centroid = (v[:, None] * (a + b + c)).sum(axis=0) / (4.0 * volume)
    s = a + b + c
    # ∫ x xᵀ over the tetrahedron (0, a, b, c) = v/20 (a aᵀ + b bᵀ + c cᵀ + s sᵀ)
    cov = np.einsum("i,ijk->jk", v / 20.0, np.einsum("ij,ik->ijk", a, a) + np.einsum("ij,ik->ijk", b, b)
                    + np.einsum("ij,ik->ijk", c, c) + np.einsum("ij,ik->ijk", s, s))
    cov = cov / volume - np.outer(centroid, centroid)  # per unit mass, about the centroid
    inertia = np.trace(cov) * np.eye(3) - cov
    return volume, ref + centroid, inertia


def _principal_axes(inertia):
    """(moments, axes as matrix columns, right-handed): the points' own axes when they already are
    principal (a box's, an exported hull's), so that a hull of a hull keeps its frame."""
    off = abs(inertia[0, 1]) + abs(inertia[0, 2]) + abs(inertia[1, 2])
    if off <= 1e-9 * np.trace(inertia):
        return np.diag(inertia).copy(), np.eye(3)
    w, axes = np.linalg.eigh(inertia)
    for k in range(3):  # a sign per axis: its largest component positive
        if axes[np.argmax(np.abs(axes[:, k])), k] < 0:
            axes[:, k] = -axes[:, k]
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    return w, axes


def _matrix_to_quat(m):
    """(x, y, z, w) of a rotation matrix (Shepperd's method)."""
    t = np.trace(m)
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


def _merged_faces(pts, qh):
    """qhull's triangles merged into planar polygons (neighbouring triangles of one plane, to within
    1e-6 of the hull's size: float32 points of a rotated face are not coplanar to the bit), each the
    convex cycle of its corner points (a vertex inside a face or on an edge's middle left out),
    counter-clockwise seen from outside."""
    eq = qh.equations
    size = float(np.max(np.ptp(pts, axis=0)))
    # 1e-6 of the size, plus float32's rounding of coordinates as far from the origin as these
    d_max = 1e-6 * size + 4e-7 * float(np.max(np.abs(pts)))
    # the test on plain floats (numpy calls on 3-vectors cost more than their arithmetic): a
    # neighbour joins when its normal is within d_max / size of the face's first triangle's and its
    # corners lie within d_max of that triangle's plane (a plane's offset itself moves with the
    # normal's rounding times the distance from the origin)
    planes, neighbors, tris, P = eq.tolist(), qh.neighbors.tolist(), qh.simplices.tolist(), pts.tolist()
    cos_min = 1.0 - 0.5 * (2.0 * d_max / size) ** 2
    group = [-1] * len(eq)
    faces = []
    for start in range(len(eq)):
        if group[start] >= 0:
            continue
        group[start] = len(faces)
        members, stack = [start], [start]
        p0 = planes[start]
        while stack:
            t = stack.pop()
            for u in neighbors[t]:
                if group[u] < 0:
                    pu = planes[u]  # coplanar with the face's first triangle
                    if pu[0] * p0[0] + pu[1] * p0[1] + pu[2] * p0[2] > cos_min and all(
                            abs(P[i][0] * p0[0] + P[i][1] * p0[1] + P[i][2] * p0[2] + p0[3]) <= d_max
                            for i in tris[u]):
                        group[u] = len(faces)
                        members.append(u)
                        stack.append(u)
        verts = np.unique(qh.simplices[members].ravel())
        if len(verts) == 3:  # a lone triangle: qhull's own order, turned to face out
            faces.append(verts.tolist())
            continue
        n = eq[start, :3]
        t1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        uv = np.stack([pts[verts] @ t1, pts[verts] @ t2], axis=1)
        faces.append([int(verts[k]) for k in _convex_cycle(uv, d_max)])
    # a sliver narrower than the tolerance keeps two corners: no face (its neighbours hold its edges)
    return [_outward(f, pts, eq[k]) if len(f) == 3 else f for k, f in zip(_face_starts(group), faces)
            if len(f) >= 3]


def _face_starts(group):
    """The first triangle of each face, in face order."""
    first = {}
    for t, g in enumerate(group):
        first.setdefault(g, t)
    return [first[g] for g in range(len(first))]


def _outward(f, pts, plane):
    """A triangle's cycle, counter-clockwise seen from outside its plane's normal."""
    a, b, c = pts[f[0]], pts[f[1]], pts[f[2]]
    n = ((b[1] - a[1]) * (c[2] - a[2]) - (b[2] - a[2]) * (c[1] - a[1]),
         (b[2] - a[2]) * (c[0] - a[0]) - (b[0] - a[0]) * (c[2] - a[2]),
         (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    return f if n[0] * plane[0] + n[1] * plane[1] + n[2] * plane[2] > 0 else [f[0], f[2], f[1]]


def _convex_cycle(uv, tol):
    """Indices of the corners of the 2D convex hull of ``uv``, counter-clockwise (Andrew's monotone
    chain; points within ``tol`` of a hull edge's line are not corners)."""
    order = sorted(range(len(uv)), key=lambda k: (uv[k][0], uv[k][1]))

    def turn(o, a, b):  # (a − o) × (b − o) / |b − o|: > 0 when o→a→b turns left (a's distance from o–b)
        ob = uv[b] - uv[o]
        return ((uv[a][0] - uv[o][0]) * ob[1] - (uv[a][1] - uv[o][1]) * ob[0]) / max(float(np.hypot(*ob)), 1e-300)

    def chain(seq):
        out = []
        for k in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], k) <= tol:  # not a left turn: drop the middle
                out.pop()
            out.append(k)
        return out

    lower, upper = chain(order), chain(order[::-1])
    return lower[:-1] + upper[:-1]


def check_shape(shape, name="shape"):
    if not isinstance(shape, Shape) or type(shape) in (Shape, _SolidFrame):
        raise InvalidArgumentError(
            f"{name} must be wb.Box, wb.Sphere, wb.Capsule, wb.Cylinder, wb.Cone, wb.ConvexHull, wb.Compound, "
            f"wb.TriangleMesh or wb.Plane, "
            f"got {shape!r}"
        )
    return shape
