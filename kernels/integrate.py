"""Integration stage: velocities (gravity, user forces, gyroscopic term) and positions.

Linear motion is semi-implicit Euler. Angular motion keeps the world angular momentum
L = R I Rᵀ ω and solves for the ω that is consistent with the rotation at the *end* of the substep:
ω' = R' I⁻¹ R'ᵀ L with R' = exp(h ω') R (implicit Euler on the rotation group). For a torque-free
body L is then conserved to round-off (so |L| stays put and a spin near the intermediate axis flips,
the Dzhanibekov effect), and the kinetic energy can only fall: in the body frame the end momentum is
L' = exp(−hν) L with ν = I⁻¹ L', so ν · (L' − L) = 0 and E' − E = −½ (L' − L) · I⁻¹ (L' − L) ≤ 0.

The equation is solved by Newton's method in the body frame (solve_gyroscopic). A fixed-point
iteration, ω ← I'⁻¹ L, contracts only while h|ω| times the inertia's anisotropy is below ~1: beyond
that (~400 rad/s for a capsule, ~1000 rad/s for a 0.2 × 0.6 × 1.2 m box at 480 Hz substeps) it
diverged, and a capsule at 1500 rad/s reached 3.5e6 rad/s in two steps, then inf.
"""

import warp as wp

from .common import (
    block_begin,
    block_end,
    cap_speed,
    quat_integrate,
    quat_slerp,
    world_inv_inertia_mul,
)

GYRO_ITERATIONS = wp.constant(16)  # Newton steps at most (slow bodies take 0–1, fast ones 2–6)
GYRO_TOLERANCE = wp.constant(2.0e-6)  # |residual| / |L| per radian turned in the substep (float32)
GYRO_MAX_TURN = wp.constant(0.5)  # [rad] the most one Newton step may change the substep's turn h·ν
GYRO_MAX_STAGES = wp.constant(64)  # continuation stages at most (a turn of 32 rad a substep: 3e4 rad/s)
GYRO_STAGE_ITERATIONS = wp.constant(8)


@wp.func
def rotate_exact(q: wp.quat, v: wp.vec3):
    """q v q* with exactly |v|: a rotation even for a quaternion a rounding off unit length. Warp's
    quat_rotate scales by ~|q|², and float32 normalisation leaves |q|² above 1 on average: through the
    rotations of each substep a free spin's |L| grew 0.25 % in 10 s (dividing by |q|² alone still
    left a bias of 1e-4 in 10 s)."""
    sc = wp.max(wp.max(wp.abs(v[0]), wp.abs(v[1])), wp.abs(v[2]))
    if sc > 1.0e18:  # its squared length would overflow float32: turn the direction, scale back
        v = v / sc
    else:
        sc = 1.0
    u = wp.vec3(q[0], q[1], q[2])
    w = q[3]
    uu = wp.dot(u, u)
    r = (w * w - uu) * v + (2.0 * wp.dot(u, v)) * u + (2.0 * w) * wp.cross(u, v)
    lr = wp.length(r)
    if lr > 0.0:
        r = r * (wp.length(v) / lr)
    return r * sc


@wp.func
def rotate_exact_inv(q: wp.quat, v: wp.vec3):
    return rotate_exact(wp.quat(-q[0], -q[1], -q[2], q[3]), v)


@wp.func
def rotate_vector(psi: wp.vec3, v: wp.vec3):
    """v turned by the rotation vector psi (Rodrigues)."""
    th = wp.length(psi)
    a = 1.0 - th * th / 6.0
    b = 0.5 - th * th / 24.0
    if th > 1.0e-2:
        a = wp.sin(th) / th
        s = wp.sin(0.5 * th) / th
        b = 2.0 * s * s
    c = wp.cross(psi, v)
    return v + a * c + b * wp.cross(psi, c)


@wp.func
def right_jacobian(phi: wp.vec3):
    """J_r(φ) of SO(3): exp(φ + δ) ≈ exp(φ) exp(J_r(φ) δ)."""
    th = wp.length(phi)
    t2 = th * th
    c1 = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
    c2 = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    if th > 0.1:
        s = wp.sin(0.5 * th) / th
        c1 = 2.0 * s * s
        c2 = (th - wp.sin(th)) / (t2 * th)
    k = wp.skew(phi)
    return wp.identity(n=3, dtype=float) - c1 * k + c2 * (k * k)


