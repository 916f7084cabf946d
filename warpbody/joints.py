"""Generic 6-DOF constraints (Bullet's btGeneric6DofConstraint), presets built on them, and the host
side of the joint stage (kernels/joints.py).

Axes 0–2 are linear (pivot B − pivot A along frame A's axes), 3–5 angular (twist about frame A's x,
then the y and z components of the swing rotation vector; see kernels/joints.py for why not Euler
angles). Per axis, as Bullet: lower == upper locks it, lower > upper frees it, lower < upper limits
it. New constraints lock every axis (Bullet's 6-DOF starts with linear locked, angular locked).

CFM and ERP (Bullet's meaning; defaults stop ERP 0.2, stop CFM 0 as Bullet's 6-DOF). For a fixed
step h, Bullet's row iteration is Δλ = m(b − Jv) − CFM·λ with b = −ERP·C/h. So CFM = 0 is rigid and
ERP is the fraction of the error removed per step (1 corrects an offset in one step); a larger CFM
is softer: the converged impulse is the rigid one divided by (1 + CFM), so CFM → ∞ has no effect.
The row it converges to is an implicit spring–damper per unit effective mass m:

    stiffness k = m·ERP / (CFM·h²)          damping c = m·(1 − ERP) / (CFM·h)
    ω = √(ERP / CFM) / h                     ζ = (1 − ERP) / (2 √(ERP·CFM))
    CFM = 1 / (hω (hω + 2ζ))                 ERP = hω / (hω + 2ζ)

(REFERENCES' mapping ERP = hk/(hk + c), CFM = 1/(hk + c), with Bullet's CFM per unit effective mass
and per step). The solver applies it with Box2D v3's soft-constraint coefficients at each substep,
so the physical spring does not depend on the substep count. A rigid row (CFM 0) closes ERP of
its error per step in the position projection after the substeps (its velocity bias only holds it
where the step began); a force-capped pull, which the projection leaves alone, removes
1 − (1 − ERP)^(1/n) of its error per substep by its bias. A step shorter than 1 ms gets the rate and
the spring of a 1 ms step (kernels/joints.py, MIN_SOFTNESS_STEP): every coefficient stays finite for
any step, where ERP / h and ERP / (CFM h²) grow without bound. See ``cfm_erp_from_frequency``,
``frequency_from_cfm_erp``, ``cfm_erp_from_spring`` and ``spring_from_cfm_erp``.

Device buffers: declared on JointStorage, one row per joint (J = joint capacity; rows
[0, count) are live, packed); ``JointStorage.describe()`` prints the table.
"""

import math
import weakref

import numpy as np
import warp as wp

from . import quat
from . import validation as _v
from .buffers import Buffer, describe, fields
from . import island
from .errors import InvalidArgumentError, InvalidHandleError
from .handles import Body, check, is_live
from .kernels import joints as k
from .launch import grid_threads

# Bullet's parameter ids (btConstraintParams)
ERP, STOP_ERP, CFM, STOP_CFM = 1, 2, 3, 4
DEFAULT_STOP_ERP = 0.2
DEFAULT_STOP_CFM = 0.0
DEFAULT_MOTOR_ERP = 0.9  # a servo closes this fraction of its distance per step (Bullet's 6-DOF spring2 default)
DEFAULT_MOTOR_CFM = 0.0  # a rigid motor
MAX_MOTOR_SPEED = 1.0e6  # [m/s, rad/s] |target velocity| at most this (float32's room in the rows)
LINEAR_LIMIT = 1.0e9  # [m] |servo or drive target| of a linear axis at most this (wb.usd.LIMIT_INFINITY)
MIN_COLOR_SLOTS = 8  # color launches per joint pass at least (a grid of joints needs 4 to 6 colors)


# ----------------------------------------------------------------------------------------------
# softness conversions (per unit effective mass; see the module docstring)
def cfm_erp_from_frequency(hertz, damping_ratio, dt=1.0 / 60.0):
    """(CFM, ERP) of a spring of natural frequency ``hertz`` and damping ratio ζ at step ``dt``."""
    f = _v.positive(hertz, "hertz")
    z = _v.non_negative(damping_ratio, "damping_ratio")
    h = _v.positive(dt, "dt")
    hw = h * 2.0 * math.pi * f
    return 1.0 / (hw * (hw + 2.0 * z)), hw / (hw + 2.0 * z)


def frequency_from_cfm_erp(cfm, erp, dt=1.0 / 60.0):
    """(hertz, damping ratio) of the spring Bullet's (CFM > 0, ERP > 0) make at step ``dt``."""
    c = _v.positive(cfm, "cfm")
    e = _check_erp(erp)
    h = _v.positive(dt, "dt")
    omega = math.sqrt(e / c) / h
    return omega / (2.0 * math.pi), (1.0 - e) / (2.0 * math.sqrt(e * c))


def cfm_erp_from_spring(stiffness, damping, dt=1.0 / 60.0, effective_mass=1.0):
    """(CFM, ERP) of stiffness k [N/m or N m/rad] and damping c acting on ``effective_mass``."""
    kk = _v.non_negative(stiffness, "stiffness")
    c = _v.non_negative(damping, "damping")
    h = _v.positive(dt, "dt")
    m = _v.positive(effective_mass, "effective_mass")
    if kk == 0.0 and c == 0.0:
        raise InvalidArgumentError("stiffness and damping are both 0: that is no constraint")
    return m / (h * (h * kk + c)), h * kk / (h * kk + c)


def spring_from_cfm_erp(cfm, erp, dt=1.0 / 60.0, effective_mass=1.0):
    """(stiffness, damping) that Bullet's (CFM > 0, ERP) amount to on ``effective_mass``."""
    c = _v.positive(cfm, "cfm")
    e = _check_erp(erp, allow_zero=True)
    h = _v.positive(dt, "dt")
    m = _v.positive(effective_mass, "effective_mass")
    return m * e / (c * h * h), m * (1.0 - e) / (c * h)


def _check_erp(erp, allow_zero=False):
    e = _v.scalar(erp, "erp")
    if not ((0.0 <= e if allow_zero else 0.0 < e) and e <= 1.0):
        raise InvalidArgumentError(f"ERP must be in {'[0' if allow_zero else '(0'}, 1], got {e}")
    return e


# ----------------------------------------------------------------------------------------------
class Transform:
    """A rigid frame: ``origin`` [m] and ``rotation`` (x, y, z, w), mapping local points p to
    ``rotation · p + origin``. Assigning either attribute of a frame that belongs to an added
    constraint takes effect at the next step.

    ``a * b`` composes (apply b, then a), ``inverse()`` undoes, ``transform_point`` /
    ``transform_vector`` map (3,) or (n, 3) arrays."""

    __array_ufunc__ = None  # ``numpy_array * t`` asks Transform.__rmul__, which refuses clearly

    def __init__(self, origin=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0, 1.0)):
        self._origin = _v.vec3(origin, "origin")
        self._rotation = _v.quat(rotation)
        self._owners = []

    def __repr__(self):
        return f"Transform(origin={self._origin.tolist()}, rotation={self._rotation.tolist()})"

    @property
    def origin(self):
        """[m] (3,) a read-only copy: assign ``t.origin = ...`` to change it."""
        return _v.read_only(self._origin.copy())

    @origin.setter
    def origin(self, value):
        self._origin = _v.vec3(value, "origin")
        self._changed()

    @property
    def rotation(self):
        """(4,) unit quaternion (x, y, z, w); a read-only copy: assign ``t.rotation = ...`` to change it."""
        return _v.read_only(self._rotation.copy())

    @rotation.setter
    def rotation(self, value):
        self._rotation = _v.quat(value)
        self._changed()

    def copy(self):
        """A new Transform with the same origin and rotation (owned by no constraint)."""
        return Transform(self._origin, self._rotation)

    def inverse(self):
        """The transform that undoes this one: ``t.inverse().transform_point(t.transform_point(p)) == p``."""
        qc = quat.conj(self._rotation)
        return Transform(-quat.rotate(qc, self._origin), qc)

    def __mul__(self, other):
        """``a * b``: apply b, then a (the frame b expressed in a's parent frame)."""
        if not isinstance(other, Transform):
            raise InvalidArgumentError(
                f"a Transform composes only with a Transform (a * b), got {other!r:.60}; "
                "map points with transform_point, vectors with transform_vector")
        q = quat.mul(self._rotation, other._rotation)
        return Transform(self._origin + quat.rotate(self._rotation, other._origin), q / np.linalg.norm(q))

    def __rmul__(self, other):
        raise InvalidArgumentError(
            f"cannot multiply {other!r:.60} by a Transform; use t.transform_point(p) or t.transform_vector(v)")

    def transform_point(self, p):
        """[m] points (3,) or (n, 3), local → parent frame: rotation · p + origin (a new array)."""
        return quat.rotate(self._rotation, _vectors(p, "p")) + self._origin

    def transform_vector(self, v):
        """Directions (3,) or (n, 3), rotated only (no origin): rotation · v (a new array)."""
        return quat.rotate(self._rotation, _vectors(v, "v"))

    def _changed(self):
        for ref in self._owners:
            c = ref()
            if c is not None:
                c._frames_changed()


