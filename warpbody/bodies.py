"""Bodies: their storage (struct-of-arrays Warp buffers, slot allocation with generations) and the
body API the world forwards to (create, destroy, get/set fields, apply impulses/forces/torques;
Box2D's body.c). The API functions take slots the world resolved from handles.

Every field is one Warp array of length ``capacity`` indexed by body slot. A slot that holds no
body has ``shape_type == -1``, ``inv_mass == 0`` and ``awake == 0``, so every kernel skips it.
The fields are declared on BodyStorage with dtype, unit and meaning (``BodyStorage.describe()``
prints the table).
"""

import functools
import warnings

import numpy as np
import warp as wp

from . import island
from . import joints
from . import quat as _quat
from . import validation as _v
from .buffers import Buffer, describe, fields
from .errors import InvalidArgumentError, InvalidHandleError, SimulationError, WarpbodyWarning
from .handles import Body, BodyArray, check
from .kernels import bodies as body_kernels
from .kernels import step as step_kernels
from .launch import grid_threads
from .hulls import HullLibrary
from .shapes import COMPOUND, HULL, MESH, PLANE, Plane, Shape, check_shape

DEFAULT_FRICTION = 0.6
DEFAULT_RESTITUTION = 0.0
DEFAULT_COLOR = (0.8, 0.8, 0.8)
# create_body's default vectors: create_one takes these very objects as valid without checks
ZERO3 = (0.0, 0.0, 0.0)
IDENTITY_ROTATION = (0.0, 0.0, 0.0, 1.0)
SETTABLE_VEC3 = ("position", "linear_velocity", "angular_velocity", "color")
SETTABLE_SCALAR = ("friction", "restitution", "linear_damping", "angular_damping")
PLURAL = {"position": "positions", "rotation": "rotations", "linear_velocity": "linear_velocities",
          "angular_velocity": "angular_velocities", "color": "colors"}  # a batch's name in messages
# what the physics needs of each value (wb.validation's constants; README, "Conventions"): the
# largest |component| of a vector field, the [lo, hi] of a scalar one
VEC3_LIMITS = {"position": (_v.MAX_LENGTH, " m"), "linear_velocity": (_v.MAX_SPEED, " m/s"),
               "angular_velocity": (_v.MAX_SPEED, " rad/s"), "color": (None, "")}
SCALAR_RANGES = {"friction": (0.0, _v.FRICTION_MAX), "restitution": (0.0, _v.RESTITUTION_MAX),
                 "linear_damping": (0.0, 1.0), "angular_damping": (0.0, 1.0)}


# Values a free slot holds; also the defaults of fields a creation call leaves unset.
_FREE = {
    "rotation": (0.0, 0.0, 0.0, 1.0),
    "prev_rotation": (0.0, 0.0, 0.0, 1.0),
    "interp_rotation": (0.0, 0.0, 0.0, 1.0),
    "shape_type": -1,
}

INITIAL_CAPACITY = 64
FREED_ROW = (("shape_type", -1), ("inv_mass", 0.0), ("mass", 0.0), ("awake", 0), ("activation_state", 0),
             *((f, (0.0, 0.0, 0.0)) for f in ("linear_velocity", "angular_velocity", "force", "torque",
                                              "inertia", "inv_inertia")))  # what release writes
# the fields kernels/bodies.py's one-row kernels write, in their parameters' order
NEW_ROW_FIELDS = ("position", "rotation", "linear_velocity", "angular_velocity", "prev_position", "prev_rotation",
                  "interp_position", "interp_rotation", "color", "inertia", "inv_inertia", "mass", "inv_mass",
                  "friction", "restitution", "shape_type", "shape_params", "collision_group", "collision_mask",
                  "awake", "activation_state", "sleep_timer", "island", "force", "torque", "linear_damping",
                  "angular_damping", "sleep_threshold", "awake_changed", "world", "world_rank")
RELEASE_ROW_FIELDS = (*(name for name, _ in FREED_ROW), "awake_changed", "sleep_timer")
AWAKE_SET_FIELDS = ("awake", "inv_mass", "shape_type")  # which bodies the step simulates
# Fields no fixed step writes (host calls and interpolation do), and the one the rollback
# re-derives (it rebuilds every AABB, which is all the flag is for). The rollback copies every
# other field (kernels/step.py: StepFields; this module refuses to load if the two disagree), and
# tests/test_non_finite.py checks that a step leaves these alone.
STEP_CONSTANT_FIELDS = ("force", "torque", "mass", "inv_mass", "inertia", "inv_inertia", "shape_type",
                        "shape_params", "friction", "restitution", "linear_damping", "angular_damping",
                        "color", "sleep_threshold", "interp_position", "interp_rotation", "collision_group",
                        "collision_mask", "world", "world_rank")
STEP_REDERIVED_FIELDS = ("awake_changed",)

# Bullet's collision filter groups (btBroadphaseProxy::CollisionFilterGroups)
DEFAULT_FILTER = 1
STATIC_FILTER = 2
KINEMATIC_FILTER = 4
DEBRIS_FILTER = 8
SENSOR_TRIGGER = 16
CHARACTER_FILTER = 32
ALL_FILTER = -1


def default_filters(static):
    """(group, mask) arrays Bullet gives bodies: dynamic DEFAULT / ALL, static STATIC / ALL ^ STATIC."""
    static = np.asarray(static, dtype=bool)
    group = np.where(static, STATIC_FILTER, DEFAULT_FILTER).astype(np.int32)
    mask = np.where(static, ALL_FILTER ^ STATIC_FILTER, ALL_FILTER).astype(np.int32)
    return group, mask


def filter_bits(value, name, n=None):
    """A filter group or mask: an int32 bit set (-1 = all bits), a scalar or ``n`` of them."""
    if n is None and type(value) is int and -(2 ** 31) <= value < 2 ** 31:
        return value  # a plain int in range: what nearly every call passes (the array checks cost ~8 µs)
    a = np.asarray(value)
    if a.dtype == bool or a.dtype.kind not in "iu" and not (
            a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a))):
        raise InvalidArgumentError(f"{name} must be an integer bit set, got {value!r}")
    a = a.astype(np.int64)
    if np.any(a < -(2 ** 31)) or np.any(a >= 2 ** 31):
        raise InvalidArgumentError(f"{name} must fit in 32 bits (-1 = all), got {value!r}")
    if n is None:
        if a.ndim != 0:
            raise InvalidArgumentError(f"{name} must be one integer, got shape {a.shape}")
        return int(a)
    if a.ndim == 0:
        return np.full(n, int(a), dtype=np.int32)
    if a.shape != (n,):
        raise InvalidArgumentError(f"{name} must be one integer or {n} of them, got shape {a.shape}")
    return a.astype(np.int32)


