"""The interactive application: a Tk window on the kernel rasterizer with the Bullet book's mouse
and keyboard controls.

``App(world, camera)`` is the controller, and needs no window: it turns mouse and key events
(pixel (0, 0) top-left, keys as Tk keysyms) into the book's picking, shooting and destroying, camera
moves and debug-draw toggles; ``update(elapsed)`` feeds real time to ``world.step(elapsed,
max_substeps, fixed_dt)`` (the accumulator, and its spiral-of-death guard: a slow frame drops time
instead of running ever more steps); ``frame()`` is the picture: the bodies at their interpolated
poses (``wb.render(..., interpolated=True)``, as the book's motion states), the world's debug lines
(at the simulated pose, as Bullet's debugDrawWorld) and the HUD. ``run()`` opens the window
(tkinter, imported there and only there) and blits each frame into it until it is closed.

The HUD is a 2-D text pass: Pillow's ImageDraw writes its lines once per refresh (4 times a second)
into a small translucent box, which each frame blends into its top-left corner.

Reset (R): with ``scene`` (a callable that builds a scene into a World, such as a ``wb.scenes``
builder) a new World with the old one's settings and debug mode gets a fresh copy of the scene
(``app.world`` is then that new world); without it, the snapshot taken at construction comes back
into the same world: bodies created since are destroyed, bodies destroyed since are created again
(shape, mass, color, friction, restitution, damping, filters, sleeping thresholds; not their
constraints), and every snapshot body gets its pose, velocities and activation state back.

Errors: bad buttons, modifiers, coordinates, sizes or times raise ``InvalidArgumentError``; an
unknown key is ignored, a key that is not a string raises; ``run()`` without a display (or without
tkinter) raises ``NoDisplayError``.
"""

import math
import time
from collections import deque

import numpy as np

from . import debug_draw
from . import validation as _v
from .camera import Camera
from .errors import InvalidArgumentError, WarpbodyError
from .picking import Picker
from .render import render

ORBIT_DEG_PER_PX = 0.4  # mouse orbit
KEY_ORBIT_DEG = 5.0  # arrow keys
ZOOM_STEP = 0.9  # distance factor per wheel notch or Z press (X: its inverse)
HUD_REFRESH_S = 0.25  # the HUD's numbers change at most this often (readable, and cheap)
HUD_ALPHA = 150  # of the HUD box's black background, 0..255
FPS_WINDOW = 30  # frames the fps figure averages over

BUTTONS = ("left", "middle", "right")
MODIFIERS = ("shift", "alt", "control")
DEBUG_KEYS = {"w": debug_draw.DBG_DRAW_WIREFRAME, "b": debug_draw.DBG_DRAW_AABB,
              "c": debug_draw.DBG_DRAW_CONTACT_POINTS, "j": debug_draw.DBG_DRAW_CONSTRAINTS}
DEBUG_NAMES = {debug_draw.DBG_DRAW_WIREFRAME: "wireframe", debug_draw.DBG_DRAW_AABB: "aabb",
               debug_draw.DBG_DRAW_CONTACT_POINTS: "contacts", debug_draw.DBG_DRAW_CONSTRAINTS: "constraints"}
# (what, does): the README's table and the H overlay
CONTROLS = (
    ("left drag", "pick a dynamic body and carry it; release lets go"),
    ("right click", "shoot a box toward the cursor"),
    ("middle drag, Alt+left drag", "orbit the camera"),
    ("Shift+middle drag", "pan"),
    ("wheel; Z, X", "zoom in, out"),
    ("arrow keys", "orbit"),
    ("D", "destroy the body under the cursor"),
    ("W, B, C, J", "wireframe, AABBs, contact points, constraints"),
    ("Space; S", "pause; one step while paused"),
    ("R", "reset the scene"),
    ("H", "this key list"),
    ("Esc, Q", "quit"),
)


class NoDisplayError(WarpbodyError):
    """``App.run()`` cannot open a window: no display (``DISPLAY`` unset or unreachable) or no
    tkinter in this Python."""


