"""Host side of ray tests (kernels/raycast.py): the query tree, batch ray casts, results.

The world owns one ``RayCaster``. Ray queries never see a stale world: before each query the caster
compares the world's pose and topology counters (bumped by create/destroy, position/rotation writes
and every step) with those its structures were built at, and brings them up to date: tight AABBs of
the bounded bodies (one kernel), then for closest hits a uniform grid (count → scan → fill kernels;
cell size and box from the median body size, the 1st/99th percentile of the boxes and the
interquartile fences of their centres, with at most GRID_CELLS_PER_BODY cells per body and
GRID_MAX_CELLS in all) plus a small tree of the bodies the grid leaves out (huge or far ones), and
for all hits a tree over every bounded body (refitted when bodies moved, rebuilt when they came or
went or after REBUILD_INTERVAL refits). The first BRUTE_RAYS closest-hit rays after the bodies
moved use none of it: every body's bounding sphere is tested from its pose (ray_cast_brute, one
pass over the bodies, where refreshing the boxes and refitting are two). Later queries of at most
SMALL_QUERY rays while the grid is stale go through the all-hits tree: a refit where the grid would
be rebuilt (ms). A single ray replays a small captured graph on buffers kept for it. The
broadphase tree is not reused: its boxes are swept and padded for the step that computed them, and
stale once that step has moved the bodies. Rays test the simulated pose (``body.position``), not
the interpolated one.

Buffers (B = body capacity, T = bounded live bodies, C = grid cells, n = rays of the call,
K = hit cap per ray of an all-hits call):

=============  ======  =====  ==================================================================
buffer         shape   dtype  meaning
=============  ======  =====  ==================================================================
tree_slots     (T,)    int32  slot of leaf k: the live bodies other than planes (planes are
                              unbounded: the kernels test them one by one)
aabb_lower     (T,)    vec3   m, tight world AABB of leaf k, padded by AABB_PAD
aabb_upper     (T,)    vec3   m
in_grid        (T,)    int32  1 when leaf k is in the grid, else it is in the small tree
big_slots      (T',)   int32  slots of the small tree's leaves (bodies outside the grid)
big_lower      (T',)   vec3   m, their AABBs (tested one by one when T' <= BIG_LINEAR)
big_upper      (T',)   vec3   m
cell_count     (C,)    int32  grid bodies overlapping cell c (cells x-major, then y, then z)
cell_start     (C,)    int32  exclusive scan of cell_count: where cell c's slots start
cell_items     (Σ,)    int32  leaves per cell (a body is listed in every cell its box overlaps)
excluded       (B,)    int32  1 for the bodies the current call excludes (reset after the call)
hit_body       (n,)    int32  closest: slot hit, -1 none; all-hits: (n·K,), row i = ray i
hit_fraction   (n,)    f32    of ray_to - ray_from (1 when nothing is hit, as Bullet)
hit_point      (n,)    vec3   m, world hit point (ray_to when nothing is hit)
hit_normal     (n,)    vec3   unit outward surface normal at the hit, world frame (0 for none)
hit_count      (n,)    int32  all-hits: hits stored in row i (≤ K)
hit_overflow   (n,)    int32  all-hits: hits of ray i that did not fit in its row
=============  ======  =====  ==================================================================

Ray buffers are allocated per call at the call's size: there is no cap on the number of rays. A
segment may be at most MAX_RAY_LENGTH (1e18 m) long: a longer one is an InvalidArgumentError.
"""

from dataclasses import dataclass

import numpy as np
import warp as wp

from . import validation as _v
from .bodies import ALL_FILTER, DEFAULT_FILTER, filter_bits
from .errors import InvalidArgumentError
from .handles import Body, resolve
from .launch import grid_threads
from .shapes import PLANE
from .kernels import raycast as k
from .kernels.hulls import HullArrays

REBUILD_INTERVAL = 30  # refits between rebuilds: a refitted tree's boxes grow as bodies scatter
TREE_CONSTRUCTOR = "sah"  # on the CPU: the best rays/s on the islands scene (bench/rays.py)
# closest-hit grid: cell = GRID_CELL_SCALE × the median leaf box size, at most GRID_CELLS_PER_BODY
# cells per leaf; a leaf spanning more than GRID_MAX_SPAN cells, or lying beyond GRID_OUTLIER_CELLS
# cells past the 1st/99th percentile of the boxes, stays in the tree instead
GRID_MIN_BODIES = 64
GRID_CELL_SCALE = 1.5
GRID_CELLS_PER_BODY = 16
GRID_MAX_CELLS = 1 << 22  # whatever the bodies: int32 cell indices, 3 × 16 MB of cell counters at most
GRID_MAX_SPAN = 27
GRID_OUTLIER_CELLS = 8.0
# the grid box also stays within GRID_FENCE interquartile ranges of the box centres' quartiles
# (Tukey's far-out fences): a few far-flung bodies move the 1st/99th percentiles, not the quartiles
GRID_FENCE = 3.0
# [m] the longest segment a ray query takes: the kernels work in float32 and square lengths
# (|d|² overflows past ~1.8e19 m); a longer segment is an InvalidArgumentError, never clipped
MAX_RAY_LENGTH = _v.MAX_LENGTH
SMALL_QUERY = 16  # up to this many rays after the bodies moved go through the refitted tree, not a new grid
BIG_LINEAR = 8  # up to this many bodies outside the grid are tested one by one, not via their tree
DEFAULT_MAX_HITS = 16  # per-ray hit cap of ray_cast_batch_all unless told
# shoot_box defaults, as the Bullet demos' ShootBox: a unit box of 1 kg at 40 m/s
SHOOT_BOX_SPEED = 40.0  # m/s
SHOOT_BOX_HALF_EXTENTS = (0.5, 0.5, 0.5)  # m
SHOOT_BOX_MASS = 1.0  # kg
SHOOT_BOX_COLOR = (0.5, 0.0, 1.0)  # purple