def _vectors(value, name):
    """A finite float64 (3,) or (n, 3) array."""
    a = _v.real_array(value, name, "a (3,) or (n, 3) array of numbers")  # refuses complex, str, bool by name
    if a.shape != (3,) and (a.ndim != 2 or a.shape[1] != 3):
        raise InvalidArgumentError(f"{name} must have shape (3,) or (n, 3), got {a.shape}")
    return _v.batch(a.reshape(-1, 3), None, 3, name).reshape(a.shape)  # finite in float32, as stored


def _as_transform(t, name):
    if t is None:
        return None
    if isinstance(t, Transform):
        return t
    raise InvalidArgumentError(f"{name} must be a wb.Transform, got {t!r}")


class Generic6DofConstraint:
    """Bullet's generic 6-DOF constraint between ``body_a`` (frame_a in a's local space) and
    ``body_b`` (frame_b in b's local space) or, with ``body_b=None``, the world (frame_b in world
    space; by default frame A's current world pose, so the constraint starts satisfied).

    Every axis starts locked. ``set_param(STOP_CFM | STOP_ERP, value, axis)`` sets an axis'
    softness (axis None: all six), ``max_force`` caps the pull of the locked linear axes."""

    def __init__(self, body_a, frame_a=None, body_b=None, frame_b=None):
        if not isinstance(body_a, Body):
            raise InvalidHandleError(f"body_a must be a body handle, got {body_a!r}")
        if body_b is not None and not isinstance(body_b, Body):
            raise InvalidHandleError(f"body_b must be a body handle or None, got {body_b!r}")
        if body_b is not None and body_b == body_a:
            raise InvalidArgumentError("a constraint needs two different bodies (or the world)")
        if body_b is not None and body_b.world is not body_a.world:
            raise InvalidHandleError("body_a and body_b belong to different worlds")
        check(body_a.world, body_a)
        if body_b is not None:
            check(body_a.world, body_b)
        frame_a = _as_transform(frame_a, "frame_a") or Transform()
        frame_b = _as_transform(frame_b, "frame_b")
        if frame_b is None:  # B's frame where A's frame is now: the constraint starts satisfied
            frame_b = _relative_frame(body_a, frame_a, body_b)
        self._body_a, self._body_b = body_a, body_b
        self._frame_a, self._frame_b = frame_a, frame_b
        for f in (frame_a, frame_b):
            f._owners.append(weakref.ref(self))
        self._lower = np.zeros(6)
        self._upper = np.zeros(6)
        self._cfm = np.full(6, DEFAULT_STOP_CFM)
        self._erp = np.full(6, DEFAULT_STOP_ERP)
        self._max_force = math.inf
        # motors (Bullet's) and drives (UsdPhysics'), per axis; see enable_motor and set_drive
        self._motor = np.zeros(6, bool)
        self._servo = np.zeros(6, bool)
        self._target_velocity = np.zeros(6)
        self._max_motor_force = np.zeros(6)
        self._servo_target = np.zeros(6)
        self._motor_cfm = np.full(6, DEFAULT_MOTOR_CFM)
        self._motor_erp = np.full(6, DEFAULT_MOTOR_ERP)
        self._drive = np.zeros(6, bool)
        self._drive_acceleration = np.zeros(6, bool)
        self._drive_stiffness = np.zeros(6)
        self._drive_damping = np.zeros(6)
        self._drive_target_position = np.zeros(6)
        self._drive_target_velocity = np.zeros(6)
        self._drive_max_force = np.full(6, math.inf)
        self._world = None  # set while added
        self._slot = -1
        self._disable_collisions = False

    def __repr__(self):
        return f"{type(self).__name__}(body_a={self.body_a!r}, body_b={self.body_b!r})"

    @property
    def body_a(self):
        """Body a's handle (read-only: a constraint joins the bodies it was made with)."""
        return self._body_a

    @property
    def body_b(self):
        """Body b's handle, or None for the world (read-only)."""
        return self._body_b

    # frames ------------------------------------------------------------------------------------
    @property
    def frame_a(self):
        """Frame A in body a's local frame (the Transform itself: editing its attributes, or
        assigning a new one, takes effect at the next step)."""
        return self._frame_a

    @frame_a.setter
    def frame_a(self, t):
        self._replace_frame("_frame_a", _as_transform(t, "frame_a"))

    @property
    def frame_b(self):
        """Frame B in body b's local frame, or in the world's without body b (as ``frame_a``)."""
        return self._frame_b

    @frame_b.setter
    def frame_b(self, t):
        self._replace_frame("_frame_b", _as_transform(t, "frame_b"))

    def _replace_frame(self, name, t):
        if t is None:
            raise InvalidArgumentError("a constraint frame cannot be None")
        old = getattr(self, name)
        old._owners = [r for r in old._owners if r() is not self]  # edits of the old one: not ours
        t._owners.append(weakref.ref(self))
        setattr(self, name, t)
        self._frames_changed()

    def _frames_changed(self):
        if self._world is not None:
            self._world.joint_storage.mark_dirty(self)
            wake_constraint(self._world, self)

    # limits and parameters -----------------------------------------------------------------------
    def set_linear_limits(self, lower, upper):
        """[m] per axis of frame A; lower == upper locks, lower > upper frees, lower < upper limits.
        Limits are finite (±inf is refused, as by ``set_limit``: free an axis with lower > upper)."""
        self._set_limits(0, lower, upper, "linear")

    def set_angular_limits(self, lower, upper):
        """[rad] twist (x) and swing components (y, z); same rules as the linear limits."""
        lo, hi = _limit_vec(lower, "lower"), _limit_vec(upper, "upper")
        for i in range(3):
            if lo[i] <= hi[i] and (lo[i] < -math.pi or hi[i] > math.pi):
                raise InvalidArgumentError(f"angular limits must lie in [-pi, pi] (axis {i + 3})")
        self._set_limits(3, lo, hi, "angular")

    def _set_limits(self, start, lower, upper, name):
        lo, hi = _limit_vec(lower, "lower"), _limit_vec(upper, "upper")
        for i in range(3):
            self._check_lockable(start + i, lo[i], hi[i])
        self._lower[start:start + 3] = lo
        self._upper[start:start + 3] = hi
        self._params_changed()

    @property
    def lower_limits(self):
        """(6,) lower limits, axes 0–2 linear [m], 3–5 angular [rad]; a read-only copy (set with
        ``set_limit`` / ``set_linear_limits`` / ``set_angular_limits``)."""
        return _v.read_only(self._lower.copy())

    @property
    def upper_limits(self):
        """(6,) upper limits, as ``lower_limits`` (a read-only copy)."""
        return _v.read_only(self._upper.copy())

    @property
    def stop_cfm(self):
        """(6,) STOP_CFM per axis (a read-only copy; set with ``set_param``)."""
        return _v.read_only(self._cfm.copy())

    @property
    def stop_erp(self):
        """(6,) STOP_ERP per axis (a read-only copy; set with ``set_param``)."""
        return _v.read_only(self._erp.copy())

    @property
    def linear_lower_limit(self):
        """[m] (3,) lower limits of axes 0–2 (a read-only copy; set with ``set_linear_limits``)."""
        return _v.read_only(self._lower[:3].copy())

    @property
    def linear_upper_limit(self):
        """[m] (3,) upper limits of axes 0–2 (a read-only copy; set with ``set_linear_limits``)."""
        return _v.read_only(self._upper[:3].copy())

    @property
    def angular_lower_limit(self):
        """[rad] (3,) lower limits of axes 3–5 (a read-only copy; set with ``set_angular_limits``)."""
        return _v.read_only(self._lower[3:].copy())

    @property
    def angular_upper_limit(self):
        """[rad] (3,) upper limits of axes 3–5 (a read-only copy; set with ``set_angular_limits``)."""
        return _v.read_only(self._upper[3:].copy())

    def set_limit(self, axis, lower, upper):
        """One axis (0–2 linear, 3–5 angular), Bullet's setLimit; finite limits, as ``set_linear_limits``."""
        a = _axis(axis)
        lo, hi = _limits(lower, "lower", ()), _limits(upper, "upper", ())
        if a >= 3 and lo <= hi and (lo < -math.pi or hi > math.pi):
            raise InvalidArgumentError("angular limits must lie in [-pi, pi]")
        self._check_lockable(a, lo, hi)
        self._lower[a], self._upper[a] = lo, hi
        self._params_changed()

    def _check_lockable(self, axis, lower, upper):
        if lower == upper and (self._motor[axis] or self._drive[axis]):
            raise InvalidArgumentError(f"axis {axis} has a {'motor' if self._motor[axis] else 'drive'}: "
                                       "a locked axis cannot be driven (disable it first)")

    def set_param(self, param, value, axis=None):
        """Bullet's setParam: STOP_CFM (≥ 0) or STOP_ERP ((0, 1]) of the limits and locks, CFM (≥ 0)
        or ERP ((0, 1]) of the motor (see ``enable_motor``), for ``axis`` (None: all six)."""
        param = _param(param)
        axes = range(6) if axis is None or _v.integer(axis, "axis", lo=-1, hi=5, what="0-5, or -1 or None for all "
                                                       "six") == -1 else [_axis(axis)]
        if param == STOP_CFM:
            v = _v.non_negative(value, "STOP_CFM")
            for a in axes:
                self._cfm[a] = v
        elif param == STOP_ERP:
            v = _check_erp(value)
            for a in axes:
                self._erp[a] = v
        elif param == CFM:
            v = _v.non_negative(value, "CFM")
            for a in axes:
                self._motor_cfm[a] = v
        elif param == ERP:
            v = _check_erp(value)
            for a in axes:
                self._motor_erp[a] = v
        else:
            raise InvalidArgumentError(f"unknown constraint parameter {param!r}")
        self._params_changed()

    def get_param(self, param, axis):
        """Bullet's getParam: the STOP_CFM or STOP_ERP of ``axis`` (0–5)."""
        a = _axis(axis)
        param = _param(param)
        if param == STOP_CFM:
            return float(self._cfm[a])
        if param == STOP_ERP:
            return float(self._erp[a])
        if param == CFM:
            return float(self._motor_cfm[a])
        return float(self._motor_erp[a])

    def set_frequency(self, axis, hertz, damping_ratio=1.0, dt=1.0 / 60.0):
        """Soften ``axis`` (None: all) into a spring of ``hertz`` and damping ratio at step ``dt``
        (sets its STOP_CFM / STOP_ERP; see ``cfm_erp_from_frequency``)."""
        cfm, erp = cfm_erp_from_frequency(hertz, damping_ratio, dt)
        self.set_param(STOP_CFM, cfm, axis)
        self.set_param(STOP_ERP, erp, axis)

    @property
    def max_force(self):
        """[N] cap on the combined pull of the locked linear axes (math.inf: none)."""
        return self._max_force

    @max_force.setter
    def max_force(self, f):
        self._max_force = _v.positive_or_inf(f, "max_force")
        self._params_changed()

    # motors and drives ----------------------------------------------------------------------------
    def enable_motor(self, axis, on=True):
        """Bullet's enableMotor: the motor of ``axis`` (free or limited, not locked) pushes a's
        velocity relative to b along frame A's axis (angular: about it), (v_a − v_b)·axis, towards
        ``set_target_velocity``'s [m/s, rad/s] with at most ``set_max_motor_force``'s force [N] or
        torque [N m] (0 until set, as Bullet's translational motors). With the world as b: body a
        turns at the target. A limit's stops win over its motor. CFM (``set_param(wb.CFM, ...)``,
        default 0: rigid) makes it a damper of m / (CFM h) per unit effective mass m."""
        a = _axis(axis)
        on = _v.flag(on, "on")
        if on and self._drive[a]:
            raise InvalidArgumentError(f"axis {a} has a drive: disable_drive({a}) first")
        if on and self._lower[a] == self._upper[a]:
            raise InvalidArgumentError(f"axis {a} is locked (lower == upper): free or limit it to motorise it")
        self._motor[a] = on
        if not on:
            self._servo[a] = False
        self._params_changed()

    def set_target_velocity(self, axis, velocity):
        """[m/s, rad/s] the motor's target of (v_a − v_b)·axis (Bullet's m_targetVelocity); with a
        servo, the servo's speed."""
        a = _axis(axis)
        self._target_velocity[a] = _v.scalar(velocity, "target_velocity", MAX_MOTOR_SPEED)
        self._params_changed()

    def set_max_motor_force(self, axis, force):
        """[N] (linear axes) or [N m] (angular) the most the motor applies (≥ 0; math.inf: no cap)."""
        a = _axis(axis)
        f = _v.non_negative_or_inf(force, "max_motor_force")
        self._max_motor_force[a] = f
        self._params_changed()

    def set_motor(self, axis, target_velocity, max_force):
        """``enable_motor(axis)``, ``set_target_velocity`` and ``set_max_motor_force`` in one call
        (validated together: nothing changes when one is refused)."""
        a = _axis(axis)
        v = _v.scalar(target_velocity, "target_velocity", MAX_MOTOR_SPEED)
        f = _v.non_negative_or_inf(max_force, "max_motor_force")
        before = self._target_velocity[a], self._max_motor_force[a]
        self._target_velocity[a], self._max_motor_force[a] = v, f
        try:
            self.enable_motor(a)
        except InvalidArgumentError:
            self._target_velocity[a], self._max_motor_force[a] = before
            raise

    def set_servo(self, axis, on=True):
        """Bullet's setServo: the motor of ``axis`` (enabled) moves the coordinate towards
        ``set_servo_target``'s [m, rad] at up to |target velocity|, closing ERP of the distance per
        step (``set_param(wb.ERP, ...)``, default 0.9), and holds it there with at most the max
        motor force."""
        a = _axis(axis)
        on = _v.flag(on, "on")
        if on and not self._motor[a]:
            raise InvalidArgumentError(f"axis {a} has no motor: enable_motor({a}) first")
        self._servo[a] = on
        self._params_changed()

    def set_servo_target(self, axis, target):
        """[m, rad] the coordinate (b relative to a, as the limits) the servo moves to; an angular
        target in [-pi, pi]."""
        a = _axis(axis)
        t = _v.scalar(target, "servo_target", math.pi if a >= 3 else LINEAR_LIMIT)
        self._servo_target[a] = t
        self._params_changed()

    def set_drive(self, axis, stiffness=0.0, damping=0.0, target_position=0.0, target_velocity=0.0,
                  max_force=math.inf, acceleration=False):
        """A UsdPhysics / PhysX drive on ``axis`` (free or limited): the force [N] or torque [N m]
        stiffness · (target_position − coordinate) + damping · (target_velocity − coordinate rate),
        at most ``max_force``, applied implicitly (stable at any gains). The coordinate is b relative
        to a along (about) frame A's axis, as the limits: a drive's velocity has the opposite sign
        of a Bullet motor's. Units: stiffness N/m or N m/rad, damping N s/m or N m s/rad; with
        ``acceleration`` both are per unit effective mass (1/s², 1/s), as UsdPhysics' type
        "acceleration"."""
        a = _axis(axis)
        k = _v.non_negative(stiffness, "stiffness")
        c = _v.non_negative(damping, "damping")
        x = _v.scalar(target_position, "target_position", math.pi if a >= 3 else LINEAR_LIMIT)
        v = _v.scalar(target_velocity, "target_velocity", MAX_MOTOR_SPEED)
        f = _v.non_negative_or_inf(max_force, "max_force")
        acc = _v.flag(acceleration, "acceleration")
        if self._motor[a]:
            raise InvalidArgumentError(f"axis {a} has a motor: enable_motor({a}, False) first")
        if self._lower[a] == self._upper[a]:
            raise InvalidArgumentError(f"axis {a} is locked (lower == upper): free or limit it to drive it")
        self._drive[a], self._drive_acceleration[a] = True, acc
        self._drive_stiffness[a], self._drive_damping[a] = k, c
        self._drive_target_position[a], self._drive_target_velocity[a], self._drive_max_force[a] = x, v, f
        self._params_changed()

    def disable_drive(self, axis):
        """Remove the drive of ``axis`` (if any)."""
        a = _axis(axis)
        self._drive[a] = False
        self._params_changed()

    @property
    def motor_enabled(self):
        """(6,) bool: which axes have a motor (a read-only copy)."""
        return _v.read_only(self._motor.copy())

    @property
    def servo_enabled(self):
        """(6,) bool: which motors are servos (a read-only copy)."""
        return _v.read_only(self._servo.copy())

    @property
    def target_velocities(self):
        """(6,) [m/s, rad/s] the motors' target velocities (a read-only copy)."""
        return _v.read_only(self._target_velocity.copy())

    @property
    def max_motor_forces(self):
        """(6,) [N, N m] the motors' force caps (a read-only copy)."""
        return _v.read_only(self._max_motor_force.copy())

    @property
    def servo_targets(self):
        """(6,) [m, rad] the servos' targets (a read-only copy)."""
        return _v.read_only(self._servo_target.copy())

    @property
    def motor_cfms(self):
        """(6,) the motors' CFM (``set_param(wb.CFM, ...)``; a read-only copy)."""
        return _v.read_only(self._motor_cfm.copy())

    @property
    def motor_erps(self):
        """(6,) the motors' ERP (``set_param(wb.ERP, ...)``: a servo's rate; a read-only copy)."""
        return _v.read_only(self._motor_erp.copy())

    def drive(self, axis):
        """The drive of ``axis`` as a dict (stiffness, damping, target_position, target_velocity,
        max_force, acceleration), or None."""
        a = _axis(axis)
        if not self._drive[a]:
            return None
        return {"stiffness": float(self._drive_stiffness[a]), "damping": float(self._drive_damping[a]),
                "target_position": float(self._drive_target_position[a]),
                "target_velocity": float(self._drive_target_velocity[a]),
                "max_force": float(self._drive_max_force[a]), "acceleration": bool(self._drive_acceleration[a])}

    def _motor_row(self):
        """The device's motor fields of this constraint (kernels/joints.py, motor_impulse)."""
        m, s, d, acc = self._motor, self._servo, self._drive, self._drive_acceleration
        mode = 0
        for i in range(6):
            mode |= (int(m[i]) << i) | (int(m[i] and s[i]) << (k.MOTOR_SERVO + i))
            mode |= (int(d[i]) << (k.MOTOR_DRIVE + i)) | (int(d[i] and acc[i]) << (k.MOTOR_ACCELERATION + i))
        return {
            "motor_mode": mode,
            "motor_velocity": np.where(d, self._drive_target_velocity, self._target_velocity),
            "motor_target": np.where(d, self._drive_target_position, self._servo_target),
            "motor_max_force": np.minimum(np.where(d, self._drive_max_force, self._max_motor_force), 3.0e38),
            "motor_stiffness": self._drive_stiffness, "motor_damping": self._drive_damping,
            "motor_cfm": self._motor_cfm, "motor_erp": self._motor_erp,
        }

    def _params_changed(self):
        if self._world is not None:
            self._world.joint_storage.mark_dirty(self, reset_impulses=True)
            wake_constraint(self._world, self)

    # state ---------------------------------------------------------------------------------------
    @property
    def is_added(self):
        """True while the constraint is in a world."""
        return self._world is not None

    @property
    def slot(self):
        """Its row in the world's JointStorage (-1 while not added; rows move when others go)."""
        return self._slot

    @property
    def disable_collisions(self):
        """Whether the two bodies' contacts are dropped; set by ``world.add_constraint(c,
        disable_collisions_between_linked_bodies=...)`` (remove and add again to change it)."""
        return self._disable_collisions

    @disable_collisions.setter
    def disable_collisions(self, value):
        raise InvalidArgumentError(
            "disable_collisions is set by world.add_constraint(c, disable_collisions_between_linked_bodies=...); "
            "remove the constraint and add it again to change it")

    @property
    def applied_force(self):
        """[N] (3,) world-frame force the linear rows applied to body a in the last substep (body b,
        or the world, got the opposite); a read-only copy."""
        self._require_added()
        return _v.read_only(self._world.joint_storage.read("applied_force", self._slot))

    @property
    def applied_torque(self):
        """[N m] (3,) world-frame torque the angular rows applied to body a (approximate: the twist
        and swing rows are not unit axes); a read-only copy."""
        self._require_added()
        return _v.read_only(self._world.joint_storage.read("applied_torque", self._slot))

    def _require_added(self):
        if self._world is None:
            raise InvalidArgumentError("the constraint is not in a world")

    def _row(self):
        fa, fb = self._frame_a, self._frame_b
        return {
            "bodies": (self.body_a.index, -1 if self.body_b is None else self.body_b.index),
            "frame_a_position": fa._origin, "frame_a_rotation": fa._rotation,
            "frame_b_position": fb._origin, "frame_b_rotation": fb._rotation,
            "lower": self._lower, "upper": self._upper, "stop_cfm": self._cfm, "stop_erp": self._erp,
            "max_force": min(self._max_force, 3.0e38), **self._motor_row(),
        }


