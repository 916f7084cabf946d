"""USD export and import with usd-core: UsdGeom prims for viewers, UsdPhysics schemas for physics tools.

``UsdRecorder`` samples every live body's pose (one batch read per frame, no per-body device reads)
and writes, on ``save()``, a stage with one prim per body::

    /World                              Xform, the default prim (rotateX 90 when up_axis="Z")
    /World/PhysicsScene                 UsdPhysics.Scene: gravity direction and magnitude
    /World/PhysicsMaterials/material_k  UsdShade.Material + PhysicsMaterialAPI, one per distinct
                                        (friction, restitution) pair
    /World/bodies/body_<slot>_<gen>     Xform: time-sampled xformOp:translate (float3) and
                                        xformOp:orient (quatf, w first); visibility samples;
                                        dynamic bodies: RigidBodyAPI (time-sampled physics:velocity
                                        [m/s] and physics:angularVelocity [deg/s]) + MassAPI
    /World/bodies/body_<slot>_<gen>/geom
                                        the shape: Cube (size 2, xformOp:scale = half extents),
                                        Sphere (radius), Capsule / Cylinder (radius,
                                        height = 2·half_height, axis Y), plane = a one-quad Mesh
                                        (PLANE_HALF_SIZE) with MeshCollisionAPI "none"; CollisionAPI,
                                        constant primvars:displayColor, physics material binding
    /World/joints/joint_<k>             one UsdPhysics joint per constraint (Spherical, Revolute,
                                        Prismatic, Fixed or a generic Joint with LimitAPIs; see
                                        ``_export_joints``), not time-sampled

Static bodies carry CollisionAPI only (no RigidBodyAPI), the UsdPhysics convention for static
colliders. ``load_usd`` reads a stage back through usd-core's UsdPhysics parser
(``UsdPhysicsLoadStageFromPrimRange``), builds a World in one ``create_bodies`` call and adds the
joints as warpbody constraints.

Host buffers of a recorder (numpy, grown per frame; nothing lives on the device):

==================  ===========  ==============  ==================================================
buffer              dtype        unit            shape / meaning
==================  ===========  ==============  ==================================================
_times              float64      time code       (frames,) time × fps of each recorded frame
_frame_body         int32        -               per frame (live,): recorder body id of each row
_frame_pos          float32      m               per frame (live, 3) positions (slot order)
_frame_rot          float32      -               per frame (live, 4) rotations (x, y, z, w)
_frame_lin          float32      m/s             per frame (live, 3) linear velocities
_frame_ang          float32      rad/s           per frame (live, 3) angular velocities
_slot_body          int64        -               (capacity,) recorder body id last seen in a slot
_slot_generation    int64        -               (capacity,) generation of that body (-1: none)
_first / _last      int32        frame index     (bodies,) first and last frame a body was alive
_constraints        list         -               the world's constraints at the last record()
==================  ===========  ==============  ==================================================
"""

import math
import os
import warnings

import numpy as np

from . import quat
from . import validation as _v
from .errors import InvalidArgumentError, InvalidHandleError
from .shapes import Box, Capsule, Cylinder, Plane, Sphere

PLANE_HALF_SIZE = 100.0  # [m] half side of the quad that shows (and exports) an infinite plane
USD_EXTENSIONS = (".usd", ".usda", ".usdc")
_DEG = 180.0 / math.pi
# rotation taking warpbody's y-up frame to a z-up stage: +90° about x (quaternion x, y, z, w)
_Y_TO_Z = np.array([math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4)])


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt
    except ImportError as e:  # pragma: no cover - usd-core is a dependency
        raise ImportError("USD support needs usd-core: pip install usd-core") from e
    return Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt


# ---------------------------------------------------------------------------------------------
# export
class UsdRecorder:
    """Records a run of ``world`` into a USD stage at ``path`` (.usda text, .usd/.usdc binary).

    Args:
        world: the World to record.
        path: output file; written by ``save()``.
        fps: time codes per second of the stage; ``record(time)`` puts a frame at ``time × fps``.
        up_axis: "Y" (warpbody's frame, the default) or "Z" (the bodies go under a /World rotated
            +90° about x, and the stage's upAxis is Z).
        interpolated: record the interpolated render poses (``world.get_interpolated_*``) instead of
            the poses of the last fixed step.

    Call ``record()`` once per frame (after ``world.step``) and ``save()`` at the end (``save`` can
    be called again after more frames; it rewrites the file). Shape, mass, color, friction and
    restitution are taken when a body is first seen; velocities are always the last fixed step's.
    Constraints (``world.constraints``) become UsdPhysics joints under /World/joints (see
    ``_export_joints``). Joints are not time-sampled in UsdPhysics: the file holds the constraints
    that were in the world at the last ``record()``, with their settings at ``save()``.
    """

    def __init__(self, world, path, fps=60.0, up_axis="Y", interpolated=False):
        _pxr()
        path = os.fspath(path)
        if os.path.splitext(path)[1].lower() not in USD_EXTENSIONS:
            raise InvalidArgumentError(f"USD path must end in one of {USD_EXTENSIONS}, got {path!r}")
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise InvalidArgumentError(f"folder {folder!r} of the USD path does not exist")
        up = str(up_axis).upper()
        if up not in ("Y", "Z"):
            raise InvalidArgumentError(f"up_axis must be 'Y' or 'Z', got {up_axis!r}")
        self.world = world
        self.path = path
        self.fps = _v.positive(fps, "fps")
        self.up_axis = up
        self.interpolated = bool(interpolated)
        self._times = []
        self._frame_body, self._frame_pos, self._frame_rot = [], [], []
        self._frame_lin, self._frame_ang = [], []
        self._slot_body = np.full(0, -1, dtype=np.int64)
        self._slot_generation = np.full(0, -1, dtype=np.int64)
        # per recorder body (host lists, appended when a body is first seen)
        self._key = []  # (slot, generation)
        self._shape = []
        self._static = []
        self._mass, self._inertia, self._color, self._friction, self._restitution = [], [], [], [], []
        self._first = np.zeros(0, dtype=np.int64)
        self._last = np.zeros(0, dtype=np.int64)
        self._constraints = []  # the world's constraints at the last record()

    # -- recording ------------------------------------------------------------------------------
    @property
    def frame_count(self):
        return len(self._times)

    @property
    def time_codes(self):
        """The recorded frames' time codes (time × fps)."""
        return np.array(self._times, dtype=np.float64)

    def body_path(self, body):
        """Prim path (str) of a recorded body's Xform: /World/bodies/body_<slot>_<generation>."""
        return f"/World/bodies/body_{int(body.index)}_{int(body.generation)}"

    def geometry_path(self, body):
        """Prim path of the body's shape prim (the key ``load_usd`` uses for static colliders)."""
        return self.body_path(body) + "/geom"

    def record(self, time=None):
        """Sample every live body's pose and velocities at ``time`` [s].

        ``time`` defaults to the simulated time of the poses read: ``world.time`` (or, when recording
        interpolated poses, the time they were blended at: one fixed step behind, plus the leftover).
        Time must not go back; a frame at the time of the last one replaces it."""
        w = self.world
        if time is None:
            time = w.time
            if self.interpolated:
                h = w._graph_dt or 0.0
                alpha = float(w._alpha.numpy()[0])
                time = w.time - h * (1.0 - alpha)
        # rounded so that accumulated step times land on whole frames (5.999999999999999 → 6)
        t = round(_v.scalar(time, "time") * self.fps, 6)
        if self._times and t < self._times[-1]:
            raise InvalidArgumentError(
                f"record(time): time code {t:g} is before the last one ({self._times[-1]:g})")
        if self._times and t == self._times[-1]:
            self._drop_last_frame()  # a frame at the same time replaces it
        bodies = w.bodies
        idx = np.asarray(bodies.indices, dtype=np.int64)
        gen = np.asarray(bodies.generations, dtype=np.int64)
        if self.interpolated:
            pos, rot = w.get_interpolated_positions(bodies), w.get_interpolated_rotations(bodies)
        else:
            pos, rot = w.get_positions(bodies), w.get_rotations(bodies)
        lin, ang = w.get_linear_velocities(bodies), w.get_angular_velocities(bodies)

        cap = w.capacity
        if len(self._slot_body) < cap:
            grow = cap - len(self._slot_body)
            self._slot_body = np.concatenate([self._slot_body, np.full(grow, -1, np.int64)])
            self._slot_generation = np.concatenate([self._slot_generation, np.full(grow, -1, np.int64)])
        known = self._slot_generation[idx] == gen
        new = idx[~known]
        if len(new):
            self._add_bodies(new, gen[~known])
        ids = self._slot_body[idx].astype(np.int32)
        self._last[ids] = len(self._times)
        self._times.append(t)
        self._frame_body.append(ids)
        self._frame_pos.append(pos.astype(np.float32))
        self._frame_rot.append(rot.astype(np.float32))
        self._frame_lin.append(lin.astype(np.float32))
        self._frame_ang.append(ang.astype(np.float32))
        self._constraints = w.constraints  # a list copy; their bodies are all in this frame

    def _drop_last_frame(self):
        ids = self._frame_body.pop()
        for buf in (self._times, self._frame_pos, self._frame_rot, self._frame_lin, self._frame_ang):
            buf.pop()
        # bodies first seen in that frame are left with first > last: no samples, no prim,
        # unless the replacing frame sees them again
        self._last[ids] = len(self._times) - 1

    def _add_bodies(self, slots, gens):
        st = self.world.bodies_storage
        first_id = len(self._key)
        self._slot_body[slots] = np.arange(first_id, first_id + len(slots))
        self._slot_generation[slots] = gens
        frame = len(self._times)
        mass = st.read("mass", slots)
        inertia = st.read("inertia", slots)
        color = st.read("color", slots)
        fr = st.read("friction", slots)
        re = st.read("restitution", slots)
        static = st.read("inv_mass", slots) == 0
        for k, s in enumerate(slots.tolist()):
            self._key.append((s, int(gens[k])))
            self._shape.append(self.world._shapes[s])
        self._static.extend(static.tolist())
        self._mass.extend(mass.tolist())
        self._inertia.extend(inertia.tolist())
        self._color.extend(color.tolist())
        self._friction.extend(fr.tolist())
        self._restitution.extend(re.tolist())
        self._first = np.concatenate([self._first, np.full(len(slots), frame, np.int64)])
        self._last = np.concatenate([self._last, np.full(len(slots), frame, np.int64)])

    # -- writing --------------------------------------------------------------------------------
    def save(self):
        """Write the stage (every frame recorded so far) to ``path``; returns the path."""
        if not self._times:
            raise InvalidArgumentError("UsdRecorder.save(): nothing recorded (call record() first)")
        stage = self._build_stage()
        stage.GetRootLayer().Export(self.path)
        return self.path

    def _build_stage(self):
        Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
        stage = Usd.Stage.CreateInMemory()
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if self.up_axis == "Y" else UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
        stage.SetTimeCodesPerSecond(self.fps)
        stage.SetFramesPerSecond(self.fps)
        stage.SetStartTimeCode(self._times[0])
        stage.SetEndTimeCode(self._times[-1])
        root = UsdGeom.Xform.Define(stage, "/World")
        stage.SetDefaultPrim(root.GetPrim())
        up_rot = np.array([0.0, 0.0, 0.0, 1.0])
        if self.up_axis == "Z":
            root.AddRotateXOp().Set(90.0)
            up_rot = _Y_TO_Z

        scene = UsdPhysics.Scene.Define(stage, "/World/PhysicsScene")
        g = quat.rotate(up_rot, self.world.gravity)
        mag = float(np.linalg.norm(g))
        direction = g / mag if mag > 0 else -quat.rotate(up_rot, [0.0, 1.0, 0.0])
        scene.CreateGravityDirectionAttr(Gf.Vec3f(*direction.tolist()))
        scene.CreateGravityMagnitudeAttr(mag)

        n = len(self._key)
        fric = np.asarray(self._friction, dtype=np.float32).reshape(n, 1)
        rest = np.asarray(self._restitution, dtype=np.float32).reshape(n, 1)
        pairs, material_of = np.unique(np.concatenate([fric, rest], axis=1), axis=0, return_inverse=True)
        materials = []
        UsdGeom.Scope.Define(stage, "/World/PhysicsMaterials")
        for k, (f, r) in enumerate(pairs.tolist()):
            mat = UsdShade.Material.Define(stage, f"/World/PhysicsMaterials/material_{k}")
            api = UsdPhysics.MaterialAPI.Apply(mat.GetPrim())
            api.CreateStaticFrictionAttr(f)  # warpbody has one Coulomb coefficient
            api.CreateDynamicFrictionAttr(f)
            api.CreateRestitutionAttr(r)
            materials.append(mat)

        UsdGeom.Scope.Define(stage, "/World/bodies")
        attrs = []  # per body: (translate, orient, velocity, angular velocity, visibility) paths
        for b in range(n):
            seen = self._first[b] <= self._last[b]
            attrs.append(self._define_body(stage, b, materials[int(material_of.reshape(-1)[b])])
                         if seen else None)
        self._write_samples(stage, attrs)
        _export_joints(stage, self)
        return stage

    def _define_body(self, stage, b, material):
        Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
        slot, gen = self._key[b]
        path = f"/World/bodies/body_{slot}_{gen}"
        xf = UsdGeom.Xform.Define(stage, path)
        translate = xf.AddTranslateOp(UsdGeom.XformOp.PrecisionFloat)
        orient = xf.AddOrientOp(UsdGeom.XformOp.PrecisionFloat)
        shape = self._shape[b]
        geom = _define_geometry(stage, path + "/geom", shape)
        geom.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(
            Vt.Vec3fArray([Gf.Vec3f(*self._color[b])]))
        UsdPhysics.CollisionAPI.Apply(geom.GetPrim())
        if isinstance(shape, Plane):
            UsdPhysics.MeshCollisionAPI.Apply(geom.GetPrim()).CreateApproximationAttr(
                UsdPhysics.Tokens.none)
        UsdShade.MaterialBindingAPI.Apply(geom.GetPrim()).Bind(
            material, UsdShade.Tokens.weakerThanDescendants, "physics")
        vel = ang = None
        if not self._static[b]:
            rb = UsdPhysics.RigidBodyAPI.Apply(xf.GetPrim())
            vel = rb.CreateVelocityAttr()
            ang = rb.CreateAngularVelocityAttr()
            mass = UsdPhysics.MassAPI.Apply(xf.GetPrim())
            mass.CreateMassAttr(float(self._mass[b]))
            mass.CreateDiagonalInertiaAttr(Gf.Vec3f(*self._inertia[b]))
            mass.CreateCenterOfMassAttr(Gf.Vec3f(0.0, 0.0, 0.0))  # the body origin is the centre of mass
            mass.CreatePrincipalAxesAttr(Gf.Quatf(1.0, 0.0, 0.0, 0.0))
        # visibility only where the body was created or destroyed during the recording
        vis = xf.CreateVisibilityAttr() if self._first[b] > 0 or self._last[b] < len(self._times) - 1 else None
        return (translate.GetAttr().GetPath(), orient.GetAttr().GetPath(),
                vel.GetPath() if vel else None, ang.GetPath() if ang else None,
                vis.GetPath() if vis else None)

    def _write_samples(self, stage, attrs):
        """Time samples through the Sdf layer in one change block (~2 µs a sample). Each attribute
        also gets its first sample as its default value, for tools that read at the default time."""
        Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
        layer = stage.GetRootLayer()
        times = np.asarray(self._times)
        counts = [len(f) for f in self._frame_body]
        frame_of = np.repeat(np.arange(len(times)), counts)
        body = np.concatenate(self._frame_body)
        order = np.argsort(body, kind="stable")  # rows grouped by body, frames in order
        body, frame_of = body[order], frame_of[order]
        pos = np.concatenate(self._frame_pos)[order].tolist()
        rot = np.concatenate(self._frame_rot)[order].tolist()
        lin = np.concatenate(self._frame_lin)[order].tolist()
        ang = (np.concatenate(self._frame_ang)[order] * _DEG).tolist()
        tcs = times[frame_of].tolist()
        starts = np.searchsorted(body, np.arange(len(attrs) + 1)).tolist()
        last_frame = len(times) - 1
        with Sdf.ChangeBlock():
            for b, paths in enumerate(attrs):
                if paths is None:
                    continue
                tp, op, vp, ap, visp = paths
                lo, hi = starts[b], starts[b + 1]
                for path, rows, make in ((tp, pos, Gf.Vec3f), (op, rot, None), (vp, lin, Gf.Vec3f),
                                         (ap, ang, Gf.Vec3f)):
                    if path is None:
                        continue
                    spec = layer.GetAttributeAtPath(path)
                    for k in range(lo, hi):
                        r = rows[k]
                        value = make(*r) if make else Gf.Quatf(r[3], r[0], r[1], r[2])
                        layer.SetTimeSample(path, tcs[k], value)
                        if k == lo:
                            spec.default = value
                first, last = int(self._first[b]), int(self._last[b])
                if visp is not None:
                    if first > 0:
                        layer.SetTimeSample(visp, float(times[0]), UsdGeom.Tokens.invisible)
                    layer.SetTimeSample(visp, float(times[first]), UsdGeom.Tokens.inherited)
                    if last < last_frame:  # destroyed before the next frame
                        layer.SetTimeSample(visp, float(times[last + 1]), UsdGeom.Tokens.invisible)


