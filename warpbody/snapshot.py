"""Save and restore: ``world.save_state()`` / ``world.restore_state(snapshot)``, one versioned file
(``world.save(path)`` / ``wb.load_world(path)``), and ``world.state_hash()``.

What a snapshot holds: everything that decides the next step, so that restoring it and stepping on
is bit-identical to the run that went on from it.

- Every device buffer that carries state from one step to the next, copied. Each stage owner says
  which of its declared buffers those are (``state_arrays()``): the bodies' (all), the contacts'
  (pairs, manifolds, points, the warm-start and manifold-reuse history, the per-body shares), the
  broadphase's (AABBs, the awake list on the device, the dirty list, refit counters), the kept
  colors and coloring buffers, the islands', the interpolation list, the joint rows with their
  impulses, the step's device flags and scalars. Per-pair and per-point buffers are copied up to
  the last step's pairs and the stored history (no kernel reads past them).
- The host bookkeeping (``state_host()``): capacities, slots (alive, free and released lists, high
  water mark), generations, each slot's Shape, the awake-set flag, the step's settings (gravity,
  solver iterations, sleeping, deactivation time, whether a restitution pass runs), its clock
  (time, step count, the accumulator's leftover ``local_time``), the tree schedule, whether user
  forces are pending, the joint colors, rows waiting for an upload and linked pairs.
- The constraints: each one's object, class, bodies, frames and parameters.
- The world it came from: ``restore_state`` refuses another world's snapshot (a saved file makes
  a new world through ``wb.load_world``).

What it leaves out, and why:

- Scratch that each step rebuilds before reading: the contact solver's per-batch rows (the
  largest buffers: 27 MB of the 4096-body islands' 50) and the broadphase's candidate rows. The
  restore tests replay 600 steps bit for bit in a world whose scratch holds later steps' data.
- Caches: the ray queries' trees and grid (rebuilt on the next query; the body versions move on
  instead of going back), the captured step graph (kept when the restore reallocated no buffer
  and changed no baked-in setting, re-captured otherwise), the broadphase tree's topology (the
  tree is refitted to the restored AABBs: which pairs a step finds depends only on the bounds).
- What is not simulation: the debug mode and drawer, the renderer, and objects of the
  application such as a ``wb.Picker`` (copy it along with the snapshot if it must go back too).

Restoring keeps handles meaningful: a body alive in the snapshot is valid again through its old
handles (even if it was destroyed since), a body made after the snapshot is stale, and a slot's
later bodies never reuse a generation an old handle holds. Constraints come back as the same
objects (a file makes new ones); one added since leaves the world. A snapshot taken at another
capacity reallocates the buffers at the snapshot's sizes.

Determinism: two runs of the same calls give bit-identical states (``state_hash``) when they use
the same warpbody and warp-lang versions (kernels are compiled by Warp for the host's CPU, so the
same CPU instruction set too) on the same device. On the CPU every launch runs its threads in
order, so every list and every accumulation has a fixed order. On CUDA the lists built by atomic
appends (the awake list, each color's constraint order, the dirty list) come in a varying order;
the kernels are written so the results do not depend on it (broadphase rows sorted by partner,
per-body updates, constraints of a color share no body), but that is untested on a GPU. Warp
1.20's ``wp.config.deterministic = wp.DeterministicMode.RUN_TO_RUN`` (set before the first world
is made) fixes the order of such atomics on one GPU architecture, at a cost; also untested here.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import uuid
import weakref
import zipfile
import zlib

import numpy as np
import warp as wp

from . import joints as _joints
from . import validation as _v
from .errors import InvalidArgumentError
from .handles import Body
from .shapes import (MAX_COMPOUND_CHILDREN, Box, Capsule, Compound, Cone, ConvexHull, Cylinder, Material, Plane, Sphere,
                     TriangleMesh, compound_of)

FORMAT = "warpbody-snapshot"
VERSION = 6  # 2: convex hulls (shape type 5; planes moved from 5 to 6); 3: compounds (7), triangle meshes (8);
# 4: compound children's own materials (an older warpbody would drop them); 5: each body's world index
# (World(worlds=...)); 6: the coloring's scatter cursor is gone (a scratch buffer; older files'
# is dropped); older files are read too
_READS = (1, 2, 3, 4, 5, 6)
SHAPE_TYPES = {cls.__name__: cls for cls in (Box, Sphere, Capsule, Cylinder, Cone, ConvexHull, Compound, TriangleMesh,
                                              Plane)}
_IDENTITIES = weakref.WeakKeyDictionary()  # World → the id its snapshots carry


def _substeps_setting(pipeline_host):
    """``World(solver_substeps=...)`` of a pipeline's host state: "auto", or the fixed count."""
    return "auto" if pipeline_host.get("auto_substeps") else int(pipeline_host["substeps"])