@wp.func
def gyro_converged(rn: float, nu: wp.vec3, ln: float, h: float):
    return rn <= GYRO_TOLERANCE * (1.0 + h * wp.length(nu)) * ln


@wp.func
def gyro_newton(nu: wp.vec3, lb: wp.vec3, inertia: wp.vec3, h: float, iterations: int):
    """Newton's method on r(ν) = I ν − exp(−hν) L_b from ν: each step limited to GYRO_MAX_TURN
    and halved until the residual falls. Returns (ν, converged)."""
    ln = wp.length(lb)
    le = rotate_vector(-h * nu, lb)
    r = wp.cw_mul(inertia, nu) - le
    rn = wp.length(r)
    for _k in range(iterations):
        if gyro_converged(rn, nu, ln, h):
            return nu, True
        # dr/dν = I − h [L_e]× J_r(hν)
        d = wp.inverse(wp.diag(inertia) - h * (wp.skew(le) * right_jacobian(h * nu))) * r
        turn = h * wp.length(d)
        if turn > GYRO_MAX_TURN:
            d = d * (GYRO_MAX_TURN / turn)
        moved = bool(False)
        t = float(1.0)
        for _halving in range(4):
            if not moved:
                cand = nu - t * d
                le_c = rotate_vector(-h * cand, lb)
                r_c = wp.cw_mul(inertia, cand) - le_c
                if wp.length(r_c) < rn:
                    nu = cand
                    le = le_c
                    r = r_c
                    rn = wp.length(r_c)
                    moved = True
                t = 0.5 * t
        if not moved:
            return nu, gyro_converged(rn, nu, ln, h)  # stuck: no step lowers the residual
    return nu, gyro_converged(rn, nu, ln, h)


@wp.func
def solve_gyroscopic(lb: wp.vec3, inertia: wp.vec3, inv_inertia: wp.vec3, h: float):
    """The body-frame angular velocity ν at the end of the substep, I ν = exp(−hν) L_b, for the
    body-frame momentum L_b at its start.

    Newton from ν₀ = I⁻¹ L_b (0–2 steps for most bodies); where that fails (a spin about a generic
    axis at several radians a substep: at 480 Hz substeps a box at 1500 rad/s), continuation: the
    same equation for steps growing from 0 to h, a turn of at most GYRO_MAX_TURN more each, every
    one started from the last one's solution. Guarantees, whatever the spin: |I ν| = |L_b|, and a
    solution that is not converged (seen only beyond 10⁴ rad/s) never adds energy: it is kept
    only if ½ ν·Iν ≤ ½ L_b·I⁻¹L_b, else L_b stays as it is in the body frame (ν = ν₀; then the
    direction of world L moves)."""
    nu0 = wp.cw_mul(inv_inertia, lb)
    nu, converged = gyro_newton(nu0, lb, inertia, h, GYRO_ITERATIONS)
    if not converged:
        stages = wp.min(int(wp.ceil(h * wp.length(nu0) / GYRO_MAX_TURN)), GYRO_MAX_STAGES)
        nu = nu0
        for j in range(1, stages + 1):
            nu, converged = gyro_newton(nu, lb, inertia, h * float(j) / float(stages), GYRO_STAGE_ITERATIONS)
    # |L| exactly (the residual's share of it), then the energy bound
    ln = wp.length(lb)
    l_end = wp.length(wp.cw_mul(inertia, nu))
    if l_end > 0.0:
        nu = nu * (ln / l_end)
    if not converged and wp.dot(nu, wp.cw_mul(inertia, nu)) > wp.dot(lb, nu0):
        nu = nu0
    return nu


