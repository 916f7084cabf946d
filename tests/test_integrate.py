"""Stepping semantics (Bullet's stepSimulation) and integration (issue 2)."""

import time

import numpy as np
import pytest

import warpbody as wb
from reference import rotation_matrix, slerp, solid_inertia


def test_free_fall_matches_discrete_semi_implicit_euler():
    w = wb.World(gravity=(0.0, -9.81, 0.0))
    b = w.create_body(wb.Sphere(0.5), mass=1.0, position=(0.0, 100.0, 0.0), linear_velocity=(1, 2, 0))
    steps, h = 120, 1.0 / 60.0 / w.solver_substeps
    for _ in range(120):
        w.step(1 / 60)
    n = steps * w.solver_substeps
    g = -9.81
    y = 100.0 + 2.0 * n * h + g * h * h * n * (n + 1) / 2  # Σ v_k h with v_k = v0 + k g h
    np.testing.assert_allclose(b.position, [n * h * 1.0, y, 0.0], rtol=1e-5)
    np.testing.assert_allclose(b.linear_velocity, [1.0, 2.0 + g * n * h, 0.0], rtol=1e-5)
    # and within O(h) of the continuous parabola
    t = 2.0
    assert abs(b.position[1] - (100 + 2 * t + 0.5 * g * t * t)) < abs(g) * t * h


def test_accumulator_clamps_and_drops_time(world):
    world.create_body(wb.Sphere(0.5), mass=1.0, position=(0, 0, 0))
    assert world.step(0.05, max_substeps=2, fixed_dt=1 / 60) == 2  # 3 due, 2 allowed
    assert world.local_time == pytest.approx(0.05 - 3 / 60, abs=1e-12)  # the third step is dropped
    assert world.time == pytest.approx(2 / 60)
    assert world.step(1 / 120, max_substeps=1) == 0
    assert world.step(1 / 120, max_substeps=1) == 1
    assert world.step(1 / 180, 1) + world.step(1 / 180, 1) + world.step(1 / 180, 1) == 1
    assert world.step(0.0) == 0


def test_variable_step(world):
    b = world.create_body(wb.Sphere(0.5), mass=1.0, linear_velocity=(0, 0, 0))
    assert world.step(0.1, max_substeps=0) == 1
    assert world.time == pytest.approx(0.1)
    np.testing.assert_allclose(b.linear_velocity[1], -0.981, rtol=1e-5)
    np.testing.assert_allclose(b.interpolated_position, b.position)


def test_interpolation_between_fixed_steps():
    w = wb.World(gravity=(0, 0, 0))
    b = w.create_body(wb.Box((0.1, 0.1, 0.1)), mass=1.0, linear_velocity=(6.0, 0, 0),
                      angular_velocity=(0, 3.0, 0))
    # Bullet's latency interpolation: the render pose runs one fixed step behind, blended forward by
    # the leftover time; after a whole step with no leftover it is the previous pose
    w.step(1 / 60)
    np.testing.assert_allclose(b.interpolated_position, (0, 0, 0), atol=1e-6)
    w.step(1 / 240)  # no step: a quarter of the way from the previous pose to the current one
    assert w.local_time == pytest.approx(1 / 240)
    x_prev, x_cur = 0.0, 6.0 / 60
    assert b.interpolated_position[0] == pytest.approx(x_prev + 0.25 * (x_cur - x_prev), rel=1e-5)
    ang = 2 * np.arctan2(b.interpolated_rotation[1], b.interpolated_rotation[3])
    assert ang == pytest.approx(0.25 * 3.0 / 60, rel=1e-4)
    w.step(3 / 240)  # one more step, zero leftover: the pose at the start of that step
    np.testing.assert_allclose(b.interpolated_position, (x_cur, 0, 0), atol=1e-6)
    assert b.position[0] == pytest.approx(2 * x_cur, rel=1e-5)
    # a teleport resets the interpolation
    b.position = (10, 0, 0)
    np.testing.assert_allclose(b.interpolated_position, (10, 0, 0))


