"""Images of a world: a Warp-kernel rasterizer (kernels/render.py), PNG and GIF output.

``render(world, camera)`` draws every body as a solid in its color, shaded by one directional light
(Lambert + ambient), with a depth buffer, over a neutral background; then the debug lines of
``debug_mode`` (warpbody/debug_draw.py; by default the world's, ``world.set_debug_mode``)
depth-tested on top. It uses ``wb.Camera``'s projection
exactly (pixel centres at +0.5, y down), so the body drawn at pixel (x, y) is the one the picking
ray ``camera.picking_ray(x + 0.5, y + 0.5)`` hits first (up to the tessellation: curved shapes
are drawn as the polyhedra below, whose vertices lie on the surface; their shading is exact, see
Shading). Bodies are drawn at their current pose (``body.position``), as ray tests see them;
``interpolated=True`` draws them at ``body.interpolated_position`` / ``interpolated_rotation``
instead, as the Bullet book's motion states do in a real-time loop (debug lines keep the current
pose, as Bullet's debugDrawWorld).

Per frame: count each body's vertices and triangles → scan → transform the unit mesh of its shape
into camera space (one thread per body) → rasterize (one thread per triangle, back faces culled,
triangles crossing the near plane clipped, each covered pixel ``atomic_min``-ed into a packed
depth + triangle key) → resolve (one thread per row: color and body id) → lines.

Shading: boxes and planes flat, one color per triangle (computed by ``rasterize``). Spheres,
capsules and cylinders (``smooth_shading=True``, the default) are shaded in ``resolve`` with the
exact outward normal where the pixel centre's ray enters the true shape, the normal
``world.ray_cast_batch`` reports for the picking ray: smooth curved surfaces (no facets) and flat
cylinder caps with a sharp rim. It costs about 20 ns per pixel of a curved body on one CPU core
(a sphere filling a fifth of a 640 × 480 frame: +1.5 ms) and next to nothing on other pixels.
Where the ray misses the shape (float rounding at a silhouette) or the eye is inside it, the pixel
keeps its triangle's flat color; ``smooth_shading=False`` gives that everywhere (the faceted look).

Tessellation (unit meshes built once per device): box 8 vertices / 12 triangles; sphere 20 slices ×
10 stacks (360 triangles); capsule the same sphere split at its equator with a band between the
caps (400); cylinder 20 sides (80); plane a quad of half size ``camera.far`` around the eye's foot
on the plane (2), cut by the far plane.

Debug lines (kernels/render.py ``draw_lines``) are ``line_width`` pixels wide (default 1), drawn
in list order on the CPU (so where lines overlap the later one shows: a body's wireframe over its
AABB); on CUDA overlapping lines may land in any order. Depth test: a line pixel is drawn unless
the surface there is nearer than the line by more than ``line_depth_bias`` (relative, default
1e-3), the surface's depth being taken where its plane meets the line's own sub-pixel ray (a line
on a face's edge is never hidden by that face, even seen at a grazing angle); ``lines_on_top``
skips the test. With ``line_outline`` (default), a line drawn over a surface (or background) of
nearly its own color gets a 1 px black ring (white for a dark line), so that Bullet's colors stay
and the line stays readable: a red AABB on a red box.

Never a silent blank frame: invalid camera, size or parameters raise ``InvalidArgumentError``; a
frame where nothing was drawn, or an eye inside a body's shape, warns (``WarpbodyWarning``). Each
cause warns once per world while it lasts (the renderer remembers it; a frame without the cause
re-arms it): 30 frames of an empty sky warn once, and again only after something was drawn or the
world's body count changed; an eye inside a body warns once for that body (slot and generation).
A body that contains the eye but is leaving it (faster than its linear sleeping threshold and
moving away, (x - eye)·v >= 0: a box just shot from the eye by ``world.shoot_box``) does not warn.

Buffers (B = body capacity, V / T = vertex / triangle capacity, grown to fit; W × H pixels):

===================  ======  ======  ============================================================
buffer               shape   dtype   meaning
===================  ======  ======  ============================================================
body_vertex_count    (B,)    int32   vertices of each body's mesh (0 for a free slot)
body_vertex_scan     (B,)    int32   inclusive scan: body i owns vertices [scan - count, scan)
body_triangle_count  (B,)    int32   triangles of each body's mesh
body_triangle_scan   (B,)    int32   inclusive scan of it
vertices             (V,)    vec3    m, camera space (·right, ·up, ·forward) of the eye
triangles            (T,)    vec3i   vertex indices, counter-clockwise seen from outside
triangle_body        (T,)    int32   body slot of each triangle
triangle_color       (T,)    uint32  RGBA8 flat-shaded color (written for front faces); alpha 0:
                                     a smooth body's, whose pixels resolve shades per pixel
body_smooth          (B,)    int32   1: resolve shades the body's pixels smooth (curved, eye outside)
body_eye, body_axis  (B,)    vec3    camera space: the eye relative to a smooth body's centre, its y
                                     axis
keys                 (W·H,)  uint64  depth (32 bits, linear in [near, far]) << 32 | triangle;
                                     all ones = empty
image                (W·H,)  uint32  RGBA8, row-major from the top-left pixel
ids                  (W·H,)  int32   body slot drawn at each pixel, -1 for the background
covered, line_pixels (1,)    int32   pixels covered by triangles / written by lines this frame
inside_count         (1,)    int32   bodies whose shape contains the eye; first_inside the lowest
===================  ======  ======  ============================================================
"""