class App:
    """The interactive application's controller (see the module docstring); ``run()`` opens the
    window.

    Args:
        world, camera: the wb.World shown and the wb.Camera it is seen through (the window has the
            camera's size; the controls move it).
        fixed_dt, max_substeps: what ``update(elapsed)`` passes to ``world.step``.
        scene: a callable building the scene into a World, for R (None: R restores the snapshot
            taken here).
        hud: draw the HUD into ``frame()``.
    """

    def __init__(self, world, camera, fixed_dt=1.0 / 60.0, max_substeps=10, scene=None, hud=True):
        from .world import World

        if not isinstance(world, World):
            raise InvalidArgumentError(f"App: world must be a wb.World, got {world!r}")
        if not isinstance(camera, Camera):
            raise InvalidArgumentError(f"App: camera must be a wb.Camera, got {camera!r}")
        if scene is not None and not callable(scene):
            raise InvalidArgumentError(f"App: scene must be a callable that builds a scene into a World, got {scene!r}")
        self.fixed_dt = _v.positive(fixed_dt, "fixed_dt")
        self.max_substeps = _v.integer(max_substeps, "max_substeps", lo=1)
        self.hud = _flag(hud, "hud")
        self._world, self.camera, self._scene = world, camera, scene
        self._snapshot = None if scene is not None else _Snapshot(world)
        self.picker = Picker(world, camera)
        self.paused = False
        self.show_help = False
        self.quit_requested = False
        self._drag = None  # (mode, button, last x, last y) while a button drags
        self._step_ms = self._render_ms = self._hud_ms = self._blit_ms = 0.0  # smoothed, for the HUD
        self._last_ms = {"step": 0.0, "render": 0.0, "hud": 0.0, "blit": 0.0}  # the last frame's, raw
        self._frame_times = deque(maxlen=FPS_WINDOW)
        self._hud_text, self._hud_at, self._hud_overlay = None, -math.inf, None

    @classmethod
    def from_scene(cls, name, width=640, height=480, **kwargs):
        """An App on a fresh World holding the scene ``name`` of ``SCENES`` (chapter4, stack,
        dominoes, pile, picking, joints), seen from that scene's camera; R rebuilds the scene.
        Other keyword arguments go to ``App``."""
        if not isinstance(name, str) or name not in SCENES:
            raise InvalidArgumentError(f"unknown scene name {name!r:.60}; the scenes are {', '.join(SCENES)}")
        from .world import World

        spec = SCENES[name]
        world = World()
        spec.build(world)
        return cls(world, spec.camera(width, height), scene=spec.build, **kwargs)

    @property
    def world(self):
        """The world shown (a new one after R when the App has a ``scene`` builder)."""
        return self._world

    @property
    def hud(self):
        """Whether ``frame()`` draws the HUD (a bool)."""
        return self._hud

    @hud.setter
    def hud(self, value):
        self._hud = _flag(value, "hud")

    @property
    def paused(self):
        """Whether ``update`` skips the steps (Space toggles it; a bool)."""
        return self._paused

    @paused.setter
    def paused(self, value):
        self._paused = _flag(value, "paused")

    @property
    def fixed_dt(self):
        """[s] the fixed step ``update`` passes to ``world.step`` (> 0)."""
        return self._fixed_dt

    @fixed_dt.setter
    def fixed_dt(self, value):
        self._fixed_dt = _v.positive(value, "fixed_dt")

    @property
    def max_substeps(self):
        """The most fixed steps one ``update`` takes (>= 1; the spiral-of-death guard)."""
        return self._max_substeps

    @max_substeps.setter
    def max_substeps(self, value):
        self._max_substeps = _v.integer(value, "max_substeps", lo=1)

    # ---- mouse ---------------------------------------------------------------------------
    def mouse_press(self, button, x, y, modifiers=()):
        """A button went down at pixel (x, y): left picks (Alt+left orbits), right shoots, middle
        orbits (Shift+middle pans). ``modifiers``: any of "shift", "alt", "control"."""
        button, mods = _button(button), _modifiers(modifiers)
        x, y = self._point(x, y)
        if button == "right":
            self._world.shoot_box(self.camera, x, y)
            return
        if button == "left" and "alt" not in mods:
            self._drag = ("pick", button, x, y)
            self.picker.pick(x, y)  # None on the sky or a static body: nothing happens
        else:
            self._drag = ("pan" if button == "middle" and "shift" in mods else "orbit", button, x, y)

    def mouse_move(self, x, y):
        """The cursor moved to pixel (x, y): a held body's pivot follows it at its picked
        distance; an orbit or pan follows the motion."""
        x, y = self._point(x, y)
        if self._drag is None:
            return
        mode, button, x0, y0 = self._drag
        self._drag = (mode, button, x, y)
        if mode == "pick":
            self.picker.drag(x, y)
        elif mode == "orbit":
            self.camera.orbit(yaw=-(x - x0) * ORBIT_DEG_PER_PX, pitch=(y - y0) * ORBIT_DEG_PER_PX)
        else:
            self._pan(x - x0, y - y0)

    def mouse_release(self, button, x, y):
        """A button went up: a held body is let go (it may sleep again); a drag ends."""
        button = _button(button)
        self.mouse_move(x, y)
        if self._drag is not None and self._drag[1] == button:
            if self._drag[0] == "pick":
                self.picker.release()
            self._drag = None

    def scroll(self, delta, x, y):
        """The wheel turned ``delta`` notches (> 0: away from the user) at (x, y): zoom in."""
        delta = _v.scalar(delta, "scroll delta")
        self._point(x, y)
        factor = math.exp(min(max(delta * math.log(ZOOM_STEP), -700.0), 700.0))  # ZOOM_STEP ** delta, no overflow
        if not 1e-9 < factor * self.camera.distance < _v.MAX_LENGTH:  # the eye neither on the target nor past 1e18 m
            raise InvalidArgumentError(f"scroll delta {delta:g} zooms the camera out of range (factor {factor:.4g})")
        self.camera.zoom(factor)

    def _point(self, x, y):
        return _v.scalar(x, "x"), _v.scalar(y, "y")

    def _pan(self, dx, dy):
        """Move eye and target so that the point looked at follows the cursor."""
        right, up, _ = self.camera.basis
        per_px = 2.0 * self.camera.distance * self.camera.tan_half_fov[1] / self.camera.height
        shift = (-dx * right + dy * up) * per_px
        self.camera.look_at(position=self.camera.position + shift, target=self.camera.target + shift)

    # ---- keys ----------------------------------------------------------------------------
    def key_press(self, key, x, y):
        """A key (a Tk keysym: "d", "space", "Left", ...) went down with the cursor at (x, y).
        Keys without a binding are ignored; returns whether the key did something."""
        if not isinstance(key, str):
            raise InvalidArgumentError(f"key must be a Tk keysym string such as 'd' or 'Left', got {key!r}")
        x, y = self._point(x, y)
        k = key.lower() if len(key) == 1 else key
        if k in DEBUG_KEYS:
            self._world.toggle_debug_flag(DEBUG_KEYS[k])
        elif k == "d":
            self.destroy_at(x, y)
        elif k == "space":
            self.paused = not self.paused
        elif k == "s":
            if self.paused:
                self._timed_step(self.fixed_dt, 1)
        elif k == "r":
            self.reset()
        elif k == "h":
            self.show_help = not self.show_help
        elif k in ("Escape", "q"):
            self.quit_requested = True
        elif k in ("Left", "Right"):
            self.camera.orbit(yaw=KEY_ORBIT_DEG if k == "Left" else -KEY_ORBIT_DEG)
        elif k in ("Up", "Down"):
            self.camera.orbit(pitch=KEY_ORBIT_DEG if k == "Up" else -KEY_ORBIT_DEG)
        elif k in ("z", "x"):
            self.camera.zoom(ZOOM_STEP if k == "z" else 1.0 / ZOOM_STEP)
        else:
            return False
        self._hud_at = -math.inf  # show the change now
        return True

    def destroy_at(self, x, y):
        """D: destroy the dynamic body under pixel (x, y) (static bodies are never destroyed;
        its neighbours wake). A held body that is destroyed is let go first. Returns whether a
        body was destroyed."""
        x, y = _v.scalar(x, "x"), _v.scalar(y, "y")
        hit = self._world.ray_test(*self.camera.picking_ray(x, y), exclude_static=True)
        if not hit:
            return False
        if self.picker.is_holding and self.picker.body == hit.body:
            self.picker.release()
            if self._drag is not None and self._drag[0] == "pick":
                self._drag = None
        self._world.destroy_body(hit.body)
        return True

    # ---- time, reset, size ---------------------------------------------------------------
    def update(self, elapsed):
        """Advance by ``elapsed`` [s] of real time: ``world.step(elapsed, max_substeps,
        fixed_dt)`` unless paused. Returns the fixed steps taken (at most ``max_substeps``)."""
        elapsed = _v.non_negative(elapsed, "elapsed")
        if self.paused:
            return 0
        return self._timed_step(elapsed, self.max_substeps)

    def _timed_step(self, dt, max_substeps):
        t0 = time.perf_counter()
        n = self._world.step(dt, max_substeps, self.fixed_dt)
        ms = (time.perf_counter() - t0) * 1e3
        self._last_ms["step"] = ms
        if n:
            self._step_ms = _smooth(self._step_ms, ms / n)
        return n

    def reset(self):
        """R: a fresh copy of the scene (see the module docstring); the camera stays."""
        self.picker.release()
        self._drag = None
        if self._scene is None:
            self._snapshot.restore(self._world)
            return
        from .world import World

        old = self._world
        mode = old.get_debug_mode()
        sleeping = old.sleeping
        if mode & debug_draw.DBG_NO_DEACTIVATION and old.viz.sleeping_before_no_deactivation is not None:
            sleeping = old.viz.sleeping_before_no_deactivation
        world = World(gravity=old.gravity, device=old.device.alias, solver_substeps=old.solver_substeps,
                      use_graph=old.uses_graph, sleeping=sleeping)
        world.deactivation_time = old.deactivation_time
        world.solver_iterations = old.solver_iterations
        self._scene(world)
        world.set_debug_mode(mode)
        self._world = world
        self.picker = Picker(world, self.camera)

    def resize(self, width, height):
        """The window's new size [px]: the camera's image follows."""
        w = _v.integer(width, "width", lo=1, what="a positive integer number of pixels")
        h = _v.integer(height, "height", lo=1, what="a positive integer number of pixels")
        self.camera.width, self.camera.height = w, h
        self._hud_at = -math.inf

    # ---- the picture ---------------------------------------------------------------------
    def frame(self):
        """The picture now: an H × W × 4 uint8 RGBA image of the interpolated poses, the debug
        lines of the world's mode and (``hud``) the HUD."""
        t0 = time.perf_counter()
        image = render(self._world, self.camera, interpolated=True)
        t1 = time.perf_counter()
        self._last_ms["render"] = (t1 - t0) * 1e3
        self._render_ms = _smooth(self._render_ms, self._last_ms["render"])
        self._last_ms["hud"] = 0.0
        if self.hud:
            self._draw_hud(image, t1)
            self._last_ms["hud"] = (time.perf_counter() - t1) * 1e3
            self._hud_ms = _smooth(self._hud_ms, self._last_ms["hud"])
        self._frame_times.append(t0)
        return image

    @property
    def fps(self):
        """Frames per second over the last FPS_WINDOW ``frame()`` calls (0 before two)."""
        t = self._frame_times
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0

    @property
    def timings_ms(self):
        """{"step": per fixed step, "render", "hud", "blit": per frame} [ms], smoothed over the
        last frames (what the HUD shows); blit is the window's (0 without one)."""
        return {"step": self._step_ms, "render": self._render_ms, "hud": self._hud_ms, "blit": self._blit_ms}

    @property
    def last_timings_ms(self):
        """{"step": the last update's steps together, "render", "hud", "blit": the last frame's}
        [ms], unsmoothed (for benchmarks)."""
        return dict(self._last_ms)

    def contact_count(self):
        """Contact points of the last fixed step (a cheap count, without copying them)."""
        cb = self._world.contacts_buffers
        n = int(cb.pair_count.numpy()[0])
        return int(cb.manifold_point_count.numpy()[:n].sum()) if n else 0

    def hud_lines(self):
        """The HUD's text now, one string a line (with the key list while H is on)."""
        w = self._world
        on = [name for flag, name in DEBUG_NAMES.items() if w.get_debug_mode() & flag]
        lines = [f"fps {self.fps:5.1f}   step {self._step_ms:5.2f} ms   render {self._render_ms:5.2f} ms",
                 f"bodies {w.body_count}   awake {w.awake_count}   contacts {self.contact_count()}",
                 "debug: " + (" ".join(on) if on else "off")]
        if self.paused:
            lines.append("PAUSED (Space: run, S: step)")
        if self.show_help:
            lines += [f"{what}: {does}" for what, does in CONTROLS]
        else:
            lines.append("H: keys")
        return lines

    def _draw_hud(self, image, now):
        if now - self._hud_at >= HUD_REFRESH_S:
            self._hud_at = now
            text = (self.camera.height, "\n".join(self.hud_lines()))  # the font follows the height
            if text != self._hud_text:
                self._hud_text = text
                self._hud_overlay = _hud_overlay(text[1].split("\n"), self.camera.height)
        premultiplied, inverse_alpha, scratch = self._hud_overlay
        h, w = min(premultiplied.shape[0], image.shape[0]), min(premultiplied.shape[1], image.shape[1])
        region, out = image[:h, :w], scratch[:h, :w]
        # out = (src · a + dst · (255 - a)) / 255 in fixed point (all four channels: contiguous rows)
        np.multiply(region, inverse_alpha[:h, :w], out=out)
        np.add(out, premultiplied[:h, :w], out=out)
        np.right_shift(out, 8, out=out)
        np.copyto(region, out, casting="unsafe")

    # ---- the window ----------------------------------------------------------------------
    def run(self, title="warpbody", max_fps=60.0):
        """Open the Tk window and run until it is closed (or Esc / Q): each tick feeds the real
        time since the last one to ``update``, draws ``frame()`` and blits it (at most
        ``max_fps`` frames a second). Raises NoDisplayError without a display or tkinter."""
        if not isinstance(title, str):
            raise InvalidArgumentError(f"title must be a str, got {title!r:.60}")
        window = Window(self, title, _v.positive(max_fps, "max_fps"))
        window.mainloop()