def test_bad_step_arguments(world):
    for args in [(-1.0,), (np.nan,), (1 / 60, -1), (1 / 60, 1.5), (1 / 60, 1, 0.0), (1 / 60, 1, -1),
                 (1 / 60, np.inf), (1 / 60, np.nan), (1 / 60, "2"), (1 / 60, True)]:
        with pytest.raises(wb.InvalidArgumentError):
            world.step(*args)
    assert world.time == 0 and world.local_time == 0


def _contact_scene(use_graph):
    """Resting, sliding, spinning and bouncing contacts, with sleeping on."""
    w = wb.World(use_graph=use_graph)
    wb.scenes.ground(w)
    tower = wb.scenes.tower(w, 3, origin=(3.0, 0.0, 0.0), with_ground=False)
    w.create_body(wb.Sphere(0.25), mass=1.0, position=(-2.0, 3.0, 0.0), restitution=0.5)
    slider = w.create_body(wb.Box((0.3, 0.2, 0.4)), mass=2.0, position=(0.0, 0.21, 2.0),
                           linear_velocity=(2.0, 0.0, 1.0), angular_velocity=(0.0, 1.5, 0.0))
    return w, tower, slider


def _world_state(w):
    c = w.contacts()
    return [w.get_positions(), w.get_rotations(), w.get_linear_velocities(), w.get_angular_velocities(),
            w.get_interpolated_positions(), w.get_activation_states(), c.body_a, c.body_b, c.position,
            c.normal, c.separation, c.normal_impulse]


def test_step_replays_captured_graph():
    """The captured graph replays exactly what the plain launches do: bit for bit, with contacts,
    restitution, friction, sleeping and waking, a user force, a changed setting (re-capture) and
    steps of varying length."""
    histories = []
    for use_graph in (True, False):
        w, tower, slider = _contact_scene(use_graph)
        assert w.uses_graph == use_graph
        hist = []
        for k in range(240):
            if k == 60:
                w.apply_forces([slider], [[0.0, 0.0, 30.0]])
            if k == 100:
                w.solver_iterations = 2
            if k == 150:
                tower.dynamic[2].linear_velocity = (0.5, 0.0, 0.0)  # wakes the sleeping tower
            w.step([1 / 60, 1 / 30, 1 / 120][k % 3], max_substeps=2)
            hist.append(_world_state(w))
        assert (w.pipeline.graph is not None) == use_graph
        histories.append(hist)
        assert len(w.contacts()) >= 10 and w.awake_count == 3  # the woken tower is still moving
    for k, (graph, plain) in enumerate(zip(*histories)):
        for a, b in zip(graph, plain):
            np.testing.assert_array_equal(a, b, err_msg=f"call {k}")


def _spin(w, inertia_axis_speed, perturb):
    # a box with three distinct principal moments, spinning about its intermediate axis (y)
    b = w.create_body(wb.Box((0.1, 0.3, 0.6)), mass=1.0)
    b.angular_velocity = (perturb, inertia_axis_speed, perturb)
    return b


def test_dzhanibekov_flip_conserves_angular_momentum():
    w = wb.World(gravity=(0, 0, 0))
    b = _spin(w, 5.0, 0.01)
    I = solid_inertia(wb.Box((0.1, 0.3, 0.6)), 1.0)  # closed form, not the engine's

    def L_world():
        q = b.rotation
        R = rotation_matrix(q)
        return R @ (I * (R.T @ b.angular_velocity))

    L0 = L_world()
    ys = []
    for _ in range(600):  # 10 s
        w.step(1 / 60)
        R = rotation_matrix(b.rotation)
        ys.append(R[1, 1])  # body y axis · world y
        assert abs(np.linalg.norm(L_world()) - np.linalg.norm(L0)) < 0.01 * np.linalg.norm(L0)
    ys = np.array(ys)
    assert ys.min() < -0.9 and ys.max() > 0.9  # the body y axis turned over, and back
    np.testing.assert_allclose(L_world(), L0, atol=0.01 * np.linalg.norm(L0))
    # spin about the major axis is stable: no flip
    w2 = wb.World(gravity=(0, 0, 0))
    c = w2.create_body(wb.Box((0.1, 0.3, 0.6)), mass=1.0)
    c.angular_velocity = (5.0, 0.01, 0.01)  # x has the largest moment (hy² + hz²)
    for _ in range(600):
        w2.step(1 / 60)
        assert rotation_matrix(c.rotation)[0, 0] > 0.95


