"""USD import: load_usd builds a World from a UsdPhysics scene; validate_usd runs usd-core's validators."""

import math
import os
import warnings
from dataclasses import dataclass

import numpy as np

from .. import quat
from .. import validation as _v
from ..bodies import DEFAULT_FRICTION, DEFAULT_RESTITUTION
from ..errors import InvalidArgumentError, WarpbodyWarning
from ..shapes import Box, Capsule, Cone, ConvexHull, Cylinder, Plane, Sphere, TriangleMesh
from .common import _DEG, _Y_TO_Z, _pxr
from .filters import apply_filtered_pairs, collision_filters
from .joints import _build_joints, _check_joints
from .mass import collider_masses, mass_frame, mass_of, warn_mass_frame, with_center_of_mass
from .report import warn_unhonoured


# ---------------------------------------------------------------------------------------------
# validation
def validate_usd(path_or_stage):
    """Run usd-core's validators (every registered UsdValidation validator) on a stage or file.

    Returns the list of error messages (empty: the stage passed). On a usd-core without
    UsdValidation, raises ImportError rather than passing silently."""
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    try:
        from pxr import UsdValidation
    except ImportError as e:  # pragma: no cover - usd-core < 24.11
        raise ImportError("validate_usd needs a usd-core with UsdValidation (>= 24.11)") from e
    stage = path_or_stage
    if not isinstance(stage, Usd.Stage):
        stage = _open_stage(path_or_stage, "path_or_stage")
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors
            if e.GetType() == UsdValidation.ValidationErrorType.Error]


def _open_stage(path, name="path"):
    """The stage of the file as it is on disk now (not a stale copy another stage holds open);
    ``name``: the argument, for the messages."""
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    path = _v.path(path, name)
    if not os.path.isfile(path):
        raise InvalidArgumentError(f"{name}: USD file {path!r} does not exist")
    try:
        layer = Sdf.Layer.FindOrOpen(path)
        if layer is not None and layer.dirty:  # someone's unsaved edits: read the file beside them
            layer = Sdf.Layer.OpenAsAnonymous(path)
        elif layer is not None:
            layer.Reload()  # a layer already open is re-read if the file changed (a new save())
        stage = Usd.Stage.Open(layer) if layer is not None else None
    except Exception as e:  # a Tf error: not a USD layer
        raise InvalidArgumentError(f"{name}: cannot open {path!r} as a USD stage: {e}") from e
    if stage is None:
        raise InvalidArgumentError(f"{name}: cannot open {path!r} as a USD stage")
    return stage


