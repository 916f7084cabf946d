"""Joints: the generic 6-DOF constraint's rows, solved in the same substeps as the contacts.

A joint links body a (frame A, in a's local space) to body b (frame B in b's space) or to the world
(b = -1, frame B in world space). Its six coordinates, measured in frame A:

- linear 0–2: the components of pivot B − pivot A along frame A's axes (Bullet's 6-DOF with the
  linear reference frame A);
- angular 3–5: a swing–twist decomposition of frame B's rotation relative to frame A,
  q_rel = q_swing · q_twist. Coordinate 3 is the twist angle about A's x axis, in (−π, π];
  coordinates 4 and 5 are the y and z components of the swing's rotation vector (the swing turns
  x onto B's x axis about an axis perpendicular to x, by at most π). Unlike Bullet's XYZ Euler
  angles (which pin the y limit to ±90° to stay away from gimbal lock) this is singular only when
  the swing reaches 180°, so free or limited axes are right at any orientation short of that.

Rows are rebuilt from the current poses at every visit (joints are few next to contacts and keep
their accuracy through large swings that way). Per axis: lower == upper is one bilateral row,
lower < upper two one-sided limit rows (speculative while inside the range), lower > upper none.
Softness follows Bullet's stop CFM/ERP (see warpbody/joints.py for the mapping).

RIGID ROWS (CFM 0, not force-capped) close their error in the position projection after the
substeps (project_joints: to (1 − ERP) × the error at the step start, as Box2D v2's and Jolt's
position solves); their velocity bias only holds them at the step-start error, against the drift
of the velocity rows (rate × (C − C₀)). A bias on the whole error, ERP·C/h, in a row that is
warm-started with its full impulse turned into impulse whenever something held the bodies back (a
weld pulling two boxes into each other against their contact): each substep's bias went into both
impulses and was never taken back, they grew without bound (~30 N s a step) and float32 round-off
on them made 100+ m/s. Soft rows and the force-capped linear pull, which the projection leaves
alone, keep the bias on their whole error (row_softness).
"""

import warp as wp

from .common import block_begin, block_end, cap_speed, rotate_by, world_inv_inertia_mul

# no unrolling: the rows' loops are many and nested, unrolled they made this module take 20 s to
# compile for the CPU and 40 s for CUDA (now 4 s and 2 s) for a few percent of speed
wp.set_module_options({"optimization_level": 3, "enable_backward": False, "max_unroll": 1})

mat63 = wp.types.matrix(shape=(6, 3), dtype=wp.float32)
mat66 = wp.types.matrix(shape=(6, 6), dtype=wp.float32)
vec6 = wp.types.vector(length=6, dtype=wp.float32)

JOINT_SWEEPS = wp.constant(4)  # Gauss–Seidel sweeps over a joint's rows per visit
PROJECTION_ITERATIONS = wp.constant(2)
MODE_SOLVE = wp.constant(0)
MODE_WARM_START = wp.constant(1)  # apply the stored impulses (every color, before any solves)
MODE_RELAX = wp.constant(2)
NO_WORLD = wp.constant(-1)
# [s] Bullet's CFM and ERP are per step: a rigid row's bias rate is ERP / h and a soft row's spring
# ERP / (CFM h²), both without bound as h → 0 (a 1e-7 s step made a 1e5 m/s correction velocity;
# below 1e-38 s float32 overflowed to inf, and inf · 0 = NaN). A step shorter than this gets the
# coefficients of a step this long (a rate, a spring), applied over its own length: every one is
# finite for any h ≥ 0, and steps of this length or longer keep Bullet's per-step meaning.
MIN_SOFTNESS_STEP = wp.constant(1.0e-3)
FORCE_CAP_NONE = wp.constant(1.0e37)  # [N] max_force at or above this: no cap (the host writes 3e38)
# joint_motor_mode: per axis i, bit i a Bullet motor (a target velocity of a relative to b), bit
# MOTOR_SERVO + i its servo, bit MOTOR_DRIVE + i a UsdPhysics drive (a spring-damper towards a
# target position and velocity), bit MOTOR_ACCELERATION + i that drive's gains per unit effective mass
MOTOR_SERVO = wp.constant(8)
MOTOR_DRIVE = wp.constant(16)
MOTOR_ACCELERATION = wp.constant(24)


@wp.func
def wrap_angle(a: float):
    """a in (−π, π]."""
    two_pi = 2.0 * wp.pi
    r = a - two_pi * wp.floor((a + wp.pi) / two_pi)
    if r <= -wp.pi:
        r = r + two_pi
    return r


@wp.func
def swing_twist(q_rel: wp.quat):
    """(twist angle about x, swing rotation vector) of q_rel = q_swing · q_twist."""
    tn = wp.sqrt(q_rel[0] * q_rel[0] + q_rel[3] * q_rel[3])
    twist = wp.quat_identity()
    alpha = float(0.0)
    if tn > 1.0e-9:
        twist = wp.quat(q_rel[0] / tn, 0.0, 0.0, q_rel[3] / tn)
        alpha = wrap_angle(2.0 * wp.atan2(q_rel[0], q_rel[3]))
    s = q_rel * wp.quat_inverse(twist)
    if s[3] < 0.0:
        s = wp.quat(-s[0], -s[1], -s[2], -s[3])
    sv = wp.vec3(s[0], s[1], s[2])
    sn = wp.length(sv)
    sigma = 2.0 * sv
    if sn > 1.0e-9:
        sigma = sv * (2.0 * wp.atan2(sn, s[3]) / sn)
    return alpha, sigma