class Window:
    """The Tk window of an App: a label showing its frames, the mouse and keys bound to it.
    Made by ``App.run``; ``blit`` and ``pump`` serve benchmarks that drive the loop themselves."""

    def __init__(self, app, title="warpbody", max_fps=60.0):
        try:
            import tkinter
            from PIL import ImageTk
        except ImportError as e:
            raise NoDisplayError(f"the window needs tkinter (and Pillow's ImageTk): {e}") from e
        self.app, self.max_fps = app, _v.positive(max_fps, "max_fps")
        try:
            self.root = tkinter.Tk()
        except tkinter.TclError as e:
            raise NoDisplayError(f"cannot open a window: {e} (is DISPLAY set? headless: run under Xvfb, "
                                 "or use App.frame() without a window)") from None
        self._tk, self._image_tk = tkinter, ImageTk
        self.root.title(str(title))
        self.root.configure(bg="black")  # what a resize shows until the next frame
        cam = app.camera
        self.root.geometry(f"{cam.width}x{cam.height}")
        self.label = tkinter.Label(self.root, bd=0, highlightthickness=0, padx=0, pady=0, bg="black")
        self.label.pack(fill="both", expand=True)
        self.photo = None
        self._new_photo(cam.width, cam.height)
        self._last = None
        self.error = None  # an exception a callback raised: it ends the window and mainloop raises it
        self.root.report_callback_exception = self._callback_error
        self._bind()

    def _callback_error(self, kind, value, traceback):
        if self.error is None:
            self.error = value
        self.close()

    def _new_photo(self, width, height):
        from PIL import Image

        self.photo = self._image_tk.PhotoImage(Image.new("RGBA", (width, height)))
        self.label.configure(image=self.photo)

    def _bind(self):
        lb, app = self.label, self.app
        names = {1: "left", 2: "middle", 3: "right"}

        def mods(e):  # X11: Shift 0x1, Control 0x4, Mod1 (Alt) 0x8; Windows: Alt 0x20000
            return [m for m, bit in (("shift", 0x1), ("control", 0x4), ("alt", 0x8 | 0x20000)) if e.state & bit]

        def press(e):
            if e.num in names:
                app.mouse_press(names[e.num], e.x + 0.5, e.y + 0.5, mods(e))

        def release(e):
            if e.num in names:
                app.mouse_release(names[e.num], e.x + 0.5, e.y + 0.5)

        lb.bind("<ButtonPress>", press)
        lb.bind("<ButtonRelease>", release)
        lb.bind("<Motion>", lambda e: app.mouse_move(e.x + 0.5, e.y + 0.5))
        lb.bind("<Button-4>", lambda e: app.scroll(1, e.x + 0.5, e.y + 0.5))  # X11's wheel
        lb.bind("<Button-5>", lambda e: app.scroll(-1, e.x + 0.5, e.y + 0.5))
        lb.bind("<MouseWheel>", lambda e: app.scroll(e.delta / 120.0, e.x + 0.5, e.y + 0.5))
        lb.bind("<Configure>", self._configure)
        self.root.bind("<KeyPress>", self._key)
        self.root.protocol("WM_DELETE_WINDOW", self.close)

    def _key(self, e):
        # the pointer's place now: a key event's own x, y is not reliable on every platform
        x = self.label.winfo_pointerx() - self.label.winfo_rootx()
        y = self.label.winfo_pointery() - self.label.winfo_rooty()
        self.app.key_press(e.keysym, x + 0.5, y + 0.5)
        if self.app.quit_requested:
            self.close()

    def _configure(self, e):
        cam = self.app.camera
        if e.width > 1 and e.height > 1 and (e.width, e.height) != (cam.width, cam.height):
            self.app.resize(e.width, e.height)

    def blit(self, image):
        """Show an H × W × 4 uint8 image (a new photo when the size changed) and redraw; returns the
        ms it took."""
        from PIL import Image

        t0 = time.perf_counter()
        h, w = image.shape[:2]
        if (self.photo.width(), self.photo.height()) != (w, h):
            self._new_photo(w, h)
        self.photo.paste(Image.frombuffer("RGBA", (w, h), np.ascontiguousarray(image), "raw", "RGBA", 0, 1))
        self.root.update_idletasks()  # the redraw: the frame reaches the X server now, inside the timing
        ms = (time.perf_counter() - t0) * 1e3
        self.app._blit_ms = _smooth(self.app._blit_ms, ms)
        self.app._last_ms["blit"] = ms
        return ms

    def pump(self):
        """Process the window's pending events and redraws once."""
        self.root.update()

    def tick(self):
        """One frame: update by the real time since the last tick, draw, blit."""
        now = time.perf_counter()
        elapsed = 0.0 if self._last is None else now - self._last
        self._last = now
        self.app.update(elapsed)
        self.blit(self.app.frame())
        return now

    def _loop(self):
        if self.root is None:
            return
        started = self.tick()
        if self.app.quit_requested:
            self.close()
            return
        spent_ms = (time.perf_counter() - started) * 1e3
        self.root.after(max(1, int(1000.0 / self.max_fps - spent_ms)), self._loop)

    def mainloop(self):
        """Run the frames until the window closes; an exception raised in a frame or an event
        handler (Ctrl+C included) closes the window and is raised here."""
        self.root.after(0, self._loop)
        self.root.mainloop()
        if self.error is not None:
            raise self.error

    def close(self):
        """Close the window (ends ``mainloop``)."""
        if self.root is not None:
            root, self.root = self.root, None
            root.destroy()