def load_usd(path, device="cpu", time=None, **world_kwargs):
    """Build a World from a UsdPhysics scene; returns ``(world, bodies)``.

    ``bodies`` maps prim path (str) → Body handle: the rigid body's prim for dynamic bodies, the
    collision prim for static colliders (UsdPhysics has no body prim for those; for a recorder's
    file that is ``recorder.geometry_path(body)``). The stage is parsed by usd-core's UsdPhysics
    utilities; poses and velocities are read at ``time`` (a time code; default the stage's start
    time code). Bodies invisible at that time (created later or destroyed before, in a recording)
    are left out.

    Reads: the PhysicsScene's gravity (into ``World(gravity=...)`` unless given), rigid bodies
    (pose, velocities, mass via ``RigidBodyAPI.ComputeMassProperties``: mass, else density × volume),
    colliders (Cube → Box, Sphere, Capsule, Cylinder and Cone with any axis (a cone's body origin is its
    centroid, half a half height from its prim's origin away from the apex), Plane, a one-quad Mesh → Plane,
    a Mesh by its physics:approximation (``_mesh_shape``: convexHull → ConvexHull, whose body origin and
    axes are its centroid and principal axes; boundingCube / boundingSphere → Box / Sphere; any scale)),
    physics materials (dynamic friction, restitution) and displayColor. Lengths and masses are
    scaled to metres and kilograms; a z-up stage is turned into warpbody's y-up frame. Inertia is
    recomputed from the shape and mass (uniform solid), as ``create_bodies`` does.
    PhysicsCollisionGroups (filteredGroups, invertFilteredGroups, mergeGroup) become the bodies'
    collision group and mask bits (warpbody/usd/filters.py); PhysicsFilteredPairsAPI pairs ignore
    each other (Body.set_ignore_collision_check). MassAPI's centerOfMass, principalAxes and
    diagonalInertia warn unless they are unset or what warpbody uses anyway. A doubleSided one-quad mesh
    becomes the plane facing the stage's up axis; startsAsleep bodies start ISLAND_SLEEPING. Every
    UsdPhysics attribute is classified in report.py (honoured, warns, raises); the ones that warn
    are reported by prim and attribute. Raises InvalidArgumentError (naming the prim) for what warpbody cannot simulate: a missing file,
    unsupported or non-uniformly scaled geometry, a plane among a body's colliders, kinematic bodies.
    A body's one collider may sit anywhere in it (the body goes to the collider's solid); several
    colliders make a wb.Compound (``_compound_row``).

    Joints (the parser's spherical, revolute, prismatic, fixed and generic D6 joints) become
    constraints added in stage order: spherical → PointToPointConstraint, revolute → Hinge,
    prismatic → Slider (a Y or Z axis turns both frames so that it is their x), fixed → Fixed,
    generic → Generic6DofConstraint with a limit per LimitAPI (low > high: locked at 0; ±inf: free;
    one-sided linear limits closed at ``LIMIT_INFINITY``, angular ones clamped to ±π), between the
    loaded bodies; physics:collisionEnabled False (UsdPhysics' default) disables the linked pair's
    collisions. A side with no body is the world, unless its relationship targets a static
    collider that was loaded (then the joint holds on to that static body). warpbody's body a must
    be a body: when only body1 is one, the sides are swapped and the limits mirrored (exact for the
    presets; a warning says when it is not, see ``_mirror_is_exact``). warpbody's own attributes
    (warpbody:constraintType, stopCfm, stopErp, maxForce) restore the class and parameters. Joints
    with jointEnabled False are skipped; joints on a body not alive at ``time`` are skipped with a
    warning. A recording's joints are those at its end (they are not time-sampled), so loading an
    earlier time may start them unsatisfied. Drives (UsdPhysics.DriveAPI) become ``set_drive``
    on their axes, in SI units and radians (a joint whose body0 is the world: mirrored with it).
    Distance and custom joints, a drive a joint's schema does not carry (on a spherical or fixed
    joint, "linear" on a revolute one, ...) or on a locked axis, cone limits and breakable joints
    raise InvalidArgumentError naming the prim.
    """
    from ..world import World

    reader = StageReader(_open_stage(path), time)
    desc = reader.parse()
    if "gravity" not in world_kwargs and desc.get("Scene"):
        world_kwargs["gravity"] = reader.gravity(desc["Scene"][0][1])
    _check_joints(desc, reader.stage)
    warn_unhonoured(reader.stage)
    shapes = _colliders(reader, desc)
    rows = _body_rows(reader, desc, shapes)
    world = World(device=device, **world_kwargs)
    loaded = _create_bodies(reader, desc, world, rows, collision_filters(reader.stage, desc, shapes, rows))
    _put_to_sleep(reader, desc, world, loaded)
    apply_filtered_pairs(reader.stage, world, loaded.handles)
    _build_joints(reader, desc, world, loaded)
    return world, loaded.handles


