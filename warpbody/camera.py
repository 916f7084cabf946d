"""A pinhole camera shared by picking rays, the rasterizer and USD export.

Conventions (those of a window system): pixel (0, 0) is the top-left corner, x grows to the right,
y grows downward; (x + 0.5, y + 0.5) is the centre of pixel (x, y). The image plane spans
``fov_y`` degrees vertically and ``fov_y * aspect`` (in tangent) horizontally, aspect =
width / height. Camera space: ``right``, ``up`` (re-orthogonalised) and ``forward`` (towards the
target); depth is the distance along ``forward``.
"""

import math

import numpy as np

from . import validation as _v
from .errors import InvalidArgumentError


class Camera:
    """Args:
    position, target: [m] eye and look-at point (must differ).
    up: approximate up direction (not parallel to target - position).
    fov_y: [deg] vertical field of view, in (0, 180).
    near, far: [m] clip distances along the view axis, 0 < near < far.
    width, height: [px] image size.
    """

    def __init__(self, position=(0.0, 5.0, 20.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0),
                 fov_y=60.0, near=0.1, far=1000.0, width=640, height=480):
        pos = _v.vec3(position, "camera position")
        tgt = _v.vec3(target, "camera target")
        upv = _v.vec3(up, "camera up")
        fov = _v.scalar(fov_y, "fov_y")
        if not 0.0 < fov < 180.0:
            raise InvalidArgumentError(f"fov_y must be in (0, 180) degrees, got {fov}")
        near = _v.positive(near, "near")
        far = _v.positive(far, "far")
        if not far > near:
            raise InvalidArgumentError(f"far ({far}) must be > near ({near})")
        w, h = _pixels(width, "width"), _pixels(height, "height")
        _basis(pos, tgt, upv)  # raises on a degenerate view
        self._position, self._target, self._up = pos, tgt, upv
        self._fov_y, self._near, self._far, self._width, self._height = fov, near, far, w, h

    def __repr__(self):
        return (f"Camera(position={self._position.tolist()}, target={self._target.tolist()}, "
                f"fov_y={self.fov_y}, {self.width}x{self.height})")

    # lens and image (validated on assignment, unchanged on error) -----------------------------
    @property
    def fov_y(self):
        """[deg] vertical field of view, in (0, 180)."""
        return self._fov_y

    @fov_y.setter
    def fov_y(self, v):
        fov = _v.scalar(v, "fov_y")
        if not 0.0 < fov < 180.0:
            raise InvalidArgumentError(f"fov_y must be in (0, 180) degrees, got {fov}")
        self._fov_y = fov

    @property
    def near(self):
        """[m] near clip distance, 0 < near < far."""
        return self._near

    @near.setter
    def near(self, v):
        n = _v.positive(v, "near")
        if not self._far > n:
            raise InvalidArgumentError(f"near ({n}) must be < far ({self._far})")
        self._near = n

    @property
    def far(self):
        """[m] far clip distance (picking rays end on the far plane)."""
        return self._far

    @far.setter
    def far(self, v):
        f = _v.positive(v, "far")
        if not f > self._near:
            raise InvalidArgumentError(f"far ({f}) must be > near ({self._near})")
        self._far = f

    @property
    def width(self):
        """[px] image width."""
        return self._width

    @width.setter
    def width(self, v):
        self._width = _pixels(v, "width")

    @property
    def height(self):
        """[px] image height."""
        return self._height

    @height.setter
    def height(self, v):
        self._height = _pixels(v, "height")

    # pose ------------------------------------------------------------------------------------
    position = property(lambda s: s._position.copy(), doc="[m] the eye (a copy; move it with look_at)")
    target = property(lambda s: s._target.copy(), doc="[m] the point looked at (a copy; see look_at)")
    up = property(lambda s: s._up.copy(), doc="the up hint (a copy; see look_at)")

    def look_at(self, position=None, target=None, up=None):
        """Move the eye and/or target; validated as in the constructor, unchanged on error."""
        pos = self._position if position is None else _v.vec3(position, "camera position")
        tgt = self._target if target is None else _v.vec3(target, "camera target")
        upv = self._up if up is None else _v.vec3(up, "camera up")
        _basis(pos, tgt, upv)
        self._position, self._target, self._up = pos, tgt, upv

    @property
    def aspect(self):
        """width / height."""
        return self.width / self.height

    @property
    def basis(self):
        """(right, up, forward): the camera's orthonormal axes in world space."""
        return _basis(self._position, self._target, self._up)

    @property
    def forward(self):
        """Unit view direction, eye → target."""
        return self.basis[2]

    @property
    def distance(self):
        """[m] eye-to-target distance."""
        return float(np.linalg.norm(self._target - self._position))

    def orbit(self, yaw=0.0, pitch=0.0):
        """Swing the eye around the target: ``yaw`` [deg] about ``up`` (counter-clockwise seen from above), ``pitch`` [deg] about the
        camera's right axis (clamped 1° short of the poles so the view never flips)."""
        yaw, pitch = _v.scalar(yaw, "yaw"), _v.scalar(pitch, "pitch")
        up = self._up / np.linalg.norm(self._up)
        offset = self._position - self._target
        r = np.linalg.norm(offset)
        elev = math.degrees(math.asin(np.clip(np.dot(offset, up) / r, -1.0, 1.0)))
        pitch = float(np.clip(elev + pitch, -89.0, 89.0) - elev)
        offset = _rotate(offset, up, math.radians(yaw))
        right = np.cross(-offset, up)
        offset = _rotate(offset, right / np.linalg.norm(right), -math.radians(pitch))  # + raises the eye
        self.look_at(position=self._target + offset)

    def zoom(self, factor):
        """Scale the eye-to-target distance by ``factor`` (> 0; < 1 moves closer)."""
        f = _v.positive(factor, "zoom factor")
        self.look_at(position=self._target + (self._position - self._target) * f)

    # projection ------------------------------------------------------------------------------
    @property
    def tan_half_fov(self):
        """(horizontal, vertical) tangents of the half field of view."""
        ty = math.tan(math.radians(self.fov_y) * 0.5)
        return ty * self.aspect, ty

    def picking_ray(self, x, y):
        """(ray_from, ray_to) through pixel coordinates (x, y): the eye, and the point on the far
        plane under that pixel (as Bullet's demos' getRayTo and the Bullet book's GetPickingRay).
        Accepts scalars or equal-length arrays."""
        x = _v.real_array(x, "picking_ray: x", "pixel coordinates")  # refuses str, complex, bool by name
        y = _v.real_array(y, "picking_ray: y", "pixel coordinates")
        for a, name in ((x, "x"), (y, "y")):  # finite in float32, as the rays are cast
            _v.batch(a.reshape(-1), None, None, f"picking_ray: pixel coordinate {name}")
        if x.ndim > 1 or y.ndim > 1 or (x.ndim and y.ndim and x.shape != y.shape):
            raise InvalidArgumentError(f"picking_ray: pixel coordinates x and y must be numbers or equal-length (n,) "
                                       f"arrays, got shapes {x.shape} and {y.shape}")
        right, up, fwd = self.basis
        tx, ty = self.tan_half_fov
        ndc_x = 2.0 * x / self.width - 1.0
        ndc_y = 1.0 - 2.0 * y / self.height
        d = fwd + (ndc_x * tx)[..., None] * right + (ndc_y * ty)[..., None] * up
        ray_to = self._position + self.far * d
        ray_from = np.broadcast_to(self._position, ray_to.shape).copy()
        return ray_from, ray_to

    def project(self, points, return_depth=False):
        """World points (n, 3) → pixel coordinates (n, 2) (the inverse of ``picking_ray``); with
        ``return_depth`` also the depth [m] along the view axis (≤ 0: behind the eye)."""
        p = _v.real_array(points, "points", "an (n, 3) or (3,) array of numbers")  # refuses complex, str by name
        return_depth = _v.flag(return_depth, "return_depth")
        single = p.ndim == 1
        if p.shape[-1:] != (3,) or p.ndim > 2:
            raise InvalidArgumentError(f"points must have shape (n, 3) or (3,), got {p.shape}")
        p = _v.batch(p.reshape(-1, 3), len(p.reshape(-1, 3)), 3, "points")
        right, up, fwd = self.basis
        rel = p - self._position
        cx, cy, depth = rel @ right, rel @ up, rel @ fwd
        tx, ty = self.tan_half_fov
        with np.errstate(divide="ignore", invalid="ignore"):
            px = (cx / (depth * tx) + 1.0) * 0.5 * self.width
            py = (1.0 - cy / (depth * ty)) * 0.5 * self.height
        pix = np.stack([px, py], axis=-1)
        if single:
            pix, depth = pix[0], depth[0]
        return (pix, depth) if return_depth else pix

    def view_matrix(self):
        """4×4 world → camera matrix, OpenGL convention (camera looks down -z)."""
        right, up, fwd = self.basis
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = right, up, -fwd
        m[:3, 3] = -m[:3, :3] @ self._position
        return m

    def projection_matrix(self):
        """4×4 OpenGL perspective matrix (clip space z in [-1, 1]) for this fov, aspect, near, far."""
        tx, ty = self.tan_half_fov
        n, f = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0], m[1, 1] = 1.0 / tx, 1.0 / ty
        m[2, 2], m[2, 3] = -(f + n) / (f - n), -2.0 * f * n / (f - n)
        m[3, 2] = -1.0
        return m


def _pixels(v, name):
    return _v.integer(v, name, lo=1, what="a positive integer number of pixels")


def _basis(pos, tgt, up):
    fwd = tgt - pos
    dist = np.linalg.norm(fwd)
    if dist < 1e-9:
        raise InvalidArgumentError("camera position and target coincide")
    fwd = fwd / dist
    right = np.cross(fwd, up)
    rn = np.linalg.norm(right)
    if rn < 1e-6 * max(np.linalg.norm(up), 1e-300):
        raise InvalidArgumentError("camera up is parallel to the view direction (or zero)")
    right = right / rn
    return right, np.cross(right, fwd), fwd


def _rotate(v, axis, angle):
    """Rodrigues rotation of v about unit ``axis``."""
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * np.dot(axis, v) * (1.0 - c)
