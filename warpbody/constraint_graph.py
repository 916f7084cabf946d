"""Host side of constraint graph coloring (kernels/constraint_graph.py).

Buffers (C = constraint capacity, B = body capacity):

================  =======  =====  ==============================================================
buffer            shape    dtype  meaning
================  =======  =====  ==============================================================
constraint_color  (C,)     int32  0..31, 32 = overflow (solved by one thread), 1<<30 = inactive
body_claim        (B,)     int64  highest bid on the body in this pass
body_colors       (B,)     int32  bit k set: a constraint of color k moves the body
color_count       (33,)    int32  constraints per color
color_start       (33,)    int32  first index of each color in color_order
color_order       (C,)     int32  constraint ids grouped by color (counting sort)
size_count        (160,)   int32  constraints per (color, size) bin, 5 sizes a color, largest first
size_start        (160,)   int32  first index of each size bin within its color
size_cursor       (160,)   int32  scatter cursor per size bin
graph_state       (5,)     int32  round (= color), uncolored count, colors used, bid pass,
                                  active constraints
prev_color        (C,)     int32  last step's color of each pair slot (kept by the same pair)
batch_start       (34,)    int32  first batch of each color; [33] = batches in all
batch_constraint  (L·NB,)  int32 constraint of each lane of each batch, -1 = empty lane
                                  (L = BATCH_LANES = 16, NB = C/L + 33: a color's last batch
                                  may be part full)
overflow_flag     (C,)     int32  1 for a constraint of the overflow color (a step that has one)
overflow_rank     (C,)     int32  its exclusive scan: each overflow constraint's place in its color
cursor            (1,)     int32  the color a pass is solving
overflow_cursor   (1,)     int32  constant OVERFLOW_COLOR: the cursor of the one-thread launch
================  =======  =====  ==============================================================

Colors are walked with ``wp.capture_while`` so a step launches only the colors it uses, each launch
a grid-stride loop of ``stride`` threads (all of them on CUDA; fewer on the CPU, where a thread
that has nothing to do still costs a little).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import warp as wp

from .errors import WarpbodyError
from .kernels import constraint_graph as k
from .launch import grid_threads

if TYPE_CHECKING:
    from .bodies import BodyStorage


def batch_capacity(constraint_capacity):
    """Batches that C constraints can need: C/BATCH_LANES full ones plus a part-full last one per
    color."""
    return constraint_capacity // k.BATCH_LANES + k.OVERFLOW_COLOR + 1


class ConstraintGraph:
    def __init__(self, device, capacity, body_capacity, num_worlds=1):
        d = self.device = device
        # at most this many constraints: one serial color, no coloring. Many worlds are always
        # colored, so that no world's solve order depends on the others' (tests/test_worlds.py)
        self.serial_limit = k.SERIAL_LIMIT if num_worlds == 1 else 0
        self.num_worlds = num_worlds
        self.color_count = wp.zeros(k.OVERFLOW_COLOR + 1, dtype=int, device=d)
        self.color_start = wp.zeros(k.OVERFLOW_COLOR + 1, dtype=int, device=d)
        self.graph_state = wp.zeros(5, dtype=int, device=d)
        self.cursor = wp.zeros(1, dtype=int, device=d)
        self.overflow_cursor = wp.full(1, k.OVERFLOW_COLOR, dtype=int, device=d)
        self.size_count = wp.zeros(k.OVERFLOW_COLOR * k.SIZE_BINS, dtype=int, device=d)
        self.size_start = wp.zeros(k.OVERFLOW_COLOR * k.SIZE_BINS, dtype=int, device=d)
        self.size_cursor = wp.zeros(k.OVERFLOW_COLOR * k.SIZE_BINS, dtype=int, device=d)
        self.loop = wp.zeros(1, dtype=int, device=d)
        self.resize(capacity, body_capacity)

    def resize(self, capacity, body_capacity):
        d = self.device
        self.capacity = capacity
        self.constraint_color = wp.zeros(capacity, dtype=int, device=d)
        old = getattr(self, "prev_color", None)
        self.prev_color = wp.full(capacity, k.NO_COLOR, dtype=int, device=d)
        if old is not None and min(old.shape[0], capacity):  # last step's colors, by pair slot: kept
            wp.copy(self.prev_color, old, count=min(old.shape[0], capacity))
        self.color_order = wp.zeros(capacity, dtype=int, device=d)
        self.overflow_flag = wp.zeros(capacity, dtype=int, device=d)
        self.overflow_rank = wp.zeros(capacity, dtype=int, device=d)
        if capacity > k.MAX_CONSTRAINTS:
            raise WarpbodyError(f"more than {k.MAX_CONSTRAINTS} constraints are not supported")
        # each color's constraints in batches of BATCH_LANES (the contact solver's lanes)
        self.batch_capacity = batch_capacity(capacity)
        self.batch_start = wp.zeros(k.OVERFLOW_COLOR + 2, dtype=int, device=d)
        self.batch_constraint = wp.full(self.batch_capacity * k.BATCH_LANES, -1, dtype=int, device=d)
        self.body_claim = wp.zeros(body_capacity, dtype=wp.int64, device=d)
        self.body_colors = wp.zeros(body_capacity, dtype=int, device=d)
        self.stride = grid_threads(d, capacity)  # threads of a pass over one color's constraints
        self.batch_stride = grid_threads(d, self.batch_capacity)  # ... over one color's batches

    # -- state, for save_state / restore_state (warpbody/snapshot.py) ---------------------------
    STATE = ("constraint_color", "prev_color", "color_order", "batch_start", "batch_constraint", "body_claim",
             "body_colors", "color_count", "color_start", "graph_state", "cursor",
             "overflow_cursor", "loop", "size_count", "size_start", "size_cursor")

    def state_arrays(self):
        """Every buffer (prev_color, the kept colors, is the state; the rest is rebuilt each step
        and small)."""
        return {name: getattr(self, name) for name in self.STATE}

    def state_host(self):
        """The capacities."""
        return {"capacity": self.capacity, "body_capacity": int(self.body_claim.shape[0])}

    def load_state_host(self, host):
        """Reallocate at the snapshot's capacities when they differ (True then)."""
        cap, bodies = int(host["capacity"]), int(host["body_capacity"])
        if cap == self.capacity and bodies == self.body_claim.shape[0]:
            return False
        self.resize(cap, bodies)
        return True

    def color(self, bodies: BodyStorage, constraint_count: wp.array, constraint_bodies: wp.array,
              constraint_active: wp.array, constraint_previous: wp.array, constraint_size: wp.array) -> None:
        """``constraint_previous``: each constraint's slot last step (-1: new), whose color it keeps.
        ``constraint_size``: its rows (a manifold's points), by which a color's batches are filled."""
        d, C = self.device, self.capacity
        threads = grid_threads(d, C)
        wp.launch(k.clear_graph_state, dim=5, outputs=[self.graph_state], device=d)
        wp.launch(k.reset_color_bins, dim=(k.OVERFLOW_COLOR + 1) * k.SIZE_BINS,
                  outputs=[self.color_count, self.size_count], device=d)
        wp.launch(k.reset_coloring, dim=threads,
                  inputs=[threads, constraint_count, constraint_bodies, constraint_active],
                  outputs=[self.constraint_color, self.body_colors, self.graph_state], device=d)
        wp.launch(k.keep_previous_colors, dim=threads,
                  inputs=[threads, self.serial_limit, constraint_count, constraint_bodies, constraint_previous,
                          self.prev_color, bodies.inv_mass],
                  outputs=[self.constraint_color, self.body_colors, self.color_count, self.graph_state], device=d)
        body_threads = grid_threads(d, self.body_claim.shape[0])
        wp.launch(k.start_rounds, dim=1, inputs=[self.serial_limit], outputs=[self.graph_state, self.loop], device=d)

        def one_round():
            wp.launch(k.reset_claims, dim=body_threads, inputs=[body_threads, self.graph_state],
                      outputs=[self.body_claim], device=d)
            for _ in range(k.BID_PASSES):
                wp.launch(k.bid_for_bodies, dim=threads,
                          inputs=[threads, constraint_count, constraint_bodies, self.constraint_color,
                                  self.graph_state, bodies.num_worlds, bodies.inv_mass, self.body_colors,
                                  bodies.world, bodies.world_rank],
                          outputs=[self.body_claim], device=d)
                wp.launch(k.take_colors, dim=threads,
                          inputs=[threads, constraint_count, constraint_bodies, bodies.num_worlds,
                                  bodies.inv_mass, self.body_claim, bodies.world, bodies.world_rank],
                          outputs=[self.body_colors, self.constraint_color, self.color_count,
                                   self.graph_state], device=d)
                wp.launch(k.next_bid_pass, dim=1, outputs=[self.graph_state], device=d)
            wp.launch(k.next_round, dim=1, outputs=[self.graph_state, self.loop], device=d)

        wp.capture_while(self.loop, one_round)
        wp.launch(k.assign_overflow, dim=threads, inputs=[threads, constraint_count],
                  outputs=[self.constraint_color, self.color_count], device=d)
        wp.launch(k.count_sizes, dim=threads,
                  inputs=[threads, constraint_count, self.constraint_color, constraint_size],
                  outputs=[self.size_count], device=d)
        wp.launch(k.color_ranges, dim=1, inputs=[self.color_count, self.size_count],
                  outputs=[self.color_start, self.batch_start, self.batch_constraint, self.size_start,
                           self.size_cursor], device=d)
        wp.launch(k.scatter_by_color, dim=threads,
                  inputs=[threads, constraint_count, self.constraint_color, constraint_size, self.color_start,
                          self.batch_start, self.size_start],
                  outputs=[self.size_cursor, self.color_order, self.batch_constraint, self.prev_color],
                  device=d)
        # (the overflow color's count as the condition: a view of its element of color_count)
        wp.capture_if(self.color_count[k.OVERFLOW_COLOR:], on_true=lambda: self.order_overflow(constraint_count))
        if self.num_worlds > 1:  # (packing fills batches first come, first served: across worlds)
            return
        wp.launch(k.pack_overflow, dim=1,
                  inputs=[self.color_start, self.color_count, self.batch_start, self.color_order, constraint_bodies,
                          bodies.inv_mass],
                  outputs=[self.batch_constraint], device=d)

    def order_overflow(self, constraint_count: wp.array) -> None:
        """The overflow color's constraints placed in constraint order (in a step that has some: a
        scan over every slot). Their serial passes depend on the order, which an atomic cursor
        would give only on the CPU (on CUDA it varies from run to run)."""
        d = self.device
        threads = grid_threads(d, self.capacity)
        wp.launch(k.mark_overflow, dim=threads, inputs=[threads, constraint_count, self.constraint_color],
                  outputs=[self.overflow_flag], device=d)
        wp.utils.array_scan(self.overflow_flag, self.overflow_rank, inclusive=False)
        wp.launch(k.place_overflow, dim=threads,
                  inputs=[threads, constraint_count, self.constraint_color, self.overflow_rank, self.color_start,
                          self.batch_start],
                  outputs=[self.color_order, self.batch_constraint], device=d)

    def for_each_color(self, launch: Callable[[int, int, wp.array], None], batches: bool = False) -> None:
        """Run ``launch(stride, dim, cursor)`` once per used color, in order, then for the overflow
        color (one thread: it needs no coloring). ``batches``: the kernel walks a color's batches
        (as many threads as batches can be), not its constraints."""
        d = self.device
        stride = self.batch_stride if batches else self.stride
        wp.launch(k.begin_color_pass, dim=1, inputs=[self.graph_state], outputs=[self.cursor, self.loop],
                  device=d)

        def one_color():
            launch(stride, stride, self.cursor)
            wp.launch(k.next_color, dim=1, inputs=[self.graph_state], outputs=[self.cursor, self.loop],
                      device=d)

        wp.capture_while(self.loop, one_color)
        launch(1, 1, self.overflow_cursor)