@wp.func
def swing_rate_column(x_b: wp.vec3, d: wp.vec3):
    """dσ for a change d of B's x axis (frame A coordinates), σ = θ·u/|u|, u = x × x_b."""
    x = wp.vec3(1.0, 0.0, 0.0)
    u = wp.cross(x, x_b)
    du = wp.cross(x, d)
    s = wp.length(u)
    if s < 1.0e-6:
        return du
    th = wp.atan2(s, x_b[0])
    dth = -d[0] / s
    ds = wp.dot(u, du) / s
    f = th / s
    df = (dth * s - th * ds) / (s * s)
    return f * du + u * df


@wp.func
def row_softness(cfm: float, erp: float, h: float, substeps: int):
    """(bias rate 1/s, mass scale, impulse scale) of a row for Bullet's (CFM, ERP) at step h.

    CFM 0: a rigid row whose bias removes the fraction ERP of the error over the whole step
    (1 − (1 − ERP)^(1/n) per substep). CFM > 0: the implicit spring–damper that Bullet's row
    (Δλ = m(b − Jv) − CFM·λ per step, b = −ERP·C/h) converges to, per unit effective mass
    κ = ERP / (CFM h²), γ = (1 − ERP) / (CFM h), applied implicitly at the substep hs.

    Below MIN_SOFTNESS_STEP the rate and the spring are those of a step that long (so the mass scale
    → 0 and the impulse scale → 1 as h → 0, as Box2D v3's b2MakeSoft): finite for every h ≥ 0."""
    hs = h / float(substeps)
    hd = wp.max(h, MIN_SOFTNESS_STEP)  # the step the coefficients are defined at
    if cfm <= 0.0:
        frac = 1.0 - wp.pow(wp.max(1.0 - erp, 0.0), 1.0 / float(substeps))
        return wp.vec3(frac * float(substeps) / hd, 1.0, 0.0)
    kappa = erp / (cfm * hd * hd)
    gamma = (1.0 - erp) / (cfm * hd)
    d = hs * (gamma + hs * kappa)
    rate = float(0.0)
    if gamma + hs * kappa > 0.0:
        rate = kappa / (gamma + hs * kappa)
    return wp.vec3(rate, d / (1.0 + d), 1.0 / (1.0 + d))


@wp.func
def apply_row(lam: float, jl: wp.vec3, ma: wp.vec3, mb: wp.vec3, ima: float, imb: float,
              va: wp.vec3, wa: wp.vec3, vb: wp.vec3, wb: wp.vec3):
    return va - (ima * lam) * jl, wa + lam * ma, vb + (imb * lam) * jl, wb + lam * mb


@wp.func
def joint_coordinates(QA: wp.quat, QB: wp.quat, pa: wp.vec3, pb: wp.vec3, xa: wp.vec3, xb: wp.vec3,
                      angular_free: bool):
    """The six coordinates and their Jacobians: linear part jl (b gets +jl, a −jl), angular parts
    ja (of a) and jb (of b), all in world space."""
    value = vec6()
    jl = mat63()
    ja = mat63()
    jb = mat63()
    delta = pb - pa
    for i in range(3):
        e = wp.vec3(0.0)
        e[i] = 1.0
        axis = wp.quat_rotate(QA, e)
        value[i] = wp.dot(axis, delta)
        jl[i] = axis
        ja[i] = -wp.cross(pb - xa, axis)
        jb[i] = wp.cross(pb - xb, axis)
    if not angular_free:
        q_rel = wp.quat_inverse(QA) * QB
        alpha, sigma = swing_twist(q_rel)
        value[3] = alpha
        value[4] = sigma[1]
        value[5] = sigma[2]
        x_b = wp.quat_rotate(q_rel, wp.vec3(1.0, 0.0, 0.0))
        tr = (wp.vec3(1.0, 0.0, 0.0) + x_b) / wp.max(1.0 + x_b[0], 1.0e-6)
        c0 = swing_rate_column(x_b, wp.cross(wp.vec3(1.0, 0.0, 0.0), x_b))
        c1 = swing_rate_column(x_b, wp.cross(wp.vec3(0.0, 1.0, 0.0), x_b))
        c2 = swing_rate_column(x_b, wp.cross(wp.vec3(0.0, 0.0, 1.0), x_b))
        g3 = wp.quat_rotate(QA, tr)
        g4 = wp.quat_rotate(QA, wp.vec3(c0[1], c1[1], c2[1]))
        g5 = wp.quat_rotate(QA, wp.vec3(c0[2], c1[2], c2[2]))
        ja[3] = -g3
        jb[3] = g3
        ja[4] = -g4
        jb[4] = g4
        ja[5] = -g5
        jb[5] = g5
    return value, jl, ja, jb


@wp.func
def block_factor(rows: vec6, jl: mat63, ja: mat63, jb: mat63, ma: mat63, mb: mat63, im_sum: float):
    """Cholesky factor of K = J M⁻¹ Jᵀ over the rows marked in ``rows`` (the others stay zero, and
    block_solve gives them 0). A pivot that vanishes (a row dependent on the ones before it) drops
    its row."""
    f = mat66()
    for i in range(6):
        if rows[i] != 0.0:
            for m in range(i + 1):
                if rows[m] != 0.0:
                    kim = im_sum * wp.dot(jl[i], jl[m]) + wp.dot(ja[i], ma[m]) + wp.dot(jb[i], mb[m])
                    acc = kim
                    for n in range(m):
                        acc = acc - f[i, n] * f[m, n]
                    if m == i:
                        if acc > 1.0e-9 * kim and acc > 0.0:
                            f[i, i] = wp.sqrt(acc)
                    elif f[m, m] > 0.0:
                        f[i, m] = acc / f[m, m]
    return f


@wp.func
def block_solve(f: mat66, rhs: vec6):
    """x with K x = rhs, from block_factor's f (dropped rows: 0)."""
    y = vec6()
    for i in range(6):
        if f[i, i] > 0.0:
            acc = rhs[i]
            for n in range(i):
                acc = acc - f[i, n] * y[n]
            y[i] = acc / f[i, i]
    x = vec6()
    for ii in range(6):
        i = 5 - ii
        if f[i, i] > 0.0:
            acc = y[i]
            for n in range(i + 1, 6):
                acc = acc - f[n, i] * x[n]
            x[i] = acc / f[i, i]
    return x