from __future__ import annotations

import inspect
import math
import os
import warnings
from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from . import debug_draw
from . import validation as _v
from .camera import Camera
from .errors import InvalidArgumentError, WarpbodyWarning
from .kernels import render as k
from .launch import grid_threads, last_value
from . import quat as _quat
from .shapes import BOX, CAPSULE, COMPOUND, CONE, CYLINDER, HULL, MESH, PLANE, SPHERE, TriangleMesh

if TYPE_CHECKING:
    from .world import World

DEFAULT_BACKGROUND = (0.62, 0.64, 0.68)
DEFAULT_LIGHT_DIRECTION = (0.35, 1.0, 0.55)  # towards the light, world space
DEFAULT_AMBIENT = 0.3
DEFAULT_LINE_WIDTH = 1  # px
DEFAULT_LINE_DEPTH_BIAS = 1.0e-3  # relative: a line this much behind the surface still shows
MAX_LINE_WIDTH = 32  # px
SPHERE_SLICES, SPHERE_STACKS = 20, 10
CYLINDER_SLICES = 20
_SHAPE_NAMES = {BOX: "Box", SPHERE: "Sphere", CAPSULE: "Capsule", CYLINDER: "Cylinder", CONE: "Cone",
                HULL: "ConvexHull", PLANE: "Plane", COMPOUND: "Compound", MESH: "TriangleMesh"}


# ---------------------------------------------------------------------------------------------
# unit meshes (host, once)
def _rings_mesh(rings, slices):
    """Vertices and triangles of stacked rings; ``rings`` is a list of (y, radius, cap) in unit
    terms, cap = +1/-1 for a capsule's hemisphere offset, first and last of radius 0 = poles."""
    a, b, index = [], [], []
    for y, r, cap in rings:
        if r == 0.0:
            index.append([len(a)])
            a.append((0.0, y, 0.0))
            b.append((0.0, cap, 0.0))
        else:
            row = []
            for s in range(slices):
                phi = 2.0 * math.pi * s / slices
                row.append(len(a))
                a.append((r * math.cos(phi), y, r * math.sin(phi)))
                b.append((0.0, cap, 0.0))
            index.append(row)
    tris = []
    for lo, hi in zip(index[:-1], index[1:]):
        for s in range(slices):
            s1 = (s + 1) % slices
            if len(lo) == 1:
                tris.append((lo[0], hi[s], hi[s1]))
            elif len(hi) == 1:
                tris.append((lo[s], lo[s1], hi[0]))
            else:
                tris.append((lo[s], lo[s1], hi[s1]))
                tris.append((lo[s], hi[s1], hi[s]))
    return np.array(a), np.array(b), np.array(tris)


def _outward(a, b, tris, scale, h):
    """Flip triangles so that they wind counter-clockwise seen from outside (convex, centred)."""
    v = a * scale + b * h
    p0, p1, p2 = v[tris[:, 0]], v[tris[:, 1]], v[tris[:, 2]]
    n = np.cross(p1 - p0, p2 - p0)
    flip = np.einsum("ij,ij->i", n, (p0 + p1 + p2) / 3.0) < 0
    tris = tris.copy()
    tris[flip] = tris[flip][:, [0, 2, 1]]
    return tris