# presets ------------------------------------------------------------------------------------------
class PointToPointConstraint(Generic6DofConstraint):
    """Ball joint: the pivots coincide, rotation is free (Bullet's btPoint2PointConstraint).
    ``pivot_a`` in a's frame; ``pivot_b`` in b's frame (or world), default: where pivot A is now."""

    def __init__(self, body_a, pivot_a=(0.0, 0.0, 0.0), body_b=None, pivot_b=None):
        fb = None if pivot_b is None else Transform(pivot_b)
        super().__init__(body_a, Transform(pivot_a), body_b, fb)
        self._lower[3:], self._upper[3:] = 1.0, -1.0  # angular free (lower > upper), as the other presets


class HingeConstraint(Generic6DofConstraint):
    """Revolute joint about ``axis_a`` (a's frame) through ``pivot_a``; angle limits [rad] on the
    twist (lower > upper: free). The hinge axis is the frames' x axis."""

    def __init__(self, body_a, pivot_a=(0.0, 0.0, 0.0), axis_a=(1.0, 0.0, 0.0), body_b=None,
                 pivot_b=None, axis_b=None, lower=1.0, upper=-1.0):
        fa = Transform(pivot_a, _rotation_from_x(axis_a, "axis_a"))
        fb = None
        if pivot_b is not None or axis_b is not None:
            if pivot_b is None or axis_b is None:
                raise InvalidArgumentError("give both pivot_b and axis_b, or neither")
            fb = Transform(pivot_b, _rotation_from_x(axis_b, "axis_b"))
        super().__init__(body_a, fa, body_b, fb)
        self.set_limit(3, lower, upper)