class StageReader:
    """The stage being loaded, read at one time code in warpbody's units and y-up frame: what the
    loading steps (bodies, colliders, joints) share."""

    def __init__(self, stage, time=None):
        Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
        self.stage = stage
        if time is None:
            time = Usd.TimeCode(stage.GetStartTimeCode()) if stage.HasAuthoredTimeCodeRange() else Usd.TimeCode.Default()
        elif not isinstance(time, Usd.TimeCode):
            time = Usd.TimeCode(_v.scalar(time, "time"))
        self.time = time
        self.L = float(UsdGeom.GetStageMetersPerUnit(stage))  # metres per stage unit
        self.M = float(UsdPhysics.GetStageKilogramsPerUnit(stage))  # kilograms per stage unit
        # stage frame → warpbody's y-up frame
        self.to_y = (quat.conj(_Y_TO_Z) if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
                     else np.array([0.0, 0.0, 0.0, 1.0]))
        self._xcache = UsdGeom.XformCache(time)
        # create in stage order (for a recording: slot order, so the solver visits pairs alike)
        self.order = {str(prim.GetPath()): k for k, prim in enumerate(stage.Traverse())}

    def parse(self):
        """usd-core's UsdPhysics parse of the whole stage: {kind name: [(prim path, desc), ...]}."""
        Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
        # usd-core 26.08 renamed LoadUsdPhysicsFromRange (now deprecated) to this
        parse = (getattr(UsdPhysics, "UsdPhysicsLoadStageFromPrimRange", None)
                 or getattr(UsdPhysics, "LoadUsdPhysicsFromRange", None))
        if parse is None:  # pragma: no cover - usd-core older than the parsing utilities (2025)
            raise ImportError("load_usd needs a usd-core with UsdPhysics' parsing utilities "
                              "(UsdPhysics.LoadUsdPhysicsFromRange)")
        parsed = parse(self.stage, [Sdf.Path.absoluteRootPath])
        desc = {}
        for kind, (paths, descs) in parsed.items():
            desc[kind.name if hasattr(kind, "name") else str(kind)] = list(zip([str(p) for p in paths], descs))
        return desc

    def gravity(self, scene_desc):
        """The PhysicsScene's gravity [m/s²] in warpbody's frame (unauthored: 9.81 down the up axis)."""
        d = np.array(scene_desc.gravityDirection, dtype=np.float64)
        if np.linalg.norm(d) < 1e-9:  # unauthored: down the stage's up axis
            d = quat.rotate(quat.conj(self.to_y), [0.0, -1.0, 0.0])
        mag = float(scene_desc.gravityMagnitude)
        mag = 9.81 if not math.isfinite(mag) or mag < 0 else mag * self.L
        return quat.rotate(self.to_y, d / np.linalg.norm(d)) * mag

    def world_pose(self, prim_path):
        """(position [m], rotation (x, y, z, w)) of a prim in warpbody's world frame, scale removed."""
        m = self._xcache.GetLocalToWorldTransform(self.stage.GetPrimAtPath(prim_path))
        t = np.array(m.ExtractTranslation(), dtype=np.float64) * self.L
        r = m.RemoveScaleShear().ExtractRotationQuat()
        q = np.array([*r.GetImaginary(), r.GetReal()], dtype=np.float64)
        q /= np.linalg.norm(q)
        return quat.rotate(self.to_y, t), quat.mul(self.to_y, q)

    def world_scale(self, prim_path):
        """The scale of a prim's local-to-world transform along its own axes (shear left out)."""
        Gf = _pxr()[0]
        m = self._xcache.GetLocalToWorldTransform(self.stage.GetPrimAtPath(prim_path))
        return np.array(Gf.Transform(m).GetScale(), dtype=np.float64)

    def alive(self, prim_path):
        """Whether the prim is visible at the time code (a recording's bodies come and go)."""
        UsdGeom = _pxr()[3]
        return (UsdGeom.Imageable(self.stage.GetPrimAtPath(prim_path)).ComputeVisibility(self.time)
                != UsdGeom.Tokens.invisible)


@dataclass
class LoadedBodies:
    """What the body step of load_usd made, for the joint step."""

    handles: dict  # body key (prim path) → Body
    poses: dict  # body key → (position, rotation) as created
    statics: list  # the keys of static bodies


_SUPPORTED_SHAPES = {"CubeShape", "SphereShape", "CapsuleShape", "CylinderShape", "ConeShape", "PlaneShape",
                     "MeshShape"}


def _colliders(reader, desc):
    """collider path → (Shape, local rotation offset (x, y, z, w), shape desc, the body origin in the
    collider prim's frame [m])."""
    for kind, items in desc.items():
        if kind.endswith("Shape") and kind not in _SUPPORTED_SHAPES and items:
            raise InvalidArgumentError(f"load_usd: {items[0][0]}: {kind} colliders are not supported "
                                       "(box, sphere, capsule, cylinder, cone, plane)")
    shapes = {}
    for kind in _SUPPORTED_SHAPES:
        for p, sd in desc.get(kind, []):
            if not sd.collisionEnabled:
                raise InvalidArgumentError(f"load_usd: {p}: a disabled collider cannot be simulated")
            shapes[p] = _shape_from_desc(reader.stage, kind, p, sd, reader.L, reader.time)
    return shapes