class _Snapshot:
    """What R restores without a scene builder: every body as the App found it."""

    FIELDS = ("position", "rotation", "linear_velocity", "angular_velocity", "color", "mass", "friction",
              "restitution", "linear_damping", "angular_damping", "collision_group", "collision_mask",
              "sleep_threshold")

    def __init__(self, world):
        self.bodies = list(world.bodies)
        slots = [b.index for b in self.bodies]
        self.values = {f: world.bodies_storage.read(f, slots) for f in self.FIELDS}
        self.shapes = [b.shape for b in self.bodies]
        self.states = np.array(world.get_activation_states(self.bodies) if self.bodies else [], dtype=np.int64)

    def restore(self, world):
        v = self.values
        known = set(self.bodies)
        extra = [b for b in world.bodies if b not in known]
        if extra:
            world.destroy_bodies(extra)
        gone = [i for i, b in enumerate(self.bodies) if not b.is_valid]
        if gone:  # R only: a loop over the bodies to bring back is fine here
            made = world.create_bodies(
                [self.shapes[i] for i in gone], masses=v["mass"][gone], positions=v["position"][gone],
                rotations=v["rotation"][gone], colors=v["color"][gone], friction=v["friction"][gone],
                restitution=v["restitution"][gone], collision_group=v["collision_group"][gone].astype(np.int64),
                collision_mask=v["collision_mask"][gone].astype(np.int64))
            for i, body in zip(gone, made):
                body.linear_damping, body.angular_damping = v["linear_damping"][i], v["angular_damping"][i]
                if v["mass"][i] > 0:
                    body.set_sleeping_thresholds(*v["sleep_threshold"][i])
                self.bodies[i] = body
        dyn = np.flatnonzero(v["mass"] > 0)
        if not len(dyn):
            return
        bodies = [self.bodies[i] for i in dyn]
        world.set_positions(bodies, v["position"][dyn])  # a teleport: wakes them, no smear
        world.set_rotations(bodies, v["rotation"][dyn])
        world.set_linear_velocities(bodies, v["linear_velocity"][dyn])
        world.set_angular_velocities(bodies, v["angular_velocity"][dyn])
        for state in np.unique(self.states[dyn]):
            world.set_activation_states([bodies[k] for k in np.flatnonzero(self.states[dyn] == state)], int(state))


