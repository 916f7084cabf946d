"""Host side of islands and sleeping (kernels/island.py).

Buffers (B = body capacity):

==============  =====  =====  ====================================================================
buffer          shape  dtype  meaning
==============  =====  =====  ====================================================================
body_touching   (B,)   int32  1 when a contact point of the body is within 5 mm this step
island_parent   (B,)   int32  union-find forest; after compression, the island label (lowest slot)
island_awake    (B,)   int32  per label: 1 when a member is ACTIVE or DISABLE_DEACTIVATION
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
        self.resize(body_capacity)

    def resize(self, body_capacity):
        d = self.device
        self.body_touching = wp.zeros(body_capacity, dtype=int, device=d)
        self.island_parent = wp.zeros(body_capacity, dtype=int, device=d)
        self.island_awake = wp.zeros(body_capacity, dtype=int, device=d)

    def update(self, b, c, dt, deactivation_time, under_gravity, joints=None):
        """Sleep timers, islands, then each island sleeps or wakes as a whole. ``joints``: the
        world's joint storage (its links join islands), or None."""
        jn = joints.count if joints is not None else 0
        d, B = self.device, b.capacity
        T = grid_threads(d, B)
        wp.launch(k.reset_islands, dim=T,
                  inputs=[T], outputs=[self.body_touching, self.island_parent, self.island_awake, self.loop], device=d)
        threads = grid_threads(d, c.capacity)
        wp.launch(k.mark_touching, dim=threads,
                  inputs=[threads, c.pair_count, c.pairs, c.manifold_point_count, c.contact_separation],
                  outputs=[self.body_touching], device=d)
        if jn:
            TJ = grid_threads(d, jn)
            wp.launch(k.mark_jointed, dim=TJ, inputs=[TJ, jn, joints.bodies], outputs=[self.body_touching],
                      device=d)
        wp.launch(k.update_sleep_timers, dim=T,
                  inputs=[T, dt, float(deactivation_time), int(under_gravity), b.inv_mass, b.shape_type,
                          b.linear_velocity, b.angular_velocity, b.sleep_threshold, self.body_touching],
                  outputs=[b.sleep_timer, b.activation_state], device=d)

        def hook_round():
            wp.launch(k.clear_condition, dim=1, outputs=[self.loop], device=d)
            wp.launch(k.link_contacts, dim=threads,
                      inputs=[threads, c.pair_count, c.pairs, c.manifold_point_count, b.inv_mass, b.shape_type,
                              b.activation_state],
                      outputs=[self.island_parent, self.loop], device=d)
            if jn:
                wp.launch(k.link_joints, dim=TJ,
                          inputs=[TJ, jn, joints.bodies, b.inv_mass, b.shape_type, b.activation_state],
                          outputs=[self.island_parent, self.loop], device=d)
            wp.launch(k.link_sleepers, dim=T,
                      inputs=[T, b.inv_mass, b.shape_type, b.activation_state, b.island],
                      outputs=[self.island_parent, self.loop], device=d)
            wp.launch(k.compress_islands, dim=T, inputs=[T], outputs=[self.island_parent], device=d)

        wp.capture_while(self.loop, hook_round)
        wp.launch(k.island_activity, dim=T,
                  inputs=[T, b.inv_mass, b.shape_type, b.activation_state, self.island_parent],
                  outputs=[self.island_awake], device=d)
        wp.launch(k.apply_island_sleep, dim=T,
                  inputs=[T, b.inv_mass, b.shape_type, self.island_parent, self.island_awake],
                  outputs=[b.activation_state, b.awake, b.sleep_timer, b.island, b.linear_velocity,
                           b.angular_velocity], device=d)