def _parts(world):
    """The stage owners whose state a snapshot holds, by name."""
    return {"bodies": world.bodies_storage, "contacts": world.contacts_buffers, "broadphase": world.broadphase,
            "graph": world.constraint_graph, "islands": world.islands, "interpolation": world.interpolation,
            "joints": world.joint_storage, "pipeline": world.pipeline}


def world_identity(world):
    """The id of ``world`` that its snapshots carry (made on first use, unique per world)."""
    ident = _IDENTITIES.get(world)
    if ident is None:
        ident = _IDENTITIES[world] = uuid.uuid4().hex
    return ident


class Snapshot:
    """A world's state at one moment: what ``world.save_state()`` returns and
    ``world.restore_state(snapshot)`` goes back to (warpbody/snapshot.py says what it holds).
    Its arrays are read-only copies; a snapshot may be restored any number of times."""

    def __init__(self, world_id, host, arrays, local_time, info):
        self._world_id, self._host, self._arrays = world_id, host, arrays
        self._local_time, self._info = float(local_time), info

    def __repr__(self):
        return (f"Snapshot(time={self.time:.6g}, step_count={self.step_count}, bodies={self.body_count}, "
                f"{self.nbytes / 1e6:.2f} MB)")

    @property
    def time(self):
        """[s] the world's simulated time when the snapshot was taken."""
        return float(self._host["pipeline"]["time"])

    @property
    def step_count(self):
        """The world's step count when the snapshot was taken."""
        return int(self._host["pipeline"]["step_count"])

    @property
    def body_count(self):
        """Live bodies in the snapshot."""
        b = self._host["bodies"]
        return int(b["high_water"]) - len(b["free"]) - len(b["released"])

    @property
    def capacity(self):
        """Body slots of the world when the snapshot was taken (restoring reallocates to it)."""
        return int(self._host["bodies"]["capacity"])

    @property
    def nbytes(self):
        """Bytes of buffer copies the snapshot holds."""
        return int(sum(x.nbytes for part in self._arrays.values() for x in part.values()))

    @property
    def buffers(self):
        """{"part/name": read-only numpy copy} of the device buffers it holds (e.g.
        "bodies/position"; per-pair and per-point contact buffers up to the live pairs)."""
        return {f"{part}/{k}": x for part, arrays in self._arrays.items() for k, x in arrays.items()}

    def save(self, path):
        """Write the snapshot to one versioned file (see ``World.save``)."""
        _write(self, path)


# -- save and restore ------------------------------------------------------------------------------

def save_state(world):
    """A ``wb.Snapshot`` of everything that decides the next step: ``world.restore_state(snapshot)``
    goes back to it, and stepping on is bit-identical to the run that went on from here (what it
    holds and leaves out: warpbody/snapshot.py). On the CPU a copy of the buffers (the 4096-body
    islands: 6.6 MB, ~2 ms)."""
    sources = {name: {k: _source(*_entry(v)) for k, v in part.state_arrays().items()}
               for name, part in _parts(world).items()}
    arrays = _copy_out(sources)
    host = {name: part.state_host() for name, part in _parts(world).items()}
    info = {"warpbody": _version(), "warp": wp.config.version, "device": str(world.device)}
    return Snapshot(world_identity(world), host, arrays, world.local_time, info)


