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

from .constraint_graph import batch_capacity
from .kernels import contact_solver as k

MAX_POINTS = 4


class Buffer:
    """A declared device buffer of ContactBuffers: ``per`` says its length (``"one"``, ``"pair"``,
    ``"point"``, ``"batch"`` × ``rows``, ``"body"``)."""

    def __init__(self, per, dtype, unit, doc, rows=1):
        self.per, self.dtype, self.unit, self.doc, self.rows = per, dtype, unit, doc, rows
        self.name = None

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        return obj._arrays[self.name]

    def __set__(self, obj, value):
        obj._arrays[self.name] = value

    def length(self, pairs, bodies):
        return {"one": 1, "pair": pairs, "point": pairs * MAX_POINTS, "batch": batch_capacity(pairs) * self.rows,
                "body": bodies}[self.per]


class ContactBuffers:
    """The contact buffers of one world (see the module docstring for the lengths)."""

    # ---- counts (1,)
    pair_count = Buffer("one", int, "-", "pairs this step")
    pair_overflow = Buffer("one", int, "-", "pairs needed when over capacity (0: none)")
    history_stores = Buffer("one", int, "-", "steps that stored the pair history (a step with nothing "
                            "awake keeps last one's): a freed slot takes a new body only once this moved on, "
                            "so no stored pair names a reused slot")
    # ---- per pair (P,)
    pairs = Buffer("pair", wp.vec2i, "-", "body slots (a, b); a owns the pair (found it)")
    pair_margin = Buffer("pair", float, "m", "speculative distance: points closer than it are kept")
    manifold_point_count = Buffer("pair", int, "-", "0..4")
    manifold_normal = Buffer("pair", wp.vec3, "-", "unit, from a towards b")
    manifold_tangent = Buffer("pair", wp.vec3, "-", "first friction direction (second = n × t1)")
    manifold_friction = Buffer("pair", float, "-", "sqrt(μa·μb)")
    manifold_restitution = Buffer("pair", float, "-", "max(ea, eb)")
    manifold_soft = Buffer("pair", wp.vec3, "1/s, -, -", "(bias rate, mass scale, impulse scale)")
    manifold_inv_mass = Buffer("pair", wp.vec2, "1/kg", "of a and b this step (0 while asleep or static)")
    constraint_active = Buffer("pair", int, "-", "1: the pair has points and is solved (colored) this step")
    manifold_previous = Buffer("pair", int, "-", "slot of the same body pair last step (-1: new pair)")
    manifold_cached = Buffer("pair", int, "-", "1: last step's manifold reused (no narrowphase)")
    manifold_reference_position = Buffer("pair", wp.vec3, "m", "b's position in a's frame when the manifold "
                                         "was computed (the reuse tolerances are measured from it)")
    manifold_reference_rotation = Buffer("pair", wp.quat, "-", "b's rotation in a's frame, likewise")
    manifold_reference_gap = Buffer("pair", float, "m", "the gap an apart pair was proven to have")
    prev_pairs = Buffer("pair", wp.vec2i, "-", "last step's pairs (slot order of last step)")
    prev_point_count = Buffer("pair", int, "-", "last step's point counts")
    prev_normal_body = Buffer("pair", int, "-", "slot of the body whose frame holds prev_normal_local "
                                                "(a static b, else a)")
    prev_normal_local = Buffer("pair", wp.vec3, "-", "last step's normal in that body's frame")
    prev_reference_position = Buffer("pair", wp.vec3, "m", "last step's manifold_reference_position")
    prev_reference_rotation = Buffer("pair", wp.quat, "-", "last step's manifold_reference_rotation")
    prev_reference_gap = Buffer("pair", float, "m", "last step's manifold_reference_gap")
    # ---- per point (4P,)
    contact_point_a = Buffer("point", wp.vec3, "m", "world point on a's surface (narrowphase)")
    contact_point_b = Buffer("point", wp.vec3, "m", "world point on b's surface (narrowphase)")
    contact_separation = Buffer("point", float, "m", "at the step start; < 0 is penetration")
    contact_feature = Buffer("point", int, "-", "feature pair id, matches points across steps")
    contact_local_a = Buffer("point", wp.vec3, "m", "the point in a's body frame")
    contact_local_b = Buffer("point", wp.vec3, "m", "the point in b's body frame")
    contact_impulse = Buffer("point", wp.vec3, "N s", "per substep (normal, t1, t2): the warm start going "
                                                       "in, the step's accumulated impulses coming out")
    prev_feature = Buffer("point", int, "-", "last step's feature ids")
    prev_local_a = Buffer("point", wp.vec3, "m", "last step's points in a's frame")
    prev_local_b = Buffer("point", wp.vec3, "m", "last step's points in b's frame")
    prev_normal_impulse = Buffer("point", float, "N s", "last step's normal impulses (warm start)")
    prev_tangent_impulse = Buffer("point", wp.vec3, "N s", "last step's friction impulses along its "
                                                            "tangents, as a world vector (warm start)")
    # ---- solver rows, per batch (NB × rows,)
    batch_body_a = Buffer("batch", k.widei, "-", "body slots of a per lane (0 in empty lanes)")
    batch_body_b = Buffer("batch", k.widei, "-", "body slots of b per lane (0 in empty lanes)")
    batch_inv_mass_a = Buffer("batch", k.wide, "1/kg", "this step (0: static, asleep or empty lane)")
    batch_inv_mass_b = Buffer("batch", k.wide, "1/kg", "this step (0: static, asleep or empty lane)")
    batch_basis = Buffer("batch", k.wide3, "-", "unit normal, tangent 1, tangent 2 (rows 3·batch + i)", rows=3)
    batch_friction = Buffer("batch", k.wide, "-", "sqrt(μa·μb)")
    batch_restitution = Buffer("batch", k.wide, "-", "max(ea, eb)")
    batch_soft = Buffer("batch", k.wide3, "1/s, -, -", "(bias rate, mass scale, impulse scale)")
    batch_point_count = Buffer("batch", int, "-", "most points of any lane (missing points: zero rows)")
    batch_passes = Buffer("batch", int, "-", "passes over the batch: 1, or in the overflow color as many "
                                             "as its lanes' shared bodies need")
    batch_lane_pass = Buffer("batch", k.widei, "-", "the pass of each lane (-1: empty lane)")
    row_angular = Buffer("batch", k.wide3, "m, 1/(kg m)", "per point 12 rows: for d = n, t1, t2 (4·d + ...): "
                         "r_a × d, r_b × d, I_a⁻¹(r_a × d), I_b⁻¹(r_b × d): angular Jacobians and Δω per "
                         "unit impulse", rows=MAX_POINTS * int(k.ROWS_PER_POINT))
    row_mass = Buffer("batch", k.wide3, "kg", "effective masses (normal, tangent 1, tangent 2)", rows=MAX_POINTS)
    row_impulse = Buffer("batch", k.wide3, "N s", "per substep, accumulated (normal, t1, t2)", rows=MAX_POINTS)
    row_separation = Buffer("batch", k.wide, "m", "at the step start", rows=MAX_POINTS)
    row_max_impulse = Buffer("batch", k.wide, "N s", "largest normal increment (restitution gate)",
                             rows=MAX_POINTS)
    row_relative_velocity = Buffer("batch", k.wide, "m/s", "normal approach speed at the step start",
                                   rows=MAX_POINTS)
    # ---- per body (B,)
    free_linear_velocity = Buffer("body", wp.vec3, "m/s", "velocity after integration, before contacts: "
                                  "velocity − free − joint share = what the contacts did in the substep "
                                  "(the next substep's warm start)")
    free_angular_velocity = Buffer("body", wp.vec3, "rad/s", "likewise, angular")
    joint_delta_linear = Buffer("body", wp.vec3, "m/s", "what the joints added this substep (they "
                                "warm-start themselves, so it is kept out of the contacts')")
    joint_delta_angular = Buffer("body", wp.vec3, "rad/s", "likewise, angular")
    joint_warm_linear = Buffer("body", wp.vec3, "m/s", "the joints' warm start of the next substep, "
                                                       "stored by their relax pass")
    joint_warm_angular = Buffer("body", wp.vec3, "rad/s", "likewise, angular")
    prev_row_offset = Buffer("body", int, "-", "where a body's pairs of last step start in prev_pairs "
                                               "(pairs are grouped by owner)")
    prev_row_count = Buffer("body", int, "-", "how many pairs of last step the body owned")

    _RESIZED = ("pair", "point", "batch", "body")  # counts keep their values across a resize

    def __init__(self, device, capacity, body_capacity):
        self.device = device
        self._arrays = {}
        self.capacity = 0  # P
        for f in self.fields():
            if f.per == "one":
                setattr(self, f.name, wp.zeros(1, dtype=f.dtype, device=device))
        self.resize(capacity, body_capacity)

    @classmethod
    def fields(cls):
        return [v for v in vars(cls).values() if isinstance(v, Buffer)]

    def resize(self, capacity, body_capacity):
        """(Re)allocate; warm-start history is dropped (only happens between steps)."""
        for f in self.fields():
            if f.per in self._RESIZED:
                setattr(self, f.name, wp.zeros(f.length(capacity, body_capacity), dtype=f.dtype, device=self.device))
        self.capacity = capacity

    @classmethod
    def describe(cls):
        """The buffer table as text: name, length, dtype, unit, meaning."""
        length = {"one": "(1,)", "pair": "(P,)", "point": "(4P,)", "batch": "(NB,)", "body": "(B,)"}
        rows = []
        for f in cls.fields():
            n = length[f.per] if f.rows == 1 else f"({f.rows}·NB,)"
            dt = getattr(f.dtype, "__name__", str(f.dtype))
            rows.append(f"{f.name:28s} {n:9s} {dt:8s} {f.unit:12s} {f.doc}")
        return "\n".join(rows)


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
        return len(self.body_a)


def contacts_view(c, substeps):
    """``World.contacts()``: the points of the last step from the buffers ``c`` (host copies)."""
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