class BodyStorage:
    """Owns the body arrays; slots are reused after destruction, each with a generation."""

    position = Buffer(wp.vec3, "m", "centre of mass (the body origin) in world space")
    rotation = Buffer(wp.quat, "-", "body → world rotation, (x, y, z, w), unit")
    linear_velocity = Buffer(wp.vec3, "m/s", "of the centre of mass")
    angular_velocity = Buffer(wp.vec3, "rad/s", "world frame")
    force = Buffer(wp.vec3, "N", "user force through the centre, cleared after each step()")
    torque = Buffer(wp.vec3, "N m", "user torque, world frame, cleared after each step()")
    mass = Buffer(wp.float32, "kg", "0 for static bodies")
    inv_mass = Buffer(wp.float32, "1/kg", "0 for static bodies and free slots")
    inertia = Buffer(wp.vec3, "kg m²", "principal moments, body frame (0 for static)")
    inv_inertia = Buffer(wp.vec3, "1/(kg m²)", "their inverses (0 for static)")
    shape_type = Buffer(wp.int32, "-", "see kernels/common.py; -1 marks a free slot")
    shape_params = Buffer(wp.vec4, "m", "see kernels/common.py")
    friction = Buffer(wp.float32, "-", "Coulomb coefficient (pairs combine as sqrt(a·b))")
    restitution = Buffer(wp.float32, "-", "(pairs combine as max(a, b))")
    linear_damping = Buffer(wp.float32, "-", "fraction of velocity lost per second, as Bullet")
    angular_damping = Buffer(wp.float32, "-", "fraction of angular velocity lost per second")
    color = Buffer(wp.vec3, "-", "RGB in [0, 1]")
    awake = Buffer(wp.int32, "-", "1 when the body is simulated this step (not asleep, not DISABLE_SIMULATION)")
    awake_changed = Buffer(wp.int32, "-", "1: the host wrote awake, inv_mass or shape since the last step "
                           "(that step's list rebuild gives a body it took out of the simulation the AABB of "
                           "where it is now)")
    activation_state = Buffer(wp.int32, "-", "Bullet's: 1 active, 2 island sleeping (static bodies "
                              "from creation), 3 wants deactivation, 4 disable deactivation, 5 disable sim.")
    sleep_timer = Buffer(wp.float32, "s", "time spent below both sleeping thresholds, not accelerating")
    sleep_linear_velocity = Buffer(wp.vec3, "m/s", "linear velocity when the sleep timer started: drifting "
                                   "0.1 m/s from it restarts the timer (kernels/island.py)")
    sleep_angular_velocity = Buffer(wp.vec3, "rad/s", "angular velocity when the sleep timer started: drifting "
                                    "0.05 rad/s from it restarts the timer")
    sleep_drift_steps = Buffer(wp.int32, "-", "steps of the timer's window in which the velocities drifted "
                               "past that (3 restart the timer: one kick of a contact does not)")
    sleep_threshold = Buffer(wp.vec2, "m/s, rad/s", "linear and angular sleeping thresholds")
    island = Buffer(wp.int32, "-", "island label (lowest slot) of the last step")
    prev_position = Buffer(wp.vec3, "m", "pose at the start of the last fixed step")
    prev_rotation = Buffer(wp.quat, "-", "rotation at the start of the last fixed step (for interpolation)")
    delta_rotation = Buffer(wp.vec3, "rad", "rotation vector accumulated since the step start (the solver "
                            "tracks contact gaps to first order with it)")
    interp_position = Buffer(wp.vec3, "m", "pose interpolated at the leftover time, for rendering")
    interp_rotation = Buffer(wp.quat, "-", "rotation interpolated at the leftover time, for rendering")
    collision_group = Buffer(wp.int32, "-", "Bullet's collision filter group bits (wb.DEFAULT_FILTER…)")
    collision_mask = Buffer(wp.int32, "-", "groups this body interacts with; a pair (or a ray and a body) "
                            "interacts when (a.group & b.mask) and (b.group & a.mask) are both non-zero")
    world = Buffer(wp.int32, "-", "the world the body belongs to, 0 .. num_worlds - 1 (World(worlds=...)); "
                   "SHARED_WORLD (-1): a static body every world collides with and every world's rays hit")
    world_rank = Buffer(wp.int32, "-", "bodies made in its world before it (shared bodies count among themselves): "
                        "with many worlds the coloring's priorities come from it, so a world colors as it would "
                        "in any company (kernels/constraint_graph.py)")

    def __init__(self, device, capacity=INITIAL_CAPACITY, use_graph=False, num_worlds=1):
        capacity = _v.integer(capacity, "initial_capacity", lo=1)
        self.device = device
        self.num_worlds = num_worlds  # independent worlds the bodies belong to (the ``world`` field)
        self.default_world = None  # the world bodies made without world= join (World.in_world sets it)
        # bodies made so far in each world, the shared ones last: the next body's world_rank
        self.world_made = np.zeros(num_worlds + 1, np.int64)
        self.use_graph = use_graph  # the one-row writes replay captured graphs (else recorded launches)
        # one body's row, staged for kernels/bodies.py's write_new_body / release_one_body (on the CPU
        # written through their numpy views), and their kept launches: kernel key → (outputs, run)
        self._row_staging = (wp.zeros(body_kernels.ROW_INTS, dtype=wp.int32, device=device),
                             wp.zeros(body_kernels.ROW_FLOATS, dtype=wp.float32, device=device))
        self._row_launches = {}
        self._release_labels = wp.zeros(2 + body_kernels.RELEASE_LABELS, dtype=wp.int32, device=device)
        self._row_views = tuple(a.numpy() for a in (*self._row_staging, self._release_labels)) \
            if device.is_cpu else None
        self.capacity = 0
        self.arrays = {}
        self._views = {}  # name → (array, its numpy view): host_view
        self.generation = np.zeros(0, dtype=np.uint32)  # host only: handles are checked on the host
        # per slot, the lowest generation no body of the slot has had (it may reach past the
        # capacity after a restore_state shrank it): a freed slot's next body never reuses a
        # generation an older handle holds, even once a snapshot restored the slot's past
        self.next_generation = np.zeros(0, dtype=np.uint32)
        self.alive = np.zeros(0, dtype=bool)
        self._free = []  # stack of free slots below high_water, lowest on top
        # slots freed but not free yet: reused after a step, once no stored pair names them (the
        # history was stored again, or it does not name them), so a stored pair never names a
        # slot that holds another body now (the next step's manifolds, warm starts and kept colors
        # are matched by slot)
        self._released = []
        # set when a field that decides which bodies are simulated is written; the world then has
        # the next step list its awake bodies from every slot (the device keeps the list otherwise)
        self.awake_set_changed = True
        # bumped (by the world, after a host write or a step) whenever a pose may have changed or
        # bodies came or went: ray queries refit / rebuild their tree when these moved on
        self.pose_version = 0
        self.topology_version = 0
        self.high_water = 0  # slots >= high_water have never been used
        # the pair history's store counter (ContactBuffers.history_stores) when a body was last
        # released: once it moves on, the released slots may be recycled
        self.history_stores_at_release = 0
        # the released slots were checked against the stored history since the last release
        # (the ones it names wait for the next store; the history does not change until then)
        self.history_checked = False
        self.shapes = []  # host: the Shape object of each slot (None: free)
        # the hulls' vertex arrays (a hull body's shape_params[3] is its row); the world sets
        # hulls.on_change to re-capture its step when a new hull replaces them
        self.hulls = HullLibrary(device)
        self.step_serial = wp.zeros(1, dtype=int, device=device)  # fixed steps begun (the rollback's stamps)
        self._grow(capacity)

    @classmethod
    def describe(cls):
        """The field table as text: name, length, dtype, unit, meaning."""
        return describe(cls, {"slot": "B"})

    @property
    def count(self):
        return int(self.high_water - len(self._free) - len(self._released))

    def live_indices(self):
        return np.flatnonzero(self.alive[: self.high_water]).astype(np.int32)

    def next_world_ranks(self, owners):
        """``world_rank`` of new bodies of worlds ``owners`` (in order), counted on."""
        owners = np.asarray(owners, np.int64)
        col = np.where(owners < 0, self.num_worlds, owners)
        order = np.argsort(col, kind="stable")
        sorted_col = col[order]
        starts = np.r_[0, np.flatnonzero(np.diff(sorted_col)) + 1]
        within = np.arange(len(col)) - np.repeat(starts, np.diff(np.r_[starts, len(col)]))
        ranks = np.empty(len(col), np.int64)
        ranks[order] = self.world_made[sorted_col] + within
        np.add.at(self.world_made, col, 1)
        return ranks.astype(np.int32)

    # -- allocation ---------------------------------------------------------------------------
    def _grow(self, capacity):
        old = self.arrays
        old_cap = self.capacity
        new = {}
        for name, dtype in FIELDS.items():
            a = wp.zeros(capacity, dtype=dtype, device=self.device)
            if name in _FREE:
                a.fill_(_FREE[name])
            if old_cap:
                wp.copy(a, old[name], count=old_cap)
            new[name] = a
        self.arrays = new
        self._allocate_step_backup()
        if len(self.next_generation) < capacity:
            self.next_generation = np.concatenate(
                [self.next_generation, np.zeros(capacity - len(self.next_generation), np.uint32)])
        self.generation = np.concatenate([self.generation, self.next_generation[old_cap:capacity]])
        self.alive = np.concatenate([self.alive, np.zeros(capacity - old_cap, bool)])
        self.shapes.extend([None] * (capacity - old_cap))
        self.capacity = capacity

    def reserve(self, n):
        """Make room for n more bodies; returns True when the arrays were reallocated."""
        need = self.high_water - len(self._free) + n  # slots freed since the last step are not free yet
        if need <= self.capacity:
            return False
        cap = max(self.capacity, INITIAL_CAPACITY)
        while cap < need:
            cap *= 2
        self._grow(cap)
        return True

    def allocate(self, n):
        """Take n slots (reused ones first, lowest first); the caller has reserved room."""
        k = min(n, len(self._free))
        reused = [self._free.pop() for _ in range(k)]
        fresh = list(range(self.high_water, self.high_water + (n - k)))
        self.high_water += n - k
        idx = np.array(reused + fresh, dtype=np.int32)
        self.alive[idx] = True
        self.next_generation[idx] = np.maximum(self.next_generation[idx], self.generation[idx] + 1)
        return idx

    def allocate_one(self):
        """``allocate(1)``'s slot as an int (the caller has reserved room)."""
        if self._free:
            i = self._free.pop()
        else:
            i = self.high_water
            self.high_water += 1
        self.alive[i] = True
        g = (int(self.generation[i]) + 1) & 0xFFFFFFFF  # Python ints (numpy's scalars cost ~1 µs an operation), uint32's wrap
        if g > self.next_generation[i]:
            self.next_generation[i] = g
        return i

    def release(self, idx, history_stores):
        """Free slots ``idx``; ``history_stores``: the contacts' store counter now (see
        ``recycle_released``)."""
        self.history_stores_at_release = history_stores
        self.history_checked = False
        idx = np.asarray(idx, dtype=np.int32)
        self.alive[idx] = False
        self.generation[idx] = np.maximum(self.generation[idx] + 1, self.next_generation[idx])
        for i in idx.tolist():
            self.shapes[i] = None
        self._released.extend(idx.tolist())
        for name, value in FREED_ROW:  # a free slot reads as nothing: no shape, no mass, no motion, asleep
            self.write_constant(name, idx, value)

    @property
    def has_released(self):
        return bool(self._released)

    def recycle_released(self, history_stores, history_slots=None):
        """After a step: the slots freed before it may take new bodies once no stored pair can name
        them, so that no manifold, warm start or kept color of a destroyed body serves a new one.
        That holds when the pair history was stored since the release (``history_stores``, the
        contacts' counter, moved on), and otherwise for the slots ``history_slots()`` (the slots
        the stored history names; called only then, once per release) leaves out. A step with
        nothing awake stores no history: without the second test, bodies created and destroyed
        while the world sleeps would never give their slots back, and the capacity would grow
        without bound."""
        if not self._released:
            return
        if history_stores != self.history_stores_at_release:
            freed, self._released = self._released, []
        elif history_slots is None or self.history_checked:
            return
        else:
            released = np.asarray(self._released, dtype=np.int32)
            named = np.isin(released, history_slots())
            freed, self._released = released[~named].tolist(), released[named].tolist()
            self.history_checked = True
        if freed:
            self._free.extend(freed)
            self._free.sort(reverse=True)

    # -- state, for save_state / restore_state (warpbody/snapshot.py) ---------------------------
    def state_arrays(self):
        """The device buffers that carry state from one step to the next: every declared one."""
        return dict(self.arrays)

    def state_host(self):
        """Copies of the host bookkeeping: slots, generations, shapes, flags, versions."""
        return {"capacity": self.capacity, "generation": self.generation.copy(),
                "next_generation": self.next_generation.copy(), "alive": self.alive.copy(),
                "free": list(self._free), "released": list(self._released), "high_water": int(self.high_water),
                "history_stores_at_release": int(self.history_stores_at_release),
                "history_checked": bool(self.history_checked), "awake_set_changed": bool(self.awake_set_changed),
                "pose_version": int(self.pose_version), "topology_version": int(self.topology_version),
                "shapes": list(self.shapes), "hulls": list(self.hulls.hulls),
                "compounds": list(self.hulls.compounds), "num_worlds": int(self.num_worlds),
                "world_made": self.world_made.copy()}

    def load_state_host(self, host):
        """Take back ``state_host()``'s bookkeeping (the caller then writes ``state_arrays()``);
        True when the arrays were reallocated at the snapshot's capacity. Generations never go
        back: a slot that holds no body in the snapshot gives its next body a generation no
        handle has had, so handles of bodies made after the snapshot stay stale for good. The
        versions move on, so the ray queries' caches rebuild."""
        cap = int(host["capacity"])
        realloc = cap != self.capacity
        if realloc:
            self.arrays = {name: wp.zeros(cap, dtype=dtype, device=self.device) for name, dtype in FIELDS.items()}
            self.capacity = cap
            self._allocate_step_backup()
        seen = _elementwise_max(self.next_generation, self.generation + self.alive,
                                host["next_generation"], host["generation"] + host["alive"])
        self.next_generation = seen
        self.generation = np.asarray(host["generation"], dtype=np.uint32).copy()
        self.alive = np.asarray(host["alive"], dtype=bool).copy()
        dead = ~self.alive
        self.generation[dead] = np.maximum(self.generation[dead], seen[:cap][dead])
        self._free, self._released = list(host["free"]), list(host["released"])
        self.high_water = int(host["high_water"])
        self.history_stores_at_release = int(host["history_stores_at_release"])
        self.history_checked = bool(host["history_checked"])
        self.awake_set_changed = bool(host["awake_set_changed"])
        self.pose_version = max(self.pose_version, int(host["pose_version"])) + 1
        self.topology_version = max(self.topology_version, int(host["topology_version"])) + 1
        self.shapes = list(host["shapes"])
        self.hulls.reset(host.get("hulls", []), host.get("compounds", []))
        made = host.get("world_made")  # (none before many worlds: nothing made in any)
        self.world_made = np.zeros(self.num_worlds + 1, np.int64) if made is None else \
            np.asarray(made, np.int64).copy()
        return realloc

    # -- the step's rollback (StepPipeline undoes a step that left a value non-finite) -----------
    def _allocate_step_backup(self):
        """The rollback's copies: each body a step writes is copied once, before its first write
        (its stamp set to the step's serial), so a step costs what its awake bodies cost."""
        d = self.device
        self.step_fields = _step_fields(self.arrays)
        self.step_backup = _step_fields({name: wp.empty_like(self.arrays[name]) for name in STEP_FIELDS})
        self.step_stamp = wp.zeros(self.arrays["position"].shape[0], dtype=int, device=d)

    def begin_step_backup(self):
        """A new step: no body is copied yet (launched inside the captured step)."""
        wp.launch(step_kernels.next_step_serial, dim=1, outputs=[self.step_serial], device=self.device)

    def back_up_listed(self, count, bodies):
        """Copy the bodies of a device list (``count`` (1,), ``bodies``) not copied this step yet."""
        threads = grid_threads(self.device, bodies.shape[0])
        wp.launch(step_kernels.back_up_listed, dim=threads,
                  inputs=[threads, count, bodies, self.step_serial, self.step_fields],
                  outputs=[self.step_backup, self.step_stamp], device=self.device)

    def back_up_interpolated(self, interp):
        """Copy the bodies of the interpolation list (their step-start poses are written first)."""
        threads = grid_threads(self.device, interp.capacity)
        wp.launch(step_kernels.back_up_interpolated, dim=threads,
                  inputs=[threads, interp.parity, interp.lists, interp.counts, self.step_serial, self.step_fields],
                  outputs=[self.step_backup, self.step_stamp], device=self.device)

    def restore_step_state(self):
        """Give every body the failed step copied its copy back (between steps)."""
        threads = grid_threads(self.device, self.capacity)
        wp.launch(step_kernels.restore_backed_up, dim=threads,
                  inputs=[threads, self.capacity, self.step_serial, self.step_stamp, self.step_backup],
                  outputs=[self.step_fields], device=self.device)
        self.awake_set_changed = True  # the awake list on the device came from the failed step

    def non_finite_slots(self):
        """Slots of live bodies whose pose or velocity is not finite (a host read-back)."""
        bad = np.zeros(self.capacity, dtype=bool)
        for name in ("position", "rotation", "linear_velocity", "angular_velocity"):
            bad |= ~np.isfinite(self.arrays[name].numpy().reshape(self.capacity, -1)).all(axis=1)
        return np.flatnonzero(bad & self.alive).astype(np.int32)

    # -- validation -----------------------------------------------------------------------------
    def check(self, index, generation):
        if not (0 <= index < self.capacity) or not self.alive[index] or self.generation[index] != generation:
            raise InvalidHandleError(
                f"body handle (slot {index}, generation {generation}) refers to a destroyed body"
            )

    def check_many(self, indices, generations):
        indices = np.asarray(indices)
        ok = (indices >= 0) & (indices < self.capacity)
        if ok.all():
            ok &= self.alive[indices] & (self.generation[indices] == generations)
        if not ok.all():
            k = int(np.argmin(ok))
            raise InvalidHandleError(
                f"handle {k} of the batch (slot {int(indices[k])}) refers to a destroyed body"
            )

    # -- element access (host side; batches go through kernels) ---------------------------------
    def read(self, name, idx):
        """Copy of field ``name`` at slots ``idx`` as float64 numpy."""
        host = self.host_view(name)
        return (self.arrays[name].numpy() if host is None else host)[idx].astype(np.float64)

    def host_view(self, name):
        """On the CPU, the numpy view of field ``name`` (zero-copy; made once per allocation: a
        view costs ~5 µs, a scatter launch with its two temporary arrays ~50 µs, and a single-body
        create writes 38 fields); None on a GPU."""
        if not self.device.is_cpu:
            return None
        arr = self.arrays[name]
        cached = self._views.get(name)
        if cached is None or cached[0] is not arr:
            cached = self._views[name] = (arr, arr.numpy())
        return cached[1]

    def write(self, name, idx, values):
        """Scatter ``values`` (len(idx) rows, already validated) into slots ``idx``."""
        idx = np.asarray(idx, dtype=np.int32)
        if len(idx) == 0:
            return
        if name in AWAKE_SET_FIELDS:
            self.awake_set_changed = True
            self.write("awake_changed", idx, np.ones(len(idx), np.int32))
        host = self.host_view(name)
        if host is not None:
            host[idx] = values
            return
        arr = self.arrays[name]
        dtype = FIELDS[name]
        if dtype in (wp.vec3, wp.quat):
            kern = body_kernels.scatter_vec3 if dtype is wp.vec3 else body_kernels.scatter_quat
            vals = wp.array(np.asarray(values, dtype=np.float32), dtype=dtype, device=self.device)
            wp.launch(kern, dim=len(idx), inputs=[wp.array(idx, dtype=wp.int32, device=self.device), vals],
                      outputs=[arr], device=self.device)
        else:  # a device array: round-trip once for the whole batch
            h = arr.numpy()
            h[idx] = values
            arr.assign(h)

    def write_rows(self, idx, fields_):
        """``write`` for several fields at once: (name, values) pairs, the awake-set flags set once.
        On the CPU a single slot is written by plain indexing (a create writes 31 fields: fancy
        indexing and the per-call checks were ~half of create_body's time)."""
        idx = np.asarray(idx, dtype=np.int32)
        if not len(idx):
            return
        if self.device.is_cpu and len(idx) == 1:
            i = int(idx[0])
            for name, values in fields_:
                self.host_view(name)[i] = values[0]
            if any(name in AWAKE_SET_FIELDS for name, _ in fields_):
                self.awake_set_changed = True
                self.host_view("awake_changed")[i] = 1
            return
        for name, values in fields_:
            self.write(name, idx, values)

    def write_new_one(self, ints, floats):
        """A new body's whole row from plain values in kernels/bodies.py's staging layout (``ints``
        starts with the slot), by one replayed launch of write_new_body."""
        self._replay_row(body_kernels.write_new_body, NEW_ROW_FIELDS, ints, floats)

    def release_one(self, i, stale, history_stores, contacts):
        """``release([i])`` with destroy_bodies' waking and the points of pairs ``stale`` (a list of
        the pair slots naming the body, at most RELEASE_PAIRS) cleared, by one replayed launch of
        release_one_body (``contacts``: the ContactBuffers it reads and clears). False when it wrote
        nothing and the batch path must do it (more islands to wake than it holds)."""
        labels = self._release_labels
        self._replay_row(body_kernels.release_one_body, RELEASE_ROW_FIELDS, [i, len(stale), *stale], None,
                         (contacts.pairs, self.arrays["island"], contacts.manifold_point_count, labels))
        if not (self._row_views[2] if self._row_views is not None else labels.numpy())[0]:
            return False
        self.history_stores_at_release = history_stores
        self.history_checked = False
        self.alive[i] = False
        g = (int(self.generation[i]) + 1) & 0xFFFFFFFF  # Python ints, with uint32's wrap, as release's arithmetic
        self.generation[i] = max(g, int(self.next_generation[i]))
        self.shapes[i] = None
        self._released.append(i)
        return True

    def _replay_row(self, kernel, names, ints, floats, extra=()):
        """Replay the kept launch of a one-row kernel: the staged ``ints`` (and ``floats``), then the
        ``extra`` arrays, in; the fields ``names`` out (captured again when one of them changed)."""
        outs = [*extra, *map(self.arrays.__getitem__, names)]
        entry = self._row_launches.get(kernel.key)
        if entry is None or entry[0] != outs:  # a list compare: identity first (wp.array has no __eq__)
            args = [*(self._row_staging if floats is not None else self._row_staging[:1]), *outs]
            if self.use_graph:
                with wp.ScopedCapture(device=self.device) as capture:
                    wp.launch(kernel, dim=1, inputs=args, device=self.device)
                run = capture.graph
            else:
                run = wp.launch(kernel, dim=1, inputs=args, device=self.device, record_cmd=True)
            entry = self._row_launches[kernel.key] = (outs, run)
        views = self._row_views
        if views is not None:
            views[0][: len(ints)] = ints
            if floats is not None:
                views[1][:] = floats
        else:
            self._row_staging[0].assign(np.resize(np.asarray(ints, np.int32), body_kernels.ROW_INTS))
            if floats is not None:
                self._row_staging[1].assign(np.asarray(floats, np.float32))
        if isinstance(entry[1], wp.Graph):
            wp.capture_launch(entry[1])
        else:
            entry[1].launch()
        self.awake_set_changed = True

    def write_constant(self, name, idx, value):
        host = self.host_view(name)
        if host is not None and type(idx) is list and len(idx) <= 8:  # a few slots: element writes
            if name in AWAKE_SET_FIELDS and idx:
                self.awake_set_changed = True
                changed = self.host_view("awake_changed")
                for i in idx:
                    changed[i] = 1
            for i in idx:
                host[i] = value
            return
        if host is not None:  # the CPU: one broadcast into the view
            idx = np.asarray(idx, dtype=np.int32)
            if name in AWAKE_SET_FIELDS and len(idx):
                self.awake_set_changed = True
                self.host_view("awake_changed")[idx] = 1
            host[idx] = value
            return
        n = len(idx)
        width = {wp.vec3: 3, wp.quat: 4, wp.vec4: 4, wp.vec2: 2}.get(FIELDS[name])
        vals = np.tile(np.asarray(value, dtype=np.float64), (n, 1)) if width else np.full(n, value)
        self.write(name, idx, vals)