class SliderConstraint(Generic6DofConstraint):
    """Prismatic joint along the frames' x axis with travel limits [m] (lower > upper: free);
    rotation locked (Bullet's slider with its angular limits at 0)."""

    def __init__(self, body_a, frame_a=None, body_b=None, frame_b=None, lower=1.0, upper=-1.0):
        super().__init__(body_a, frame_a, body_b, frame_b)
        self.set_limit(0, lower, upper)


class FixedConstraint(Generic6DofConstraint):
    """Weld: every axis locked at the bodies' current relative pose."""

    def __init__(self, body_a, body_b=None):
        super().__init__(body_a, Transform(), body_b, None)


# the constraint classes a snapshot file can name (warpbody/snapshot.py)
CONSTRAINT_TYPES = {cls.__name__: cls for cls in (Generic6DofConstraint, PointToPointConstraint, HingeConstraint,
                                                    SliderConstraint, FixedConstraint)}


def constraint_record(c):
    """What ``restore_state`` needs to put ``c`` back as it is now: the object, its class name,
    its bodies, its frames (the Transform objects and copies of their values) and parameters."""
    fa, fb = c._frame_a, c._frame_b
    return {"object": c, "type": type(c).__name__, "body_a": c.body_a, "body_b": c.body_b,
            "frame_a": fa, "frame_a_origin": fa._origin.copy(), "frame_a_rotation": fa._rotation.copy(),
            "frame_b": fb, "frame_b_origin": fb._origin.copy(), "frame_b_rotation": fb._rotation.copy(),
            "lower": c._lower.copy(), "upper": c._upper.copy(), "stop_cfm": c._cfm.copy(), "stop_erp": c._erp.copy(),
            "max_force": float(c._max_force), "disable_collisions": bool(c._disable_collisions),
            **{key: getattr(c, attr).astype(np.float64) for key, attr in MOTOR_RECORD.items()}}


