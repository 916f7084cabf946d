"""The rasterizer: tessellated bodies → a packed depth + triangle buffer → shaded pixels → debug
lines depth-tested on top.

Camera space here is (x, y, z) = (·right, ·up, ·forward) relative to the eye, the basis of
``wb.Camera``; z is the depth. Pixel (px, py) has its centre at (px + 0.5, py + 0.5), y down, and a
camera-space point projects to ((x / (z tx) + 1) W / 2, (1 - y / (z ty)) H / 2), as
``Camera.project``. (right, up, forward) is left-handed, so the cross product of camera-space
coordinates is minus the coordinates of the world cross product.

Each pixel holds a 64-bit key (depth quantised to 32 bits << 32 | triangle id): ``atomic_min``
keeps the nearest triangle in one pass, on the CPU and on CUDA alike.

Shading: ``rasterize`` gives each front triangle its flat color; ``resolve`` then re-shades a
sphere's, capsule's or cylinder's pixels with the exact normal where the pixel ray enters the true
shape (``curved_entry``, in camera space: ``transform_vertices`` stores each such body's eye offset
and axis in camera space, so a pixel costs one ray-quadric test and no rotation).

Unit meshes (built on the host once, warpbody/render.py): a vertex is ``a ⊙ s + b · half_height``
with s = (hx, hy, hz) for a box, (r, r, r) for a sphere and capsule, (r, h, r) for a cylinder; b
moves a capsule's hemisphere vertices to their cap. A plane is a quad of half size ``far`` around
the eye's foot on the plane, built per frame.
"""

import warp as wp

from .hulls import HullArrays, body_child, body_child_count, hull_contains
from .common import other_world
from .common import SHAPE_BOX, SHAPE_CAPSULE, SHAPE_CONE, SHAPE_CYLINDER, SHAPE_HULL, SHAPE_NONE, SHAPE_PLANE, \
    SHAPE_SPHERE, SHAPE_COMPOUND, SHAPE_MESH, \
    block_begin, block_end

EMPTY_KEY = wp.constant(wp.uint64(0xFFFFFFFFFFFFFFFF))
DEPTH_STEPS = wp.constant(4294967040.0)  # the largest float32 below 2^32: depth levels in [near, far]
SLOPE_BIAS = wp.constant(2.0e-4)  # px: twice the coverage tolerance of raster_triangle
OUTLINE_CONTRAST = wp.constant(0.5)  # RGB distance (in [0, 1] units) below which a line gets an outline
OUTLINE_DARK = wp.constant(wp.uint32(0xFF000000))  # black, RGBA8: outline of a bright line
OUTLINE_LIGHT = wp.constant(wp.uint32(0xFFFFFFFF))  # white: outline of a dark line (all channels < 0.5)
RGB_MASK = wp.constant(wp.uint32(0x00FFFFFF))  # a triangle color with alpha 0: a smooth body's (resolve)
OPAQUE = wp.constant(wp.uint32(0xFF000000))


@wp.func
def to_camera(p: wp.vec3, eye: wp.vec3, right: wp.vec3, up: wp.vec3, fwd: wp.vec3):
    r = p - eye
    return wp.vec3(wp.dot(r, right), wp.dot(r, up), wp.dot(r, fwd))


HULL_MESHES = wp.constant(7)  # a hull's mesh: HULL_MESHES + its row (warpbody/render.py's library)


@wp.func
def mesh_of(t: int, p: wp.vec4, compound_meshes: int):
    """The body's mesh in the library: its shape type's unit mesh, a hull's own, a compound's own
    (its children's meshes in its frame, from ``compound_meshes`` on, after the hulls')."""
    if t == SHAPE_HULL:
        return HULL_MESHES + int(p[3])
    if t == SHAPE_COMPOUND or t == SHAPE_MESH:  # (a triangle mesh's: its triangles, both ways round)
        return compound_meshes + int(p[3])
    return t


@wp.func
def shape_scale(t: int, p: wp.vec4):
    if t == SHAPE_HULL or t == SHAPE_COMPOUND or t == SHAPE_MESH:  # its mesh is its vertices
        return wp.vec3(1.0, 1.0, 1.0)
    if t == SHAPE_BOX:
        return wp.vec3(p[0], p[1], p[2])
    if t == SHAPE_CYLINDER or t == SHAPE_CONE:
        return wp.vec3(p[0], p[1], p[0])
    return wp.vec3(p[0], p[0], p[0])


