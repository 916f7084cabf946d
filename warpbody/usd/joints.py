"""The joint mapping both ways: warpbody constraints ↔ UsdPhysics joints (export and load)."""

import math
import warnings

import numpy as np

from .. import quat
from ..errors import InvalidArgumentError, InvalidHandleError
from .common import _DEG, _Y_TO_Z, _pxr


# joints: UsdPhysics schema per preset, the DOF names of UsdPhysics.LimitAPI per warpbody axis
_LIMIT_DOFS = ("transX", "transY", "transZ", "rotX", "rotY", "rotZ")
_LINEAR, _ANGULAR = (0, 1, 2), (3, 4, 5)
# a one-sided or unbounded linear limit read from USD (±inf) becomes this [m]: far beyond any scene,
# finite so that the solver's float32 arithmetic stays finite
LIMIT_INFINITY = 1.0e9


def _locked_at_zero(c, axes):
    return all(c.lower_limits[a] == 0.0 and c.upper_limits[a] == 0.0 for a in axes)


def _joint_kind(c):
    """The UsdPhysics joint schema that expresses ``c`` exactly: a preset's own (spherical,
    revolute, prismatic, fixed) while its limits still have the preset's pattern, else the generic
    6-DOF joint (UsdPhysics.Joint with LimitAPI per axis)."""
    from ..joints import FixedConstraint, HingeConstraint, PointToPointConstraint, SliderConstraint

    if isinstance(c, PointToPointConstraint) and _locked_at_zero(c, _LINEAR) and all(
            c.lower_limits[a] > c.upper_limits[a] for a in _ANGULAR) and all(c.drive(a) is None for a in _ANGULAR):
        # (a SphericalJoint carries no drives: a driven ball joint goes out as a generic one)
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
    Drives (``set_drive``) go out as UsdPhysics.DriveAPI:<dof> ("angular" on a revolute joint,
    "linear" on a prismatic one, transX…rotZ on a generic one) in SI units and degrees: exact.
    Bullet's motors have no UsdPhysics form (a rigid velocity row is a drive of infinite damping)
    and go out as custom attributes only. Custom attributes, which other tools ignore and
    ``load_usd`` restores exactly: warpbody:constraintType (the Python class name),
    warpbody:stopCfm and warpbody:stopErp (double[6], per axis), warpbody:maxForce (double, N;
    inf: none), and with a motor warpbody:motor<Field> (double[6] per axis, MOTOR_ATTRIBUTES)."""
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    constraints = recorder.constraints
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
        lo, hi = c.lower_limits, c.upper_limits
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
            Vt.DoubleArray(c.stop_cfm.tolist()))
        prim.CreateAttribute("warpbody:stopErp", Sdf.ValueTypeNames.DoubleArray, True).Set(
            Vt.DoubleArray(c.stop_erp.tolist()))
        prim.CreateAttribute("warpbody:maxForce", Sdf.ValueTypeNames.Double, True).Set(float(c.max_force))
        for a in range(6):
            d = c.drive(a)
            if d is None:
                continue
            dof = {"revolute": "angular", "prismatic": "linear"}.get(kind, _LIMIT_DOFS[a])
            s = _DEG if a >= 3 else 1.0  # (per degree: the gains divide by it)
            api = UsdPhysics.DriveAPI.Apply(prim, dof)
            api.CreateTypeAttr("acceleration" if d["acceleration"] else "force")
            api.CreateTargetPositionAttr(float(d["target_position"] * s))
            api.CreateTargetVelocityAttr(float(d["target_velocity"] * s))
            api.CreateStiffnessAttr(float(d["stiffness"] if d["acceleration"] else d["stiffness"] / s))
            api.CreateDampingAttr(float(d["damping"] if d["acceleration"] else d["damping"] / s))
            api.CreateMaxForceAttr(float(d["max_force"]))
        if any(c.motor_enabled):
            for name, attr in MOTOR_ATTRIBUTES.items():
                prim.CreateAttribute(name, Sdf.ValueTypeNames.DoubleArray, True).Set(
                    Vt.DoubleArray(np.asarray(getattr(c, attr), dtype=np.float64).tolist()))
        paths.append(path)
    return paths




# a constraint's Bullet motors as custom attributes: name → the constraint's read-only property
MOTOR_ATTRIBUTES = {"warpbody:motorEnabled": "motor_enabled", "warpbody:servoEnabled": "servo_enabled",
                    "warpbody:motorTargetVelocity": "target_velocities", "warpbody:motorMaxForce": "max_motor_forces",
                    "warpbody:motorServoTarget": "servo_targets", "warpbody:motorCfm": "motor_cfms",
                    "warpbody:motorErp": "motor_erps"}
_JOINT_KINDS = ("SphericalJoint", "RevoluteJoint", "PrismaticJoint", "FixedJoint", "D6Joint")
_DOF_AXIS = {"TransX": 0, "TransY": 1, "TransZ": 2, "RotX": 3, "RotY": 4, "RotZ": 5}
# rotations (x, y, z, w) taking a joint frame's x axis onto its UsdPhysics axis (right-handed)
_X_TO_AXIS = {"X": np.array([0.0, 0.0, 0.0, 1.0]),
              "Y": np.array([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)]),
              "Z": np.array([0.0, -math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)])}


def _token(v):
    return str(v).split(".")[-1]


# the DriveAPI instances each joint schema carries (UsdPhysics' parser drops the others unread)
_DRIVE_DOFS = {"SphericalJoint": (), "FixedJoint": (), "RevoluteJoint": ("angular",),
               "PrismaticJoint": ("linear",), "D6Joint": _LIMIT_DOFS}


def _check_joints(desc, stage):
    """Raise, naming the prim, for a joint warpbody cannot simulate (before anything is built)."""
    for kind, dofs in _DRIVE_DOFS.items():
        for p, jd in desc.get(kind, []):
            for schema in stage.GetPrimAtPath(p).GetAppliedSchemas():
                if schema.startswith("PhysicsDriveAPI:") and schema.split(":", 1)[1] not in dofs:
                    raise InvalidArgumentError(
                        f"load_usd: {p}: a {kind}'s {schema} is not supported (its drives: "
                        f"{', '.join(dofs) or 'none'}; a generic joint takes transX…rotZ)")
    for kind in ("DistanceJoint", "CustomJoint"):
        if desc.get(kind):
            raise InvalidArgumentError(
                f"load_usd: {desc[kind][0][0]}: {kind}s are not supported (warpbody loads spherical, "
                "revolute, prismatic, fixed and generic 6-DOF joints)")
    for kind in _JOINT_KINDS:
        for p, jd in desc.get(kind, []):
            if not jd.jointEnabled:
                continue
            if kind == "D6Joint":
                for pair in jd.jointDrives:
                    if pair.second.enabled and _token(pair.first) not in _DOF_AXIS:
                        raise InvalidArgumentError(f"load_usd: {p}: a {_token(pair.first)} drive is not supported")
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


def _joint_drives(kind, jd):
    """[(warpbody axis, UsdPhysics.JointDrive)] of one parsed joint's enabled drives."""
    if kind == "D6Joint":
        return [(_DOF_AXIS[_token(pair.first)], pair.second) for pair in jd.jointDrives if pair.second.enabled]
    if kind in ("RevoluteJoint", "PrismaticJoint") and jd.drive.enabled:
        return [(3 if kind == "RevoluteJoint" else 0, jd.drive)]
    return []