def restore_state(world, snapshot):
    """Put ``world`` back in the state of ``snapshot`` (a ``save_state()`` snapshot of this world,
    or the path of a file ``save()`` wrote from it); returns the snapshot's ``local_time``, which
    the world keeps. A snapshot of another world, or a bad file, raises InvalidArgumentError and
    leaves the world unchanged."""
    if isinstance(snapshot, (str, os.PathLike)):
        snapshot = _decode(*_read(snapshot), world)
    if not isinstance(snapshot, Snapshot):
        raise InvalidArgumentError(f"restore_state takes a wb.Snapshot (world.save_state()) or the path of a "
                                   f"saved file, got {snapshot!r:.60}")
    if snapshot._world_id != world_identity(world):
        raise InvalidArgumentError("the snapshot is from another world: a world restores only its own snapshots "
                                   "(wb.load_world(path) makes a new world from a saved file)")
    host, arrays = snapshot._host, snapshot._arrays
    # (no substeps check: the setting is fixed at construction, and the only worlds sharing an id are a
    # world and those load_world made from its files, with its settings)
    _joints.JointStorage.check_state_host(host["joints"], world)
    # every check passed: now mutate
    parts = _parts(world)
    changed = {name: bool(parts[name].load_state_host(host[name]))
               for name in ("bodies", "contacts", "broadphase", "graph", "islands", "interpolation")}
    changed["joints"] = bool(parts["joints"].load_state_host(host["joints"], world))
    for name, part in parts.items():
        targets = part.state_arrays()
        for k, x in arrays[name].items():
            _copy_in(_entry(targets[k])[0], x)
    world.broadphase.sync_tree(world.bodies_storage, rebuild=changed["broadphase"])
    world.pipeline.load_state_host(host["pipeline"], any(changed.values()))
    world.ray_caster.invalidate()
    return snapshot._local_time


def body_rows(world, snapshot):
    """(alive, generation, {field: (capacity, ...) numpy array}) of the bodies in ``snapshot``, a
    ``save_state()`` snapshot of ``world`` (``World.reset_worlds`` copies rows of it back)."""
    if not isinstance(snapshot, Snapshot):
        raise InvalidArgumentError(f"reset_worlds takes a wb.Snapshot (world.save_state()), got {snapshot!r:.60}")
    if snapshot._world_id != world_identity(world):
        raise InvalidArgumentError("the snapshot is from another world: a world resets from its own snapshots")
    b = snapshot._host["bodies"]
    return np.asarray(b["alive"], bool), np.asarray(b["generation"], np.uint32), snapshot._arrays["bodies"]


def save(world, path):
    """Write the world's state (``save_state()``) to one versioned file at ``path`` (a NumPy
    ``.npz`` archive with a checksum; shapes by kind and parameters, constraints by class and
    parameters). ``wb.load_world(path)`` makes a new world from it; ``world.restore_state(path)``
    takes this world back to it."""
    _write(save_state(world), path)


def load_world(path, device="cpu", use_graph=None):
    """A new ``wb.World`` in the state ``world.save(path)`` wrote: stepping it on is bit-identical
    to stepping the saved world on (with the same warpbody and warp-lang versions, on the same
    device kind). A truncated, corrupted or wrong-version file raises InvalidArgumentError naming
    the problem."""
    from .world import World  # the world imports this module

    meta, entries = _read(path)
    try:
        p, b = meta["host"]["pipeline"], meta["host"]["bodies"]
        gravity = entries["h/pipeline/gravity"]
        kwargs = dict(solver_substeps=_substeps_setting(p), initial_capacity=int(b["capacity"]),
                      sleeping=bool(p["sleeping"]), worlds=int(b.get("num_worlds", 1)))
    except (KeyError, TypeError, ValueError) as e:
        raise InvalidArgumentError(f"snapshot file {os.fspath(path)}: malformed ({type(e).__name__}: {e})") from e
    world = World(gravity=gravity, device=device, use_graph=use_graph, **kwargs)
    snapshot = _decode(meta, entries, world, path)
    snapshot._world_id = world_identity(world)  # the new world adopts it
    world.restore_state(snapshot)
    return world


def state_hash(world):
    """A stable hash (32 hex digits, BLAKE2b) of every live body's slot, pose, velocities and
    activation state, bit for bit: equal states hash equal in any process on any machine, and a
    difference in the last bit of one velocity changes it."""
    st = world.bodies_storage
    idx = st.live_indices()
    h = hashlib.blake2b(digest_size=16)
    h.update(idx.astype("<i4").tobytes())
    for name in ("position", "rotation", "linear_velocity", "angular_velocity"):
        h.update(np.ascontiguousarray(st.arrays[name].numpy()[idx], dtype="<f4").tobytes())
    h.update(np.ascontiguousarray(st.activation_state.numpy()[idx], dtype="<i4").tobytes())
    return h.hexdigest()