# ---- scenes ------------------------------------------------------------------------------
class SceneSpec:
    """A scene of the application: ``build(world)`` adds its bodies; ``camera(width, height)``
    looks at ``target`` from ``distance`` along ``view`` (from the target towards the eye)."""

    def __init__(self, build, target, distance, view, doc):
        self.build, self.target, self.distance, self.view, self.doc = build, target, distance, view, doc

    def camera(self, width=640, height=480):
        """The scene's camera, at ``width`` × ``height`` px."""
        view = np.asarray(self.view, dtype=np.float64)
        eye = np.asarray(self.target) + self.distance * view / np.linalg.norm(view)
        return Camera(position=eye, target=self.target, fov_y=45.0, width=width, height=height)


def _stack(world):
    from . import scenes

    tower = scenes.tower(world, 20, origin=(-6.0, 0.0, 0.0))
    scenes.pyramid(world, 20, origin=(12.0, 0.0, 0.0), with_ground=False)
    return tower


def _dominoes(world):
    from . import scenes

    s = scenes.dominoes(world, 40)
    first = s.dynamic[0]
    first.apply_impulse((0.12, 0.0, 0.0), point=first.position + (0.0, 0.45, 0.0))  # the push
    return s


def _pile(world):
    from . import scenes

    return scenes.pile(world, 1000)


