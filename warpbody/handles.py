"""Body handles. A handle is (world, slot, generation): destroying a body bumps its slot's
generation, so an old handle to a reused slot raises InvalidHandleError instead of aliasing.

``check`` and ``resolve`` validate handles for the world's API (Box2D's id checks): a handle of
another world, of a destroyed body, or something that is not a handle raises InvalidHandleError."""

import numpy as np

from .errors import InvalidHandleError
from .island import ANGULAR_SLEEPING_THRESHOLD, ISLAND_SLEEPING, LINEAR_SLEEPING_THRESHOLD


class Body:
    """One rigid body. Getters return numpy copies; setters validate, then write the device."""

    __slots__ = ("_world", "index", "generation")

    def __init__(self, world, index, generation):
        self._world = world
        self.index = int(index)
        self.generation = int(generation)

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
        return self._world

    @property
    def is_valid(self):
        return is_live(self._world, self)

    def _get(self, name):
        check(self._world, self)
        return self._world.bodies_storage.read(name, [self.index])[0]

    def _set(self, name, value):
        from .bodies import set_field  # bodies imports this module

        set_field(self._world, self, name, value)

    position = property(lambda s: s._get("position"), lambda s, v: s._set("position", v), doc="[m]")
    rotation = property(lambda s: s._get("rotation"), lambda s, v: s._set("rotation", v), doc="(x,y,z,w)")
    linear_velocity = property(
        lambda s: s._get("linear_velocity"), lambda s, v: s._set("linear_velocity", v), doc="[m/s]"
    )
    angular_velocity = property(
        lambda s: s._get("angular_velocity"), lambda s, v: s._set("angular_velocity", v), doc="[rad/s]"
    )
    friction = property(lambda s: float(s._get("friction")), lambda s, v: s._set("friction", v))
    restitution = property(lambda s: float(s._get("restitution")), lambda s, v: s._set("restitution", v))
    color = property(lambda s: s._get("color"), lambda s, v: s._set("color", v))
    linear_damping = property(
        lambda s: float(s._get("linear_damping")), lambda s, v: s._set("linear_damping", v)
    )
    angular_damping = property(
        lambda s: float(s._get("angular_damping")), lambda s, v: s._set("angular_damping", v)
    )

    collision_group = property(
        lambda s: int(s._get("collision_group")), lambda s, v: s._set("collision_group", v),
        doc="Bullet's collision filter group bits (wb.DEFAULT_FILTER, wb.STATIC_FILTER, ...)")
    collision_mask = property(
        lambda s: int(s._get("collision_mask")), lambda s, v: s._set("collision_mask", v),
        doc="the groups this body collides with (and is hit by rays of): wb.ALL_FILTER = -1")

    @property
    def interpolated_position(self):
        """Pose blended between the last two fixed steps by the leftover time (for rendering)."""
        return self._get("interp_position")

    @property
    def interpolated_rotation(self):
        return self._get("interp_rotation")

    @property
    def mass(self):
        return float(self._get("mass"))

    @property
    def inertia(self):
        """Principal moments of inertia [kg m²] about the centre, body frame."""
        return self._get("inertia")

    @property
    def is_static(self):
        return self._get("mass") == 0.0

    @property
    def shape(self):
        check(self._world, self)
        return self._world.bodies_storage.shapes[self.index]

    @property
    def activation_state(self):
        """Bullet's activation state: wb.ACTIVE_TAG, ISLAND_SLEEPING, WANTS_DEACTIVATION,
        DISABLE_DEACTIVATION or DISABLE_SIMULATION."""
        return int(self._world.get_activation_states([self])[0])

    @activation_state.setter
    def activation_state(self, state):
        self._world.set_activation_states([self], state)

    @property
    def is_sleeping(self):
        return self.activation_state == ISLAND_SLEEPING

    def activate(self):
        """Wake the body and its island."""
        self._world.activate([self])

    def set_sleeping_thresholds(self, linear=LINEAR_SLEEPING_THRESHOLD, angular=ANGULAR_SLEEPING_THRESHOLD):
        """[m/s], [rad/s]: below both for the world's deactivation time, the body may sleep."""
        self._world.set_sleeping_thresholds([self], linear, angular)

    @property
    def sleeping_thresholds(self):
        return tuple(self._get("sleep_threshold").tolist())

    def apply_impulse(self, impulse, point=None):
        self._world.apply_impulses([self], np.asarray([impulse]), None if point is None else [point])

    def apply_force(self, force, point=None):
        self._world.apply_forces([self], np.asarray([force]), None if point is None else [point])

    def apply_torque(self, torque):
        self._world.apply_torques([self], np.asarray([torque]))


class BodyArray:
    """A batch of handles (what create_bodies returns); indexable and iterable like a list."""

    __slots__ = ("_world", "indices", "generations")

    def __init__(self, world, indices, generations):
        self._world = world
        self.indices = np.asarray(indices, dtype=np.int32)
        self.generations = np.asarray(generations, dtype=np.uint32)

    def __len__(self):
        return len(self.indices)

    def __getitem__(self, k):
        if isinstance(k, slice) or isinstance(k, np.ndarray):
            return BodyArray(self._world, self.indices[k], self.generations[k])
        return Body(self._world, self.indices[k], self.generations[k])

    def __iter__(self):
        for i, g in zip(self.indices.tolist(), self.generations.tolist()):
            yield Body(self._world, i, g)

    def __repr__(self):
        return f"BodyArray(n={len(self)})"


def check(world, body):
    """Raise InvalidHandleError unless ``body`` is a handle of a live body of ``world``."""
    if not isinstance(body, Body):
        raise InvalidHandleError(f"expected a body handle, got {body!r}")
    if body._world is not world:
        raise InvalidHandleError(f"{body!r} belongs to another world")
    world.bodies_storage.check(body.index, body.generation)


def is_live(world, body):
    try:
        check(world, body)
        return True
    except InvalidHandleError:
        return False


def resolve(world, bodies):
    """(slots, generations) of a handle batch, validated; None means every live body."""
    st = world.bodies_storage
    if bodies is None:
        idx = st.live_indices()
        return idx, st.generation[idx]
    if isinstance(bodies, Body):
        bodies = [bodies]
    if isinstance(bodies, BodyArray):
        if bodies._world is not world:
            raise InvalidHandleError("these handles belong to another world")
        idx, gen = bodies.indices, bodies.generations
    else:
        bodies = list(bodies)
        for b in bodies:
            if not isinstance(b, Body):
                raise InvalidHandleError(f"expected a body handle, got {b!r}")
            if b._world is not world:
                raise InvalidHandleError(f"{b!r} belongs to another world")
        idx = np.array([b.index for b in bodies], dtype=np.int32)
        gen = np.array([b.generation for b in bodies], dtype=np.uint32)
    st.check_many(idx, gen)
    return idx, gen