def test_solver_settings_take_effect_after_capture():
    w = wb.World()
    wb.scenes.tower(w, 3)
    w.step(1 / 60)
    g = w.pipeline.graph
    w.solver_iterations = 2
    w.step(1 / 60)
    assert w.pipeline.graph is not g and w.solver_iterations == 2  # re-captured with the new setting
    with pytest.raises(wb.InvalidArgumentError):
        w.solver_iterations = 0


def test_interpolated_poses_of_every_body_after_sleep_wake_and_partial_steps():
    """Only bodies that moved are re-blended each call; every body's interpolated pose still equals
    the blend of its last two poses, after islands fall asleep, wake, and calls that take no step."""
    w = wb.World()
    tower = wb.scenes.tower(w, 3)
    w.create_body(wb.Sphere(0.3), mass=1.0, position=(4.0, 3.0, 0.0), angular_velocity=(0, 0.5, 0))
    st = w.bodies_storage
    fixed = 1 / 60
    for call in range(420):
        if call == 300:
            tower.dynamic[2].linear_velocity = (0.3, 0.0, 0.0)  # the sleeping tower wakes
        w.step([0.7, 1.3, 0.2, 2.1][call % 4] * fixed, max_substeps=3, fixed_dt=fixed)
        alpha = w.local_time / fixed
        prev_x, x = st.prev_position.numpy(), st.position.numpy()
        prev_q, q = st.prev_rotation.numpy(), st.rotation.numpy()
        ix, iq = st.interp_position.numpy(), st.interp_rotation.numpy()
        for i in st.live_indices():
            want_x = prev_x[i] + alpha * (x[i] - prev_x[i])
            want_q = q[i] if np.array_equal(prev_q[i], q[i]) else slerp(prev_q[i], q[i], alpha)
            np.testing.assert_allclose(ix[i], want_x, atol=1e-5)
            np.testing.assert_allclose(iq[i], want_q, atol=1e-5)
        pending = int(w.interpolation.counts.numpy()[int(w.interpolation.parity.numpy()[0])])
        if call == 290:
            assert w.awake_count == 0 and pending == 0  # everything asleep: nothing is blended any more
        if call == 301:
            assert w.awake_count == 3 and pending == 3  # the woken tower is


def test_profile_step_times_the_stages_of_one_step():
    w = wb.World()
    t = wb.scenes.tower(w, 3)
    twin = wb.World()
    u = wb.scenes.tower(twin, 3)
    w.step(1 / 60)
    twin.step(1 / 60)
    w.apply_forces([t.dynamic[0]], [[0.0, 50.0, 0.0]])
    twin.apply_forces([u.dynamic[0]], [[0.0, 50.0, 0.0]])
    t0 = time.perf_counter()
    times = w.profile_step(1 / 60)
    wall = time.perf_counter() - t0
    assert set(times) == {"broadphase", "narrowphase", "islands", "prepare_contacts", "coloring", "integrate",
                          "solver", "other"}
    assert all(v > 0.0 for v in times.values())  # every stage ran (measured 0.1-2 ms each)
    # the stages plus "other" are the step the call timed, inside the call's own wall time
    # (measured 97-99 % of it; the rest is host bookkeeping before and after the step)
    assert 0.25 * wall < sum(times.values())
    # it is a real step: the same state as step() gives
    twin.step(1 / 60)
    np.testing.assert_array_equal(w.get_positions(), twin.get_positions())
    np.testing.assert_array_equal(w.get_linear_velocities(), twin.get_linear_velocities())
    assert w.step_count == 2 and w.time == pytest.approx(2 / 60)
    # user forces last one step, as with step()
    np.testing.assert_array_equal(w.bodies_storage.force.numpy()[t.dynamic[0].index], 0.0)
    assert not w.pipeline.forces_applied
    # a stage sums its every visit (8 substeps): "other", the Python between the stages, is then a
    # small share (measured 7 %; counting only the last substep's visits leaves it ~60 %). The
    # least disturbed of 3 calls, as another process may take the CPU mid-step
    other = min(r["other"] / sum(r.values()) for r in (w.profile_step(1 / 60) for _ in range(3)))
    assert other < 0.3


