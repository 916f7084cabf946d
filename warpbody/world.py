"""The world: bodies, Bullet's stepSimulation semantics, and the captured step pipeline."""

import math

import numpy as np
import warp as wp

from . import integrate
from . import validation as _v
from .bodies import BodyStorage
from .errors import InvalidArgumentError, InvalidHandleError
from .handles import Body, BodyArray
from .shapes import Shape, check_shape

DEFAULT_FRICTION = 0.6
DEFAULT_RESTITUTION = 0.0
# Tolerance on the accumulator so that e.g. three steps of 1/180 s make one step of 1/60 s.
_ACCUMULATOR_EPS = 1.0e-9

_SETTABLE_VEC3 = ("position", "linear_velocity", "angular_velocity", "color")
_SETTABLE_SCALAR = ("friction", "restitution", "linear_damping", "angular_damping")


class World:
    """A rigid-body world. y is up, SI units.

    Args:
        gravity: [m/s²] world gravity.
        device: Warp device the simulation runs on ("cpu" or "cuda:0").
        solver_substeps: substeps per fixed step (Box2D v3's soft step uses 4).
        use_graph: replay the fixed step from a captured Warp graph (default: when supported).
    """

    def __init__(self, gravity=(0.0, -9.81, 0.0), device="cpu", solver_substeps=4, use_graph=None,
                 initial_capacity=64):
        wp.init()
        self.device = wp.get_device(device)
        self._gravity = _v.vec3(gravity, "gravity")
        substeps = int(solver_substeps)
        if substeps < 1 or substeps != solver_substeps:
            raise InvalidArgumentError(f"solver_substeps must be an integer >= 1, got {solver_substeps}")
        self._substeps = substeps
        self.bodies_storage = BodyStorage(self.device, initial_capacity)
        self._shapes = [None] * self.bodies_storage.capacity  # host: the Shape object of each slot
        # device scalars the captured graph reads, so changing them needs no re-capture
        self._dt = wp.array([1.0 / 60.0], dtype=float, device=self.device)
        self._alpha = wp.array([1.0], dtype=float, device=self.device)
        self._use_graph = _graphs_supported(self.device) if use_graph is None else bool(use_graph)
        self._graph = None
        self._graph_dt = None
        self.local_time = 0.0  # [s] accumulated time not yet simulated (Bullet's m_localTime)
        self.time = 0.0  # [s] simulated time
        self.step_count = 0  # fixed steps taken

    # ------------------------------------------------------------------------------------------
    # stepping
    def step(self, dt, max_substeps=1, fixed_dt=1.0 / 60.0):
        """Advance by ``dt`` seconds with Bullet's ``stepSimulation`` semantics.

        With ``max_substeps > 0``, time accumulates and ``floor(accumulated / fixed_dt)`` fixed steps
        run, at most ``max_substeps``; time beyond that is dropped (the spiral-of-death guard). Bodies'
        ``interpolated_*`` poses blend the last two steps by the leftover time. With
        ``max_substeps == 0`` one variable step of ``dt`` runs. Returns the number of steps taken.
        """
        dt = _v.non_negative(dt, "dt")
        fixed_dt = _v.positive(fixed_dt, "fixed_dt")
        if int(max_substeps) != max_substeps or max_substeps < 0:
            raise InvalidArgumentError(f"max_substeps must be an integer >= 0, got {max_substeps}")
        if max_substeps == 0:
            if dt == 0.0:
                return 0
            n, h = 1, dt
        else:
            self.local_time += dt
            n = int(math.floor(self.local_time / fixed_dt + _ACCUMULATOR_EPS))
            self.local_time = max(self.local_time - n * fixed_dt, 0.0)
            n = min(n, int(max_substeps))  # the clamped-off steps' time is lost, as in Bullet
            h = fixed_dt
        if n > 0:
            self._run_fixed_steps(n, h)
        alpha = 1.0 if max_substeps == 0 else self.local_time / fixed_dt
        self._write_scalar(self._alpha, alpha)
        integrate.interpolate_transforms(self.bodies_storage, self._alpha)
        return n

    def _simulate_fixed_step(self):
        """One fixed step: the whole pipeline, launched inside the captured graph."""
        b, dt, substeps = self.bodies_storage, self._dt, self._substeps
        integrate.store_previous_transforms(b)
        for _ in range(substeps):
            integrate.integrate_velocities(b, dt, substeps, self._gravity)
            integrate.integrate_positions(b, dt, substeps)

    def _run_fixed_steps(self, n, h):
        if self._graph_dt != h:
            self._write_scalar(self._dt, h)
            self._graph_dt = h
        if self._use_graph:
            graph = self._fixed_step_graph()
            for _ in range(n):
                wp.capture_launch(graph)
        else:
            for _ in range(n):
                self._simulate_fixed_step()
        integrate.clear_forces(self.bodies_storage)  # user forces last one step() call, as in Bullet
        self.time += n * h
        self.step_count += n

    def _fixed_step_graph(self):
        if self._graph is None:
            with wp.ScopedCapture(device=self.device) as capture:
                self._simulate_fixed_step()
            self._graph = capture.graph
        return self._graph

    def _invalidate_graph(self):
        self._graph = None

    def _write_scalar(self, arr, value):
        if self.device.is_cpu:
            arr.numpy()[0] = value
        else:
            arr.fill_(value)

    @property
    def uses_graph(self):
        """True when the fixed step is replayed from a captured Warp graph."""
        return self._use_graph

    @property
    def gravity(self):
        return self._gravity.copy()

    @gravity.setter
    def gravity(self, g):
        self._gravity = _v.vec3(g, "gravity")
        self._invalidate_graph()

    @property
    def solver_substeps(self):
        return self._substeps

    # ------------------------------------------------------------------------------------------
    # creation and destruction
    def create_body(self, shape, mass=1.0, color=(0.8, 0.8, 0.8), position=(0.0, 0.0, 0.0),
                    rotation=(0.0, 0.0, 0.0, 1.0), friction=DEFAULT_FRICTION,
                    restitution=DEFAULT_RESTITUTION, linear_velocity=(0.0, 0.0, 0.0),
                    angular_velocity=(0.0, 0.0, 0.0)):
        """Create one body; ``mass == 0`` makes it static. Returns its handle."""
        check_shape(shape)
        arr = self.create_bodies(
            shape, masses=[_v.scalar(mass, "mass")], positions=[_v.vec3(position, "position")],
            rotations=[_v.quat(rotation)], colors=[_v.vec3(color, "color")],
            friction=friction, restitution=restitution,
            linear_velocities=[_v.vec3(linear_velocity, "linear_velocity")],
            angular_velocities=[_v.vec3(angular_velocity, "angular_velocity")],
        )
        return arr[0]

    def create_bodies(self, shapes, masses, positions, rotations=None, colors=None,
                      friction=DEFAULT_FRICTION, restitution=DEFAULT_RESTITUTION,
                      linear_velocities=None, angular_velocities=None):
        """Create n bodies in one call from arrays; returns a BodyArray of their handles.

        ``shapes`` is one Shape for all or a sequence of n; ``masses`` a scalar or (n,);
        ``positions`` (n, 3); ``rotations`` (n, 4) (x, y, z, w); ``colors`` (n, 3) or one RGB;
        ``friction``/``restitution`` scalars or (n,).
        """
        pos = np.asarray(positions, dtype=np.float64) if not hasattr(positions, "numpy") else positions
        pos = _v.batch(pos, len(pos) if np.ndim(pos) == 2 else -1, 3, "positions")
        n = len(pos)
        shape_list = self._shape_list(shapes, n)
        m = np.broadcast_to(_v.batch(np.atleast_1d(masses), np.size(masses), None, "masses"), (n,)) \
            if np.size(masses) in (1, n) else None
        if m is None:
            raise InvalidArgumentError(f"masses must be a scalar or have {n} entries")
        if np.any(m < 0):
            raise InvalidArgumentError(f"mass must be >= 0 (0 makes a static body), got {m[m < 0][0]}")
        for k, s in enumerate(shape_list):
            if not s.can_be_dynamic and m[k] > 0:
                raise InvalidArgumentError(f"{type(s).__name__} is static only: mass must be 0")
        rot = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)) if rotations is None else \
            _v.quats(_v.batch(rotations, n, 4, "rotations"))
        col = _per_body(colors, n, 3, "colors", (0.8, 0.8, 0.8))
        if np.any((col < 0) | (col > 1)):
            raise InvalidArgumentError("colors must be RGB in [0, 1]")
        fr = _per_body(friction, n, None, "friction", DEFAULT_FRICTION)
        re = _per_body(restitution, n, None, "restitution", DEFAULT_RESTITUTION)
        if np.any(fr < 0) or np.any(re < 0):
            raise InvalidArgumentError("friction and restitution must be >= 0")
        lv = _per_body(linear_velocities, n, 3, "linear_velocities", (0.0, 0.0, 0.0))
        av = _per_body(angular_velocities, n, 3, "angular_velocities", (0.0, 0.0, 0.0))

        # mass properties, computed once per distinct shape
        inertia = np.zeros((n, 3))
        params = np.zeros((n, 4))
        types = np.zeros(n, dtype=np.int32)
        by_shape = {}
        for k, s in enumerate(shape_list):
            by_shape.setdefault(id(s), (s, []))[1].append(k)
        for s, ks in by_shape.values():
            ks = np.asarray(ks)
            unit = s.principal_inertia(1.0)
            inertia[ks] = unit[None, :] * m[ks, None]
            params[ks] = s.params()
            types[ks] = s.type_id
        static = m == 0
        inertia[static] = 0.0
        with np.errstate(divide="ignore"):
            inv_mass = np.where(static, 0.0, 1.0 / np.where(static, 1.0, m))
            inv_inertia = np.where(inertia > 0, 1.0 / np.where(inertia > 0, inertia, 1.0), 0.0)
        lv[static] = 0.0
        av[static] = 0.0

        # all checks passed: now mutate
        st = self.bodies_storage
        if st.reserve(n):
            self._shapes.extend([None] * (st.capacity - len(self._shapes)))
            self._invalidate_graph()
        idx = st.allocate(n)
        for name, vals in (
            ("position", pos), ("rotation", rot), ("linear_velocity", lv), ("angular_velocity", av),
            ("prev_position", pos), ("prev_rotation", rot), ("interp_position", pos),
            ("interp_rotation", rot), ("color", col), ("inertia", inertia), ("inv_inertia", inv_inertia),
            ("mass", m), ("inv_mass", inv_mass), ("friction", fr), ("restitution", re),
            ("shape_type", types), ("shape_params", params),
        ):
            st.write(name, idx, vals)
        st.write_constant("awake", idx, 1)
        for f in ("force", "torque"):
            st.write_constant(f, idx, (0.0, 0.0, 0.0))
        for f in ("linear_damping", "angular_damping"):
            st.write_constant(f, idx, 0.0)
        for k, i in enumerate(idx.tolist()):
            self._shapes[i] = shape_list[k]
        return BodyArray(self, idx, st.generation[idx])

    def destroy_body(self, body):
        self.destroy_bodies([body])

    def destroy_bodies(self, bodies):
        idx, _ = self._resolve(bodies)
        if len(np.unique(idx)) != len(idx):
            raise InvalidArgumentError("destroy_bodies: a body is listed twice")
        self.bodies_storage.release(idx)
        for i in idx.tolist():
            self._shapes[i] = None

    @property
    def body_count(self):
        return self.bodies_storage.count

    @property
    def capacity(self):
        return self.bodies_storage.capacity

    @property
    def bodies(self):
        """Every live body, in slot order: row k of ``positions`` etc. belongs to ``bodies[k]``."""
        idx = self.bodies_storage.live_indices()
        return BodyArray(self, idx, self.bodies_storage.generation[idx])

    # ------------------------------------------------------------------------------------------
    # batch access: arrays of all live bodies (slot order) or of the given handles
    def get_positions(self, bodies=None):
        return self._get_batch("position", bodies)

    def get_rotations(self, bodies=None):
        return self._get_batch("rotation", bodies)

    def get_linear_velocities(self, bodies=None):
        return self._get_batch("linear_velocity", bodies)

    def get_angular_velocities(self, bodies=None):
        return self._get_batch("angular_velocity", bodies)

    def get_interpolated_positions(self, bodies=None):
        return self._get_batch("interp_position", bodies)

    def get_interpolated_rotations(self, bodies=None):
        return self._get_batch("interp_rotation", bodies)

    positions = property(get_positions)
    rotations = property(get_rotations)
    linear_velocities = property(get_linear_velocities)
    angular_velocities = property(get_angular_velocities)

    def set_positions(self, values, bodies=None):
        self._set_batch("position", values, bodies)

    def set_rotations(self, values, bodies=None):
        self._set_batch("rotation", values, bodies)

    def set_linear_velocities(self, values, bodies=None):
        self._set_batch("linear_velocity", values, bodies)

    def set_angular_velocities(self, values, bodies=None):
        self._set_batch("angular_velocity", values, bodies)

    def apply_impulses(self, bodies, impulses, points=None):
        """Impulses [N s] at world points (default: the centres), applied now."""
        idx, _ = self._resolve(bodies)
        j = _v.batch(impulses, len(idx), 3, "impulses")
        st = self.bodies_storage
        p = st.read("position", idx) if points is None else _v.batch(points, len(idx), 3, "points")
        if not len(idx):
            return
        from .kernels import bodies as bk

        d = self.device
        wp.launch(
            bk.apply_impulses, dim=len(idx),
            inputs=[wp.array(idx, dtype=int, device=d), wp.array(j, dtype=wp.vec3, device=d),
                    wp.array(p, dtype=wp.vec3, device=d), st.position, st.rotation, st.inv_mass,
                    st.inv_inertia],
            outputs=[st.linear_velocity, st.angular_velocity], device=d,
        )

    def apply_forces(self, bodies, forces, points=None):
        """Forces [N] at world points (default: the centres), acting through the next step() call."""
        idx, _ = self._resolve(bodies)
        f = _v.batch(forces, len(idx), 3, "forces")
        st = self.bodies_storage
        p = st.read("position", idx) if points is None else _v.batch(points, len(idx), 3, "points")
        if not len(idx):
            return
        from .kernels import bodies as bk

        d = self.device
        wp.launch(
            bk.apply_forces_at_points, dim=len(idx),
            inputs=[wp.array(idx, dtype=int, device=d), wp.array(f, dtype=wp.vec3, device=d),
                    wp.array(p, dtype=wp.vec3, device=d), st.position],
            outputs=[st.force, st.torque], device=d,
        )

    def apply_torques(self, bodies, torques):
        """Torques [N m], world frame, acting through the next step() call."""
        idx, _ = self._resolve(bodies)
        t = _v.batch(torques, len(idx), 3, "torques")
        if not len(idx):
            return
        from .kernels import bodies as bk

        d = self.device
        wp.launch(
            bk.accumulate_vec3, dim=len(idx),
            inputs=[wp.array(idx, dtype=int, device=d), wp.array(t, dtype=wp.vec3, device=d)],
            outputs=[self.bodies_storage.torque], device=d,
        )

    # ------------------------------------------------------------------------------------------
    # internals used by handles
    def _resolve(self, bodies):
        """(indices, generations) of a handle batch, validated; None means every live body."""
        st = self.bodies_storage
        if bodies is None:
            idx = st.live_indices()
            return idx, st.generation[idx]
        if isinstance(bodies, Body):
            bodies = [bodies]
        if isinstance(bodies, BodyArray):
            if bodies._world is not self:
                raise InvalidHandleError("these handles belong to another world")
            idx, gen = bodies.indices, bodies.generations
        else:
            bodies = list(bodies)
            for b in bodies:
                if not isinstance(b, Body):
                    raise InvalidHandleError(f"expected a body handle, got {b!r}")
                if b._world is not self:
                    raise InvalidHandleError(f"{b!r} belongs to another world")
            idx = np.array([b.index for b in bodies], dtype=np.int32)
            gen = np.array([b.generation for b in bodies], dtype=np.uint32)
        st.check_many(idx, gen)
        return idx, gen

    def _check(self, body):
        if not isinstance(body, Body):
            raise InvalidHandleError(f"expected a body handle, got {body!r}")
        if body._world is not self:
            raise InvalidHandleError(f"{body!r} belongs to another world")
        self.bodies_storage.check(body.index, body.generation)

    def _is_live(self, body):
        try:
            self._check(body)
            return True
        except InvalidHandleError:
            return False

    def _shape_of(self, body):
        self._check(body)
        return self._shapes[body.index]

    def _get_field(self, body, name):
        self._check(body)
        return self.bodies_storage.read(name, [body.index])[0]

    def _set_field(self, body, name, value):
        self._check(body)
        if name in _SETTABLE_SCALAR:
            value = _v.scalar(value, name)
        self._set_batch(name, [value], [body])

    def _get_batch(self, name, bodies):
        idx, _ = self._resolve(bodies)
        return self.bodies_storage.read(name, idx)

    def _set_batch(self, name, values, bodies):
        idx, _ = self._resolve(bodies)
        st = self.bodies_storage
        if name == "rotation":
            vals = _v.quats(_v.batch(values, len(idx), 4, "rotations"))
        elif name in _SETTABLE_VEC3:
            vals = _v.batch(values, len(idx), 3, name + "s" if name != "position" else "positions")
            if name == "color" and np.any((vals < 0) | (vals > 1)):
                raise InvalidArgumentError("color must be RGB in [0, 1]")
        elif name in _SETTABLE_SCALAR:
            vals = _v.batch(np.asarray(values, dtype=np.float64).reshape(-1), len(idx), None, name)
            if np.any(vals < 0) or (name.endswith("damping") and np.any(vals > 1)):
                raise InvalidArgumentError(f"{name} out of range: {vals.tolist()[:4]}")
        else:
            raise InvalidArgumentError(f"{name} is read-only")
        if name in ("linear_velocity", "angular_velocity"):
            static = st.read("inv_mass", idx) == 0
            if np.any(static & np.any(vals != 0, axis=1)):
                raise InvalidArgumentError("a static body cannot be given a velocity")
        st.write(name, idx, vals)
        if name in ("position", "rotation"):  # a teleport: no interpolation smear across it
            st.write("prev_" + name, idx, vals)
            st.write("interp_" + name, idx, vals)

    def _shape_list(self, shapes, n):
        if isinstance(shapes, Shape):
            check_shape(shapes)
            return [shapes] * n
        shapes = list(shapes)
        if len(shapes) != n:
            raise InvalidArgumentError(f"shapes: expected one shape or {n}, got {len(shapes)}")
        for k, s in enumerate(shapes):
            check_shape(s, f"shapes[{k}]")
        return shapes


def _per_body(value, n, width, name, default):
    if value is None:
        value = default
    a = np.asarray(value, dtype=np.float64) if not hasattr(value, "numpy") else value.numpy()
    single = a.shape == (() if width is None else (width,))
    if single:
        a = _v.batch(a[None] if width else a.reshape(1), 1, width, name)
        return np.repeat(a, n, axis=0).copy()
    return _v.batch(a, n, width, name).copy()


def _graphs_supported(device):
    if not device.is_cpu:
        return device.is_capturable if hasattr(device, "is_capturable") else True
    major, minor = (int(x) for x in wp.config.version.split(".")[:2])
    return (major, minor) >= (1, 13)