@dataclass
class RayHit:
    """One ray hit. ``body`` is the handle of the body hit (None when nothing was hit); ``point``
    [m] and ``normal`` (unit, outward, world frame) are read-only (3,) arrays (None on a miss);
    ``fraction`` of ray_to - ray_from (1.0 on a miss, Bullet's convention). ``bool(hit)`` is
    ``hit.has_hit``: ``if world.ray_test(a, b): ...``."""

    has_hit: bool
    body: object
    point: np.ndarray  # [m] world (None when nothing was hit)
    normal: np.ndarray  # unit, world, outward from the body (None when nothing was hit)
    fraction: float  # of ray_to - ray_from; 1.0 when nothing was hit (Bullet's convention)

    def __bool__(self):
        """True when the ray hit something."""
        return bool(self.has_hit)


@dataclass
class RayCastResult:
    """Closest hits of n rays: ``hit`` (n,) bool, ``body`` (n,) slot (-1: none; ``world.handle(slot)``
    gives the handle), ``point``/``normal`` (n, 3), ``fraction`` (n,) (1 where nothing was hit)."""

    hit: np.ndarray
    body: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    fraction: np.ndarray

    def __len__(self):
        """The number of rays."""
        return len(self.hit)


@dataclass
class RayCastAllResult:
    """All hits of n rays, at most K = ``max_hits`` per ray, nearest first. ``count`` (n,) hits
    stored per ray, ``overflow`` (n,) hits that did not fit (never dropped silently: check it),
    ``body`` (n, K) slots (-1 past count), ``point``/``normal`` (n, K, 3), ``fraction`` (n, K)."""

    count: np.ndarray
    overflow: np.ndarray
    body: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    fraction: np.ndarray

    def __len__(self):
        """The number of rays."""
        return len(self.count)


@dataclass
class _Query:
    origins: np.ndarray  # (n, 3) float32; parse_segment's one ray: [[x, y, z]], a list of floats
    ends: np.ndarray
    group: int
    mask: int
    exclude_static: int
    exclude: np.ndarray
    worlds: object = -1  # the rays' world: one int (-1: every world's bodies), or (n,) int32 (a batch's)


BRUTE_RAYS = 4  # the first rays (closest hit, one call or several) after the bodies moved skip the structures
# (measured on the 4097-body islands: ~100 µs a ray against ~350 to refresh the boxes and refit, then ~45 a ray)
MAX_RAY_GRAPHS = 4  # one-ray graphs kept (configurations: filters, tree or grid, leaf count)
_ORIGIN, _ONE_CELL = wp.vec3(0.0), wp.vec3i(1, 1, 1)  # the grid's arguments when it is off
_NO_SLOTS = _v.read_only(np.zeros(0, np.int32))