@wp.func
def pack_rgba(c: wp.vec3):
    r = wp.uint32(wp.clamp(c[0], 0.0, 1.0) * 255.0 + 0.5)
    g = wp.uint32(wp.clamp(c[1], 0.0, 1.0) * 255.0 + 0.5)
    b = wp.uint32(wp.clamp(c[2], 0.0, 1.0) * 255.0 + 0.5)
    return r | (g << wp.uint32(8)) | (b << wp.uint32(16)) | (wp.uint32(255) << wp.uint32(24))


@wp.kernel
def count_geometry(
    # in:
    stride: int,
    mesh_vertex_count: wp.array(dtype=int),
    mesh_triangle_count: wp.array(dtype=int),
    compound_meshes: int,
    world_index: int,
    # bodies:
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    body_world: wp.array(dtype=wp.int32),
    # out:
    body_vertex_count: wp.array(dtype=int),
    body_triangle_count: wp.array(dtype=int),
):
    """Vertices and triangles of each body's mesh; none for a body of another world than
    ``world_index`` (>= 0: that world and the shared bodies are drawn; -1: every body)."""
    n = body_shape_type.shape[0]
    for i in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        t = body_shape_type[i]
        nv = int(0)
        nt = int(0)
        if t != SHAPE_NONE and not other_world(i, world_index, body_world):
            m = mesh_of(t, body_shape_params[i], compound_meshes)
            nv = mesh_vertex_count[m]
            nt = mesh_triangle_count[m]
        body_vertex_count[i] = nv
        body_triangle_count[i] = nt


@wp.func
def eye_outside(t: int, o: wp.vec3, axis: wp.vec3, r: float, h: float):
    """Whether the eye (at o relative to the centre) lies outside a sphere, capsule or cylinder."""
    oa = wp.dot(o, axis)
    if t == SHAPE_CYLINDER:
        od = o - axis * oa
        return wp.abs(oa) > h or wp.dot(od, od) > r * r
    e = o - axis * wp.clamp(oa, -h, h)  # a sphere has h = 0
    return wp.dot(e, e) > r * r


@wp.kernel
def transform_vertices(
    # in:
    stride: int,
    eye: wp.vec3,
    right: wp.vec3,
    up: wp.vec3,
    fwd: wp.vec3,
    plane_half: float,
    mesh_vertex_start: wp.array(dtype=int),
    mesh_triangle_start: wp.array(dtype=int),
    mesh_a: wp.array(dtype=wp.vec3),
    mesh_b: wp.array(dtype=wp.vec3),
    mesh_triangles: wp.array(dtype=wp.vec3i),
    compound_meshes: int,
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    body_vertex_scan: wp.array(dtype=int),
    body_vertex_count: wp.array(dtype=int),
    body_triangle_scan: wp.array(dtype=int),
    body_triangle_count: wp.array(dtype=int),
    smooth: int,
    # out:
    vertices: wp.array(dtype=wp.vec3),
    triangles: wp.array(dtype=wp.vec3i),
    triangle_body: wp.array(dtype=int),
    body_smooth: wp.array(dtype=int),
    body_eye: wp.array(dtype=wp.vec3),
    body_axis: wp.array(dtype=wp.vec3),
):
    """Each body's mesh in camera space; and for ``resolve``, whether its pixels are shaded
    smooth (a sphere, capsule or cylinder with ``smooth``, the eye outside it) with, then, the eye
    relative to its centre and its y axis, in camera space."""
    n = body_shape_type.shape[0]
    for i in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        t = body_shape_type[i]
        if t == SHAPE_NONE:
            continue
        nv = body_vertex_count[i]
        v0 = body_vertex_scan[i] - nv
        p = body_shape_params[i]
        ms = mesh_vertex_start[mesh_of(t, p, compound_meshes)]
        x = body_position[i]
        q = body_rotation[i]
        if t == SHAPE_PLANE:
            # a quad around the eye's foot on the plane, facing +n (the solid is n·x <= d)
            nrm = wp.quat_rotate(q, wp.vec3(p[0], p[1], p[2]))
            d = p[3] + wp.dot(nrm, x)
            foot = eye - nrm * (wp.dot(nrm, eye) - d)
            a = wp.vec3(1.0, 0.0, 0.0)
            if wp.abs(nrm[0]) > 0.9:
                a = wp.vec3(0.0, 1.0, 0.0)
            t1 = wp.normalize(wp.cross(a, nrm))
            t2 = wp.cross(nrm, t1)
            for k in range(nv):
                u = mesh_a[ms + k]
                vertices[v0 + k] = to_camera(foot + (t1 * u[0] + t2 * u[1]) * plane_half, eye, right, up, fwd)
        else:
            s = shape_scale(t, p)
            for k in range(nv):
                local = wp.cw_mul(mesh_a[ms + k], s) + mesh_b[ms + k] * p[1]
                vertices[v0 + k] = to_camera(x + wp.quat_rotate(q, local), eye, right, up, fwd)
        curved = int(0)
        if smooth != 0 and (t == SHAPE_SPHERE or t == SHAPE_CAPSULE or t == SHAPE_CYLINDER):
            o = -to_camera(x, eye, right, up, fwd)
            ya = wp.quat_rotate(q, wp.vec3(0.0, 1.0, 0.0))
            axis = wp.vec3(wp.dot(ya, right), wp.dot(ya, up), wp.dot(ya, fwd))
            h = float(0.0)
            if t != SHAPE_SPHERE:
                h = p[1]
            if eye_outside(t, o, axis, p[0], h):
                curved = 1
                body_eye[i] = o
                body_axis[i] = axis
        body_smooth[i] = curved
        nt = body_triangle_count[i]
        f0 = body_triangle_scan[i] - nt
        mt = mesh_triangle_start[mesh_of(t, p, compound_meshes)]
        off = wp.vec3i(v0 - ms, v0 - ms, v0 - ms)
        for k in range(nt):
            triangles[f0 + k] = mesh_triangles[mt + k] + off
            triangle_body[f0 + k] = i


