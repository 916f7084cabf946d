"""The convex hulls and compounds of one world on the device (kernels/hulls.py's ``HullArrays``).

A world registers each distinct ``wb.ConvexHull`` and ``wb.Compound`` its bodies use, once, in the
order first used; a hull or compound body's ``shape_params[3]`` is its row (a compound's hull
children get hull rows of their own). Rows are never freed (a shape outlives its bodies, as a
Bullet shape does), so a row stays valid for snapshots taken before later shapes came. Registering
replaces the arrays: the owner re-captures its step (``on_change``).
"""

from __future__ import annotations

import weakref

import numpy as np
import warp as wp

from .kernels.hulls import HULL_FACE_VERTICES, HullArrays, hull_face8
from .errors import InvalidArgumentError
from .shapes import HULL, Compound, ConvexHull, TriangleMesh

TRIANGLE = 9  # a mesh's child (kernels/common.py's SHAPE_TRIANGLE): a flat hull of the triangle rows
MAX_TRIANGLE_ROWS = 1 << 24  # a triangle's row is a float32 shape parameter: exact up to 2^24


class HullLibrary:
    """The hulls and compounds of a world, in rows, and their packed device arrays (``arrays``)."""

    def __init__(self, device, on_change=None):
        self.device = device
        self.hulls: list[ConvexHull] = []  # row → hull
        self._rows: dict[int, int] = {}  # id(hull) → row
        self.compounds: list[Compound | TriangleMesh] = []  # row → compound or triangle mesh
        self._compound_rows: dict[int, int] = {}  # id(compound) → row
        self.on_change = on_change
        self._host = _host_arrays([])  # the packed rows on the host, appended to as hulls come
        self._triangles = _host_arrays([])  # the meshes' triangles as flat hulls, likewise
        self._children = _child_arrays([], {}, {})  # the compounds' children, likewise
        self._bvh = []  # per compound row: a mesh's wp.Mesh (kept alive: its id is in the arrays), else None
        self.arrays = _device_arrays(self._host, self._children, device)
        # per child (in HullArrays' child rows) its material: (friction, restitution), or -1s for the
        # body's; apart from HullArrays, which only the contact preparation reads it
        self.child_material = _material_array(self._children, device)
        self.triangle_arrays = _device_arrays(self._triangles, _child_arrays([], {}, {}), device)

    def compound_rows(self, compounds) -> list[int]:
        """The rows of ``compounds`` (Compound and TriangleMesh values), registering the new ones,
        their hull children and a mesh's triangles and BVH (one re-pack)."""
        new = []
        for c in compounds:
            if id(c) not in self._compound_rows:
                self._compound_rows[id(c)] = len(self.compounds)
                self.compounds.append(c)
                new.append(c)
        if new:
            hulls = [s for c in new if isinstance(c, Compound) for s, _, _ in c.local_children if s.type_id == HULL]
            rows = dict(zip(map(id, hulls), self.rows(hulls, repack=False)))
            total = len(self._triangles["span"]) + sum(len(c.triangles) for c in new if isinstance(c, TriangleMesh))
            if total > MAX_TRIANGLE_ROWS:  # (before anything changes)
                for c in new:
                    del self._compound_rows[id(c)]
                del self.compounds[len(self.compounds) - len(new):]
                raise InvalidArgumentError(f"a world holds at most {MAX_TRIANGLE_ROWS} mesh triangles (their rows are "
                                           f"float32 shape parameters), these meshes would make it {total}")
            first = {}  # id(mesh) → its first triangle row
            for c in new:
                if isinstance(c, TriangleMesh):
                    first[id(c)] = len(self._triangles["span"])
                    self._triangles = _append_triangles(self._triangles, c)
                    self._bvh.append(_bvh(c, self.device))
                else:
                    self._bvh.append(None)
            self._children = _child_arrays(new, rows, first, self._children if len(self.compounds) > len(new) else None)
            self.triangle_arrays = _device_arrays(self._triangles, _child_arrays([], {}, {}), self.device)
            self._repack(True)
        return [self._compound_rows[id(c)] for c in compounds]

    def _repack(self, changed):
        if changed:
            children = dict(self._children)
            children["compound_bvh"] = np.array([0 if m is None else m.id for m in self._bvh], dtype=np.uint64)
            self.arrays = _device_arrays(self._host, children, self.device)
            self.child_material = _material_array(children, self.device)
            if self.on_change is not None:
                self.on_change()

    def rows(self, hulls, repack=True) -> list[int]:
        """The rows of ``hulls`` (ConvexHull values), registering the new ones (one re-pack: the
        new rows are appended on the host, then the arrays made again, a copy of what is there;
        ``repack`` False leaves that to the caller)."""
        new = []
        for h in hulls:
            if id(h) not in self._rows:
                self._rows[id(h)] = len(self.hulls)
                self.hulls.append(h)
                new.append(h)
        if new:
            self._host = _host_arrays(new, self._host if len(self.hulls) > len(new) else None)
            self._repack(repack)
        return [self._rows[id(h)] for h in hulls]

    def reset(self, hulls, compounds=()) -> None:
        """Take exactly these rows (a restored snapshot's), unless they are the first rows already."""
        if len(hulls) <= len(self.hulls) and all(a is b for a, b in zip(hulls, self.hulls)) and \
                len(compounds) <= len(self.compounds) and all(a is b for a, b in zip(compounds, self.compounds)):
            return
        self.hulls, self._rows, self._host = [], {}, _host_arrays([])
        self.compounds, self._compound_rows, self._children = [], {}, _child_arrays([], {}, {})
        self._triangles, self._bvh = _host_arrays([]), []
        self.rows(list(hulls), repack=False)
        self.compound_rows(list(compounds))
        self._repack(True)


