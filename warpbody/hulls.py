"""The convex hulls of one world on the device (kernels/hulls.py's ``HullArrays``).

A world registers each distinct ``wb.ConvexHull`` its bodies use, once, in the order first used; a
hull body's ``shape_params[3]`` is its row. Rows are never freed (a hull outlives its bodies, as a
Bullet shape does), so a row stays valid for snapshots taken before later hulls came. Registering
replaces the arrays: the owner re-captures its step (``on_change``).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels.hulls import HULL_FACE_VERTICES, HullArrays, hull_face8
from .shapes import ConvexHull


class HullLibrary:
    """The hulls of a world, in rows, and their packed device arrays (``arrays``)."""

    def __init__(self, device, on_change=None):
        self.device = device
        self.hulls: list[ConvexHull] = []  # row → hull
        self._rows: dict[int, int] = {}  # id(hull) → row
        self.on_change = on_change
        self.arrays = pack(self.hulls, device)

    def rows(self, hulls) -> list[int]:
        """The rows of ``hulls`` (ConvexHull values), registering the new ones (one re-pack)."""
        new = []
        for h in hulls:
            if id(h) not in self._rows:
                self._rows[id(h)] = len(self.hulls)
                self.hulls.append(h)
                new.append(h)
        if new:
            self.arrays = pack(self.hulls, self.device)
            if self.on_change is not None:
                self.on_change()
        return [self._rows[id(h)] for h in hulls]

    def reset(self, hulls) -> None:
        """Take exactly these rows (a restored snapshot's), unless they are the first rows already."""
        if len(hulls) <= len(self.hulls) and all(a is b for a, b in zip(hulls, self.hulls)):
            return
        self.hulls, self._rows = [], {}
        self.rows(list(hulls))


def pack(hulls, device) -> HullArrays:
    """The device arrays of ``hulls`` in row order (one unused row when there are none: Warp needs
    no empty arrays then)."""
    spans, edge_spans, verts, planes, sizes, face_verts, edges = [], [], [], [], [], [], []
    nv = nf = ne = 0
    for h in hulls:
        v = np.asarray(h.vertices, dtype=np.float64)
        spans.append((nv, len(v), nf, len(h.faces)))
        edge_spans.append((ne, len(h.edges)))
        verts.append(v)
        for f in h.faces:
            p = v[list(f)]
            n = np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)  # Newell's normal: every vertex counts
            n /= np.linalg.norm(n)
            # the plane through the face's farthest vertex: every vertex on or inside (float64)
            planes.append((*n, float(np.max(v @ n))))
            m = len(f)
            keep = list(f) if m <= HULL_FACE_VERTICES else [f[(k * m) // HULL_FACE_VERTICES]
                                                            for k in range(HULL_FACE_VERTICES)]
            sizes.append(len(keep))
            face_verts.append(keep + [0] * (HULL_FACE_VERTICES - len(keep)))
        edges.extend(h.edges)
        nv, nf, ne = nv + len(v), nf + len(h.faces), ne + len(h.edges)
    if not hulls:
        spans, edge_spans, verts = [(0, 1, 0, 1)], [(0, 0)], [np.zeros((1, 3))]
        planes, sizes, face_verts, edges = [(0.0, 1.0, 0.0, 0.0)], [1], [[0] * HULL_FACE_VERTICES], [(0, 0)]
    if not edges:
        edges = [(0, 0)]
    out = HullArrays()
    out.span = wp.array(np.asarray(spans, dtype=np.int32), dtype=wp.vec4i, device=device)
    out.edge_span = wp.array(np.asarray(edge_spans, dtype=np.int32), dtype=wp.vec2i, device=device)
    out.vertex = wp.array(np.concatenate(verts).astype(np.float32), dtype=wp.vec3, device=device)
    out.face_plane = wp.array(np.asarray(planes, dtype=np.float32), dtype=wp.vec4, device=device)
    out.face_size = wp.array(np.asarray(sizes, dtype=np.int32), dtype=int, device=device)
    out.face_vertex = wp.array(np.asarray(face_verts, dtype=np.int32), dtype=hull_face8, device=device)
    out.edge = wp.array(np.asarray(edges, dtype=np.int32), dtype=wp.vec2i, device=device)
    return out