# the motor and drive fields of a record: record key → attribute (bools as 0/1)
MOTOR_RECORD = {"motor": "_motor", "servo": "_servo", "target_velocity": "_target_velocity",
                "max_motor_force": "_max_motor_force", "servo_target": "_servo_target", "motor_cfm": "_motor_cfm",
                "motor_erp": "_motor_erp", "drive": "_drive", "drive_acceleration": "_drive_acceleration",
                "drive_stiffness": "_drive_stiffness", "drive_damping": "_drive_damping",
                "drive_target_position": "_drive_target_position", "drive_target_velocity": "_drive_target_velocity",
                "drive_max_force": "_drive_max_force"}
_RECORD_BOOLS = ("motor", "servo", "drive", "drive_acceleration")
_RECORD_MAY_BE_INF = ("lower", "upper", "max_motor_force", "drive_max_force")  # (±inf allowed, never NaN)
RECORD_SHAPES = {"frame_a_origin": 3, "frame_a_rotation": 4, "frame_b_origin": 3, "frame_b_rotation": 4,
                 "lower": 6, "upper": 6, "stop_cfm": 6, "stop_erp": 6, **{key: 6 for key in MOTOR_RECORD}}


def constraint_from_record(rec):
    """A new constraint object (in no world) from a record whose "object" and frames are missing
    (a snapshot file's): its class by name, bodies, frames and parameters exactly as recorded.
    Fills the record's "object", "frame_a" and "frame_b"; raises InvalidArgumentError naming
    what does not fit."""
    cls = CONSTRAINT_TYPES.get(rec.get("type"))
    if cls is None:
        raise InvalidArgumentError(f"unknown constraint type {rec.get('type')!r}")
    for name, n in RECORD_SHAPES.items():
        a = np.asarray(rec.get(name), dtype=np.float64)
        if a.shape != (n,) or np.any(np.isnan(a)) or (name not in _RECORD_MAY_BE_INF and not np.all(np.isfinite(a))):
            raise InvalidArgumentError(f"constraint {name} must be {n} finite numbers, got {rec.get(name)!r:.60}")
    c = cls.__new__(cls)
    rec["object"], rec["frame_a"], rec["frame_b"] = c, Transform(), Transform()
    _put_back(c, rec)
    c._world, c._slot = None, -1
    return c


def _put_back(c, rec):
    """Give ``c`` the bodies, frames and parameters of its record (no wake, nothing marked: the
    joint rows come back with the rest of the snapshot)."""
    c._body_a, c._body_b = rec["body_a"], rec["body_b"]
    frames = (rec["frame_a"], rec["frame_b"])
    for old in (getattr(c, "_frame_a", None), getattr(c, "_frame_b", None)):
        if old is not None and all(old is not f for f in frames):  # replaced since: edits of it are not ours
            old._owners = [r for r in old._owners if r() is not c]
    for f, side in zip(frames, "ab"):
        if not any(r() is c for r in f._owners):
            f._owners.append(weakref.ref(c))
        f._origin = np.array(rec[f"frame_{side}_origin"], dtype=np.float64)
        f._rotation = np.array(rec[f"frame_{side}_rotation"], dtype=np.float64)
    c._frame_a, c._frame_b = frames
    c._lower, c._upper = np.array(rec["lower"], dtype=np.float64), np.array(rec["upper"], dtype=np.float64)
    c._cfm, c._erp = np.array(rec["stop_cfm"], dtype=np.float64), np.array(rec["stop_erp"], dtype=np.float64)
    c._max_force = float(rec["max_force"])
    c._disable_collisions = bool(rec["disable_collisions"])
    for key, attr in MOTOR_RECORD.items():
        v = np.array(rec[key], dtype=np.float64)
        setattr(c, attr, v != 0.0 if key in _RECORD_BOOLS else v)


def _rotation_from_x(axis, name):
    """A rotation taking +x onto ``axis``."""
    v = _v.vec3(axis, name)
    n = np.linalg.norm(v)
    if n < 1e-9:
        raise InvalidArgumentError(f"{name} must be non-zero")
    v = v / n
    x = np.array([1.0, 0.0, 0.0])
    c = float(np.dot(x, v))
    if c < -0.999999:
        return np.array([0.0, 1.0, 0.0, 0.0])  # half turn about y
    w = np.cross(x, v)
    q = np.array([w[0], w[1], w[2], 1.0 + c])
    return q / np.linalg.norm(q)


def _relative_frame(body_a, frame_a, body_b):
    """Frame A's current world pose expressed in b's frame (or the world)."""
    world_frame = body_a.transform * frame_a
    return world_frame if body_b is None else body_b.transform.inverse() * world_frame


def _limit_vec(v, name):
    return _limits(v, f"{name} limits", (3,))


def _limits(value, name, shape):
    """One limit (``shape`` ()) or three ((3,)) [m, rad]: real numbers, finite in float32 (they are
    stored so). One rule for every limit setter: ±inf is refused as NaN is, since an axis without a
    stop is freed with lower > upper (Bullet's rule) and a one-sided limit takes a far finite bound,
    as load_usd closes one at wb.usd.LIMIT_INFINITY (1e9 m); an infinite bound would reach the
    solver's lock rows and the drawn limit lines as inf - inf."""
    what = "a number" if shape == () else "3 numbers"
    a = _v.real_array(value, name, what)
    if a.shape != shape:
        raise InvalidArgumentError(f"{name} must be {what}, got shape {a.shape}")
    with np.errstate(over="ignore", invalid="ignore"):
        finite = np.isfinite(a.astype(np.float32))
    if not np.all(finite):
        raise InvalidArgumentError(
            f"{name} must be finite (in float32, as stored), got {a.tolist()}: free an axis with lower > upper, "
            "and give a one-sided limit a far finite bound (load_usd uses wb.usd.LIMIT_INFINITY, 1e9 m)")
    return float(a) if shape == () else a


def _axis(axis):
    return _v.integer(axis, "axis", lo=0, hi=5, what="0-5 (0-2 linear, 3-5 angular)")


def _param(param):
    """A constraint parameter id: one of wb.ERP, STOP_ERP, CFM, STOP_CFM (Bullet's 1-4)."""
    if isinstance(param, (bool, np.bool_)) or not isinstance(param, (int, np.integer)) or param not in (
            ERP, STOP_ERP, CFM, STOP_CFM):
        raise InvalidArgumentError(f"unknown constraint parameter {param!r:.60}: use wb.STOP_CFM or wb.STOP_ERP")
    return int(param)


# ----------------------------------------------------------------------------------------------
# -- the world's constraint API (World.add_constraints / remove_constraint forward here) ---------------