def _picking(world):
    """The picking example's two boxes on the ground, 4 m apart."""
    from . import scenes
    from .shapes import Box

    scenes.ground(world)
    world.create_body(Box((0.5,) * 3), mass=1.0, color=scenes.RED, position=(-2.0, 0.5, 0.0))
    world.create_body(Box((0.5,) * 3), mass=1.0, color=scenes.BLUE, position=(2.0, 0.5, 0.0))


def _joints(world):
    """A 12 × 12 sheet of spheres on point-to-point joints, pinned along one edge, over a ground."""
    from . import scenes

    scenes.ground(world)
    return scenes.joint_grid(world, n=12, spacing=0.3, radius=0.1, height=5.0)


def _chapter4(world):
    from . import scenes

    return scenes.chapter4(world)


SCENES = {
    "chapter4": SceneSpec(_chapter4, (1.0, 1.0, 0.0), 14.0, (0.3, 0.35, 1.0),
                          "the Bullet book's chapter 4: a red and a blue box dropped on the ground"),
    "stack": SceneSpec(_stack, (6.0, 8.0, 0.0), 42.0, (0.15, 0.3, 1.0),
                       "a tower of 20 boxes and a pyramid of 210"),
    "dominoes": SceneSpec(_dominoes, (11.7, 0.5, 0.0), 24.0, (0.15, 0.5, 1.0),
                          "a row of 40 dominoes, the first one pushed"),
    "pile": SceneSpec(_pile, (0.0, 3.0, 0.0), 34.0, (0.3, 2.4, 1.0),
                      "1000 boxes rained into a walled pen"),
    "picking": SceneSpec(_picking, (0.0, 1.0, 0.0), 9.0, (0.0, 0.3, 1.0),
                         "two boxes to pick up and stack"),
    "joints": SceneSpec(_joints, (1.65, 3.0, 1.6), 11.0, (1.0, 0.45, 0.7),
                        "a sheet of 144 spheres on joints, swinging from one edge"),
}