def _define_geometry(stage, path, shape):
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    if isinstance(shape, Box):
        g = UsdGeom.Cube.Define(stage, path)
        g.CreateSizeAttr(2.0)  # unit half extents; the scale op makes them the box's
        g.CreateExtentAttr([Gf.Vec3f(-1.0), Gf.Vec3f(1.0)])
        g.AddScaleOp(UsdGeom.XformOp.PrecisionFloat).Set(Gf.Vec3f(*shape.half_extents))
    elif isinstance(shape, Sphere):
        g = UsdGeom.Sphere.Define(stage, path)
        g.CreateRadiusAttr(shape.radius)
        g.CreateExtentAttr([Gf.Vec3f(-shape.radius), Gf.Vec3f(shape.radius)])
    elif isinstance(shape, (Capsule, Cylinder)):
        r, h = shape.radius, shape.half_height
        g = (UsdGeom.Capsule if isinstance(shape, Capsule) else UsdGeom.Cylinder).Define(stage, path)
        g.CreateRadiusAttr(r)
        g.CreateHeightAttr(2.0 * h)  # a capsule's height excludes its caps, as warpbody's
        g.CreateAxisAttr(UsdGeom.Tokens.y)
        top = h + (r if isinstance(shape, Capsule) else 0.0)
        g.CreateExtentAttr([Gf.Vec3f(-r, -top, -r), Gf.Vec3f(r, top, r)])
    elif isinstance(shape, Plane):
        pts = _plane_quad(np.asarray(shape.normal), shape.offset)
        g = UsdGeom.Mesh.Define(stage, path)
        g.CreatePointsAttr([Gf.Vec3f(*p) for p in pts.tolist()])
        g.CreateFaceVertexCountsAttr([4])
        g.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        g.CreateExtentAttr([Gf.Vec3f(*pts.min(0).tolist()), Gf.Vec3f(*pts.max(0).tolist())])
        g.CreateDoubleSidedAttr(False)
        g.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    else:  # pragma: no cover - check_shape admits only these
        raise InvalidArgumentError(f"cannot export shape {shape!r}")
    return g