def _body_rows(reader, desc, shapes):
    """One row per body to create, in stage order: (key, shape, mass, pos, rot, lin, ang, its first
    collider's path, every collider's). Rigid bodies alive at the time code, then the static colliders."""
    from ..joints import Transform

    UsdPhysics = _pxr()[4]
    L = reader.L
    rows = []
    claimed = set()  # the colliders of disabled bodies (static compounds)
    for p, rb in desc.get("RigidBody", []):
        if not reader.alive(p):
            continue
        if rb.kinematicBody:
            raise InvalidArgumentError(f"load_usd: {p}: kinematic bodies are not supported")
        cols = [str(c) for c in rb.collisions]
        if not cols and not rb.rigidBodyEnabled:  # the parser leaves a disabled body's colliders unattached
            cols = sorted((c for c, v in shapes.items() if not str(v[2].rigidBody) and _body_of(reader.stage, c) == p),
                          key=lambda c: reader.order.get(c, len(reader.order)))
            claimed.update(cols)
        if not cols:
            raise InvalidArgumentError(f"load_usd: {p}: a rigid body needs a collider, found none")
        prim = reader.stage.GetPrimAtPath(p)
        if len(cols) > 1:  # (the children in stage order, whatever order the parser lists them in)
            cols.sort(key=lambda c: reader.order.get(c, len(reader.order)))
            rows.append(_compound_row(reader, p, prim, rb, cols, shapes, _material_table(desc),
                                      _material_densities(desc)))
            continue
        shape, offset, sd, centre = shapes[cols[0]]
        pos, rot = reader.world_pose(p)
        local, turn = _collider_frame(reader, cols[0], pos, rot)  # the collider's frame in the body's
        lin, ang = _velocities(reader, prim)
        framed = inertia = None
        if not rb.rigidBodyEnabled:
            mass, lin, ang = 0.0, np.zeros(3), np.zeros(3)
        else:
            if isinstance(shape, Plane):
                raise InvalidArgumentError(f"load_usd: {p}: a plane collider must be static")
            mass = mass_of(UsdPhysics.RigidBodyAPI(prim), shapes, L, reader.M, p)
            child = (shape, Transform(local + quat.rotate(turn, centre), quat.mul(turn, offset)))
            framed, inertia, honoured = _framed(p, prim, [child], mass, reader)
            warn_mass_frame(prim, shapes, mass, L, reader.M, honoured)
        if framed is not None and inertia is None and isinstance(shape, (Box, ConvexHull)):
            # only the centre moved: a lone box or hull becomes the hull with that centre of mass
            com = np.asarray(framed.center_of_mass, dtype=np.float64)  # (mass_frame's, in the body prim's frame)
            shape = with_center_of_mass(shape, quat.rotate(quat.conj(turn), com - local), centre)  # (collider frame)
            offset, centre = np.asarray(shape.rotation, dtype=np.float64), np.asarray(shape.center, dtype=np.float64)
        elif framed is not None:
            shape = framed
            pos, rot = framed.body_pose(pos, rot)
            rows.append((p, shape, mass, pos, rot, lin, ang, cols[0], tuple(cols), inertia))
            continue
        # the body's origin goes to the solid's centre of mass, wherever its collider sits in the prim
        pos = pos + quat.rotate(rot, local + quat.rotate(turn, centre))
        rot = quat.mul(rot, quat.mul(turn, offset))
        rows.append((p, shape, mass, pos, rot, lin, ang, cols[0], tuple(cols), None))
    for p, (shape, offset, sd, centre) in shapes.items():
        if str(sd.rigidBody) or not reader.alive(p) or p in claimed:
            continue  # a body's collider, done above
        pos, rot = reader.world_pose(p)  # a static collider's pose is its own prim's, at ``time``
        pos = pos + quat.rotate(rot, centre)
        rot = quat.mul(rot, offset)
        rows.append((p, shape, 0.0, pos, rot, np.zeros(3), np.zeros(3), p, (p,), None))
    rows.sort(key=lambda row: reader.order.get(row[0], len(reader.order)))
    return rows


def _body_of(stage, collider_path):
    """The path of the nearest prim at or above a collider that has RigidBodyAPI (None: none)."""
    UsdPhysics = _pxr()[4]
    prim = stage.GetPrimAtPath(collider_path)
    while prim and prim.IsValid():
        if prim.HasAPI(UsdPhysics.RigidBodyAPI):
            return str(prim.GetPath())
        prim = prim.GetParent()
    return None


def _collider_frame(reader, collider, body_position, body_rotation):
    """(position [m], rotation) of a collider prim's frame in its body's (at ``body_position``,
    ``body_rotation``), from the two prims' world transforms in doubles, scale removed (the shapes'
    lengths carry it). A far body's collider is off by round-off of its distance (5 mm at 2.6e13 m),
    which is no offset."""
    cp, cq = reader.world_pose(collider)
    back = quat.conj(body_rotation)
    local = quat.rotate(back, cp - body_position)
    if np.linalg.norm(local) <= 1e-6 + 1e-12 * float(np.linalg.norm(body_position)):
        local = np.zeros(3)
    turn = quat.mul(back, cq)
    if abs(abs(turn[3]) - 1.0) <= 1e-9:
        turn = np.array([0.0, 0.0, 0.0, 1.0])
    return local, turn / np.linalg.norm(turn)