FIELDS = {f.name: f.dtype for f in fields(BodyStorage)}  # name → dtype, declaration order
STEP_FIELDS = tuple(name for name in FIELDS if name not in STEP_CONSTANT_FIELDS + STEP_REDERIVED_FIELDS)
if set(STEP_FIELDS) != set(step_kernels.StepFields.vars):
    raise ImportError(f"kernels/step.py's StepFields must hold exactly the fields a step writes: {STEP_FIELDS}")


def _step_fields(arrays):
    fields_ = step_kernels.StepFields()
    for name in STEP_FIELDS:
        setattr(fields_, name, arrays[name])
    return fields_


def _elementwise_max(*arrays):
    """The element-wise maximum of uint32 arrays of any lengths (missing entries count as 0)."""
    out = np.zeros(max(len(a) for a in arrays), dtype=np.uint32)
    for a in arrays:
        a = np.asarray(a, dtype=np.uint32)
        out[: len(a)] = np.maximum(out[: len(a)], a)
    return out


# -- the body API (the world resolves handles to slots and forwards here) ---------------------------

def create_bodies(world, shapes, masses, positions, rotations=None, colors=None,
                  friction=DEFAULT_FRICTION, restitution=DEFAULT_RESTITUTION, linear_velocities=None,
                  angular_velocities=None, collision_group=None, collision_mask=None, inertias=None, worlds=None):
    """Validate every argument, then write n bodies; returns their BodyArray."""
    if positions is None:
        raise InvalidArgumentError("positions must be an (n, 3) array, got None")
    pos = _v.batch(positions, None, 3, "positions", limit=_v.MAX_LENGTH, unit=" m")  # (n, 3); a wp.array of vec3
    n = len(pos)
    shape_list = _shape_list(shapes, n)
    m = _per_body(masses, n, None, "masses", None)
    if np.any(m < 0):
        raise InvalidArgumentError(f"mass must be >= 0 (0 makes a static body), got {m[m < 0][0]}")
    m32 = m.astype(np.float32)  # the range in the stored precision: a saved mass of 1e30 reads back as 1.00000002e30
    out = (m != 0) & ((m32 < np.float32(_v.MASS_MIN)) | (m32 > np.float32(_v.MASS_MAX)))
    if np.any(out):
        raise InvalidArgumentError(f"mass must be 0 (static) or in [{_v.MASS_MIN:g}, {_v.MASS_MAX:g}] kg, "
                                   f"got {m[out][0]}")
    for k, s in enumerate(shape_list):
        if not s.can_be_dynamic and m[k] > 0:
            raise InvalidArgumentError(static_only(s))
    rot = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)) if rotations is None else \
        _v.quats(_v.batch(rotations, n, 4, "rotations"))
    col = _per_body(colors, n, 3, "colors", DEFAULT_COLOR)
    if np.any((col < 0) | (col > 1)):
        raise InvalidArgumentError("colors must be RGB in [0, 1]")
    fr = _per_body(friction, n, None, "friction", None)  # None is no default here: it is refused
    _check_scalars("friction", fr)
    re = _per_body(restitution, n, None, "restitution", None)
    _check_scalars("restitution", re)
    lv = _per_body(linear_velocities, n, 3, "linear_velocities", (0.0, 0.0, 0.0), *VEC3_LIMITS["linear_velocity"])
    av = _per_body(angular_velocities, n, 3, "angular_velocities", (0.0, 0.0, 0.0), *VEC3_LIMITS["angular_velocity"])
    given = None if inertias is None else _per_body(inertias, n, 3, "inertias", None)
    owner = world_indices(world, worlds, m == 0, "worlds")

    return _finish_create(world, shape_list, m, pos, rot, col, fr, re, lv, av, collision_group, collision_mask, given,
                          owner)