# ------------------------------------------------------------------------------------------------
# damping (Bullet: v *= (1 - d)^dt, applied per substep as (1 - d)^h) and the substep count


def test_linear_damping_decays_velocity_as_one_minus_d_to_the_time():
    w = wb.World(gravity=(0, 0, 0))
    v0 = np.array([3.0, -1.0, 2.0])
    b = w.create_body(wb.Sphere(0.5), mass=1.0, linear_velocity=v0, angular_velocity=(0.0, 2.0, 0.0))
    b.linear_damping = 0.3
    for _ in range(90):
        w.step(1 / 60)
    np.testing.assert_allclose(b.linear_velocity, v0 * 0.7 ** 1.5, rtol=2e-5)  # measured 3e-6
    np.testing.assert_allclose(b.angular_velocity, (0.0, 2.0, 0.0), rtol=1e-6)  # linear only
    # the distance is the sum over substeps h of v0 c^k h, c = 0.7^h
    h = (1 / 60) / w.solver_substeps
    c = 0.7 ** h
    n = 90 * w.solver_substeps
    np.testing.assert_allclose(b.position, v0 * h * c * (1 - c ** n) / (1 - c), rtol=2e-5)


@pytest.mark.parametrize("shape", [wb.Sphere(0.5), wb.Box((0.1, 0.3, 0.6))], ids=["sphere", "box"])
def test_angular_damping_decays_spin_as_one_minus_d_to_the_time(shape):
    # the box spins about its major axis (x), which is stable: only the damping changes |w|
    w = wb.World(gravity=(0, 0, 0))
    b = w.create_body(shape, mass=1.0, angular_velocity=(4.0, 0.0, 0.0), linear_velocity=(1.0, 0.0, 0.0))
    b.angular_damping = 0.6
    for _ in range(90):
        w.step(1 / 60)
    np.testing.assert_allclose(b.angular_velocity, (4.0 * 0.4 ** 1.5, 0.0, 0.0), rtol=1e-3, atol=1e-6)
    # measured: sphere 3e-6, box 4e-4 (its float32 rotations each substep)
    np.testing.assert_allclose(b.linear_velocity, (1.0, 0.0, 0.0), rtol=1e-6)  # angular only


def test_damping_acts_on_the_velocity_after_gravity():
    # per substep v <- (v + g h) c: after n substeps v = g h c (1 - c^n) / (1 - c), c = (1 - d)^h
    w = wb.World(gravity=(0.0, -9.81, 0.0))
    b = w.create_body(wb.Sphere(0.5), mass=1.0)
    b.linear_damping = 0.5
    for _ in range(60):
        w.step(1 / 60)
    h = (1 / 60) / w.solver_substeps
    c, n = 0.5 ** h, 60 * w.solver_substeps
    assert b.linear_velocity[1] == pytest.approx(-9.81 * h * c * (1 - c ** n) / (1 - c), rel=2e-5)
    # (undamped: -9.81 m/s; measured -7.0713 against -7.0713)