def unit_meshes():
    """{shape type: (a, b, triangles)}: vertex = a ⊙ scale + b · half_height (kernels/render.py)."""
    meshes = {}
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
    box_tris = []
    for axis in range(3):
        for side in (-1, 1):
            face = [i for i, c in enumerate(corners) if c[axis] == side]
            u, w = [d for d in range(3) if d != axis]
            face.sort(key=lambda i: math.atan2(corners[i][w], corners[i][u]))
            box_tris += [(face[0], face[1], face[2]), (face[0], face[2], face[3])]
    box_tris = np.array(box_tris)
    meshes[BOX] = (corners, np.zeros_like(corners), _outward(corners, 0 * corners, box_tris, 1.0, 0.0))
    lat = [math.pi / 2 - math.pi * i / SPHERE_STACKS for i in range(SPHERE_STACKS + 1)]
    sphere = [(math.sin(t), max(math.cos(t), 0.0) if 0 < i < SPHERE_STACKS else 0.0, 0.0)
              for i, t in enumerate(lat)]
    a, b, t = _rings_mesh(sphere, SPHERE_SLICES)
    meshes[SPHERE] = (a, b, _outward(a, b, t, 1.0, 0.0))
    half = SPHERE_STACKS // 2
    capsule = [(y, r, 1.0) for y, r, _ in sphere[: half + 1]] + [(y, r, -1.0) for y, r, _ in sphere[half:]]
    a, b, t = _rings_mesh(capsule, SPHERE_SLICES)
    meshes[CAPSULE] = (a, b, _outward(a, b, t, 1.0, 1.0))
    a, b, t = _rings_mesh([(1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (-1.0, 1.0, 0.0), (-1.0, 0.0, 0.0)], CYLINDER_SLICES)
    meshes[CYLINDER] = (a, b, _outward(a, b, t, 1.0, 0.0))
    # the cone about its centroid: apex at 1.5 half heights, base at -0.5 (warpbody/shapes.py)
    a, b, t = _rings_mesh([(1.5, 0.0, 0.0), (-0.5, 1.0, 0.0), (-0.5, 0.0, 0.0)], CYLINDER_SLICES)
    meshes[CONE] = (a, b, _outward(a, b, t, 1.0, 0.0))
    quad = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    meshes[PLANE] = (quad, np.zeros_like(quad), np.array([(0, 1, 2), (0, 2, 3)]))
    return meshes


def hull_mesh(hull):
    """(a, b, triangles) of a hull: its vertices (scale 1) and its faces as fans, counter-clockwise
    seen from outside as the faces are."""
    tris = [(f[0], f[k], f[k + 1]) for f in hull.faces for k in range(1, len(f) - 1)]
    v = np.asarray(hull.vertices, dtype=np.float64)
    return v, np.zeros_like(v), np.array(tris)


def compound_mesh(compound, units):
    """(a, b, triangles) of a compound: each child's mesh (``units``: unit_meshes()) at its size and
    pose in the body's frame (scale 1), one after another; of a triangle mesh, its triangles both
    ways round (either side shows)."""
    if isinstance(compound, TriangleMesh):
        v = np.asarray(compound.vertices, dtype=np.float64)
        t = np.asarray(compound.triangles)
        return v, np.zeros_like(v), np.concatenate([t, t[:, [0, 2, 1]]])
    va, tris, nv = [], [], 0
    for s, pos, rot in compound.local_children:
        if s.type_id == HULL:
            a, _, t = hull_mesh(s)
        else:
            ua, ub, t = units[s.type_id]
            p = s.params()
            scale = {BOX: p[:3], CYLINDER: (p[0], p[1], p[0]), CONE: (p[0], p[1], p[0])}.get(s.type_id, (p[0],) * 3)
            a = ua * np.asarray(scale) + ub * p[1]
        va.append(_quat.rotate(rot, a) + pos)
        tris.append(np.asarray(t) + nv)
        nv += len(a)
    v = np.concatenate(va)
    return v, np.zeros_like(v), np.concatenate(tris)


class _MeshLibrary:
    """The unit meshes in shape-type order (a hull's slot empty), then each hull's own from
    kernels/render.py's HULL_MESHES on, in the world's hull rows, then each compound's
    (``compound_meshes`` on)."""

    def __init__(self, device, hulls=(), compounds=()):
        meshes = unit_meshes()
        meshes[HULL] = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
        assert sorted(meshes) == list(range(int(k.HULL_MESHES)))
        units = dict(meshes)
        for row, h in enumerate(hulls):
            meshes[int(k.HULL_MESHES) + row] = hull_mesh(h)
        self.compound_meshes = int(k.HULL_MESHES) + len(hulls)
        for row, c in enumerate(compounds):
            meshes[self.compound_meshes + row] = compound_mesh(c, units)
        self.hulls = tuple(hulls)
        self.compounds = tuple(compounds)
        types = sorted(meshes)
        va, vb, tris, vstart, vcount, tstart, tcount = [], [], [], [], [], [], []
        nv = nt = 0
        for t in types:
            a, b, f = meshes[t]
            vstart.append(nv)
            vcount.append(len(a))
            tstart.append(nt)
            tcount.append(len(f))
            va.append(a)
            vb.append(b)
            tris.append(f + nv)  # the kernel subtracts the mesh's vertex start again
            nv += len(a)
            nt += len(f)

        def arr(x, dtype):
            return wp.array(np.asarray(x), dtype=dtype, device=device)

        self.vertex_start, self.vertex_count = arr(vstart, int), arr(vcount, int)
        self.triangle_start, self.triangle_count = arr(tstart, int), arr(tcount, int)
        self.a = arr(np.concatenate(va).astype(np.float32), wp.vec3)
        self.b = arr(np.concatenate(vb).astype(np.float32), wp.vec3)
        self.triangles = arr(np.concatenate(tris).astype(np.int32), wp.vec3i)


_LIBRARIES = {}


def _library(device, hulls, compounds):
    """The unit meshes (kept per device) or, with hulls or compounds, a library with theirs (kept
    per world by its Renderer)."""
    if hulls or compounds:
        return _MeshLibrary(device, hulls, compounds)
    lib = _LIBRARIES.get(device.alias)
    if lib is None:
        lib = _LIBRARIES[device.alias] = _MeshLibrary(device)
    return lib


# ---------------------------------------------------------------------------------------------
class Renderer:
    """The per-world render buffers (module table); ``render()`` keeps one on each world."""

    def __init__(self, device):
        self.device = device
        self.body_capacity = self.vertex_capacity = self.triangle_capacity = 0
        self.size = None
        d = device
        self.covered = wp.zeros(1, dtype=int, device=d)
        self.line_pixels = wp.zeros(1, dtype=int, device=d)
        self.inside_count = wp.zeros(1, dtype=int, device=d)
        self.first_inside = wp.zeros(1, dtype=int, device=d)
        self.warned = set()  # the causes warned about that lasted until the last frame (render())
        self.library = None  # the meshes: the unit ones and the world's hulls'(rebuilt as hulls come)

    def _ensure(self, bodies, width, height):
        d = self.device
        if bodies != self.body_capacity:
            for name in ("body_vertex_count", "body_vertex_scan", "body_triangle_count", "body_triangle_scan",
                         "body_smooth"):
                setattr(self, name, wp.zeros(bodies, dtype=int, device=d))
            self.body_eye = wp.zeros(bodies, dtype=wp.vec3, device=d)
            self.body_axis = wp.zeros(bodies, dtype=wp.vec3, device=d)
            self.body_capacity = bodies
        if self.size != (width, height):
            n = width * height
            self.keys = wp.zeros(n, dtype=wp.uint64, device=d)
            self.image = wp.zeros(n, dtype=wp.uint32, device=d)
            self.ids = wp.zeros(n, dtype=int, device=d)
            self.size = (width, height)

    def _ensure_geometry(self, nv, nt):
        d = self.device
        if nv > self.vertex_capacity:
            self.vertex_capacity = _grown(self.vertex_capacity, nv)
            self.vertices = wp.zeros(self.vertex_capacity, dtype=wp.vec3, device=d)
        if nt > self.triangle_capacity:
            self.triangle_capacity = _grown(self.triangle_capacity, nt)
            self.triangles = wp.zeros(self.triangle_capacity, dtype=wp.vec3i, device=d)
            self.triangle_body = wp.zeros(self.triangle_capacity, dtype=int, device=d)
            self.triangle_color = wp.zeros(self.triangle_capacity, dtype=wp.uint32, device=d)

    def render(self, world: World, cam: Camera, debug_mode: int, background: np.ndarray, light: np.ndarray,
               ambient: float, lines: LineStyle, interpolated: bool = False, smooth: bool = True,
               world_index: int = -1) -> None:
        d, bodies = self.device, _InterpolatedPoses(world.bodies_storage) if interpolated else world.bodies_storage
        W, H = cam.width, cam.height
        B = bodies.capacity
        self._ensure(B, W, H)
        hulls, compounds = world.bodies_storage.hulls.hulls, world.bodies_storage.hulls.compounds
        if self.library is None or self.library.hulls != tuple(hulls) or self.library.compounds != tuple(compounds):
            self.library = _library(d, hulls, compounds)
        lib = self.library
        eye = wp.vec3(*cam.position.astype(np.float32))
        right, up, fwd = (wp.vec3(*v.astype(np.float32)) for v in cam.basis)
        tx, ty = cam.tan_half_fov
        threads = grid_threads(d, B)
        wp.launch(k.count_geometry, dim=threads,
                  inputs=[threads, lib.vertex_count, lib.triangle_count, lib.compound_meshes, world_index,
                          bodies.shape_type, bodies.shape_params, world.bodies_storage.world],
                  outputs=[self.body_vertex_count, self.body_triangle_count], device=d)
        wp.utils.array_scan(self.body_vertex_count, self.body_vertex_scan, inclusive=True)
        wp.utils.array_scan(self.body_triangle_count, self.body_triangle_scan, inclusive=True)
        nv, nt = last_value(self.body_vertex_scan), last_value(self.body_triangle_scan)
        self._ensure_geometry(max(nv, 1), max(nt, 1))
        self.keys.fill_(wp.uint64(0xFFFFFFFFFFFFFFFF))
        for a in (self.covered, self.line_pixels, self.inside_count):
            a.zero_()
        self.first_inside.fill_(B)
        wp.launch(k.eye_inside, dim=threads,
                  inputs=[threads, eye, world_index, bodies.position, bodies.rotation, bodies.shape_type,
                          bodies.shape_params, world.bodies_storage.hulls.arrays, bodies.linear_velocity,
                          bodies.sleep_threshold, world.bodies_storage.world],
                  outputs=[self.inside_count, self.first_inside], device=d)
        light_cam = wp.vec3(*(float(np.dot(light, v)) for v in cam.basis))
        if nt:
            wp.launch(k.transform_vertices, dim=threads,
                      inputs=[threads, eye, right, up, fwd, float(cam.far), lib.vertex_start, lib.triangle_start,
                              lib.a, lib.b, lib.triangles, lib.compound_meshes,
                              bodies.position, bodies.rotation, bodies.shape_type, bodies.shape_params,
                              self.body_vertex_scan, self.body_vertex_count, self.body_triangle_scan,
                              self.body_triangle_count, int(smooth)],
                      outputs=[self.vertices, self.triangles, self.triangle_body, self.body_smooth, self.body_eye,
                               self.body_axis], device=d)
            wp.launch(k.rasterize, dim=nt,
                      inputs=[W, H, tx, ty, float(cam.near), float(cam.far), light_cam, float(ambient),
                              self.vertices, self.triangles, self.triangle_body, self.body_smooth, bodies.color],
                      outputs=[self.keys, self.triangle_color], device=d)
        bg = _pack(background)
        wp.launch(k.resolve, dim=H,
                  inputs=[W, H, tx, ty, light_cam, float(ambient), wp.uint32(bg), self.keys, self.triangle_color,
                          self.triangle_body, self.body_eye, self.body_axis, bodies.shape_type, bodies.shape_params,
                          bodies.color],
                  outputs=[self.image, self.ids, self.covered], device=d)
        if debug_mode:
            buf = world.viz.line_buffers
            n = sum(buf.generate(world, debug_mode, world_index))
            # the outlines first, so that no line's ring covers another line
            for outline_pass in ((1, 0) if lines.outline else (0,)) if n else ():
                wp.launch(k.draw_lines, dim=n,
                          inputs=[W, H, tx, ty, float(cam.near), float(cam.far), eye, right, up, fwd,
                                  buf.line_start, buf.line_end, buf.line_color, self.keys, self.vertices,
                                  self.triangles, self.triangle_color, wp.uint32(bg), lines.width,
                                  lines.depth_bias, int(lines.on_top), outline_pass],
                          outputs=[self.image, self.line_pixels], device=d)

    def warnings(self, world: World, cam: Camera) -> list[str]:
        """The frame's warnings not given yet: each cause once while it lasts (see the module
        docstring). Call after ``render``."""
        causes = {}
        if int(self.inside_count.numpy()[0]):
            slot = int(self.first_inside.numpy()[0])
            st = world.bodies_storage
            shape = _SHAPE_NAMES.get(int(st.shape_type.numpy()[slot]), "?")
            causes[("inside", slot, int(st.generation[slot]))] = (
                f"the camera eye {cam.position.tolist()} is inside body slot {slot} ({shape}): its faces are "
                "culled from inside, so the image shows what lies beyond it (warned once while it lasts)")
        if int(self.covered.numpy()[0]) == 0 and int(self.line_pixels.numpy()[0]) == 0:
            causes[("empty", world.body_count)] = (
                f"nothing in view: no body (of {world.body_count}) or debug line falls inside {cam!r}; the frame "
                "is only background (warned once until something is drawn or a body is added or removed)")
        new = [text for cause, text in causes.items() if cause not in self.warned]
        self.warned = set(causes)
        return new


class _InterpolatedPoses:
    """The body storage seen at its interpolated poses (``render(..., interpolated=True)``)."""

    __slots__ = ("_storage",)

    def __init__(self, storage):
        self._storage = storage

    position = property(lambda s: s._storage.interp_position)
    rotation = property(lambda s: s._storage.interp_rotation)

    def __getattr__(self, name):
        return getattr(self._storage, name)


class LineStyle:
    """How ``render`` draws debug lines (validated render options; see the module docstring)."""

    __slots__ = ("width", "depth_bias", "on_top", "outline")

    def __init__(self, width=DEFAULT_LINE_WIDTH, depth_bias=DEFAULT_LINE_DEPTH_BIAS, on_top=False, outline=True):
        self.width = _v.integer(width, "line_width", lo=1, hi=MAX_LINE_WIDTH)
        self.depth_bias = _v.non_negative(depth_bias, "line_depth_bias")
        if not isinstance(on_top, (bool, np.bool_)):
            raise InvalidArgumentError(f"lines_on_top must be a bool, got {on_top!r}")
        if not isinstance(outline, (bool, np.bool_)):
            raise InvalidArgumentError(f"line_outline must be a bool, got {outline!r}")
        self.on_top, self.outline = bool(on_top), bool(outline)


def _grown(cap, need):
    cap = max(cap, 1024)
    while cap < need:
        cap *= 2
    return cap


def _pack(rgb):
    c = np.clip(np.round(np.asarray(rgb, dtype=np.float64) * 255.0), 0, 255).astype(np.uint32)
    return int(c[0] | (c[1] << 8) | (c[2] << 16) | (255 << 24))


def _rgb(value, name):
    c = _v.vec3(value, name)
    if np.any((c < 0) | (c > 1)):
        raise InvalidArgumentError(f"{name} must be RGB in [0, 1], got {c.tolist()}")
    return c


def _camera(camera, width, height):
    if not isinstance(camera, Camera):
        raise InvalidArgumentError(f"camera must be a wb.Camera, got {camera!r}")
    if width is None and height is None:
        return camera
    return Camera(camera.position, camera.target, camera.up, camera.fov_y, camera.near, camera.far,
                  camera.width if width is None else width, camera.height if height is None else height)


def _options(world, camera, debug_mode, width, height, background, light_direction, ambient, return_ids, line_width,
             line_depth_bias, lines_on_top, line_outline, interpolated, smooth_shading, world_index=None):
    """``render``'s arguments, every one checked before anything is drawn or allocated: (camera,
    mode, LineStyle, background, unit light direction, ambient, return_ids, interpolated,
    smooth_shading, world index (-1: every body))."""
    from .world import World

    if not isinstance(world, World):
        raise InvalidArgumentError(f"render: world must be a wb.World, got {world!r:.60}")
    cam = _camera(camera, width, height)
    mode = debug_draw.get_debug_mode(world) if debug_mode is None else debug_draw.check_mode(debug_mode)
    style = LineStyle(line_width, line_depth_bias, lines_on_top, line_outline)
    bg = _rgb(background, "background")
    light = _v.vec3(light_direction, "light_direction")
    ln = float(np.linalg.norm(light))
    if ln < 1e-12:
        raise InvalidArgumentError("light_direction must be non-zero")
    amb = _v.scalar(ambient, "ambient")
    if not 0.0 <= amb <= 1.0:
        raise InvalidArgumentError(f"ambient must be in [0, 1], got {amb}")
    flags = [_v.flag(v, name) for v, name in ((return_ids, "return_ids"), (interpolated, "interpolated"),
                                               (smooth_shading, "smooth_shading"))]
    index = debug_draw.world_index_or_all(world, world_index)
    return (cam, mode, style, bg, light / ln, amb, *flags, index)


def render(world, camera, debug_mode=None, width=None, height=None, background=DEFAULT_BACKGROUND,
           light_direction=DEFAULT_LIGHT_DIRECTION, ambient=DEFAULT_AMBIENT, return_ids=False,
           line_width=DEFAULT_LINE_WIDTH, line_depth_bias=DEFAULT_LINE_DEPTH_BIAS, lines_on_top=False,
           line_outline=True, interpolated=False, smooth_shading=True, world_index=None):
    """An H × W × 4 uint8 RGBA image (numpy) of ``world`` seen by ``camera``.

    Args:
        debug_mode: ``wb.DBG_*`` flags whose lines are drawn on top; None (default): the world's
            debug mode (``world.set_debug_mode``); 0: no lines.
        width, height: [px] override the camera's size (same pose and vertical fov).
        background: RGB in [0, 1] where nothing is drawn.
        light_direction: world direction towards the light; a surface of normal n gets
            color · (ambient + (1 - ambient) · max(n · l, 0)).
        return_ids: also return an H × W int32 image of the body slot drawn at each pixel (-1:
            background; ``world.handle(slot)`` gives the body).
        line_width: [px] debug line width, 1 to 32.
        line_depth_bias: relative depth by which a line may lie behind the surface and still be
            drawn (>= 0).
        lines_on_top: draw debug lines over everything (no depth test).
        line_outline: ring a line in black (white for a dark line) where the surface under it has
            nearly its color.
        interpolated: draw the bodies at their interpolated poses (``body.interpolated_position``,
            blended by the leftover time of ``world.step``) instead of the simulated ones.
        smooth_shading: shade spheres, capsules and cylinder sides with the exact surface normal
            at each pixel (default); False: one flat shade per triangle of the tessellation.
        world_index: in a ``World(worlds=n)``, draw world k's bodies, contacts, constraints and the
            shared bodies only, debug lines too (None: every world's).
    """
    cam, mode, style, bg, light, amb, return_ids, interpolated, smooth_shading, index = _options(
        world, camera, debug_mode, width, height, background, light_direction, ambient, return_ids, line_width,
        line_depth_bias, lines_on_top, line_outline, interpolated, smooth_shading, world_index)
    renderer = world.viz.renderer
    if renderer is None:
        renderer = world.viz.renderer = Renderer(world.device)
    renderer.render(world, cam, int(mode), bg, light, amb, style, interpolated, smooth_shading, index)
    W, H = cam.width, cam.height
    image = renderer.image.numpy().view(np.uint8).reshape(H, W, 4).copy()
    for text in renderer.warnings(world, cam):
        warnings.warn(text, WarpbodyWarning, stacklevel=2)
    if return_ids:
        return image, renderer.ids.numpy().reshape(H, W).copy()
    return image


def render_worlds(world, camera, worlds=None, columns=None, **render_kwargs):
    """One image of several worlds of a ``World(worlds=n)`` side by side: world ``worlds[k]`` (default
    all, at most 256) drawn by ``render(..., world_index=worlds[k], debug_mode=0)`` into tile k,
    row by row, ``columns`` tiles a row (default: the ceiling of the square root); each tile is the
    camera's size. Tiles past the last world are the background."""
    from .world import World

    if not isinstance(world, World):
        raise InvalidArgumentError(f"render_worlds: world must be a wb.World, got {world!r:.60}")
    chosen = np.arange(min(world.num_worlds, 256)) if worlds is None else np.asarray(worlds)
    if chosen.dtype == bool or chosen.dtype.kind not in "iu" or chosen.ndim != 1 or not 1 <= len(chosen) <= 256:
        raise InvalidArgumentError(f"worlds must be 1 to 256 world indices, got {worlds!r:.60}")
    for index in chosen.tolist():
        _v.integer(index, "worlds", lo=0, hi=world.num_worlds - 1, what=f"world indices in [0, {world.num_worlds - 1}]")
    cols = int(math.ceil(math.sqrt(len(chosen)))) if columns is None else _v.integer(columns, "columns", lo=1, hi=256)
    if "world_index" in render_kwargs or "return_ids" in render_kwargs or "debug_mode" in render_kwargs:
        raise InvalidArgumentError("render_worlds chooses world_index and draws no ids or debug lines")
    options = dict(zip(_OPTION_NAMES, _OPTION_DEFAULTS))
    unknown = sorted(set(render_kwargs) - set(options))
    if unknown:
        raise InvalidArgumentError(f"render_worlds takes render's options, not {', '.join(unknown)}")
    options.update(render_kwargs, world_index=int(chosen[0]))
    _options(world, camera, 0, **options)  # every option checked before the first tile is drawn
    tiles = [render(world, camera, 0, world_index=int(index), **render_kwargs) for index in chosen.tolist()]
    h, w_ = tiles[0].shape[:2]
    rows = -(-len(tiles) // cols)
    out = np.empty((rows * h, cols * w_, 4), np.uint8)
    out.view(np.uint32)[...] = _pack(render_kwargs.get("background", DEFAULT_BACKGROUND))  # (render's packing)
    for n, t in enumerate(tiles):
        r, c = divmod(n, cols)
        out[r * h:(r + 1) * h, c * w_:(c + 1) * w_] = t
    return out


_OPTION_NAMES = ("width", "height", "background", "light_direction", "ambient", "return_ids", "line_width",
                 "line_depth_bias", "lines_on_top", "line_outline", "interpolated", "smooth_shading", "world_index")
_OPTION_DEFAULTS = tuple(inspect.signature(render).parameters[n].default for n in _OPTION_NAMES)


# ---------------------------------------------------------------------------------------------
# files
def _check_image(image):
    a = np.asarray(image)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] not in (3, 4):
        raise InvalidArgumentError(f"image must be an H × W × 3 or × 4 uint8 array, got {a.dtype} {a.shape}")
    return a


def save_png(image, path):
    """Write an H × W × 4 (or × 3) uint8 image as a PNG (pillow)."""
    from PIL import Image

    a = _check_image(image)
    path = _v.path(path, "path", folder_must_exist=True)
    Image.fromarray(a, "RGBA" if a.shape[2] == 4 else "RGB").save(os.fspath(path), format="PNG")
    return os.fspath(path)


class Recorder:
    """Frames of a run: ``capture()`` after each step, ``save()`` at the end.

    ``path`` ending in ``.gif``: one animated GIF (pillow; frame duration 1000 / fps ms, rounded
    to GIF's 10 ms ticks by most viewers), written by ``save()``; pillow merges identical
    consecutive frames into one of their summed duration. Otherwise PNGs written as they
    are captured: ``path`` is a ``str.format`` pattern with one field (``"out/f{:04d}.png"``) or a
    folder (``frame_00000.png``, ...). ``debug_mode`` None (default): the world's debug mode at
    each capture; other keyword arguments go to ``render``.
    """

    _RENDER_OPTIONS = ("width", "height", "background", "light_direction", "ambient", "line_width",
                       "line_depth_bias", "lines_on_top", "line_outline", "interpolated", "smooth_shading",
                       "world_index")

    def __init__(self, world, camera, path, fps=30.0, debug_mode=None, **render_kwargs):
        unknown = sorted(set(render_kwargs) - set(self._RENDER_OPTIONS))
        if unknown:
            raise InvalidArgumentError(
                f"Recorder passes {', '.join(self._RENDER_OPTIONS)} to render; not {', '.join(unknown)}")
        options = dict(zip(_OPTION_NAMES, _OPTION_DEFAULTS))
        options.update(render_kwargs)  # every option checked now, not at the first capture()
        _options(world, camera, debug_mode, **options)
        self.fps = _v.positive(fps, "fps")
        self.debug_mode = None if debug_mode is None else debug_draw.check_mode(debug_mode)
        self.world, self.camera, self.path = world, camera, _v.path(path, "path")
        self.render_kwargs = render_kwargs
        self.gif = self.path.lower().endswith(".gif")
        self.frames = []  # GIF: the frames (pillow, 256-color palette each); PNG: the paths written
        if not self.gif:
            if "{" in self.path:
                try:
                    self.path.format(0)
                except (IndexError, KeyError, ValueError) as e:
                    raise InvalidArgumentError(f"path: bad frame pattern {self.path!r}: {e}") from None
            folder = os.path.dirname(self.path.format(0)) if "{" in self.path else self.path
            if folder:
                os.makedirs(folder, exist_ok=True)

    def __len__(self):
        """Frames captured so far."""
        return len(self.frames)

    def capture(self):
        """Render the world now; returns the image."""
        img = render(self.world, self.camera, debug_mode=self.debug_mode, **self.render_kwargs)
        if self.gif:
            from PIL import Image

            # palette images now: a byte per pixel held instead of four
            self.frames.append(Image.fromarray(img[:, :, :3], "RGB").quantize(256, method=Image.Quantize.FASTOCTREE))
        else:
            n = len(self.frames)
            p = self.path.format(n) if "{" in self.path else os.path.join(self.path, f"frame_{n:05d}.png")
            self.frames.append(save_png(img, p))
        return img

    def save(self):
        """Write the GIF (PNG frames are already on disk); returns the path(s) written."""
        if not self.gif:
            return list(self.frames)
        if not self.frames:
            raise InvalidArgumentError("Recorder.save(): no frame captured")
        images = self.frames
        folder = os.path.dirname(self.path)
        if folder:
            os.makedirs(folder, exist_ok=True)
        images[0].save(self.path, save_all=True, append_images=images[1:], duration=int(round(1000.0 / self.fps)),
                       loop=0, format="GIF")
        return self.path