@wp.func
def edge_span(p: wp.vec2, q: wp.vec2, s: float, yc: float, span: wp.vec2d):
    """Narrow the x interval ``span`` of row yc to where s · edge(p → q) >= 0. In float64: a
    triangle cut by the near plane projects to coordinates of 1e5 px and more, and the two
    triangles of a shared edge must agree on it to far below a pixel (no cracks)."""
    px = wp.float64(p[0])
    py = wp.float64(p[1])
    ex = wp.float64(q[0]) - px
    ey = wp.float64(q[1]) - py
    # s (ex (yc - p.y) - ey (x - p.x)) = A x + B
    A = -wp.float64(s) * ey
    B = wp.float64(s) * (ex * (wp.float64(yc) - py) + ey * px)
    lo = span[0]
    hi = span[1]
    if A > wp.float64(0.0):
        lo = wp.max(lo, -B / A)
    elif A < wp.float64(0.0):
        hi = wp.min(hi, -B / A)
    elif B < wp.float64(0.0):
        hi = lo - wp.float64(1.0)
    return wp.vec2d(lo, hi)


@wp.func
def edge(p: wp.vec2, q: wp.vec2, x: float, y: float):
    return (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0])


@wp.func
def project(v: wp.vec3, width: int, height: int, tx: float, ty: float):
    return wp.vec2((v[0] / (v[2] * tx) + 1.0) * 0.5 * float(width), (1.0 - v[1] / (v[2] * ty)) * 0.5 * float(height))


@wp.func
def key_depth(key: wp.uint64, near: float, far: float):
    return near + float(key >> wp.uint64(32)) * ((far - near) / DEPTH_STEPS)


