"""The world: bodies, Bullet's stepSimulation semantics, and the captured step pipeline."""

import contextlib
import math
import time

import numpy as np
import warp as wp

from . import contact_solver, debug_draw, integrate, island, narrowphase, raycast
from . import validation as _v
from .bodies import ALL_FILTER, DEFAULT_FILTER, BodyStorage, default_filters, filter_bits
from .broadphase import Broadphase
from .constraint_graph import ConstraintGraph
from .contacts import ContactBuffers, contacts_view
from .island import Islands
from .joints import Generic6DofConstraint, JointStorage
from . import joints as _joints
from .kernels import step as step_kernels
from .errors import InvalidArgumentError, InvalidHandleError
from .handles import Body, BodyArray
from .shapes import PLANE, Plane, Shape, check_shape

DEFAULT_FRICTION = 0.6
DEFAULT_RESTITUTION = 0.0
TREE_REBUILD_INTERVAL = 30  # fixed steps between rebuilds of a broadphase tree that was refitted
# Tolerance on the accumulator so that e.g. three steps of 1/180 s make one step of 1/60 s.
_ACCUMULATOR_EPS = 1.0e-9

_SETTABLE_VEC3 = ("position", "linear_velocity", "angular_velocity", "color")
_SETTABLE_SCALAR = ("friction", "restitution", "linear_damping", "angular_damping")