def create_one(world, shape, mass, color, position, rotation, friction, restitution, linear_velocity,
               angular_velocity, collision_group, collision_mask, given_inertia=None, world_index=None):
    """``World.create_body``: the checks create_bodies makes on arrays, made on the one body's
    plain numbers (validation's ``*_floats``: no array is built), then its row written by one
    replayed launch (``BodyStorage.write_new_one``; bench/host_calls.py measures the call)."""
    check_shape(shape)
    if color is not DEFAULT_COLOR:  # the defaults (these very tuples) are valid: ~1 µs each saved
        color = _v.vec3_floats(color, "color")
        _v.check_range(color, "color", 0.0, 1.0, "RGB in [0, 1]")
    mass, friction, restitution = (_v.scalar(mass, "mass"), _v.scalar(friction, "friction"),
                                   _v.scalar(restitution, "restitution"))
    if position is not ZERO3:
        position = _v.vec3_floats(position, "position", _v.MAX_LENGTH, " m")
    if rotation is not IDENTITY_ROTATION:
        rotation = _v.quat_floats(rotation)
    if linear_velocity is not ZERO3:
        linear_velocity = _v.vec3_floats(linear_velocity, "linear_velocity", _v.MAX_SPEED, " m/s")
    if angular_velocity is not ZERO3:
        angular_velocity = _v.vec3_floats(angular_velocity, "angular_velocity", _v.MAX_SPEED, " rad/s")
    if mass < 0:
        raise InvalidArgumentError(f"mass must be >= 0 (0 makes a static body), got {mass}")
    if mass != 0 and not 2.0 * _v.MASS_MIN < mass < 0.5 * _v.MASS_MAX and (  # near a limit: compare in float32
            np.float32(mass) < np.float32(_v.MASS_MIN) or np.float32(mass) > np.float32(_v.MASS_MAX)):
        raise InvalidArgumentError(f"mass must be 0 (static) or in [{_v.MASS_MIN:g}, {_v.MASS_MAX:g}] kg, got {mass}")
    if not shape.can_be_dynamic and mass > 0:
        raise InvalidArgumentError(static_only(shape))
    if not 0.0 <= friction <= _v.FRICTION_MAX:  # SCALAR_RANGES' bounds, compared inline
        _check_scalars("friction", np.array([friction]))  # raises, with the batch's message
    if not 0.0 <= restitution <= _v.RESTITUTION_MAX:
        _check_scalars("restitution", np.array([restitution]))
    static = mass == 0
    if static:
        _check_static_velocities(np.asarray(linear_velocity)[None], np.asarray(angular_velocity)[None], True)
    unit, params, type_id = shape_constants(shape)
    if given_inertia is not None:
        inertia = tuple(float(x) for x in _given_inertia(_v.vec3(given_inertia, "inertia")[None], np.array([mass]),
                                                          [shape])[0])
    else:
        if not static and shape.needs_inertia:
            _check_has_inertia(np.array([mass]), [shape])  # raises
        inertia = (0.0, 0.0, 0.0) if static else (mass * unit[0], mass * unit[1], mass * unit[2])
    ix, iy, iz = inertia
    inv_inertia = (1.0 / ix if ix > 0 else 0.0, 1.0 / iy if iy > 0 else 0.0, 1.0 / iz if iz > 0 else 0.0)
    locked = given_inertia is not None  # a given moment of 0 locks its axis (Bullet's zero localInertia)
    if not static and not (1e-37 < ix < 1e37 and 1e-37 < iy < 1e37 and 1e-37 < iz < 1e37) and not all(
            1e-37 < x < 1e37 or (locked and x == 0.0) for x in inertia):
        # float32's range (and its inverse's), with margin: the batch's checks say which
        _check_inertia(np.array([mass]), np.array([inertia]), np.array([inv_inertia]), [shape], locked)
    group, mask = (STATIC_FILTER, ALL_FILTER ^ STATIC_FILTER) if static else (DEFAULT_FILTER, ALL_FILTER)
    group = group if collision_group is None else filter_bits(collision_group, "collision_group")
    mask = mask if collision_mask is None else filter_bits(collision_mask, "collision_mask")
    st = world.bodies_storage
    owner = 0 if world_index is None and st.num_worlds == 1 else world_index_of(world, world_index, static)

    # all checks passed: now mutate
    if type_id == HULL:
        params = (*params[:3], float(st.hulls.rows([shape])[0]))
    elif type_id in (COMPOUND, MESH):
        params = (*params[:3], float(st.hulls.compound_rows([shape])[0]))
    if st.reserve(1):
        world.pipeline.resize_for_bodies()
    i = st.allocate_one()
    state = int(island.ISLAND_SLEEPING if static else island.ACTIVE_TAG)  # as _finish_create
    rank = 0
    if st.num_worlds > 1:
        rank = int(st.next_world_ranks([owner])[0])
    st.write_new_one((i, type_id, group, mask, state, owner, rank), (
        *position, *rotation, *linear_velocity, *angular_velocity, *color, *inertia, *inv_inertia, mass,
        0.0 if static else 1.0 / mass, friction, restitution, *params,
        island.LINEAR_SLEEPING_THRESHOLD, island.ANGULAR_SLEEPING_THRESHOLD))
    world.pipeline.mark_maybe_awake()
    st.shapes[i] = shape
    if type_id == PLANE:
        _update_planes(world)
    if restitution > 0 or type_id == COMPOUND:
        world.pipeline.note_restitution((restitution, *child_restitutions(shape)))
    world.pipeline.mark_tree_dirty()
    st.topology_version += 1
    return Body(world, i, int(st.generation[i]))