@wp.func
def raster_triangle(a: wp.vec3, b: wp.vec3, c: wp.vec3, n: wp.vec3, tri: int, width: int, height: int, tx: float,
                    ty: float, near: float, far: float, keys: wp.array(dtype=wp.uint64)):
    """Scan-convert a triangle whose vertices all lie at depth >= near: per row, the x interval
    inside all three edges, so the work is the covered pixels. Depth is where the pixel's ray
    meets the plane of the triangle (normal n): exact, where interpolating in screen space loses
    most digits for a triangle that the near plane cut (its projection spans 1e5 px)."""
    pa = project(a, width, height, tx, ty)
    pb = project(b, width, height, tx, ty)
    pc = project(c, width, height, tx, ty)
    area = edge(pa, pb, pc[0], pc[1])
    if wp.abs(area) < 1.0e-12:
        return
    s = wp.sign(area)
    # the ray of pixel centre (xc, yc) is t (dx, dy, 1) with dx = (2 xc / W - 1) tx, dy = (1 - 2 yc / H) ty;
    # it meets n·v = n·a at depth t = n·a / (n·d), and n·d = ax xc + ay yc + a0
    na = wp.dot(n, a)
    ax = n[0] * 2.0 * tx / float(width)
    ay = -n[1] * 2.0 * ty / float(height)
    a0 = n[2] - n[0] * tx + n[1] * ty
    slope = SLOPE_BIAS * (wp.abs(ax) + wp.abs(ay))
    depth_scale = DEPTH_STEPS / (far - near)
    key_tri = wp.uint64(tri)
    ymin = wp.max(wp.min(wp.min(pa[1], pb[1]), pc[1]), 0.0)
    ymax = wp.min(wp.max(wp.max(pa[1], pb[1]), pc[1]), float(height))
    xmin = wp.max(wp.min(wp.min(pa[0], pb[0]), pc[0]), -1.0)
    xmax = wp.min(wp.max(wp.max(pa[0], pb[0]), pc[0]), float(width) + 1.0)
    y0 = int(wp.ceil(ymin - 0.5))
    y1 = wp.min(int(wp.floor(ymax - 0.5)), height - 1)
    eps = wp.float64(1.0e-4)  # px: pixel centres this close to an edge belong to both sides
    half = wp.float64(0.5)
    for py in range(y0, y1 + 1):
        yc = float(py) + 0.5
        span = wp.vec2d(wp.float64(xmin), wp.float64(xmax))
        span = edge_span(pb, pc, s, yc, span)
        span = edge_span(pc, pa, s, yc, span)
        span = edge_span(pa, pb, s, yc, span)
        x0 = wp.max(int(wp.ceil(span[0] - eps - half)), 0)
        x1 = wp.min(int(wp.floor(span[1] + eps - half)), width - 1)
        row = py * width
        row_nd = ay * yc + a0
        for px in range(x0, x1 + 1):
            nd = ax * (float(px) + 0.5) + row_nd
            if nd != 0.0:
                inv = 1.0 / nd
                z = na * inv
                if z >= near and z <= far:
                    # slope-scaled offset (glPolygonOffset) of the depth change over 2 eps pixels: a
                    # face seen edge-on, extended eps past its edge, must not come out in front of
                    # its neighbour
                    zb = wp.min(z * (1.0 + wp.min(slope * wp.abs(inv), 0.01)), far)
                    wp.atomic_min(keys, row + px, (wp.uint64((zb - near) * depth_scale) << wp.uint64(32)) | key_tri)


@wp.func
def clip_near(inside: wp.vec3, outside: wp.vec3, near: float):
    t = (inside[2] - near) / (inside[2] - outside[2])
    v = inside + (outside - inside) * t
    return wp.vec3(v[0], v[1], near)


@wp.kernel
def rasterize(
    # in:
    width: int,
    height: int,
    tan_x: float,
    tan_y: float,
    near: float,
    far: float,
    light: wp.vec3,
    ambient: float,
    vertices: wp.array(dtype=wp.vec3),
    triangles: wp.array(dtype=wp.vec3i),
    triangle_body: wp.array(dtype=int),
    body_smooth: wp.array(dtype=int),
    # bodies:
    body_color: wp.array(dtype=wp.vec3),
    # out:
    keys: wp.array(dtype=wp.uint64),
    triangle_color: wp.array(dtype=wp.uint32),
):
    """Scan-convert triangle f into the keys and give it its flat color (alpha 0: a smooth body's,
    re-shaded per pixel by ``resolve``)."""
    f = wp.tid()
    tri = triangles[f]
    a = vertices[tri[0]]
    b = vertices[tri[1]]
    c = vertices[tri[2]]
    # outward normal in camera coordinates (the basis is left-handed, see the module docstring)
    n = -wp.cross(b - a, c - a)
    if wp.dot(n, a) >= 0.0:  # back face (the eye is at the origin)
        return
    if a[2] < near and b[2] < near and c[2] < near:
        return
    if a[2] > far and b[2] > far and c[2] > far:
        return
    ln = wp.length(n)
    lambert = float(0.0)
    if ln > 0.0:
        lambert = wp.max(wp.dot(n / ln, light), 0.0)
    body = triangle_body[f]
    color = pack_rgba(body_color[body] * (ambient + (1.0 - ambient) * lambert))
    if body_smooth[body] != 0:
        color = color & RGB_MASK
    triangle_color[f] = color
    # near-plane clipping: rotate so the vertices keep their order, then cut off what lies in front
    inside = int(0)
    if a[2] >= near:
        inside += 1
    if b[2] >= near:
        inside += 1
    if c[2] >= near:
        inside += 1
    if inside == 3:
        raster_triangle(a, b, c, n, f, width, height, tan_x, tan_y, near, far, keys)
        return
    # order (p, q, r) = a rotation of (a, b, c) such that p is the odd one out
    p = a
    q = b
    r = c
    if inside == 1:
        if b[2] >= near:
            p = b
            q = c
            r = a
        elif c[2] >= near:
            p = c
            q = a
            r = b
        # p in front, q and r behind: one triangle
        raster_triangle(p, clip_near(p, q, near), clip_near(p, r, near), n, f, width, height, tan_x, tan_y, near,
                        far, keys)
    else:
        if b[2] < near:
            p = b
            q = c
            r = a
        elif c[2] < near:
            p = c
            q = a
            r = b
        # p behind, q and r in front: the quad (q, r, rp, pq)
        qp = clip_near(q, p, near)
        rp = clip_near(r, p, near)
        raster_triangle(q, r, rp, n, f, width, height, tan_x, tan_y, near, far, keys)
        raster_triangle(q, rp, qp, n, f, width, height, tan_x, tan_y, near, far, keys)


