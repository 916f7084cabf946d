"""Body handles. A handle is (world, slot, generation): destroying a body bumps its slot's
generation, so an old handle to a reused slot raises InvalidHandleError instead of aliasing.

``check`` and ``resolve`` validate handles for the world's API (Box2D's id checks): a handle of
another world, of a destroyed body, or something that is not a handle raises InvalidHandleError.
``resolve_call`` also catches a batch call's arguments given in the wrong order (bodies come first,
as in Bullet: the object, then the value)."""

import numpy as np

from . import validation as _v
from .errors import InvalidArgumentError, InvalidHandleError
from .island import ANGULAR_SLEEPING_THRESHOLD, ISLAND_SLEEPING, LINEAR_SLEEPING_THRESHOLD, ActivationState

ACCEPTED = "a Body, a BodyArray, a list of Body, or None for all"  # what the ``bodies`` argument takes


def _vector(name, doc):
    """A (3,) or (4,) field of one body: reads a read-only copy, writes by assignment."""
    return property(lambda s: s._get(name), lambda s, v: s._set(name, v),
                    doc=f"{doc}; reading gives a read-only copy, assign the attribute to write it.")


def _number(name, doc, kind=float):
    return property(lambda s: kind(s._get(name)), lambda s, v: s._set(name, v), doc=doc)


class Body:
    """One rigid body. Getters return read-only numpy copies (``body.position[1] += 1`` raises:
    assign ``body.position = ...`` instead); setters validate, then write the device."""

    __slots__ = ("_world", "_index", "_generation")

    def __init__(self, world, index, generation):
        self._world = world
        self._index = int(index)
        self._generation = int(generation)

    @property
    def index(self):
        """The body's slot (read-only: a handle names one body for good)."""
        return self._index

    @property
    def generation(self):
        """The slot's generation when the body was made (read-only)."""
        return self._generation

    def __repr__(self):
        return f"Body(slot={self.index}, generation={self.generation})"

    def __eq__(self, other):
        return (
            isinstance(other, Body)
            and other._world is self._world
            and other.index == self.index
            and other.generation == self.generation
        )

    def __hash__(self):
        return hash((id(self._world), self.index, self.generation))

    @property
    def world(self):
        """The World this body belongs to."""
        return self._world

    @property
    def is_valid(self):
        """True while the body exists (not destroyed)."""
        return is_live(self._world, self)

    def _get(self, name):
        check(self._world, self)
        return _v.read_only(self._world.bodies_storage.read(name, [self.index])[0])

    def _set(self, name, value):
        from .bodies import set_field  # bodies imports this module

        set_field(self._world, self, name, value)

    position = _vector("position", "[m] (3,) centre of mass, world frame")
    rotation = _vector("rotation", "(4,) unit quaternion (x, y, z, w), body → world")
    linear_velocity = _vector("linear_velocity", "[m/s] (3,) of the centre of mass")
    angular_velocity = _vector("angular_velocity", "[rad/s] (3,) world frame")
    color = _vector("color", "(3,) RGB in [0, 1]")
    friction = _number("friction", "Coulomb coefficient (>= 0; pairs combine as sqrt(a·b))")
    restitution = _number("restitution", "bounciness (>= 0; pairs combine as max(a, b))")
    linear_damping = _number("linear_damping", "fraction of linear velocity lost per second, in [0, 1]")
    angular_damping = _number("angular_damping", "fraction of angular velocity lost per second, in [0, 1]")
    collision_group = _number("collision_group", "Bullet's collision filter group bits (wb.DEFAULT_FILTER, "
                              "wb.STATIC_FILTER, ...)", int)
    collision_mask = _number("collision_mask", "the groups this body collides with (and is hit by rays of): "
                             "wb.ALL_FILTER = -1", int)

    @property
    def interpolated_position(self):
        """[m] (3,) position blended between the last two fixed steps by the leftover time (for
        rendering); a read-only copy."""
        return self._get("interp_position")

    @property
    def interpolated_rotation(self):
        """(4,) rotation blended like ``interpolated_position``; a read-only copy."""
        return self._get("interp_rotation")

    @property
    def transform(self):
        """The body's pose as a fresh ``wb.Transform`` (body → world); editing it does not move
        the body: assign ``position`` / ``rotation`` for that."""
        from .joints import Transform  # joints imports this module

        return Transform(self.position, self.rotation)

    @property
    def mass(self):
        """[kg] (0 for a static body)."""
        return float(self._get("mass"))

    @property
    def inertia(self):
        """[kg m²] (3,) principal moments of inertia about the centre, body frame; a read-only copy."""
        return self._get("inertia")

    @property
    def is_static(self):
        """True for a body of mass 0."""
        return bool(self._get("mass") == 0.0)

    @property
    def shape(self):
        """The body's Shape."""
        check(self._world, self)
        return self._world.bodies_storage.shapes[self.index]

    @property
    def activation_state(self):
        """Bullet's activation state: wb.ACTIVE_TAG, ISLAND_SLEEPING, WANTS_DEACTIVATION,
        DISABLE_DEACTIVATION or DISABLE_SIMULATION."""
        return ActivationState(int(self._world.get_activation_states(self)[0]))  # prints by name

    @activation_state.setter
    def activation_state(self, state):
        self._world.set_activation_states(self, state)

    @property
    def is_sleeping(self):
        """True while the body's island sleeps (ISLAND_SLEEPING)."""
        return self.activation_state == ISLAND_SLEEPING

    def activate(self):
        """Wake the body and its island."""
        self._world.activate(self)

    def set_sleeping_thresholds(self, linear=LINEAR_SLEEPING_THRESHOLD, angular=ANGULAR_SLEEPING_THRESHOLD):
        """[m/s], [rad/s]: below both for the world's deactivation time, the body may sleep."""
        self._world.set_sleeping_thresholds(self, linear, angular)

    @property
    def sleeping_thresholds(self):
        """([m/s], [rad/s]) linear and angular sleeping thresholds."""
        return tuple(self._get("sleep_threshold").tolist())

    def set_ignore_collision_check(self, other, ignore=True):
        """Bullet's setIgnoreCollisionCheck: with ``ignore`` this body and ``other`` never collide
        (rays still hit both); False lets them collide again. Both wake. Kept in snapshots, gone with
        either body."""
        from .joints import set_ignore_collision_check  # (joints imports this module)

        set_ignore_collision_check(self._world, self, other, ignore)

    def check_collide_with(self, other):
        """Bullet's checkCollideWith: whether this body and ``other`` may collide (False when they
        ignore each other or a constraint between them disables their collisions)."""
        from .joints import check_collide_with

        return check_collide_with(self._world, self, other)

    def apply_impulse(self, impulse, point=None):
        """Impulse [N s] at a world point [m] (default: the centre), applied now."""
        check(self._world, self)
        self._world.apply_impulses(self, [_v.vec3(impulse, "impulse")], _point(point))

    def apply_force(self, force, point=None):
        """Force [N] at a world point [m] (default: the centre), acting through the next step() call."""
        check(self._world, self)
        self._world.apply_forces(self, [_v.vec3(force, "force")], _point(point))

    def apply_torque(self, torque):
        """Torque [N m], world frame, acting through the next step() call."""
        check(self._world, self)
        self._world.apply_torques(self, [_v.vec3(torque, "torque")])