class World:
    """A rigid-body world. y is up, SI units.

    Args:
        gravity: [m/s²] world gravity.
        device: Warp device the simulation runs on ("cpu" or "cuda:0").
        solver_substeps: substeps per fixed step (Box2D v3's soft step uses 4; 8 holds a tower of
            20 unit boxes within 1 cm, see README).
        use_graph: replay the fixed step from a captured Warp graph (default: when supported).
        sleeping: let resting islands fall asleep (Bullet's deactivation; ``False`` is Bullet's
            DISABLE_DEACTIVATION for the whole world).
    """

    def __init__(self, gravity=(0.0, -9.81, 0.0), device="cpu", solver_substeps=8, use_graph=None,
                 initial_capacity=64, sleeping=True):
        wp.init()
        self.device = wp.get_device(device)
        self._gravity = _v.vec3(gravity, "gravity")
        self._substeps = _v.integer(solver_substeps, "solver_substeps", lo=1)
        self._solver_iterations = 1  # biased velocity passes per substep (then one relax)
        self._bouncy = False  # some body has restitution > 0 (the step graph then has that pass)
        self._forces_applied = False  # apply_forces/apply_torques since the last step() call
        self.bodies_storage = BodyStorage(self.device, initial_capacity)
        cap = self.bodies_storage.capacity
        self.broadphase = Broadphase(self.device, cap)
        self.contacts_buffers = ContactBuffers(self.device, 4 * cap, cap)
        self.constraint_graph = ConstraintGraph(self.device, 4 * cap, cap)
        self.islands = Islands(self.device, cap)
        self.interpolation = integrate.Interpolation(self.device, cap)
        self.joint_storage = JointStorage(self.device)
        self._sleeping = bool(sleeping)
        self._deactivation_time = island.DEACTIVATION_TIME
        self._host_views = {}  # id → (array, numpy view) of device scalars the host writes often
        self._history_stores_at_release = 0  # contacts_buffers.history_stores when a body was last destroyed
        self._guard = wp.zeros(1, dtype=int, device=self.device)
        self._find_contacts_again = wp.zeros(1, dtype=int, device=self.device)  # a sleeping island woke
        # 0 once a step ended with every body asleep (the islands stage says so); the host sets it
        # back to 1 whenever it may wake or create a body
        self._maybe_awake = wp.ones(1, dtype=int, device=self.device)
        self._tree_dirty, self._tree_built_at = True, 0
        self._steps_completed = wp.zeros(1, dtype=int, device=self.device)
        self._shapes = [None] * self.bodies_storage.capacity  # host: the Shape object of each slot
        # device scalars the captured graph reads, so changing them needs no re-capture
        self._dt = wp.array([1.0 / 60.0], dtype=float, device=self.device)
        self._alpha = wp.array([1.0], dtype=float, device=self.device)
        self._use_graph = _graphs_supported(self.device) if use_graph is None else bool(use_graph)
        self._graph = None
        self._small_graphs = {}
        self._graph_dt = None
        self.local_time = 0.0  # [s] accumulated time not yet simulated (Bullet's m_localTime)
        self.time = 0.0  # [s] simulated time
        self.step_count = 0  # fixed steps taken
        self.ray_caster = raycast.RayCaster(self.device)
        self.viz = debug_draw.Viz(self.device)  # debug mode, drawer, line buffers, renderer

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
        max_substeps = _v.integer(max_substeps, "max_substeps", lo=0)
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
        self._launch_small("interpolate", lambda: integrate.interpolate_transforms(self.bodies_storage, self.interpolation,
                                                                               self._alpha))
        return n

    def _launch_small(self, name, launches):
        """Per-call bookkeeping launches, replayed from their own small graphs (a plain launch costs
        more Python than a whole small scene's step)."""
        if not self._use_graph:
            launches()
            return
        graph = self._small_graphs.get(name)
        if graph is None:
            with wp.ScopedCapture(device=self.device) as capture:
                launches()
            graph = self._small_graphs[name] = capture.graph
        wp.capture_launch(graph)

    def _simulate_fixed_step(self, stage=None):
        """One fixed step: the whole pipeline, launched inside the captured graph."""
        stage = stage or (lambda name: contextlib.nullcontext())
        integrate.store_previous_transforms(self.bodies_storage, self.interpolation)

        def awake_step():
            wp.launch(step_kernels.set_flag, dim=1, inputs=[1], outputs=[self._find_contacts_again],
                      device=self.device)
            wp.capture_while(self._find_contacts_again, lambda: self._find_contacts(stage))
            # runs once; not at all when a buffer overflowed (the host grows it and re-runs the
            # step) or when nothing is awake
            wp.capture_while(self._guard, lambda: self._solve_fixed_step(stage))

        # a world whose every body sleeps (and that nothing woke since) skips even the broadphase
        wp.capture_if(self._maybe_awake, on_true=awake_step,
                      on_false=lambda: wp.launch(step_kernels.close_step_guard, dim=1,
                                                 outputs=[self._guard, self._steps_completed], device=self.device))

    def _find_contacts(self, stage):
        """Pairs and manifolds. A sleeping island that an awake body touches wakes here and joins
        this step (Bullet's behaviour): its own pairs were never formed, so they are found again."""
        b, c, dt = self.bodies_storage, self.contacts_buffers, self._dt
        wp.launch(step_kernels.set_flag, dim=1, inputs=[0], outputs=[self._find_contacts_again],
                  device=self.device)
        with stage("broadphase"):
            self.broadphase.find_pairs(b, dt, c, self.joint_storage)
        wp.launch(step_kernels.open_step_guard, dim=1,
                  inputs=[self.broadphase.row_overflow, c.pair_overflow, self.broadphase.awake_count],
                  outputs=[self._guard, self._steps_completed, self._maybe_awake], device=self.device)

        def manifolds():
            with stage("narrowphase"):
                narrowphase.reuse_manifolds(b, c)
                narrowphase.launch_narrowphase(b, c)
            if self._sleeping:
                with stage("islands"):
                    self.islands.wake_touched(b, c, self.broadphase, self._find_contacts_again)

        wp.capture_if(self._guard, on_true=manifolds)

    def _solve_fixed_step(self, stage):
        b, c, graph, dt, substeps = (self.bodies_storage, self.contacts_buffers, self.constraint_graph,
                                     self._dt, self._substeps)
        joints = self.joint_storage
        integrate.mark_moving_bodies(b, self.interpolation, self.broadphase)
        with stage("prepare_contacts"):
            contact_solver.prepare_contacts(b, c, dt, substeps)
        with stage("coloring"):
            graph.color(b, c.pair_count, c.pairs, c.constraint_active, c.manifold_previous)
            contact_solver.build_batches(b, c, graph)
        for substep in range(substeps):
            with stage("integrate"):
                integrate.integrate_velocities(b, dt, substeps, self._gravity, c, self.broadphase, substep > 0,
                                               has_joints=joints.count > 0)
            with stage("solver"):
                # joints rebuild their rows from the moving poses, so they warm-start every substep
                # with their own impulses (later substeps: at the end of the previous relax);
                # contacts (fixed rows) through integrate_velocities
                if substep == 0:
                    joints.solve(b, c, dt, substeps, _joints.WARM_START, first_substep=True)
                    contact_solver.warm_start(b, c, graph)
                for _ in range(self._solver_iterations):
                    joints.solve(b, c, dt, substeps, _joints.SOLVE)
                    contact_solver.solve(b, c, graph, dt, substeps, use_bias=True)
            with stage("integrate"):
                integrate.integrate_positions(b, dt, substeps, self.broadphase)
            with stage("solver"):
                joints.solve(b, c, dt, substeps, _joints.RELAX, warm_next=substep + 1 < substeps)
                contact_solver.solve(b, c, graph, dt, substeps, use_bias=False)  # relax
        with stage("solver"):
            joints.project(b)
            contact_solver.solve_positions(b, c, graph)
            if self._bouncy:  # no body has restitution: the pass is left out of the graph
                contact_solver.apply_restitution(b, c, graph)
            contact_solver.store_impulses(b, c, graph, self.broadphase)
        if self._sleeping:
            with stage("islands"):
                self.islands.update(b, c, self.broadphase, dt, self._deactivation_time, np.any(self._gravity != 0.0),
                                    joints, self._maybe_awake)
                self.broadphase.settle(b, dt)
        wp.launch(step_kernels.close_step_guard, dim=1,
                  outputs=[self._guard, self._steps_completed], device=self.device)

    def profile_step(self, dt=1.0 / 60.0):
        """Run one fixed step uncaptured, timing each stage; returns {stage: seconds}.

        The stages are the same calls the captured graph replays; timing them one by one costs the
        Python launch overhead the graph removes, reported separately as ``other`` (the
        time between the stages)."""
        times = {}

        @contextlib.contextmanager
        def timed(name):
            wp.synchronize_device(self.device)
            t0 = time.perf_counter()
            yield
            wp.synchronize_device(self.device)
            times[name] = times.get(name, 0.0) + time.perf_counter() - t0

        self._begin_steps(dt)
        self._write_scalar(self._steps_completed, 0)
        t0 = time.perf_counter()
        self._simulate_fixed_step(stage=timed)
        total = time.perf_counter() - t0
        if int(self._host_view(self._steps_completed)[0]) != 1:
            self._grow_contact_buffers()
            return self.profile_step(dt)
        self._end_steps(1, dt)
        times["other"] = max(total - sum(times.values()), 0.0)
        return times

    def _sync_awake_set(self):
        st = self.bodies_storage
        if st.awake_set_changed:
            self.broadphase.list_rebuild.fill_(1)
            st.awake_set_changed = False

    def _begin_steps(self, h):
        """Host bookkeeping before fixed steps of h seconds: device copies of what changed, and a
        tree rebuild when due."""
        self.joint_storage.sync()
        self._sync_awake_set()
        if self._graph_dt != h:
            self._write_scalar(self._dt, h)
            self._graph_dt = h
        if not self._tree_dirty and self.step_count - self._tree_built_at >= TREE_REBUILD_INTERVAL:
            # refits keep the topology, which degrades as the refitted leaves move; an unrefitted
            # tree (only a few bodies awake, on the dirty list) is as good as when it was built
            self._tree_built_at = self.step_count
            self._tree_dirty = self.broadphase.refitted_since_rebuild()
        if self._tree_dirty:
            self.broadphase.rebuild(self.bodies_storage, self._dt)
            self._tree_dirty, self._tree_built_at = False, self.step_count

    def _end_steps(self, n, h):
        if self.bodies_storage.has_released:
            if int(self._host_view(self.contacts_buffers.history_stores)[0]) != self._history_stores_at_release:
                self.bodies_storage.recycle_released()
        # user forces last one step() call, as in Bullet
        if self._forces_applied:
            self._launch_small("clear_forces", lambda: integrate.clear_forces(self.bodies_storage))
            self._forces_applied = False
        self.time += n * h
        self.step_count += n
        self.bodies_storage.pose_version += 1

    def _run_fixed_steps(self, n, h):
        self._begin_steps(h)
        done = 0
        while done < n:
            self._write_scalar(self._steps_completed, 0)
            todo = n - done
            if self._use_graph:
                graph = self._fixed_step_graph()
                for _ in range(todo):
                    wp.capture_launch(graph)
            else:
                for _ in range(todo):
                    self._simulate_fixed_step()
            finished = int(self._host_view(self._steps_completed)[0])
            done += finished
            if finished < todo:  # a buffer overflowed: grow it and run the remaining steps again
                self._grow_contact_buffers()
        self._end_steps(n, h)

    def _grow_contact_buffers(self):
        bp, c = self.broadphase, self.contacts_buffers
        row_need = int(bp.row_overflow.numpy()[0])
        pair_need = int(c.pair_overflow.numpy()[0])
        cap = self.bodies_storage.capacity
        if row_need:
            bp.resize(cap, row_capacity=int(row_need * 1.5) + 1)
        if pair_need:
            new = max(int(pair_need * 1.5), 2 * c.capacity)
            c.resize(new, cap)
            self.constraint_graph.resize(new, cap)
        bp.row_overflow.zero_()
        c.pair_overflow.zero_()
        self._invalidate_graph()

    def _resize_for_bodies(self):
        """Body capacity changed: every per-body buffer follows (between steps only)."""
        cap = self.bodies_storage.capacity
        self._shapes.extend([None] * (cap - len(self._shapes)))
        self.broadphase.resize(cap)
        self.islands.resize(cap)
        self.interpolation.resize(cap)
        pairs = max(self.contacts_buffers.capacity, 4 * cap)
        self.contacts_buffers.resize(pairs, cap)
        self.constraint_graph.resize(pairs, cap)
        self.joint_storage.rebuild_topology(cap, self.bodies_storage.inv_mass.numpy())
        self._invalidate_graph()

    def _fixed_step_graph(self):
        if self._graph is None:
            with wp.ScopedCapture(device=self.device) as capture:
                self._simulate_fixed_step()
            self._graph = capture.graph
        return self._graph

    def _invalidate_graph(self):
        self._graph = None
        self._small_graphs = {}
        self._tree_dirty = True

    def _host_view(self, arr):
        """A numpy view of a small device-scalar array of this world on the CPU (made once:
        ``.numpy()`` costs microseconds, a step's whole Python budget), a fresh copy elsewhere."""
        if not self.device.is_cpu:
            return arr.numpy()
        entry = self._host_views.get(id(arr))
        if entry is None or entry[0] is not arr:
            entry = self._host_views[id(arr)] = (arr, arr.numpy())
        return entry[1]

    def _write_scalar(self, arr, value):
        if self.device.is_cpu:
            self._host_view(arr)[0] = value
        else:
            arr.fill_(value)

    def contacts(self):
        """The contact points of the last fixed step, as numpy arrays (one row per point).

        ``body_a``/``body_b`` are slots (``world.handle(slot)`` gives the handle), ``position`` the
        midpoint of the two surface points [m], ``normal`` unit from a to b, ``separation`` [m]
        (negative: penetration), ``normal_impulse`` [N s] the normal impulse over the fixed step.
        """
        return contacts_view(self.contacts_buffers, self._substeps)

    # ------------------------------------------------------------------------------------------
    # debug drawing and rendering (warpbody/debug_draw.py, warpbody/render.py)

    def set_debug_mode(self, mode):
        """Bullet's debug mode: an int of ``wb.DBG_*`` flags (see warpbody/debug_draw.py)."""
        debug_draw.set_debug_mode(self, mode)

    def get_debug_mode(self):
        return debug_draw.get_debug_mode(self)

    def toggle_debug_flag(self, flag):
        debug_draw.toggle_debug_flag(self, flag)

    def debug_lines(self, flags=None):
        """(starts, ends, colors) as numpy (n, 3), generated by kernels for ``flags`` (default: the
        debug mode): body lines, then contact lines, then constraint lines."""
        return debug_draw.debug_lines(self, flags)

    def set_debug_drawer(self, drawer):
        """A ``wb.DebugDrawer`` (or None) for ``debug_draw_world``."""
        debug_draw.set_debug_drawer(self, drawer)

    def get_debug_drawer(self):
        return self.viz.drawer

    def debug_draw_world(self):
        """Replay ``debug_lines()`` through the drawer's callbacks; returns the lines drawn."""
        return debug_draw.debug_draw_world(self)

    def handle(self, slot):
        """The handle of the live body in ``slot``."""
        st = self.bodies_storage
        if not (0 <= int(slot) < st.capacity) or not st.alive[int(slot)]:
            raise InvalidHandleError(f"slot {slot} holds no body")
        return Body(self, int(slot), st.generation[int(slot)])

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

    @property
    def solver_iterations(self):
        """Biased velocity passes per substep, each followed by the substep's one relax pass."""
        return self._solver_iterations

    @solver_iterations.setter
    def solver_iterations(self, n):
        self._solver_iterations = _v.integer(n, "solver_iterations", lo=1)
        self._invalidate_graph()

    # ------------------------------------------------------------------------------------------
    # creation and destruction
    def create_body(self, shape, mass=1.0, color=(0.8, 0.8, 0.8), position=(0.0, 0.0, 0.0),
                    rotation=(0.0, 0.0, 0.0, 1.0), friction=DEFAULT_FRICTION,
                    restitution=DEFAULT_RESTITUTION, linear_velocity=(0.0, 0.0, 0.0),
                    angular_velocity=(0.0, 0.0, 0.0), collision_group=None, collision_mask=None):
        """Create one body; ``mass == 0`` makes it static. Returns its handle.

        ``collision_group``/``collision_mask``: Bullet's filter bits (None: dynamic bodies
        DEFAULT_FILTER / ALL_FILTER, static ones STATIC_FILTER / ALL_FILTER ^ STATIC_FILTER)."""
        check_shape(shape)
        arr = self.create_bodies(
            shape, masses=[_v.scalar(mass, "mass")], positions=[_v.vec3(position, "position")],
            rotations=[_v.quat(rotation)], colors=[_v.vec3(color, "color")],
            friction=friction, restitution=restitution,
            linear_velocities=[_v.vec3(linear_velocity, "linear_velocity")],
            angular_velocities=[_v.vec3(angular_velocity, "angular_velocity")],
            collision_group=collision_group, collision_mask=collision_mask,
        )
        return arr[0]

    def create_bodies(self, shapes, masses, positions, rotations=None, colors=None,
                      friction=DEFAULT_FRICTION, restitution=DEFAULT_RESTITUTION,
                      linear_velocities=None, angular_velocities=None, collision_group=None,
                      collision_mask=None):
        """Create n bodies in one call from arrays; returns a BodyArray of their handles.

        ``shapes`` is one Shape for all or a sequence of n; ``masses`` a scalar or (n,);
        ``positions`` (n, 3); ``rotations`` (n, 4) (x, y, z, w); ``colors`` (n, 3) or one RGB;
        ``friction``/``restitution`` scalars or (n,); ``collision_group``/``collision_mask``
        integers or (n,) (None: Bullet's defaults for dynamic and static bodies).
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
        group, mask = default_filters(static)
        if collision_group is not None:
            group = filter_bits(collision_group, "collision_group", n)
        if collision_mask is not None:
            mask = filter_bits(collision_mask, "collision_mask", n)

        # all checks passed: now mutate
        st = self.bodies_storage
        if st.reserve(n):
            self._resize_for_bodies()
        idx = st.allocate(n)
        for name, vals in (
            ("position", pos), ("rotation", rot), ("linear_velocity", lv), ("angular_velocity", av),
            ("prev_position", pos), ("prev_rotation", rot), ("interp_position", pos),
            ("interp_rotation", rot), ("color", col), ("inertia", inertia), ("inv_inertia", inv_inertia),
            ("mass", m), ("inv_mass", inv_mass), ("friction", fr), ("restitution", re),
            ("shape_type", types), ("shape_params", params), ("collision_group", group),
            ("collision_mask", mask),
        ):
            st.write(name, idx, vals)
        st.write_constant("awake", idx, 1)
        st.write_constant("activation_state", idx, island.ACTIVE_TAG)
        self._write_scalar(self._maybe_awake, 1)
        st.write_constant("sleep_timer", idx, 0.0)
        st.write_constant("sleep_threshold", idx,
                          (island.LINEAR_SLEEPING_THRESHOLD, island.ANGULAR_SLEEPING_THRESHOLD))
        st.write("island", idx, idx)
        for f in ("force", "torque"):
            st.write_constant(f, idx, (0.0, 0.0, 0.0))
        for f in ("linear_damping", "angular_damping"):
            st.write_constant(f, idx, 0.0)
        for k, i in enumerate(idx.tolist()):
            self._shapes[i] = shape_list[k]
        if np.any(types == PLANE):
            self._update_planes()
        self._note_restitution(re)
        self._tree_dirty = True
        self.bodies_storage.topology_version += 1
        return BodyArray(self, idx, st.generation[idx])

    def destroy_body(self, body):
        self.destroy_bodies([body])

    def destroy_bodies(self, bodies):
        idx, _ = self._resolve(bodies)
        if len(np.unique(idx)) != len(idx):
            raise InvalidArgumentError("destroy_bodies: a body is listed twice")
        # what touched them wakes (a stack falls when a middle box goes), and so do their islands
        c = self.contacts_buffers
        n = int(c.pair_count.numpy()[0])
        pairs = c.pairs.numpy()[:n][c.manifold_point_count.numpy()[:n] > 0]
        hit = np.isin(pairs, idx)
        touched = np.concatenate([pairs[hit[:, 0], 1], pairs[hit[:, 1], 0]])
        self._wake(np.concatenate([touched, idx]).astype(np.int32))
        # their contacts of the last step go too (world.contacts() and the debug lines read them)
        counts = c.manifold_point_count.numpy()
        stale = np.isin(c.pairs.numpy()[:n], idx).any(axis=1)
        if stale.any():
            counts[:n][stale] = 0
            if not self.device.is_cpu:
                c.manifold_point_count.assign(counts)
        gone = set(idx.tolist())
        attached = [cn for cn in self.joint_storage.constraints
                    if cn.body_a.index in gone or (cn.body_b is not None and cn.body_b.index in gone)]
        if attached:  # a constraint cannot outlive its bodies (Bullet would dangle)
            self._detach_constraints(attached)
        self._relabel_islands_without(idx)
        self._history_stores_at_release = int(self._host_view(c.history_stores)[0])
        self.bodies_storage.release(idx)
        had_plane = any(isinstance(self._shapes[i], Plane) for i in idx.tolist())
        for i in idx.tolist():
            self._shapes[i] = None
        if had_plane:
            self._update_planes()
        self._tree_dirty = True
        self.bodies_storage.topology_version += 1

    def _update_planes(self):
        slots = [i for i, s in enumerate(self._shapes) if isinstance(s, Plane)]
        self.broadphase.set_planes(slots)

    # ------------------------------------------------------------------------------------------
    # ray tests (warpbody/raycast.py)
    def ray_test(self, ray_from, ray_to, collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
                 exclude_static=False, exclude=()):
        """Closest hit of the segment ray_from → ray_to: a ``RayHit`` (has_hit, body handle, point,
        normal, fraction of the segment). Bodies are tested when (collision_group & body.mask) and
        (body.group & collision_mask), skipping static ones with ``exclude_static`` and the
        handles in ``exclude``. A ray starting inside a shape does not hit that shape (Bullet's
        behaviour). Sees every create/destroy/move since the last step."""
        return raycast.ray_test(self, ray_from, ray_to, collision_group, collision_mask, exclude_static,
                                exclude)

    def ray_test_all(self, ray_from, ray_to, collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
                     exclude_static=False, exclude=()):
        """Every body the segment enters, as a list of ``RayHit`` sorted by fraction (ties by slot)."""
        return raycast.ray_test_all(self, ray_from, ray_to, collision_group, collision_mask,
                                    exclude_static, exclude)

    def ray_cast_batch(self, origins, ends, collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
                       exclude_static=False, exclude=()):
        """Closest hits of n rays (numpy or Warp (n, 3)) in one kernel launch: a ``RayCastResult``
        of numpy arrays (hit, body slot or -1, point, normal, fraction). Any number of rays."""
        return raycast.ray_cast_batch(self, origins, ends, collision_group, collision_mask, exclude_static,
                                      exclude)

    def ray_cast_batch_all(self, origins, ends, max_hits=raycast.DEFAULT_MAX_HITS,
                           collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
                           exclude_static=False, exclude=()):
        """All hits of n rays, the ``max_hits`` nearest of each kept (sorted); ``overflow`` counts,
        per ray, the hits that did not fit."""
        return raycast.ray_cast_batch_all(self, origins, ends, max_hits, collision_group, collision_mask,
                                          exclude_static, exclude)

    def shoot_box(self, camera, x, y, speed=raycast.SHOOT_BOX_SPEED,
                  half_extents=raycast.SHOOT_BOX_HALF_EXTENTS, mass=raycast.SHOOT_BOX_MASS,
                  color=raycast.SHOOT_BOX_COLOR):
        """The seed's ShootBox: a box created at the camera, moving at ``speed`` [m/s] along the
        picking ray through pixel (x, y). Returns its handle."""
        return raycast.shoot_box(self, camera, x, y, speed, half_extents, mass, color)

    def destroy_at(self, camera, x, y):
        """Destroy the first non-static body under pixel (x, y) (static bodies, the ground among
        them, are transparent to it, as to the seed's picking); True when one was destroyed."""
        return raycast.destroy_at(self, camera, x, y)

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
        self._wake(idx)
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
        self._wake(idx)
        st = self.bodies_storage
        p = st.read("position", idx) if points is None else _v.batch(points, len(idx), 3, "points")
        if not len(idx):
            return
        from .kernels import bodies as bk

        d = self.device
        self._forces_applied = True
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
        self._wake(idx)
        if not len(idx):
            return
        from .kernels import bodies as bk

        d = self.device
        self._forces_applied = True
        wp.launch(
            bk.accumulate_vec3, dim=len(idx),
            inputs=[wp.array(idx, dtype=int, device=d), wp.array(t, dtype=wp.vec3, device=d)],
            outputs=[self.bodies_storage.torque], device=d,
        )

    # ------------------------------------------------------------------------------------------
    # activation (Bullet's vocabulary)
    @property
    def sleeping(self):
        """Whether resting islands may fall asleep."""
        return self._sleeping

    @sleeping.setter
    def sleeping(self, enabled):
        self._sleeping = bool(enabled)
        if not self._sleeping:
            self._wake(self.bodies_storage.live_indices())
        self._invalidate_graph()

    @property
    def deactivation_time(self):
        """[s] how long a body must stay below its thresholds before it wants deactivation."""
        return self._deactivation_time

    @deactivation_time.setter
    def deactivation_time(self, t):
        self._deactivation_time = _v.non_negative(t, "deactivation_time")
        self._invalidate_graph()

    def get_activation_states(self, bodies=None):
        idx, _ = self._resolve(bodies)
        return self.bodies_storage.activation_state.numpy()[idx].copy()

    @property
    def awake_count(self):
        """Live dynamic bodies that are simulated (not asleep, not DISABLE_SIMULATION)."""
        st = self.bodies_storage
        idx = st.live_indices()
        return int(np.sum((st.awake.numpy()[idx] != 0) & (st.inv_mass.numpy()[idx] > 0)))

    def activate(self, bodies):
        """Wake the bodies and their islands (Bullet's activate(): the timers restart)."""
        idx, _ = self._resolve(bodies)
        self._wake(idx)

    def set_activation_states(self, bodies, state):
        idx, _ = self._resolve(bodies)
        if state not in island.ACTIVATION_STATES:
            raise InvalidArgumentError(f"activation state must be one of {island.ACTIVATION_STATES}, got {state}")
        st = self.bodies_storage
        dyn = idx[st.inv_mass.numpy()[idx] > 0]
        if state in (island.ACTIVE_TAG, island.WANTS_DEACTIVATION, island.DISABLE_DEACTIVATION):
            self._wake(dyn)
            st.write_constant("activation_state", dyn, state)
            st.write_constant("awake", dyn, 1)  # DISABLE_SIMULATION bodies too, which _wake leaves
        elif state == island.ISLAND_SLEEPING:
            st.write_constant("activation_state", dyn, state)
            st.write_constant("awake", dyn, 0)
            st.write("island", dyn, dyn)
            for f in ("linear_velocity", "angular_velocity", "delta_rotation"):
                st.write_constant(f, dyn, (0.0, 0.0, 0.0))
        else:  # DISABLE_SIMULATION: kept where it is, an obstacle to the others
            self._relabel_islands_without(dyn)
            st.write_constant("activation_state", dyn, state)
            st.write_constant("awake", dyn, 0)
            st.write_constant("delta_rotation", dyn, (0.0, 0.0, 0.0))

    def set_sleeping_thresholds(self, bodies, linear=island.LINEAR_SLEEPING_THRESHOLD,
                                angular=island.ANGULAR_SLEEPING_THRESHOLD):
        idx, _ = self._resolve(bodies)
        lin = _v.non_negative(linear, "linear threshold")
        ang = _v.non_negative(angular, "angular threshold")
        self.bodies_storage.write_constant("sleep_threshold", idx, (lin, ang))

    def _relabel_islands_without(self, idx):
        """Bodies leave the islands (destroyed, DISABLE_SIMULATION): a sleeping island labelled
        with one of their slots takes its lowest remaining member as label, so that a label
        always names a sleeping member (the device's wake pass relies on it)."""
        st = self.bodies_storage
        label = st.island.numpy()
        state = st.activation_state.numpy()
        mates = st.alive[: len(label)] & (state == island.ISLAND_SLEEPING) & np.isin(label, idx)
        mates[idx] = False
        mates = np.flatnonzero(mates)
        if not len(mates):
            return
        groups, which = np.unique(label[mates], return_inverse=True)
        lowest = np.full(len(groups), np.iinfo(np.int32).max)
        np.minimum.at(lowest, which, mates)
        st.write("island", mates, lowest[which].astype(np.int32))

    def _wake(self, idx):
        """Wake bodies (and every member of a sleeping island among them) between steps."""
        idx = np.asarray(idx, dtype=np.int32)
        if not len(idx):
            return
        st = self.bodies_storage
        state = st.activation_state.numpy()
        isl = st.island.numpy()
        live = st.alive[: len(state)]
        sleeping = idx[state[idx] == island.ISLAND_SLEEPING]
        members = np.flatnonzero(live & (state == island.ISLAND_SLEEPING) & np.isin(isl, isl[sleeping]))
        wake = np.union1d(members, idx[np.isin(state[idx], (island.ISLAND_SLEEPING, island.WANTS_DEACTIVATION))])
        dyn_idx = idx[st.inv_mass.numpy()[idx] > 0]
        if len(wake):
            st.write_constant("activation_state", wake, island.ACTIVE_TAG)
            st.write_constant("awake", wake, 1)
        self._write_scalar(self._maybe_awake, 1)
        if len(dyn_idx) or len(wake):
            st.write_constant("sleep_timer", np.union1d(wake, dyn_idx).astype(np.int32), 0.0)

    # ------------------------------------------------------------------------------------------
    # constraints (warpbody/joints.py)
    def add_constraint(self, constraint, disable_collisions_between_linked_bodies=False):
        """Add a 6-DOF constraint (or a preset); its bodies join one island. With
        ``disable_collisions_between_linked_bodies`` the two bodies stop colliding with each other."""
        self.add_constraints([constraint], disable_collisions_between_linked_bodies)
        return constraint

    def add_constraints(self, constraints, disable_collisions_between_linked_bodies=False):
        """Add many constraints in one call (one recoloring of the joint graph); all or none."""
        if isinstance(constraints, Generic6DofConstraint):
            raise InvalidArgumentError("add_constraints takes a list of constraints; use add_constraint for one")
        try:
            cs = list(constraints)
        except TypeError as e:
            raise InvalidArgumentError(f"add_constraints takes a list of constraints, got {constraints!r}") from e
        seen = set()
        inv_mass = self.bodies_storage.inv_mass.numpy()
        for cn in cs:  # every check first: a bad one leaves the world unchanged
            if not isinstance(cn, Generic6DofConstraint):
                raise InvalidArgumentError(f"expected a wb.Generic6DofConstraint, got {cn!r}")
            if cn._world is not None or id(cn) in seen:
                raise InvalidArgumentError(f"{cn!r} is already in a world (or listed twice); remove it first")
            seen.add(id(cn))
            for body in (cn.body_a, cn.body_b):
                if body is not None:
                    self._check(body)
            if inv_mass[cn.body_a.index] == 0 and (cn.body_b is None or inv_mass[cn.body_b.index] == 0):
                raise InvalidArgumentError(f"{cn!r} needs at least one dynamic body")
        for cn in cs:
            cn._disable_collisions = bool(disable_collisions_between_linked_bodies)
            cn._world = self
            self.joint_storage.add(cn)
        self.joint_storage.rebuild_topology(self.capacity, inv_mass)
        idx = [b.index for cn in cs for b in (cn.body_a, cn.body_b) if b is not None]
        self._wake(np.asarray(idx, dtype=np.int32))
        self._invalidate_graph()

    def remove_constraint(self, constraint):
        """Remove a constraint added to this world; its bodies wake and move freely."""
        if not isinstance(constraint, Generic6DofConstraint) or constraint._world is not self:
            raise InvalidArgumentError(f"{constraint!r} is not a constraint of this world")
        self._wake_constraint(constraint)
        self._detach_constraints([constraint])

    def _detach_constraints(self, constraints):
        for cn in constraints:
            self.joint_storage.remove(cn)
            cn._world = None
        self.joint_storage.rebuild_topology(self.capacity, self.bodies_storage.inv_mass.numpy())
        self._invalidate_graph()

    @property
    def constraints(self):
        """The constraints in this world, in slot order."""
        return list(self.joint_storage.constraints)

    def _wake_constraint(self, cn):
        idx = [b.index for b in (cn.body_a, cn.body_b) if b is not None and self._is_live(b)]
        self._wake(np.asarray(idx, dtype=np.int32))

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
        elif name in ("collision_group", "collision_mask"):
            vals = filter_bits(values, name, len(idx))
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
        if name == "restitution":
            self._note_restitution(vals)
        if name in ("position", "rotation", "linear_velocity", "angular_velocity"):
            self._wake(idx)
        if name in ("position", "rotation"):  # a teleport: no interpolation smear across it
            self._tree_dirty = True
            self.bodies_storage.pose_version += 1
            st.write("prev_" + name, idx, vals)
            st.write("interp_" + name, idx, vals)

    def _note_restitution(self, values):
        if not self._bouncy and np.any(np.asarray(values) > 0):
            self._bouncy = True
            self._invalidate_graph()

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