def _velocities(reader, prim):
    """The body's physics:velocity / angularVelocity [m/s, rad/s, world]: they live in the body's
    parent frame (deg/s for angular)."""
    UsdPhysics = _pxr()[4]
    api = UsdPhysics.RigidBodyAPI(prim)
    parent_q = reader.world_pose(str(prim.GetParent().GetPath()))[1] if prim.GetParent() else reader.to_y
    lin = _attr_vec(api.GetVelocityAttr(), reader.time) * reader.L
    ang = _attr_vec(api.GetAngularVelocityAttr(), reader.time) / _DEG
    lin, ang = quat.rotate(parent_q, lin), quat.rotate(parent_q, ang)
    return _at_most(lin, _v.MAX_SPEED), _at_most(ang, _v.MAX_SPEED)


def _compound_row(reader, p, prim, rb, cols, shapes, materials, densities):
    """The row of a rigid body with several colliders: a wb.Compound of them, each at its pose in the
    body prim's frame (``_collider_frame``); the body at the children's centre of mass. Its friction,
    restitution and color are its first collider's; where the colliders' physics materials differ,
    each child has its collider's (a wb.Material; ``materials``: _material_table's)."""
    from ..joints import Transform
    from ..shapes import Compound, Material

    UsdPhysics = _pxr()[4]
    L = reader.L
    bp, bq = reader.world_pose(p)
    bound = [_material_of(reader.stage, c) for c in cols]
    own = len(set(bound)) > 1  # the colliders' surfaces differ: each child keeps its own
    children = []
    for c, m in zip(cols, bound):
        shape, offset, sd, centre = shapes[c]
        if isinstance(shape, Plane):
            raise InvalidArgumentError(f"load_usd: {c}: a plane collider cannot be part of a body (a plane is "
                                       "a static collider of its own)")
        lp, lq = _collider_frame(reader, c, bp, bq)
        frame = Transform(lp + quat.rotate(lq, centre), quat.mul(lq, offset))
        if not own:
            children.append((shape, frame))
            continue
        try:
            children.append((shape, frame, Material(*materials.get(m, (DEFAULT_FRICTION, DEFAULT_RESTITUTION)))))
        except InvalidArgumentError as e:
            raise InvalidArgumentError(f"load_usd: {c}: its physics material {m}: {e}") from e
    shares = None
    if rb.rigidBodyEnabled:  # each collider's mass or density (UsdPhysics' MassAPI on a collider)
        density = {c: densities.get(m) for c, m in zip(cols, bound)}
        shares = collider_masses(reader.stage, prim, cols, shapes, L, reader.M, density)
    try:
        compound = Compound(children, masses=shares)
    except InvalidArgumentError as e:
        raise InvalidArgumentError(f"load_usd: {p}: its colliders as a compound: {e}") from e
    lin, ang = _velocities(reader, prim)
    inertia = None
    if not rb.rigidBodyEnabled:
        mass, lin, ang = 0.0, np.zeros(3), np.zeros(3)
    else:
        mass = mass_of(UsdPhysics.RigidBodyAPI(prim), shapes, L, reader.M, p)
        framed, inertia, honoured = _framed(p, prim, children, mass, reader, shares)
        compound = compound if framed is None else framed
        warn_mass_frame(prim, shapes, mass, L, reader.M, honoured)
    pos, rot = compound.body_pose(bp, bq)
    return (p, compound, mass, pos, rot, lin, ang, cols[0], tuple(cols), inertia)


def _framed(p, prim, children, mass, reader, masses=None):
    """mass.mass_frame for a body prim, its errors naming the prim."""
    try:
        return mass_frame(prim, children, mass, reader.L, reader.M, reader.world_scale(p), masses)
    except InvalidArgumentError as e:
        raise InvalidArgumentError(f"load_usd: {p}: its MassAPI frame: {e}") from e