@wp.func
def is_angular_free(lo: vec6, hi: vec6):
    return lo[3] > hi[3] and lo[4] > hi[4] and lo[5] > hi[5]


@wp.func
def joint_pose(j: int, x: wp.vec3, q: wp.quat, x2: wp.vec3, q2: wp.quat,
               joint_bodies: wp.array(dtype=wp.vec2i),
               joint_frame_a_position: wp.array(dtype=wp.vec3),
               joint_frame_a_rotation: wp.array(dtype=wp.quat),
               joint_frame_b_position: wp.array(dtype=wp.vec3),
               joint_frame_b_rotation: wp.array(dtype=wp.quat)):
    """World frames of joint j for body poses (x, q) of a and (x2, q2) of b: frame A's rotation
    and pivot, frame B's rotation and pivot, and b's position (the world pivot when b is the world)."""
    QA = q * joint_frame_a_rotation[j]
    pa = x + wp.quat_rotate(q, joint_frame_a_position[j])
    xb = joint_frame_b_position[j]
    QB = joint_frame_b_rotation[j]
    pb = xb
    if joint_bodies[j][1] != NO_WORLD:
        xb = x2
        QB = q2 * joint_frame_b_rotation[j]
        pb = x2 + wp.quat_rotate(q2, joint_frame_b_position[j])
    return QA, pa, QB, pb, xb


@wp.func
def joint_masses(j: int, joint_bodies: wp.array(dtype=wp.vec2i), body_inv_mass: wp.array(dtype=float),
                 body_inv_inertia: wp.array(dtype=wp.vec3), body_awake: wp.array(dtype=int)):
    """Bodies of joint j and their inverse masses this step (0: static, asleep, or the world)."""
    ab = joint_bodies[j]
    a = ab[0]
    b = ab[1]
    ima = body_inv_mass[a] * float(body_awake[a])
    iia = body_inv_inertia[a] * float(body_awake[a])
    imb = float(0.0)
    iib = wp.vec3(0.0)
    bb = a  # the world has no slot: read a's pose in its place (unused)
    if b != NO_WORLD:
        imb = body_inv_mass[b] * float(body_awake[b])
        iib = body_inv_inertia[b] * float(body_awake[b])
        bb = b
    return a, b, bb, ima, imb, iia, iib


@wp.func
def store_velocities(a: int, b: int, ima: float, imb: float, va: wp.vec3, wa: wp.vec3, vb: wp.vec3, wb: wp.vec3,
                     body_linear_velocity: wp.array(dtype=wp.vec3), body_angular_velocity: wp.array(dtype=wp.vec3),
                     joint_delta_linear: wp.array(dtype=wp.vec3), joint_delta_angular: wp.array(dtype=wp.vec3)):
    """Write the joint's new body velocities and add the change to the joints' share (a color holds
    each dynamic body once: plain read-modify-writes are safe). Capped at MAX_SPEED: a joint torn
    1e13 m apart by a collision at 1e16 rad/s pulled its bodies to 2e20 rad/s, beyond float32 lengths."""
    va = cap_speed(va)
    wa = cap_speed(wa)
    vb = cap_speed(vb)
    wb = cap_speed(wb)
    if ima > 0.0:
        joint_delta_linear[a] = joint_delta_linear[a] + (va - body_linear_velocity[a])
        joint_delta_angular[a] = joint_delta_angular[a] + (wa - body_angular_velocity[a])
        body_linear_velocity[a] = va
        body_angular_velocity[a] = wa
    if imb > 0.0:
        joint_delta_linear[b] = joint_delta_linear[b] + (vb - body_linear_velocity[b])
        joint_delta_angular[b] = joint_delta_angular[b] + (wb - body_angular_velocity[b])
        body_linear_velocity[b] = vb
        body_angular_velocity[b] = wb


@wp.func
def is_ball(lo: vec6, hi: vec6, cfm: vec6, max_force: float):
    """Three rigid, uncapped, locked linear axes and free rotation: a ball joint."""
    return (lo[0] == hi[0] and lo[1] == hi[1] and lo[2] == hi[2] and cfm[0] == 0.0 and cfm[1] == 0.0
            and cfm[2] == 0.0 and max_force >= FORCE_CAP_NONE and lo[3] > hi[3] and lo[4] > hi[4] and lo[5] > hi[5])


@wp.func
def world_inv_inertia(q: wp.quat, inv_inertia_local: wp.vec3):
    if inv_inertia_local[0] == inv_inertia_local[1] and inv_inertia_local[1] == inv_inertia_local[2]:
        return wp.diag(inv_inertia_local)  # spherical inertia: the same in every frame
    r = wp.quat_to_matrix(q)
    return r * wp.diag(inv_inertia_local) * wp.transpose(r)


@wp.func
def ball_impulse(p_w: wp.vec3, ra: wp.vec3, rb: wp.vec3, ima: float, imb: float, ia: wp.mat33, ib: wp.mat33,
                 va: wp.vec3, wa: wp.vec3, vb: wp.vec3, wb: wp.vec3):
    """Apply the world impulse p_w at the pivot: −p_w to a, +p_w to b."""
    return va - ima * p_w, wa - ia * wp.cross(ra, p_w), vb + imb * p_w, wb + ib * wp.cross(rb, p_w)


