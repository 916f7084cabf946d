"""Host side of the broadphase stage (kernels/broadphase.py).

Buffers (capacity = body capacity B, row capacity K):

=============  ============  =====  ===========================================================
buffer         shape         dtype  meaning
=============  ============  =====  ===========================================================
aabb_lower     (B,)          vec3   m, world AABB: an awake body's swept box grown by FAT_MARGIN when it
                                    last outgrew the one before; a resting body's tight box (far away
                                    for free slots and planes)
aabb_upper     (B,)          vec3   m
changed        (B,)          int32  1: the box changed since the rows were last updated
changed_lower  (B,)          vec3   m, the union of every box it had since then (its neighbours then
changed_upper  (B,)          vec3   m and now: they find their rows again)
row_awake      (B,)          int32  1: the body was awake when the rows were last updated
change_count   (1,)          int32  bodies whose box or awake state changed since then
change_list    (B,)          int32  those bodies (first change_count[0] entries)
requery        (B,)          int32  1: the body's row must be found again this step
requery_all    (1,)          int32  1: every awake body's row is found again (the host changed
                                    bodies, filters or joint links; a snapshot was restored)
leaf_dirty     (B,)          int32  1: the AABB changed since the tree was last refitted or rebuilt
dirty_list     (B,)          int32  those bodies (first dirty_count[0] entries); queries test them
                                    by brute force, and a refit empties the list
dirty_count    (1,)          int32
refit_needed   (1,)          int32  1 in a step whose dirty list outgrew refit_threshold
refit_count    (1,)          int32  refits since the last rebuild (the host rebuilds a refitted
                                    tree now and then: refits keep a topology that degrades)
row_pairs      (B·K,)        int32  partner slots found by body i, in row i (kept from step to step
                                    while nothing near it changed)
row_count      (B,)          int32  candidates in row i (≤ K); 0 for bodies not awake
row_child_pairs (B,)         int32  where the world has compounds: the pairs of children in row i
                                    (its pairs in the list; else row_count is)
row_offset     (B,)          int32  exclusive scan of row_count (row_child_pairs): where row i lands
                                    in the pairs
row_overflow   (1,)          int32  largest row seen this step when one exceeded K (else 0)
awake_count    (1,)          int32  awake dynamic bodies this step
awake_list     (B,)          int32  their slots (first awake_count entries, in no set order); the
                                    islands' wake pass appends the bodies it wakes for the next step
prev_awake     (B,)          int32  last step's list, being filtered into this step's
list_rebuild   (1,)          int32  1: the host changed bodies, the next step lists every slot anew
plane_slots    (B,)          int32  slots of the plane bodies (first plane_count[0] entries)
leaf_group     (B,)          int32  where num_worlds > 1: each leaf's group in the tree, the body's
                                    world (num_worlds for a shared static body): a query walks its
                                    world's subtree and the shared one (wp.Bvh's groups)
=============  ============  =====  ===========================================================
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from .launch import grid_threads
from .kernels import broadphase as k

if TYPE_CHECKING:
    from .bodies import BodyStorage
    from .contacts import ContactBuffers
    from .joints import JointStorage

SPECULATIVE_DISTANCE = 0.02  # m: Box2D's 4 × linear slop
FAT_MARGIN = 0.01  # m: how far an awake body's box reaches past what it sweeps (measured: bench/RESULTS.md)


def refit_threshold(body_capacity):
    """Dirty leaves past which a refit beats brute force. Each awake body tests every dirty one
    (~n² AABB tests for n awake bodies, ~3 ns each) while a refit walks every leaf (~10 ns each):
    they cost the same near n = 2·sqrt(B)."""
    return max(64, 2 * math.isqrt(int(body_capacity)))


class Broadphase:
    def __init__(self, device, body_capacity, row_capacity=16, num_worlds=1):
        self.device = device
        self.num_worlds = num_worlds
        self.row_capacity = row_capacity
        self.body_capacity = 0
        self.bvh = None
        self.row_overflow = wp.zeros(1, dtype=int, device=device)
        self.plane_count = wp.zeros(1, dtype=int, device=device)
        self.awake_count = wp.zeros(1, dtype=int, device=device)  # awake dynamic bodies this step
        self.prev_awake_count = wp.zeros(1, dtype=int, device=device)
        self.list_rebuild = wp.ones(1, dtype=int, device=device)
        self.dirty_count = wp.zeros(1, dtype=int, device=device)
        self.refit_needed = wp.zeros(1, dtype=int, device=device)
        self.refit_count = wp.zeros(1, dtype=int, device=device)
        self.change_count = wp.zeros(1, dtype=int, device=device)
        self.requery_all = wp.ones(1, dtype=int, device=device)
        self.resize(body_capacity)

    def resize(self, body_capacity, row_capacity=None):
        d = self.device
        if row_capacity is not None:
            self.row_capacity = row_capacity
        B, K = body_capacity, self.row_capacity
        if B != self.body_capacity:
            self.aabb_lower = wp.full(B, wp.vec3(k.FAR_AWAY), dtype=wp.vec3, device=d)
            self.aabb_upper = wp.full(B, wp.vec3(k.FAR_AWAY), dtype=wp.vec3, device=d)
            self.row_count = wp.zeros(B, dtype=int, device=d)
            self.row_offset = wp.zeros(B, dtype=int, device=d)
            self.row_child_pairs = wp.zeros(B, dtype=int, device=d)
            self.awake_list = wp.zeros(B, dtype=int, device=d)
            self.prev_awake = wp.zeros(B, dtype=int, device=d)
            self.leaf_dirty = wp.zeros(B, dtype=int, device=d)
            self.dirty_list = wp.zeros(B, dtype=int, device=d)
            self.changed = wp.zeros(B, dtype=int, device=d)
            self.changed_lower = wp.zeros(B, dtype=wp.vec3, device=d)
            self.changed_upper = wp.zeros(B, dtype=wp.vec3, device=d)
            self.row_awake = wp.zeros(B, dtype=int, device=d)
            self.requery = wp.zeros(B, dtype=int, device=d)
            self.change_list = wp.zeros(B, dtype=int, device=d)
            self.awake_count.zero_()
            self.list_rebuild.fill_(1)
            self.dirty_count.zero_()
            old = self.plane_slots.numpy() if self.body_capacity else np.zeros(0, np.int32)
            self.plane_slots = wp.zeros(B, dtype=int, device=d)
            if len(old):
                old = old[:B]  # (restore_state may shrink the capacity back)
                self.plane_slots.assign(np.concatenate([old, np.zeros(B - len(old), np.int32)]))
            # many worlds: the tree groups its leaves by world (their groups are written before each
            # rebuild, the only time the tree reads them)
            self.leaf_group = wp.zeros(B, dtype=wp.int32, device=d) if self.num_worlds > 1 else None
            self.bvh = wp.Bvh(self.aabb_lower, self.aabb_upper, groups=self.leaf_group)
            self.body_capacity = B
        self.row_pairs = wp.zeros(B * K, dtype=int, device=d)
        self.requery_all.fill_(1)  # the rows are new (empty)

    def set_planes(self, slots):
        slots = np.asarray(slots, dtype=np.int32)
        h = np.zeros(self.body_capacity, np.int32)
        h[: len(slots)] = slots
        self.plane_slots.assign(h)
        self.plane_count.fill_(len(slots))

    def find_pairs(self, bodies: BodyStorage, dt: wp.array, contacts: ContactBuffers, joints: JointStorage) -> None:
        """Awake list → their AABBs → refit when many leaves moved → per-body candidate rows →
        dense pair list in ``contacts``; pairs that ``joints`` (the joint storage) link with
        collisions off are never formed."""
        d = self.device
        threads = grid_threads(d, bodies.capacity)
        self._list_awake_bodies(bodies, dt, threads)
        self._update_aabbs(bodies, dt, threads, settling=False)
        self._refit_if_needed(bodies, threads)
        # rows are kept from step to step: only bodies whose box or awake state changed, and the
        # bodies near them, find theirs again (a pile at rest queries nothing)
        wp.launch(k.collect_changes, dim=threads,
                  inputs=[threads, self.awake_count, self.awake_list, self.prev_awake_count, self.prev_awake,
                          bodies.inv_mass, bodies.awake, bodies.shape_type],
                  outputs=[self.changed, self.changed_lower, self.changed_upper, self.aabb_lower, self.aabb_upper,
                           self.row_awake, self.row_count, self.requery, self.change_count, self.change_list],
                  device=d)
        wp.launch(k.mark_neighbours, dim=threads,
                  inputs=[threads, self.bvh.id, self.num_worlds, bodies.world, self.awake_count, self.change_count, self.change_list,
                          self.changed_lower, self.changed_upper, self.leaf_dirty, self.dirty_count, self.dirty_list,
                          self.aabb_lower, self.aabb_upper],
                  outputs=[self.requery, self.requery_all], device=d)
        wp.launch(
            k.find_pairs, dim=threads,
            inputs=[threads, self.bvh.id, self.num_worlds, self.row_capacity, self.requery_all, self.awake_count,
                    self.awake_list, self.leaf_dirty, self.dirty_count, self.dirty_list, self.aabb_lower,
                    self.aabb_upper, self.plane_count, self.plane_slots, joints.linked_counts, joints.linked_keys,
                    bodies.position, bodies.rotation, bodies.shape_type, bodies.shape_params,
                    bodies.inv_mass, bodies.awake, bodies.collision_group, bodies.collision_mask, bodies.world,
                    bodies.world_rank],
            outputs=[self.requery, self.row_pairs, self.row_count, self.row_overflow],
            device=d,
        )
        if bodies.hulls.compounds:  # a pair per pair of children (new compounds re-capture the step)
            self._compact_child_pairs(bodies, dt, contacts, threads)
            return
        wp.utils.array_scan(self.row_count, self.row_offset, inclusive=False)
        wp.launch(
            k.compact_pairs, dim=threads,
            inputs=[threads, self.row_capacity, contacts.capacity, dt, SPECULATIVE_DISTANCE, self.awake_count,
                    self.awake_list, self.row_pairs, self.row_count, self.row_offset, bodies.linear_velocity],
            outputs=[self.requery_all, contacts.pairs, contacts.pair_children, contacts.pair_margin,
                     contacts.pair_count, contacts.pair_overflow],
            device=d,
        )

    def _compact_child_pairs(self, bodies: BodyStorage, dt: wp.array, contacts: ContactBuffers, threads: int):
        d = self.device
        wp.launch(k.count_child_pairs, dim=threads,
                  inputs=[threads, self.row_capacity, dt, SPECULATIVE_DISTANCE, self.row_pairs, self.row_count,
                          bodies.position, bodies.rotation, bodies.linear_velocity, bodies.shape_type,
                          bodies.shape_params, bodies.hulls.arrays, contacts.pairs, contacts.pair_children,
                          contacts.pair_margin],
                  outputs=[self.row_child_pairs], device=d)
        wp.utils.array_scan(self.row_child_pairs, self.row_offset, inclusive=False)
        wp.launch(
            k.compact_child_pairs, dim=threads,
            inputs=[threads, self.row_capacity, contacts.capacity, dt, SPECULATIVE_DISTANCE, self.awake_count,
                    self.awake_list, self.row_pairs, self.row_count, self.row_child_pairs, self.row_offset,
                    bodies.position, bodies.rotation, bodies.linear_velocity,
                    bodies.shape_type, bodies.shape_params, bodies.hulls.arrays],
            outputs=[self.requery_all, contacts.pairs, contacts.pair_children, contacts.pair_margin,
                     contacts.pair_count, contacts.pair_overflow],
            device=d,
        )

    def pairs_per_row(self, bodies: BodyStorage) -> wp.array:
        """How many pairs each slot's row put in this step's list (the next step's history rows)."""
        return self.row_child_pairs if bodies.hulls.compounds else self.row_count

    def forget_rows(self) -> None:
        """The next step finds every awake body's row again (between steps: the host changed what
        pairs depend on without rebuilding the awake list, or restored a snapshot). What the rows
        were found with is forgotten too: after a restore it is another run's (a body that wakes in
        the step's second pass must be seen to change)."""
        self.requery_all.fill_(1)
        self.row_awake.zero_()

    def settle(self, bodies: BodyStorage, dt: wp.array) -> None:
        """After the islands stage: bodies that fell asleep in this step get their tight AABB."""
        threads = grid_threads(self.device, bodies.capacity)
        self._update_aabbs(bodies, dt, threads, settling=True)
        self._refit_if_needed(bodies, threads)

    def _update_aabbs(self, bodies: BodyStorage, dt: wp.array, threads: int, settling: bool) -> None:
        wp.launch(
            k.update_aabbs, dim=threads,
            inputs=[threads, int(settling), dt, SPECULATIVE_DISTANCE, FAT_MARGIN, self.awake_count, self.awake_list,
                    bodies.position, bodies.rotation, bodies.linear_velocity, bodies.angular_velocity,
                    bodies.inv_mass, bodies.awake, bodies.shape_type, bodies.shape_params],
            outputs=[self.aabb_lower, self.aabb_upper, self.leaf_dirty, self.dirty_count, self.dirty_list,
                     self.changed, self.changed_lower, self.changed_upper],
            device=self.device,
        )

    def _list_awake_bodies(self, bodies: BodyStorage, dt: wp.array, threads: int) -> None:
        d = self.device
        wp.launch(k.retire_awake_list, dim=threads, inputs=[threads, self.awake_count, self.awake_list],
                  outputs=[self.prev_awake], device=d)
        wp.launch(k.begin_awake_list, dim=1, outputs=[self.awake_count, self.prev_awake_count, self.change_count],
                  device=d)
        wp.launch(k.filter_awake_list, dim=threads,
                  inputs=[threads, self.list_rebuild, self.prev_awake_count, self.prev_awake, bodies.inv_mass,
                          bodies.awake, bodies.shape_type],
                  outputs=[self.awake_count, self.awake_list], device=d)

        def rebuild():
            wp.launch(k.build_awake_list, dim=threads,
                      inputs=[threads, dt, SPECULATIVE_DISTANCE, bodies.position, bodies.rotation,
                              bodies.linear_velocity, bodies.angular_velocity, bodies.inv_mass, bodies.awake,
                              bodies.shape_type, bodies.shape_params],
                      outputs=[bodies.awake_changed, self.row_count, self.awake_count, self.awake_list,
                               self.aabb_lower, self.aabb_upper, self.leaf_dirty, self.dirty_count,
                               self.dirty_list, self.changed, self.changed_lower, self.changed_upper,
                               self.row_awake], device=d)
            wp.launch(k.end_awake_list_rebuild, dim=1, outputs=[self.list_rebuild, self.requery_all], device=d)

        wp.capture_if(self.list_rebuild, on_true=rebuild)

    def _refit_if_needed(self, bodies: BodyStorage, threads: int) -> None:
        wp.launch(k.check_refit, dim=1, inputs=[self.dirty_count, refit_threshold(bodies.capacity)],
                  outputs=[self.refit_needed], device=self.device)
        wp.capture_if(self.refit_needed, on_true=lambda: self._refit(threads))

    def _refit(self, threads: int) -> None:
        self.bvh.refit()
        wp.launch(k.clear_dirty_leaves, dim=threads, inputs=[threads, self.dirty_count, self.dirty_list],
                  outputs=[self.leaf_dirty], device=self.device)
        wp.launch(k.end_refit, dim=1, outputs=[self.dirty_count, self.refit_count], device=self.device)

    # -- state, for save_state / restore_state (warpbody/snapshot.py) ---------------------------
    STATE = ("aabb_lower", "aabb_upper", "leaf_dirty", "dirty_list", "dirty_count", "refit_needed", "refit_count",
             "row_count", "row_offset", "row_overflow", "awake_count", "awake_list", "prev_awake",
             "prev_awake_count", "list_rebuild", "plane_slots", "plane_count")

    def state_arrays(self):
        """The buffers that carry state across steps: all but the candidate rows (row_pairs: after
        a restore every awake body finds its row again, ``forget_rows``) and the bookkeeping of what
        changed since they were found."""
        return {name: getattr(self, name) for name in self.STATE}

    def state_host(self):
        """The capacities."""
        return {"body_capacity": self.body_capacity, "row_capacity": self.row_capacity}

    def load_state_host(self, host):
        """Reallocate at the snapshot's capacities when they differ (True then)."""
        bodies, rows = int(host["body_capacity"]), int(host["row_capacity"])
        if bodies == self.body_capacity and rows == self.row_capacity:
            return False
        self.resize(bodies, row_capacity=rows)
        return True

    def sync_tree(self, bodies: BodyStorage, rebuild):
        """After the AABBs were written back: the tree takes them as its leaves' bounds (a refit
        keeps its topology, a rebuild makes one; ``rebuild`` for a tree that never saw them).
        Which pairs a step finds does not depend on the topology (rows are sorted by partner,
        dirty leaves tested by brute force), only on the clean leaves' bounds matching the AABBs;
        the leaf_dirty / dirty_list / refit_count / list_rebuild state stays as written back."""
        if rebuild or self.leaf_group is not None:  # (a slot may now hold a body of another world)
            self._rebuild_tree(bodies)
        else:
            self.bvh.refit()

    def _rebuild_tree(self, bodies: BodyStorage):
        if self.leaf_group is not None:  # the bodies' worlds as groups (the shared one last)
            wp.launch(k.world_groups, dim=self.body_capacity, inputs=[self.num_worlds, bodies.world],
                      outputs=[self.leaf_group], device=self.device)
        self.bvh.rebuild()

    def refitted_since_rebuild(self):
        """Host read-back (between steps, every TREE_REBUILD_INTERVAL steps)."""
        return int(self.refit_count.numpy()[0]) > 0

    def rebuild(self, bodies: BodyStorage, dt: wp.array) -> None:
        """Rebuild the tree in place (between steps; its id, baked into the graph, stays):
        refits keep the topology, which degrades as bodies are added, removed or move far."""
        threads = grid_threads(bodies.device, bodies.capacity)
        wp.launch(
            k.compute_all_aabbs, dim=threads,
            inputs=[threads, dt, SPECULATIVE_DISTANCE, bodies.position, bodies.rotation, bodies.linear_velocity,
                    bodies.angular_velocity, bodies.shape_type, bodies.shape_params, FAT_MARGIN],
            outputs=[self.aabb_lower, self.aabb_upper], device=self.device,
        )
        self._rebuild_tree(bodies)
        self.leaf_dirty.zero_()
        self.dirty_count.zero_()
        self.refit_count.zero_()
        self.list_rebuild.fill_(1)