@wp.func
def shade(color: wp.vec3, n: wp.vec3, light: wp.vec3, ambient: float):
    """Lambert + ambient, packed as ``pack_rgba``: color · (ambient + (1 - ambient) · max(n · l, 0)),
    n and l unit (through int32: cheaper than a float → uint32 conversion on a CPU)."""
    c = color * (ambient + (1.0 - ambient) * wp.max(wp.dot(n, light), 0.0))
    r = wp.uint32(int(wp.clamp(c[0], 0.0, 1.0) * 255.0 + 0.5))
    g = wp.uint32(int(wp.clamp(c[1], 0.0, 1.0) * 255.0 + 0.5))
    b = wp.uint32(int(wp.clamp(c[2], 0.0, 1.0) * 255.0 + 0.5))
    return r | (g << wp.uint32(8)) | (b << wp.uint32(16)) | (wp.uint32(255) << wp.uint32(24))


@wp.func
def no_entry():
    return wp.vec4(-1.0, 0.0, 0.0, 0.0)


@wp.func
def sphere_entry(o: wp.vec3, d: wp.vec3, inv_dd: float, r: float, inv_r: float):
    """Entry (t, unit normal) of the ray t d into the sphere of radius r about -o (o: the eye
    relative to the centre, outside the sphere; d need not be unit, inv_dd = 1 / d·d)."""
    b = wp.dot(o, d)
    if b >= 0.0:  # the centre is behind the eye
        return no_entry()
    t0 = -b * inv_dd
    q = o + d * t0  # closest point of the line to the centre: stable for far spheres
    disc = r * r - wp.dot(q, q)
    if disc < 0.0:
        return no_entry()
    t = t0 - wp.sqrt(disc * inv_dd)
    n = (o + d * t) * inv_r
    return wp.vec4(t, n[0], n[1], n[2])


@wp.func
def curved_entry(t: int, o: wp.vec3, axis: wp.vec3, oa: float, od: wp.vec3, r: float, inv_r: float, h: float,
                 d: wp.vec3):
    """Where the pixel ray t d (camera space, eye at the origin) enters a sphere, capsule or
    cylinder whose centre is at -o (o: the eye relative to it, outside the shape) and whose y axis
    is ``axis`` (oa = o·axis, od = o - oa axis): (distance along d, camera-space unit outward
    normal); distance < 0: none. The camera-space counterpart of kernels/raycast.py ``ray_shape``,
    with no rotation per pixel and one part tested: the shape is convex and lies in the infinite
    cylinder of radius r about its axis, so a ray that enters it meets a cylinder's cap disc on the
    eye's side (the eye beyond that cap's plane), or its side where it enters the infinite
    cylinder, or else a capsule's hemisphere on the side (± axis) of that entry (of the eye, when
    the eye is in the infinite cylinder)."""
    if t == SHAPE_SPHERE:
        return sphere_entry(o, d, 1.0 / wp.dot(d, d), r, inv_r)
    da = wp.dot(d, axis)
    dp = d - axis * da  # d across the axis
    if t == SHAPE_CYLINDER and wp.abs(oa) > h and da != 0.0:
        s = wp.sign(oa)
        tk = (s * h - oa) / da
        if tk >= 0.0:
            radial = od + dp * tk
            if wp.dot(radial, radial) <= r * r:
                return wp.vec4(tk, axis[0] * s, axis[1] * s, axis[2] * s)
    a = wp.dot(dp, dp)
    y = oa  # where the ray enters the infinite cylinder along the axis (the eye's, if it is inside)
    if a > 1.0e-12 * wp.dot(d, d):
        inv_a = 1.0 / a
        tc = -wp.dot(od, dp) * inv_a
        q = od + dp * tc
        disc = r * r - wp.dot(q, q)
        if disc < 0.0:
            return no_entry()
        ts = tc - wp.sqrt(disc * inv_a)
        if ts >= 0.0:
            y = oa + ts * da
            if wp.abs(y) <= h:
                n = (od + dp * ts) * inv_r
                return wp.vec4(ts, n[0], n[1], n[2])
    elif wp.dot(od, od) > r * r:  # along the axis, beside the shape
        return no_entry()
    if t == SHAPE_CAPSULE:
        s = float(1.0)
        if y < 0.0:
            s = -1.0
        return sphere_entry(o - axis * (s * h), d, 1.0 / wp.dot(d, d), r, inv_r)
    return no_entry()