@wp.func
def ball_mass(ra: wp.vec3, rb: wp.vec3, ima: float, imb: float, ia: wp.mat33, ib: wp.mat33):
    """The inverse of the ball joint's 3×3 block: the pivot's relative velocity change per unit
    world impulse, (ma⁻¹ + mb⁻¹) I − [ra]× Ia⁻¹ [ra]× − [rb]× Ib⁻¹ [rb]×."""
    sa = wp.skew(ra)
    sb = wp.skew(rb)
    k = wp.diag(wp.vec3(ima + imb)) - sa * ia * sa - sb * ib * sb
    # inverted at unit scale: the adjugate's determinant is a cube of the entries, which overflows
    # float32 past ~7e12 (a pivot 1e12 m from its body's centre), though k and its inverse do not
    s = float(0.0)
    for i in range(3):
        for j in range(3):
            s = wp.max(s, wp.abs(k[i, j]))
    if s > 1.0e6 or (s < 1.0e-6 and s > 0.0):
        return wp.inverse(k * (1.0 / s)) * (1.0 / s)
    return wp.inverse(k)


@wp.func
def is_driven(mode: int, i: int):
    """A motor or a drive on axis i."""
    return ((mode >> i) & 1) != 0 or ((mode >> (MOTOR_DRIVE + i)) & 1) != 0


@wp.func
def motor_impulse(mode: int, i: int, value: float, lam: float, mass: float, jv: float, velocity: float,
                  target: float, max_force: float, stiffness: float, damping: float, cfm: float, erp: float,
                  h: float, hs: float):
    """The change of axis i's motor impulse ``lam`` (accumulated this substep; ``jv`` the axis'
    coordinate rate, ``mass`` its effective mass), clamped to ``max_force`` × hs.

    Bullet's motor drives a's velocity relative to b along the axis, (v_a − v_b)·axis, to
    ``velocity`` (the coordinate, b relative to a, changes at −velocity); its servo moves the
    coordinate towards ``target`` at up to |velocity|, closing ERP of the distance per step; CFM > 0
    makes it a damper of m / (CFM h) per unit effective mass m. A drive is the implicit
    spring–damper F = stiffness (target − coordinate) + damping (velocity − rate) (per unit mass
    with MOTOR_ACCELERATION), as PhysX's and UsdPhysics' drives: applied at the substep as Box2D
    v3's soft rows, from the gains themselves."""
    hd = wp.max(h, MIN_SOFTNESS_STEP)
    err = value - target
    if i >= 3:
        err = wrap_angle(err)
    k = float(0.0)
    c = float(-1.0)  # < 0: a rigid velocity row
    v_t = -velocity
    if ((mode >> (MOTOR_DRIVE + i)) & 1) != 0:
        k = stiffness
        c = damping
        v_t = velocity
        if ((mode >> (MOTOR_ACCELERATION + i)) & 1) != 0:
            k = k * mass
            c = c * mass
    else:
        if cfm > 0.0:
            c = mass / (cfm * hd)
        if ((mode >> (MOTOR_SERVO + i)) & 1) != 0:
            speed = wp.abs(velocity)
            v_t = wp.clamp(-(erp / hd) * err, -speed, speed)
            err = 0.0
    ms = float(1.0)
    isc = float(0.0)
    bias = -v_t
    if c >= 0.0:
        g = hs * (k * hs + c)
        kg = g / mass
        ms = kg / (1.0 + kg)
        isc = 1.0 / (1.0 + kg)
        bias = 0.0
        if k * hs + c > 0.0:
            bias = (k * err - c * v_t) / (k * hs + c)
    cap = max_force * hs
    new_lam = wp.clamp(lam - mass * ms * (jv + bias) - isc * lam, -cap, cap)
    return new_lam - lam