SHARED_WORLD = -1  # a static body's world that every world collides with (World(worlds=...))


def world_index_of(world, value, static, name="world"):
    """One body's world index: 0 .. num_worlds - 1, or SHARED_WORLD for a static body; None takes
    ``world.default_world`` (``World.in_world``), else 0 in a one-world World, SHARED_WORLD for a
    static body, and an error for a dynamic one (it must say which world it belongs to)."""
    n = world.num_worlds
    if value is None:
        value = world.default_world
    if value is None:
        if n == 1:
            return 0
        if static:
            return SHARED_WORLD
        raise InvalidArgumentError(f"this World has {n} worlds: a dynamic body needs {name}= (0 .. {n - 1}), "
                                   "or create it inside `with world.in_world(k):`")
    value = _v.integer(value, name, lo=SHARED_WORLD, hi=n - 1,
                       what=f"a world index in [0, {n - 1}] or wb.SHARED_WORLD (-1)")
    if value == SHARED_WORLD and not static:
        raise InvalidArgumentError(f"{name}=SHARED_WORLD (-1) is for static bodies only: a dynamic body belongs "
                                   "to one world")
    return value


def world_indices(world, values, static, name="worlds"):
    """``world_index_of`` for n bodies (``static`` (n,) bool): one index for all, or (n,)."""
    static = np.asarray(static, dtype=bool)
    n = len(static)
    if values is None or isinstance(values, (int, np.integer)) and not isinstance(values, (bool, np.bool_)):
        if values is None and world.num_worlds == 1 and world.default_world is None:
            return np.zeros(n, np.int32)  # the one-world fast path: no checks to make
        on_static = world_index_of(world, values, True, name) if np.any(static) else 0
        on_dynamic = world_index_of(world, values, False, name) if not np.all(static) else 0
        return np.where(static, on_static, on_dynamic).astype(np.int32)
    a = np.asarray(values)
    if a.dtype == bool or a.dtype.kind not in "iu" or a.shape != (n,):
        raise InvalidArgumentError(f"{name} must be one world index or {n} integers, got "
                                   f"{'shape ' + str(a.shape) if a.dtype.kind in 'iu' else repr(values)[:60]}")
    lo, hi = SHARED_WORLD, world.num_worlds - 1
    bad = (a < lo) | (a > hi)
    if np.any(bad):
        raise InvalidArgumentError(f"{name} must be world indices in [0, {hi}] or wb.SHARED_WORLD (-1), got "
                                   f"{int(a[bad][0])} for body {int(np.argmax(bad))}")
    shared_dynamic = (a == SHARED_WORLD) & ~np.asarray(static)
    if np.any(shared_dynamic):
        raise InvalidArgumentError(f"{name}: SHARED_WORLD (-1) is for static bodies only, body "
                                   f"{int(np.argmax(shared_dynamic))} is dynamic")
    return a.astype(np.int32)


