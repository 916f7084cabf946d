"""USD export: UsdRecorder records a run into a stage (poses, velocities, visibility, materials)."""

import os

import numpy as np

from .. import quat
from .. import validation as _v
from ..bodies import default_filters
from ..errors import InvalidArgumentError, InvalidHandleError
from ..handles import Body
from ..shapes import Box, Capsule, Compound, Cone, ConvexHull, Cylinder, Plane, Sphere, TriangleMesh
from .common import PLANE_HALF_SIZE, USD_EXTENSIONS, _DEG, _Y_TO_Z, _pxr
from .joints import _export_joints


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
        world_index: in a ``World(worlds=n)``, the world to record (its bodies, the shared static
            ones and its constraints): a stage holds one world, so with n > 1 it must be given.

    Call ``record()`` once per frame (after ``world.step``) and ``save()`` at the end (``save`` can
    be called again after more frames; it rewrites the file). Shape, mass, color, friction and
    restitution are taken when a body is first seen; velocities are always the last fixed step's.
    Constraints (``world.constraints``) become UsdPhysics joints under /World/joints (see
    ``_export_joints``). Joints are not time-sampled in UsdPhysics: the file holds the constraints
    that were in the world at the last ``record()``, with their settings at ``save()``.
    """

    def __init__(self, world, path, fps=60.0, up_axis="Y", interpolated=False, world_index=None):
        _pxr()
        _v.world(world)
        if world_index is None and world.num_worlds > 1:
            raise InvalidArgumentError(f"this World has {world.num_worlds} worlds and a USD stage holds one: pass "
                                       "world_index= (UsdRecorder(world, path, world_index=k))")
        self.world_index = None if world_index is None else _v.integer(
            world_index, "world_index", lo=0, hi=world.num_worlds - 1,
            what=f"a world index in [0, {world.num_worlds - 1}] or None")
        path = _v.path(path, "path")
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
        self.interpolated = _v.flag(interpolated, "interpolated")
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
        self._filter = []  # (collision group, mask) per recorded body
        self._first = np.zeros(0, dtype=np.int64)
        self._last = np.zeros(0, dtype=np.int64)
        self._constraints = []  # the world's constraints at the last record()

    # -- recording ------------------------------------------------------------------------------
    @property
    def frame_count(self):
        """Frames recorded so far."""
        return len(self._times)

    @property
    def constraints(self):
        """The world's constraints at the last ``record()`` (a list copy)."""
        return list(self._constraints)

    @property
    def time_codes(self):
        """The recorded frames' time codes (time × fps)."""
        return np.array(self._times, dtype=np.float64)

    def body_path(self, body):
        """Prim path (str) of a recorded body's Xform: /World/bodies/body_<slot>_<generation> (a
        destroyed body keeps its path: the recording names it)."""
        _recorded_body(self.world, body)
        return f"/World/bodies/body_{int(body.index)}_{int(body.generation)}"

    def geometry_path(self, body):
        """Prim path of the body's shape prim (the key ``load_usd`` uses for static colliders); a
        compound's is an Xform holding a collider per child (``.../geom/child_<kk>/geom``), and a static
        compound is keyed by its body path, a rigid body with rigidBodyEnabled false)."""
        _recorded_body(self.world, body)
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
                h = w.pipeline.graph_dt or 0.0
                alpha = float(w.pipeline.alpha.numpy()[0])
                time = w.time - h * (1.0 - alpha)
        # rounded so that accumulated step times land on whole frames (5.999999999999999 → 6)
        t = round(_v.scalar(time, "time") * self.fps, 6)
        if self._times and t < self._times[-1]:
            raise InvalidArgumentError(
                f"record(time): time code {t:g} is before the last one ({self._times[-1]:g})")
        if self._times and t == self._times[-1]:
            self._drop_last_frame()  # a frame at the same time replaces it
        bodies = w.bodies if self.world_index is None else w.bodies_in_world(self.world_index, with_shared=True)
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
        if self.world_index is not None:  # the recorded world's (a constraint stays within one)
            seen = set(idx.tolist())
            self._constraints = [c for c in self._constraints if c.body_a.index in seen]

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
        group = st.read("collision_group", slots).astype(np.int64)
        mask = st.read("collision_mask", slots).astype(np.int64)
        static = st.read("inv_mass", slots) == 0
        for k, s in enumerate(slots.tolist()):
            self._key.append((s, int(gens[k])))
            self._shape.append(st.shapes[s])
        self._static.extend(static.tolist())
        self._mass.extend(mass.tolist())
        self._inertia.extend(inertia.tolist())
        self._color.extend(color.tolist())
        self._friction.extend(fr.tolist())
        self._restitution.extend(re.tolist())
        self._filter.extend(zip(group.tolist(), mask.tolist()))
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
        surfaces = np.concatenate([fric, rest], axis=1)  # the bodies', then compound children's own
        own = np.array([(m.friction, m.restitution) for s in self._shape if isinstance(s, Compound)
                        for m in s.materials if m is not None], dtype=np.float32).reshape(-1, 2)
        pairs, material_of = np.unique(np.concatenate([surfaces, own]), axis=0, return_inverse=True)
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
        row = {tuple(p): k for k, p in enumerate(pairs.tolist())}

        def child_material(m):  # a compound child's wb.Material: its prim
            return materials[row[tuple(np.array([m.friction, m.restitution], np.float32).tolist())]]

        for b in range(n):
            seen = self._first[b] <= self._last[b]
            attrs.append(self._define_body(stage, b, materials[int(material_of.reshape(-1)[b])], child_material)
                         if seen else None)
        self._write_samples(stage, attrs)
        self._export_filtered_pairs(stage)
        _export_joints(stage, self)
        return stage

    def _export_filtered_pairs(self, stage):
        """Pairs set to ignore each other (Body.set_ignore_collision_check) at ``save()``, both of
        them recorded: PhysicsFilteredPairsAPI on the lower slot's body prim, naming the other."""
        UsdPhysics = _pxr()[4]
        recorded = set(self._key)
        st = self.world.bodies_storage
        for a, b in self.world.joint_storage.ignored_pairs():
            keys = [(s, int(st.generation[s])) for s in (a, b)]
            if all(k in recorded for k in keys):
                prim = stage.GetPrimAtPath(f"/World/bodies/body_{keys[0][0]}_{keys[0][1]}")
                UsdPhysics.FilteredPairsAPI.Apply(prim).GetFilteredPairsRel().AddTarget(
                    f"/World/bodies/body_{keys[1][0]}_{keys[1][1]}")

    def _define_body(self, stage, b, material, child_material):
        Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
        slot, gen = self._key[b]
        path = f"/World/bodies/body_{slot}_{gen}"
        xf = UsdGeom.Xform.Define(stage, path)
        translate = xf.AddTranslateOp(UsdGeom.XformOp.PrecisionFloat)
        orient = xf.AddOrientOp(UsdGeom.XformOp.PrecisionFloat)
        shape = self._shape[b]
        if isinstance(shape, Compound):  # a collider per child, each under an Xform at its pose in the body
            UsdGeom.Xform.Define(stage, path + "/geom")
            geoms = []
            for k, ((s, p, q), m) in enumerate(zip(shape.local_children, shape.materials)):
                cx = UsdGeom.Xform.Define(stage, f"{path}/geom/child_{k:02d}")  # (names in child order)
                cx.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*np.asarray(p).tolist()))
                cx.AddOrientOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Quatd(float(q[3]), *np.asarray(q[:3]).tolist()))
                geoms.append((_define_geometry(stage, f"{path}/geom/child_{k:02d}/geom", s), s,
                              material if m is None else child_material(m)))
        else:
            geoms = [(_define_geometry(stage, path + "/geom", shape), shape, material)]
        group, mask = self._filter[b]
        for geom, s, surface in geoms:
            geom.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(
                Vt.Vec3fArray([Gf.Vec3f(*self._color[b])]))
            UsdPhysics.CollisionAPI.Apply(geom.GetPrim())
            if isinstance(s, (Plane, ConvexHull, TriangleMesh)):
                UsdPhysics.MeshCollisionAPI.Apply(geom.GetPrim()).CreateApproximationAttr(
                    UsdPhysics.Tokens.convexHull if isinstance(s, ConvexHull) else UsdPhysics.Tokens.none)
            UsdShade.MaterialBindingAPI.Apply(geom.GetPrim()).Bind(
                surface, UsdShade.Tokens.weakerThanDescendants, "physics")
            if (group, mask) != tuple(int(x[0]) for x in default_filters([self._static[b]])):
                # Bullet's filter bits have no UsdPhysics form (collision groups filter whole groups)
                geom.GetPrim().CreateAttribute("warpbody:collisionGroup", Sdf.ValueTypeNames.Int, True).Set(int(group))
                geom.GetPrim().CreateAttribute("warpbody:collisionMask", Sdf.ValueTypeNames.Int, True).Set(int(mask))
        vel = ang = None
        if self._static[b] and isinstance(shape, Compound):  # one body (a disabled one: static), not a collider each
            UsdPhysics.RigidBodyAPI.Apply(xf.GetPrim()).CreateRigidBodyEnabledAttr(False)
        if not self._static[b]:
            rb = UsdPhysics.RigidBodyAPI.Apply(xf.GetPrim())
            vel = rb.CreateVelocityAttr()
            ang = rb.CreateAngularVelocityAttr()
            mass = UsdPhysics.MassAPI.Apply(xf.GetPrim())
            mass.CreateMassAttr(float(self._mass[b]))
            mass.CreateDiagonalInertiaAttr(Gf.Vec3f(*self._inertia[b]))
            if not np.any(np.asarray(self._inertia[b]) != 0.0):
                import warnings

                from ..errors import WarpbodyWarning
                warnings.warn(f"UsdRecorder: {path}: every moment of inertia is 0 (the body does not turn), which "
                              "UsdPhysics reads as a diagonalInertia not set: loaded back, the body turns with its "
                              "shape's inertia", WarpbodyWarning, stacklevel=3)
            mass.CreateCenterOfMassAttr(Gf.Vec3f(0.0, 0.0, 0.0))  # the body origin is the centre of mass
            mass.CreatePrincipalAxesAttr(Gf.Quatf(1.0, 0.0, 0.0, 0.0))
            if isinstance(shape, Compound) and shape.masses is not None:  # each collider's own share
                for (geom, _, _), f in zip(geoms, shape.masses):
                    UsdPhysics.MassAPI.Apply(geom.GetPrim()).CreateMassAttr(float(f * self._mass[b]))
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