class RayCaster:
    """The world's ray-query structures and the launches of the ray kernels."""

    def __init__(self, device):
        self.device = device
        self.capacity = 0
        self.tree_count = 0
        self._leaves_at = self._closest_at = self._all_at = None  # world versions they were built at
        self._slots_at = None  # the topology version of the leaf slots
        self._brute = (None, 0)  # (version, rays) cast without the structures since the bodies moved
        self._refits = 0
        self.all_bvh = None
        self.tree_worlds, self.leaf_group = 1, None  # worlds of the leaves: > 1: all_bvh is grouped by world
        self._changed = wp.zeros(1, dtype=int, device=device)
        self._no_cells = wp.zeros(1, dtype=int, device=device)  # the grid's buffers when it is off
        self._ray_io = None  # one ray's buffers (_one_ray)
        self._ray_graphs = {}  # its launches: configuration → (the buffers they hold, graph or command)
        self._last_ray = None  # (kernel, inputs, entry) of the last one-ray launch
        self._steady_entry = None  # that entry, when it was a grid or tree query (not a first ray's brute one)
        self._memo = None  # (ray_test's key, entry): repeat_one replays it while the key holds
        self.grid_builds = 0  # grids built so far (the one-ray launch re-records after a new one)
        self.brute_rays = 0  # rays cast so far without the structures (ray_cast_brute)
        self.repeats = 0  # ray tests answered by repeat_one
        self._one_world = self._one_world_view = None  # _worlds_input's kept buffer

    # structures ------------------------------------------------------------------------------
    def invalidate(self):
        """Rebuild every query structure at the next query (e.g. after a tuning constant changed)."""
        self._leaves_at = self._closest_at = self._all_at = self._slots_at = None
        self._memo = None

    def _update_slots(self, world):
        """The leaf slots (the live bodies but planes) and the excluded flags, brought up to date
        with the bodies that came or went; returns the world's (pose, topology) version."""
        st = world.bodies_storage
        d = self.device
        if st.capacity != self.capacity:
            self.capacity = st.capacity
            self.excluded = wp.zeros(self.capacity, dtype=int, device=d)
        version = (st.pose_version, st.topology_version)
        if self._slots_at != version[1]:
            self._slots_at = version[1]
            live = st.live_indices()
            slots = live[st.shape_type.numpy()[live] != PLANE].astype(np.int32)
            self.tree_count = len(slots)
            n = max(self.tree_count, 1)
            self.tree_slots = wp.array(slots if len(slots) else np.zeros(1, np.int32), dtype=int, device=d)
            self.tree_worlds = st.num_worlds
            if st.num_worlds > 1:  # the all-hits tree groups its leaves by world (a ray walks its own)
                owner = st.read("world", slots).astype(np.int32)
                groups = np.where(owner < 0, st.num_worlds, owner).astype(np.int32)
                self.leaf_group = wp.array(groups if len(groups) else np.zeros(1, np.int32), dtype=wp.int32, device=d)
            self.aabb_lower = wp.zeros(n, dtype=wp.vec3, device=d)
            self.aabb_upper = wp.zeros(n, dtype=wp.vec3, device=d)
            self.all_bvh = None
            self._leaves_at = None  # new leaves: no box is current
        return version

    def _update_leaves(self, world):
        """Leaf slots and tight AABBs, brought up to date with the world (no-op when unchanged)."""
        st = world.bodies_storage
        d = self.device
        version = self._update_slots(world)
        if self._leaves_at == version:
            return version
        moved = True
        if self.tree_count:
            self._changed.zero_()
            threads = grid_threads(d, self.tree_count)
            wp.launch(k.compute_ray_aabbs, dim=threads,
                      inputs=[threads, self.tree_count, self.tree_slots, st.position, st.rotation, st.shape_type, st.shape_params],
                      outputs=[self.aabb_lower, self.aabb_upper, self._changed], device=d)
            moved = bool(self._changed.numpy()[0])
        if not moved and self._leaves_at is not None:  # asleep (same leaves: _update_slots)
            for name in ("_closest_at", "_all_at"):
                if getattr(self, name) == self._leaves_at:
                    setattr(self, name, version)
        self._leaves_at = version
        return version

    def update_all(self, world):
        """The tree over every leaf, for all-hits queries: refit when bodies moved, rebuilt when
        they came or went (or after REBUILD_INTERVAL refits)."""
        version = self._update_leaves(world)
        if self._all_at == version and self.all_bvh is not None:
            return
        if self.all_bvh is None or self._refits >= REBUILD_INTERVAL:
            self.all_bvh = _bvh(self.aabb_lower, self.aabb_upper, self.device,
                                self.leaf_group if self.tree_worlds > 1 else None)
            self._refits = 0
        else:
            self.all_bvh.refit()
            self._refits += 1
        self._all_at = version

    def update_closest(self, world):
        """The uniform grid over the compact bulk of the bodies plus a small tree of the rest, for
        closest-hit queries, rebuilt (a few O(bodies) kernels) whenever anything moved."""
        version = self._update_leaves(world)
        if self._closest_at == version:
            return
        d, n = self.device, self.tree_count
        self.grid_on = 0
        self.grid_lower = self.grid_upper = wp.vec3(0.0, 0.0, 0.0)
        self.cell_size, self.grid_dims = 1.0, wp.vec3i(1, 1, 1)
        in_grid = np.zeros(n, np.int32)
        if n >= GRID_MIN_BODIES:
            self._build_grid(n)
        if self.grid_on:
            in_grid = self.in_grid.numpy()[:n]
        if not self.grid_on:
            self.cell_start = self.cell_count = self.cell_items = wp.zeros(1, dtype=int, device=d)
        rest = np.flatnonzero(in_grid == 0)
        self.big_count = len(rest)
        if len(rest) == n:
            self.big_slots, lo, hi = self.tree_slots, self.aabb_lower, self.aabb_upper
        else:
            pick = rest if len(rest) else np.zeros(1, np.int64)
            self.big_slots = wp.array(self.tree_slots.numpy()[pick], dtype=int, device=d)
            lo = wp.array(self.aabb_lower.numpy()[pick], dtype=wp.vec3, device=d)
            hi = wp.array(self.aabb_upper.numpy()[pick], dtype=wp.vec3, device=d)
        self.big_lower, self.big_upper = lo, hi
        self.big_bvh = _bvh(lo, hi, d)
        self._closest_at = version

    def _build_grid(self, n):
        """Grid box and cell size from robust statistics of the leaf boxes (far-flung bodies and
        bodies much larger than a cell stay out of it), then count → scan → fill. The number of
        cells is bounded (GRID_CELLS_PER_BODY per leaf, GRID_MAX_CELLS in all) whatever the boxes."""
        d = self.device
        lo, hi = self.aabb_lower.numpy()[:n].astype(np.float64), self.aabb_upper.numpy()[:n].astype(np.float64)
        finite = np.isfinite(lo).all(axis=1) & np.isfinite(hi).all(axis=1)
        if finite.sum() < GRID_MIN_BODIES:
            return  # no grid: every leaf goes to the small tree
        lo, hi = lo[finite], hi[finite]
        cell = GRID_CELL_SCALE * float(np.median((hi - lo).max(axis=1)))
        if not cell > 0.0:
            return  # most boxes are points (far bodies, below float32's spacing there): no grid
        centre = 0.5 * (lo + hi)
        q1, q3 = np.percentile(centre, 25, axis=0), np.percentile(centre, 75, axis=0)
        fence = GRID_FENCE * (q3 - q1)
        margin = GRID_OUTLIER_CELLS * cell
        glo = np.maximum.reduce([lo.min(axis=0), np.percentile(lo, 1, axis=0) - margin, q1 - fence - margin])
        ghi = np.minimum.reduce([hi.max(axis=0), np.percentile(hi, 99, axis=0) + margin, q3 + fence + margin])
        ext = np.maximum(ghi - glo, 1e-3)
        cap = min(GRID_CELLS_PER_BODY * n, GRID_MAX_CELLS)

        def dims_at(k):  # cells per axis with the cell grown k times by 1.25 (float64: no overflow)
            return np.maximum(np.ceil(ext / (cell * 1.25 ** k)), 1.0)

        # the fewest growths that fit the cap (the cell count falls as the cell grows): bisect
        # between none and ``top``, where one cell spans the grid's longest side (2 more for rounding)
        grow, top = 0, int(np.ceil(np.log(max(ext.max() / cell, 1.0)) / np.log(1.25))) + 2
        if np.prod(dims_at(0)) > cap:
            while top - grow > 1:  # invariant: dims_at(grow) too many cells, dims_at(top) within the cap
                mid = (grow + top) // 2
                grow, top = (grow, mid) if np.prod(dims_at(mid)) <= cap else (mid, top)
            grow = top
        cell *= 1.25 ** grow
        dims = dims_at(grow).astype(np.int64)
        ghi = glo + dims * cell  # whole cells
        self.grid_lower, self.grid_upper = wp.vec3(*glo.tolist()), wp.vec3(*ghi.tolist())
        self.cell_size, self.grid_dims = float(cell), wp.vec3i(*dims.tolist())
        cells = int(np.prod(dims))
        self.in_grid = wp.zeros(n, dtype=int, device=d)
        self.cell_count = wp.zeros(cells, dtype=int, device=d)
        self.cell_start = wp.zeros(cells, dtype=int, device=d)
        wp.launch(k.grid_count, dim=n,
                  inputs=[self.aabb_lower, self.aabb_upper, self.grid_lower, self.grid_upper, self.cell_size,
                          self.grid_dims, GRID_MAX_SPAN],
                  outputs=[self.in_grid, self.cell_count], device=d)
        wp.utils.array_scan(self.cell_count, self.cell_start, inclusive=False)
        total = int(self.cell_start.numpy()[-1] + self.cell_count.numpy()[-1])
        self.cell_items = wp.zeros(max(total, 1), dtype=int, device=d)
        cursor = wp.zeros(cells, dtype=int, device=d)
        wp.launch(k.grid_fill, dim=n,
                  inputs=[self.tree_slots, self.in_grid, self.aabb_lower, self.aabb_upper, self.grid_lower,
                          self.cell_size, self.grid_dims, self.cell_start],
                  outputs=[cursor, self.cell_items], device=d)
        self.grid_on = 1
        self.grid_builds += 1

    # queries ---------------------------------------------------------------------------------
    def parse(self, world, origins, ends, collision_group, collision_mask, exclude_static, exclude,
              names=("origins", "ends"), worlds=None, worlds_name="worlds"):
        """Validate a query (raises before anything runs); ``names``: what the messages call the
        rays' two ends; ``worlds`` one world index or one per ray (see ``ray_worlds``)."""
        a = _rays(origins, "ray origins")
        b = _rays(ends, "ray ends")
        if a.shape != b.shape:
            raise InvalidArgumentError(f"ray origins {a.shape} and ends {b.shape} differ in shape")
        _check_lengths(a, b, names)
        group = filter_bits(collision_group, "collision_group")
        mask = filter_bits(collision_mask, "collision_mask")
        if exclude is None or (isinstance(exclude, (list, tuple)) and not len(exclude)):
            idx = np.zeros(0, np.int32)
        else:
            idx, _ = resolve(world, exclude, "exclude")
        return _Query(a, b, group, mask, int(_v.flag(exclude_static, "exclude_static")), np.asarray(idx, np.int32),
                      ray_worlds(world, worlds, len(a), worlds_name))

    def parse_segment(self, world, a, b, collision_group, collision_mask, exclude_static, exclude, ray_world=None):
        """``parse`` for one segment whose ends ``_segment`` validated (lists of three floats): its
        checks on plain numbers (a ray test's array checks were ~40 of its ~170 µs)."""
        if exclude is None or (isinstance(exclude, (list, tuple)) and not len(exclude)):
            idx = _NO_SLOTS
        else:
            idx = np.asarray(resolve(world, exclude, "exclude")[0], np.int32)
        return _Query([a], [b],  # one ray's ends as lists (the one-ray launch writes them into its kept buffers)
                      filter_bits(collision_group, "collision_group"), filter_bits(collision_mask, "collision_mask"),
                      int(_v.flag(exclude_static, "exclude_static")), idx, ray_worlds(world, ray_world, 1, "world"))

    def _query_inputs(self, world, q, count, slots):
        """The ``# in:`` arguments the ray kernels share: leaves, rays, filters, planes."""
        d = self.device
        alias = d.is_cpu  # the kernels read the caller's float32 rays in place
        return [count, slots, wp.array(q.origins, dtype=wp.vec3, device=d, copy=not alias),
                wp.array(q.ends, dtype=wp.vec3, device=d, copy=not alias),
                q.group, q.mask, q.exclude_static, world.broadphase.plane_count, world.broadphase.plane_slots,
                self._worlds_input(q)]

    def _worlds_input(self, q):
        """The ``ray_world`` argument: a batch's (n,) array, or the kept one-entry buffer holding
        the one world of all the rays (written here)."""
        if not isinstance(q.worlds, int):
            return wp.array(q.worlds, dtype=wp.int32, device=self.device, copy=not self.device.is_cpu)
        if self._one_world is None:
            self._one_world = wp.full(1, -1, dtype=wp.int32, device=self.device)
            self._one_world_view = self._one_world.numpy() if self.device.is_cpu else None
        if self._one_world_view is not None:
            self._one_world_view[0] = q.worlds
        else:
            self._one_world.fill_(q.worlds)
        return self._one_world

    def _body_inputs(self, world):
        """The ``# bodies:`` arguments of the ray kernels."""
        st = world.bodies_storage
        return [self.excluded, st.position, st.rotation, st.shape_type, st.shape_params, st.hulls.arrays,
                st.inv_mass, st.collision_group, st.collision_mask, st.world]

    def _flag_excluded(self, q, value):
        if len(q.exclude):
            wp.launch(k.set_flags, dim=len(q.exclude),
                      inputs=[wp.array(q.exclude, dtype=int, device=self.device), value],
                      outputs=[self.excluded], device=self.device)

    def cast_closest(self, world, q):
        n = len(q.origins)
        if n == 0:
            return RayCastResult(np.zeros(0, bool), np.zeros(0, np.int32), np.zeros((0, 3)),
                                 np.zeros((0, 3)), np.zeros(0))
        return self._result(n, self._closest(world, q))

    def cast_one(self, world, q):
        """``cast_closest`` of one ray as plain values: (slot or -1, fraction, point, normal), the
        last two float64 (3,) arrays; no result arrays built (a ray test's ~10 µs of them)."""
        hit = self._closest(world, q)
        if self.device.is_cpu:  # the kept buffers' views
            b, frac, point, normal = self._ray_views[2:]
        else:
            b, frac, point, normal = (a.numpy() for a in hit)
        return int(b[0]), float(frac[0]), point[0].astype(np.float64), normal[0].astype(np.float64)

    @staticmethod
    def memo_key(world, collision_group, collision_mask, exclude_static, exclude, ray_world=None):
        """ray_test's arguments and the world's versions as a key for ``repeat_one``, or None: only
        plain ints, a bool and no exclusions (a key equal to a validated call's is then as valid)."""
        if type(collision_group) is not int or type(collision_mask) is not int or \
                type(exclude_static) is not bool or type(exclude) is not tuple or exclude or not world.device.is_cpu \
                or ray_world is not None:
            return None
        st = world.bodies_storage
        return collision_group, collision_mask, exclude_static, st.pose_version, st.topology_version, st.capacity

    def remember(self, key):
        """After ``cast_one``: its launch serves later rays with this key (a grid or tree query)."""
        self._memo = None if key is None or self._steady_entry is None else (key, self._steady_entry)

    def repeat_one(self, a, b, key):
        """``cast_one`` of the ray a → b (lists of floats) by replaying the remembered launch, when
        ``key`` is the one it was remembered with: the same filters, and no body moved, came or went
        since (no structure or buffer it holds can have changed). None otherwise."""
        memo = self._memo
        if key is None or memo is None or memo[0] != key:
            return None
        views = self._ray_views
        views[0][0] = a
        views[1][0] = b
        run = memo[1][1]
        self.repeats += 1
        if isinstance(run, wp.Graph):
            wp.capture_launch(run)
        else:
            run.launch()
        body, frac, point, normal = views[2:]
        return int(body[0]), float(frac[0]), point[0].astype(np.float64), normal[0].astype(np.float64)

    def _closest(self, world, q):
        """Launch the closest-hit query of ``q``'s rays (at least one); returns the output
        buffers (body, fraction, point, normal): for one ray on the CPU, the kept ones."""
        n = len(q.origins)
        d = self.device
        version = self._update_slots(world)
        if n <= BRUTE_RAYS and self._leaves_at != version and self._brute_rays(version, n) <= BRUTE_RAYS:
            # the first rays after the bodies moved test every leaf from its pose: one pass over
            # the bodies, where refreshing the boxes and refitting the tree are two and a write
            return self._cast_brute(world, q)
        if world.num_worlds > 1 or n <= SMALL_QUERY and self._closest_at != self._update_leaves(world):
            # a few rays after the bodies moved: the all-hits tree refits in O(bodies) where the
            # grid would be rebuilt (ms); the grid pays off for batches. Many worlds: always the
            # tree, grouped by world (a grid cell would hold every world's bodies over it)
            self.update_all(world)
            big = (self.all_bvh.id, self.tree_count, self.tree_slots)
            grid = [0, _ORIGIN, _ORIGIN, 1.0, _ONE_CELL, self._no_cells, self._no_cells,
                    self._no_cells, self.aabb_lower, self.aabb_upper, self.tree_slots,
                    int(self.tree_count <= BIG_LINEAR and self.tree_worlds == 1), self.aabb_lower, self.aabb_upper,
                    self.tree_worlds]
        else:
            self.update_closest(world)
            big = (self.big_bvh.id, self.big_count, self.big_slots)
            grid = [self.grid_on, self.grid_lower, self.grid_upper, self.cell_size, self.grid_dims,
                    self.cell_start, self.cell_count, self.cell_items, self.aabb_lower, self.aabb_upper,
                    self.tree_slots, int(self.big_count <= BIG_LINEAR), self.big_lower, self.big_upper, 1]
        self._flag_excluded(q, 1)
        threads = grid_threads(d, n)
        if n == 1:  # one ray: a small graph on buffers kept for it (~2 µs of Python instead of ~100)
            ray_from, ray_to = self._ray_buffers()
            bp = world.broadphase
            hit = self._one_ray(world, q, k.ray_cast_closest,
                                [threads, big[0], big[1], big[2], ray_from, ray_to, q.group, q.mask,
                                 q.exclude_static, bp.plane_count, bp.plane_slots, self._worlds_input(q)] + grid
                                + self._body_inputs(world))
            self._steady_entry = self._last_ray[2]
        else:
            hit = [wp.empty(n, dtype=int, device=d), wp.empty(n, dtype=float, device=d),
                   wp.empty(n, dtype=wp.vec3, device=d), wp.empty(n, dtype=wp.vec3, device=d)]
            wp.launch(k.ray_cast_closest, dim=threads,
                      inputs=[threads, big[0]] + self._query_inputs(world, q, big[1], big[2])
                      + grid + self._body_inputs(world), outputs=hit, device=d)
        self._flag_excluded(q, 0)
        return hit

    def _brute_rays(self, version, n):
        """Count n more rays cast without the structures at this world version; returns the count."""
        seen = self._brute[1] if self._brute[0] == version else 0
        self._brute = (version, seen + n)
        return seen + n

    def _cast_brute(self, world, q):
        d = self.device
        n = len(q.origins)
        self.brute_rays += n
        bp = world.broadphase
        self._flag_excluded(q, 1)
        threads = grid_threads(d, n)
        tail = [q.group, q.mask, q.exclude_static, bp.plane_count, bp.plane_slots, self._worlds_input(q)] \
            + self._body_inputs(world)
        if n == 1:
            ray_from, ray_to = self._ray_buffers()
            self._steady_entry = None
            hit = self._one_ray(world, q, k.ray_cast_brute,
                                [threads, self.tree_count, self.tree_slots, ray_from, ray_to] + tail)
        else:
            hit = [wp.empty(n, dtype=int, device=d), wp.empty(n, dtype=float, device=d),
                   wp.empty(n, dtype=wp.vec3, device=d), wp.empty(n, dtype=wp.vec3, device=d)]
            wp.launch(k.ray_cast_brute, dim=threads,
                      inputs=[threads, self.tree_count, self.tree_slots,
                              wp.array(q.origins, dtype=wp.vec3, device=d, copy=not d.is_cpu),
                              wp.array(q.ends, dtype=wp.vec3, device=d, copy=not d.is_cpu)] + tail,
                      outputs=hit, device=d)
        self._flag_excluded(q, 0)
        return hit

    def _result(self, n, hit):
        if n == 1 and self.device.is_cpu:  # the kept buffers: copies, the next ray writes them again
            b, frac, point, normal = (v.copy() for v in self._ray_views[2:])
        else:
            b, frac, point, normal = (a.numpy() for a in hit)
        return RayCastResult(b >= 0, b, point, normal, frac)

    def _ray_buffers(self):
        """The one-ray launches' kept buffers (made once): ray_from, ray_to, then the hit's four."""
        if self._ray_io is None:
            d = self.device
            self._ray_io = [wp.empty(1, dtype=wp.vec3, device=d), wp.empty(1, dtype=wp.vec3, device=d),
                            wp.empty(1, dtype=int, device=d), wp.empty(1, dtype=float, device=d),
                            wp.empty(1, dtype=wp.vec3, device=d), wp.empty(1, dtype=wp.vec3, device=d)]
            self._ray_views = [a.numpy() for a in self._ray_io] if d.is_cpu else None
        return self._ray_io[:2]

    def _one_ray(self, world, q, kernel, inputs):
        """Launch ``kernel`` for one ray from a small captured graph (a replay costs ~2 µs of Python,
        a recorded launch of ray_cast_closest's 37 arguments ~15), captured again only when a
        structure, buffer or value it holds changed; ``inputs`` read the kept ray buffers
        (``_ray_buffers``). Returns the kept output buffers."""
        d = self.device
        ray_from, ray_to = self._ray_buffers()
        out = self._ray_io[2:]
        # the last ray's inputs again: a list compare (identity first, ~0.3 µs); the memo holds the
        # inputs, so no buffer it compares by identity can be freed and its address reused
        last = self._last_ray
        if last is not None and last[0] is kernel and last[1] == inputs:
            entry = last[2]
        else:
            entry = self._ray_graph(world, kernel, inputs, out)
            self._last_ray = (kernel, inputs, entry)
        if d.is_cpu:
            self._ray_views[0][0] = q.origins[0]
            self._ray_views[1][0] = q.ends[0]
        else:
            ray_from.assign(np.asarray(q.origins, np.float32))
            ray_to.assign(np.asarray(q.ends, np.float32))
        if isinstance(entry[1], wp.Graph):
            wp.capture_launch(entry[1])
        else:
            entry[1].launch()
        return out

    def _ray_graph(self, world, kernel, inputs, out):
        """The kept graph (or recorded launch) of ``kernel`` on ``inputs``: looked up by the
        plain values and the buffers' identities (an id could be reused), the grid's build for its
        vectors, captured again when one changed."""
        d = self.device
        held, key = [], [kernel.key, self.grid_builds]
        for x in inputs:
            t = type(x)
            if t is int or t is float:
                key.append(x)
            elif isinstance(x, (wp.array, HullArrays.cls)):  # (new hulls: new arrays)
                held.append(x)
        key = tuple(key)
        entry = self._ray_graphs.get(key)
        if entry is None or held != entry[0]:  # a list compare: identity first, wp.array has no __eq__
            if len(self._ray_graphs) >= MAX_RAY_GRAPHS:  # filters seldom vary: keep the latest few
                self._ray_graphs.pop(next(iter(self._ray_graphs)))
            if world.pipeline.use_graph:
                with wp.ScopedCapture(device=d) as capture:
                    wp.launch(kernel, dim=inputs[0], inputs=inputs, outputs=out, device=d)
                run = capture.graph
            else:
                run = wp.launch(kernel, dim=inputs[0], inputs=inputs, outputs=out, device=d, record_cmd=True)
            entry = self._ray_graphs[key] = (held, run)
        return entry

    def cast_all(self, world, q, max_hits):
        n = len(q.origins)
        cap = int(max_hits)
        d = self.device
        self.update_all(world)
        body = wp.empty(max(n * cap, 1), dtype=int, device=d)
        frac = wp.empty(max(n * cap, 1), dtype=float, device=d)
        point = wp.empty(max(n * cap, 1), dtype=wp.vec3, device=d)
        normal = wp.empty(max(n * cap, 1), dtype=wp.vec3, device=d)
        count = wp.empty(max(n, 1), dtype=int, device=d)
        overflow = wp.empty(max(n, 1), dtype=int, device=d)
        if n:
            self._flag_excluded(q, 1)
            c = self._query_inputs(world, q, self.tree_count, self.tree_slots)
            wp.launch(k.ray_cast_all, dim=n, inputs=[self.all_bvh.id] + c[:2] + [cap, self.tree_worlds] + c[2:]
                      + self._body_inputs(world),
                      outputs=[count, overflow, body, frac, point, normal], device=d)
            self._flag_excluded(q, 0)
        return RayCastAllResult(
            count.numpy()[:n], overflow.numpy()[:n], body.numpy()[: n * cap].reshape(n, cap),
            point.numpy()[: n * cap].reshape(n, cap, 3), normal.numpy()[: n * cap].reshape(n, cap, 3),
            frac.numpy()[: n * cap].reshape(n, cap),
        )