def child_restitutions(compound):
    """The restitutions of a compound's children's own materials (the step's restitution pass is in
    the graph once any surface bounces)."""
    return [m.restitution for m in compound.materials if m is not None] if compound.type_id == COMPOUND else []


def static_only(shape):
    """The message for a static-only shape given a mass."""
    if shape.type_id == MESH:
        return ("TriangleMesh is static only: mass must be 0 (a dynamic body needs a solid: wb.ConvexHull of the "
                "mesh's points, or its convex decomposition: wb.Compound.from_mesh(vertices, indices))")
    return f"{type(shape).__name__} is static only: mass must be 0"


def shape_constants(shape):
    """A shape's (unit-mass principal inertia, params, type id) as plain tuples: shapes are
    immutable values, so they are computed once per shape value (a shape that cannot be hashed is
    computed each time)."""
    try:
        return _shape_constants(shape)
    except TypeError:  # unhashable
        return _shape_constants.__wrapped__(shape)


@functools.lru_cache(maxsize=4096)
def _shape_constants(shape):
    unit = None if shape.needs_inertia else tuple(float(x) for x in shape.principal_inertia(1.0))
    return unit, tuple(float(x) for x in shape.params()), int(shape.type_id)


def _given_inertia(inertia, mass, shapes):
    """``create_body``'s inertia (rows of (n, 3) [kg m²]) checked against the masses: a dynamic body's
    moments are > 0 (its float32 range is _check_inertia's), a static body's 0 (it has none)."""
    static = (mass == 0) & np.any(inertia != 0, axis=1)
    if np.any(static):
        k = int(np.argmax(static))
        raise InvalidArgumentError(f"a static body (mass 0) has no inertia: body {k} was given "
                                   f"{inertia[k].tolist()} kg m²")
    flat = (mass > 0) & ~np.all(inertia >= 0, axis=1)
    if np.any(flat):
        k = int(np.argmax(flat))
        raise InvalidArgumentError(f"a dynamic body's principal moments of inertia must be >= 0 (0: it does not turn "
                                   f"about that axis): body {k} ({shapes[k]!r}) was given {inertia[k].tolist()} kg m²")
    return inertia


def _check_has_inertia(mass, shapes):
    """A dynamic body on a shape that fixes its own principal axes (``Shape.needs_inertia``) needs
    create_body's inertia: the shape's solid has none on those axes."""
    for k, s in enumerate(shapes):
        if mass[k] > 0 and s.needs_inertia:
            s.principal_inertia(mass[k])  # raises, saying what to pass


def _check_static_velocities(lv, av, static):
    """A static body cannot move: a velocity given to one is refused, not dropped."""
    moving = static & (np.any(lv != 0, axis=1) | np.any(av != 0, axis=1))
    if np.any(moving):
        k = int(np.argmax(moving))
        raise InvalidArgumentError(f"a static body (mass 0) cannot be given a velocity: body {k} has linear "
                                   f"velocity {lv[k].tolist()} and angular velocity {av[k].tolist()}")


def _finish_create(world, shape_list, m, pos, rot, col, fr, re, lv, av, collision_group, collision_mask,
                   given_inertia=None, owner=None):
    """The mass properties and filters of validated bodies (their checks too), then the writes."""
    n = len(m)
    # mass properties, computed once per distinct shape
    inertia = np.zeros((n, 3))
    params = np.zeros((n, 4))
    types = np.zeros(n, dtype=np.int32)
    by_shape = {}
    for k, s in enumerate(shape_list):
        by_shape.setdefault(id(s), (s, []))[1].append(k)
    if given_inertia is None:
        _check_has_inertia(m, shape_list)
    for s, ks in by_shape.values():
        ks = np.asarray(ks)
        if given_inertia is None and not s.needs_inertia:
            inertia[ks] = s.principal_inertia(1.0)[None, :] * m[ks, None]
        params[ks] = s.params()
        types[ks] = s.type_id
    if given_inertia is not None:
        inertia = _given_inertia(given_inertia, m, shape_list).copy()
    static = m == 0
    inertia[static] = 0.0
    with np.errstate(divide="ignore"):
        inv_mass = np.where(static, 0.0, 1.0 / np.where(static, 1.0, m))
        inv_inertia = np.where(inertia > 0, 1.0 / np.where(inertia > 0, inertia, 1.0), 0.0)
    _check_inertia(m, inertia, inv_inertia, shape_list, given_inertia is not None)
    _check_static_velocities(lv, av, static)
    group, mask = default_filters(static)
    if collision_group is not None:
        group = filter_bits(collision_group, "collision_group", n)
    if collision_mask is not None:
        mask = filter_bits(collision_mask, "collision_mask", n)

    # all checks passed: now mutate
    st = world.bodies_storage
    hulls = [s for s, _ in by_shape.values() if s.type_id == HULL]
    for h, row in zip(hulls, st.hulls.rows(hulls)):
        params[by_shape[id(h)][1], 3] = row
    compounds = [s for s, _ in by_shape.values() if s.type_id in (COMPOUND, MESH)]
    for c, row in zip(compounds, st.hulls.compound_rows(compounds)):
        params[by_shape[id(c)][1], 3] = row
    if st.reserve(n):
        world.pipeline.resize_for_bodies()
    idx = st.allocate(n)
    zeros3, zeros = np.zeros((n, 3)), np.zeros(n)
    st.write_rows(idx, (
        ("position", pos), ("rotation", rot), ("linear_velocity", lv), ("angular_velocity", av),
        ("prev_position", pos), ("prev_rotation", rot), ("interp_position", pos),
        ("interp_rotation", rot), ("color", col), ("inertia", inertia), ("inv_inertia", inv_inertia),
        ("mass", m), ("inv_mass", inv_mass), ("friction", fr), ("restitution", re),
        ("shape_type", types), ("shape_params", params), ("collision_group", group),
        ("collision_mask", mask), ("awake", np.ones(n, np.int32)),
        # Bullet's addRigidBody: a static body is ISLAND_SLEEPING from the start (the island and
        # wake passes skip it by its zero inverse mass), a dynamic one ACTIVE_TAG
        ("activation_state", np.where(static, island.ISLAND_SLEEPING, island.ACTIVE_TAG).astype(np.int32)),
        ("sleep_timer", zeros), ("island", idx), ("force", zeros3), ("torque", zeros3),
        ("linear_damping", zeros), ("angular_damping", zeros),
        ("sleep_threshold", np.tile([island.LINEAR_SLEEPING_THRESHOLD, island.ANGULAR_SLEEPING_THRESHOLD], (n, 1))),
        ("world", np.zeros(n, np.int32) if owner is None else owner),
        ("world_rank", st.next_world_ranks(owner) if owner is not None and st.num_worlds > 1 else np.zeros(n, np.int32)),
    ))
    world.pipeline.mark_maybe_awake()
    for k, i in enumerate(idx.tolist()):
        st.shapes[i] = shape_list[k]
    if np.any(types == PLANE):
        _update_planes(world)
    world.pipeline.note_restitution(np.concatenate([np.ravel(re), *[child_restitutions(s) for s, _ in by_shape.values()]]))
    world.pipeline.mark_tree_dirty()
    st.topology_version += 1
    return BodyArray(world, idx, st.generation[idx])