def _entry(v):
    """(array, leading entries that carry state or None) of a ``state_arrays()`` value."""
    return v if isinstance(v, tuple) else (v, None)


def _source(a, n=None):
    """The host view (CPU) or copy (CUDA) of buffer ``a``'s first ``n`` entries (None: all)."""
    x = a.numpy()
    return x if n is None else x[:n]


def _copy_out(sources):
    """Read-only copies of {part: {name: array}}, laid out in one block: one allocation, which
    the allocator reuses from one snapshot to the next (many small ones would be returned to the
    system and faulted in again: every other save of the 4096-body islands took 10 ms, not 2)."""
    offsets, total = [], 0
    for part in sources.values():
        for x in part.values():
            offsets.append(total)
            total += -(-x.nbytes // 64) * 64  # 64-byte aligned
    block = np.empty(total, dtype=np.uint8)
    out, k = {}, 0
    for name, part in sources.items():
        out[name] = {}
        for key, x in part.items():
            y = block[offsets[k]: offsets[k] + x.nbytes].view(x.dtype).reshape(x.shape)
            np.copyto(y, x)
            y.flags.writeable = False
            out[name][key] = y
            k += 1
    return out


def _copy_in(a, x):
    if a.device.is_cpu:
        a.numpy()[: len(x)] = x
    elif len(x) == a.shape[0]:
        a.assign(x)
    else:
        wp.copy(a, wp.array(x, dtype=a.dtype, device=a.device), count=len(x))


def _version():
    from . import __version__

    return __version__


# -- the file ---------------------------------------------------------------------------------------
# One .npz archive: "header" (JSON: format, version), "meta" (JSON: the world id, the host
# bookkeeping that is not an array, shapes, constraints), "checksum" (BLAKE2b of all of it), the
# buffers as "a/<part>/<name>" and host arrays as "h/<part>/<name>".

def _write(snapshot, path):
    path = _v.path(path, "path", folder_must_exist=True)  # before anything is encoded
    entries, meta_host = {}, {}
    for part, host in snapshot._host.items():
        out = meta_host[part] = {}
        for k, v in host.items():
            if part == "bodies" and k == "shapes":
                out[k], entries["h/bodies/shape_index"], entries["h/bodies/hull_index"], \
                    entries["h/bodies/compound_index"] = _encode_shapes(v, host["hulls"], host["compounds"])
            elif part == "bodies" and k in ("hulls", "compounds"):
                continue  # with the shapes
            elif part == "joints" and k == "constraints":
                out[k] = [_encode_constraint(r) for r in v]
            elif isinstance(v, np.ndarray):
                entries[f"h/{part}/{k}"] = v
            else:
                out[k] = v
    for part, arrays in snapshot._arrays.items():
        for k, x in arrays.items():
            entries[f"a/{part}/{k}"] = x
    header = json.dumps({"format": FORMAT, "version": VERSION}).encode()
    meta = json.dumps({"world": snapshot._world_id, "local_time": snapshot._local_time, "info": snapshot._info,
                       "host": meta_host}, sort_keys=True, default=_json_value).encode()
    entries["header"] = np.frombuffer(header, np.uint8)
    entries["meta"] = np.frombuffer(meta, np.uint8)
    entries["checksum"] = np.frombuffer(_checksum(entries), np.uint8)
    path = os.fspath(path)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:  # written whole, then renamed: a crash leaves no half file at path
        np.savez(f, **entries)
    os.replace(tmp, path)


def _json_value(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"{type(v).__name__} is not JSON serializable")


def _checksum(entries):
    h = hashlib.blake2b(digest_size=32)
    for name in sorted(n for n in entries if n != "checksum"):
        x = np.ascontiguousarray(entries[name])
        h.update(f"{name}|{x.dtype.str}|{x.shape}|".encode())
        h.update(x.tobytes())
    return h.digest()


def _encode_shapes(shapes, hulls, compounds):
    """(the distinct shapes as {"type", parameters}, each slot's index into them or -1, each hull
    row's and each compound row's index into them). A hull is kept by its points (its hull is
    computed again on load, to the same bits), a compound by its children: each one's index into
    the shapes (an earlier entry) and its transform."""
    specs, seen = [], {}

    def spec_of(s):
        by_id = isinstance(s, (ConvexHull, Compound, TriangleMesh))
        key = (type(s).__name__, id(s)) if by_id else (type(s).__name__, dataclasses.astuple(s))
        if key not in seen:
            if isinstance(s, Compound):
                kids = [{"shape": spec_of(c), "origin": np.asarray(p).tolist(), "rotation": np.asarray(q).tolist(),
                         **({} if m is None else {"material": [m.friction, m.restitution]})}
                        for (c, p, q), m in zip(s.children, s.materials)]
                seen[key] = len(specs)
                specs.append({"type": key[0], "children": kids, **{
                    k: np.asarray(v).tolist() for k, v in (("center_of_mass", s.center_of_mass),
                                                          ("principal_axes", s.principal_axes),
                                                          ("masses", s.masses)) if v is not None}})
                return seen[key]
            seen[key] = len(specs)
            if isinstance(s, TriangleMesh):
                specs.append({"type": key[0], "vertices": np.asarray(s.points).tolist(),
                              "indices": np.asarray(s.triangles).tolist()})
            elif isinstance(s, ConvexHull):
                specs.append({"type": key[0], "points": np.asarray(s.points).tolist(), "center_of_mass":
                              None if s.center_of_mass is None else np.asarray(s.center_of_mass).tolist()})
            else:
                specs.append({"type": key[0], **dataclasses.asdict(s)})
        return seen[key]

    index = np.array([-1 if s is None else spec_of(s) for s in shapes], np.int32)
    return (specs, index, np.array([spec_of(h) for h in hulls], np.int32),
            np.array([spec_of(c) for c in compounds], np.int32))


def _decode_shape(spec, before):
    """The shape of one entry; ``before``: the entries decoded so far (a compound's children)."""
    cls = SHAPE_TYPES.get(spec.get("type"))
    if cls is None:
        raise InvalidArgumentError(f"unknown shape type {spec.get('type')!r}")
    if cls is Compound:
        if not 1 <= len(spec["children"]) <= MAX_COMPOUND_CHILDREN:
            raise ValueError(f"a compound of {len(spec['children'])} children")
        kids, materials = [], []
        for c in spec["children"]:
            i = c["shape"]
            if not (isinstance(i, int) and 0 <= i < len(before)) or isinstance(before[i], (Compound, TriangleMesh, Plane)):
                raise ValueError(f"a compound's child names shape {i!r}, not an earlier convex one")
            _joints.Transform(c["origin"], c["rotation"])  # validates
            kids.append((before[i], c["origin"], c["rotation"]))
            m = c.get("material")  # (absent: the body's)
            materials.append(None if m is None else Material(*m))
        com, axes = spec.get("center_of_mass"), spec.get("principal_axes")  # (absent: the solid's)
        if axes is not None:
            _v.quat(axes, "a compound's principal_axes")  # validates; the saved bits are kept
        masses = spec.get("masses")  # (absent: by volume)
        if masses is not None:
            masses = _v.batch(masses, len(kids), None, "a compound's masses")
            if not np.all(masses > 0.0):
                raise ValueError("a compound's masses must be > 0")
        return compound_of(kids, None if com is None else _v.vec3(com, "a compound's center_of_mass"), axes, materials,
                           masses)
    params = {k: v for k, v in spec.items() if k != "type"}
    shape = cls(**params)  # validates
    if cls in (ConvexHull, TriangleMesh):
        return shape
    for f in dataclasses.fields(cls):  # the exact values (a plane's normal is not normalized again)
        v = params[f.name]
        object.__setattr__(shape, f.name, tuple(float(x) for x in v) if isinstance(v, list) else float(v))
    return shape


def _check_shape_rows(shapes, hulls, compounds, bodies):
    """Each live slot's shape type is its shape's, and a hull's or compound's row names it (a file
    that disagrees would have the kernels read another shape's parameters or past the rows)."""
    types = np.asarray(bodies["shape_type"]).reshape(-1)
    params = np.asarray(bodies["shape_params"]).reshape(len(types), -1)
    for i, shape in enumerate(shapes):
        if shape is None:
            continue
        if i >= len(types) or int(types[i]) != shape.type_id:
            raise ValueError(f"slot {i}: its shape type does not match its shape {type(shape).__name__}")
        if isinstance(shape, ConvexHull):
            row = float(params[i, 3])
            if not (row.is_integer() and 0 <= row < len(hulls)) or hulls[int(row)] is not shape:
                raise ValueError(f"slot {i}: its hull row {row} does not name its hull")
        if isinstance(shape, (Compound, TriangleMesh)):
            row = float(params[i, 3])
            if not (row.is_integer() and 0 <= row < len(compounds)) or compounds[int(row)] is not shape:
                raise ValueError(f"slot {i}: its compound row {row} does not name its compound")


def _encode_constraint(rec):
    out = {"type": rec["type"], "max_force": rec["max_force"], "disable_collisions": rec["disable_collisions"]}
    for side in ("body_a", "body_b"):
        b = rec[side]
        out[side] = None if b is None else [b.index, b.generation]
    for k in _joints.RECORD_SHAPES:
        out[k] = np.asarray(rec[k], dtype=np.float64).tolist()
    return out


def _read(path):
    """(meta, entries) of a snapshot file, its format, version and checksum checked."""
    path = _v.path(path, "path")
    where = f"snapshot file {path}"
    try:
        with open(path, "rb") as f:
            magic = f.read(4)
    except OSError as e:
        raise InvalidArgumentError(f"{where}: cannot be read ({e})") from e
    if magic != b"PK\x03\x04":
        raise InvalidArgumentError(f"{where}: not a warpbody snapshot (not an .npz archive)")
    try:  # our own file object: numpy leaves the one it opens unclosed when the zip is corrupted
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            if "header" not in z.files:
                raise InvalidArgumentError(f"{where}: not a warpbody snapshot (no header)")
            header = json.loads(bytes(z["header"]).decode())
            if not isinstance(header, dict) or header.get("format") != FORMAT:
                raise InvalidArgumentError(f"{where}: not a warpbody snapshot (format {header!r:.60})")
            if header.get("version") not in _READS:
                raise InvalidArgumentError(f"{where}: written in snapshot format version {header.get('version')!r}; "
                                           f"this warpbody reads versions {', '.join(map(str, _READS))}")
            entries = {name: z[name] for name in z.files}
    except InvalidArgumentError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError, KeyError, UnicodeDecodeError) as e:
        raise InvalidArgumentError(f"{where}: truncated or corrupted ({type(e).__name__}: {e})") from e
    if "checksum" not in entries or bytes(entries["checksum"]) != _checksum(entries):
        raise InvalidArgumentError(f"{where}: corrupted (checksum mismatch)")
    try:
        meta = json.loads(bytes(entries["meta"]).decode())
    except (KeyError, ValueError, UnicodeDecodeError) as e:
        raise InvalidArgumentError(f"{where}: corrupted (meta: {e})") from e
    if header["version"] == 1 and "h/bodies/hull_index" not in entries:  # before hulls, a plane's type was 5
        st = entries.get("a/bodies/shape_type")
        if st is not None:
            entries["a/bodies/shape_type"] = np.where(st == 5, 6, st).astype(st.dtype)
    if header["version"] < 3:  # before compounds every pair was between the bodies' own shapes: children (0, 0)
        for name, like in (("pair_children", "pairs"), ("prev_pair_children", "prev_pairs")):
            if f"a/contacts/{like}" in entries and f"a/contacts/{name}" not in entries:
                entries[f"a/contacts/{name}"] = np.zeros_like(entries[f"a/contacts/{like}"])
    if header["version"] < 5 and "a/bodies/position" in entries and "a/bodies/world" not in entries:
        entries["a/bodies/world"] = np.zeros(len(entries["a/bodies/position"]), np.int32)  # one world: 0
    if header["version"] < 5 and "a/bodies/position" in entries and "a/bodies/world_rank" not in entries:
        entries["a/bodies/world_rank"] = np.zeros(len(entries["a/bodies/position"]), np.int32)
    if header["version"] < 6:
        entries.pop("a/graph/color_cursor", None)
    return meta, entries


