"""Many worlds in one World (``World(worlds=n)``): which bodies belong to which world, reading
them world by world, and resetting some worlds from a snapshot while the others go on.

Each body carries its world index (``BodyStorage.world``; ``SHARED_WORLD`` (-1): a static body that
every world sees, such as one ground for all). The stages keep worlds apart where bodies could
meet: the broadphase pairs only bodies of one world (or one with a shared static body) and its tree
groups the leaves by world (a query walks its own world's subtree and the shared one:
``wp.Bvh(groups=...)``), constraints join bodies of one world, and a ray sees its own world and the
shared bodies. Islands then never span two worlds (they are made of contacts and constraints), so
a world whose bodies all sleep costs what a sleeping world costs.
"""

import contextlib

import numpy as np

from . import bodies as _bodies
from . import snapshot as _snapshot
from . import validation as _v
from .errors import InvalidArgumentError
from .handles import BodyArray

SHARED_WORLD = _bodies.SHARED_WORLD
MAX_WORLDS = 1 << 20


def world_count(worlds):
    """``World(worlds=...)``: 1 .. MAX_WORLDS."""
    return _v.integer(worlds, "worlds", lo=1, hi=MAX_WORLDS)


def world_index(world, index, name="world"):
    """A world index of ``world``, 0 .. num_worlds - 1."""
    return _v.integer(index, name, lo=0, hi=world.num_worlds - 1, what=f"a world index in [0, {world.num_worlds - 1}]")


def set_default_world(world, index):
    """Set ``default_world`` (None, or a world index): the world bodies made without ``world=``
    join; ``in_world`` sets and restores it."""
    world.bodies_storage.default_world = None if index is None else world_index(world, index)


def in_world(world, index):
    """A context manager: bodies created in the block without ``world=`` belong to world ``index``
    (``with world.in_world(k): wb.scenes.tower(world, 10, with_ground=False)``; the index is
    checked now, not when the block is entered)."""
    return _in_world(world, world_index(world, index))


@contextlib.contextmanager
def _in_world(world, index):
    before = world.default_world
    set_default_world(world, index)
    try:
        yield world
    finally:
        set_default_world(world, before)


def world_mask(world, worlds, name="worlds"):
    """(num_worlds,) bool of ``worlds``: world indices (one int or an array) or a bool mask."""
    n = world.num_worlds
    a = np.asarray(worlds)
    if a.dtype == bool:
        if a.shape != (n,):
            raise InvalidArgumentError(f"{name} as a mask must be {n} booleans, got shape {a.shape}")
        return a.copy()
    if a.dtype.kind not in "iu" or a.ndim > 1:
        raise InvalidArgumentError(f"{name} must be world indices or a mask of {n} booleans, got {worlds!r:.60}")
    a = a.reshape(-1).astype(np.int64)
    bad = (a < 0) | (a >= n)
    if np.any(bad):
        raise InvalidArgumentError(f"{name} must be world indices in [0, {n - 1}], got {int(a[bad][0])}")
    mask = np.zeros(n, bool)
    mask[a] = True
    return mask


def _live_world_slots(world):
    st = world.bodies_storage
    live = st.live_indices()
    return live, st.read("world", live).astype(np.int32)


def bodies_in_world(world, index, dynamic_only=False, with_shared=False):
    """World ``index``'s live bodies (its dynamic ones with ``dynamic_only``), in slot order; shared
    static bodies belong to none (``with_shared``: they come too, in slot order among them)."""
    index = world_index(world, index)
    dynamic_only = _v.flag(dynamic_only, "dynamic_only")
    live, owner = _live_world_slots(world)
    keep = (owner == index) | ((owner < 0) & _v.flag(with_shared, "with_shared"))
    if dynamic_only:
        keep &= world.bodies_storage.read("inv_mass", live) > 0
    idx = live[keep]
    return BodyArray(world, idx, world.bodies_storage.generation[idx])


def bodies_by_world(world, dynamic_only=True):
    """Every world's bodies, world 0's first, each world's in slot order: a BodyArray of
    ``num_worlds · m`` handles when every world has ``m`` (then ``world.get_positions(b)`` reshapes
    to ``(num_worlds, m, 3)``); worlds with different counts raise (take ``bodies_in_world(k)``)."""
    dynamic_only = _v.flag(dynamic_only, "dynamic_only")
    st = world.bodies_storage
    live, owner = _live_world_slots(world)
    keep = owner >= 0
    if dynamic_only:
        keep &= st.read("inv_mass", live) > 0
    live, owner = live[keep], owner[keep]
    counts = np.bincount(owner, minlength=world.num_worlds)
    if np.any(counts != counts[0]):
        k = int(np.argmax(counts != counts[0]))
        raise InvalidArgumentError(f"the worlds hold different numbers of bodies (world 0: {int(counts[0])}, world "
                                   f"{k}: {int(counts[k])}): read them with bodies_in_world(k)")
    order = np.lexsort((live, owner))  # by world, then slot
    idx = live[order]
    return BodyArray(world, idx, st.generation[idx])


def reset_worlds(world, worlds, state):
    """Put the bodies of ``worlds`` (indices, or a mask of num_worlds booleans) back as they were in
    ``state``, a ``save_state()`` of this World (take one right after building: the initial state).
    Every value of theirs comes back (pose, velocities, activation, sleep timers, pending forces)
    and their pairs forget their history, so a reset world steps on as it did from ``state``, bit
    for bit; the other worlds are not touched. The chosen worlds must hold the same bodies as in
    ``state`` (none created or destroyed since: else InvalidArgumentError, nothing changed)."""
    mask = world_mask(world, worlds)
    alive, generation, rows = _snapshot.body_rows(world, state)
    st = world.bodies_storage
    live, owner = _live_world_slots(world)
    now = live[(owner >= 0) & mask[np.maximum(owner, 0)]]
    then_owner = np.asarray(rows["world"])[: len(alive)]
    then = np.flatnonzero(alive & (then_owner >= 0) & mask[np.maximum(then_owner, 0)]).astype(np.int32)
    changed = np.setxor1d(now, then)  # slots made or freed since, in a chosen world then or now
    if not len(changed):
        changed = now[st.generation[now] != generation[now]]  # the same slots, another body in one
    if len(changed):
        k = int(changed[0])
        w = int(then_owner[k]) if k in then else int(owner[live == k][0])
        raise InvalidArgumentError(f"reset_worlds: world {w} holds other bodies than in the snapshot (slot {k} was "
                                   "created or destroyed since): restore_state the whole World instead")
    if not len(now):
        return
    _bodies.reset_rows(world, now, rows)