@pytest.mark.parametrize("substeps", [1, 3, 16])
def test_free_fall_at_other_substep_counts(substeps):
    """World(solver_substeps=n) integrates with h = dt / n: the discrete sum of semi-implicit
    Euler at that h (at 2 s, 8 and 16 substeps differ by 1 cm, 1 and 8 by 17 cm)."""
    w = wb.World(gravity=(0.0, -9.81, 0.0), solver_substeps=substeps)
    assert w.solver_substeps == substeps
    b = w.create_body(wb.Sphere(0.5), mass=1.0, position=(0.0, 100.0, 0.0))
    for _ in range(120):
        w.step(1 / 60)
    n, h = 120 * substeps, 1.0 / 60.0 / substeps  # the requested count, not the world's report
    # float32 at 80 m: measured within 5.4e-5 m
    assert b.position[1] == pytest.approx(100.0 - 9.81 * h * h * n * (n + 1) / 2, abs=2e-4)
    assert b.linear_velocity[1] == pytest.approx(-9.81 * n * h, rel=1e-5)


# ------------------------------------------------------------------------------------------------
# fast spins (issue 17, item 4): the gyroscopic update is stable at any rate


SPIN_SHAPES = {"capsule": wb.Capsule(0.1, 0.3), "box": wb.Box((0.1, 0.3, 0.6))}  # the box: 0.2 × 0.6 × 1.2 m
SPIN_RATES = (10.0, 100.0, 400.0, 1000.0, 1500.0, 1.0e4)  # rad/s
# near each principal axis (a real spin is never exactly about one) and a generic axis
SPIN_AXES = ((1.0, 1e-3, 2e-3), (2e-3, 1.0, 1e-3), (1e-3, 2e-3, 1.0), (1.0, 2.0, 3.0))


def _spin_state(shape, q, w):
    """World angular momentum and kinetic energy per body, in float64 from the closed-form inertia."""
    inertia = solid_inertia(shape, 1.0)
    L, E = [], []
    for qi, wi in zip(q, w):
        R = rotation_matrix(qi)
        wl = R.T @ wi
        L.append(R @ (inertia * wl))
        E.append(0.5 * wl @ (inertia * wl))
    return np.array(L), np.array(E)


@pytest.mark.parametrize("name", sorted(SPIN_SHAPES))
def test_free_spin_at_any_rate_keeps_angular_momentum_and_never_gains_energy(name):
    """A free body spun at 10 to 10⁴ rad/s about several axes: |L| stays within 0.2 % for 10 s (the
    README's bound; measured 1.2e-4 at worst), the kinetic energy never grows by more than float32
    round-off in a step (measured 2e-6) and never by 0.1 % in all (measured +2.4e-4 at worst; the
    implicit update only takes energy out, much of it where the spin is off a principal axis), and up
    to 1500 rad/s (π rad a substep) world L keeps its direction too (measured 2e-4). The old
    fixed-point iteration for the end-of-substep ω diverged once h|ω| got large (a capsule at
    1500 rad/s went to 3.5e6 rad/s in two steps, then inf), and float32 rotations grew even a slow
    principal spin's |L| by 0.25 % (its energy by 0.5 %) in 10 s."""
    shape = SPIN_SHAPES[name]
    w = wb.World(gravity=(0, 0, 0), sleeping=False)
    cases = [(rate, axis) for rate in SPIN_RATES for axis in SPIN_AXES]
    spins = np.array([rate * np.asarray(axis) / np.linalg.norm(axis) for rate, axis in cases])
    bodies = w.create_bodies(shape, masses=1.0, positions=[(10.0 * k, 0.0, 0.0) for k in range(len(cases))],
                             angular_velocities=spins)
    L0, E0 = _spin_state(shape, w.get_rotations(bodies), w.get_angular_velocities(bodies))
    E_prev = E0
    worst_L = np.zeros(len(cases))
    worst_dir = np.zeros(len(cases))
    E_max = E0.copy()
    for step in range(600):
        w.step(1 / 60)
        q, om = w.get_rotations(bodies), w.get_angular_velocities(bodies)
        assert np.all(np.isfinite(om)), f"step {step}: {[cases[k] for k in np.where(~np.isfinite(om).all(1))[0]]}"
        L, E = _spin_state(shape, q, om)
        grew = E > E_prev * (1.0 + 1e-5)
        assert not grew.any(), f"step {step}: energy grew for {[cases[k] for k in np.where(grew)[0]]}"
        E_prev = E
        E_max = np.maximum(E_max, E)
        worst_L = np.maximum(worst_L, np.abs(np.linalg.norm(L, axis=1) / np.linalg.norm(L0, axis=1) - 1.0))
        worst_dir = np.maximum(worst_dir, np.linalg.norm(L - L0, axis=1) / np.linalg.norm(L0, axis=1))
    bad = worst_L > 2e-3
    assert not bad.any(), [(cases[k], worst_L[k]) for k in np.where(bad)[0]]
    bad = E_max > E0 * (1.0 + 1e-3)
    assert not bad.any(), [(cases[k], E_max[k] / E0[k] - 1) for k in np.where(bad)[0]]
    resolved = np.array([rate <= 1500.0 for rate, _ in cases])
    bad = resolved & (worst_dir > 2e-3)
    assert not bad.any(), [(cases[k], worst_dir[k]) for k in np.where(bad)[0]]