def _create_bodies(reader, desc, world, rows, filters=(None, None)):
    """The rows as one create_bodies call, with their materials, display colors and collision
    filters (group, mask: filters.collision_filters')."""
    if not rows:
        return LoadedBodies({}, {}, [])
    table = _material_table(desc)
    keys, shp, mass, pos, rot, lin, ang, cols, _, given = (list(c) for c in zip(*rows))
    inertias = None  # (the same products create_bodies makes where MassAPI gave none)
    if any(x is not None for x in given):
        inertias = np.array([x if x is not None else (np.zeros(3) if m == 0.0 else s.principal_inertia(1.0) * m)
                             for x, s, m in zip(given, shp, mass)])
    mats = [_material_of(reader.stage, c) for c in cols]
    friction = [table.get(m, (DEFAULT_FRICTION, DEFAULT_RESTITUTION))[0] for m in mats]
    restitution = [table.get(m, (DEFAULT_FRICTION, DEFAULT_RESTITUTION))[1] for m in mats]
    colors = [_display_color(reader.stage, c, reader.time) for c in cols]
    rot = np.array(rot)
    rot /= np.linalg.norm(rot, axis=1, keepdims=True)
    arr = world.create_bodies(shp, masses=np.array(mass), positions=np.array(pos), rotations=rot,
                              colors=np.array(colors), friction=np.array(friction),
                              restitution=np.array(restitution), linear_velocities=np.array(lin),
                              angular_velocities=np.array(ang), collision_group=filters[0],
                              collision_mask=filters[1], inertias=inertias)
    return LoadedBodies(handles={k: arr[i] for i, k in enumerate(keys)},
                        poses={k: (pos[i], rot[i]) for i, k in enumerate(keys)},
                        statics=[k for k, m in zip(keys, mass) if m == 0.0])


def _material_table(desc):
    """{material prim path: (dynamic friction, restitution)} of the stage's physics materials."""
    return {p: (m.dynamicFriction, m.restitution) for p, m in desc.get("RigidBodyMaterial", [])}


def _material_densities(desc):
    """{material prim path: density (stage units; None where not authored)} of its physics materials."""
    return {p: (m.density if m.density > 0.0 else None) for p, m in desc.get("RigidBodyMaterial", [])}


def _at_most(v, limit):
    """``v`` with components past ``limit`` by no more than float32's rounding of it (a float32
    attribute cannot hold the limit itself: a body at the limit, recorded, reads back past it) put
    back at the limit; larger ones are left for the validation to refuse."""
    edge = float(np.nextafter(np.float32(limit), np.float32(np.inf))) * (1.0 + 1e-6)  # and the units' rounding
    return np.where((np.abs(v) > limit) & (np.abs(v) <= edge), np.sign(v) * limit, v)


def _attr_vec(attr, time):
    v = attr.Get(time) if attr and attr.HasAuthoredValue() else None
    return np.zeros(3) if v is None else np.array(v, dtype=np.float64)


def _material_of(stage, collider_path):
    """The collider's physics material (the UsdPhysics parser resolved it; re-read the binding for
    the path the same way, purpose "physics" first)."""
    from pxr import UsdShade

    prim = stage.GetPrimAtPath(collider_path)
    mat, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial("physics")
    return str(mat.GetPath()) if mat else None


def _display_color(stage, collider_path, time):
    from pxr import UsdGeom

    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(collider_path)).GetPrimvar("displayColor")
    v = pv.Get(time) if pv and pv.HasValue() else None
    if not v:
        return (0.8, 0.8, 0.8)
    return tuple(float(np.clip(x, 0.0, 1.0)) for x in v[0])


# rotations (x, y, z, w) taking warpbody's local y axis to a UsdPhysics axis
_AXIS_OFFSET = {"X": np.array([0.0, 0.0, -math.sin(math.pi / 4), math.cos(math.pi / 4)]),
                "Y": np.array([0.0, 0.0, 0.0, 1.0]),
                "Z": np.array([math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4)])}


def _shape_from_desc(stage, kind, path, sd, L, time):
    """(warpbody Shape, rotation offset body frame → shape frame, desc, the body origin in the prim's
    frame) of one parsed collider."""
    scale = np.array(sd.localScale, dtype=np.float64)
    uniform = np.allclose(scale, scale[0], rtol=1e-5)
    identity = np.array([0.0, 0.0, 0.0, 1.0])
    zero = np.zeros(3)
    try:
        if kind == "CubeShape":  # the parser folds size and scale into the half extents
            return Box(np.array(sd.halfExtents, dtype=np.float64) * L), identity, sd, zero
        if kind == "PlaneShape":
            axis = str(sd.axis).split(".")[-1]
            return Plane(quat.rotate(_AXIS_OFFSET[axis], [0.0, 1.0, 0.0]), 0.0), identity, sd, zero
        if kind == "MeshShape":
            shape, rotation, centre = _mesh_shape(stage, path, sd, L, time)
            return shape, rotation, sd, centre
        if not uniform:
            raise InvalidArgumentError(f"load_usd: {path}: non-uniform scale {scale.tolist()} on a "
                                       f"{kind[:-5].lower()} is not supported")
        if kind == "SphereShape":
            return Sphere(sd.radius * L), identity, sd, zero
        axis = str(sd.axis).split(".")[-1]
        cls = {"CapsuleShape": Capsule, "CylinderShape": Cylinder, "ConeShape": Cone}[kind]
        shape = cls(sd.radius * L, sd.halfHeight * L)
        # a cone's centroid lies h/2 below its half height, away from the apex
        centre = _cone_centroid(shape, _AXIS_OFFSET[axis]) if cls is Cone else zero
        return shape, _AXIS_OFFSET[axis], sd, centre
    except InvalidArgumentError as e:
        if path in str(e):
            raise
        raise InvalidArgumentError(f"load_usd: {path}: {e}") from e