def add_constraints(world, constraints, disable_collisions_between_linked_bodies=False):
    """Add many constraints in one call (each colored on its own, the step graph kept); all or none."""
    if isinstance(constraints, Generic6DofConstraint):
        raise InvalidArgumentError("add_constraints takes a list of constraints; use add_constraint for one")
    try:
        cs = list(constraints)
    except TypeError as e:
        raise InvalidArgumentError(f"add_constraints takes a list of constraints, got {constraints!r}") from e
    seen = set()
    inv_mass = world.bodies_storage.inv_mass.numpy()
    owner = world.bodies_storage.world.numpy() if world.num_worlds > 1 else None
    flag = _v.flag(disable_collisions_between_linked_bodies, "disable_collisions_between_linked_bodies")
    for i, cn in enumerate(cs):  # every check first: a bad one leaves the world unchanged
        if not isinstance(cn, Generic6DofConstraint):
            where = "" if len(cs) == 1 else f" {i} of the list"
            raise InvalidArgumentError(f"constraint{where} must be a wb.Generic6DofConstraint (or a preset), "
                                       f"got {cn!r:.60}")
        if cn._world is not None or id(cn) in seen:
            raise InvalidArgumentError(f"constraint {cn!r} is already in a world (or listed twice); remove it first")
        seen.add(id(cn))
        for body in (cn.body_a, cn.body_b):
            if body is not None:
                try:
                    check(world, body)
                except InvalidHandleError as e:
                    raise InvalidHandleError(f"constraint {cn!r}: {e}") from None
        if inv_mass[cn.body_a.index] == 0 and (cn.body_b is None or inv_mass[cn.body_b.index] == 0):
            raise InvalidArgumentError(f"{cn!r} needs at least one dynamic body")
        if owner is not None and cn.body_b is not None:
            wa, wb = int(owner[cn.body_a.index]), int(owner[cn.body_b.index])
            if wa != wb and wa >= 0 and wb >= 0:
                raise InvalidArgumentError(f"{cn!r} joins bodies of worlds {wa} and {wb}: a constraint stays within "
                                           "one world (or holds a body to a shared static one)")
    js = world.joint_storage
    had_joints, first = js.count > 0, js.count
    grew = False
    for cn in cs:
        cn._disable_collisions = flag
        cn._world = world
        grew = js.add(cn) or grew
    recapture = js.color_new(range(first, js.count), inv_mass, world.capacity) or grew or not had_joints
    idx = [b.index for cn in cs for b in (cn.body_a, cn.body_b) if b is not None]
    island.wake(world, np.asarray(idx, dtype=np.int32))
    if recapture:  # new buffers, or the first joint: the graph bakes them in
        world.pipeline.invalidate(tree=False)


def remove_constraint(world, constraint):
    """Remove a constraint added to ``world``; its bodies wake and move freely."""
    if not isinstance(constraint, Generic6DofConstraint) or constraint._world is not world:
        raise InvalidArgumentError(f"{constraint!r} is not a constraint of this world")
    wake_constraint(world, constraint)
    detach_constraints(world, [constraint])


def detach_constraints(world, constraints):
    """Take constraints out of ``world`` (removed, or a body of theirs destroyed)."""
    js = world.joint_storage
    for cn in constraints:
        js.remove(cn)
        cn._world = None
    if js.publish() or js.count == 0:
        world.pipeline.invalidate(tree=False)


def wake_constraint(world, cn):
    """Wake a constraint's live bodies (its frames or parameters changed, or it goes)."""
    idx = [b.index for b in (cn.body_a, cn.body_b) if b is not None and is_live(world, b)]
    island.wake(world, np.asarray(idx, dtype=np.int32))


def _write(arr, values, device):
    """values into the first len(values) entries of device array ``arr`` (in place)."""
    if not len(values):
        return
    if device.is_cpu:
        arr.numpy()[: len(values)] = values
    else:
        h = arr.numpy()
        h[: len(values)] = values
        arr.assign(h)


IMPULSES = ("impulse_lower", "impulse_upper", "impulse_motor")  # zeroed when a joint's parameters change