# ---- the command line (examples/app.py and the warpbody-app script) -------------------------
def add_arguments(ap):
    """The application's options on an argparse parser: --scene, --size, --frames, --png,
    --debug, --fixed-dt, --max-substeps, --no-hud. Returns it."""
    ap.add_argument("--scene", choices=list(SCENES), default="chapter4",
                    help="the scene: " + "; ".join(f"{k}: {s.doc}" for k, s in SCENES.items()) + " (default chapter4)")
    ap.add_argument("--size", metavar="WxH", type=image_size, default=(640, 480),
                    help="window (and image) size in pixels (default 640x480)")
    ap.add_argument("--frames", metavar="N", type=int, default=None,
                    help="no window: render N frames headless through the controller (one fixed step each) "
                         "and print their timings")
    ap.add_argument("--png", metavar="PATH", help="save the last frame as a PNG (with --frames, or at quit)")
    ap.add_argument("--debug", metavar="FLAGS", default="",
                    help="debug drawing on at start, comma-separated: " + ", ".join(DEBUG_NAMES.values()))
    ap.add_argument("--fixed-dt", metavar="S", type=float, default=1 / 60, help="fixed step [s] (default 1/60)")
    ap.add_argument("--max-substeps", metavar="N", type=int, default=10,
                    help="most fixed steps per frame; a slower frame drops the rest of its time (default 10)")
    ap.add_argument("--no-hud", action="store_true", help="hide the HUD (fps, timings, counts, flags)")
    return ap


def image_size(text):
    """argparse type of ``--size`` (the app's and the examples'): "640x480" → (640, 480)."""
    import argparse

    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 640x480, got {text!r}") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"the image size must be positive, got {text!r}")
    return w, h


