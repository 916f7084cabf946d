"""``World(solver_substeps="auto")``: the substeps of each fixed step from the deepest stack.

A tower of 4 stands at 2 substeps, a tower of 20 needs 8 and one of 50 needs 32 (measured below).
With ``"auto"`` every step measures the deepest chain of contacts from a static body among the
awake bodies (kernels/substeps.py, inside the captured step) and the next step takes the substeps
that depth needs (``AUTO_TABLE``). One count serves the whole world: a world with one tall tower
among short ones steps everything at the tower's count. Each count has its own captured step graph
(kept until a setting or buffer changes), so changing the count costs a capture once.

Buffers (B = body capacity):

============  =====  =====  =============================================================
buffer        shape  dtype  meaning
============  =====  =====  =============================================================
depth         (B,)   int32  contacts between the body and a static body (UNSUPPORTED: none);
                            scratch, made afresh each step
stack_depth   (1,)   int32  the deepest awake body's depth this step (-1: not measured yet); the
                            one value carried to the next step (a snapshot holds it)
rounds        (1,)   int32  relaxation rounds this step
changed       (1,)   int32  1 while a round lowered some depth
============  =====  =====  =============================================================
"""

from __future__ import annotations

import numpy as np
import warp as wp

from . import validation as _v
from .errors import InvalidArgumentError
from .kernels import step as step_kernels
from .kernels import substeps as k
from .launch import grid_threads

AUTO = "auto"
# (deepest stack, substeps). Towers of n unit boxes, the most drift over 20 s at 60 Hz (measured
# 2026-12-17/18): 4 at 2: 0.25 cm; 8 at 4: 0.34; 10 at 4: 0.51 (12 at 4: 0.91); 20 at 8: 1.32; 30 at
# 16: 0.90 (at 12: 2.32); 40 at 24: 0.99 (16: 2.59); 50 at 32: 1.01 (24: 2.17). A jumbled pile creeps
# more than a tower as deep: the 1000-box pile (8 deep) moves its boxes 0.10-0.19 cm (median; the
# most 2-12 cm) in 10 s once settled at 4 substeps, 0.02-0.03 (3 cm) at 8, seeds 0-2; PhysX PGS 4/1
# moves them 1.5-2.1 cm (19-71 cm). 4 substeps hold it (bench/solver.py --auto --pile-seed k).
AUTO_TABLE = ((4, 2), (10, 4), (20, 8), (30, 16), (40, 24))
AUTO_MAX = 32  # deeper stacks: not guaranteed to stand
AUTO_FIRST = 8  # before anything was measured
MAX_DEPTH_ROUNDS = 64  # relaxation rounds a step at most (rounds propagate several levels each)


def setting(value):
    """``World(solver_substeps=...)``: an int >= 1, or ``"auto"``."""
    if isinstance(value, str) and value == AUTO:
        return AUTO
    if isinstance(value, str):
        raise InvalidArgumentError(f'solver_substeps must be an integer >= 1 or "auto", got {value!r}')
    return _v.integer(value, "solver_substeps", lo=1)


def substeps_for_depth(depth: int) -> int:
    """The substeps a stack of ``depth`` contacts needs (AUTO_TABLE); AUTO_FIRST when not measured."""
    if depth < 0:
        return AUTO_FIRST
    for deepest, substeps in AUTO_TABLE:
        if depth <= deepest:
            return substeps
    return AUTO_MAX


class SubstepControl:
    """The stack-depth measurement of an ``"auto"`` world and the count it chooses."""

    def __init__(self, device, body_capacity):
        self.device = device
        self.capacity = 0
        self.stack_depth = wp.full(1, -1, dtype=int, device=device)
        self.rounds = wp.zeros(1, dtype=int, device=device)
        self.changed = wp.zeros(1, dtype=int, device=device)
        self.resize(body_capacity)

    def resize(self, body_capacity):
        if body_capacity != self.capacity:  # scratch: nothing to copy
            self.depth = wp.full(body_capacity, k.UNSUPPORTED, dtype=int, device=self.device)
            self.capacity = body_capacity

    def measure(self, bodies, contacts) -> None:
        """Launched inside the step, after its contacts: every awake body's support depth, then
        the deepest into ``stack_depth``."""
        d = self.device
        self.resize(bodies.capacity)
        threads = grid_threads(d, bodies.capacity)
        pair_threads = grid_threads(d, contacts.capacity)
        wp.launch(k.reset_support_depth, dim=threads, inputs=[threads, bodies.capacity], outputs=[self.depth],
                  device=d)
        wp.launch(k.start_depth_rounds, dim=1, outputs=[self.rounds, self.changed, self.stack_depth], device=d)

        def one_round():
            wp.launch(step_kernels.set_flag, dim=1, inputs=[0], outputs=[self.changed], device=d)
            wp.launch(k.relax_support_depth, dim=pair_threads,
                      inputs=[pair_threads, contacts.pair_count, contacts.pairs, contacts.manifold_point_count,
                              bodies.inv_mass], outputs=[self.depth, self.changed], device=d)
            wp.launch(k.end_depth_round, dim=1, inputs=[MAX_DEPTH_ROUNDS], outputs=[self.rounds, self.changed],
                      device=d)

        wp.capture_while(self.changed, one_round)
        wp.launch(k.deepest_support, dim=threads,
                  inputs=[threads, bodies.capacity, bodies.inv_mass, self.depth], outputs=[self.stack_depth], device=d)

    def deepest(self, host_view) -> int:
        """The last step's deepest stack (-1 before the first measurement); ``host_view``: the
        pipeline's cached view of a device scalar."""
        return int(host_view(self.stack_depth)[0])

    def support_depths(self) -> np.ndarray:
        """Every slot's support depth after the last measured step (UNSUPPORTED where none)."""
        return self.depth.numpy().copy()
