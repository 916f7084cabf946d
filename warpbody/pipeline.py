"""The fixed step: its stage order (stated once, in ``simulate_fixed_step`` and the two functions
after it), the captured Warp graph that replays it, and the device flags that steer it.

A whole fixed step is one graph launch: nothing in it reads back to the host. Device flags decide
what runs instead (Warp's ``capture_if`` / ``capture_while``):

=================== ===== ======================================================================
flag                dtype meaning
=================== ===== ======================================================================
maybe_awake         int32 0 once a step ended with every body asleep (the islands stage says so);
                          the host sets it back to 1 whenever it may wake or create a body. A
                          world at rest skips even the broadphase.
find_contacts_again int32 1 when the narrowphase woke a sleeping island: its pairs were never
                          formed, so the broadphase runs again in the same step
guard               int32 1 while the step may run on: 0 when a pair or row buffer overflowed (the
                          host grows it and runs the step again) or nothing is awake
healthy             int32 1 while every step so far left each pose and velocity finite; 0 makes
                          the rest of the batch do nothing, and the host rolls the failed step back
                          (``on_non_finite`` below)
steps_completed     int32 fixed steps that ran to the end since the host zeroed it
dt, alpha           f32   [s] the fixed step, [-] the interpolation fraction (device scalars the
                          graph reads, so changing them needs no re-capture)
=================== ===== ======================================================================

Settings the graph bakes in (gravity, substeps, solver iterations, sleeping, the deactivation
time, whether any body bounces) re-capture it when they change: ``invalidate()``.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np
import warp as wp

from . import contact_solver, integrate, narrowphase
from . import joints as _joints
from .broadphase import Broadphase
from .bodies import BodyStorage
from .constraint_graph import ConstraintGraph
from .contacts import ContactBuffers
from .island import Islands
from .kernels import step as step_kernels
from .launch import grid_threads
from .substeps import AUTO, AUTO_FIRST, SubstepControl, substeps_for_depth

TREE_REBUILD_INTERVAL = 30  # fixed steps between rebuilds of a broadphase tree that was refitted


class StepPipeline:
    """Runs fixed steps of a world's buffers; owns the step graph and the flags above."""

    def __init__(self, device, bodies: BodyStorage, broadphase: Broadphase, contacts: ContactBuffers,
                 constraint_graph: ConstraintGraph, islands: Islands, interpolation: integrate.Interpolation,
                 joints: _joints.JointStorage, gravity: np.ndarray, substeps: int, sleeping: bool,
                 deactivation_time: float, use_graph: bool):
        self.device = device
        self.bodies, self.broadphase, self.contacts = bodies, broadphase, contacts
        self.constraint_graph, self.islands, self.interpolation = constraint_graph, islands, interpolation
        self.joints = joints
        # settings the graph bakes in (the world's properties set them, then invalidate())
        self.gravity = gravity  # [m/s²]
        self.auto_substeps = substeps == AUTO  # each step's substeps from the deepest stack (substeps.py)
        self.substeps = AUTO_FIRST if self.auto_substeps else substeps  # with auto: the last step's
        self.substep_control = SubstepControl(device, bodies.capacity)
        self.solver_iterations = 1  # biased velocity passes per substep (then one relax)
        self.sleeping = sleeping
        self.deactivation_time = deactivation_time  # [s]
        self.has_restitution = False  # some body has restitution > 0: the graph has that pass
        self.forces_applied = False  # apply_forces/apply_torques since the last step() call
        self.use_graph = use_graph

        d = self.device
        self.guard = wp.zeros(1, dtype=int, device=d)
        self.healthy = wp.ones(1, dtype=int, device=d)
        self.find_contacts_again = wp.zeros(1, dtype=int, device=d)
        self.maybe_awake = wp.ones(1, dtype=int, device=d)
        self.steps_completed = wp.zeros(1, dtype=int, device=d)
        self.dt = wp.array([1.0 / 60.0], dtype=float, device=d)
        self.alpha = wp.array([1.0], dtype=float, device=d)
        self.graph_dt = None  # [s] the value in ``dt`` (None before the first step)
        self.graphs = {}  # substeps → the captured fixed step (captured at the first step that needs it)
        bodies.hulls.on_change = lambda: self.invalidate(tree=False)  # new hull arrays: re-capture
        self.small_graphs = {}
        self.time = 0.0  # [s] simulated time
        self.step_count = 0  # fixed steps taken
        self.tree_dirty, self.tree_built_at = True, 0
        self._host_views = {}  # id → (array, numpy view) of device scalars the host writes often
        self.on_cpu = self.device.is_cpu  # (Device.is_cpu is a property: host_view asks it on every call)
        self._links_seen = joints.links_version  # the joint links the broadphase's rows were found with

    # -- the stages ---------------------------------------------------------------------------------
    def simulate_fixed_step(self, stage=None):
        """One fixed step: the whole pipeline, launched inside the captured graph. ``stage(name)``
        is a context manager around each stage (``profile_step`` times them). After a step that
        left a value non-finite, the batch's later steps do nothing (the host rolls it back)."""
        wp.capture_if(self.healthy, on_true=lambda: self._fixed_step(stage or (lambda name: contextlib.nullcontext())))

    def _fixed_step(self, stage):
        # the rollback's copy of each body the step writes, before its first write: the
        # interpolation list's now, the awake list's once it is known, woken bodies as they wake
        self.bodies.begin_step_backup()
        self.bodies.back_up_interpolated(self.interpolation)
        integrate.store_previous_transforms(self.bodies, self.interpolation)

        def awake_step():
            wp.launch(step_kernels.set_flag, dim=1, inputs=[1], outputs=[self.find_contacts_again],
                      device=self.device)
            wp.capture_while(self.find_contacts_again, lambda: self._find_contacts(stage))
            # runs once; not at all when a buffer overflowed (the host grows it and re-runs the
            # step) or when nothing is awake
            wp.capture_while(self.guard, lambda: self._solve_fixed_step(stage))

        # a world whose every body sleeps (and that nothing woke since) skips even the broadphase
        wp.capture_if(self.maybe_awake, on_true=awake_step,
                      on_false=lambda: wp.launch(step_kernels.close_step_guard, dim=1, inputs=[self.healthy],
                                                 outputs=[self.guard, self.steps_completed], device=self.device))

    def _find_contacts(self, stage):
        """Pairs and manifolds. A sleeping island that an awake body touches wakes here and joins
        this step (Bullet's behaviour): its own pairs were never formed, so they are found again."""
        bodies, contacts = self.bodies, self.contacts
        wp.launch(step_kernels.set_flag, dim=1, inputs=[0], outputs=[self.find_contacts_again],
                  device=self.device)
        with stage("broadphase"):
            self.broadphase.find_pairs(bodies, self.dt, contacts, self.joints)
        bodies.back_up_listed(self.broadphase.awake_count, self.broadphase.awake_list)
        wp.launch(step_kernels.open_step_guard, dim=1,
                  inputs=[self.broadphase.row_overflow, contacts.pair_overflow, self.broadphase.awake_count],
                  outputs=[self.guard, self.steps_completed, self.maybe_awake], device=self.device)

        def manifolds():
            with stage("narrowphase"):
                narrowphase.reuse_manifolds(bodies, contacts)
                narrowphase.launch_narrowphase(bodies, contacts)
            if self.sleeping:
                with stage("islands"):
                    self.islands.wake_touched(bodies, contacts, self.broadphase, self.find_contacts_again)

        wp.capture_if(self.guard, on_true=manifolds)

    def _solve_fixed_step(self, stage):
        bodies, contacts, graph, joints = self.bodies, self.contacts, self.constraint_graph, self.joints
        dt, substeps = self.dt, self.substeps
        integrate.mark_moving_bodies(bodies, self.interpolation, self.broadphase)
        with stage("prepare_contacts"):
            contact_solver.prepare_contacts(bodies, contacts, dt, substeps)
        with stage("coloring"):
            graph.color(bodies, contacts.pair_count, contacts.pairs, contacts.constraint_active,
                        contacts.manifold_previous, contacts.manifold_point_count)
            contact_solver.build_batches(bodies, contacts, graph)
        for substep in range(substeps):
            with stage("integrate"):
                integrate.integrate_velocities(bodies, dt, substeps, self.gravity, contacts, self.broadphase,
                                               substep > 0, has_joints=joints.count > 0)
            with stage("solver"):
                # joints rebuild their rows from the moving poses, so they warm-start every substep
                # with their own impulses (later substeps: at the end of the previous relax);
                # contacts (fixed rows) through integrate_velocities
                if substep == 0:
                    joints.solve(bodies, contacts, dt, substeps, _joints.WARM_START, first_substep=True)
                    contact_solver.warm_start(bodies, contacts, graph)
                for _ in range(self.solver_iterations):
                    joints.solve(bodies, contacts, dt, substeps, _joints.SOLVE)
                    contact_solver.solve(bodies, contacts, graph, dt, substeps, use_bias=True)
            with stage("integrate"):
                integrate.integrate_positions(bodies, dt, substeps, self.broadphase)
            with stage("solver"):
                joints.solve(bodies, contacts, dt, substeps, _joints.RELAX, warm_next=substep + 1 < substeps)
                contact_solver.solve(bodies, contacts, graph, dt, substeps, use_bias=False)  # relax
        with stage("solver"):
            joints.project(bodies)
            contact_solver.solve_positions(bodies, contacts, graph)
            if self.has_restitution:  # no body has restitution: the pass is left out of the graph
                contact_solver.apply_restitution(bodies, contacts, graph)
            contact_solver.store_impulses(bodies, contacts, graph, self.broadphase)
        if self.auto_substeps:  # the deepest stack, for the next step's substeps
            self.substep_control.measure(bodies, contacts)
        if self.sleeping:
            with stage("islands"):
                self.islands.update(bodies, contacts, self.broadphase, dt, self.deactivation_time,
                                    np.any(self.gravity != 0.0), joints, self.maybe_awake)
                self.broadphase.settle(bodies, dt)
        threads = grid_threads(self.device, bodies.capacity)
        wp.launch(step_kernels.check_finite, dim=threads,
                  inputs=[threads, self.broadphase.awake_count, self.broadphase.awake_list, bodies.position,
                          bodies.rotation, bodies.linear_velocity, bodies.angular_velocity],
                  outputs=[self.healthy], device=self.device)
        wp.launch(step_kernels.close_step_guard, dim=1, inputs=[self.healthy],
                  outputs=[self.guard, self.steps_completed], device=self.device)

    # -- running steps ------------------------------------------------------------------------------
    def run_fixed_steps(self, n: int, h: float, on_non_finite) -> None:
        """n fixed steps of h seconds, replayed from the graph. A step whose
        buffers overflowed grows them and runs again. A step that left a pose or velocity
        non-finite is rolled back (``roll_back``), the steps before it count, and
        ``on_non_finite(slots)`` decides: it raises, or takes those bodies out of the simulation
        and the remaining steps run."""
        self._begin_steps(h)
        done = counted = 0
        while done < n:
            self.write_scalar(self.steps_completed, 0)
            todo = n - done
            if self.auto_substeps:  # the count may change from step to step: each from its graph
                for _ in range(todo):
                    self.substeps = substeps_for_depth(self.substep_control.deepest(self.host_view))
                    if self.use_graph:
                        wp.capture_launch(self.fixed_step_graph())
                    else:
                        self.simulate_fixed_step()
            elif self.use_graph:
                graph = self.fixed_step_graph()
                for _ in range(todo):
                    wp.capture_launch(graph)
            else:
                for _ in range(todo):
                    self.simulate_fixed_step()
            finished = int(self.host_view(self.steps_completed)[0])
            done += finished
            if finished == todo:
                break
            if self.host_view(self.healthy)[0]:  # a buffer overflowed: grow it, run the rest again
                self._grow_contact_buffers()
                continue
            slots = self.roll_back()
            self._end_steps(done - counted, h, clear_forces=False)
            counted = done
            on_non_finite(slots)
            self._begin_steps(h)
        self._end_steps(n - counted, h)

    def roll_back(self) -> np.ndarray:
        """Undo the fixed step that left a value non-finite; returns the slots of the bodies it
        made so. Back as before that step: every body field a step writes (pose, velocities,
        activation state, sleep timer, island label, step-start pose). Started afresh: the contact
        pair history (no warm start, reused manifold or kept color for the next step's pairs) and
        every constraint's impulses; the broadphase tree and the awake list are rebuilt."""
        slots = self.bodies.non_finite_slots()
        self.bodies.restore_step_state()
        self.contacts.forget_history()
        self.joints.reset_impulses()
        self.write_scalar(self.healthy, 1)
        self.mark_maybe_awake()
        self.tree_dirty = True
        return slots

    def interpolate(self, alpha: float) -> None:
        """Blend the rendering poses between the last two fixed steps by ``alpha``."""
        self.write_scalar(self.alpha, alpha)
        self.launch_small("interpolate", lambda: integrate.interpolate_transforms(self.bodies, self.interpolation,
                                                                                  self.alpha))

    def profile_step(self, dt: float, on_non_finite) -> dict:
        """One fixed step uncaptured, timing each stage; returns {stage: seconds} (``World.profile_step``).

        The stages are the same calls the captured graph replays; timing them one by one costs the
        Python launch overhead the graph removes, reported separately as ``other`` (the time
        between the stages)."""
        times = {}

        @contextlib.contextmanager
        def timed(name):
            wp.synchronize_device(self.device)
            t0 = time.perf_counter()
            yield
            wp.synchronize_device(self.device)
            times[name] = times.get(name, 0.0) + time.perf_counter() - t0

        self._begin_steps(dt)
        self.write_scalar(self.steps_completed, 0)
        t0 = time.perf_counter()
        self.simulate_fixed_step(stage=timed)
        total = time.perf_counter() - t0
        if int(self.host_view(self.steps_completed)[0]) != 1:
            if self.host_view(self.healthy)[0]:  # a buffer overflowed: grow it
                self._grow_contact_buffers()
            else:  # as run_fixed_steps: roll back, then raise or take the bodies out
                on_non_finite(self.roll_back())
            return self.profile_step(dt, on_non_finite)
        self._end_steps(1, dt)
        times["other"] = max(total - sum(times.values()), 0.0)
        return times

    def _begin_steps(self, h):
        """Host bookkeeping before fixed steps of h seconds: device copies of what changed, and a
        tree rebuild when due."""
        self.joints.sync()
        if self.joints.links_version != self._links_seen:  # a joint now keeps a pair apart, or no longer
            self.broadphase.forget_rows()
            self._links_seen = self.joints.links_version
        if self.bodies.awake_set_changed:
            self.broadphase.list_rebuild.fill_(1)
            self.bodies.awake_set_changed = False
        if self.graph_dt != h:
            self.write_scalar(self.dt, h)
            self.graph_dt = h
        if not self.tree_dirty and self.step_count - self.tree_built_at >= TREE_REBUILD_INTERVAL:
            # refits keep the topology, which degrades as the refitted leaves move; an unrefitted
            # tree (only a few bodies awake, on the dirty list) is as good as when it was built
            self.tree_built_at = self.step_count
            self.tree_dirty = self.broadphase.refitted_since_rebuild()
        if self.tree_dirty:
            self.broadphase.rebuild(self.bodies, self.dt)
            self.tree_dirty, self.tree_built_at = False, self.step_count

    def _end_steps(self, n, h, clear_forces=True):
        if self.bodies.has_released:
            self.bodies.recycle_released(int(self.host_view(self.contacts.history_stores)[0]),
                                         self.contacts.history_slots)
        # user forces last one step() call, as in Bullet
        if self.forces_applied and clear_forces:
            self.launch_small("clear_forces", lambda: integrate.clear_forces(self.bodies))
            self.forces_applied = False
        self.time += n * h
        self.step_count += n
        self.bodies.pose_version += 1

    def _grow_contact_buffers(self):
        broadphase, contacts = self.broadphase, self.contacts
        row_need = int(broadphase.row_overflow.numpy()[0])
        pair_need = int(contacts.pair_overflow.numpy()[0])
        cap = self.bodies.capacity
        if row_need:
            broadphase.resize(cap, row_capacity=int(row_need * 1.5) + 1)
        if pair_need:
            new = max(int(pair_need * 1.5), 2 * contacts.capacity)
            contacts.resize(new, cap)
            self.constraint_graph.resize(new, cap)
        broadphase.row_overflow.zero_()
        contacts.pair_overflow.zero_()
        self.invalidate()

    def resize_for_bodies(self) -> None:
        """Body capacity changed: every per-body buffer follows (between steps only)."""
        cap = self.bodies.capacity
        self.broadphase.resize(cap)
        self.islands.resize(cap)
        self.interpolation.resize(cap)
        self.substep_control.resize(cap)
        # the pair buffers keep their size: a step that finds more pairs grows them to 1.5× what it
        # found (_grow_contact_buffers) and runs again; sized from the body capacity (4 pairs a
        # slot) they held 8× the pairs of 65 536 resting boxes, 11.5 of their 12.6 KB a body
        pairs = self.contacts.capacity
        self.contacts.resize(pairs, cap)
        self.constraint_graph.resize(pairs, cap)
        self.joints.relink(cap)
        self.invalidate()

    # -- state, for save_state / restore_state (warpbody/snapshot.py) -------------------------------
    BAKED = ("auto_substeps", "substeps", "solver_iterations", "sleeping", "deactivation_time", "has_restitution")

    def state_arrays(self):
        """The device flags and scalars."""
        return {"guard": self.guard, "find_contacts_again": self.find_contacts_again, "maybe_awake": self.maybe_awake,
                "steps_completed": self.steps_completed, "dt": self.dt, "alpha": self.alpha,
                "stack_depth": self.substep_control.stack_depth}

    def state_host(self):
        """The settings the graph bakes in, the clock and the step flags."""
        host = {name: getattr(self, name) for name in self.BAKED}
        host.update(gravity=self.gravity.copy(), forces_applied=self.forces_applied, graph_dt=self.graph_dt,
                    time=self.time, step_count=self.step_count, tree_dirty=self.tree_dirty,
                    tree_built_at=self.tree_built_at)
        return host

    def load_state_host(self, host, buffers_changed):
        """Take back ``state_host()``'s values; the graph is re-captured only when a baked-in
        setting differs or ``buffers_changed`` (reallocated buffers, another joint layout)."""
        gravity = np.array(host["gravity"], dtype=np.float64)
        if buffers_changed or not np.array_equal(gravity, self.gravity) or \
                any(getattr(self, name) != host.get(name, False) for name in self.BAKED):
            self.invalidate()
        self.gravity = gravity
        self.substeps, self.solver_iterations = int(host["substeps"]), int(host["solver_iterations"])
        self.auto_substeps = bool(host.get("auto_substeps", False))  # files from before "auto" lack it
        self.sleeping, self.has_restitution = bool(host["sleeping"]), bool(host["has_restitution"])
        self.deactivation_time = float(host["deactivation_time"])
        self.forces_applied = bool(host["forces_applied"])
        self.graph_dt = None if host["graph_dt"] is None else float(host["graph_dt"])
        self.time, self.step_count = float(host["time"]), int(host["step_count"])
        self.tree_dirty, self.tree_built_at = bool(host["tree_dirty"]), int(host["tree_built_at"])
        self.broadphase.forget_rows()  # its rows are not in the snapshot

    # -- the graphs and the flags -------------------------------------------------------------------
    @property
    def graph(self):
        """The captured fixed step at the current substeps, or None before it is captured."""
        return self.graphs.get(self.substeps)

    def fixed_step_graph(self):
        """The captured fixed step at the current substeps (captured now if a setting or a buffer
        changed since)."""
        graph = self.graphs.get(self.substeps)
        if graph is None:
            with wp.ScopedCapture(device=self.device) as capture:
                self.simulate_fixed_step()
            graph = self.graphs[self.substeps] = capture.graph
        return graph

    def launch_small(self, name, launches):
        """Per-call bookkeeping launches, replayed from their own small graphs (a plain launch costs
        more Python than a whole small scene's step)."""
        if not self.use_graph:
            launches()
            return
        graph = self.small_graphs.get(name)
        if graph is None:
            with wp.ScopedCapture(device=self.device) as capture:
                launches()
            graph = self.small_graphs[name] = capture.graph
        wp.capture_launch(graph)

    def invalidate(self, tree: bool = True) -> None:
        """A baked-in setting or a buffer changed: re-capture, and (``tree``) rebuild the broadphase tree."""
        self.graphs = {}
        self.small_graphs = {}
        self.tree_dirty = self.tree_dirty or tree

    def forget_pairs(self) -> None:
        """What pairs depend on changed (collision filters): every awake body finds its pairs again."""
        self.broadphase.forget_rows()

    def mark_tree_dirty(self) -> None:
        """Bodies came, went or teleported: the broadphase tree is rebuilt before the next step."""
        self.tree_dirty = True

    def mark_maybe_awake(self) -> None:
        """The host may have woken or created a body: the next step runs its stages."""
        self.write_scalar(self.maybe_awake, 1)

    def note_restitution(self, values) -> None:
        """Bodies got these restitutions: the first one above 0 adds the restitution pass."""
        if not self.has_restitution and np.any(np.asarray(values) > 0):
            self.has_restitution = True
            self.invalidate()

    def host_view(self, arr):
        """A numpy view of a small device-scalar array on the CPU (made once: ``.numpy()`` costs
        microseconds, a step's whole Python budget), a fresh copy elsewhere."""
        if not self.on_cpu:
            return arr.numpy()
        entry = self._host_views.get(id(arr))
        if entry is None or entry[0] is not arr:
            entry = self._host_views[id(arr)] = (arr, arr.numpy())
        return entry[1]

    def write_scalar(self, arr, value) -> None:
        if self.on_cpu:
            self.host_view(arr)[0] = value
        else:
            arr.fill_(value)


def graphs_supported(device) -> bool:
    if not device.is_cpu:
        return device.is_capturable if hasattr(device, "is_capturable") else True
    major, minor = (int(x) for x in wp.config.version.split(".")[:2])
    return (major, minor) >= (1, 13)