@wp.kernel
def resolve(
    # in:
    width: int,
    height: int,
    tan_x: float,
    tan_y: float,
    light: wp.vec3,
    ambient: float,
    background: wp.uint32,
    keys: wp.array(dtype=wp.uint64),
    triangle_color: wp.array(dtype=wp.uint32),
    triangle_body: wp.array(dtype=int),
    body_eye: wp.array(dtype=wp.vec3),
    body_axis: wp.array(dtype=wp.vec3),
    # bodies:
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    body_color: wp.array(dtype=wp.vec3),
    # out:
    image: wp.array(dtype=wp.uint32),
    ids: wp.array(dtype=int),
    covered: wp.array(dtype=int),
):
    """One row per thread: the nearest triangle's body slot (-1: background) and color. A body
    marked smooth by ``transform_vertices`` (a sphere, capsule or cylinder; its triangles' colors
    have alpha 0, so that other pixels pay no extra look-up) is shaded with the exact normal where
    the pixel centre's ray enters the true shape (the picking ray's hit, ``curved_entry``;
    ``light`` in camera space): smooth on the curved surfaces, flat on a cylinder's caps. Other
    bodies take their triangle's flat color; so does a pixel whose ray misses the shape by
    rounding (a silhouette pixel: the tessellation is inscribed, so the ray does enter the shape)."""
    py = wp.tid()
    row = py * width
    count = int(0)
    # camera-space ray of pixel centre (xc, yc): ((2 xc / W - 1) tx, (1 - 2 yc / H) ty, 1)
    dy = (1.0 - 2.0 * (float(py) + 0.5) / float(height)) * tan_y
    sx = 2.0 * tan_x / float(width)
    for x in range(width):
        key = keys[row + x]
        if key == EMPTY_KEY:
            image[row + x] = background
            ids[row + x] = -1
        else:
            f = int(key & wp.uint64(0xFFFFFFFF))
            b = triangle_body[f]
            c = triangle_color[f]
            if c < OPAQUE:
                t = body_shape_type[b]
                p = body_shape_params[b]
                h = float(0.0)
                if t != SHAPE_SPHERE:
                    h = p[1]
                o = body_eye[b]
                axis = body_axis[b]
                oa = wp.dot(o, axis)
                d = wp.vec3((float(x) + 0.5) * sx - tan_x, dy, 1.0)
                hit = curved_entry(t, o, axis, oa, o - axis * oa, p[0], 1.0 / p[0], h, d)
                if hit[0] >= 0.0:
                    c = shade(body_color[b], wp.vec3(hit[1], hit[2], hit[3]), light, ambient)
                else:
                    c = c | OPAQUE
            image[row + x] = c
            ids[row + x] = b
            count += 1
    if count > 0:
        wp.atomic_add(covered, 0, count)


@wp.func
def unpack_rgb(c: wp.uint32):
    m = wp.uint32(255)
    return wp.vec3(float(c & m), float((c >> wp.uint32(8)) & m), float((c >> wp.uint32(16)) & m)) / 255.0


@wp.func
def surface_depth(key: wp.uint64, pt: wp.vec2, width: int, height: int, tx: float, ty: float, near: float,
                  far: float, vertices: wp.array(dtype=wp.vec3), triangles: wp.array(dtype=wp.vec3i)):
    """Depth of the surface drawn at a pixel (key), taken where its triangle's plane meets the ray
    through the sub-pixel point pt of a line, not at the pixel centre: a face seen at a grazing
    angle changes depth by several percent across one pixel, which hid every other pixel of a
    line on its edge (the dashed ground outline). Kept within a factor 2 of the pixel's depth."""
    if key == EMPTY_KEY:
        return float(1.0e30)
    z = key_depth(key, near, far)
    tri = triangles[int(key & wp.uint64(0xFFFFFFFF))]
    a = vertices[tri[0]]
    n = -wp.cross(vertices[tri[1]] - a, vertices[tri[2]] - a)
    d = wp.vec3((2.0 * pt[0] / float(width) - 1.0) * tx, (1.0 - 2.0 * pt[1] / float(height)) * ty, 1.0)
    nd = wp.dot(n, d)
    if nd < 0.0:
        zp = wp.dot(n, a) / nd
        if zp > 0.5 * z and zp < 2.0 * z:
            z = zp
    return z