def _plane_quad(n, offset, half=PLANE_HALF_SIZE):
    """Corners of a square on the plane n·x = offset, counter-clockwise seen from +n."""
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    t1 = np.cross(a, n)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    c = n * offset
    return np.array([c - half * t1 - half * t2, c + half * t1 - half * t2,
                     c + half * t1 + half * t2, c - half * t1 + half * t2])


# joints: UsdPhysics schema per preset, the DOF names of UsdPhysics.LimitAPI per warpbody axis
_LIMIT_DOFS = ("transX", "transY", "transZ", "rotX", "rotY", "rotZ")
_LINEAR, _ANGULAR = (0, 1, 2), (3, 4, 5)
# a one-sided or unbounded linear limit read from USD (±inf) becomes this [m]: far beyond any scene,
# finite so that the solver's float32 arithmetic stays finite
LIMIT_INFINITY = 1.0e9


def _locked_at_zero(c, axes):
    return all(c._lower[a] == 0.0 and c._upper[a] == 0.0 for a in axes)


def _joint_kind(c):
    """The UsdPhysics joint schema that expresses ``c`` exactly: a preset's own (spherical,
    revolute, prismatic, fixed) while its limits still have the preset's pattern, else the generic
    6-DOF joint (UsdPhysics.Joint with LimitAPI per axis)."""
    from .joints import FixedConstraint, HingeConstraint, PointToPointConstraint, SliderConstraint

    if isinstance(c, PointToPointConstraint) and _locked_at_zero(c, _LINEAR) and all(
            c._lower[a] > c._upper[a] for a in _ANGULAR):
        return "spherical"
    if isinstance(c, HingeConstraint) and _locked_at_zero(c, (0, 1, 2, 4, 5)):
        return "revolute"
    if isinstance(c, SliderConstraint) and _locked_at_zero(c, (1, 2, 3, 4, 5)):
        return "prismatic"
    if isinstance(c, FixedConstraint) and _locked_at_zero(c, range(6)):
        return "fixed"
    return "generic"


def _gf_quat(q):
    from pxr import Gf

    x, y, z, w = (float(v) for v in q)
    return Gf.Quatf(w, x, y, z)