# ----------------------------------------------------------------------------------------------
# the World methods (world.py keeps them thin)
def ray_worlds(world, worlds, n, name="worlds"):
    """The rays' world for the kernels: -1 (every body) in a one-world World without one, else one
    index for all or an (n,) int32 array. A World of several worlds needs it: a ray sees its world's
    bodies and the shared static ones."""
    w = world.num_worlds
    if worlds is None:
        if w == 1:
            return -1
        raise InvalidArgumentError(f"this World has {w} worlds: a ray query needs {name}= (the world each ray "
                                   f"is cast in, 0 .. {w - 1})")
    if isinstance(worlds, (int, np.integer)) and not isinstance(worlds, (bool, np.bool_)):
        return _v.integer(worlds, name, lo=0, hi=w - 1, what=f"a world index in [0, {w - 1}]")
    a = np.asarray(worlds)
    if a.dtype == bool or a.dtype.kind not in "iu" or a.shape != (n,):
        raise InvalidArgumentError(f"{name} must be one world index or {n} of them (one per ray), got "
                                   f"{'shape ' + str(a.shape) if a.dtype.kind in 'iu' else repr(worlds)[:60]}")
    bad = (a < 0) | (a >= w)
    if np.any(bad):
        raise InvalidArgumentError(f"{name} must be world indices in [0, {w - 1}], got {int(a[bad][0])} for ray "
                                   f"{int(np.argmax(bad))}")
    return a.astype(np.int32) if n != 1 else int(a[0])