def _decode(meta, entries, world, path=""):
    """The Snapshot of a file's (meta, entries) for ``world``: shapes, handles and constraint
    objects made, every buffer checked against the world's. Changes nothing."""
    where = f"snapshot file {os.fspath(path)}" if path else "snapshot file"
    try:
        host = {part: dict(values) for part, values in meta["host"].items()}
        arrays = {part: {} for part in host}
        for name, x in entries.items():
            kind, _, rest = name.partition("/")
            if kind in ("a", "h"):
                part, _, key = rest.partition("/")
                (arrays[part] if kind == "a" else host[part])[key] = x
        b = host["bodies"]
        worlds = int(b.setdefault("num_worlds", 1))
        if worlds != world.num_worlds:
            raise InvalidArgumentError(f"it holds {worlds} worlds, this World has {world.num_worlds}")
        specs = []
        for spec in b["shapes"]:
            specs.append(_decode_shape(spec, specs))
        index = np.asarray(b.pop("shape_index"), dtype=np.int64)
        if index.shape != (int(b["capacity"]),) or np.any(index < -1) or np.any(index >= len(specs)):
            raise ValueError("the shape index does not fit the slots")
        b["shapes"] = [None if i < 0 else specs[i] for i in index.tolist()]
        hull_index = np.asarray(b.pop("hull_index", []), dtype=np.int64).reshape(-1)  # (none before hulls)
        if np.any(hull_index < 0) or np.any(hull_index >= len(specs)) or \
                any(not isinstance(specs[i], ConvexHull) for i in hull_index.tolist()):
            raise ValueError("the hull rows do not name hulls")
        b["hulls"] = [specs[i] for i in hull_index.tolist()]
        if len(set(hull_index.tolist())) != len(hull_index):
            raise ValueError("a hull has two rows")
        compound_index = np.asarray(b.pop("compound_index", []), dtype=np.int64).reshape(-1)  # (none before 3)
        if np.any(compound_index < 0) or np.any(compound_index >= len(specs)) or \
                any(not isinstance(specs[i], (Compound, TriangleMesh)) for i in compound_index.tolist()) or \
                len(set(compound_index.tolist())) != len(compound_index):
            raise ValueError("the compound rows do not name compounds, once each")
        b["compounds"] = [specs[i] for i in compound_index.tolist()]
        _check_shape_rows(b["shapes"], b["hulls"], b["compounds"], arrays["bodies"])
        records = []
        for rec in host["joints"]["constraints"]:
            rec = dict(rec)
            for side in ("body_a", "body_b"):
                rec[side] = None if rec[side] is None else Body(world, int(rec[side][0]), int(rec[side][1]))
            if rec["body_a"] is None:
                raise ValueError("a constraint without body_a")
            _joints.constraint_from_record(rec)
            records.append(rec)
        host["joints"]["constraints"] = records
        _check_buffers(world, arrays)
        return Snapshot(meta["world"], host, arrays, float(meta["local_time"]), meta.get("info", {}))
    except InvalidArgumentError as e:
        raise InvalidArgumentError(f"{where}: {e}") from e
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise InvalidArgumentError(f"{where}: malformed ({type(e).__name__}: {e})") from e


def _check_buffers(world, arrays):
    """Every buffer the world's stages hold is in the file with their dtype and element shape."""
    for part, owner in _parts(world).items():
        targets = {k: _entry(v)[0] for k, v in owner.state_arrays().items()}
        if set(targets) != set(arrays.get(part, {})):
            raise ValueError(f"the {part} buffers differ: {sorted(set(targets) ^ set(arrays.get(part, {})))}")
        for k, a in targets.items():
            x = arrays[part][k]
            probe = wp.zeros((0,) + tuple(a.shape[1:]), dtype=a.dtype, device="cpu").numpy()
            if x.dtype != probe.dtype or x.ndim != probe.ndim or (a.ndim == 1 and x.shape[1:] != probe.shape[1:]):
                raise ValueError(f"buffer {part}/{k}: {x.dtype}{x.shape} does not fit {probe.dtype}, {probe.shape[1:]}")