def _recorded_body(world, body):
    """A handle of ``world``'s (live or destroyed: the recording may name a destroyed one)."""
    if not isinstance(body, Body):
        raise InvalidHandleError(f"body must be a body handle, got {body!r:.60}")
    if body.world is not world:
        raise InvalidHandleError(f"{body!r} belongs to another world than the recorder's")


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
    elif isinstance(shape, Cone):
        # UsdGeom's cone is centred at half height; warpbody's origin is its centroid, h/2 lower
        r, h = shape.radius, shape.half_height
        g = UsdGeom.Cone.Define(stage, path)
        g.CreateRadiusAttr(r)
        g.CreateHeightAttr(2.0 * h)
        g.CreateAxisAttr(UsdGeom.Tokens.y)
        g.CreateExtentAttr([Gf.Vec3f(-r, -h, -r), Gf.Vec3f(r, h, r)])
        g.AddTranslateOp(UsdGeom.XformOp.PrecisionFloat).Set(Gf.Vec3f(0.0, 0.5 * h, 0.0))
    elif isinstance(shape, Plane):
        pts = _plane_quad(np.asarray(shape.normal), shape.offset)
        g = UsdGeom.Mesh.Define(stage, path)
        g.CreatePointsAttr([Gf.Vec3f(*p) for p in pts.tolist()])
        g.CreateFaceVertexCountsAttr([4])
        g.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        g.CreateExtentAttr([Gf.Vec3f(*pts.min(0).tolist()), Gf.Vec3f(*pts.max(0).tolist())])
        g.CreateDoubleSidedAttr(False)
        g.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    elif isinstance(shape, ConvexHull):  # its vertices and faces in the body's frame
        v = np.asarray(shape.vertices)
        g = UsdGeom.Mesh.Define(stage, path)
        g.CreatePointsAttr([Gf.Vec3f(*p) for p in v.tolist()])
        g.CreateFaceVertexCountsAttr([len(f) for f in shape.faces])
        g.CreateFaceVertexIndicesAttr([i for f in shape.faces for i in f])
        g.CreateExtentAttr([Gf.Vec3f(*v.min(0).tolist()), Gf.Vec3f(*v.max(0).tolist())])
        g.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    elif isinstance(shape, TriangleMesh):  # its triangles in the body's frame, either side solid
        v = np.asarray(shape.vertices)
        g = UsdGeom.Mesh.Define(stage, path)
        g.CreatePointsAttr([Gf.Vec3f(*p) for p in v.tolist()])
        g.CreateFaceVertexCountsAttr([3] * len(shape.triangles))
        g.CreateFaceVertexIndicesAttr(np.asarray(shape.triangles).reshape(-1).tolist())
        g.CreateExtentAttr([Gf.Vec3f(*v.min(0).tolist()), Gf.Vec3f(*v.max(0).tolist())])
        g.CreateDoubleSidedAttr(True)
        g.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        # a one-quad or one-triangle static mesh reads back as a plane (foreign grounds are): this one is a mesh
        g.GetPrim().CreateAttribute("warpbody:triangleMesh", Sdf.ValueTypeNames.Bool, True).Set(True)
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