def _point(point):
    return None if point is None else [_v.vec3(point, "point", _v.MAX_LENGTH, " m")]


class BodyArray:
    """A batch of handles (what create_bodies returns); indexable and iterable like a list.
    ``indices`` (n,) slots, ``generations`` (n,) their generations."""

    __slots__ = ("_world", "_indices", "_generations")

    def __init__(self, world, indices, generations):
        self._world = world
        self._indices = _v.read_only(np.array(indices, dtype=np.int32))  # copies: nobody edits a handle
        self._generations = _v.read_only(np.array(generations, dtype=np.uint32))

    @property
    def indices(self):
        """(n,) int32 slots, read-only."""
        return self._indices

    @property
    def generations(self):
        """(n,) uint32 generations of the slots, read-only."""
        return self._generations

    def __len__(self):
        """The number of handles."""
        return len(self.indices)

    def __getitem__(self, k):
        """One Body for an index; a BodyArray for a slice, an index array or list, or a boolean
        mask. An index out of range, or a key of another kind, raises InvalidArgumentError."""
        n = len(self._indices)
        if isinstance(k, slice):
            return BodyArray(self._world, self._indices[k], self._generations[k])
        if isinstance(k, (list, np.ndarray)):
            a = np.asarray(k)
            if a.ndim == 1 and (a.dtype.kind in "iu" or (a.dtype == bool and len(a) == n) or len(a) == 0):
                a = a.astype(np.int64) if len(a) == 0 else a
                if a.dtype == bool or np.all((a >= -n) & (a < n)):
                    return BodyArray(self._world, self._indices[a], self._generations[a])
            raise InvalidArgumentError(f"BodyArray index must be integers in [-{n}, {n}) or a boolean mask of "
                                       f"{n}, got {k!r:.60}")
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)) or not -n <= k < n:
            raise InvalidArgumentError(f"BodyArray index must be an integer in [-{n}, {n}), a slice or an "
                                       f"index array, got {k!r:.60}")
        return Body(self._world, self._indices[k], self._generations[k])

    def __iter__(self):
        """The Body handles, in order."""
        for i, g in zip(self._indices.tolist(), self._generations.tolist()):
            yield Body(self._world, i, g)

    def __repr__(self):
        return f"BodyArray(n={len(self)})"