_ROWS = weakref.WeakKeyDictionary()  # hull → its rows (a hull is immutable; dropped with it)


def _rows_of(h):
    """(vertices (V, 3), planes (F, 4), contact polygon sizes (F,), their vertices (F, 8), edges
    (E, 2)) of one hull, as numpy arrays; kept while the hull lives (a world that registers hulls
    one at a time then repacks by concatenation, not by a Python loop over every face again)."""
    rows = _ROWS.get(h)
    if rows is None:
        rows = _ROWS[h] = _make_rows(h)
    return rows


def _make_rows(h):
    v = np.asarray(h.vertices, dtype=np.float64)
    # Newell's normal of every face at once (every vertex counts): the sum of v_k × v_k+1 around it
    here = np.concatenate([np.asarray(f) for f in h.faces])
    nxt = np.concatenate([np.roll(np.asarray(f), -1) for f in h.faces])
    starts = np.cumsum([0] + [len(f) for f in h.faces])[:-1]
    n = np.add.reduceat(np.cross(v[here], v[nxt]), starts, axis=0)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    # each plane through its face's farthest vertex: every vertex on or inside (float64)
    planes = np.concatenate([n, np.max(v @ n.T, axis=0)[:, None]], axis=1)
    sizes, face_verts = [], []
    for f in h.faces:
        m = len(f)
        keep = list(f) if m <= HULL_FACE_VERTICES else [f[(k * m) // HULL_FACE_VERTICES]
                                                        for k in range(HULL_FACE_VERTICES)]
        sizes.append(len(keep))
        face_verts.append(keep + [0] * (HULL_FACE_VERTICES - len(keep)))
    rows = (v, planes, np.asarray(sizes, dtype=np.int32), np.asarray(face_verts, dtype=np.int32),
            np.asarray(h.edges, dtype=np.int32).reshape(-1, 2))
    return rows


def pack(hulls, device) -> HullArrays:
    """The device arrays of ``hulls`` in row order, no compounds (one unused row when there are
    none: Warp needs no empty arrays then)."""
    return _device_arrays(_host_arrays(list(hulls)), _child_arrays([], {}, {}), device)


_CHILD_FIELDS = ("compound_span", "child_type", "child_params", "child_position", "child_rotation", "child_material")


def _child_arrays(compounds, hull_rows, triangle_rows, before=None):
    """{field: numpy array} of ``compounds``' children after those of ``before`` (same form), a hull
    child's params with its row from ``hull_rows`` (id(hull) → row), a triangle mesh's triangles
    (flat hulls about their centroids) from its first row in ``triangle_rows`` (id(mesh) → row)."""
    out = {k: [] if before is None else [before[k]] for k in _CHILD_FIELDS}
    n = 0 if before is None else len(before["child_type"])
    for c in compounds:
        if isinstance(c, TriangleMesh):
            centroid, half = _triangle_frames(c)
            m = len(centroid)
            out["compound_span"].append(np.array([[n, m]]))
            out["child_type"].append(np.full(m, TRIANGLE))
            out["child_params"].append(np.c_[half, triangle_rows[id(c)] + np.arange(m)])
            out["child_position"].append(centroid)
            out["child_rotation"].append(np.tile([0.0, 0.0, 0.0, 1.0], (m, 1)))
            out["child_material"].append(np.full((m, 2), -1.0))  # the mesh body's own
            n += m
            continue
        out["compound_span"].append(np.array([[n, len(c.local_children)]]))
        for (s, p, q), mat in zip(c.local_children, c.materials):
            out["child_material"].append(np.array([[-1.0, -1.0] if mat is None else [mat.friction, mat.restitution]]))
            params = s.params()
            if s.type_id == HULL:
                params[3] = hull_rows[id(s)]
            out["child_type"].append(np.array([s.type_id]))
            out["child_params"].append(params[None, :])
            out["child_position"].append(np.asarray(p)[None, :])
            out["child_rotation"].append(np.asarray(q)[None, :])
        n += len(c.local_children)
    shapes = {"compound_span": (0, 2), "child_type": (0,), "child_params": (0, 4), "child_position": (0, 3),
              "child_rotation": (0, 4), "child_material": (0, 2)}
    return {k: np.concatenate(out[k]) if out[k] else np.zeros(shapes[k]) for k in _CHILD_FIELDS}


_FIELDS = ("span", "edge_span", "vertex", "face_plane", "face_size", "face_vertex", "edge")


def _host_arrays(hulls, before=None):
    """{field: numpy array} of ``hulls``' rows, after the rows of ``before`` (same form) if given."""
    out = {k: [] for k in _FIELDS}
    nv = nf = ne = 0
    if before is not None:
        nv, nf, ne = len(before["vertex"]), len(before["face_plane"]), len(before["edge"])
        for k in _FIELDS:
            out[k].append(before[k])
    for h in hulls:
        v, planes, sizes, face_verts, edges = _rows_of(h)
        out["span"].append(np.array([[nv, len(v), nf, len(planes)]]))
        out["edge_span"].append(np.array([[ne, len(edges)]]))
        for k, x in zip(_FIELDS[2:], (v, planes, sizes, face_verts, edges)):
            out[k].append(x)
        nv, nf, ne = nv + len(v), nf + len(planes), ne + len(edges)
    shapes = {"span": (0, 4), "edge_span": (0, 2), "vertex": (0, 3), "face_plane": (0, 4), "face_size": (0,),
              "face_vertex": (0, HULL_FACE_VERTICES), "edge": (0, 2)}
    return {k: np.concatenate(out[k]) if out[k] else np.zeros(shapes[k]) for k in _FIELDS}


def _triangle_frames(mesh):
    """(centroids (m, 3), half extents of each triangle's box about its centroid (m, 3)) [m]."""
    tri = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.triangles)]
    centroid = tri.mean(axis=1)
    floor = 1e-6 * float(np.max(mesh.half_extents))  # a triangle's box keeps a thickness
    return centroid, np.maximum(np.max(np.abs(tri - centroid[:, None, :]), axis=1), floor)


