"""The world: a façade over its parts. It builds them, steps them with Bullet's stepSimulation
semantics, and forwards each public call to the module that owns it:

=====================  ======================================================================
part                   where
=====================  ======================================================================
the fixed step         warpbody/pipeline.py (stage order, captured graph, step flags)
bodies                 warpbody/bodies.py (storage; create, destroy, get/set, apply)
handles                warpbody/handles.py (generation-checked ids, validation)
activation, islands    warpbody/island.py
constraints            warpbody/joints.py
contacts               warpbody/contacts.py (buffers, ``world.contacts()``)
ray tests              warpbody/raycast.py
debug drawing          warpbody/debug_draw.py (``world.viz``), images warpbody/render.py
=====================  ======================================================================
"""

import math

import numpy as np
import warp as wp

from . import bodies as _bodies
from . import debug_draw, integrate, island, log, raycast, substeps as _substeps
from . import snapshot as _snapshot
from . import joints as _joints
from . import worlds as _worlds
from . import validation as _v
from .bodies import (ALL_FILTER, DEFAULT_COLOR, DEFAULT_FILTER, DEFAULT_FRICTION, DEFAULT_RESTITUTION, IDENTITY_ROTATION,
                     ZERO3, BodyStorage)
from .broadphase import Broadphase
from .constraint_graph import ConstraintGraph
from .contacts import ContactBuffers, contacts_view
from .errors import InvalidArgumentError
from . import handles as _handles
from .handles import BodyArray, check, resolve, resolve_call
from .island import Islands
from .joints import JointStorage
from .pipeline import StepPipeline, graphs_supported

# Tolerance on the accumulator so that e.g. three steps of 1/180 s make one step of 1/60 s.
_ACCUMULATOR_EPS = 1.0e-9


