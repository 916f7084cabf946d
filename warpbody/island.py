"""Host side of islands and sleeping (kernels/island.py).

Buffers (B = body capacity):

==============  =====  =====  ====================================================================
buffer          shape  dtype  meaning
==============  =====  =====  ====================================================================
body_touching   (B,)   int32  1 when a contact point of the body is within 5 mm this step
island_parent   (B,)   int32  union-find forest over the step's awake bodies; after compression,
                              the island label (lowest slot)
island_awake    (B,)   int32  per label: 1 when a member is ACTIVE or DISABLE_DEACTIVATION
wake_label      (B,)   int32  per label of a sleeping island: 1 when it is to wake (an ACTIVE body
                              touches it before the solver, or an awake island after it)
wake_request    (1,)   int32  1 when some label is marked: runs the wake pass over all slots
loop            (1,)   int32  union-find loop condition (something was hooked this round)
==============  =====  =====  ====================================================================
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from . import validation as _v
from .errors import InvalidArgumentError
from .kernels import island as k
from .launch import grid_threads

if TYPE_CHECKING:
    from .bodies import BodyStorage
    from .broadphase import Broadphase
    from .contacts import ContactBuffers
    from .joints import JointStorage

ACTIVE_TAG = 1
ACTIVE = ACTIVE_TAG
ISLAND_SLEEPING = 2
WANTS_DEACTIVATION = 3
DISABLE_DEACTIVATION = 4
DISABLE_SIMULATION = 5
ACTIVATION_STATES = (ACTIVE_TAG, ISLAND_SLEEPING, WANTS_DEACTIVATION, DISABLE_DEACTIVATION, DISABLE_SIMULATION)

DEACTIVATION_TIME = 2.0  # s, Bullet's default
LINEAR_SLEEPING_THRESHOLD = 0.8  # m/s
ANGULAR_SLEEPING_THRESHOLD = 1.0  # rad/s


class Islands:
    def __init__(self, device, body_capacity):
        self.device = device
        self.loop = wp.zeros(1, dtype=int, device=device)
        self.wake_request = wp.zeros(1, dtype=int, device=device)
        self.resize(body_capacity)

    def resize(self, body_capacity):
        d = self.device
        self.body_touching = wp.zeros(body_capacity, dtype=int, device=d)
        self.island_parent = wp.zeros(body_capacity, dtype=int, device=d)
        self.island_awake = wp.zeros(body_capacity, dtype=int, device=d)
        self.wake_label = wp.zeros(body_capacity, dtype=int, device=d)

    def wake_touched(self, bodies: "BodyStorage", contacts: "ContactBuffers", broadphase: "Broadphase",
                     woke: wp.array) -> None:
        """After the narrowphase: wake the sleeping islands that awake bodies touch, in this step
        (their bodies join the awake list; ``woke`` (1,) is set to 1 when any did, and the world
        then finds the step's pairs again, theirs included)."""
        d = self.device
        pair_threads = grid_threads(d, contacts.capacity)
        wp.launch(k.request_contact_wakes, dim=pair_threads,
                  inputs=[pair_threads, contacts.pair_count, contacts.pairs, contacts.manifold_point_count,
                          bodies.inv_mass, bodies.shape_type, bodies.activation_state, bodies.awake, bodies.island],
                  outputs=[self.wake_label, self.wake_request], device=d)
        wp.capture_while(self.wake_request, lambda: self._wake_pass(bodies, broadphase, woke))

    def _wake_pass(self, bodies: "BodyStorage", broadphase: "Broadphase", woke: wp.array) -> None:
        """Runs once, only in a step with a wake request: the one pass over every slot."""
        d = self.device
        threads = grid_threads(d, bodies.capacity)
        wp.launch(k.wake_marked_islands, dim=threads, inputs=[threads, self.wake_label, bodies.inv_mass, bodies.island],
                  outputs=[bodies.activation_state, bodies.awake, bodies.sleep_timer, woke, broadphase.awake_count,
                           broadphase.awake_list],
                  device=d)
        wp.launch(k.clear_wake_labels, dim=threads, inputs=[threads], outputs=[self.wake_label, self.wake_request],
                  device=d)

    def update(self, bodies: "BodyStorage", contacts: "ContactBuffers", broadphase: "Broadphase", dt: wp.array,
               deactivation_time: float, under_gravity: bool, joints: "JointStorage", still_awake: wp.array) -> None:
        """Sleep timers, islands of the step's awake bodies (``broadphase``: the broadphase, whose awake
        list it walks), then each island sleeps or stays awake as a whole, and an awake island
        touching a sleeping one wakes it. ``joints``: the world's joint storage;
        ``still_awake`` (1,): set to whether any body is awake after the step."""
        d = self.device
        jn = joints.count
        threads = grid_threads(d, bodies.capacity)  # awake-list loops: as many threads as bodies could be awake
        pair_threads = grid_threads(d, contacts.capacity)
        joint_threads = grid_threads(d, max(jn, 1))
        awake = [broadphase.awake_count, broadphase.awake_list]
        wp.launch(k.reset_islands, dim=threads, inputs=[threads, *awake],
                  outputs=[self.body_touching, self.island_parent, self.island_awake, self.loop, self.wake_request],
                  device=d)
        wp.launch(k.mark_touching, dim=pair_threads,
                  inputs=[pair_threads, contacts.pair_count, contacts.pairs, contacts.manifold_point_count,
                          contacts.contact_separation],
                  outputs=[self.body_touching], device=d)
        if jn:
            wp.launch(k.mark_jointed, dim=joint_threads, inputs=[joint_threads, jn, joints.bodies],
                      outputs=[self.body_touching], device=d)
        wp.launch(k.update_sleep_timers, dim=threads,
                  inputs=[threads, *awake, dt, float(deactivation_time), int(under_gravity),
                          bodies.inv_mass, bodies.shape_type, bodies.linear_velocity, bodies.angular_velocity,
                          bodies.sleep_threshold, self.body_touching],
                  outputs=[bodies.sleep_timer, bodies.activation_state], device=d)

        def hook_round():
            wp.launch(k.clear_condition, dim=1, outputs=[self.loop], device=d)
            wp.launch(k.link_contacts, dim=pair_threads,
                      inputs=[pair_threads, contacts.pair_count, contacts.pairs, contacts.manifold_point_count,
                              bodies.inv_mass, bodies.shape_type, bodies.activation_state, bodies.awake],
                      outputs=[self.island_parent, self.loop], device=d)
            if jn:
                wp.launch(k.link_joints, dim=joint_threads,
                          inputs=[joint_threads, jn, joints.bodies,
                                  bodies.inv_mass, bodies.shape_type, bodies.activation_state, bodies.awake],
                          outputs=[self.island_parent, self.loop], device=d)
            wp.launch(k.compress_islands, dim=threads, inputs=[threads, *awake], outputs=[self.island_parent],
                      device=d)

        wp.capture_while(self.loop, hook_round)
        wp.launch(k.island_activity, dim=threads,
                  inputs=[threads, *awake, self.island_parent,
                          bodies.inv_mass, bodies.shape_type, bodies.activation_state],
                  outputs=[self.island_awake], device=d)
        wp.launch(k.request_wakes, dim=pair_threads,
                  inputs=[pair_threads, contacts.pair_count, contacts.pairs, contacts.manifold_point_count, jn,
                          joints.bodies if jn else contacts.pairs, self.island_parent, self.island_awake,
                          bodies.inv_mass, bodies.shape_type, bodies.activation_state, bodies.awake, bodies.island],
                  outputs=[self.wake_label, self.wake_request], device=d)
        wp.launch(k.clear_condition, dim=1, outputs=[still_awake], device=d)
        wp.launch(k.apply_island_sleep, dim=threads,
                  inputs=[threads, *awake, self.island_parent, self.island_awake,
                          bodies.inv_mass, bodies.shape_type],
                  outputs=[bodies.activation_state, bodies.awake, bodies.island, bodies.linear_velocity,
                           bodies.angular_velocity, bodies.delta_rotation, still_awake], device=d)

        wp.capture_while(self.wake_request, lambda: self._wake_pass(bodies, broadphase, still_awake))


# -- activation between steps (Bullet's activate / setActivationState) ------------------------------
# The world's activation API resolves handles to slots and calls these; the step's own sleeping
# and waking run in the kernels above.

def wake(world, idx):
    """Wake bodies (and every member of a sleeping island among them) between steps."""
    idx = np.asarray(idx, dtype=np.int32)
    if not len(idx):
        return
    st = world.bodies_storage
    state = st.activation_state.numpy()
    label = st.island.numpy()
    live = st.alive[: len(state)]
    sleeping = idx[state[idx] == ISLAND_SLEEPING]
    members = np.flatnonzero(live & (state == ISLAND_SLEEPING) & np.isin(label, label[sleeping]))
    woken = np.union1d(members, idx[np.isin(state[idx], (ISLAND_SLEEPING, WANTS_DEACTIVATION))])
    dynamic = idx[st.inv_mass.numpy()[idx] > 0]
    if len(woken):
        st.write_constant("activation_state", woken, ACTIVE_TAG)
        st.write_constant("awake", woken, 1)
    world.pipeline.mark_maybe_awake()
    if len(dynamic) or len(woken):
        st.write_constant("sleep_timer", np.union1d(woken, dynamic).astype(np.int32), 0.0)


def relabel_islands_without(st, idx):
    """Bodies leave the islands (destroyed, DISABLE_SIMULATION): a sleeping island labelled
    with one of their slots takes its lowest remaining member as label, so that a label
    always names a sleeping member (the device's wake pass relies on it)."""
    label = st.island.numpy()
    state = st.activation_state.numpy()
    mates = st.alive[: len(label)] & (state == ISLAND_SLEEPING) & np.isin(label, idx)
    mates[idx] = False
    mates = np.flatnonzero(mates)
    if not len(mates):
        return
    groups, which = np.unique(label[mates], return_inverse=True)
    lowest = np.full(len(groups), np.iinfo(np.int32).max)
    np.minimum.at(lowest, which, mates)
    st.write("island", mates, lowest[which].astype(np.int32))


def set_activation_states(world, idx, state):
    if state not in ACTIVATION_STATES:
        raise InvalidArgumentError(f"activation state must be one of {ACTIVATION_STATES}, got {state}")
    st = world.bodies_storage
    dynamic = idx[st.inv_mass.numpy()[idx] > 0]
    if state in (ACTIVE_TAG, WANTS_DEACTIVATION, DISABLE_DEACTIVATION):
        wake(world, dynamic)
        st.write_constant("activation_state", dynamic, state)
        st.write_constant("awake", dynamic, 1)  # DISABLE_SIMULATION bodies too, which wake() leaves
    elif state == ISLAND_SLEEPING:
        st.write_constant("activation_state", dynamic, state)
        st.write_constant("awake", dynamic, 0)
        st.write("island", dynamic, dynamic)
        for f in ("linear_velocity", "angular_velocity", "delta_rotation"):
            st.write_constant(f, dynamic, (0.0, 0.0, 0.0))
    else:  # DISABLE_SIMULATION: kept where it is, an obstacle to the others
        relabel_islands_without(st, dynamic)
        st.write_constant("activation_state", dynamic, state)
        st.write_constant("awake", dynamic, 0)
        st.write_constant("delta_rotation", dynamic, (0.0, 0.0, 0.0))


def set_sleeping_thresholds(st, idx, linear, angular):
    lin = _v.non_negative(linear, "linear threshold")
    ang = _v.non_negative(angular, "angular threshold")
    st.write_constant("sleep_threshold", idx, (lin, ang))


def awake_count(st):
    """Live dynamic bodies that are simulated (not asleep, not DISABLE_SIMULATION)."""
    idx = st.live_indices()
    return int(np.sum((st.awake.numpy()[idx] != 0) & (st.inv_mass.numpy()[idx] > 0)))
