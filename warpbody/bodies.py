"""Body storage: struct-of-arrays Warp buffers, slot allocation with generations, batch access.

Every field is one Warp array of length ``capacity`` indexed by body slot. A slot that holds no
body has ``shape_type == -1``, ``inv_mass == 0`` and ``awake == 0``, so every kernel skips it.
The fields are declared on BodyStorage with dtype, unit and meaning (``BodyStorage.describe()``
prints the table).
"""

import numpy as np
import warp as wp

from .buffers import Buffer, describe, fields
from .kernels import bodies as body_kernels
from .errors import InvalidArgumentError, InvalidHandleError


# Values a free slot holds; also the defaults of fields a creation call leaves unset.
_FREE = {
    "rotation": (0.0, 0.0, 0.0, 1.0),
    "prev_rotation": (0.0, 0.0, 0.0, 1.0),
    "interp_rotation": (0.0, 0.0, 0.0, 1.0),
    "shape_type": -1,
}

INITIAL_CAPACITY = 64
AWAKE_SET_FIELDS = ("awake", "inv_mass", "shape_type")  # which bodies the step simulates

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
    activation_state = Buffer(wp.int32, "-", "Bullet's: 1 active, 2 island sleeping, 3 wants deactivation, 4 "
                              "disable deactivation, 5 disable sim.")
    sleep_timer = Buffer(wp.float32, "s", "time spent below both sleeping thresholds")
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

    def __init__(self, device, capacity=INITIAL_CAPACITY):
        self.device = device
        self.capacity = 0
        self.arrays = {}
        self.generation = np.zeros(0, dtype=np.uint32)  # host only: handles are checked on the host
        self.alive = np.zeros(0, dtype=bool)
        self._free = []  # stack of free slots below high_water, lowest on top
        # slots freed since the pair history was last stored: reused only after it is stored again,
        # so a stored pair never names a slot that holds another body now (the next step's
        # manifolds, warm starts and kept colors are matched by slot)
        self._released = []
        # set when a field that decides which bodies are simulated is written; the world then has
        # the next step list its awake bodies from every slot (the device keeps the list otherwise)
        self.awake_set_changed = True
        # bumped (by the world, after a host write or a step) whenever a pose may have changed or
        # bodies came or went: ray queries refit / rebuild their tree when these moved on
        self.pose_version = 0
        self.topology_version = 0
        self.high_water = 0  # slots >= high_water have never been used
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
        self.generation = np.concatenate([self.generation, np.zeros(capacity - old_cap, np.uint32)])
        self.alive = np.concatenate([self.alive, np.zeros(capacity - old_cap, bool)])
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
        return idx

    def release(self, idx):
        idx = np.asarray(idx, dtype=np.int32)
        self.alive[idx] = False
        self.generation[idx] += 1
        self._released.extend(idx.tolist())
        if len(idx):
            self.write_constant("shape_type", idx, -1)
            for f in ("inv_mass", "mass", "awake", "activation_state"):
                self.write_constant(f, idx, 0)
            for f in ("linear_velocity", "angular_velocity", "force", "torque", "inertia", "inv_inertia"):
                self.write_constant(f, idx, (0.0, 0.0, 0.0))

    @property
    def has_released(self):
        return bool(self._released)

    def recycle_released(self):
        """After a step that stored the pair history: the slots freed before it may take new
        bodies."""
        if self._released:
            self._free.extend(self._released)
            self._free.sort(reverse=True)
            self._released = []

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
        return self.arrays[name].numpy()[idx].astype(np.float64)

    def write(self, name, idx, values):
        """Scatter ``values`` (len(idx) rows, already validated) into slots ``idx``."""
        idx = np.asarray(idx, dtype=np.int32)
        if len(idx) == 0:
            return
        if name in AWAKE_SET_FIELDS:
            self.awake_set_changed = True
            self.write("awake_changed", idx, np.ones(len(idx), np.int32))
        arr = self.arrays[name]
        dtype = FIELDS[name]
        if dtype in (wp.vec3, wp.quat):
            kern = body_kernels.scatter_vec3 if dtype is wp.vec3 else body_kernels.scatter_quat
            vals = wp.array(np.asarray(values, dtype=np.float32), dtype=dtype, device=self.device)
            wp.launch(
                kern,
                dim=len(idx),
                inputs=[wp.array(idx, dtype=wp.int32, device=self.device), vals],
                outputs=[arr],
                device=self.device,
            )
        else:
            host = arr.numpy() if self.device.is_cpu else None
            if host is not None:
                host[idx] = values
            else:  # a device array: round-trip once for the whole batch
                h = arr.numpy()
                h[idx] = values
                arr.assign(h)

    def write_constant(self, name, idx, value):
        n = len(idx)
        width = {wp.vec3: 3, wp.quat: 4, wp.vec4: 4, wp.vec2: 2}.get(FIELDS[name])
        vals = np.tile(np.asarray(value, dtype=np.float64), (n, 1)) if width else np.full(n, value)
        if FIELDS[name] in (wp.vec4, wp.vec2):
            h = self.arrays[name].numpy()
            h[idx] = vals
            if not self.device.is_cpu:
                self.arrays[name].assign(h)
            return
        self.write(name, idx, vals)


FIELDS = {f.name: f.dtype for f in fields(BodyStorage)}  # name → dtype, declaration order