class World:
    """A rigid-body world. y is up, SI units.

    Args:
        gravity: [m/s²] world gravity.
        device: Warp device the simulation runs on ("cpu" or "cuda:0").
        solver_substeps: substeps per fixed step (Box2D v3's soft step uses 4; 8 holds a tower of
            20 unit boxes within 1 cm, see docs/INTERNALS.md), or ``"auto"``: each step takes the
            substeps its deepest stack needs (warpbody/substeps.py).
        use_graph: replay the fixed step from a captured Warp graph (default: when supported).
        sleeping: let resting islands fall asleep (Bullet's deactivation; ``False`` is Bullet's
            DISABLE_DEACTIVATION for the whole world).
        on_non_finite: what a step that makes a pose or velocity non-finite does (``on_non_finite``).
        worlds: independent worlds stepped together, each body in one or (static) in all (warpbody/worlds.py).
    """

    def __init__(self, gravity=(0.0, -9.81, 0.0), device="cpu", solver_substeps=8, use_graph=None,
                 initial_capacity=64, sleeping=True, on_non_finite="raise", worlds=1):
        worlds = _worlds.world_count(worlds)
        log.init_warp(device)
        self.on_non_finite = on_non_finite
        self.device = wp.get_device(device)
        gravity = _v.vec3(gravity, "gravity")
        substeps = _substeps.setting(solver_substeps)
        sleeping = _v.flag(sleeping, "sleeping")
        use_graph = graphs_supported(self.device) if use_graph is None else _v.flag(use_graph, "use_graph")
        self.bodies_storage = BodyStorage(self.device, initial_capacity, use_graph, worlds)
        cap = self.bodies_storage.capacity
        self.broadphase = Broadphase(self.device, cap, num_worlds=worlds)
        self.contacts_buffers = ContactBuffers(self.device, 4 * cap, cap)
        self.constraint_graph = ConstraintGraph(self.device, 4 * cap, cap, num_worlds=worlds)
        self.islands = Islands(self.device, cap)
        self.interpolation = integrate.Interpolation(self.device, cap)
        self.joint_storage = JointStorage(self.device)
        self.pipeline = StepPipeline(
            self.device, self.bodies_storage, self.broadphase, self.contacts_buffers, self.constraint_graph,
            self.islands, self.interpolation, self.joint_storage, gravity, substeps, sleeping,
            island.DEACTIVATION_TIME, use_graph)
        self._local_time = 0.0  # [s] accumulated time not yet simulated (Bullet's m_localTime)
        self.ray_caster = raycast.RayCaster(self.device)
        self.viz = debug_draw.Viz(self.device)  # debug mode, drawer, line buffers, renderer

    # ------------------------------------------------------------------------------------------
    # stepping (the stages: warpbody/pipeline.py)
    def step(self, dt, max_substeps=1, fixed_dt=1.0 / 60.0):
        """Advance by ``dt`` seconds with Bullet's ``stepSimulation`` semantics.

        With ``max_substeps > 0``, time accumulates and ``floor(accumulated / fixed_dt)`` fixed steps
        run, at most ``max_substeps``; time beyond that is dropped (the spiral-of-death guard). Bodies'
        ``interpolated_*`` poses blend the last two steps by the leftover time. With
        ``max_substeps == 0`` one variable step of ``dt`` runs. Returns the number of steps taken.
        """
        dt = _v.non_negative(dt, "dt")
        fixed_dt = _v.positive(fixed_dt, "fixed_dt")
        max_substeps = _v.integer(max_substeps, "max_substeps", lo=0)
        if max_substeps == 0:
            if dt == 0.0:
                return 0
            n, h = 1, dt
        else:
            self._local_time += dt
            n = int(math.floor(self._local_time / fixed_dt + _ACCUMULATOR_EPS))
            self._local_time = max(self._local_time - n * fixed_dt, 0.0)
            n = min(n, int(max_substeps))  # the clamped-off steps' time is lost, as in Bullet
            h = fixed_dt
        if n > 0:
            self.pipeline.run_fixed_steps(n, h, lambda slots: _bodies.handle_non_finite(self, slots))
        alpha = 1.0 if max_substeps == 0 else self._local_time / fixed_dt
        self.pipeline.interpolate(alpha)
        return n

    def profile_step(self, dt=1.0 / 60.0):
        """Run one fixed step uncaptured, timing each stage; returns {stage: seconds} (StepPipeline.profile_step)."""
        return self.pipeline.profile_step(_v.positive(dt, "dt"), lambda slots: _bodies.handle_non_finite(self, slots))

    @property
    def on_non_finite(self):
        """``"raise"`` (default): a fixed step that leaves a pose or velocity non-finite raises
        ``wb.SimulationError`` naming the bodies (``.bodies``); ``"disable_simulation"``: those
        bodies become DISABLE_SIMULATION and the step runs again, with a ``WarpbodyWarning``. Either
        way the step is rolled back first, checked on the device (one flag per step): every body is
        as before it (pose, velocities, activation state, sleep timer), and so are ``time`` and
        ``step_count`` (the time of the failed step and of the call's later ones is dropped, as
        beyond ``max_substeps``); the contact history and the constraints' impulses start afresh
        (the next step has no warm start), and pending forces stay pending."""
        return self._on_non_finite

    @on_non_finite.setter
    def on_non_finite(self, policy):
        if not isinstance(policy, str) or policy not in _bodies.ON_NON_FINITE:
            raise InvalidArgumentError(f"on_non_finite must be one of {_bodies.ON_NON_FINITE}, got {policy!r}")
        self._on_non_finite = policy

    @property
    def time(self):
        """[s] simulated time: the sum of the steps taken (fixed steps × fixed_dt, plus variable steps)."""
        return self.pipeline.time

    @property
    def local_time(self):
        """[s] time ``step`` accumulated but not simulated yet (< fixed_dt; Bullet's m_localTime):
        interpolated poses are ``local_time / fixed_dt`` past the last step. Read-only."""
        return self._local_time

    @property
    def step_count(self):
        """Steps taken since the world was made (fixed or variable, each counts once)."""
        return self.pipeline.step_count

    @property
    def uses_graph(self):
        """True when the fixed step is replayed from a captured Warp graph."""
        return self.pipeline.use_graph

    @property
    def gravity(self):
        """[m/s²] (3,) world gravity; a read-only copy (assign ``world.gravity = ...`` to change it)."""
        return _v.read_only(self.pipeline.gravity.copy())

    @gravity.setter
    def gravity(self, g):
        self.pipeline.gravity = _v.vec3(g, "gravity")
        self.pipeline.invalidate()

    @property
    def solver_substeps(self):
        """Substeps per fixed step (set at construction); with ``"auto"``, those of the last step."""
        return self.pipeline.substeps

    @property
    def solver_iterations(self):
        """Biased velocity passes per substep, each followed by the substep's one relax pass."""
        return self.pipeline.solver_iterations

    @solver_iterations.setter
    def solver_iterations(self, n):
        self.pipeline.solver_iterations = _v.integer(n, "solver_iterations", lo=1)
        self.pipeline.invalidate()

    def contacts(self):
        """The contact points of the last fixed step: a ``wb.Contacts`` of numpy arrays (see contacts_view)."""
        return contacts_view(self.contacts_buffers, self.pipeline.substeps)

    # ------------------------------------------------------------------------------------------
    # save, restore, determinism (warpbody/snapshot.py)
    save_state = _snapshot.save_state  # their docstrings: warpbody/snapshot.py
    save = _snapshot.save
    state_hash = _snapshot.state_hash

    def restore_state(self, snapshot):
        """Go back to ``snapshot`` (``save_state()``'s, or a file ``save()`` wrote): see snapshot.restore_state."""
        self._local_time = _snapshot.restore_state(self, snapshot)

    # ------------------------------------------------------------------------------------------
    # many worlds in one (warpbody/worlds.py; their docstrings there)
    num_worlds = property(lambda self: self.bodies_storage.num_worlds, doc="Worlds stepped together (1: a plain world).")
    default_world = property(lambda self: self.bodies_storage.default_world, doc="where in_world's bodies go (or None)")
    set_default_world = _worlds.set_default_world
    in_world = _worlds.in_world
    bodies_in_world = _worlds.bodies_in_world
    bodies_by_world = _worlds.bodies_by_world
    reset_worlds = _worlds.reset_worlds

    # ------------------------------------------------------------------------------------------
    # debug drawing and rendering (warpbody/debug_draw.py, warpbody/render.py)
    set_debug_mode = debug_draw.set_debug_mode  # their docstrings: warpbody/debug_draw.py
    get_debug_mode = debug_draw.get_debug_mode
    toggle_debug_flag = debug_draw.toggle_debug_flag
    debug_lines = debug_draw.debug_lines
    set_debug_drawer = debug_draw.set_debug_drawer
    get_debug_drawer = debug_draw.get_debug_drawer
    debug_draw_world = debug_draw.debug_draw_world

    handle = _handles.handle_of  # the handle of the live body in a slot

    # ------------------------------------------------------------------------------------------
    # creation and destruction (warpbody/bodies.py)
    def create_body(self, shape, mass=1.0, color=DEFAULT_COLOR, position=ZERO3, rotation=IDENTITY_ROTATION,
                    friction=DEFAULT_FRICTION, restitution=DEFAULT_RESTITUTION, linear_velocity=ZERO3,
                    angular_velocity=ZERO3, collision_group=None, collision_mask=None, inertia=None, world=None):
        """Create one body; ``mass == 0`` makes it static. Returns its handle.

        ``collision_group``/``collision_mask``: Bullet's filter bits (None: dynamic bodies
        DEFAULT_FILTER / ALL_FILTER, static ones STATIC_FILTER / ALL_FILTER ^ STATIC_FILTER).
        ``inertia`` [kg m²]: a dynamic body's principal moments (Bullet's localInertia; None: the shape's solid's).
        ``world``: its world where ``num_worlds > 1`` (bodies.world_index_of: None, SHARED_WORLD)."""
        return _bodies.create_one(self, shape, mass, color, position, rotation, friction, restitution, linear_velocity,
                                  angular_velocity, collision_group, collision_mask, inertia, world)

    def create_bodies(self, shapes, masses, positions, rotations=None, colors=None,
                      friction=DEFAULT_FRICTION, restitution=DEFAULT_RESTITUTION,
                      linear_velocities=None, angular_velocities=None, collision_group=None,
                      collision_mask=None, inertias=None, worlds=None):
        """Create n bodies in one call from arrays; returns a BodyArray of their handles.

        ``shapes`` is one Shape for all or a sequence of n; ``masses`` a scalar or (n,);
        ``positions`` (n, 3); ``rotations`` (n, 4) (x, y, z, w); ``colors`` (n, 3) or one RGB;
        ``friction``/``restitution`` scalars or (n,); ``collision_group``/``collision_mask``
        integers or (n,) (None: Bullet's defaults for dynamic and static bodies); ``inertias``
        (n, 3) or one (3,) principal moments [kg m²] of the dynamic bodies (0 for static ones; None:
        the shapes' solids'); ``worlds`` one world index or (n,) (as create_body's ``world``)."""
        return _bodies.create_bodies(self, shapes, masses, positions, rotations, colors, friction, restitution,
                                     linear_velocities, angular_velocities, collision_group, collision_mask, inertias,
                                     worlds)

    def destroy_body(self, body):
        """Destroy one body (its handle, and every copy of it, becomes invalid)."""
        check(self, body)
        i = body.index
        if not _bodies.destroy_one(self, i):  # the one-body path; else the batch's
            _bodies.destroy_bodies(self, np.array([i], np.int32), one_tried=True)

    def destroy_bodies(self, bodies):
        """Destroy many bodies in one call: what touched them wakes, their constraints go."""
        if bodies is None:  # None means every body to the getters; here it is a mistake
            raise InvalidArgumentError("destroy_bodies needs the bodies to destroy, got None")
        _bodies.destroy_bodies(self, resolve(self, bodies)[0])

    # ------------------------------------------------------------------------------------------
    # ray tests (warpbody/raycast.py)
    def ray_test(self, ray_from, ray_to, collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
                 exclude_static=False, exclude=(), world=None):
        """Closest hit of the segment ray_from → ray_to: a ``RayHit`` (has_hit, body handle, point,
        normal, fraction of the segment). Bodies are tested when (collision_group & body.mask) and
        (body.group & collision_mask), skipping static ones with ``exclude_static`` and the
        handles in ``exclude``. A ray starting inside a shape does not hit that shape (Bullet's
        behaviour). Sees every create/destroy/move since the last step. ``world``: the ray's world
        (needed where ``num_worlds > 1``; it sees that world and the shared bodies)."""
        return raycast.ray_test(self, ray_from, ray_to, collision_group, collision_mask, exclude_static,
                                exclude, world)

    def ray_test_all(self, ray_from, ray_to, collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
                     exclude_static=False, exclude=(), world=None):
        """Every body the segment enters, as a list of ``RayHit`` sorted by fraction (ties by slot)."""
        return raycast.ray_test_all(self, ray_from, ray_to, collision_group, collision_mask,
                                    exclude_static, exclude, world)

    def ray_cast_batch(self, origins, ends, collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
                       exclude_static=False, exclude=(), worlds=None):
        """Closest hits of n rays (numpy or Warp (n, 3)) in one kernel launch: a ``RayCastResult``
        of numpy arrays (hit, body slot or -1, point, normal, fraction). Any number of rays; ``worlds``
        one world for all or (n,) (raycast.ray_worlds)."""
        return raycast.ray_cast_batch(self, origins, ends, collision_group, collision_mask, exclude_static,
                                      exclude, worlds)

    def ray_cast_batch_all(self, origins, ends, max_hits=raycast.DEFAULT_MAX_HITS,
                           collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
                           exclude_static=False, exclude=(), worlds=None):
        """All hits of n rays, the ``max_hits`` nearest of each kept (sorted); ``overflow`` counts,
        per ray, the hits that did not fit; ``worlds`` as ray_cast_batch's."""
        return raycast.ray_cast_batch_all(self, origins, ends, max_hits, collision_group, collision_mask,
                                          exclude_static, exclude, worlds)

    def shoot_box(self, camera, x, y, speed=raycast.SHOOT_BOX_SPEED,
                  half_extents=raycast.SHOOT_BOX_HALF_EXTENTS, mass=raycast.SHOOT_BOX_MASS,
                  color=raycast.SHOOT_BOX_COLOR, world=None):
        """The Bullet book's ShootBox: a box created at the camera, moving at ``speed`` [m/s] along the
        picking ray through pixel (x, y), in ``world`` (as create_body's). Returns its handle."""
        return raycast.shoot_box(self, camera, x, y, speed, half_extents, mass, color, world)

    def destroy_at(self, camera, x, y, world=None):
        """Destroy the first non-static body under pixel (x, y) (static bodies, the ground among
        them, are transparent to it, as to the Bullet book's picking); True when one was destroyed.
        ``world``: the world the picking ray is cast in (as ray_test's)."""
        return raycast.destroy_at(self, camera, x, y, world)

    @property
    def body_count(self):
        """Live bodies."""
        return self.bodies_storage.count

    @property
    def capacity(self):
        """Body slots allocated (grows by doubling as bodies are created)."""
        return self.bodies_storage.capacity

    @property
    def bodies(self):
        """Every live body, in slot order: row k of ``positions`` etc. belongs to ``bodies[k]``."""
        idx = self.bodies_storage.live_indices()
        return BodyArray(self, idx, self.bodies_storage.generation[idx])

    # ------------------------------------------------------------------------------------------
    # batch access, bodies first (Bullet's object, then value). ``bodies``: a Body, a BodyArray, a
    # list of Body, or None for every live body (slot order). Getters return read-only copies.
    def get_positions(self, bodies=None):
        """[m] (n, 3) centres of mass (a read-only copy; write with ``set_positions``)."""
        return self._get_batch("position", bodies)

    def get_rotations(self, bodies=None):
        """(n, 4) unit quaternions (x, y, z, w) (a read-only copy; write with ``set_rotations``)."""
        return self._get_batch("rotation", bodies)

    def get_linear_velocities(self, bodies=None):
        """[m/s] (n, 3) (a read-only copy; write with ``set_linear_velocities``)."""
        return self._get_batch("linear_velocity", bodies)

    def get_angular_velocities(self, bodies=None):
        """[rad/s] (n, 3), world frame (a read-only copy; write with ``set_angular_velocities``)."""
        return self._get_batch("angular_velocity", bodies)

    def get_interpolated_positions(self, bodies=None):
        """[m] (n, 3) positions blended by the leftover time, for rendering (a read-only copy)."""
        return self._get_batch("interp_position", bodies)

    def get_interpolated_rotations(self, bodies=None):
        """(n, 4) rotations blended by the leftover time, for rendering (a read-only copy)."""
        return self._get_batch("interp_rotation", bodies)

    positions = property(get_positions, doc="[m] (n, 3) of every live body; a read-only copy")
    rotations = property(get_rotations, doc="(n, 4) of every live body; a read-only copy")
    linear_velocities = property(get_linear_velocities, doc="[m/s] (n, 3) of every live body; a read-only copy")
    angular_velocities = property(get_angular_velocities, doc="[rad/s] (n, 3) of every live body; a read-only copy")

    def set_positions(self, bodies, values):
        """Teleport ``bodies`` to ``values`` [m] (n, 3); they wake."""
        self._set_batch("set_positions(bodies, values)", "position", bodies, values)

    def set_rotations(self, bodies, values):
        """Set rotations (n, 4) (x, y, z, w), unit (near-unit ones are renormalised); they wake."""
        self._set_batch("set_rotations(bodies, values)", "rotation", bodies, values)

    def set_linear_velocities(self, bodies, values):
        """Set linear velocities [m/s] (n, 3) (static bodies: zeros only); they wake."""
        self._set_batch("set_linear_velocities(bodies, values)", "linear_velocity", bodies, values)

    def set_angular_velocities(self, bodies, values):
        """Set angular velocities [rad/s] (n, 3), world frame; they wake."""
        self._set_batch("set_angular_velocities(bodies, values)", "angular_velocity", bodies, values)

    def _get_batch(self, name, bodies):
        return _bodies.get_batch(self, name, resolve(self, bodies)[0])

    def _set_batch(self, call, name, bodies, values):
        _bodies.set_batch(self, name, values, resolve_call(self, call, bodies, values)[0])

    def apply_impulses(self, bodies, impulses, points=None):
        """Impulses [N s] (n, 3) at world points [m] (default: the centres), applied now."""
        idx = resolve_call(self, "apply_impulses(bodies, impulses, points=None)", bodies, impulses, points)[0]
        _bodies.apply_impulses(self, idx, impulses, points)

    def apply_forces(self, bodies, forces, points=None):
        """Forces [N] (n, 3) at world points [m] (default: the centres), through the next step() call."""
        idx = resolve_call(self, "apply_forces(bodies, forces, points=None)", bodies, forces, points)[0]
        _bodies.apply_forces(self, idx, forces, points)

    def apply_torques(self, bodies, torques):
        """Torques [N m] (n, 3), world frame, through the next step() call."""
        _bodies.apply_torques(self, resolve_call(self, "apply_torques(bodies, torques)", bodies, torques)[0], torques)

    # ------------------------------------------------------------------------------------------
    # activation, Bullet's vocabulary (warpbody/island.py)
    @property
    def sleeping(self):
        """Whether resting islands may fall asleep."""
        return self.pipeline.sleeping

    @sleeping.setter
    def sleeping(self, enabled):
        self.pipeline.sleeping = enabled = _v.flag(enabled, "sleeping")
        if not enabled:
            island.wake(self, self.bodies_storage.live_indices())
        self.pipeline.invalidate()

    @property
    def deactivation_time(self):
        """[s] how long a body must stay below its thresholds before it wants deactivation."""
        return self.pipeline.deactivation_time

    @deactivation_time.setter
    def deactivation_time(self, t):
        self.pipeline.deactivation_time = _v.non_negative(t, "deactivation_time")
        self.pipeline.invalidate()

    def get_activation_states(self, bodies=None):
        """(n,) int activation states (wb.ACTIVE_TAG, ...; a read-only copy)."""
        idx, _ = resolve(self, bodies, "get_activation_states(bodies=None)")
        return _v.read_only(self.bodies_storage.activation_state.numpy()[idx].copy())

    @property
    def awake_count(self):
        """Live dynamic bodies that are simulated (not asleep, not DISABLE_SIMULATION)."""
        return island.awake_count(self.bodies_storage)

    def activate(self, bodies):
        """Wake the bodies and their islands (Bullet's activate(): the timers restart)."""
        island.wake(self, resolve(self, bodies, "activate(bodies)")[0])

    def set_activation_states(self, bodies, state):
        """Bullet's forceActivationState for every body of ``bodies`` (static ones keep theirs)."""
        idx = resolve_call(self, "set_activation_states(bodies, state)", bodies, state)[0]
        island.set_activation_states(self, idx, state)

    def set_sleeping_thresholds(self, bodies, linear=island.LINEAR_SLEEPING_THRESHOLD,
                                angular=island.ANGULAR_SLEEPING_THRESHOLD):
        """[m/s], [rad/s]: below both for ``deactivation_time``, a body may sleep."""
        idx = resolve_call(self, "set_sleeping_thresholds(bodies, linear, angular)", bodies, linear, angular)[0]
        island.set_sleeping_thresholds(self.bodies_storage, idx, linear, angular)

    # ------------------------------------------------------------------------------------------
    # constraints (warpbody/joints.py)
    def add_constraint(self, constraint, disable_collisions_between_linked_bodies=False):
        """Add a 6-DOF constraint (or a preset); its bodies join one island. With
        ``disable_collisions_between_linked_bodies`` the two bodies stop colliding with each other."""
        self.add_constraints([constraint], disable_collisions_between_linked_bodies)
        return constraint

    def add_constraints(self, constraints, disable_collisions_between_linked_bodies=False):
        """Add many constraints in one call (each colored on its own, the step graph kept); all or none."""
        _joints.add_constraints(self, constraints, disable_collisions_between_linked_bodies)

    def remove_constraint(self, constraint):
        """Remove a constraint added to this world; its bodies wake and move freely."""
        _joints.remove_constraint(self, constraint)

    @property
    def constraints(self):
        """The constraints in this world, in slot order."""
        return list(self.joint_storage.constraints)