def _append_triangles(host, mesh):
    """``host`` (_host_arrays' form) with the mesh's triangles appended, each a hull of 3 vertices
    about its centroid, 2 faces (front and back: either side touches) and 3 edges."""
    tri = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.triangles)]
    local = tri - tri.mean(axis=1)[:, None, :]
    n = np.cross(local[:, 1] - local[:, 0], local[:, 2] - local[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    m = len(tri)
    nv, nf, ne = len(host["vertex"]), len(host["face_plane"]), len(host["edge"])
    k = np.arange(m)
    face_vertex = np.zeros((m, 2, HULL_FACE_VERTICES), np.int32)
    face_vertex[:, 0, :3] = (0, 1, 2)
    face_vertex[:, 1, :3] = (0, 2, 1)
    rows = {"span": np.c_[nv + 3 * k, np.full(m, 3), nf + 2 * k, np.full(m, 2)],
            "edge_span": np.c_[ne + 3 * k, np.full(m, 3)],
            "vertex": local.reshape(-1, 3),
            "face_plane": np.stack([np.c_[n, np.zeros(m)], np.c_[-n, np.zeros(m)]], axis=1).reshape(-1, 4),
            "face_size": np.full(2 * m, 3),
            "face_vertex": face_vertex.reshape(-1, HULL_FACE_VERTICES),
            "edge": np.tile(np.array([[0, 1], [1, 2], [0, 2]]), (m, 1))}
    return {key: np.concatenate([host[key], rows[key].astype(host[key].dtype) if len(host[key]) else rows[key]])
            for key in _FIELDS}


def _bvh(mesh, device):
    """The wp.Mesh of a triangle mesh (its vertices in the body's frame): the BVH its pairs and rays query."""
    points = wp.array(np.asarray(mesh.vertices, dtype=np.float32), dtype=wp.vec3, device=device)
    indices = wp.array(np.asarray(mesh.triangles, dtype=np.int32).reshape(-1), dtype=int, device=device)
    return wp.Mesh(points=points, indices=indices)


def _material_array(children, device):
    m = children["child_material"]
    return wp.array((m if len(m) else np.full((1, 2), -1.0)).astype(np.float32), dtype=wp.vec2, device=device)


def _device_arrays(host, children, device) -> HullArrays:
    h = dict(host)
    c = dict(children)
    if len(c["child_type"]) == 0:  # likewise
        c.update(compound_span=np.array([(0, 1)]), child_type=np.array([0]), child_params=np.ones((1, 4)),
                 child_position=np.zeros((1, 3)), child_rotation=np.array([(0.0, 0.0, 0.0, 1.0)]))
    bvh = c.get("compound_bvh")
    if bvh is None or len(bvh) == 0:
        bvh = np.zeros(1, np.uint64)
    if len(h["span"]) == 0:  # Warp wants no empty arrays here: one unused row
        h.update(span=np.array([(0, 1, 0, 1)]), edge_span=np.array([(0, 0)]), vertex=np.zeros((1, 3)),
                 face_plane=np.array([(0.0, 1.0, 0.0, 0.0)]), face_size=np.array([1]),
                 face_vertex=np.zeros((1, HULL_FACE_VERTICES)))
    if len(h["edge"]) == 0:
        h["edge"] = np.zeros((1, 2))
    out = HullArrays()
    out.span = wp.array(h["span"].astype(np.int32), dtype=wp.vec4i, device=device)
    out.edge_span = wp.array(h["edge_span"].astype(np.int32), dtype=wp.vec2i, device=device)
    out.vertex = wp.array(h["vertex"].astype(np.float32), dtype=wp.vec3, device=device)
    out.face_plane = wp.array(h["face_plane"].astype(np.float32), dtype=wp.vec4, device=device)
    out.face_size = wp.array(h["face_size"].astype(np.int32), dtype=int, device=device)
    out.face_vertex = wp.array(h["face_vertex"].astype(np.int32), dtype=hull_face8, device=device)
    out.edge = wp.array(h["edge"].astype(np.int32), dtype=wp.vec2i, device=device)
    out.compound_span = wp.array(c["compound_span"].astype(np.int32), dtype=wp.vec2i, device=device)
    out.child_type = wp.array(c["child_type"].astype(np.int32), dtype=int, device=device)
    out.child_params = wp.array(c["child_params"].astype(np.float32), dtype=wp.vec4, device=device)
    out.child_position = wp.array(c["child_position"].astype(np.float32), dtype=wp.vec3, device=device)
    out.child_rotation = wp.array(c["child_rotation"].astype(np.float32), dtype=wp.quat, device=device)
    out.compound_bvh = wp.array(np.asarray(bvh, dtype=np.uint64), dtype=wp.uint64, device=device)
    return out