class JointStorage:
    """The world's joints: packed device rows, host colors, and the linked-pair exclusion list."""

    bodies = Buffer(wp.vec2i, "-", "slots (a, b); b = -1: the world")
    frame_a_position = Buffer(wp.vec3, "m", "frame A's origin in a's local frame")
    frame_a_rotation = Buffer(wp.quat, "-", "frame A's orientation in a's local frame")
    frame_b_position = Buffer(wp.vec3, "m", "frame B's origin in b's local frame (the world's if b = -1)")
    frame_b_rotation = Buffer(wp.quat, "-", "frame B's orientation in b's local frame")
    lower = Buffer(k.vec6, "m, rad", "lower limit per axis (0–2 linear, 3–5 angular)")
    upper = Buffer(k.vec6, "m, rad", "upper limit per axis")
    stop_cfm = Buffer(k.vec6, "-", "Bullet's stop CFM per axis (≥ 0)")
    stop_erp = Buffer(k.vec6, "-", "Bullet's stop ERP per axis (0..1]")
    max_force = Buffer(wp.float32, "N", "cap on the pull of the locked linear axes (inf: none)")
    motor_mode = Buffer(wp.int32, "-", "bits per axis i: i motor, 8+i servo, 16+i drive, 24+i drive per unit mass")
    motor_velocity = Buffer(k.vec6, "m/s, rad/s", "a motor's target (v_a − v_b)·axis, a drive's target coordinate rate")
    motor_target = Buffer(k.vec6, "m, rad", "a servo's or a drive's target coordinate")
    motor_max_force = Buffer(k.vec6, "N, N m", "a motor's or a drive's force cap (3e38: none)")
    motor_stiffness = Buffer(k.vec6, "N/m, N m/rad", "a drive's stiffness (per unit mass: 1/s²)")
    motor_damping = Buffer(k.vec6, "N s/m, N m s/rad", "a drive's damping (per unit mass: 1/s)")
    motor_cfm = Buffer(k.vec6, "-", "Bullet's motor CFM per axis (≥ 0)")
    motor_erp = Buffer(k.vec6, "-", "Bullet's motor ERP per axis (0..1]: a servo's rate")
    impulse_lower = Buffer(k.vec6, "N s", "per substep, accumulated: bilateral / lower-stop impulses "
                                          "(warm start of the next step)")
    impulse_upper = Buffer(k.vec6, "N s", "per substep, accumulated: upper-stop impulses")
    impulse_motor = Buffer(k.vec6, "N s", "per substep, accumulated: motor and drive impulses")
    start_value = Buffer(k.vec6, "m, rad", "the coordinates at the step start (for the projection)")
    applied_force = Buffer(wp.vec3, "N", "world: what the linear rows applied to a (b: the opposite)")
    applied_torque = Buffer(wp.vec3, "N m", "world: what the angular rows applied to a")
    order = Buffer(wp.int32, "-", "joint rows grouped by color (colors from the host)")

    def __init__(self, device, capacity=16):
        self.device = device
        self.count = 0
        self.capacity = 0
        self.constraints = []  # slot → constraint
        self.arrays = {}  # name → wp.array, for the Buffers declared above
        self._dirty = set()
        self._reset = set()
        self.colors = []  # (begin, count) per non-empty color, into ``order``; on the device: color_ranges
        self.color_ranges = wp.zeros(MIN_COLOR_SLOTS, dtype=wp.vec2i, device=device)
        self.linked_keys = wp.zeros(1, dtype=wp.int64, device=device)  # sorted, repeats kept; capacity ≥ count
        self.linked_counts = wp.zeros(1, dtype=int, device=device)  # [linked_count], read by the broadphase
        # [count], read by the islands' kernels: a joint added or removed re-captures no step, so a
        # count baked into the graph would walk removed rows (their bodies would stay linked)
        self.count_on_device = wp.zeros(1, dtype=int, device=device)
        self.linked_count = 0
        self._linked = np.zeros(0, np.int64)  # host copy of the keys in use
        self._published_links = self._linked  # the keys on the device
        self.links_version = 0  # +1 whenever the published keys change
        self._linked_capacity = 0  # the body capacity the keys were made with (min·capacity + max)
        self._ignored = set()  # (lower slot, higher slot): pairs set to ignore each other (set_ignored)
        # the coloring, kept between changes so adding a joint colors only it: per row its color
        # and which of its bodies are dynamic, per dynamic body the bit mask of its colors
        self._color = np.zeros(0, np.int64)
        self._dynamic = np.zeros((0, 2), bool)
        self._body_colors = {}
        self._joints_of = {}  # body slot → how many constraints name it (attached_to's index)
        self._grow(capacity)

    @classmethod
    def describe(cls):
        """The buffer table as text: name, length, dtype, unit, meaning."""
        return describe(cls, {"slot": "J"})

    def _grow(self, capacity):
        new = {}
        for f in fields(JointStorage):
            a = wp.zeros(capacity, dtype=f.dtype, device=self.device)
            if self.capacity:
                wp.copy(a, self.arrays[f.name], count=self.capacity)
            new[f.name] = a
        self.arrays, self.capacity = new, capacity
        self._color = np.resize(self._color, capacity)
        self._dynamic = np.resize(self._dynamic, (capacity, 2))

    def add(self, c):
        """Returns True when the buffers were reallocated."""
        grew = False
        if self.count == self.capacity:
            self._grow(2 * self.capacity)
            grew = True
        c._slot = self.count
        self.constraints.append(c)
        self._count_bodies(c, 1)
        self.count += 1
        self._dirty.add(c._slot)
        self._reset.add(c._slot)
        return grew

    def remove(self, c):
        """Swap-remove: the last joint takes the freed slot, with its impulses (or, when it was
        waiting for them to be zeroed, with that request)."""
        s, last = c._slot, self.count - 1
        self._reset.discard(s)
        self._uncolor(s, c)
        if c.disable_collisions and c.body_b is not None:
            k_ = int(np.searchsorted(self._linked, self._link_key(c, self._linked_capacity)))
            self._linked = np.delete(self._linked, k_)
        if s != last:
            self._color[s], self._dynamic[s] = self._color[last], self._dynamic[last]
            moved = self.constraints[last]
            self.constraints[s] = moved
            moved._slot = s
            if last in self._reset:
                self._reset.add(s)
            else:
                for name in ("impulse_lower", "impulse_upper", "impulse_motor", "applied_force", "applied_torque"):
                    h = self.arrays[name].numpy()
                    h[s] = h[last]
                    if not self.device.is_cpu:
                        self.arrays[name].assign(h)
            self._dirty.add(s)
        self.constraints.pop()
        self._count_bodies(c, -1)
        self.count -= 1
        self._dirty.discard(last)
        self._reset.discard(last)
        c._slot = -1

    def mark_dirty(self, c, reset_impulses=False):
        self._dirty.add(c._slot)
        if reset_impulses:
            self._reset.add(c._slot)

    def read(self, name, slot):
        return self.arrays[name].numpy()[slot].astype(np.float64)

    def reset_impulses(self):
        """Every constraint starts its next step cold (after a rolled-back step)."""
        for name in IMPULSES:
            self.arrays[name].zero_()

    def sync(self):
        """Upload the rows changed since the last step (between steps)."""
        if not self._dirty:
            return
        rows = sorted(self._dirty)
        data = [self.constraints[s]._row() for s in rows]
        for name in ("bodies", "frame_a_position", "frame_a_rotation", "frame_b_position",
                     "frame_b_rotation", "lower", "upper", "stop_cfm", "stop_erp", "max_force", "motor_mode",
                     "motor_velocity", "motor_target", "motor_max_force", "motor_stiffness", "motor_damping",
                     "motor_cfm", "motor_erp"):
            arr = self.arrays[name]
            h = arr.numpy()
            h[rows] = np.asarray([d[name] for d in data], dtype=h.dtype)
            if not self.device.is_cpu:
                arr.assign(h)
        if self._reset:
            reset = sorted(self._reset)
            for name in IMPULSES:
                h = self.arrays[name].numpy()
                h[reset] = 0.0
                if not self.device.is_cpu:
                    self.arrays[name].assign(h)
        self._dirty.clear()
        self._reset.clear()

    def relink(self, body_capacity):
        """The linked pairs' keys (min·capacity + max) for a new body capacity, published; True
        when the step graph must be captured again."""
        self._linked_capacity = body_capacity
        off = [c for c in self.constraints if c.disable_collisions and c.body_b is not None]
        keys = [self._link_key(c, body_capacity) for c in off] + [a * body_capacity + b for a, b in self._ignored]
        self._linked = np.sort(np.array(keys, np.int64))
        return self.publish()

    def set_ignored(self, a, b, ignore, body_capacity):
        """Slots a and b never form a pair (``ignore``) or may again (Bullet's
        setIgnoreCollisionCheck), through the linked keys the broadphase already skips; True when
        the step graph must be captured again."""
        pair = (min(a, b), max(a, b))
        if ignore == (pair in self._ignored):
            return False
        (self._ignored.add if ignore else self._ignored.discard)(pair)
        return self.relink(body_capacity)

    def links(self, a, b):
        """Whether slots a and b are a linked pair (a joint with collisions off, or set to ignore
        each other): its key is among the published ones the broadphase skips."""
        if not len(self._linked):
            return False
        key = min(a, b) * self._linked_capacity + max(a, b)
        k = int(np.searchsorted(self._linked, key))
        return k < len(self._linked) and int(self._linked[k]) == key

    def ignored_pairs(self):
        """The slot pairs set to ignore each other, sorted."""
        return sorted(self._ignored)

    def _count_bodies(self, c, k):
        for body in (c.body_a, c.body_b):
            if body is not None:
                left = self._joints_of.get(body.index, 0) + k
                if left:
                    self._joints_of[body.index] = left
                else:
                    del self._joints_of[body.index]

    def attached_to(self, slots):
        """The constraints naming any body of ``slots`` (a destroy's: looked up, not a walk over
        every joint, unless one of them has joints)."""
        if not any(i in self._joints_of for i in slots):
            return []
        gone = set(slots)
        return [c for c in self.constraints
                if c.body_a.index in gone or (c.body_b is not None and c.body_b.index in gone)]

    def has_joints(self, i):
        """Whether a constraint names body slot ``i``."""
        return i in self._joints_of

    def ignores_any(self, slots):
        """Whether a pair set to ignore each other (set_ignored) names a body of ``slots``."""
        return bool(self._ignored) and any(a in slots or b in slots for a, b in self._ignored)

    def forget_ignored(self, slots):
        """Destroyed bodies' ignored pairs go (their slots will serve new bodies); True when the
        step graph must be captured again."""
        if not self._ignored:
            return False
        gone = set(int(i) for i in slots)
        kept = {p for p in self._ignored if p[0] not in gone and p[1] not in gone}
        if kept == self._ignored:
            return False
        self._ignored = kept
        return self.relink(self._linked_capacity)

    def color_new(self, slots, body_inv_mass, body_capacity):
        """Give the joints in rows ``slots`` (just added) the lowest color free on their dynamic
        bodies (greedy: no two joints of a color share a dynamic body; the others keep theirs, so
        adding a joint costs O(1) and the rows' order changes only by it), add their linked pairs,
        then publish; True when the step graph must be captured again (a buffer was replaced)."""
        # a new body capacity renumbers every key, these joints' too (they are in self.constraints
        # already: adding their keys again kept a duplicate, and removing the joint later left its
        # bodies unable to collide)
        relinked = body_capacity != self._linked_capacity
        replaced = self.relink(body_capacity) if relinked else False
        keys = []
        for j in slots:
            c = self.constraints[j]
            a, b = c.body_a.index, (-1 if c.body_b is None else c.body_b.index)
            dyn = (body_inv_mass[a] > 0, b >= 0 and body_inv_mass[b] > 0)
            mask = 0
            for body, d in zip((a, b), dyn):
                if d:
                    mask |= self._body_colors.get(body, 0)
            self._color[j], self._dynamic[j] = (~mask & (mask + 1)).bit_length() - 1, dyn  # lowest free color
            self._mark_colors(j, c)
            if c.disable_collisions and b >= 0 and not relinked:
                keys.append(self._link_key(c, self._linked_capacity))
        if keys:  # into the sorted keys (an insert moves memory; a sort of all of them was 0.2 ms)
            keys = np.sort(np.asarray(keys, np.int64))
            self._linked = np.insert(self._linked, np.searchsorted(self._linked, keys), keys)
        return self.publish() or replaced

    def _mark_colors(self, j, c):
        """Row ``j`` (constraint ``c``) holds its color on its dynamic bodies."""
        bit = 1 << int(self._color[j])
        for body, d in zip((c.body_a, c.body_b), self._dynamic[j]):
            if d:
                self._body_colors[body.index] = self._body_colors.get(body.index, 0) | bit

    def _uncolor(self, j, c):
        """Row ``j`` (constraint ``c``) goes: its color is free again on its dynamic bodies."""
        bit = 1 << int(self._color[j])
        for body, d in zip((c.body_a, c.body_b), self._dynamic[j]):
            if d:
                left = self._body_colors.get(body.index, 0) & ~bit
                if left:
                    self._body_colors[body.index] = left
                else:
                    self._body_colors.pop(body.index, None)

    @staticmethod
    def _link_key(c, body_capacity):
        a, b = c.body_a.index, c.body_b.index
        return min(a, b) * body_capacity + max(a, b)

    @property
    def color_slots(self):
        """Color launches per pass: every slot of color_ranges once there is a joint, else none."""
        return self.color_ranges.shape[0] if self.count else 0

    def publish(self):
        """The rows grouped by color (``order``), the colors' ranges and the linked keys, written to
        the device in place; True when the step graph must be captured again."""
        n = self.count
        before = (self.color_ranges, self.linked_keys)
        self.count_on_device.fill_(n)
        color = self._color[:n]
        # stable: rows ascending within a color; on 16-bit keys numpy's stable sort is a radix sort
        # (~5× faster than on int64 for the 19 900-joint grid)
        keys = color.astype(np.int16) if n and color.max() < 2 ** 15 else color
        order = np.argsort(keys, kind="stable").astype(np.int32)
        counts = np.bincount(color) if n else np.zeros(0, np.int64)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]) if n else counts
        self.colors = [(int(s_), int(c_)) for s_, c_ in zip(starts, counts) if c_ > 0]
        _write(self.arrays["order"], order, self.device)
        # the step launches every slot of color_ranges (empty ones cost ~0.4 µs in the graph), so a
        # joint that opens or closes a color re-captures nothing until the slots run out
        slots = self.color_ranges.shape[0]
        if len(self.colors) > slots:
            slots = 1 << (len(self.colors) - 1).bit_length()
            self.color_ranges = wp.zeros(slots, dtype=wp.vec2i, device=self.device)
        ranges = np.zeros((slots, 2), np.int32)
        ranges[: len(self.colors)] = np.asarray(self.colors, np.int32).reshape(-1, 2)
        _write(self.color_ranges, ranges, self.device)
        if not np.array_equal(self._linked, self._published_links):  # the broadphase's rows must follow
            self.links_version += 1
            self._published_links = self._linked.copy()
        self.linked_count = len(self._linked)
        if self.linked_count > self.linked_keys.shape[0]:
            self.linked_keys = wp.zeros(2 * self.linked_count, dtype=wp.int64, device=self.device)
        _write(self.linked_keys, self._linked, self.device)
        self.linked_counts.fill_(self.linked_count)
        return before[0] is not self.color_ranges or before[1] is not self.linked_keys

    # state, for save_state / restore_state (warpbody/snapshot.py) -------------------------------
    def state_arrays(self):
        """Every declared buffer (the rows, their impulses and applied forces)."""
        return dict(self.arrays)

    def state_host(self):
        """The constraints (``constraint_record`` of each, in row order), each row's color, the
        rows waiting for an upload, and the linked pairs (the order and the colors' ranges follow)."""
        return {"capacity": self.capacity, "count": self.count,
                "dirty": sorted(self._dirty), "reset": sorted(self._reset),
                "linked_keys": self._linked.copy(), "linked_capacity": int(self._linked_capacity),
                "ignored": np.array(sorted(self._ignored), np.int64).reshape(-1, 2),
                "joint_colors": self._color[: self.count].copy(), "joint_dynamic": self._dynamic[: self.count].copy(),
                "constraints": [constraint_record(c) for c in self.constraints]}

    @staticmethod
    def check_state_host(host, world):
        """Raise InvalidArgumentError, changing nothing, when a constraint of the snapshot is in
        another world now."""
        for rec in host["constraints"]:
            c = rec["object"]
            if c._world is not None and c._world is not world:
                raise InvalidArgumentError(f"{c!r} of the snapshot is in another world now: remove it there first")

    def load_state_host(self, host, world):
        """The snapshot's constraints come back: the same objects (new ones for a file's) in the
        same rows, with their frames and parameters as they were; a constraint added since leaves
        the world, one removed since comes back. The caller then writes ``state_arrays()``. True
        when a buffer was reallocated or the world went from no joints to some or back (what the
        step graph bakes in)."""
        before = (self.count > 0,)  # what the graph bakes in (publish says when a buffer changed)
        kept = {id(rec["object"]) for rec in host["constraints"]}
        for c in self.constraints:
            if id(c) not in kept:
                c._world, c._slot = None, -1
        self.constraints, self._joints_of = [], {}
        for slot, rec in enumerate(host["constraints"]):
            c = rec["object"]
            _put_back(c, rec)
            c._world, c._slot = world, slot
            self.constraints.append(c)
            self._count_bodies(c, 1)
        self.count = int(host["count"])
        cap = int(host["capacity"])
        changed = cap != self.capacity
        if changed:
            self.arrays = {f.name: wp.zeros(cap, dtype=f.dtype, device=self.device) for f in fields(JointStorage)}
            self.capacity = cap
        self._dirty = {int(s) for s in host["dirty"]}
        self._reset = {int(s) for s in host["reset"]}
        # the coloring as it was (a recoloring could order the rows otherwise: not bit-exact)
        n = self.count
        self._color = np.resize(self._color, self.capacity)
        self._dynamic = np.resize(self._dynamic, (self.capacity, 2))
        self._color[:n] = np.asarray(host["joint_colors"], np.int64)
        self._dynamic[:n] = np.asarray(host["joint_dynamic"], bool)
        self._body_colors = {}
        for j, c in enumerate(self.constraints):
            self._mark_colors(j, c)
        self._linked = np.asarray(host["linked_keys"], np.int64).copy()
        self._linked_capacity = int(host["linked_capacity"])
        self._ignored = {(int(a), int(b)) for a, b in np.asarray(host.get("ignored", np.zeros((0, 2))), np.int64)}
        changed = self.publish() or changed
        return changed or before != (self.count > 0,)

    # launches (inside the captured step) ---------------------------------------------------------
    def project(self, b):
        """Position projection of the rigid rows, after the substeps."""
        threads = grid_threads(self.device, self.capacity)
        for color in range(self.color_slots):
            wp.launch(
                k.project_joints, dim=threads,
                inputs=[threads, color, self.color_ranges, self.order, self.bodies, self.frame_a_position,
                        self.frame_a_rotation, self.frame_b_position, self.frame_b_rotation, self.lower,
                        self.upper, self.stop_cfm, self.stop_erp, self.max_force, self.start_value,
                        b.inv_mass, b.inv_inertia, b.awake],
                outputs=[b.position, b.rotation], device=self.device,
            )

    def solve(self, b, c, dt, substeps, mode, first_substep=False, warm_next=False):
        """One pass of ``mode`` over every color; what it adds to the bodies' velocities also goes
        to ``c.joint_delta_*`` so the contacts' per-body warm start leaves it out."""
        threads = grid_threads(self.device, self.capacity)
        for color in range(self.color_slots):
            wp.launch(
                k.solve_joints, dim=threads,
                inputs=[threads, color, self.color_ranges, mode, int(first_substep), int(warm_next), dt, substeps, self.order,
                        self.bodies,
                        self.frame_a_position, self.frame_a_rotation, self.frame_b_position,
                        self.frame_b_rotation, self.lower, self.upper, self.stop_cfm, self.stop_erp,
                        self.max_force, self.motor_mode, self.motor_velocity, self.motor_target,
                        self.motor_max_force, self.motor_stiffness, self.motor_damping, self.motor_cfm,
                        self.motor_erp, b.position, b.rotation, b.inv_mass, b.inv_inertia, b.awake],
                outputs=[self.impulse_lower, self.impulse_upper, self.impulse_motor, self.start_value, self.applied_force,
                         self.applied_torque, b.linear_velocity, b.angular_velocity, c.joint_delta_linear,
                         c.joint_delta_angular, c.joint_warm_linear, c.joint_warm_angular],
                device=self.device,
            )


SOLVE, WARM_START, RELAX = 0, 1, 2


def _pair(world, body, other):
    check(world, body)
    if not isinstance(other, Body):
        raise InvalidHandleError(f"other must be a body handle, got {other!r:.60}")
    check(world, other)


def set_ignore_collision_check(world, body, other, ignore=True):
    """Bullet's btCollisionObject::setIgnoreCollisionCheck: ``body`` and ``other`` never collide
    (``ignore``) or may again; both wake."""
    _pair(world, body, other)
    if other == body:
        raise InvalidArgumentError("a body cannot ignore itself (it never collides with itself)")
    ignore = _v.flag(ignore, "ignore")
    if world.joint_storage.set_ignored(body.index, other.index, ignore, world.capacity):
        world.pipeline.invalidate(tree=False)
    island.wake(world, np.array([body.index, other.index], np.int32))


def check_collide_with(world, body, other):
    """Bullet's checkCollideWith: False when the pair ignores each other (set_ignore_collision_check)
    or a constraint between them disables their collisions."""
    _pair(world, body, other)
    return other == body or not world.joint_storage.links(body.index, other.index)
