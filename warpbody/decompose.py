"""Convex decomposition of a triangle mesh into a wb.Compound of hulls, through CoACD
(collision-aware approximate convex decomposition; the ``decomposition`` extra), for a dynamic body
whose shape is not convex (Bullet's and PhysX's answer is V-HACD; UsdPhysics' approximation
"convexDecomposition")."""

import collections
import hashlib

import numpy as np

from . import validation as _v
from .errors import InvalidArgumentError, MissingDependencyError

DEFAULT_THRESHOLD = 0.05  # CoACD's concavity bound [fraction of the mesh's size]; its default
_CACHE = collections.OrderedDict()  # (mesh bytes, settings) → the parts' points: a stage reuses meshes
_CACHE_SIZE = 64


def decompose(vertices, triangles, threshold=DEFAULT_THRESHOLD, max_hulls=None, max_hull_vertices=32, seed=0,
              who="Compound.from_mesh"):
    """The parts of a closed triangle mesh as a list of point arrays, one per convex part (CoACD,
    deterministic for a seed). ``vertices`` (n, 3) and ``triangles`` (m, 3) are a validated mesh's
    (wb.TriangleMesh's points and triangles)."""
    threshold = _v.scalar(threshold, "threshold")
    if not 0.01 <= threshold <= 1.0:
        raise InvalidArgumentError(f"{who}: threshold must be in [0.01, 1] (CoACD's concavity, a fraction of the "
                                   f"mesh's size), got {threshold}")
    from .shapes import MAX_COMPOUND_CHILDREN

    hulls = MAX_COMPOUND_CHILDREN if max_hulls is None else _v.integer(max_hulls, "max_hulls", lo=1,
                                                                        hi=MAX_COMPOUND_CHILDREN)
    limit = _v.integer(max_hull_vertices, "max_hull_vertices", lo=4, hi=256)
    seed = _v.integer(seed, "seed", lo=0, hi=2**31 - 1)
    # usd-core first: coacd 1.0.14 loaded before it breaks USD's text output of int arrays
    # (`int[] faceVertexCounts = [` with no values; tests/test_decompose.py checks it)
    from pxr import Usd  # noqa: F401
    try:
        import coacd
    except ImportError as e:
        raise MissingDependencyError(f"wb.{who} decomposes meshes with CoACD: pip install 'warpbody[decomposition]' "
                                     "(or coacd)") from e
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    t = np.ascontiguousarray(triangles, dtype=np.int32)
    key = hashlib.sha1(v.tobytes() + t.tobytes() + repr((v.shape, t.shape, threshold, hulls, limit, seed)).encode()
                       ).hexdigest()
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return [p.copy() for p in _CACHE[key]]
    coacd.set_log_level("error")
    try:
        # (CoACD caps a part's vertices at max_ch_vertex only when it decimates)
        parts = coacd.run_coacd(coacd.Mesh(v, t), threshold=threshold, max_convex_hull=hulls,
                                max_ch_vertex=limit, decimate=True, seed=seed)
    except Exception as e:  # CoACD raises RuntimeError and others on meshes it cannot take
        raise InvalidArgumentError(f"{who}: CoACD could not decompose the mesh: {e}") from e
    points = [np.asarray(p[0], dtype=np.float64) for p in parts if len(p[0]) >= 4]
    if not points:
        raise InvalidArgumentError(f"{who}: CoACD found no solid part in the mesh (is it closed?)")
    _CACHE[key] = [p.copy() for p in points]
    if len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return points