@wp.kernel
def solve_joints(
    # in:
    stride: int,
    color: int,
    color_ranges: wp.array(dtype=wp.vec2i),
    mode: int,
    first_substep: int,
    warm_next: int,
    dt: wp.array(dtype=float),
    substeps: int,
    joint_order: wp.array(dtype=int),
    joint_bodies: wp.array(dtype=wp.vec2i),
    joint_frame_a_position: wp.array(dtype=wp.vec3),
    joint_frame_a_rotation: wp.array(dtype=wp.quat),
    joint_frame_b_position: wp.array(dtype=wp.vec3),
    joint_frame_b_rotation: wp.array(dtype=wp.quat),
    joint_lower: wp.array(dtype=vec6),
    joint_upper: wp.array(dtype=vec6),
    joint_stop_cfm: wp.array(dtype=vec6),
    joint_stop_erp: wp.array(dtype=vec6),
    joint_max_force: wp.array(dtype=float),
    joint_motor_mode: wp.array(dtype=int),
    joint_motor_velocity: wp.array(dtype=vec6),
    joint_motor_target: wp.array(dtype=vec6),
    joint_motor_max_force: wp.array(dtype=vec6),
    joint_motor_stiffness: wp.array(dtype=vec6),
    joint_motor_damping: wp.array(dtype=vec6),
    joint_motor_cfm: wp.array(dtype=vec6),
    joint_motor_erp: wp.array(dtype=vec6),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_inv_mass: wp.array(dtype=float),
    body_inv_inertia: wp.array(dtype=wp.vec3),
    body_awake: wp.array(dtype=int),
    # out:
    joint_impulse_lower: wp.array(dtype=vec6),
    joint_impulse_upper: wp.array(dtype=vec6),
    joint_impulse_motor: wp.array(dtype=vec6),
    joint_start_value: wp.array(dtype=vec6),
    joint_applied_force: wp.array(dtype=wp.vec3),
    joint_applied_torque: wp.array(dtype=wp.vec3),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    joint_delta_linear: wp.array(dtype=wp.vec3),
    joint_delta_angular: wp.array(dtype=wp.vec3),
    joint_warm_linear: wp.array(dtype=wp.vec3),
    joint_warm_angular: wp.array(dtype=wp.vec3),
):
    """One pass over the joints of one color (``mode``: solve with bias, warm start with the stored
    impulses, or relax: rigid rows without bias, then, with ``warm_next``, the next substep's warm
    start)."""
    color_begin = color_ranges[color][0]  # on the device: a joint added re-captures nothing
    color_count = color_ranges[color][1]
    # the ball rows' bias rate for the last ERP seen: joints mostly share theirs, and a pow a joint
    # and pass was ~5 % of 4096 pendulums' step
    memo_erp = float(-1.0)
    memo_rate = float(0.0)
    for k in range(block_begin(wp.tid(), color_count, stride), block_end(wp.tid(), color_count, stride)):
        j = joint_order[color_begin + k]
        a, b, bb, ima, imb, iia, iib = joint_masses(j, joint_bodies, body_inv_mass, body_inv_inertia, body_awake)
        xa = body_position[a]
        qa = body_rotation[a]
        qb = body_rotation[bb]
        QA, pa, QB, pb, xb = joint_pose(j, xa, qa, body_position[bb], qb, joint_bodies, joint_frame_a_position,
                                        joint_frame_a_rotation, joint_frame_b_position, joint_frame_b_rotation)
        if ima == 0.0 and imb == 0.0:
            continue
        lo = joint_lower[j]
        hi = joint_upper[j]
        cfm = joint_stop_cfm[j]
        erp = joint_stop_erp[j]
        h = dt[0]
        hs = h / float(substeps)
        inv_hs = 1.0 / wp.max(hs, 1.0e-30)  # finite for any step, 0 s included
        motor = joint_motor_mode[j]
        if motor == 0 and is_ball(lo, hi, cfm, joint_max_force[j]):
            # the common joint in a world-frame 3×3 block: the same rows as the general path's
            # (pivot B − pivot A along frame A's axes, a's lever arm to pivot B), without its six-row
            # machinery
            ra = pb - xa
            rb = pb - xb
            ia = world_inv_inertia(qa, iia)
            ib = world_inv_inertia(qb, iib)
            offset = wp.quat_rotate_inv(QA, pb - pa)  # the linear coordinates
            if first_substep != 0 and mode == MODE_WARM_START:
                joint_start_value[j] = vec6(offset[0], offset[1], offset[2], 0.0, 0.0, 0.0)
            stored = joint_impulse_lower[j]
            lam_local = wp.vec3(stored[0], stored[1], stored[2])
            va = body_linear_velocity[a]
            wa = body_angular_velocity[a]
            vb = wp.vec3(0.0)
            wb = wp.vec3(0.0)
            if b != NO_WORLD:
                vb = body_linear_velocity[b]
                wb = body_angular_velocity[b]
            if mode == MODE_WARM_START:
                va, wa, vb, wb = ball_impulse(wp.quat_rotate(QA, lam_local), ra, rb, ima, imb, ia, ib, va, wa, vb, wb)
            else:
                pivot_bias = wp.vec3(0.0)
                if mode != MODE_RELAX:
                    # the drift since the step start only: closing the error is the projection's
                    v0 = joint_start_value[j]
                    drift = offset - wp.vec3(v0[0], v0[1], v0[2])
                    # one rate where the three rows share their ERP (the usual case: a pow a row was
                    # ~6 % of 4096 pendulums' step)
                    if erp[0] != memo_erp:
                        memo_erp = erp[0]
                        memo_rate = row_softness(0.0, erp[0], h, substeps)[0]
                    rate0 = memo_rate
                    rate1 = rate0
                    rate2 = rate0
                    if erp[1] != erp[0]:
                        rate1 = row_softness(0.0, erp[1], h, substeps)[0]
                    if erp[2] != erp[0]:
                        rate2 = row_softness(0.0, erp[2], h, substeps)[0]
                    pivot_bias = wp.quat_rotate(QA, wp.vec3(rate0 * drift[0], rate1 * drift[1], rate2 * drift[2]))
                cdot = vb + wp.cross(wb, rb) - va - wp.cross(wa, ra)
                p_w = -(ball_mass(ra, rb, ima, imb, ia, ib) * (cdot + pivot_bias))
                va, wa, vb, wb = ball_impulse(p_w, ra, rb, ima, imb, ia, ib, va, wa, vb, wb)
                lam_local = lam_local + wp.quat_rotate_inv(QA, p_w)
                joint_impulse_lower[j] = vec6(lam_local[0], lam_local[1], lam_local[2], 0.0, 0.0, 0.0)
                if mode == MODE_RELAX:
                    total = wp.quat_rotate(QA, lam_local)
                    joint_applied_force[j] = -total * inv_hs  # on body a
                    joint_applied_torque[j] = wp.vec3(0.0)
                    if warm_next != 0:
                        dva, dwa, dvb, dwb = ball_impulse(total, ra, rb, ima, imb, ia, ib, wp.vec3(0.0), wp.vec3(0.0),
                                                          wp.vec3(0.0), wp.vec3(0.0))
                        if ima > 0.0:
                            joint_warm_linear[a] = joint_warm_linear[a] + dva
                            joint_warm_angular[a] = joint_warm_angular[a] + dwa
                        if imb > 0.0:
                            joint_warm_linear[b] = joint_warm_linear[b] + dvb
                            joint_warm_angular[b] = joint_warm_angular[b] + dwb
            store_velocities(a, b, ima, imb, va, wa, vb, wb, body_linear_velocity, body_angular_velocity,
                             joint_delta_linear, joint_delta_angular)
            continue
        angular_driven = is_driven(motor, 3) or is_driven(motor, 4) or is_driven(motor, 5)
        value, jl, ja, jb = joint_coordinates(QA, QB, pa, pb, xa, xb, is_angular_free(lo, hi) and not angular_driven)
        if first_substep != 0 and mode == MODE_WARM_START:
            joint_start_value[j] = value  # the projection after the substeps starts from here
        ma = mat63()
        mb = mat63()
        mass = vec6()
        for i in range(6):
            if lo[i] > hi[i] and not is_driven(motor, i):
                continue
            ma[i] = world_inv_inertia_mul(qa, iia, ja[i])
            mb[i] = world_inv_inertia_mul(qb, iib, jb[i])
            kk = (ima + imb) + wp.dot(ja[i], ma[i]) + wp.dot(jb[i], mb[i])
            if i >= 3:
                kk = wp.dot(ja[i], ma[i]) + wp.dot(jb[i], mb[i])
            if kk > 1.0e-12:
                mass[i] = 1.0 / kk

        va = body_linear_velocity[a]
        wa = body_angular_velocity[a]
        vb = wp.vec3(0.0)
        wb = wp.vec3(0.0)
        if b != NO_WORLD:
            vb = body_linear_velocity[b]
            wb = body_angular_velocity[b]
        lam_lo = joint_impulse_lower[j]
        lam_hi = joint_impulse_upper[j]
        lam_m = joint_impulse_motor[j]  # zero on undriven axes

        if mode == MODE_WARM_START:
            # last substep's impulses through this substep's rows. A pass of its own: warm-starting
            # color by color inside the solve would undo what the earlier colors just solved
            for i in range(6):
                if lo[i] <= hi[i] or is_driven(motor, i):
                    va, wa, vb, wb = apply_row(lam_lo[i] - lam_hi[i] + lam_m[i], jl[i], ma[i], mb[i], ima, imb,
                                               va, wa, vb, wb)
        else:
            capped = joint_max_force[j] < FORCE_CAP_NONE
            cap = joint_max_force[j] * hs
            v0 = joint_start_value[j]  # projected rows' bias: the drift since the step start only
            # the rigid locked rows (a weld's six, a hinge's five, a slider's five) are solved exactly,
            # as one block: by sweeps, rows coupled through a long lever arm (a slider's pivot B far
            # along its free axis) converge at 0.1 % a sweep and let the body sag
            in_block = vec6()
            others = int(0)
            for i in range(6):
                if lo[i] == hi[i] and cfm[i] == 0.0 and not (i < 3 and capped):
                    in_block[i] = 1.0  # (the host refuses a motor on a locked axis)
                elif (lo[i] <= hi[i] or is_driven(motor, i)) and mass[i] != 0.0:
                    others += 1
            m_vel = joint_motor_velocity[j]
            m_target = joint_motor_target[j]
            m_max = joint_motor_max_force[j]
            m_k = joint_motor_stiffness[j]
            m_c = joint_motor_damping[j]
            m_cfm = joint_motor_cfm[j]
            m_erp = joint_motor_erp[j]
            kfac = block_factor(in_block, jl, ja, jb, ma, mb, ima + imb)
            bias6 = vec6()
            if mode != MODE_RELAX:
                for i in range(6):
                    if in_block[i] != 0.0:
                        dc = value[i] - v0[i]
                        if i >= 3:
                            dc = wrap_angle(dc)
                        bias6[i] = row_softness(0.0, erp[i], h, substeps)[0] * dc
            sweeps = JOINT_SWEEPS
            if others == 0:
                sweeps = 1  # the block alone is exact
            for _sweep in range(sweeps):
                jv6 = vec6()
                for i in range(6):
                    if in_block[i] != 0.0:
                        jv6[i] = wp.dot(jl[i], vb - va) + wp.dot(ja[i], wa) + wp.dot(jb[i], wb) + bias6[i]
                d6 = -block_solve(kfac, jv6)
                for i in range(6):
                    if in_block[i] != 0.0:
                        lam_lo[i] = lam_lo[i] + d6[i]
                        va, wa, vb, wb = apply_row(d6[i], jl[i], ma[i], mb[i], ima, imb, va, wa, vb, wb)
                for i in range(6):
                    if mass[i] == 0.0 or in_block[i] != 0.0:
                        continue
                    if is_driven(motor, i):  # before the limits: a stop wins over its motor
                        jv = wp.dot(jl[i], vb - va) + wp.dot(ja[i], wa) + wp.dot(jb[i], wb)
                        d = motor_impulse(motor, i, value[i], lam_m[i], mass[i], jv, m_vel[i], m_target[i],
                                          m_max[i], m_k[i], m_c[i], m_cfm[i], m_erp[i], h, hs)
                        lam_m[i] = lam_m[i] + d
                        va, wa, vb, wb = apply_row(d, jl[i], ma[i], mb[i], ima, imb, va, wa, vb, wb)
                    if lo[i] > hi[i]:
                        continue
                    soft = row_softness(cfm[i], erp[i], h, substeps)
                    springy = cfm[i] > 0.0
                    # rows the projection leaves alone (soft ones, the capped pull) correct their
                    # error by a bias; the projected ones only their drift since the step start
                    # (see RIGID ROWS)
                    projected = not springy and not (i < 3 and capped)
                    jv = wp.dot(jl[i], vb - va) + wp.dot(ja[i], wa) + wp.dot(jb[i], wb)
                    if lo[i] == hi[i]:
                        err = value[i] - lo[i]
                        if i >= 3:
                            err = wrap_angle(err)
                        bias = float(0.0)
                        ms = float(1.0)
                        isc = float(0.0)
                        if springy or mode != MODE_RELAX:  # (a projected locked row is in the block)
                            bias = soft[0] * err
                            ms = soft[1]
                            isc = soft[2]
                        d = -mass[i] * ms * (jv + bias) - isc * lam_lo[i]
                        lam_lo[i] = lam_lo[i] + d
                        va, wa, vb, wb = apply_row(d, jl[i], ma[i], mb[i], ima, imb, va, wa, vb, wb)
                    else:
                        # lower stop: value − lower ≥ 0, impulse ≥ 0
                        c_lo = value[i] - lo[i]
                        bias = float(0.0)
                        ms = float(1.0)
                        isc = float(0.0)
                        if c_lo > 0.0:
                            bias = c_lo * inv_hs  # speculative: may close the gap, no more
                        elif springy or mode != MODE_RELAX:
                            bias = soft[0] * c_lo
                            if projected:  # no deeper than at the step start
                                bias = soft[0] * (c_lo - wp.min(v0[i] - lo[i], 0.0))
                            ms = soft[1]
                            isc = soft[2]
                        d = -mass[i] * ms * (jv + bias) - isc * lam_lo[i]
                        new_lam = wp.max(lam_lo[i] + d, 0.0)
                        d = new_lam - lam_lo[i]
                        lam_lo[i] = new_lam
                        va, wa, vb, wb = apply_row(d, jl[i], ma[i], mb[i], ima, imb, va, wa, vb, wb)
                        # upper stop: upper − value ≥ 0 (the row's Jacobian negated)
                        jv = wp.dot(jl[i], vb - va) + wp.dot(ja[i], wa) + wp.dot(jb[i], wb)
                        c_hi = hi[i] - value[i]
                        bias = 0.0
                        ms = 1.0
                        isc = 0.0
                        if c_hi > 0.0:
                            bias = c_hi * inv_hs
                        elif springy or mode != MODE_RELAX:
                            bias = soft[0] * c_hi
                            if projected:
                                bias = soft[0] * (c_hi - wp.min(hi[i] - v0[i], 0.0))
                            ms = soft[1]
                            isc = soft[2]
                        d = -mass[i] * ms * (-jv + bias) - isc * lam_hi[i]
                        new_lam = wp.max(lam_hi[i] + d, 0.0)
                        d = new_lam - lam_hi[i]
                        lam_hi[i] = new_lam
                        va, wa, vb, wb = apply_row(-d, jl[i], ma[i], mb[i], ima, imb, va, wa, vb, wb)
                    if i == 2 and capped:
                        # the pull of the locked linear axes is capped (the picker's max force)
                        pull = wp.vec3(0.0)
                        for m in range(3):
                            if lo[m] == hi[m]:
                                pull[m] = lam_lo[m]
                        mag = wp.length(pull)
                        if mag > cap:
                            scale = cap / mag
                            for m in range(3):
                                if lo[m] == hi[m]:
                                    d = lam_lo[m] * (scale - 1.0)
                                    lam_lo[m] = lam_lo[m] + d
                                    va, wa, vb, wb = apply_row(d, jl[m], ma[m], mb[m], ima, imb, va, wa, vb, wb)
            joint_impulse_lower[j] = lam_lo
            joint_impulse_upper[j] = lam_hi
            if motor != 0:
                joint_impulse_motor[j] = lam_m
            if mode == MODE_RELAX:
                # what the rows did to body a (b got the opposite)
                f = wp.vec3(0.0)
                tq = wp.vec3(0.0)
                for i in range(3):
                    f = f - (lam_lo[i] - lam_hi[i] + lam_m[i]) * jl[i]
                    tq = tq + (lam_lo[i + 3] - lam_hi[i + 3] + lam_m[i + 3]) * ja[i + 3]
                joint_applied_force[j] = f * inv_hs
                joint_applied_torque[j] = tq * inv_hs
                if warm_next != 0:
                    # the next substep's warm start: positions do not move before it, so these are
                    # its rows. Stored per body and added by integrate_velocities (applied here, it
                    # would be undone by the relax of the colors after this one)
                    dva = wp.vec3(0.0)
                    dwa = wp.vec3(0.0)
                    dvb = wp.vec3(0.0)
                    dwb = wp.vec3(0.0)
                    for i in range(6):
                        if lo[i] <= hi[i] or is_driven(motor, i):
                            dva, dwa, dvb, dwb = apply_row(lam_lo[i] - lam_hi[i] + lam_m[i], jl[i], ma[i], mb[i],
                                                           ima, imb, dva, dwa, dvb, dwb)
                    if ima > 0.0:
                        joint_warm_linear[a] = joint_warm_linear[a] + dva
                        joint_warm_angular[a] = joint_warm_angular[a] + dwa
                    if imb > 0.0:
                        joint_warm_linear[b] = joint_warm_linear[b] + dvb
                        joint_warm_angular[b] = joint_warm_angular[b] + dwb
        store_velocities(a, b, ima, imb, va, wa, vb, wb, body_linear_velocity, body_angular_velocity,
                         joint_delta_linear, joint_delta_angular)