def _export_joints(stage, recorder):
    """UsdPhysics joints, one per constraint in the world at the last ``record()``, under
    /World/joints/joint_<k> (in the world's constraint order).

    UsdPhysics joints are not time-sampled, so a constraint added or removed during the recording
    is written as it stands at the end: the constraints alive at the last recorded frame, with their
    frames, limits and parameters as they are at ``save()``. Each joint: physics:body0 = body a's
    prim, physics:body1 = body b's (no body1 for the world: UsdPhysics attaches a one-body joint to
    the world), localPos0/localRot0 = frame A, localPos1/localRot1 = frame B (for the world: its
    world pose in the stage's frame, so a z-up stage gets it rotated like the bodies),
    physics:collisionEnabled = not ``disable_collisions`` (authored always: UsdPhysics' default is
    False). Schemas: PointToPoint → SphericalJoint (no cone limit), Hinge → RevoluteJoint (axis X,
    limits in degrees; free: none authored, i.e. UsdPhysics' ±inf), Slider → PrismaticJoint (axis X),
    Fixed → FixedJoint, anything else (or a preset whose limits were changed away from its pattern)
    → a generic UsdPhysics.Joint with LimitAPI:<dof> for each locked or limited axis (none: free).

    UsdPhysics' generic joint locks an axis with low > high; warpbody locks it with lower == upper at
    that value, so a lock at 0 is written low = 1, high = −1 and a lock at c ≠ 0 as low = high = c.
    Angular axes: warpbody's are the twist about x and the y/z components of the swing rotation
    vector (kernels/joints.py), while UsdPhysics' rotX/rotY/rotZ leave the parameterisation to the
    engine (PhysX: twist and swing angles). rotX is the twist either way; rotY/rotZ limits coincide
    for small swings (and whenever the other swing component is 0), not in general.
    Custom attributes, which other tools ignore and ``load_usd`` restores exactly:
    warpbody:constraintType (the Python class name), warpbody:stopCfm and warpbody:stopErp
    (double[6], per axis), warpbody:maxForce (double, N; inf: none)."""
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    constraints = recorder._constraints
    if not constraints:
        return []
    up_rot = _Y_TO_Z if recorder.up_axis == "Z" else np.array([0.0, 0.0, 0.0, 1.0])
    UsdGeom.Scope.Define(stage, "/World/joints")
    schemas = {"spherical": UsdPhysics.SphericalJoint, "revolute": UsdPhysics.RevoluteJoint,
               "prismatic": UsdPhysics.PrismaticJoint, "fixed": UsdPhysics.FixedJoint,
               "generic": UsdPhysics.Joint}
    paths = []
    for k, c in enumerate(constraints):
        kind = _joint_kind(c)
        path = f"/World/joints/joint_{k}"
        joint = schemas[kind].Define(stage, path)
        prim = joint.GetPrim()
        joint.CreateBody0Rel().SetTargets([Sdf.Path(recorder.body_path(c.body_a))])
        fa, fb = c.frame_a, c.frame_b
        pos1, rot1 = fb.origin, fb.rotation
        if c.body_b is not None:
            joint.CreateBody1Rel().SetTargets([Sdf.Path(recorder.body_path(c.body_b))])
        else:  # world space of the stage (z-up: turned like /World)
            pos1, rot1 = quat.rotate(up_rot, pos1), quat.mul(up_rot, rot1)
        joint.CreateLocalPos0Attr(Gf.Vec3f(*fa.origin.tolist()))
        joint.CreateLocalRot0Attr(_gf_quat(fa.rotation))
        joint.CreateLocalPos1Attr(Gf.Vec3f(*np.asarray(pos1).tolist()))
        joint.CreateLocalRot1Attr(_gf_quat(rot1 / np.linalg.norm(rot1)))
        joint.CreateCollisionEnabledAttr(not c.disable_collisions)
        lo, hi = c._lower, c._upper
        if kind in ("revolute", "prismatic"):
            joint.CreateAxisAttr(UsdPhysics.Tokens.x)
            a = 3 if kind == "revolute" else 0
            if lo[a] <= hi[a]:  # free: no limit authored (UsdPhysics' defaults are ±inf)
                s = _DEG if kind == "revolute" else 1.0
                joint.CreateLowerLimitAttr(float(lo[a] * s))
                joint.CreateUpperLimitAttr(float(hi[a] * s))
        elif kind == "generic":
            for a, dof in enumerate(_LIMIT_DOFS):
                if lo[a] > hi[a]:
                    continue  # free: no LimitAPI
                limit = UsdPhysics.LimitAPI.Apply(prim, dof)
                if lo[a] == 0.0 and hi[a] == 0.0:
                    low, high = 1.0, -1.0  # UsdPhysics' "locked": low > high
                else:
                    s = _DEG if a >= 3 else 1.0
                    low, high = float(lo[a] * s), float(hi[a] * s)
                limit.CreateLowAttr(low)
                limit.CreateHighAttr(high)
        prim.CreateAttribute("warpbody:constraintType", Sdf.ValueTypeNames.String, True).Set(type(c).__name__)
        prim.CreateAttribute("warpbody:stopCfm", Sdf.ValueTypeNames.DoubleArray, True).Set(
            Vt.DoubleArray(c._cfm.tolist()))
        prim.CreateAttribute("warpbody:stopErp", Sdf.ValueTypeNames.DoubleArray, True).Set(
            Vt.DoubleArray(c._erp.tolist()))
        prim.CreateAttribute("warpbody:maxForce", Sdf.ValueTypeNames.Double, True).Set(float(c.max_force))
        paths.append(path)
    return paths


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
        stage = _open_stage(path_or_stage)
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors
            if e.GetType() == UsdValidation.ValidationErrorType.Error]


def _open_stage(path):
    """The stage of the file as it is on disk now (not a stale copy another stage holds open)."""
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InvalidArgumentError(f"USD file {path!r} does not exist")
    try:
        layer = Sdf.Layer.FindOrOpen(path)
        if layer is not None and layer.dirty:  # someone's unsaved edits: read the file beside them
            layer = Sdf.Layer.OpenAsAnonymous(path)
        elif layer is not None:
            layer.Reload()  # a layer already open is re-read if the file changed (a new save())
        stage = Usd.Stage.Open(layer) if layer is not None else None
    except Exception as e:  # a Tf error: not a USD layer
        raise InvalidArgumentError(f"cannot open {path!r} as a USD stage: {e}") from e
    if stage is None:
        raise InvalidArgumentError(f"cannot open {path!r} as a USD stage")
    return stage