# ---- found by the fuzz (tests/fuzz.py) ---------------------------------------------------------
@pytest.mark.parametrize("mass,spin", [(1e30, 1e9), (1e10, 1e18), (1e20, 1e18), (1e-30, 1e18)])
def test_heavy_fast_spinning_bodies_stay_finite_and_keep_their_momentum(mass, spin):
    """The gyroscopic solve worked with L = I ω, whose float32 length overflows past 1.8e19 (1e10 kg
    at 1e10 rad/s): NaN. It works in units of the largest moment now, where L's length is ω's."""
    w = wb.World(gravity=(0.0, 0.0, 0.0))
    b = w.create_body(wb.Box((1.0, 0.5, 0.7)), mass=mass, position=(0.0, 5.0, 0.0),
                      angular_velocity=(spin, 0.3 * spin, 0.0))
    q0, w0 = b.rotation, b.angular_velocity
    l0 = np.linalg.norm(np.asarray(b.inertia) * (rotation_matrix(q0).T @ w0))
    for _ in range(3):
        w.step(1 / 60)
    assert np.all(np.isfinite(b.angular_velocity)) and np.all(np.isfinite(b.rotation))
    l1 = np.linalg.norm(np.asarray(b.inertia) * (rotation_matrix(b.rotation).T @ b.angular_velocity))
    assert l1 == pytest.approx(l0, rel=1e-4)


def test_forces_gravity_and_needles_past_the_speed_range_are_capped_not_nan():
    """A float32 force on a 1e-30 kg body (acceleration 1e68: inf), gravity of 1e30 m/s², and a rod
    whose moments lie 1e54 apart all made the integration non-finite. Velocities are capped at
    MAX_SPEED (per component, the documented range) and a needle takes no gyroscopic term."""
    w = wb.World(gravity=(0.0, 0.0, 0.0))
    light = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1e-30, position=(0.0, 5.0, 0.0))
    needle = w.create_body(wb.Capsule(1e-6, 1e18), mass=3.5, position=(0.0, 5.0, 1e19 / 10))
    spinner = w.create_body(wb.Box((0.5, 0.2, 0.3)), mass=1e-30, position=(5.0, 5.0, 0.0))
    w.apply_forces(light, [(3e38, 0.0, 0.0)])
    w.apply_torques(spinner, [(0.0, 3e38, 1e3)])
    w.step(1 / 60)
    assert light.linear_velocity[0] == pytest.approx(1e18, rel=1e-6)
    w.gravity = (0.0, -1e30, 0.0)
    w.step(1 / 60)
    for b in (light, needle, spinner):
        assert np.all(np.isfinite(b.linear_velocity)) and np.all(np.isfinite(b.angular_velocity))
        assert np.max(np.abs(b.linear_velocity)) <= 1.0000001e18
        assert np.max(np.abs(b.angular_velocity)) <= 1.0000001e18
