"""Host side of islands and sleeping (kernels/island.py), and Bullet's activation states.

Activation states (``ActivationState``, an IntEnum with Bullet's values; ``wb.ACTIVE_TAG`` etc. are
its members, so they print by name; the int32 buffer and the batch getter hold plain ints): a
dynamic body is ACTIVE_TAG while simulated; once its own sleep timer passes the deactivation time
(the timer runs while the body is below its thresholds and not accelerating: kernels/island.py)
it is WANTS_DEACTIVATION, and stays so while a member of its island is still ACTIVE_TAG or
DISABLE_DEACTIVATION; when none is, the whole island turns ISLAND_SLEEPING at the end of that
step. Static bodies are ISLAND_SLEEPING from creation, as Bullet's addRigidBody sets them; they
belong to no island and never wake (every pass here and in the kernels tells them by their zero
inverse mass, not by their state).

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

import enum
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

_NUMERIC_CODES = tuple("bcdoxXneEfFgG%")


class ActivationState(enum.IntEnum):
    """Bullet's activation states (btCollisionObject.h), same values; members are ints, so they
    compare with and index like the int32 ``activation_state`` buffer, and print by name
    (``str(wb.ISLAND_SLEEPING) == "ISLAND_SLEEPING"``, numeric format specs give the value).

    ACTIVE_TAG: simulated, its sleep timer running while slow. WANTS_DEACTIVATION: its own timer
    passed the world's deactivation time, but its island waits for another member (Bullet draws it
    cyan). ISLAND_SLEEPING: not simulated until woken; static bodies are ISLAND_SLEEPING from
    creation, as Bullet's addRigidBody sets them. DISABLE_DEACTIVATION: never sleeps (keeps its
    island awake). DISABLE_SIMULATION: not simulated, an obstacle to the others. ``ACTIVE`` is
    an alias of ACTIVE_TAG."""

    ACTIVE_TAG = 1
    ISLAND_SLEEPING = 2
    WANTS_DEACTIVATION = 3
    DISABLE_DEACTIVATION = 4
    DISABLE_SIMULATION = 5
    ACTIVE = 1  # alias: ActivationState.ACTIVE is ActivationState.ACTIVE_TAG

    def __str__(self):
        return self.name

    def __format__(self, spec):  # f"{s}" / f"{s:>20}": the name; f"{s:d}", f"{s:x}": the value
        return int.__format__(int(self), spec) if spec[-1:] in _NUMERIC_CODES else format(self.name, spec)


ACTIVE_TAG = ActivationState.ACTIVE_TAG
ACTIVE = ACTIVE_TAG
ISLAND_SLEEPING = ActivationState.ISLAND_SLEEPING
WANTS_DEACTIVATION = ActivationState.WANTS_DEACTIVATION
DISABLE_DEACTIVATION = ActivationState.DISABLE_DEACTIVATION
DISABLE_SIMULATION = ActivationState.DISABLE_SIMULATION
# their plain values, for the host's array work (numpy compares an IntEnum ~10× slower than an int)
_ACTIVE, _SLEEPING, _WANTS = int(ACTIVE_TAG), int(ISLAND_SLEEPING), int(WANTS_DEACTIVATION)
ACTIVATION_STATES = tuple(ActivationState)  # the five, without the alias
_STATE_VALUES = frozenset(int(s) for s in ActivationState)
_STATE_NAMES = ", ".join(f"{s.name} ({int(s)})" for s in ActivationState)
STATES_TEXT = f"one of {_STATE_NAMES}"  # what a refusal says a state must be


def check_state(state):
    """``state`` as an ActivationState: a member or its int value (not a bool, float or str)."""
    if isinstance(state, (int, np.integer)) and not isinstance(state, (bool, np.bool_)) \
            and int(state) in _STATE_VALUES:
        return ActivationState(int(state))
    hint = ""
    if isinstance(state, str) and state.upper() in ActivationState.__members__:
        hint = f" (a str: pass wb.{ActivationState[state.upper()].name})"
    raise InvalidArgumentError(f"activation state must be {STATES_TEXT}, got {state!r}{hint}")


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

    # -- state, for save_state / restore_state (warpbody/snapshot.py) ---------------------------
    def state_arrays(self):
        """Every buffer (most are rebuilt each step; kept whole, they cost little)."""
        return {name: getattr(self, name) for name in ("body_touching", "island_parent", "island_awake",
                                                       "wake_label", "wake_request", "loop")}

    def state_host(self):
        """The body capacity."""
        return {"body_capacity": int(self.body_touching.shape[0])}

    def load_state_host(self, host):
        """Reallocate at the snapshot's body capacity when it differs (True then)."""
        if int(host["body_capacity"]) == self.body_touching.shape[0]:
            return False
        self.resize(int(host["body_capacity"]))
        return True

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
        wp.launch(k.wake_marked_islands, dim=threads,
                  inputs=[threads, self.wake_label, bodies.inv_mass, bodies.island, bodies.step_serial,
                          bodies.step_fields, bodies.step_backup, bodies.step_stamp],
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
        jn = joints.count  # (the graph is captured again when the world's first joint comes or its last goes)
        jc = joints.count_on_device  # how many rows the kernels walk: read on the device, never baked in
        threads = grid_threads(d, bodies.capacity)  # awake-list loops: as many threads as bodies could be awake
        pair_threads = grid_threads(d, contacts.capacity)
        joint_threads = grid_threads(d, max(joints.capacity, 1))
        awake = [broadphase.awake_count, broadphase.awake_list]
        wp.launch(k.reset_islands, dim=threads, inputs=[threads, *awake],
                  outputs=[self.body_touching, self.island_parent, self.island_awake, self.loop, self.wake_request],
                  device=d)
        wp.launch(k.mark_touching, dim=pair_threads,
                  inputs=[pair_threads, contacts.pair_count, contacts.pairs, contacts.manifold_point_count,
                          contacts.contact_separation],
                  outputs=[self.body_touching], device=d)
        if jn:
            wp.launch(k.mark_jointed, dim=joint_threads, inputs=[joint_threads, jc, joints.bodies],
                      outputs=[self.body_touching], device=d)
        wp.launch(k.update_sleep_timers, dim=threads,
                  inputs=[threads, *awake, dt, float(deactivation_time), int(under_gravity),
                          bodies.inv_mass, bodies.shape_type, bodies.linear_velocity, bodies.angular_velocity,
                          bodies.sleep_threshold, self.body_touching],
                  outputs=[bodies.sleep_timer, bodies.sleep_linear_velocity, bodies.sleep_angular_velocity,
                           bodies.sleep_drift_steps, bodies.activation_state], device=d)

        def hook_round():
            wp.launch(k.clear_condition, dim=1, outputs=[self.loop], device=d)
            wp.launch(k.link_contacts, dim=pair_threads,
                      inputs=[pair_threads, contacts.pair_count, contacts.pairs, contacts.manifold_point_count,
                              bodies.inv_mass, bodies.shape_type, bodies.activation_state, bodies.awake],
                      outputs=[self.island_parent, self.loop], device=d)
            if jn:
                wp.launch(k.link_joints, dim=joint_threads,
                          inputs=[joint_threads, jc, joints.bodies,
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
                  inputs=[pair_threads, contacts.pair_count, contacts.pairs, contacts.manifold_point_count,
                          jc, joints.bodies if jn else contacts.pairs,
                          self.island_parent, self.island_awake,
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

def is_in(a, values):
    """``np.isin(a, values)``; a few values by comparisons instead of a sort (one value among the
    4096 slots of a world: ~5 µs against ~50, and a destroy made five of these)."""
    values = np.asarray(values).ravel()
    if len(values) > 8:
        return np.isin(a, values)
    out = np.zeros(np.shape(a), dtype=bool)
    for v in values.tolist():
        out |= a == v
    return out


SMALL_WAKE = 8  # at most this many bodies take wake()'s element-wise path


def wake(world, idx):
    """Wake bodies (and every member of a sleeping island among them) between steps; ``idx`` an
    array of slots, or a short list (a destroy's few: element reads and writes, no arrays)."""
    small = len(idx) <= SMALL_WAKE
    idx = [int(i) for i in idx] if small else np.asarray(idx, dtype=np.int32)
    if not len(idx):
        return
    st = world.bodies_storage
    state, label, inv_mass = (_host(st, f) for f in ("activation_state", "island", "inv_mass"))
    # static bodies are ISLAND_SLEEPING for good (Bullet's activate() leaves static objects
    # alone) and in no island: only dynamic bodies wake, and only dynamic islands are looked up
    if small:
        alive = st.alive
        dynamic = [i for i in idx if alive[i] and inv_mass[i] > 0]
        states = [int(state[i]) for i in dynamic]
        sleeping = [i for i, s in zip(dynamic, states) if s == _SLEEPING]
        woken = [i for i, s in zip(dynamic, states) if s in (_SLEEPING, _WANTS)]
    else:
        dynamic = idx[st.alive[idx] & (inv_mass[idx] > 0)]
        sleeping = dynamic[state[dynamic] == _SLEEPING]
        woken = dynamic[is_in(state[dynamic], (_SLEEPING, _WANTS))]
    if len(sleeping):  # their islands' members too: the one pass over every body
        dyn = st.alive[: len(state)] & (inv_mass > 0)
        woken = np.union1d(np.flatnonzero(dyn & (state == _SLEEPING) & is_in(label, label[sleeping])),
                           woken).astype(np.int32)
    if len(woken):
        st.write_constant("activation_state", woken, _ACTIVE)
        st.write_constant("awake", woken, 1)
    world.pipeline.mark_maybe_awake()
    if len(woken):
        dynamic = sorted(set(woken) | set(dynamic)) if type(woken) is list else \
            np.union1d(woken, dynamic).astype(np.int32)
    if len(dynamic):
        st.write_constant("sleep_timer", dynamic, 0.0)


def _host(st, name):
    """Field ``name`` on the host: the CPU's cached view, elsewhere a copy."""
    view = st.host_view(name)
    return st.arrays[name].numpy() if view is None else view


def relabel_islands_without(st, idx):
    """Bodies leave the islands (destroyed, DISABLE_SIMULATION): a sleeping island labelled
    with one of their slots takes its lowest remaining member as label, so that a label
    always names a sleeping member (the device's wake pass relies on it)."""
    state = _host(st, "activation_state")
    if not np.any(state[idx] == _SLEEPING):
        return  # a label names a sleeping member: bodies none of which sleeps label no island
    label = _host(st, "island")
    mates = is_in(label, idx)  # first the one test that rules most bodies out
    mates[idx] = False
    mates = np.flatnonzero(mates)
    if not len(mates):
        return
    mates = mates[st.alive[mates] & (_host(st, "inv_mass")[mates] > 0) & (state[mates] == _SLEEPING)]
    if not len(mates):
        return
    groups, which = np.unique(label[mates], return_inverse=True)
    lowest = np.full(len(groups), np.iinfo(np.int32).max)
    np.minimum.at(lowest, which, mates)
    st.write("island", mates, lowest[which].astype(np.int32))


def set_activation_states(world, idx, state):
    """Bullet's forceActivationState on the dynamic bodies among ``idx`` (static ones stay
    ISLAND_SLEEPING); ``state``: an ActivationState or its int value."""
    state = int(check_state(state))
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