@wp.kernel
def draw_lines(
    # in:
    width: int,
    height: int,
    tan_x: float,
    tan_y: float,
    near: float,
    far: float,
    eye: wp.vec3,
    right: wp.vec3,
    up: wp.vec3,
    fwd: wp.vec3,
    line_start: wp.array(dtype=wp.vec3),
    line_end: wp.array(dtype=wp.vec3),
    line_color: wp.array(dtype=wp.vec3),
    keys: wp.array(dtype=wp.uint64),
    vertices: wp.array(dtype=wp.vec3),
    triangles: wp.array(dtype=wp.vec3i),
    triangle_color: wp.array(dtype=wp.uint32),
    background: wp.uint32,
    line_width: int,
    depth_bias: float,
    on_top: int,
    outline_pass: int,
    # out:
    image: wp.array(dtype=wp.uint32),
    line_pixels: wp.array(dtype=int),
):
    """Lines ``line_width`` px wide (a square footprint) sampled at most 1 px apart along the
    projected segment (clipped to the near plane and the image). A pixel is drawn where the line
    is not behind the surface there (``surface_depth`` × (1 + depth_bias)), or everywhere with
    ``on_top``. The outline pass (launched before the line pass) draws a 1 px ring in
    OUTLINE_DARK (OUTLINE_LIGHT for a dark line) around a whole line that somewhere passes over a
    surface whose color is within OUTLINE_CONTRAST of its own: lines keep their color and stay
    readable over a face of the same color (Bullet's red AABBs on a red box)."""
    i = wp.tid()
    a = to_camera(line_start[i], eye, right, up, fwd)
    b = to_camera(line_end[i], eye, right, up, fwd)
    if a[2] < near and b[2] < near:
        return
    if a[2] < near:
        a = clip_near(b, a, near)
    if b[2] < near:
        b = clip_near(a, b, near)
    pa = project(a, width, height, tan_x, tan_y)
    pb = project(b, width, height, tan_x, tan_y)
    # Liang-Barsky against [0, W] x [0, H]
    d = pb - pa
    t0 = float(0.0)
    t1 = float(1.0)
    for k in range(4):
        pk = float(0.0)
        qk = float(0.0)
        if k == 0:
            pk = -d[0]
            qk = pa[0]
        elif k == 1:
            pk = d[0]
            qk = float(width) - pa[0]
        elif k == 2:
            pk = -d[1]
            qk = pa[1]
        else:
            pk = d[1]
            qk = float(height) - pa[1]
        if pk == 0.0:
            if qk < 0.0:
                t1 = -1.0
        else:
            r = qk / pk
            if pk < 0.0:
                t0 = wp.max(t0, r)
            else:
                t1 = wp.min(t1, r)
    if t0 > t1:
        return
    rgb = line_color[i]
    color = pack_rgba(rgb)
    ring = OUTLINE_DARK
    if wp.max(wp.max(rgb[0], rgb[1]), rgb[2]) < 0.5:
        ring = OUTLINE_LIGHT
    ia = 1.0 / a[2]
    ib = 1.0 / b[2]
    steps = int(wp.ceil(wp.length(d) * (t1 - t0))) + 1
    lo = -((line_width - 1) // 2)
    hi = lo + line_width
    drawn = int(0)
    if outline_pass != 0:
        # does the line pass over a surface (or background) of nearly its own color anywhere?
        dim = int(0)
        for k in range(steps + 1):
            t = t0 + (t1 - t0) * float(k) / float(steps)
            pt = pa + d * t
            z = 1.0 / (ia + (ib - ia) * t)
            if z <= far:
                for oy in range(lo, hi):
                    for ox in range(lo, hi):
                        px = int(wp.floor(pt[0])) + ox
                        py = int(wp.floor(pt[1])) + oy
                        if px >= 0 and px < width and py >= 0 and py < height:
                            key = keys[py * width + px]
                            if on_top != 0 or z <= surface_depth(key, pt, width, height, tan_x, tan_y, near, far,
                                                                 vertices, triangles) * (1.0 + depth_bias):
                                under = background
                                if key != EMPTY_KEY:
                                    under = triangle_color[int(key & wp.uint64(0xFFFFFFFF))]
                                if wp.length(unpack_rgb(under) - rgb) < OUTLINE_CONTRAST:
                                    dim = 1
        if dim == 0:
            return
        # then the whole line gets its ring: the footprint grown by 1 px, where visible
        lo -= 1
        hi += 1
        color = ring
    for k in range(steps + 1):
        t = t0 + (t1 - t0) * float(k) / float(steps)
        pt = pa + d * t
        z = 1.0 / (ia + (ib - ia) * t)
        if z <= far:
            for oy in range(lo, hi):
                for ox in range(lo, hi):
                    px = int(wp.floor(pt[0])) + ox
                    py = int(wp.floor(pt[1])) + oy
                    if px >= 0 and px < width and py >= 0 and py < height:
                        if on_top != 0 or z <= surface_depth(keys[py * width + px], pt, width, height, tan_x, tan_y,
                                                             near, far, vertices, triangles) * (1.0 + depth_bias):
                            image[py * width + px] = color
                            drawn += 1
    if drawn > 0:
        wp.atomic_add(line_pixels, 0, drawn)


@wp.func
def shape_contains(t: int, p: wp.vec4, e: wp.vec3, hulls: HullArrays):
    """Whether the point e (in the shape's frame) lies strictly inside the shape (not a compound)."""
    if t == SHAPE_BOX:
        return wp.abs(e[0]) < p[0] and wp.abs(e[1]) < p[1] and wp.abs(e[2]) < p[2]
    if t == SHAPE_PLANE:
        return wp.dot(wp.vec3(p[0], p[1], p[2]), e) < p[3]
    if t == SHAPE_CYLINDER:
        return wp.abs(e[1]) < p[1] and e[0] * e[0] + e[2] * e[2] < p[0] * p[0]
    if t == SHAPE_CONE:
        below_apex = 1.5 * p[1] - e[1]  # the radius there: r / 2h of it
        rho = p[0] * below_apex / (2.0 * p[1])
        return e[1] > -0.5 * p[1] and below_apex > 0.0 and e[0] * e[0] + e[2] * e[2] < rho * rho
    if t == SHAPE_HULL:
        return hull_contains(hulls, int(p[3]), e)
    # sphere (half height 0) and capsule: distance to the axis segment
    h = float(0.0)
    if t != SHAPE_SPHERE:
        h = p[1]
    y = wp.clamp(e[1], -h, h)
    return wp.length(e - wp.vec3(0.0, y, 0.0)) < p[0]


@wp.kernel
def eye_inside(
    # in:
    stride: int,
    eye: wp.vec3,
    world_index: int,
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_shape_type: wp.array(dtype=int),
    body_shape_params: wp.array(dtype=wp.vec4),
    hulls: HullArrays,
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_sleep_threshold: wp.array(dtype=wp.vec2),
    body_world: wp.array(dtype=wp.int32),
    # out:
    inside_count: wp.array(dtype=int),
    first_inside: wp.array(dtype=int),
):
    """Bodies whose shape contains the eye, less those leaving it: faster than their linear
    sleeping threshold (not at rest, by the body's own measure) and with a velocity that does not
    bring the centre nearer the eye, (x - eye)·v >= 0. A box shot from the eye (``shoot_box``,
    centre at the eye, v along the view) leaves it; a body resting around the eye is counted."""
    n = body_shape_type.shape[0]
    for i in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        t = body_shape_type[i]
        if t == SHAPE_NONE or t == SHAPE_MESH or other_world(i, world_index, body_world):  # (a surface holds no eye)
            continue
        p = body_shape_params[i]
        e = wp.quat_rotate_inv(body_rotation[i], eye - body_position[i])
        inside = bool(False)
        for c in range(body_child_count(hulls, t, p)):  # a compound: any child
            kc, pc, xc, qc = body_child(hulls, t, p, c)
            if shape_contains(kc, pc, wp.quat_rotate_inv(qc, e - xc), hulls):
                inside = True
        if inside:
            v = body_linear_velocity[i]
            if wp.length(v) > body_sleep_threshold[i][0] and wp.dot(body_position[i] - eye, v) >= 0.0:
                inside = False
        if inside:
            wp.atomic_add(inside_count, 0, 1)
            wp.atomic_min(first_inside, 0, i)