def destroy_bodies(world, idx, one_tried=False):
    """Destroy the bodies in slots ``idx``: what touched them wakes, their contacts and
    constraints go, their slots are recycled once the pair history no longer names them.
    ``one_tried``: destroy_one has already declined the one slot."""
    if len(idx) == 1 and not one_tried and destroy_one(world, int(idx[0])):
        return
    if len(idx) > 1 and len(np.unique(idx)) != len(idx):
        raise InvalidArgumentError("destroy_bodies: a body is listed twice")
    # what touched them wakes (a stack falls when a middle box goes), and so do their islands
    c, pipeline = world.contacts_buffers, world.pipeline
    n = int(pipeline.host_view(c.pair_count)[0])
    pairs = pipeline.host_view(c.pairs)[:n]
    counts = pipeline.host_view(c.manifold_point_count)  # on the CPU a view: edits reach the device
    stale = np.unique(np.flatnonzero(island.is_in(pairs.ravel(), idx)) // 2)  # the few pairs naming them
    touching = stale[counts[stale] > 0]
    others = pairs[touching][~island.is_in(pairs[touching], idx)]  # each pair's other body
    island.wake(world, np.concatenate([others, idx]).astype(np.int32))
    # their contacts of the last step go too (world.contacts() and the debug lines read them)
    if len(stale):
        counts[stale] = 0
        if not world.device.is_cpu:
            c.manifold_point_count.assign(counts)
    slots = idx.tolist()
    attached = world.joint_storage.attached_to(slots)
    if attached:  # a constraint cannot outlive its bodies (Bullet would dangle)
        joints.detach_constraints(world, attached)
    if world.joint_storage.forget_ignored(idx):  # their slots will serve new bodies
        world.pipeline.invalidate(tree=False)
    st = world.bodies_storage
    island.relabel_islands_without(st, idx)
    had_plane = any(isinstance(st.shapes[i], Plane) for i in slots)
    st.release(idx, int(world.pipeline.host_view(c.history_stores)[0]))
    if had_plane:
        _update_planes(world)
    world.pipeline.mark_tree_dirty()
    st.topology_version += 1


def destroy_one(world, i):
    """destroy_bodies of one slot, the waking and the release in one replayed kernel
    (BodyStorage.release_one; bench/host_calls.py measures it). False, with nothing changed, where
    the batch path must do it: joints or ignored pairs name the body, it is a plane, or it would
    wake more islands than the kernel holds. No island needs a new label: the body's own, were it
    asleep, has just woken, and a static body labels none."""
    st, js = world.bodies_storage, world.joint_storage
    if js.has_joints(i) or js.ignores_any((i,)) or isinstance(st.shapes[i], Plane):
        return False
    c, pipeline = world.contacts_buffers, world.pipeline
    pairs = pipeline.host_view(c.pairs)[: int(pipeline.host_view(c.pair_count)[0])]
    # numpy's compare (~4× a kernel's walk over the pairs), with an int32: a Python int compares in int64, 2× slower
    stale = (pairs.ravel() == np.int32(i)).nonzero()[0] >> 1
    if len(stale) > body_kernels.RELEASE_PAIRS or \
            not st.release_one(i, stale.tolist(), int(pipeline.host_view(c.history_stores)[0]), c):
        return False
    world.pipeline.mark_maybe_awake()
    world.pipeline.mark_tree_dirty()
    st.topology_version += 1
    return True


def reset_rows(world, idx, rows):
    """Every field of slots ``idx`` back to ``rows`` (a snapshot's body arrays; ``World.reset_worlds``):
    the pairs they own forget their history, the tree and the rows are found again."""
    st = world.bodies_storage
    for name in FIELDS:
        st.write(name, idx, np.asarray(rows[name])[idx])
    st.awake_set_changed = True
    st.write("awake_changed", idx, np.ones(len(idx), np.int32))
    world.contacts_buffers.forget_history_of(idx)
    world.pipeline.forget_pairs()
    world.pipeline.mark_tree_dirty()
    world.pipeline.mark_maybe_awake()
    if np.any(np.asarray(rows["force"])[idx] != 0) or np.any(np.asarray(rows["torque"])[idx] != 0):
        world.pipeline.forces_applied = True
    st.pose_version += 1


def get_batch(world, name, idx):
    """Field ``name`` at slots ``idx``: a read-only float64 copy."""
    return _v.read_only(world.bodies_storage.read(name, idx))


def set_batch(world, name, values, idx):
    """Validate ``values`` for field ``name`` at slots ``idx``, then write them (a teleport wakes
    the bodies and leaves no interpolation smear)."""
    st = world.bodies_storage
    if name == "rotation":
        vals = _v.quats(_v.batch(values, len(idx), 4, "rotations"))
    elif name in SETTABLE_VEC3:
        limit, unit = VEC3_LIMITS[name]
        vals = _v.batch(values, len(idx), 3, PLURAL[name], limit=limit, unit=unit)
        out = np.any((vals < 0) | (vals > 1), axis=1)
        if name == "color" and np.any(out):
            raise InvalidArgumentError(f"color must be RGB in [0, 1], got {vals[out][0].tolist()}")
    elif name in ("collision_group", "collision_mask"):
        vals = filter_bits(values, name, len(idx))
    elif name in SETTABLE_SCALAR:
        vals = _v.batch(np.reshape(_v.real_array(values, name), -1), len(idx), None, name)
        _check_scalars(name, vals)
    else:
        raise InvalidArgumentError(f"{name} is read-only")
    if name in ("linear_velocity", "angular_velocity"):
        static = st.read("inv_mass", idx) == 0
        if np.any(static & np.any(vals != 0, axis=1)):
            raise InvalidArgumentError("a static body cannot be given a velocity")
    st.write(name, idx, vals)
    if name == "restitution":
        world.pipeline.note_restitution(vals)
    if name in ("collision_group", "collision_mask"):
        world.pipeline.forget_pairs()
    if name in ("position", "rotation", "linear_velocity", "angular_velocity"):
        island.wake(world, idx)
    if name in ("position", "rotation"):  # a teleport: no interpolation smear across it
        world.pipeline.mark_tree_dirty()
        st.pose_version += 1
        st.write("prev_" + name, idx, vals)
        st.write("interp_" + name, idx, vals)


def set_field(world, body, name, value):
    """One body's field (what a handle's setter calls); its messages speak of the one value."""
    check(world, body)
    if name in SETTABLE_SCALAR:
        value = _v.scalar(value, name)
        _check_scalars(name, np.array([value]))
    elif name == "rotation":
        value = _v.quat(value, name)
    elif name in SETTABLE_VEC3:
        value = _v.vec3(value, name, *VEC3_LIMITS[name])
    elif name in ("collision_group", "collision_mask"):
        value = filter_bits(value, name)
    set_batch(world, name, [value], np.array([body.index], dtype=np.int32))


def apply_impulses(world, idx, impulses, points=None):
    """Impulses [N s] at world points (default: the centres), applied now."""
    args = _vectors_at_points(world, idx, impulses, "impulses", points)
    if args is None:
        return
    st = world.bodies_storage
    wp.launch(body_kernels.apply_impulses, dim=len(idx),
              inputs=[*args, st.position, st.rotation, st.inv_mass, st.inv_inertia],
              outputs=[st.linear_velocity, st.angular_velocity], device=world.device)


def apply_forces(world, idx, forces, points=None):
    """Forces [N] at world points (default: the centres), through the next step() call."""
    args = _vectors_at_points(world, idx, forces, "forces", points)
    if args is None:
        return
    st = world.bodies_storage
    world.pipeline.forces_applied = True
    wp.launch(body_kernels.apply_forces_at_points, dim=len(idx), inputs=[*args, st.position],
              outputs=[st.force, st.torque], device=world.device)


def apply_torques(world, idx, torques):
    """Torques [N m], world frame, through the next step() call."""
    t = _v.batch(torques, len(idx), 3, "torques")
    island.wake(world, idx)
    if not len(idx):
        return
    d = world.device
    world.pipeline.forces_applied = True
    wp.launch(body_kernels.accumulate_vec3, dim=len(idx),
              inputs=[wp.array(idx, dtype=int, device=d), wp.array(t, dtype=wp.vec3, device=d)],
              outputs=[world.bodies_storage.torque], device=d)


ON_NON_FINITE = ("raise", "disable_simulation")  # World.on_non_finite's choices


def handle_non_finite(world, slots):
    """A fixed step left these bodies' poses or velocities non-finite and was rolled back
    (StepPipeline.roll_back): raise ``SimulationError`` naming them, or (``on_non_finite ==
    "disable_simulation"``) take them out of the simulation where they were and warn."""
    handles = BodyArray(world, slots, world.bodies_storage.generation[slots])
    named = ", ".join(str(int(s)) for s in slots[:10]) + (" ..." if len(slots) > 10 else "")
    what = (f"step {world.step_count + 1} left the pose or velocity of {len(slots)} "
            f"{'body' if len(slots) == 1 else 'bodies'} non-finite (slot{'' if len(slots) == 1 else 's'} {named})")
    if world.on_non_finite == "raise" or len(slots) == 0:
        raise SimulationError(f"{what}; the world is back as before that step (World.on_non_finite says what is "
                              "kept)", bodies=handles, step=world.step_count + 1)
    island.set_activation_states(world, slots, island.DISABLE_SIMULATION)
    warnings.warn(WarpbodyWarning(f"{what}; they are DISABLE_SIMULATION now, where they were before it, and the "
                                  "step ran again"), stacklevel=5)  # the caller of World.step


def _vectors_at_points(world, idx, values, name, points):
    """Validate (n, 3) ``values`` and their points (default: the centres) and wake the bodies;
    the kernels' (slots, values, points) arrays, or None for an empty batch."""
    vals = _v.batch(values, len(idx), 3, name)
    p = world.bodies_storage.read("position", idx) if points is None else \
        _v.batch(points, len(idx), 3, "points", limit=_v.MAX_LENGTH, unit=" m")
    if name == "impulses":
        _check_impulse_speeds(world.bodies_storage, idx, vals, p)
    island.wake(world, idx)  # every check passed
    if not len(idx):
        return None
    d = world.device
    return [wp.array(idx, dtype=int, device=d), wp.array(vals, dtype=wp.vec3, device=d),
            wp.array(p, dtype=wp.vec3, device=d)]


def _check_impulse_speeds(st, idx, impulses, points):
    """Refuse impulses that would take a velocity component beyond ±MAX_SPEED (the documented
    range, which keeps the step's float32 lengths finite): a modest impulse at a far point gives an
    angular velocity of lever arm × impulse / inertia. Computed in float64 before anything changes."""
    if not len(idx):
        return
    inv_m = st.read("inv_mass", idx)
    q = st.read("rotation", idx)
    torque = np.cross(points - st.read("position", idx), impulses)
    dw = _quat.rotate(q, st.read("inv_inertia", idx) * _quat.rotate(_quat.conj(q), torque))
    with np.errstate(over="ignore", invalid="ignore"):
        for what, new in (("linear", st.read("linear_velocity", idx) + inv_m[:, None] * impulses),
                          ("angular", st.read("angular_velocity", idx) + dw)):
            bad = ~np.all(np.abs(new) <= _v.MAX_SPEED, axis=1)
            if np.any(bad):
                k = int(np.flatnonzero(bad)[0])
                raise InvalidArgumentError(
                    f"impulses[{k}] = {impulses[k].tolist()} at {points[k].tolist()} would give body slot "
                    f"{int(idx[k])} a {what} velocity of {new[k].tolist()}, beyond ±{_v.MAX_SPEED:g} "
                    f"(wb.validation.MAX_SPEED)")


def _update_planes(world):
    slots = [i for i, s in enumerate(world.bodies_storage.shapes) if isinstance(s, Plane)]
    world.broadphase.set_planes(slots)


def _shape_list(shapes, n):
    if isinstance(shapes, Shape):
        check_shape(shapes)
        return [shapes] * n
    if isinstance(shapes, (str, bytes)) or not hasattr(shapes, "__iter__"):
        check_shape(shapes, "shapes")  # raises: not a shape, nor a sequence of them
    shapes = list(shapes)
    if len(shapes) != n:
        raise InvalidArgumentError(f"shapes: expected one shape or {n}, got {len(shapes)}")
    for k, s in enumerate(shapes):
        check_shape(s, f"shapes[{k}]")
    return shapes


def _per_body(value, n, width, name, default, limit=None, unit=""):
    """One value for all n bodies or one per body (numpy, a sequence, a Warp array): an (n,) or
    (n, width) float64 copy, finite in float32, within ±limit when given."""
    if value is None:
        if default is None:
            raise InvalidArgumentError(f"{name} must be given, got None")
        value = default
    a = _v.real_array(value, name)
    one = () if width is None else (width,)
    if a.shape == one:
        a = np.repeat(a[None], n, axis=0)
    elif a.shape != (n,) + one:
        raise InvalidArgumentError(f"{name} must be one value{' of shape ' + str(one) if one else ''} or one per "
                                   f"body, shape {(n,) + one}; got shape {a.shape}")
    return _v.batch(a, n, width, name, limit=limit, unit=unit)


def _check_scalars(name, vals):
    """A scalar field's range (SCALAR_RANGES): friction in [0, FRICTION_MAX], restitution and
    damping in [0, 1]."""
    lo, hi = SCALAR_RANGES[name]
    bad = (vals < lo) | (vals > hi)
    if np.any(bad):
        v = float(vals[bad][0])
        what = f">= {lo:g}" if v < lo and name == "friction" else f"in [{lo:g}, {hi:g}]"
        raise InvalidArgumentError(f"{name} must be {what}, got {v}")


def _check_inertia(mass, inertia, inv_inertia, shapes, locked_ok=False):
    """A dynamic body's inertia (mass × size²) and its inverse must be finite and non-zero in
    float32, the stored precision (a mass and a size each in range can still overflow it);
    ``locked_ok``: a given moment of exactly 0 (with its inverse 0) locks that axis."""
    dyn = np.flatnonzero(mass > 0)
    with np.errstate(over="ignore", under="ignore"):
        i32, inv32 = inertia[dyn].astype(np.float32), inv_inertia[dyn].astype(np.float32)
    ok = np.isfinite(i32) & (i32 > 0) & np.isfinite(inv32) & (inv32 > 0)
    if locked_ok:
        ok |= (inertia[dyn] == 0.0) & (inv_inertia[dyn] == 0.0)
    ok = ok.all(axis=1)
    if not ok.all():
        k = int(dyn[np.argmin(ok)])
        raise InvalidArgumentError(
            f"a mass of {mass[k]:g} kg on {shapes[k]!r} gives the inertia {inertia[k].tolist()} kg m², which "
            "float32 (the stored precision) cannot hold together with its inverse: use a smaller mass or size "
            "for a large body, a larger one for a small body")
