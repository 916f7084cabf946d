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
from .errors import InvalidArgumentError

BOX, SPHERE, CAPSULE, CYLINDER, CONE, PLANE = 0, 1, 2, 3, 4, 5  # (the plane last: pairs order by it)


class Shape:
    """A collision shape: its parameters, volume and inertia. Shapes are immutable values; one
    Shape may be shared by any number of bodies (``create_bodies(shape, ...)``)."""

    type_id: int = -1
    can_be_dynamic = True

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


def check_shape(shape, name="shape"):
    if not isinstance(shape, Shape) or type(shape) is Shape:
        raise InvalidArgumentError(
            f"{name} must be wb.Box, wb.Sphere, wb.Capsule, wb.Cylinder, wb.Cone or wb.Plane, got {shape!r}"
        )
    return shape
