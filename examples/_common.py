"""Shared by the examples: the image options, a camera that frames bodies, a progress bar.

``frame(lower, upper, width, height)`` places a camera so that the world box lower–upper fills the
image (with a margin), seen along a fixed direction: the examples call it with ``bounds(bodies)``,
the box around the bodies' current poses, instead of a hand-placed eye.
"""

import argparse

import numpy as np
from tqdm import tqdm

import warpbody as wb
from warpbody.app import image_size

VIEW = (0.3, 0.35, 1.0)  # default viewing direction, from the scene towards the eye: front, a little right and above
MARGIN = 1.15  # the framed box takes 1 / MARGIN of the image's width or height


def parser(doc, **kwargs):
    """An ArgumentParser whose description is the first line of ``doc`` and whose epilog is the
    rest, kept as written (RawDescriptionHelpFormatter does not reflow it)."""
    first, _, rest = doc.strip().partition("\n")
    return argparse.ArgumentParser(description=first, epilog=rest.strip("\n") or None,
                                   formatter_class=argparse.RawDescriptionHelpFormatter, **kwargs)


def add_image_options(ap, default_size="640x480"):
    """``--png PATH`` (the last frame) and ``--size WxH``, in an "images" group; returns the group."""
    group = ap.add_argument_group("images")
    group.add_argument("--png", metavar="PATH", help="save the last frame as a PNG")
    group.add_argument("--size", metavar="WxH", default=image_size(default_size), type=image_size,
                       help=f"image size in pixels (default {default_size})")
    return group


def _rotation_matrices(q):
    """(n, 4) unit quaternions (x, y, z, w) → (n, 3, 3) rotation matrices."""
    x, y, z, w = np.asarray(q, dtype=np.float64).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def bounds(bodies):
    """(lower, upper) [m]: the world AABB around the bodies' current poses (planes left out)."""
    lows, highs = [], []
    for body in bodies:
        shape, p = body.shape, body.position
        r = _rotation_matrices([body.rotation])[0]
        if isinstance(shape, wb.Box):
            half = np.abs(r) @ np.asarray(shape.half_extents)
        elif isinstance(shape, wb.Sphere):
            half = np.full(3, shape.radius)
        elif isinstance(shape, (wb.Capsule, wb.Cylinder)):
            axis = np.abs(r[:, 1])  # the local y axis in the world
            rim = shape.radius if isinstance(shape, wb.Capsule) else shape.radius * np.sqrt(1 - axis**2)
            half = axis * shape.half_height + rim
        elif isinstance(shape, wb.Cone):  # the apex 1.5 half heights up its axis, the base half one down
            axis = r[:, 1]
            rim = shape.radius * np.sqrt(np.maximum(1 - axis**2, 0.0))
            apex, base = 1.5 * shape.half_height * axis, -0.5 * shape.half_height * axis
            lows.append(p + np.minimum(apex, base - rim))
            highs.append(p + np.maximum(apex, base + rim))
            continue
        elif isinstance(shape, wb.ConvexHull):  # its vertices where they are
            v = np.asarray(shape.vertices) @ r.T + p
            lows.append(v.min(axis=0))
            highs.append(v.max(axis=0))
            continue
        elif isinstance(shape, wb.TriangleMesh):  # its vertices where they are
            v = np.asarray(shape.vertices) @ r.T + p
            lows.append(v.min(axis=0))
            highs.append(v.max(axis=0))
            continue
        elif isinstance(shape, wb.Compound):  # its box about its centre of mass, turned with it
            half = np.abs(r) @ np.asarray(shape.half_extents)
        else:  # a plane has no bounds
            continue
        lows.append(p - half)
        highs.append(p + half)
    if not lows:
        raise ValueError("bounds: no bounded body")
    return np.min(lows, axis=0), np.max(highs, axis=0)


def frame(lower, upper, width, height, view=VIEW, fov_y=45.0, margin=MARGIN, camera=None):
    """A camera looking at the centre of the box lower–upper along ``-view`` from the nearest
    distance at which all 8 corners lie within 1 / ``margin`` of the image. With ``camera``, that
    camera is moved there (its lens and size kept) and returned."""
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    centre = (lower + upper) / 2
    fwd = -np.asarray(view, dtype=np.float64) / np.linalg.norm(view)
    right = np.cross(fwd, (0.0, 1.0, 0.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    if camera is not None:
        fov_y, width, height = camera.fov_y, camera.width, camera.height
    ty = np.tan(np.radians(fov_y) / 2) / margin
    tx = ty * width / height
    corners = centre + (np.array(np.meshgrid([0, 1], [0, 1], [0, 1])).reshape(3, -1).T - 0.5) * (upper - lower)
    rel = corners - centre
    x, y, z = rel @ right, rel @ up, rel @ fwd
    # a corner at depth distance + z is in view when |x| <= tx (distance + z), likewise for y
    distance = max(float(np.max(np.maximum(np.abs(x) / tx, np.abs(y) / ty) - z)), 1.0)
    eye = centre - fwd * distance
    if camera is None:
        return wb.Camera(position=eye, target=centre, fov_y=fov_y, width=width, height=height)
    camera.look_at(position=eye, target=centre, up=(0.0, 1.0, 0.0))
    return camera


def progress(total, enabled=True, desc="simulating"):
    """A tqdm progress bar (on stderr) over ``total`` steps; ``update(n)`` advances it."""
    return tqdm(total=total, disable=not enabled, desc=desc, unit="step")