@wp.kernel
def integrate_velocities(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    dt: wp.array(dtype=float),
    substeps: int,
    gravity: wp.vec3,
    warm_start_delta: int,
    has_joints: int,
    # bodies:
    body_rotation: wp.array(dtype=wp.quat),
    body_inv_mass: wp.array(dtype=float),
    body_inertia: wp.array(dtype=wp.vec3),
    body_inv_inertia: wp.array(dtype=wp.vec3),
    body_force: wp.array(dtype=wp.vec3),
    body_torque: wp.array(dtype=wp.vec3),
    body_linear_damping: wp.array(dtype=float),
    body_angular_damping: wp.array(dtype=float),
    body_awake: wp.array(dtype=int),
    # out:
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    free_linear_velocity: wp.array(dtype=wp.vec3),
    free_angular_velocity: wp.array(dtype=wp.vec3),
    joint_delta_linear: wp.array(dtype=wp.vec3),
    joint_delta_angular: wp.array(dtype=wp.vec3),
    joint_warm_linear: wp.array(dtype=wp.vec3),
    joint_warm_angular: wp.array(dtype=wp.vec3),
):
    """Also warm-starts substeps after the first. What the contacts did to a body's velocity in the
    last substep (its velocity now, minus its free velocity then, minus what the joints did) is the
    effect of their final impulses through their rows, which are fixed for the step: adding it again
    equals a warm-start pass over every manifold, at a per-body cost. The joints' warm start (their
    impulses through their rows at the new poses, stored by their relax pass) comes the same way."""
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        inv_m = body_inv_mass[i]
        if inv_m == 0.0 or body_awake[i] == 0:
            continue
        contact_dv = wp.vec3(0.0)
        contact_dw = wp.vec3(0.0)
        if warm_start_delta != 0:
            contact_dv = body_linear_velocity[i] - free_linear_velocity[i]
            contact_dw = body_angular_velocity[i] - free_angular_velocity[i]
            if has_joints != 0:
                contact_dv -= joint_delta_linear[i]
                contact_dw -= joint_delta_angular[i]
        h = dt[0] / float(substeps)
        v = body_linear_velocity[i] + h * (gravity + inv_m * body_force[i])
        v = cap_speed(v)
        lin_damping = body_linear_damping[i]
        if lin_damping != 0.0:  # pow is most of this kernel's cost, and damping is mostly off
            v = v * wp.pow(1.0 - lin_damping, h)

        inertia = body_inertia[i]
        inv_inertia = body_inv_inertia[i]
        w = cap_speed(body_angular_velocity[i])  # contacts may have concentrated more than the range in one body
        wn = w
        i_max = wp.max(wp.max(inertia[0], inertia[1]), inertia[2])
        i_min = wp.min(wp.min(inertia[0], inertia[1]), inertia[2])
        if inertia[0] == inertia[1] and inertia[1] == inertia[2]:
            # spherical inertia: no gyroscopic torque, nothing to iterate, no rotation needed
            wn = cap_speed(w + (h * inv_inertia[0]) * body_torque[i])
        elif i_min < 1.0e-30 * i_max:
            # moments 1e30 apart (a needle 1e15 times longer than thick): their ratio is beyond
            # float32, so no gyroscopic term; the world angular velocity takes the torque alone
            wn = cap_speed(w + cap_speed(h * world_inv_inertia_mul(body_rotation[i], inv_inertia, body_torque[i])))
        else:
            # in the body frame at the substep start (ν there is also the end frame's: the body turns
            # about ν), so that world L is carried by one exact rotation each way. In units of the
            # largest moment (I ν = exp(−hν) L holds in any): L's length stays finite in float32
            # whatever the mass and size (|L| overflowed past 1.8e19 kg m²/s, e.g. 1e10 kg at 1e10 rad/s)
            q = body_rotation[i]
            s = i_max
            unit_inertia = inertia / s
            unit_inv_inertia = inv_inertia * s
            lb = cap_speed(wp.cw_mul(unit_inertia, rotate_exact_inv(q, w))
                           + cap_speed((h / s) * rotate_exact_inv(q, body_torque[i])))
            wn = cap_speed(rotate_exact(q, solve_gyroscopic(lb, unit_inertia, unit_inv_inertia, h)))
        ang_damping = body_angular_damping[i]
        if ang_damping != 0.0:
            wn = wn * wp.pow(1.0 - ang_damping, h)

        free_linear_velocity[i] = v
        free_angular_velocity[i] = wn
        # the joints' warm start (stored by their last relax) opens this substep's joint share
        jv = wp.vec3(0.0)
        jw = wp.vec3(0.0)
        if warm_start_delta != 0 and has_joints != 0:
            jv = joint_warm_linear[i]
            jw = joint_warm_angular[i]
        v = cap_speed(v + contact_dv + jv)
        wn = cap_speed(wn + contact_dw + jw)
        if has_joints != 0:  # without joints these stay zero
            joint_delta_linear[i] = jv
            joint_delta_angular[i] = jw
            joint_warm_linear[i] = wp.vec3(0.0)
            joint_warm_angular[i] = wp.vec3(0.0)
        body_linear_velocity[i] = v
        body_angular_velocity[i] = wn