@wp.kernel
def project_joints(
    # in:
    stride: int,
    color: int,
    color_ranges: wp.array(dtype=wp.vec2i),
    joint_order: wp.array(dtype=int),
    joint_bodies: wp.array(dtype=wp.vec2i),
    joint_frame_a_position: wp.array(dtype=wp.vec3),
    joint_frame_a_rotation: wp.array(dtype=wp.quat),
    joint_frame_b_position: wp.array(dtype=wp.vec3),
    joint_frame_b_rotation: wp.array(dtype=wp.quat),
    joint_lower: wp.array(dtype=vec6),
    joint_upper: wp.array(dtype=vec6),
    joint_stop_cfm: wp.array(dtype=vec6),
    joint_stop_erp: wp.array(dtype=vec6),
    joint_max_force: wp.array(dtype=float),
    joint_start_value: wp.array(dtype=vec6),
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_inv_inertia: wp.array(dtype=wp.vec3),
    body_awake: wp.array(dtype=int),
    # out:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
):
    """Position projection of the rigid rows after the substeps (non-linear Gauss–Seidel).

    Velocity rows leave a second-order drift (a spinning link's pivot moves on an arc, its
    velocity on the tangent), which the ERP bias alone would let build up. Each rigid row is moved
    to the error Bullet's ERP schedule allows, (1 − ERP) × its error at the step start, so drift
    goes and a deliberate offset still closes at ERP per step. Soft rows and force-capped linear
    rows are left to the velocity solve."""
    color_begin = color_ranges[color][0]  # on the device: a joint added re-captures nothing
    color_count = color_ranges[color][1]
    for k in range(block_begin(wp.tid(), color_count, stride), block_end(wp.tid(), color_count, stride)):
        j = joint_order[color_begin + k]
        a, b, bb, ima, imb, iia, iib = joint_masses(j, joint_bodies, body_inv_mass, body_inv_inertia, body_awake)
        if ima == 0.0 and imb == 0.0:
            continue
        lo = joint_lower[j]
        hi = joint_upper[j]
        cfm = joint_stop_cfm[j]
        erp = joint_stop_erp[j]
        v0 = joint_start_value[j]
        capped = joint_max_force[j] < FORCE_CAP_NONE
        free_ang = is_angular_free(lo, hi)
        xa = body_position[a]
        qa = body_rotation[a]
        xb2 = body_position[bb]
        qb = body_rotation[bb]
        if is_ball(lo, hi, cfm, joint_max_force[j]):
            # the ball joint's three linear rows as one world-frame block, as in the velocity solve
            for _it in range(PROJECTION_ITERATIONS):
                QA, pa, QB, pb, xb = joint_pose(j, xa, qa, xb2, qb, joint_bodies, joint_frame_a_position,
                                                joint_frame_a_rotation, joint_frame_b_position,
                                                joint_frame_b_rotation)
                ra = pb - xa
                rb = pb - xb
                ia = world_inv_inertia(qa, iia)
                ib = world_inv_inertia(qb, iib)
                offset = wp.quat_rotate_inv(QA, pb - pa)
                excess_local = wp.vec3(0.0)
                for i in range(3):
                    excess_local[i] = (offset[i] - lo[i]) - (1.0 - erp[i]) * (v0[i] - lo[i])
                p_w = -(ball_mass(ra, rb, ima, imb, ia, ib) * wp.quat_rotate(QA, excess_local))
                xa = xa - ima * p_w
                qa = rotate_by(qa, -(ia * wp.cross(ra, p_w)))
                if b != NO_WORLD:
                    xb2 = xb2 + imb * p_w
                    qb = rotate_by(qb, ib * wp.cross(rb, p_w))
            if ima > 0.0:
                body_position[a] = xa
                body_rotation[a] = qa
            if imb > 0.0:
                body_position[b] = xb2
                body_rotation[b] = qb
            continue
        for _it in range(PROJECTION_ITERATIONS):
            QA, pa, QB, pb, xb = joint_pose(j, xa, qa, xb2, qb, joint_bodies, joint_frame_a_position,
                                            joint_frame_a_rotation, joint_frame_b_position,
                                            joint_frame_b_rotation)
            value, jl, ja, jb = joint_coordinates(QA, QB, pa, pb, xa, xb, free_ang)
            # per coordinate: the row's sign (upper stops push down) and its excess error
            sign = vec6()
            excess = vec6()
            for i in range(6):
                if lo[i] > hi[i] or cfm[i] > 0.0 or (i < 3 and capped):
                    continue
                if lo[i] == hi[i]:
                    e = value[i] - lo[i]
                    e0 = v0[i] - lo[i]
                    if i >= 3:
                        e = wrap_angle(e)
                        e0 = wrap_angle(e0)
                    sign[i] = 1.0
                    excess[i] = e - (1.0 - erp[i]) * e0
                else:
                    c_lo = value[i] - lo[i]
                    c_hi = hi[i] - value[i]
                    t_lo = wp.min((1.0 - erp[i]) * (v0[i] - lo[i]), 0.0)
                    t_hi = wp.min((1.0 - erp[i]) * (hi[i] - v0[i]), 0.0)
                    if c_lo < t_lo:
                        sign[i] = 1.0
                        excess[i] = c_lo - t_lo
                    elif c_hi < t_hi:
                        sign[i] = -1.0
                        excess[i] = c_hi - t_hi
            # Gauss–Seidel on the rows' coupled, linearised system K λ = −excess
            ma = mat63()
            mb = mat63()
            for i in range(6):
                ma[i] = world_inv_inertia_mul(qa, iia, ja[i])
                mb[i] = world_inv_inertia_mul(qb, iib, jb[i])
            lam = vec6()
            for _sweep in range(JOINT_SWEEPS):
                for i in range(6):
                    if sign[i] == 0.0:
                        continue
                    kii = (ima + imb) * wp.dot(jl[i], jl[i]) + wp.dot(ja[i], ma[i]) + wp.dot(jb[i], mb[i])
                    if kii < 1.0e-12:
                        continue
                    r = excess[i]
                    for m in range(6):
                        if sign[m] != 0.0:
                            kim = (ima + imb) * wp.dot(jl[i], jl[m]) + wp.dot(ja[i], ma[m]) + wp.dot(jb[i], mb[m])
                            r = r + sign[i] * sign[m] * kim * lam[m]
                    new_lam = lam[i] - r / kii
                    if lo[i] != hi[i]:
                        new_lam = wp.max(new_lam, 0.0)
                    lam[i] = new_lam
            dx = wp.vec3(0.0)
            dra = wp.vec3(0.0)
            drb = wp.vec3(0.0)
            for i in range(6):
                sl = sign[i] * lam[i]
                dx = dx + sl * jl[i]
                dra = dra + sl * ma[i]
                drb = drb + sl * mb[i]
            xa = xa - ima * dx
            qa = rotate_by(qa, dra)
            if b != NO_WORLD:
                xb2 = xb2 + imb * dx
                qb = rotate_by(qb, drb)
        if ima > 0.0:
            body_position[a] = xa
            body_rotation[a] = qa
        if imb > 0.0:
            body_position[b] = xb2
            body_rotation[b] = qb