def launch(args):
    """Run the application for parsed ``add_arguments`` options; returns the exit status."""
    import sys

    from .render import save_png

    app = App.from_scene(args.scene, *args.size, fixed_dt=args.fixed_dt, max_substeps=args.max_substeps,
                         hud=not args.no_hud)
    names = {v: k for k, v in DEBUG_NAMES.items()}
    for name in filter(None, (s.strip() for s in args.debug.split(","))):
        if name not in names:
            print(f"unknown debug flag {name!r}; the flags are {', '.join(names)}", file=sys.stderr)
            return 2
        app.world.toggle_debug_flag(names[name])
    if args.frames is not None:
        n, image, sums, t0 = max(args.frames, 1), None, dict.fromkeys(("step", "render", "hud"), 0.0), time.perf_counter()
        for _ in range(n):
            app.update(app.fixed_dt)
            image = app.frame()
            for k in sums:
                sums[k] += app.last_timings_ms[k] / n
        ms = (time.perf_counter() - t0) * 1e3 / n
        print(f"{args.scene}: {n} frames of {args.size[0]}x{args.size[1]}, {app.world.body_count} bodies, {ms:.1f} ms "
              f"per frame (step {sums['step']:.2f}, render {sums['render']:.2f}, hud {sums['hud']:.2f}; the first "
              "frames load the kernels: bench/app.py times warm ones)")
    else:
        try:
            app.run(title=f"warpbody: {args.scene}")
        except NoDisplayError as e:
            print(f"warpbody-app: {e}", file=sys.stderr)
            return 1
        image = app.frame() if args.png else None
    if args.png:
        save_png(image, args.png)
        print(f"wrote {args.png}")
    return 0


def main(argv=None):
    """The ``warpbody-app`` console script."""
    import argparse

    ap = argparse.ArgumentParser(prog="warpbody-app", description="warpbody's interactive application: "
                                 "a window on a scene with the Bullet book's mouse and keyboard controls")
    return launch(add_arguments(ap).parse_args(argv))


# ---- helpers -----------------------------------------------------------------------------
def _button(button):
    if button not in BUTTONS:
        raise InvalidArgumentError(f"button must be one of {', '.join(BUTTONS)}, got {button!r}")
    return button


def _modifiers(modifiers):
    if isinstance(modifiers, str):
        modifiers = (modifiers,)
    try:
        mods = set(modifiers)
    except TypeError:
        raise InvalidArgumentError(f"modifiers must be a collection of {', '.join(MODIFIERS)}, got {modifiers!r}") from None
    bad = [m for m in mods if m not in MODIFIERS]
    if bad:
        raise InvalidArgumentError(f"modifiers must be among {', '.join(MODIFIERS)}, got {bad[0]!r}")
    return mods


def _flag(value, name):
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"{name} must be a bool, got {value!r}")
    return bool(value)


def _smooth(old, new, k=0.1):
    """An exponential moving average; the first sample is taken as it is."""
    return new if old == 0.0 else old + k * (new - old)


_FONTS = {}


def _font(size):
    from PIL import ImageFont

    if size not in _FONTS:
        try:
            _FONTS[size] = ImageFont.load_default(size=size)  # Pillow >= 10.1: a scalable font
        except TypeError:
            _FONTS[size] = ImageFont.load_default()
    return _FONTS[size]


def _hud_overlay(lines, image_height):
    """(premultiplied color, inverse alpha, scratch): uint16 (h, w, 4) each, of the HUD box (white
    text on translucent black, sized to its text; the font scales with the image height), both
    scaled by 256 / 255 so that a shift by 8 divides by 255; alpha stays 255."""
    from PIL import Image, ImageDraw

    font = _font(int(np.clip(round(image_height / 36), 10, 16)))
    probe = ImageDraw.Draw(Image.new("L", (1, 1)))
    boxes = [probe.textbbox((0, 0), line or " ", font=font) for line in lines]
    line_h = max(b[3] for b in boxes) + 3
    pad = 5
    w = max(b[2] for b in boxes) + 2 * pad
    h = line_h * len(lines) + 2 * pad - 3
    box = Image.new("RGBA", (w, h), (0, 0, 0, HUD_ALPHA))
    draw = ImageDraw.Draw(box)
    for i, line in enumerate(lines):
        draw.text((pad, pad + i * line_h), line, fill=(255, 255, 255, 255), font=font)
    a = np.asarray(box).astype(np.float64)
    alpha = a[:, :, 3:4] / 255.0
    premultiplied = np.zeros(a.shape, np.uint16)
    premultiplied[:, :, :3] = np.round(a[:, :, :3] * alpha * 256.0)
    inverse = np.full(a.shape, 256, np.uint16)  # the alpha channel: 255 · 256 >> 8 = 255
    inverse[:, :, :3] = np.round((1.0 - alpha) * 256.0)
    return premultiplied, inverse, np.empty(a.shape, np.uint16)

