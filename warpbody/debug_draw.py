"""Debug drawing, as Bullet's btIDebugDraw (kernels/debug_draw.py).

The lines come from kernels into dense arrays (``World.debug_lines(flags)``); the Python drawer
interface (``World.set_debug_drawer`` + ``World.debug_draw_world``) replays those arrays through
``draw_line`` / ``draw_contact_point`` for code written against Bullet's callbacks.

What each mode flag draws (values are Bullet's ``btIDebugDraw::DebugDrawModes``):

==========================  =====  ===============================================================
flag                        value  lines
==========================  =====  ===============================================================
DBG_DRAW_WIREFRAME          1      box edges; 3 great circles per sphere; capsule and cylinder
                                   rims + 4 side lines (+ 2 arcs per capsule cap); a 20 m grid of
                                   11 × 11 lines for a plane, around its point nearest the origin.
                                   Colored by activation state (below)
DBG_DRAW_AABB               2      the tight world AABB of the current pose, red (no speculative
                                   margin, no sweep: the broadphase's boxes are larger); none for
                                   planes (unbounded)
DBG_DRAW_CONTACT_POINTS     8      per contact of ``World.contacts()``: point → point + n_b ·
                                   CONTACT_NORMAL_LENGTH, yellow, where n_b is Bullet's
                                   normalWorldOnB: out of body b, towards a (= -contacts().normal)
DBG_NO_DEACTIVATION         16     draws nothing: while set, deactivation is off (``world.sleeping
                                   = False``), as Bullet; clearing it restores the previous setting
DBG_DRAW_CONSTRAINTS        2048   each joint's frames (A bright, B dark, RGB = xyz; 0.6 × the
                                   smaller joined body's largest half extent, 0.3 m for a 0.5 m
                                   box) and the pivot gap (magenta); appended after the contacts
DBG_DRAW_CONSTRAINT_LIMITS  4096   limited linear axes' travel, a limited twist's arc (yellow, radius
                                   0.5 × that size); both
                                   counted, scanned and written per joint as the body lines are
DBG_DRAW_NORMALS            16384  outward face normals, 1 m, yellow: 6 per box, the 2 caps of a
                                   cylinder, 1 per plane (curved surfaces have none)
DBG_DRAW_FRAMES             32768  each body's axes, x red, y green, z blue (drawTransform); each
                                   2 × the shape's half extent along it, so that half of it lies
                                   outside the shape whatever its size (1 m for a plane)
==========================  =====  ===============================================================

Activation colors (btCollisionWorld::debugDrawWorld): active white, island sleeping green, wants
deactivation cyan, disable deactivation red, disable simulation yellow, other grey (0.3); static
bodies green. Lines use the current pose (``body.position``), not the interpolated one.

Images (``wb.render``, ``wb.Recorder``) draw the world's debug mode by default; see
warpbody/render.py for line width, depth bias, outlines and lines on top.

Buffers (B = body capacity, P = pair capacity, L = line capacity, grown to fit):

==================  ====  =====  ================================================================
buffer              shape dtype  meaning
==================  ====  =====  ================================================================
body_line_count     (B,)  int32  lines of each body for the flags
body_line_scan      (B,)  int32  inclusive scan: body i writes lines [scan[i] - count[i], scan[i])
contact_line_count  (P,)  int32  contact points of each pair this step (0 past pair_count)
contact_line_scan   (P,)  int32  inclusive scan of it
joint_line_count    (J,)  int32  lines of each joint for the flags (made per call: joints are few)
joint_line_scan     (J,)  int32  inclusive scan of it
line_start/_end     (L,)  vec3   m, world-space end points: body lines (per body: AABB, wireframe,
                                 frames, normals), then contact lines, then constraint lines
line_color          (L,)  vec3   RGB in [0, 1]
==================  ====  =====  ================================================================
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from . import validation as _v
from .errors import InvalidArgumentError
from .kernels import debug_draw as k
from .launch import grid_threads, last_value

if TYPE_CHECKING:
    from .world import World

import enum  # noqa: E402  (kept with the flags it serves)


class DebugDrawModes(enum.IntFlag):
    """Bullet's btIDebugDraw::DebugDrawModes that warpbody draws, same values (the table above).
    Members are ints and combine with ``|``; a mode prints by name (``str(wb.DBG_DRAW_WIREFRAME |
    wb.DBG_DRAW_AABB) == "DBG_DRAW_WIREFRAME|DBG_DRAW_AABB"``). Bullet's other bits (text,
    profiling, solver switches) draw nothing here: a mode with one of them is refused by name."""

    DBG_NO_DEBUG = 0
    DBG_DRAW_WIREFRAME = 1
    DBG_DRAW_AABB = 2
    DBG_DRAW_CONTACT_POINTS = 8
    DBG_NO_DEACTIVATION = 16
    DBG_DRAW_CONSTRAINTS = 2048
    DBG_DRAW_CONSTRAINT_LIMITS = 4096
    DBG_DRAW_NORMALS = 16384
    DBG_DRAW_FRAMES = 32768

    def __str__(self):
        v = int(self)
        names = [m.name for m in type(self).__members__.values() if m.value and v & m.value == m.value]
        rest = v & ~_KNOWN_BITS
        return "|".join(names + ([str(rest)] if rest else [])) or "DBG_NO_DEBUG"

    def __format__(self, spec):  # f"{m}": the names; f"{m:d}", f"{m:x}": the value
        return int.__format__(int(self), spec) if spec[-1:] in tuple("bcdoxXn") else format(str(self), spec)


DBG_NO_DEBUG = DebugDrawModes.DBG_NO_DEBUG
DBG_DRAW_WIREFRAME = DebugDrawModes.DBG_DRAW_WIREFRAME
DBG_DRAW_AABB = DebugDrawModes.DBG_DRAW_AABB
DBG_DRAW_CONTACT_POINTS = DebugDrawModes.DBG_DRAW_CONTACT_POINTS
DBG_NO_DEACTIVATION = DebugDrawModes.DBG_NO_DEACTIVATION
DBG_DRAW_CONSTRAINTS = DebugDrawModes.DBG_DRAW_CONSTRAINTS
DBG_DRAW_CONSTRAINT_LIMITS = DebugDrawModes.DBG_DRAW_CONSTRAINT_LIMITS
DBG_DRAW_NORMALS = DebugDrawModes.DBG_DRAW_NORMALS
DBG_DRAW_FRAMES = DebugDrawModes.DBG_DRAW_FRAMES
_KNOWN_BITS = sum(m.value for m in DebugDrawModes.__members__.values())  # distinct single bits
_FLAG_NAMES = ", ".join(f"{m.name} ({m.value})" for m in DebugDrawModes.__members__.values())
# the bits Bullet defines that warpbody does not draw, named in the refusal
_BULLET_ONLY = {4: "DBG_DrawFeaturesText", 32: "DBG_NoHelpText", 64: "DBG_DrawText", 128: "DBG_ProfileTimings",
                256: "DBG_EnableSatComparison", 512: "DBG_DisableBulletLCP", 1024: "DBG_EnableCCD",
                8192: "DBG_FastWireframe"}

_BODY_FLAGS = DBG_DRAW_WIREFRAME | DBG_DRAW_AABB | DBG_DRAW_NORMALS | DBG_DRAW_FRAMES
CONTACT_NORMAL_LENGTH = 0.3  # m; Bullet draws normal · distance, which is ~0 for a resting contact
CONTACT_COLOR = (1.0, 1.0, 0.0)


class DebugDrawer:
    """Bullet's btIDebugDraw. Subclass it and override ``draw_line``; ``World.debug_draw_world()``
    calls it once per line of ``World.debug_lines()``. Points and colors are float64 numpy (3,)."""

    def draw_line(self, from_, to, color):
        """One line from ``from_`` to ``to`` [m] in RGB ``color`` (override it: Bullet's drawLine)."""
        raise NotImplementedError("override DebugDrawer.draw_line(from_, to, color)")

    def draw_contact_point(self, point, normal, distance, lifetime, color):
        """One contact: ``point`` [m] (midpoint of the two surface points), unit ``normal`` as
        Bullet's ``normalWorldOnB``: out of body b, towards body a (``-World.contacts().normal``,
        which runs from a to b), ``distance`` [m] the separation (< 0: penetration), ``lifetime``
        always 0 (warpbody does not count a point's frames). Draws point → point + normal ·
        CONTACT_NORMAL_LENGTH, the line ``debug_lines`` holds for it."""
        self.draw_line(point, point + np.asarray(normal) * CONTACT_NORMAL_LENGTH, color)

    def report_error_warning(self, text):
        """Bullet's reportErrorWarning: by default a ``wb.WarpbodyWarning``."""
        import warnings

        from .errors import WarpbodyWarning

        warnings.warn(text, WarpbodyWarning, stacklevel=2)

    def draw_3d_text(self, location, text):
        """Text at a world location. No mode warpbody supports draws text yet, so it is never
        called; kept for drawers written against Bullet's interface."""


class DebugLineBuffers:
    """The line buffers of one world (see the module table)."""

    def __init__(self, device):
        self.device = device
        self.body_capacity = self.pair_capacity = self.line_capacity = 0
        self._ensure_lines(256)

    def _ensure_bodies(self, n):
        if n != self.body_capacity:
            self.body_line_count = wp.zeros(n, dtype=int, device=self.device)
            self.body_line_scan = wp.zeros(n, dtype=int, device=self.device)
            self.body_capacity = n

    def _ensure_pairs(self, n):
        if n != self.pair_capacity:
            self.contact_line_count = wp.zeros(n, dtype=int, device=self.device)
            self.contact_line_scan = wp.zeros(n, dtype=int, device=self.device)
            self.pair_capacity = n

    def _ensure_lines(self, n):
        if n <= self.line_capacity:
            return
        cap = max(256, self.line_capacity)
        while cap < n:
            cap *= 2
        self.line_start = wp.zeros(cap, dtype=wp.vec3, device=self.device)
        self.line_end = wp.zeros(cap, dtype=wp.vec3, device=self.device)
        self.line_color = wp.zeros(cap, dtype=wp.vec3, device=self.device)
        self.line_capacity = cap

    def generate(self, world: World, flags: int, world_index: int = -1) -> tuple[int, int, int]:
        """Fill the line buffers for ``flags``; returns (body lines, contact lines, constraint lines).
        ``world_index`` >= 0: the lines of that world and of the shared bodies only (-1: all)."""
        bodies, contacts, d = world.bodies_storage, world.contacts_buffers, self.device
        nb = nc = 0
        if flags & _BODY_FLAGS:
            B = bodies.capacity
            self._ensure_bodies(B)
            threads = grid_threads(d, B)
            wp.launch(k.count_body_lines, dim=threads,
                      inputs=[threads, flags, world_index, bodies.shape_type, bodies.shape_params,
                              bodies.hulls.arrays, bodies.hulls.triangle_arrays, bodies.world],
                      outputs=[self.body_line_count], device=d)
            wp.utils.array_scan(self.body_line_count, self.body_line_scan, inclusive=True)
            nb = last_value(self.body_line_scan)
        if flags & DBG_DRAW_CONTACT_POINTS:
            P = contacts.manifold_point_count.shape[0]
            self._ensure_pairs(P)
            threads = grid_threads(d, P)
            wp.launch(k.count_contact_lines, dim=threads,
                      inputs=[threads, contacts.pair_count, contacts.manifold_point_count, world_index,
                              contacts.pairs, bodies.world],
                      outputs=[self.contact_line_count], device=d)
            wp.utils.array_scan(self.contact_line_count, self.contact_line_scan, inclusive=True)
            nc = last_value(self.contact_line_scan)
        joints, ne = world.joint_storage, 0
        joint_flags = (int(bool(flags & DBG_DRAW_CONSTRAINTS)), int(bool(flags & DBG_DRAW_CONSTRAINT_LIMITS)))
        if joints.count and any(joint_flags):
            joints.sync()  # frames moved since the last step are drawn where they now are
            joint_line_count = wp.zeros(joints.count, dtype=int, device=d)
            joint_line_scan = wp.zeros(joints.count, dtype=int, device=d)
            wp.launch(k.count_joint_lines, dim=joints.count,
                      inputs=[*joint_flags, joints.lower, joints.upper, world_index, joints.bodies, bodies.world],
                      outputs=[joint_line_count], device=d)
            wp.utils.array_scan(joint_line_count, joint_line_scan, inclusive=True)
            ne = last_value(joint_line_scan)
        self._ensure_lines(nb + nc + ne)
        out = [self.line_start, self.line_end, self.line_color]
        if nb:
            threads = grid_threads(d, bodies.capacity)
            wp.launch(k.write_body_lines, dim=threads,
                      inputs=[threads, flags, self.body_line_scan, world_index, bodies.position, bodies.rotation,
                              bodies.shape_type, bodies.shape_params, bodies.hulls.arrays,
                              bodies.hulls.triangle_arrays, bodies.activation_state,
                              bodies.inv_mass, bodies.world],
                      outputs=out, device=d)
        if nc:
            threads = grid_threads(d, self.pair_capacity)
            wp.launch(k.write_contact_lines, dim=threads,
                      inputs=[threads, nb, CONTACT_NORMAL_LENGTH, self.contact_line_scan, contacts.pair_count,
                              contacts.manifold_point_count, contacts.manifold_normal, contacts.contact_point_a,
                              contacts.contact_point_b, world_index, contacts.pairs, bodies.world],
                      outputs=out, device=d)
        if ne:
            wp.launch(k.write_joint_lines, dim=joints.count,
                      inputs=[nb + nc, *joint_flags, joint_line_scan, joints.bodies, joints.frame_a_position,
                              joints.frame_a_rotation, joints.frame_b_position, joints.frame_b_rotation,
                              joints.lower, joints.upper, bodies.position, bodies.rotation, bodies.shape_type,
                              bodies.shape_params, world_index, bodies.world],
                      outputs=out, device=d)
        return nb, nc, ne


def check_mode(mode):
    """A debug mode (a DebugDrawModes combination or its int value) as the plain int the kernels
    take; refuses other types, negative values and bits that name no DebugDrawModes flag."""
    if isinstance(mode, bool) or not isinstance(mode, (int, np.integer)):
        raise InvalidArgumentError(f"debug mode must be an int of DebugDrawModes flags ({_FLAG_NAMES}), got "
                                   f"{mode!r} ({type(mode).__name__})")
    m = int(mode)
    if m < 0:
        raise InvalidArgumentError(f"debug mode must be a combination of {_FLAG_NAMES}; got {m} (negative)")
    unknown = [1 << b for b in range((m & ~_KNOWN_BITS).bit_length()) if (m & ~_KNOWN_BITS) >> b & 1]
    if unknown:
        bits = ", ".join(f"{b} (Bullet's {_BULLET_ONLY[b]}, not drawn by warpbody)" if b in _BULLET_ONLY else str(b)
                         for b in unknown)
        raise InvalidArgumentError(f"debug mode {m} has bits that name no DebugDrawModes flag: {bits}; the flags "
                                   f"are {_FLAG_NAMES}")
    return m


class Viz:
    """A world's viewer state (``world.viz``): what debug drawing and rendering keep between calls.
    Owned by the world; debug_draw.py and render.py read and write it through these fields."""

    __slots__ = ("device", "mode", "drawer", "sleeping_before_no_deactivation", "renderer", "_line_buffers")

    def __init__(self, device):
        self.device = device
        self.mode = DBG_NO_DEBUG  # int of DBG_* flags: what debug_lines() and images draw by default
        self.drawer = None  # the wb.DebugDrawer that debug_draw_world() replays lines through, or None
        self.sleeping_before_no_deactivation = None  # world.sleeping when DBG_NO_DEACTIVATION was set
        self.renderer = None  # warpbody.render.Renderer, made by the first wb.render of the world
        self._line_buffers = None

    @property
    def line_buffers(self):
        """The debug line buffers (made on first use: a world that never draws allocates none)."""
        if self._line_buffers is None:
            self._line_buffers = DebugLineBuffers(self.device)
        return self._line_buffers


def get_debug_mode(world):
    """The debug mode: a ``wb.DebugDrawModes`` (an IntFlag of ``wb.DBG_*``)."""
    return DebugDrawModes(world.viz.mode)  # prints by name; an int to every kernel


def set_debug_mode(world, mode):
    """Bullet's debug mode: an int of ``wb.DBG_*`` flags (see this module's docstring)."""
    mode = check_mode(mode)
    viz = world.viz
    old = viz.mode
    if mode & DBG_NO_DEACTIVATION and not old & DBG_NO_DEACTIVATION:
        viz.sleeping_before_no_deactivation = world.sleeping
        world.sleeping = False
    elif old & DBG_NO_DEACTIVATION and not mode & DBG_NO_DEACTIVATION:
        before = viz.sleeping_before_no_deactivation
        world.sleeping = True if before is None else before
        viz.sleeping_before_no_deactivation = None
    viz.mode = mode


def toggle_debug_flag(world, flag):
    """Flip one ``wb.DBG_*`` flag of the debug mode."""
    set_debug_mode(world, get_debug_mode(world) ^ check_mode(flag))


def world_index_or_all(world, world_index):
    """-1 (every world) for None, else a checked world index (``debug_lines``, ``render``)."""
    return -1 if world_index is None else _v.integer(world_index, "world_index", lo=0, hi=world.num_worlds - 1,
                                                     what=f"a world index in [0, {world.num_worlds - 1}] or None")


def debug_lines(world, flags=None, world_index=None):
    """(starts, ends, colors): float64 numpy (n, 3) each, generated by kernels for ``flags``
    (default: the world's mode): body lines, then contact lines, then constraint lines; with
    ``world_index`` (a ``World(worlds=n)``) those of world k and of the shared bodies only."""
    flags = get_debug_mode(world) if flags is None else check_mode(flags)
    index = world_index_or_all(world, world_index)
    buf = world.viz.line_buffers
    n = sum(buf.generate(world, flags, index))
    return tuple(a.numpy()[:n].astype(np.float64) for a in (buf.line_start, buf.line_end, buf.line_color))


def set_debug_drawer(world, drawer):
    """A ``wb.DebugDrawer`` (or None) for ``debug_draw_world``."""
    if drawer is not None and not isinstance(drawer, DebugDrawer):
        raise InvalidArgumentError(f"the debug drawer must be a wb.DebugDrawer subclass instance, got {drawer!r}")
    world.viz.drawer = drawer


def get_debug_drawer(world):
    """The ``wb.DebugDrawer`` set with ``set_debug_drawer`` (or None)."""
    return world.viz.drawer


def debug_draw_world(world, world_index=None):
    """Bullet's debugDrawWorld: the lines of the world's mode through the drawer's callbacks.
    Returns the number of lines drawn. ``world_index`` (a ``World(worlds=n)``): world k's lines
    and the shared bodies' only, as ``debug_lines``."""
    drawer = world.viz.drawer
    if drawer is None:
        raise InvalidArgumentError("no debug drawer: call world.set_debug_drawer(drawer) first")
    index = world_index_or_all(world, world_index)
    flags = get_debug_mode(world)
    buf = world.viz.line_buffers
    nb, nc, ne = buf.generate(world, flags, index)
    n = nb + nc + ne
    s, e, c = (a.numpy()[:n].astype(np.float64) for a in (buf.line_start, buf.line_end, buf.line_color))
    for i in range(nb):
        drawer.draw_line(s[i], e[i], c[i])
    if nc:
        con = world.contacts()
        if index >= 0:  # the points count_contact_lines kept: of pairs with no body of another world
            owner = world.bodies_storage.world.numpy()
            wa, wb_ = owner[con.body_a], owner[con.body_b]
            keep = ((wa < 0) | (wa == index)) & ((wb_ < 0) | (wb_ == index))
            con = dataclasses.replace(con, **{f.name: getattr(con, f.name)[keep] for f in dataclasses.fields(con)})
        color = np.array(CONTACT_COLOR)
        for i in range(nc):
            drawer.draw_contact_point(con.position[i], -con.normal[i], float(con.separation[i]), 0, color)
    for i in range(nb + nc, n):
        drawer.draw_line(s[i], e[i], c[i])
    return n
