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

import warp as wp

from .kernels import island as k
from .launch import grid_threads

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

    def wake_touched(self, b, c, bp, woke):
        """After the narrowphase: wake the sleeping islands that awake bodies touch, in this step
        (their bodies join the awake list; ``woke`` (1,) is set to 1 when any did, and the world
        then finds the step's pairs again, theirs included)."""
        d = self.device
        TP = grid_threads(d, c.capacity)
        wp.launch(k.request_contact_wakes, dim=TP,
                  inputs=[TP, c.pair_count, c.pairs, c.manifold_point_count, b.inv_mass, b.shape_type,
                          b.activation_state, b.awake, b.island],
                  outputs=[self.wake_label, self.wake_request], device=d)
        wp.capture_while(self.wake_request, lambda: self._wake_pass(b, bp, woke))

    def _wake_pass(self, b, bp, woke):
        """Runs once, only in a step with a wake request: the one pass over every slot."""
        d = self.device
        T = grid_threads(d, b.capacity)
        wp.launch(k.wake_marked_islands, dim=T, inputs=[T, b.inv_mass, b.island, self.wake_label],
                  outputs=[b.activation_state, b.awake, b.sleep_timer, woke, bp.awake_count, bp.awake_list],
                  device=d)
        wp.launch(k.clear_wake_labels, dim=T, inputs=[T], outputs=[self.wake_label, self.wake_request], device=d)

    def update(self, b, c, bp, dt, deactivation_time, under_gravity, joints, still_awake):
        """Sleep timers, islands of the step's awake bodies (``bp``: the broadphase, whose awake
        list it walks), then each island sleeps or stays awake as a whole, and an awake island
        touching a sleeping one wakes it. ``joints``: the world's joint storage;
        ``still_awake`` (1,): set to whether any body is awake after the step."""
        d = self.device
        jn = joints.count
        T = grid_threads(d, b.capacity)  # awake-list loops: as many threads as bodies could be awake
        TP = grid_threads(d, c.capacity)
        TJ = grid_threads(d, max(jn, 1))
        awake = [bp.awake_count, bp.awake_list]
        wp.launch(k.reset_islands, dim=T, inputs=[T, *awake],
                  outputs=[self.body_touching, self.island_parent, self.island_awake, self.loop, self.wake_request],
                  device=d)
        wp.launch(k.mark_touching, dim=TP,
                  inputs=[TP, c.pair_count, c.pairs, c.manifold_point_count, c.contact_separation],
                  outputs=[self.body_touching], device=d)
        if jn:
            wp.launch(k.mark_jointed, dim=TJ, inputs=[TJ, jn, joints.bodies], outputs=[self.body_touching],
                      device=d)
        wp.launch(k.update_sleep_timers, dim=T,
                  inputs=[T, *awake, dt, float(deactivation_time), int(under_gravity), b.inv_mass, b.shape_type,
                          b.linear_velocity, b.angular_velocity, b.sleep_threshold, self.body_touching],
                  outputs=[b.sleep_timer, b.activation_state], device=d)

        def hook_round():
            wp.launch(k.clear_condition, dim=1, outputs=[self.loop], device=d)
            wp.launch(k.link_contacts, dim=TP,
                      inputs=[TP, c.pair_count, c.pairs, c.manifold_point_count, b.inv_mass, b.shape_type,
                              b.activation_state, b.awake],
                      outputs=[self.island_parent, self.loop], device=d)
            if jn:
                wp.launch(k.link_joints, dim=TJ,
                          inputs=[TJ, jn, joints.bodies, b.inv_mass, b.shape_type, b.activation_state, b.awake],
                          outputs=[self.island_parent, self.loop], device=d)
            wp.launch(k.compress_islands, dim=T, inputs=[T, *awake], outputs=[self.island_parent], device=d)

        wp.capture_while(self.loop, hook_round)
        wp.launch(k.island_activity, dim=T,
                  inputs=[T, *awake, b.inv_mass, b.shape_type, b.activation_state, self.island_parent],
                  outputs=[self.island_awake], device=d)
        wp.launch(k.request_wakes, dim=TP,
                  inputs=[TP, c.pair_count, c.pairs, c.manifold_point_count, jn,
                          joints.bodies if jn else c.pairs, b.inv_mass, b.shape_type, b.activation_state,
                          b.awake, b.island, self.island_parent, self.island_awake],
                  outputs=[self.wake_label, self.wake_request], device=d)
        wp.launch(k.clear_condition, dim=1, outputs=[still_awake], device=d)
        wp.launch(k.apply_island_sleep, dim=T,
                  inputs=[T, *awake, b.inv_mass, b.shape_type, self.island_parent, self.island_awake],
                  outputs=[b.activation_state, b.awake, b.island, b.linear_velocity, b.angular_velocity,
                           b.delta_rotation, still_awake], device=d)

        wp.capture_while(self.wake_request, lambda: self._wake_pass(b, bp, still_awake))