def handle_of(world, slot):
    """The handle of the live body in ``slot`` (``World.handle``)."""
    slot = _v.integer(slot, "slot")
    st = world.bodies_storage
    if not (0 <= slot < st.capacity) or not st.alive[slot]:
        raise InvalidHandleError(f"slot {slot} holds no body")
    return Body(world, slot, st.generation[slot])


def check(world, body):
    """Raise InvalidHandleError unless ``body`` is a handle of a live body of ``world``."""
    if not isinstance(body, Body):
        raise InvalidHandleError(f"expected a body handle, got {body!r}")
    if body._world is not world:
        raise InvalidHandleError(f"{body!r} belongs to another world")
    world.bodies_storage.check(body.index, body.generation)


def is_live(world, body):
    """True when ``body`` is a handle of a live body of ``world``."""
    try:
        check(world, body)
        return True
    except InvalidHandleError:
        return False


def is_handles(value):
    """True for a Body, a BodyArray, or a non-empty list / tuple of Body (and nothing else)."""
    if isinstance(value, (Body, BodyArray)):
        return True
    if isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray) and value.dtype == object):
        return len(value) > 0 and all(isinstance(b, Body) for b in value)
    return False


def _what(value):
    """How a message names a value that is not handles."""
    if isinstance(value, (bool, int, float, np.number)):
        return f"{value} (a number)"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "an array"
    return f"a {type(value).__name__} ({value!r:.60})"


def resolve_call(world, call, bodies, *values):
    """``resolve`` for the batch call ``call`` (its signature, for the message), whose value
    arguments are ``values``: handles among them mean swapped arguments (bodies come first)."""
    if any(is_handles(v) for v in values):
        if bodies is None or is_handles(bodies):
            raise InvalidArgumentError(f"{call}: got handles where a value goes")
        raise InvalidArgumentError(
            f"{call}: bodies come first — got {_what(bodies)} where the bodies go, and handles where "
            "the values go")
    return resolve(world, bodies, call)


def resolve(world, bodies, call=None):
    """(slots, generations) of a handle batch, validated; None means every live body. A single
    Body is checked as one (its error speaks of one body, not of a batch)."""
    st = world.bodies_storage
    where = f"{call}: " if call else ""
    if bodies is None:
        idx = st.live_indices()
        return idx, st.generation[idx]
    if isinstance(bodies, Body):
        check(world, bodies)
        return np.array([bodies.index], np.int32), np.array([bodies.generation], np.uint32)
    if isinstance(bodies, BodyArray):
        if bodies._world is not world:
            raise InvalidHandleError("these handles belong to another world")
        idx, gen = bodies.indices, bodies.generations
    else:
        if isinstance(bodies, (str, bytes, dict, set)) or not hasattr(bodies, "__iter__") or (
                isinstance(bodies, np.ndarray) and bodies.dtype != object):
            raise InvalidHandleError(f"{where}bodies must be {ACCEPTED}; got {_what(bodies)}")
        bodies = list(bodies)
        for k, b in enumerate(bodies):
            if not isinstance(b, Body):
                raise InvalidHandleError(
                    f"{where}bodies[{k}] is {b!r:.60}, not a body handle (bodies must be {ACCEPTED})")
            if b._world is not world:
                raise InvalidHandleError(f"{b!r} belongs to another world")
        idx = np.array([b.index for b in bodies], dtype=np.int32)
        gen = np.array([b.generation for b in bodies], dtype=np.uint32)
    st.check_many(idx, gen)
    return idx, gen
