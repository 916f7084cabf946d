"""The contact buffers: every contact a step finds lives here, from its pair (broadphase) through
its manifold (narrowphase) and its solver rows (contact_solver) to what the next step warm-starts
from (the prev_* history); ``World.contacts()`` reads them through ``contacts_view``.

Each buffer is declared once below, with its length, dtype, unit and meaning; ``describe()``
prints the table. Lengths: P = pair capacity; point slots are 4 per pair (slot = 4·p + k); NB =
constraint_graph.batch_capacity(P) batches of LANES = 16 manifolds of one color, lane by lane (a
"wide" scalar is a vector of LANES floats, a wide vector a 3 × LANES matrix wide3 whose columns are
the lanes, widei LANES ints; point rows are 4·batch + k); B = body capacity.
"""

from dataclasses import dataclass

import numpy as np
import warp as wp

from .buffers import Buffer, describe, fields
from .constraint_graph import batch_capacity
from .kernels import contact_solver as k

MAX_POINTS = 4


class ContactBuffers:
    """The contact buffers of one world (see the module docstring for the lengths)."""

    # ---- counts (1,)
    pair_count = Buffer(int, "-", "pairs this step", per="one")
    pair_overflow = Buffer(int, "-", "pairs needed when over capacity (0: none)", per="one")
    history_stores = Buffer(int, "-", "steps that stored the pair history (a step with nothing "
                            "awake keeps last one's): a freed slot takes a new body once this moved on, or "
                            "after a step if the stored pairs do not name it, so no stored pair names a reused "
                            "slot", per="one")
    # ---- per pair (P,)
    pairs = Buffer(wp.vec2i, "-", "body slots (a, b); a owns the pair (found it)", per="pair")
    pair_children = Buffer(wp.vec2i, "-", "the children of a and b the pair is between (0 but in a "
                           "compound; a body pair has one pair per pair of children)", per="pair")
    pair_margin = Buffer(float, "m", "speculative distance: points closer than it are kept", per="pair")
    manifold_point_count = Buffer(int, "-", "0..4", per="pair")
    manifold_normal = Buffer(wp.vec3, "-", "unit, from a towards b", per="pair")
    manifold_tangent = Buffer(wp.vec3, "-", "first friction direction (second = n × t1)", per="pair")
    manifold_friction = Buffer(float, "-", "sqrt(μa·μb)", per="pair")
    manifold_restitution = Buffer(float, "-", "max(ea, eb)", per="pair")
    manifold_soft = Buffer(wp.vec3, "1/s, -, -", "(bias rate, mass scale, impulse scale)", per="pair")
    manifold_inv_mass = Buffer(wp.vec2, "1/kg", "of a and b this step (0 while asleep or static)", per="pair")
    constraint_active = Buffer(int, "-", "1: the pair has points and is solved (colored) this step", per="pair")
    manifold_previous = Buffer(int, "-", "slot of the same body pair last step (-1: new pair)", per="pair")
    manifold_cached = Buffer(int, "-", "1: last step's manifold reused (no narrowphase)", per="pair")
    manifold_reference_position = Buffer(wp.vec3, "m", "the origin of b's child (pair_children) in a's frame "
                                         "when the manifold was computed (the reuse tolerances are measured "
                                         "from it)", per="pair")
    manifold_reference_rotation = Buffer(wp.quat, "-", "b's rotation in a's frame, likewise", per="pair")
    manifold_reference_gap = Buffer(float, "m", "the gap an apart pair was proven to have", per="pair")
    prev_pairs = Buffer(wp.vec2i, "-", "last step's pairs (slot order of last step)", per="pair")
    prev_pair_children = Buffer(wp.vec2i, "-", "last step's pair_children", per="pair")
    prev_point_count = Buffer(int, "-", "last step's point counts", per="pair")
    prev_normal_body = Buffer(int, "-", "slot of the body whose frame holds prev_normal_local "
                                                "(a static b, else a)", per="pair")
    prev_normal_local = Buffer(wp.vec3, "-", "last step's normal in that body's frame", per="pair")
    prev_reference_position = Buffer(wp.vec3, "m", "last step's manifold_reference_position", per="pair")
    prev_reference_rotation = Buffer(wp.quat, "-", "last step's manifold_reference_rotation", per="pair")
    prev_reference_gap = Buffer(float, "m", "last step's manifold_reference_gap", per="pair")
    # ---- per point (4P,)
    contact_point_a = Buffer(wp.vec3, "m", "world point on a's surface (narrowphase)", per="point")
    contact_point_b = Buffer(wp.vec3, "m", "world point on b's surface (narrowphase)", per="point")
    contact_separation = Buffer(float, "m", "at the step start; < 0 is penetration", per="point")
    contact_feature = Buffer(int, "-", "feature pair id, matches points across steps", per="point")
    contact_local_a = Buffer(wp.vec3, "m", "the point in a's body frame", per="point")
    contact_local_b = Buffer(wp.vec3, "m", "the point in b's body frame", per="point")
    contact_impulse = Buffer(wp.vec3, "N s", "per substep (normal, t1, t2): the warm start going "
                                                       "in, the step's accumulated impulses coming out", per="point")
    prev_feature = Buffer(int, "-", "last step's feature ids", per="point")
    prev_local_a = Buffer(wp.vec3, "m", "last step's points in a's frame", per="point")
    prev_local_b = Buffer(wp.vec3, "m", "last step's points in b's frame", per="point")
    prev_normal_impulse = Buffer(float, "N s", "last step's normal impulses (warm start)", per="point")
    prev_tangent_impulse = Buffer(wp.vec3, "N s", "last step's friction impulses along its "
                                                            "tangents, as a world vector (warm start)", per="point")
    # ---- solver rows, per batch (NB × rows,)
    batch_body_a = Buffer(k.widei, "-", "body slots of a per lane (0 in empty lanes)", per="batch")
    batch_body_b = Buffer(k.widei, "-", "body slots of b per lane (0 in empty lanes)", per="batch")
    batch_inv_mass_a = Buffer(k.wide, "1/kg", "this step (0: static, asleep or empty lane)", per="batch")
    batch_inv_mass_b = Buffer(k.wide, "1/kg", "this step (0: static, asleep or empty lane)", per="batch")
    batch_basis = Buffer(k.wide3, "-", "unit normal, tangent 1, tangent 2 (rows 3·batch + i)", per="batch", rows=3)
    batch_friction = Buffer(k.wide, "-", "sqrt(μa·μb)", per="batch")
    batch_restitution = Buffer(k.wide, "-", "max(ea, eb)", per="batch")
    batch_soft = Buffer(k.wide3, "1/s, -, -", "(bias rate, mass scale, impulse scale)", per="batch")
    batch_inertia = Buffer(k.wide3, "1/(kg m²)", "scratch of build_contact_batches: the rows of I_a⁻¹, then of "
                           "I_b⁻¹, in world axes (rows 6·batch + i)", per="batch", rows=6)
    batch_point_count = Buffer(int, "-", "most points of any lane (missing points: zero rows)", per="batch")
    batch_passes = Buffer(int, "-", "passes over the batch: 1, or in the overflow color as many "
                                             "as its lanes' shared bodies need", per="batch")
    batch_lane_pass = Buffer(k.widei, "-", "the pass of each lane (-1: empty lane)", per="batch")
    row_angular = Buffer(k.wide3, "m, 1/(kg m)", "per point 12 rows: for d = n, t1, t2 (4·d + ...): "
                         "r_a × d, r_b × d, I_a⁻¹(r_a × d), I_b⁻¹(r_b × d): angular Jacobians and Δω per "
                         "unit impulse", per="batch", rows=MAX_POINTS * int(k.ROWS_PER_POINT))
    row_mass = Buffer(k.wide3, "kg", "effective masses (normal, tangent 1, tangent 2)", per="batch", rows=MAX_POINTS)
    row_impulse = Buffer(k.wide3, "N s", "per substep, accumulated (normal, t1, t2)", per="batch", rows=MAX_POINTS)
    row_separation = Buffer(k.wide, "m", "at the step start", per="batch", rows=MAX_POINTS)
    row_max_impulse = Buffer(k.wide, "N s", "largest normal increment (restitution gate)",
                             rows=MAX_POINTS, per="batch")
    row_relative_velocity = Buffer(k.wide, "m/s", "normal approach speed at the step start",
                                   rows=MAX_POINTS, per="batch")
    # ---- per body (B,)
    free_linear_velocity = Buffer(wp.vec3, "m/s", "velocity after integration, before contacts: "
                                  "velocity − free − joint share = what the contacts did in the substep "
                                  "(the next substep's warm start)", per="body")
    free_angular_velocity = Buffer(wp.vec3, "rad/s", "likewise, angular", per="body")
    joint_delta_linear = Buffer(wp.vec3, "m/s", "what the joints added this substep (they "
                                "warm-start themselves, so it is kept out of the contacts')", per="body")
    joint_delta_angular = Buffer(wp.vec3, "rad/s", "likewise, angular", per="body")
    joint_warm_linear = Buffer(wp.vec3, "m/s", "the joints' warm start of the next substep, "
                                                       "stored by their relax pass", per="body")
    joint_warm_angular = Buffer(wp.vec3, "rad/s", "likewise, angular", per="body")
    prev_row_offset = Buffer(int, "-", "where a body's pairs of last step start in prev_pairs "
                                               "(pairs are grouped by owner)", per="body")
    prev_row_count = Buffer(int, "-", "how many pairs of last step the body owned", per="body")

    _RESIZED = ("pair", "point", "batch", "body")  # counts keep their values across a resize

    def __init__(self, device, capacity, body_capacity):
        self.device = device
        self.arrays = {}  # name → wp.array, for the Buffers declared above
        self.capacity = 0  # P
        for f in fields(ContactBuffers):
            if f.per == "one":
                self.arrays[f.name] = wp.zeros(1, dtype=f.dtype, device=device)
        self.resize(capacity, body_capacity)

    def _length(self, f, pairs, bodies):
        n = {"one": 1, "pair": pairs, "point": pairs * MAX_POINTS, "batch": batch_capacity(pairs),
             "body": bodies}[f.per]
        return n * f.rows

    def resize(self, capacity, body_capacity):
        """(Re)allocate between steps, keeping the leading entries of every per-pair, per-point and
        per-body buffer (pairs keep their slots, bodies theirs): the history the next step matches
        its pairs against survives. Dropped, a step that overflowed the pair buffer ran again without
        warm start, reused manifolds or kept colors, and in a World of several worlds one world's
        many new pairs changed the other worlds' steps. The solver rows (per batch) are rebuilt
        before each step reads them: not copied."""
        for f in fields(ContactBuffers):
            if f.per in self._RESIZED:
                new = wp.zeros(self._length(f, capacity, body_capacity), dtype=f.dtype, device=self.device)
                old = self.arrays.get(f.name)
                keep = 0 if old is None or f.per == "batch" else min(old.shape[0], new.shape[0])
                if keep:
                    wp.copy(new, old, count=keep)
                self.arrays[f.name] = new
        self.capacity = capacity

    @classmethod
    def describe(cls):
        """The buffer table as text: name, length, dtype, unit, meaning."""
        return describe(cls, {"one": "1", "pair": "P", "point": "4P", "batch": "NB", "body": "B"})

    def history_rows(self):
        """Rows of the stored pair history (a host read-back): the next step matches its pairs
        against prev_pairs[:n], through each owner's prev_row_offset / prev_row_count (the end of the
        last row: forget_history_of may have emptied rows before it)."""
        count = self.prev_row_count.numpy()
        return min(int(np.max(self.prev_row_offset.numpy() + count)) if len(count) else 0, self.capacity)

    def forget_history(self):
        """Drop the pair history (after a rolled-back step): the next step's pairs are all new, with
        no warm start, no reused manifold and no kept color."""
        self.prev_row_count.zero_()

    def forget_history_of(self, slots):
        """``forget_history`` for the pairs bodies ``slots`` own (between steps; a reset world's: its
        pairs are owned by its own bodies, a shared static body owns none)."""
        h = self.prev_row_count.numpy()
        h[np.asarray(slots, np.int32)] = 0
        self.prev_row_count.assign(h)

    def history_slots(self):
        """The body slots the stored pair history names (a host read-back, between steps)."""
        return np.unique(self.prev_pairs.numpy()[: self.history_rows()])

    # -- state, for save_state / restore_state (warpbody/snapshot.py) ---------------------------
    def state_arrays(self):
        """The buffers that carry state into the next step, each with how many leading entries do
        (None: all): every one but the solver rows (per batch: rebuilt from the manifolds before
        each step reads them), the per-pair and per-point ones up to the last step's pairs and the
        stored history (no kernel reads past them)."""
        n = min(max(int(self.pair_count.numpy()[0]), self.history_rows()), self.capacity)
        live = {"pair": n, "point": n * MAX_POINTS}
        return {f.name: (self.arrays[f.name], live.get(f.per)) for f in fields(ContactBuffers) if f.per != "batch"}

    def state_host(self):
        """The capacities."""
        return {"capacity": self.capacity, "body_capacity": int(self.arrays["prev_row_offset"].shape[0])}

    def load_state_host(self, host):
        """Reallocate at the snapshot's capacities when they differ (True then)."""
        cap, bodies = int(host["capacity"]), int(host["body_capacity"])
        if cap == self.capacity and bodies == self.arrays["prev_row_offset"].shape[0]:
            return False
        self.resize(cap, bodies)
        return True


