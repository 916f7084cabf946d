"""Host side of the broadphase stage (kernels/broadphase.py).

Buffers (capacity = body capacity B, row capacity K):

=============  ============  =====  ===========================================================
buffer         shape         dtype  meaning
=============  ============  =====  ===========================================================
aabb_lower     (B,)          vec3   m, swept world AABB (far away for free slots and planes)
aabb_upper     (B,)          vec3   m
aabb_fresh     (B,)          int32  1: computed at rest (asleep or static): kept until it moves
row_pairs      (B·K,)        int32  partner slots found by body i, in row i
row_margin     (B·K,)        f32    m, speculative distance of each candidate pair
row_count      (B,)          int32  candidates in row i (≤ K)
row_offset     (B,)          int32  exclusive scan of row_count: where row i lands in the pairs
row_overflow   (1,)          int32  largest row seen this step when one exceeded K (else 0)
awake_count    (1,)          int32  awake dynamic bodies this step
awake_list     (B,)          int32  their slots (first awake_count entries)
plane_slots    (B,)          int32  slots of the plane bodies (first plane_count[0] entries)
=============  ============  =====  ===========================================================
"""

import numpy as np
import warp as wp

from .launch import grid_threads
from .kernels import broadphase as k

SPECULATIVE_DISTANCE = 0.02  # m: Box2D's 4 × linear slop


class Broadphase:
    def __init__(self, device, body_capacity, row_capacity=16):
        self.device = device
        self.row_capacity = row_capacity
        self.body_capacity = 0
        self.bvh = None
        self.row_overflow = wp.zeros(1, dtype=int, device=device)
        self.plane_count = wp.zeros(1, dtype=int, device=device)
        self.awake_count = wp.zeros(1, dtype=int, device=device)  # awake dynamic bodies this step
        self.resize(body_capacity)

    def resize(self, body_capacity, row_capacity=None):
        d = self.device
        if row_capacity is not None:
            self.row_capacity = row_capacity
        B, K = body_capacity, self.row_capacity
        if B != self.body_capacity:
            self.aabb_lower = wp.full(B, wp.vec3(k.FAR_AWAY), dtype=wp.vec3, device=d)
            self.aabb_upper = wp.full(B, wp.vec3(k.FAR_AWAY), dtype=wp.vec3, device=d)
            self.aabb_fresh = wp.zeros(B, dtype=int, device=d)
            self.row_count = wp.zeros(B, dtype=int, device=d)
            self.row_offset = wp.zeros(B, dtype=int, device=d)
            self.awake_list = wp.zeros(B, dtype=int, device=d)
            old = self.plane_slots.numpy() if self.body_capacity else np.zeros(0, np.int32)
            self.plane_slots = wp.zeros(B, dtype=int, device=d)
            if len(old):
                self.plane_slots.assign(np.concatenate([old, np.zeros(B - len(old), np.int32)]))
            self.bvh = wp.Bvh(self.aabb_lower, self.aabb_upper)
            self.body_capacity = B
        self.row_pairs = wp.zeros(B * K, dtype=int, device=d)
        self.row_margin = wp.zeros(B * K, dtype=float, device=d)

    def set_planes(self, slots):
        slots = np.asarray(slots, dtype=np.int32)
        h = np.zeros(self.body_capacity, np.int32)
        h[: len(slots)] = slots
        self.plane_slots.assign(h)
        self.plane_count.fill_(len(slots))

    def compute_aabbs(self, b, dt, everything=False):
        """Swept AABBs of the awake bodies (of every body with ``everything``)."""
        threads = grid_threads(b.device, b.capacity)
        wp.launch(
            k.compute_aabbs, dim=threads,
            inputs=[threads, dt, SPECULATIVE_DISTANCE, b.position, b.rotation, b.linear_velocity,
                    b.angular_velocity, b.shape_type, b.shape_params, b.inv_mass, b.awake, int(everything)],
            outputs=[self.aabb_lower, self.aabb_upper, self.aabb_fresh], device=self.device,
        )

    def find_pairs(self, b, dt, contacts, joints):
        """AABBs → refit → per-body candidate rows → dense pair list in ``contacts``; pairs that
        ``joints`` (the joint storage) link with collisions off are never formed."""
        d = self.device
        self.compute_aabbs(b, dt)
        self.bvh.refit()
        wp.launch(k.clear_counter, dim=1, outputs=[self.awake_count], device=d)
        threads = grid_threads(b.device, b.capacity)
        wp.launch(
            k.find_pairs, dim=threads,
            inputs=[threads, self.bvh.id, self.row_capacity, dt, SPECULATIVE_DISTANCE, self.aabb_lower,
                    self.aabb_upper, self.plane_count, self.plane_slots, b.position, b.rotation,
                    b.linear_velocity, b.shape_type, b.shape_params, b.inv_mass, b.awake,
                    b.collision_group, b.collision_mask, joints.linked_count, joints.linked_keys],
            outputs=[self.row_pairs, self.row_margin, self.row_count, self.row_overflow, self.awake_count,
                     self.awake_list],
            device=d,
        )
        wp.utils.array_scan(self.row_count, self.row_offset, inclusive=False)
        wp.launch(
            k.compact_pairs, dim=threads,
            inputs=[threads, self.row_capacity, contacts.capacity, self.row_pairs, self.row_margin,
                    self.row_count, self.row_offset],
            outputs=[contacts.pairs, contacts.pair_margin, contacts.pair_count, contacts.pair_overflow],
            device=d,
        )

    def rebuild(self, b, dt):
        """Rebuild the tree in place (between steps; its id, baked into the graph, stays):
        refits keep the topology, which degrades as bodies are added, removed or move far."""
        self.compute_aabbs(b, dt, everything=True)
        self.bvh.rebuild()