def _segment(ray_from, ray_to):
    """The two ends, validated, as lists of three floats."""
    a = _v.vec3_floats(ray_from, "ray_from")
    b = _v.vec3_floats(ray_to, "ray_to")
    # ends apart by more than a float32 rounding in some component differ once stored; only the
    # others need the float32 comparison
    (ax, ay, az), (bx, by, bz) = a, b
    if max(abs(bx - ax), abs(by - ay), abs(bz - az)) > MAX_RAY_LENGTH / 1.8:  # may be too long: the exact test
        _check_lengths(np.array([a], np.float32), np.array([b], np.float32), ("ray_from", "ray_to"))
    apart = (abs(ax - bx) > 1e-6 * max(abs(ax), abs(bx)) or abs(ay - by) > 1e-6 * max(abs(ay), abs(by))
             or abs(az - bz) > 1e-6 * max(abs(az), abs(bz)))
    if not apart and np.all(np.array(a, np.float32) == np.array(b, np.float32)):
        raise InvalidArgumentError("ray_from and ray_to coincide")
    return a, b


def ray_test(world, ray_from, ray_to, collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
             exclude_static=False, exclude=(), ray_world=None):
    a, b = _segment(ray_from, ray_to)
    caster = world.ray_caster
    key = caster.memo_key(world, collision_group, collision_mask, exclude_static, exclude, ray_world)
    hit = caster.repeat_one(a, b, key)  # the last ray's launch again, when nothing changed
    if hit is None:
        q = caster.parse_segment(world, a, b, collision_group, collision_mask, exclude_static, exclude, ray_world)
        hit = caster.cast_one(world, q)
        caster.remember(key)
    slot, fraction, point, normal = hit
    if slot < 0:
        return RayHit(False, None, None, None, 1.0)
    point.flags.writeable = normal.flags.writeable = False  # (_v.read_only, inline)
    return RayHit(True, Body(world, slot, world.bodies_storage.generation[slot]), point, normal, fraction)