# ---------------------------------------------------------------------------------------------
# import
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
    colliders (Cube → Box, Sphere, Capsule, Cylinder with any axis, Plane, a one-quad Mesh → Plane),
    physics materials (dynamic friction, restitution) and displayColor. Lengths and masses are
    scaled to metres and kilograms; a z-up stage is turned into warpbody's y-up frame. Inertia is
    recomputed from the shape and mass (uniform solid), as ``create_bodies`` does.
    Raises InvalidArgumentError (naming the prim) for what warpbody cannot simulate: a missing file,
    unsupported or non-uniformly scaled geometry, several colliders on one body or an offset one,
    kinematic bodies.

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
    earlier time may start them unsatisfied. Distance and custom joints, drives, cone limits and
    breakable joints raise InvalidArgumentError naming the prim.
    """
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    from .world import DEFAULT_FRICTION, DEFAULT_RESTITUTION, World

    stage = _open_stage(path)
    # usd-core 26.08 renamed LoadUsdPhysicsFromRange (now deprecated) to this
    parse = (getattr(UsdPhysics, "UsdPhysicsLoadStageFromPrimRange", None)
             or getattr(UsdPhysics, "LoadUsdPhysicsFromRange", None))
    if parse is None:  # pragma: no cover - usd-core older than the parsing utilities (2025)
        raise ImportError("load_usd needs a usd-core with UsdPhysics' parsing utilities "
                          "(UsdPhysics.LoadUsdPhysicsFromRange)")
    parsed = parse(stage, [Sdf.Path.absoluteRootPath])
    desc = {}
    for kind, (paths, descs) in parsed.items():
        desc[kind.name if hasattr(kind, "name") else str(kind)] = list(zip([str(p) for p in paths], descs))

    if time is None:
        time = Usd.TimeCode(stage.GetStartTimeCode()) if stage.HasAuthoredTimeCodeRange() else Usd.TimeCode.Default()
    elif not isinstance(time, Usd.TimeCode):
        time = Usd.TimeCode(_v.scalar(time, "time"))
    L = float(UsdGeom.GetStageMetersPerUnit(stage))
    M = float(UsdPhysics.GetStageKilogramsPerUnit(stage))
    # stage frame → warpbody's y-up frame
    to_y = quat.conj(_Y_TO_Z) if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else np.array([0.0, 0.0, 0.0, 1.0])

    if "gravity" not in world_kwargs and desc.get("Scene"):
        sd = desc["Scene"][0][1]
        d = np.array(sd.gravityDirection, dtype=np.float64)
        if np.linalg.norm(d) < 1e-9:  # unauthored: down the stage's up axis
            d = quat.rotate(quat.conj(to_y), [0.0, -1.0, 0.0])
        mag = float(sd.gravityMagnitude)
        mag = 9.81 if not math.isfinite(mag) or mag < 0 else mag * L
        world_kwargs["gravity"] = quat.rotate(to_y, d / np.linalg.norm(d)) * mag
    _check_joints(desc)

    friction_of, restitution_of = {}, {}
    for p, m in desc.get("RigidBodyMaterial", []):
        friction_of[p], restitution_of[p] = m.dynamicFriction, m.restitution

    supported = {"CubeShape", "SphereShape", "CapsuleShape", "CylinderShape", "PlaneShape", "MeshShape"}
    for kind, items in desc.items():
        if kind.endswith("Shape") and kind not in supported and items:
            raise InvalidArgumentError(f"load_usd: {items[0][0]}: {kind} colliders are not supported "
                                       "(box, sphere, capsule, cylinder, plane)")
    shapes = {}  # collider path → (Shape, local rotation offset (x, y, z, w), shape desc)
    for kind in supported:
        for p, sd in desc.get(kind, []):
            if not sd.collisionEnabled:
                raise InvalidArgumentError(f"load_usd: {p}: a disabled collider cannot be simulated")
            shapes[p] = _shape_from_desc(stage, kind, p, sd, L, time)

    xcache = UsdGeom.XformCache(time)

    def world_pose(prim_path):
        m = xcache.GetLocalToWorldTransform(stage.GetPrimAtPath(prim_path))
        t = np.array(m.ExtractTranslation(), dtype=np.float64) * L
        r = m.RemoveScaleShear().ExtractRotationQuat()
        q = np.array([*r.GetImaginary(), r.GetReal()], dtype=np.float64)
        q /= np.linalg.norm(q)
        return quat.rotate(to_y, t), quat.mul(to_y, q)

    def alive(prim_path):
        return UsdGeom.Imageable(stage.GetPrimAtPath(prim_path)).ComputeVisibility(time) != UsdGeom.Tokens.invisible

    rows = []  # (key, shape, mass, pos, rot, lin, ang, collider path)
    for p, rb in desc.get("RigidBody", []):
        if not alive(p):
            continue
        if rb.kinematicBody:
            raise InvalidArgumentError(f"load_usd: {p}: kinematic bodies are not supported")
        cols = [str(c) for c in rb.collisions]
        if len(cols) != 1:
            raise InvalidArgumentError(f"load_usd: {p}: a rigid body needs exactly one collider "
                                       f"(warpbody has no compound shapes), found {len(cols)}")
        shape, offset, sd = shapes[cols[0]]
        if (np.linalg.norm(np.array(sd.localPos)) * L > 1e-6
                or abs(abs(sd.localRot.GetReal()) - 1.0) > 1e-6):
            raise InvalidArgumentError(f"load_usd: {cols[0]}: a collider offset from its body is not supported")
        pos, rot = world_pose(p)
        rot = quat.mul(rot, offset)
        prim = stage.GetPrimAtPath(p)
        api = UsdPhysics.RigidBodyAPI(prim)
        # physics:velocity / angularVelocity live in the body's parent frame (deg/s for angular)
        parent_q = world_pose(str(prim.GetParent().GetPath()))[1] if prim.GetParent() else to_y
        lin = _attr_vec(api.GetVelocityAttr(), time) * L
        ang = _attr_vec(api.GetAngularVelocityAttr(), time) / _DEG
        lin, ang = quat.rotate(parent_q, lin), quat.rotate(parent_q, ang)
        if not rb.rigidBodyEnabled:
            mass, lin, ang = 0.0, np.zeros(3), np.zeros(3)
        else:
            mass = _mass_of(api, shapes, L, M, p)
            if isinstance(shape, Plane):
                raise InvalidArgumentError(f"load_usd: {p}: a plane collider must be static")
        rows.append((p, shape, mass, pos, rot, lin, ang, cols[0]))
    for p, (shape, offset, sd) in shapes.items():
        if str(sd.rigidBody) or not alive(p):
            continue  # a body's collider, done above
        pos, rot = world_pose(p)  # a static collider's pose is its own prim's, at ``time``
        rot = quat.mul(rot, offset)
        rows.append((p, shape, 0.0, pos, rot, np.zeros(3), np.zeros(3), p))

    # create in stage order (for a recording: slot order, so the solver visits pairs alike)
    order = {str(prim.GetPath()): k for k, prim in enumerate(stage.Traverse())}
    rows.sort(key=lambda row: order.get(row[0], len(order)))
    world = World(device=device, **world_kwargs)
    bodies, poses, statics = {}, {}, []
    if rows:
        keys, shp, mass, pos, rot, lin, ang, cols = (list(c) for c in zip(*rows))
        mats = [_material_of(stage, c) for c in cols]
        friction = [friction_of.get(m, DEFAULT_FRICTION) if m else DEFAULT_FRICTION for m in mats]
        restitution = [restitution_of.get(m, DEFAULT_RESTITUTION) if m else DEFAULT_RESTITUTION for m in mats]
        colors = [_display_color(stage, c, time) for c in cols]
        rot = np.array(rot)
        rot /= np.linalg.norm(rot, axis=1, keepdims=True)
        arr = world.create_bodies(shp, masses=np.array(mass), positions=np.array(pos), rotations=rot,
                                  colors=np.array(colors), friction=np.array(friction),
                                  restitution=np.array(restitution), linear_velocities=np.array(lin),
                                  angular_velocities=np.array(ang))
        bodies = {k: arr[i] for i, k in enumerate(keys)}
        poses = {k: (pos[i], rot[i]) for i, k in enumerate(keys)}
        statics = [k for k, m in zip(keys, mass) if m == 0.0]
    _build_joints(stage, desc, world, bodies, poses, statics, world_pose, L, to_y, order)
    return world, bodies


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
    """(warpbody Shape, rotation offset body frame → shape frame, desc) of one parsed collider."""
    scale = np.array(sd.localScale, dtype=np.float64)
    uniform = np.allclose(scale, scale[0], rtol=1e-5)
    identity = np.array([0.0, 0.0, 0.0, 1.0])
    try:
        if kind == "CubeShape":  # the parser folds size and scale into the half extents
            return Box(np.array(sd.halfExtents, dtype=np.float64) * L), identity, sd
        if kind == "PlaneShape":
            axis = str(sd.axis).split(".")[-1]
            return Plane(quat.rotate(_AXIS_OFFSET[axis], [0.0, 1.0, 0.0]), 0.0), identity, sd
        if kind == "MeshShape":
            return _plane_from_mesh(stage, path, sd, L, time), identity, sd
        if not uniform:
            raise InvalidArgumentError(f"load_usd: {path}: non-uniform scale {scale.tolist()} on a "
                                       f"{kind[:-5].lower()} is not supported")
        if kind == "SphereShape":
            return Sphere(sd.radius * L), identity, sd
        axis = str(sd.axis).split(".")[-1]
        cls = Capsule if kind == "CapsuleShape" else Cylinder
        return cls(sd.radius * L, sd.halfHeight * L), _AXIS_OFFSET[axis], sd
    except InvalidArgumentError as e:
        if path in str(e):
            raise
        raise InvalidArgumentError(f"load_usd: {path}: {e}") from e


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
    d = p @ n
    if np.ptp(d) > 1e-4 * max(1.0, float(np.abs(p).max())):
        raise InvalidArgumentError(f"load_usd: {path}: the mesh quad is not planar")
    return Plane(n, float(d.mean()))


def _mass_of(api, shapes, L, M, path):
    """Mass [kg] by UsdPhysics' rules (mass, else density × volume) from usd-core's
    RigidBodyAPI.ComputeMassProperties, with warpbody's shape volumes."""
    from pxr import Gf, UsdPhysics

    def mass_info(prim):
        shape = shapes[str(prim.GetPath())][0]
        vol = shape.volume() / L**3  # in stage units
        info = UsdPhysics.RigidBodyAPI.MassInformation()
        info.volume = vol
        inertia = shape.principal_inertia(1.0) * vol / L**2  # unit density
        info.inertia = Gf.Matrix3f(*np.diag(inertia).ravel().tolist())
        info.centerOfMass = Gf.Vec3f(0.0)
        info.localPos = Gf.Vec3f(0.0)
        info.localRot = Gf.Quatf(1.0)
        return info

    mass = api.ComputeMassProperties(mass_info)[0] * M
    if not mass > 0.0 or not math.isfinite(mass):
        raise InvalidArgumentError(f"load_usd: {path}: the rigid body's mass is {mass} (author "
                                   "physics:mass or a density)")
    return float(mass)