def _world_up(stage, path, time):
    """The stage's up axis in the local frame of the prim at ``path``."""
    from pxr import UsdGeom

    up = np.eye(3)[2 if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else 1]
    m = np.array(UsdGeom.Xformable(stage.GetPrimAtPath(path)).ComputeLocalToWorldTransform(time), dtype=np.float64)
    local = np.linalg.solve(m[:3, :3].T, up)  # rows are the basis vectors (USD's row-vector convention)
    return local / max(np.linalg.norm(local), 1e-30)


def _cone_centroid(shape, offset):
    """Where a UsdGeom cone's centroid lies in its prim's frame: h/2 below its half height, away
    from the apex (``offset`` turns warpbody's y onto the cone's axis)."""
    return quat.rotate(offset, (0.0, -0.5 * shape.half_height, 0.0))


def _mesh_shape(stage, path, sd, L, time):
    """(shape, rotation body frame → prim frame, the body origin in the prim's frame) of a mesh
    collider, by its physics:approximation: one planar quad or triangle is a plane (static, "none");
    "convexHull" its hull; "boundingCube" / "boundingSphere" the box / sphere around its points
    (in the prim's axes); "convexDecomposition" a wb.Compound of CoACD's hulls (one hull of the
    whole mesh, with a warning, without CoACD); PhysX's "sdf" / "sphereFill" one hull of the
    whole mesh (a warning says so); on a dynamic body "none" and "meshSimplification" fall back to
    the hull as PhysX's do (a warning). A static mesh with "none" is a wb.TriangleMesh of its faces
    (fans; double-sided whatever its winding and doubleSided), "meshSimplification" too (unsimplified,
    with a warning)."""
    from pxr import UsdGeom

    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
    counts = list(mesh.GetFaceVertexCountsAttr().Get(time) or [])
    approx = str(sd.approximation or "none").split(".")[-1]
    dynamic = bool(str(sd.rigidBody))
    identity, zero = np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3)
    ours = mesh.GetPrim().GetAttribute("warpbody:triangleMesh")  # (UsdRecorder's: a mesh, even of one triangle)
    if approx in ("none", "meshSimplification") and not dynamic and len(counts) == 1 and counts[0] in (3, 4) \
            and not (ours and ours.Get()):
        return _plane_from_mesh(stage, path, sd, L, time), identity, zero
    pts = np.array(mesh.GetPointsAttr().Get(time) or [], dtype=np.float64).reshape(-1, 3)
    idx = np.array(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if len(idx) == 0 or np.any(idx < 0) or np.any(idx >= len(pts)):
        raise InvalidArgumentError(f"load_usd: {path}: the mesh's faceVertexIndices do not index its points")
    if approx in ("none", "meshSimplification") and not dynamic:
        if sum(counts) != len(idx) or min(counts) < 3:
            raise InvalidArgumentError(f"load_usd: {path}: faceVertexCounts {counts[:8]}... do not split its "
                                       f"{len(idx)} faceVertexIndices into faces of 3 or more")
        if approx == "meshSimplification":
            warnings.warn(f"load_usd: {path}: physics:approximation 'meshSimplification' is not honoured (the full "
                          "triangle mesh: warpbody does not simplify)", WarpbodyWarning, stacklevel=5)
        starts = np.cumsum([0] + counts[:-1])
        tris = np.array([(idx[s0], idx[s0 + k], idx[s0 + k + 1]) for s0, n in zip(starts, counts)
                         for k in range(1, n - 1)])  # each face as a fan
        shape = TriangleMesh(pts * np.array(sd.localScale, dtype=np.float64) * L, tris)
        return shape, identity, np.asarray(shape.center, dtype=np.float64)
    p = pts[np.unique(idx)] * np.array(sd.localScale, dtype=np.float64) * L  # any scale is exact on points
    lo, hi = p.min(axis=0), p.max(axis=0)
    if approx == "boundingCube":
        return Box(0.5 * (hi - lo)), identity, 0.5 * (lo + hi)
    if approx == "boundingSphere":
        c = 0.5 * (lo + hi)
        return Sphere(float(np.max(np.linalg.norm(p - c, axis=1)))), identity, c
    if approx == "convexDecomposition":
        decomposed = _decomposition(path, pts * np.array(sd.localScale, dtype=np.float64) * L, idx, counts)
        if decomposed is not None:
            return decomposed, np.asarray(decomposed.rotation, dtype=np.float64), np.asarray(decomposed.center,
                                                                                              dtype=np.float64)
    elif approx != "convexHull":
        warnings.warn(f"load_usd: {path}: physics:approximation {approx!r} is not honoured (a dynamic body's mesh "
                      "collider is its convex hull, as in PhysX)", WarpbodyWarning, stacklevel=5)
    hull = ConvexHull(p)
    return hull, np.asarray(hull.rotation, dtype=np.float64), np.asarray(hull.center, dtype=np.float64)


def _decomposition(path, points, idx, counts):
    """A convexDecomposition mesh as wb.Compound.from_mesh's hulls (CoACD, CoACD's defaults), its
    faces fanned into triangles; None, with a warning, when CoACD is not installed (then the
    caller takes one hull of the whole mesh)."""
    from ..errors import MissingDependencyError
    from ..shapes import Compound

    if sum(counts) != len(idx) or min(counts, default=0) < 3:
        raise InvalidArgumentError(f"load_usd: {path}: faceVertexCounts {counts[:8]}... do not split its "
                                   f"{len(idx)} faceVertexIndices into faces of 3 or more")
    starts = np.cumsum([0] + counts[:-1])
    tris = np.array([(idx[s0], idx[s0 + k], idx[s0 + k + 1]) for s0, n in zip(starts, counts)
                     for k in range(1, n - 1)])
    try:
        return Compound.from_mesh(points, tris)
    except MissingDependencyError:
        warnings.warn(f"load_usd: {path}: physics:approximation 'convexDecomposition' is not honoured (one hull "
                      "of the whole mesh: pip install 'warpbody[decomposition]' for CoACD's decomposition)",
                      WarpbodyWarning, stacklevel=6)
        return None
    except InvalidArgumentError as e:
        raise InvalidArgumentError(f"load_usd: {path}: its convex decomposition: {e}") from e


def _plane_from_mesh(stage, path, sd, L, time):
    """A mesh collider that is one planar quad or triangle → the half space behind its face."""
    from pxr import UsdGeom

    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
    counts = list(mesh.GetFaceVertexCountsAttr().Get(time) or [])
    pts = np.array(mesh.GetPointsAttr().Get(time) or [], dtype=np.float64).reshape(-1, 3)
    idx = np.array(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if len(counts) != 1 or counts[0] not in (3, 4) or len(idx) != counts[0] or np.any(idx >= len(pts)):
        raise InvalidArgumentError(f"load_usd: {path}: mesh colliders are supported only as a single "
                                   "planar quad or triangle (a plane)")
    p = pts[idx] * np.array(sd.localScale, dtype=np.float64) * L
    n = np.zeros(3)
    for k in range(len(p)):  # Newell's normal
        a, b = p[k], p[(k + 1) % len(p)]
        n += np.array([(a[1] - b[1]) * (a[2] + b[2]), (a[2] - b[2]) * (a[0] + b[0]),
                       (a[0] - b[0]) * (a[1] + b[1])])
    if np.linalg.norm(n) < 1e-12:
        raise InvalidArgumentError(f"load_usd: {path}: degenerate plane mesh")
    n /= np.linalg.norm(n)
    if mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded:
        n = -n
    if mesh.GetDoubleSidedAttr().Get(time) and _world_up(stage, path, time) @ n < 0.0:
        n = -n  # a double-sided quad has no back: the solid side is below it, whatever its winding
    d = p @ n
    if np.ptp(d) > 1e-4 * max(1.0, float(np.abs(p).max())):
        raise InvalidArgumentError(f"load_usd: {path}: the mesh quad is not planar")
    return Plane(n, float(d.mean()))


def _put_to_sleep(reader, desc, world, loaded):
    """RigidBodyAPI's startsAsleep: those bodies start ISLAND_SLEEPING (read from the prims: usd-core's
    parse leaves some unauthored flags unset)."""
    from ..island import ISLAND_SLEEPING

    UsdPhysics = _pxr()[4]
    asleep = [loaded.handles[p] for p, _ in desc.get("RigidBody", []) if p in loaded.handles
              and UsdPhysics.RigidBodyAPI(reader.stage.GetPrimAtPath(p)).GetStartsAsleepAttr().Get()]
    if asleep:
        world.set_activation_states(asleep, ISLAND_SLEEPING)