def ray_test_all(world, ray_from, ray_to, collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
                 exclude_static=False, exclude=(), ray_world=None):
    a, b = _segment(ray_from, ray_to)
    q = world.ray_caster.parse(world, np.array([a]), np.array([b]), collision_group, collision_mask, exclude_static,
                               exclude, ("ray_from", "ray_to"), ray_world, "world")
    r = world.ray_caster.cast_all(world, q, DEFAULT_MAX_HITS)
    if r.overflow[0]:  # every hit: once more with a row that holds them all (the query is deterministic)
        r = world.ray_caster.cast_all(world, q, int(r.count[0] + r.overflow[0]))
    return [RayHit(True, world.handle(int(r.body[0, i])), _v.read_only(r.point[0, i].astype(np.float64)),
                   _v.read_only(r.normal[0, i].astype(np.float64)), float(r.fraction[0, i]))
            for i in range(r.count[0])]


def ray_cast_batch(world, origins, ends, collision_group=DEFAULT_FILTER, collision_mask=ALL_FILTER,
                   exclude_static=False, exclude=(), worlds=None):
    q = world.ray_caster.parse(world, origins, ends, collision_group, collision_mask, exclude_static, exclude,
                               worlds=worlds)
    return world.ray_caster.cast_closest(world, q)