# ---------------------------------------------------------------------------------------------
# joints on import
_JOINT_KINDS = ("SphericalJoint", "RevoluteJoint", "PrismaticJoint", "FixedJoint", "D6Joint")
_DOF_AXIS = {"TransX": 0, "TransY": 1, "TransZ": 2, "RotX": 3, "RotY": 4, "RotZ": 5}
# rotations (x, y, z, w) taking a joint frame's x axis onto its UsdPhysics axis (right-handed)
_X_TO_AXIS = {"X": np.array([0.0, 0.0, 0.0, 1.0]),
              "Y": np.array([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)]),
              "Z": np.array([0.0, -math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)])}


def _token(v):
    return str(v).split(".")[-1]


def _check_joints(desc):
    """Raise, naming the prim, for a joint warpbody cannot simulate (before anything is built)."""
    for kind in ("DistanceJoint", "CustomJoint"):
        if desc.get(kind):
            raise InvalidArgumentError(
                f"load_usd: {desc[kind][0][0]}: {kind}s are not supported (warpbody loads spherical, "
                "revolute, prismatic, fixed and generic 6-DOF joints)")
    for kind in _JOINT_KINDS:
        for p, jd in desc.get(kind, []):
            if not jd.jointEnabled:
                continue
            drives = [d.second for d in jd.jointDrives] if kind == "D6Joint" else (
                [jd.drive] if hasattr(jd, "drive") else [])
            if any(d.enabled for d in drives):
                raise InvalidArgumentError(f"load_usd: {p}: joint drives are not supported")
            if math.isfinite(jd.breakForce) or math.isfinite(jd.breakTorque):
                raise InvalidArgumentError(f"load_usd: {p}: breakable joints are not supported")
            if kind == "SphericalJoint" and jd.limit.enabled:
                raise InvalidArgumentError(f"load_usd: {p}: a spherical joint's cone limit is not "
                                           "supported (warpbody limits the swing per component)")
            if kind == "D6Joint":
                for pair in jd.jointLimits:
                    if pair.second.enabled and _token(pair.first) not in _DOF_AXIS:
                        raise InvalidArgumentError(
                            f"load_usd: {p}: a {_token(pair.first)} limit is not supported")


def _limit_pair(low, high, angular, L):
    """A UsdPhysics limit (degrees or stage units) → warpbody's (lower, upper): low > high is
    UsdPhysics' lock (at 0), ±inf on both sides is free, one-sided limits are closed far away."""
    if low > high:
        return 0.0, 0.0
    if math.isinf(low) and math.isinf(high):
        return 1.0, -1.0
    if angular:
        return max(low / _DEG, -math.pi), min(high / _DEG, math.pi)
    return max(low * L, -LIMIT_INFINITY), min(high * L, LIMIT_INFINITY)


def _joint_limits(kind, jd, L):
    """(lower, upper) per warpbody axis of one parsed joint (the schema's locked axes at 0)."""
    lower, upper = np.zeros(6), np.zeros(6)
    if kind == "SphericalJoint":
        lower[3:], upper[3:] = 1.0, -1.0
    elif kind in ("RevoluteJoint", "PrismaticJoint"):
        a = 3 if kind == "RevoluteJoint" else 0
        lower[a], upper[a] = (_limit_pair(jd.limit.lower, jd.limit.upper, a >= 3, L)
                              if jd.limit.enabled else (1.0, -1.0))
    elif kind == "D6Joint":  # a generic joint: free unless a LimitAPI restricts the axis
        lower[:], upper[:] = 1.0, -1.0
        for pair in jd.jointLimits:
            if pair.second.enabled:
                a = _DOF_AXIS[_token(pair.first)]
                lower[a], upper[a] = _limit_pair(pair.second.lower, pair.second.upper, a >= 3, L)
    return lower, upper