@dataclass
class Contacts:
    """The contact points of the last fixed step, one row per point (``World.contacts()``)."""

    body_a: np.ndarray  # (n,) int32 slots
    body_b: np.ndarray  # (n,) int32 slots
    position: np.ndarray  # (n, 3) m, midpoint of the two surface points
    normal: np.ndarray  # (n, 3) unit, from a to b
    separation: np.ndarray  # (n,) m, negative: penetration
    normal_impulse: np.ndarray  # (n,) N s over the fixed step

    def __len__(self):
        """The number of contact points."""
        return len(self.body_a)


def contacts_view(c, substeps):
    """``World.contacts()``: the points of the last step from the buffers ``c`` (host copies), as
    numpy arrays with one row per point. ``body_a``/``body_b`` are slots (``world.handle(slot)``
    gives the handle), ``position`` the midpoint of the two surface points [m], ``normal`` unit
    from a to b, ``separation`` [m] (negative: penetration), ``normal_impulse`` [N s] the normal
    impulse over the fixed step."""
    n = int(c.pair_count.numpy()[0])
    counts = c.manifold_point_count.numpy()[:n]
    pairs = c.pairs.numpy()[:n]
    k_ = np.arange(MAX_POINTS)[None, :]
    mask = k_ < counts[:, None]
    pair_of, point_of = np.nonzero(mask)
    slots = (pair_of * MAX_POINTS + point_of).astype(np.int64)
    pa = c.contact_point_a.numpy()[slots].astype(np.float64)
    pb = c.contact_point_b.numpy()[slots].astype(np.float64)
    imp = c.contact_impulse.numpy()[slots].astype(np.float64)
    normal = c.manifold_normal.numpy()[pair_of].astype(np.float64)
    return Contacts(
        body_a=pairs[pair_of, 0].astype(np.int32), body_b=pairs[pair_of, 1].astype(np.int32),
        position=0.5 * (pa + pb), normal=normal,
        separation=np.einsum("ij,ij->i", pb - pa, normal),
        normal_impulse=imp[:, 0] * substeps,
    )