def ray_cast_batch_all(world, origins, ends, max_hits=DEFAULT_MAX_HITS, collision_group=DEFAULT_FILTER,
                       collision_mask=ALL_FILTER, exclude_static=False, exclude=(), worlds=None):
    max_hits = _v.integer(max_hits, "max_hits", lo=1)
    q = world.ray_caster.parse(world, origins, ends, collision_group, collision_mask, exclude_static, exclude,
                               worlds=worlds)
    return world.ray_caster.cast_all(world, q, max_hits)


def shoot_box(world, camera, x, y, speed=SHOOT_BOX_SPEED, half_extents=SHOOT_BOX_HALF_EXTENTS,
              mass=SHOOT_BOX_MASS, color=SHOOT_BOX_COLOR, box_world=None):
    from .bodies import world_index_of
    from .shapes import Box

    cam = _camera(camera)
    owner = world_index_of(world, box_world, False)  # checked before anything is made
    x, y = _v.scalar(x, "x"), _v.scalar(y, "y")
    speed = _v.non_negative(speed, "speed", limit=_v.MAX_SPEED)
    mass = _v.positive(mass, "mass")
    color = _v.vec3(color, "color")
    _v.check_range(color, "color", 0.0, 1.0, "RGB in [0, 1]")
    shape = Box(half_extents)
    a, b = cam.picking_ray(x, y)
    u = (b - a) / np.linalg.norm(b - a)
    return world.create_body(shape, mass=mass, color=color, position=a, linear_velocity=u * speed, world=owner)