def _mirror_is_exact(lo, hi):
    """Whether swapping a joint's bodies and negating its limits gives the same constraint: the
    twist negates exactly, the swing becomes −(twist-rotated swing), the linear offset −R⁻¹d."""
    def locked0(axes):
        return all(lo[a] == 0.0 and hi[a] == 0.0 for a in axes)

    def free(axes):
        return all(lo[a] > hi[a] for a in axes)

    linear = free(_LINEAR) or locked0(_LINEAR) or locked0(_ANGULAR)
    swing = free((4, 5)) or locked0((4, 5)) or locked0((3,))
    return linear and swing


def _build_joints(stage, desc, world, handles, poses, statics, world_pose, L, to_y, order):
    """Add the parsed joints to ``world`` as constraints; ``handles``/``poses``: loaded body key →
    Body and its warpbody pose (position, rotation); ``statics``: the keys of static bodies."""
    from . import joints as J

    classes = {cls.__name__: cls for cls in (J.Generic6DofConstraint, J.PointToPointConstraint,
                                             J.HingeConstraint, J.SliderConstraint, J.FixedConstraint)}
    default_class = {"SphericalJoint": J.PointToPointConstraint, "RevoluteJoint": J.HingeConstraint,
                     "PrismaticJoint": J.SliderConstraint, "FixedJoint": J.FixedConstraint,
                     "D6Joint": J.Generic6DofConstraint}
    items = sorted(((order.get(p, len(order)), p, kind, jd) for kind in _JOINT_KINDS
                    for p, jd in desc.get(kind, [])), key=lambda t: t[0])
    added = []
    for _, p, kind, jd in items:
        if not jd.jointEnabled:
            continue
        axis = _X_TO_AXIS[_token(jd.axis)] if kind in ("RevoluteJoint", "PrismaticJoint") else _X_TO_AXIS["X"]
        sides = []
        for body_path, rel, pos, rot in ((str(jd.body0), str(jd.rel0), jd.localPose0Position, jd.localPose0Orientation),
                                         (str(jd.body1), str(jd.rel1), jd.localPose1Position, jd.localPose1Orientation)):
            q = np.array([*rot.GetImaginary(), rot.GetReal()], dtype=np.float64)
            q = quat.mul(q / np.linalg.norm(q), axis)
            x = np.array(pos, dtype=np.float64) * L
            if body_path:  # the frame is in that body's (scale-free) frame
                bx, bq = world_pose(body_path)
                x, q = bx + quat.rotate(bq, x), quat.mul(bq, q)
            else:  # in the stage's world space
                x, q = quat.rotate(to_y, x), quat.mul(to_y, q)
            key = body_path or None
            if not body_path and rel:  # a static collider's Xform: the parser made it the world
                key = rel if rel in handles else None
                under = [s for s in statics if s.startswith(rel + "/")]
                if key is None and len(under) == 1:
                    key = under[0]
            if key is not None and key not in handles:
                key = False  # a body not loaded (invisible at the load time)
            sides.append((key, x, q))
        if any(s[0] is False for s in sides):
            warnings.warn(f"load_usd: {p}: the joint's body is not alive at the load time; "
                          "the joint is left out", stacklevel=3)
            continue
        lower, upper = _joint_limits(kind, jd, L)
        if sides[0][0] is None:  # warpbody's body a must be a body: swap, mirror the limits
            if sides[1][0] is None:
                raise InvalidArgumentError(f"load_usd: {p}: the joint links no body")
            if not _mirror_is_exact(lower, upper):
                warnings.warn(f"load_usd: {p}: body0 is the world; the joint is loaded with its "
                              "bodies swapped and its limits mirrored, which is approximate for "
                              "these limits", stacklevel=3)
            sides.reverse()
            lower, upper = -upper, -lower
        frames = []
        for key, x, q in sides:
            if key is None:
                frames.append(J.Transform(x, q / np.linalg.norm(q)))
            else:
                bx, bq = poses[key]
                inv = quat.conj(bq)
                fq = quat.mul(inv, q)
                frames.append(J.Transform(quat.rotate(inv, x - bx), fq / np.linalg.norm(fq)))
        body_a = handles[sides[0][0]]
        body_b = None if sides[1][0] is None else handles[sides[1][0]]
        prim = stage.GetPrimAtPath(p)
        type_attr = prim.GetAttribute("warpbody:constraintType")
        cls = classes.get(type_attr.Get() if type_attr and type_attr.HasValue() else None,
                          default_class[kind])
        fa, fb = frames
        try:
            if cls is J.PointToPointConstraint:
                c = cls(body_a, fa.origin, body_b, fb.origin)
            elif cls is J.HingeConstraint:
                c = cls(body_a, fa.origin, (1.0, 0.0, 0.0), body_b, fb.origin, (1.0, 0.0, 0.0))
            elif cls is J.FixedConstraint:
                c = cls(body_a, body_b)
            else:
                c = cls(body_a, fa, body_b, fb)
            c.frame_a, c.frame_b = fa, fb  # exactly the stage's frames (the twist's zero too)
            for a in range(6):
                c.set_limit(a, lower[a], upper[a])
            for name, param in (("warpbody:stopCfm", J.STOP_CFM), ("warpbody:stopErp", J.STOP_ERP)):
                attr = prim.GetAttribute(name)
                values = list(attr.Get()) if attr and attr.HasValue() else []
                if values and len(values) != 6:
                    raise InvalidArgumentError(f"{name} must have 6 values, got {len(values)}")
                for a, v in enumerate(values):
                    c.set_param(param, v, a)
            attr = prim.GetAttribute("warpbody:maxForce")
            if attr and attr.HasValue():
                c.max_force = float(attr.Get())
            world.add_constraint(c, disable_collisions_between_linked_bodies=not jd.collisionEnabled)
        except (InvalidArgumentError, InvalidHandleError) as e:
            raise InvalidArgumentError(f"load_usd: {p}: {e}") from e
        added.append(c)
    return added