@wp.kernel
def integrate_positions(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    dt: wp.array(dtype=float),
    substeps: int,
    # bodies:
    body_inv_mass: wp.array(dtype=float),
    body_linear_velocity: wp.array(dtype=wp.vec3),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    body_awake: wp.array(dtype=int),
    # out:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_delta_rotation: wp.array(dtype=wp.vec3),
):
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        if body_inv_mass[i] == 0.0 or body_awake[i] == 0:
            continue
        h = dt[0] / float(substeps)
        # the solve may have concentrated more than MAX_SPEED in one body (Gauss-Seidel moves
        # momentum between many contacts): capped again before the poses and the relax passes
        body_linear_velocity[i] = cap_speed(body_linear_velocity[i])
        w = cap_speed(body_angular_velocity[i])
        body_angular_velocity[i] = w
        body_position[i] = body_position[i] + h * body_linear_velocity[i]
        body_rotation[i] = quat_integrate(body_rotation[i], w, h)
        body_delta_rotation[i] = body_delta_rotation[i] + h * w


@wp.kernel
def store_previous_transforms(
    # in:
    stride: int,
    parity: wp.array(dtype=int),
    lists: wp.array2d(dtype=int),
    counts: wp.array(dtype=int),
    # bodies:
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    # out:
    body_prev_position: wp.array(dtype=wp.vec3),
    body_prev_rotation: wp.array(dtype=wp.quat),
    body_delta_rotation: wp.array(dtype=wp.vec3),
):
    """The step-start pose. Only bodies on the interpolation list can have moved since the last
    one (any other has prev = pose and no rotation since: it has not moved since it came to rest,
    was created or was teleported), and a body about to move is on it or at rest."""
    p = parity[0]
    n = counts[p]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = lists[p, k]
        body_prev_position[i] = body_position[i]
        body_prev_rotation[i] = body_rotation[i]
        body_delta_rotation[i] = wp.vec3(0.0)


@wp.kernel
def mark_moving_bodies(
    # in:
    stride: int,
    awake_count: wp.array(dtype=int),
    awake_list: wp.array(dtype=int),
    parity: wp.array(dtype=int),
    # out:
    pending: wp.array(dtype=int),
    lists: wp.array2d(dtype=int),
    counts: wp.array(dtype=int),
    body_delta_rotation: wp.array(dtype=wp.vec3),
):
    """A body that moves this step needs interpolating until a call finds it at rest. Its
    rotation since the step start starts at zero (also for an awake body so slow that its pose
    did not change in float32, which has left the list)."""
    p = parity[0]
    n = awake_count[0]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = awake_list[k]
        body_delta_rotation[i] = wp.vec3(0.0)
        if pending[i] == 0:
            pending[i] = 1
            lists[p, wp.atomic_add(counts, p, 1)] = i


@wp.kernel
def interpolate_transforms(
    # in:
    stride: int,
    alpha: wp.array(dtype=float),
    parity: wp.array(dtype=int),
    # bodies:
    body_prev_position: wp.array(dtype=wp.vec3),
    body_prev_rotation: wp.array(dtype=wp.quat),
    body_position: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    # out:
    pending: wp.array(dtype=int),
    lists: wp.array2d(dtype=int),
    counts: wp.array(dtype=int),
    body_interp_position: wp.array(dtype=wp.vec3),
    body_interp_rotation: wp.array(dtype=wp.quat),
):
    """Blends the pending bodies' last two poses. One that did not move in the last step lands on
    its pose and leaves the list; the others carry over to the other list (swapped by parity)."""
    p = parity[0]
    n = counts[p]
    for k in range(block_begin(wp.tid(), n, stride), block_end(wp.tid(), n, stride)):
        i = lists[p, k]
        x0 = body_prev_position[i]
        x1 = body_position[i]
        q0 = body_prev_rotation[i]
        q1 = body_rotation[i]
        if x0 == x1 and q0 == q1:
            body_interp_position[i] = x1
            body_interp_rotation[i] = q1
            pending[i] = 0
            continue
        t = alpha[0]
        body_interp_position[i] = wp.lerp(x0, x1, t)
        body_interp_rotation[i] = quat_slerp(q0, q1, t)
        lists[1 - p, wp.atomic_add(counts, 1 - p, 1)] = i


@wp.kernel
def flip_interpolation_lists(
    # out:
    parity: wp.array(dtype=int),
    counts: wp.array(dtype=int),
):
    p = parity[0]
    counts[p] = 0
    parity[0] = 1 - p