def _drive_args(a, d, L, M, sign):
    """``set_drive``'s keyword arguments for a UsdPhysics drive on warpbody axis ``a``: SI units and
    radians from stage units and degrees (force gains are per degree, acceleration gains are not
    per unit of angle); ``sign`` −1 when the joint's bodies were swapped."""
    angular = a >= 3
    to_unit = 1.0 / _DEG if angular else L  # a coordinate's stage unit, in rad or m
    force = M * L * L if angular else M * L  # a stage force (torque) in N (N m)
    target = sign * float(d.targetPosition) * to_unit
    if angular:
        target = math.remainder(target, 2.0 * math.pi)
    gain = 1.0 if d.acceleration else force / to_unit
    limit = float(d.forceLimit)
    return dict(stiffness=float(d.stiffness) * gain, damping=float(d.damping) * gain, target_position=target,
                target_velocity=sign * float(d.targetVelocity) * to_unit,
                max_force=limit * force if math.isfinite(limit) else math.inf, acceleration=bool(d.acceleration))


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


def _build_joints(reader, desc, world, loaded):
    """Add the parsed joints to ``world`` as constraints, in stage order; ``reader``: the
    load.StageReader of the stage, ``loaded``: the load.LoadedBodies made from it."""
    stage, L, to_y, order, world_pose = reader.stage, reader.L, reader.to_y, reader.order, reader.world_pose
    handles, poses, statics = loaded.handles, loaded.poses, loaded.statics
    from .. import joints as J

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
        sign = 1.0
        if sides[0][0] is None:  # warpbody's body a must be a body: swap, mirror the limits
            if sides[1][0] is None:
                raise InvalidArgumentError(f"load_usd: {p}: the joint links no body")
            if not _mirror_is_exact(lower, upper):
                warnings.warn(f"load_usd: {p}: body0 is the world; the joint is loaded with its "
                              "bodies swapped and its limits mirrored, which is approximate for "
                              "these limits", stacklevel=3)
            sides.reverse()
            lower, upper = -upper, -lower
            sign = -1.0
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
            for a, d in _joint_drives(kind, jd):
                c.set_drive(a, **_drive_args(a, d, L, reader.M, sign))
            _load_motors(prim, c)
            world.add_constraint(c, disable_collisions_between_linked_bodies=not jd.collisionEnabled)
        except (InvalidArgumentError, InvalidHandleError) as e:
            raise InvalidArgumentError(f"load_usd: {p}: {e}") from e
        added.append(c)
    return added


def _load_motors(prim, c):
    """Bullet motors from warpbody:motor* attributes (``_export_joints``), if any."""
    from .. import joints as J

    values = {}
    for name in MOTOR_ATTRIBUTES:
        attr = prim.GetAttribute(name)
        if attr and attr.HasValue():
            v = list(attr.Get())
            if len(v) != 6:
                raise InvalidArgumentError(f"{name} must have 6 values, got {len(v)}")
            values[name] = v
    if not values:
        return
    missing = sorted(set(MOTOR_ATTRIBUTES) - set(values))
    if missing:
        raise InvalidArgumentError(f"the motor attributes {missing} are missing")
    for a in range(6):
        c.set_param(J.CFM, values["warpbody:motorCfm"][a], a)
        c.set_param(J.ERP, values["warpbody:motorErp"][a], a)
        c.set_target_velocity(a, values["warpbody:motorTargetVelocity"][a])
        c.set_max_motor_force(a, values["warpbody:motorMaxForce"][a])
        c.set_servo_target(a, values["warpbody:motorServoTarget"][a])
        if values["warpbody:motorEnabled"][a]:
            c.enable_motor(a)
            c.set_servo(a, bool(values["warpbody:servoEnabled"][a]))