def destroy_at(world, camera, x, y, ray_world=None):
    cam = _camera(camera)
    x, y = _v.scalar(x, "x"), _v.scalar(y, "y")
    hit = ray_test(world, *cam.picking_ray(x, y), exclude_static=True, ray_world=ray_world)
    if not hit.has_hit:
        return False
    world.destroy_body(hit.body)
    return True


def _camera(camera):
    from .camera import Camera

    if not isinstance(camera, Camera):
        raise InvalidArgumentError(f"expected a wb.Camera, got {camera!r}")
    return camera


def _rays(values, name):
    """(n, 3) contiguous float32, copy-free where possible; finite in float32 (real numbers only:
    complex, bool, str and object arrays are refused by name). A zero-length ray hits nothing."""
    a = _v.real_array(values, name, "a numeric (n, 3) array", copy=False)
    if a.ndim != 2 or a.shape[1] != 3:
        raise InvalidArgumentError(f"{name} must have shape (n, 3), got {a.shape}")
    with np.errstate(over="ignore", invalid="ignore"):
        a = np.ascontiguousarray(a, dtype=np.float32)
    if not np.isfinite(a).all():
        raise InvalidArgumentError(f"{name} must be finite (and fit in float32: |x| <= {_v.FLOAT32_MAX:.4g})")
    return a


def _check_lengths(a, b, names=("origins", "ends")):
    """Refuse a segment longer than MAX_RAY_LENGTH (its float32 length would overflow in the kernels);
    ``names``: the arguments of the two ends, for the message."""
    if not len(a):
        return
    with np.errstate(over="ignore"):
        span = np.abs(b - a)  # float32, fast: a difference past float32 is inf (too long)
    near = MAX_RAY_LENGTH / 1.8  # only a ray with a component past this can be too long (|d| <= √3 · max)
    if not span.max() > near:
        return
    rows = np.flatnonzero((span > near).any(axis=1))
    length = np.linalg.norm(b[rows].astype(np.float64) - a[rows].astype(np.float64), axis=1)
    if length.max() > MAX_RAY_LENGTH:
        k = int(rows[np.argmax(length)])
        which = f"the ray {names[0]} -> {names[1]}" if len(a) == 1 else f"ray {k} of {names[0]} -> {names[1]}"
        raise InvalidArgumentError(
            f"{which} ({a[k].tolist()} -> {b[k].tolist()}) is {length.max():.4g} m long, longer than "
            f"MAX_RAY_LENGTH ({MAX_RAY_LENGTH:g} m, wb.raycast.MAX_RAY_LENGTH): the ray kernels work in float32; "
            "split the segment or shorten it")


def _bvh(lower, upper, device, groups=None):
    if device.is_cpu:
        return wp.Bvh(lower, upper, constructor=TREE_CONSTRUCTOR, groups=groups)
    return wp.Bvh(lower, upper, groups=groups)
