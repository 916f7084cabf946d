"""Stepping semantics (Bullet's stepSimulation) and integration (issue 2)."""

import numpy as np
import pytest

import warpbody as wb
from reference import rotation_matrix, slerp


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


def test_step_replays_captured_graph():
    w = wb.World()
    assert w.uses_graph
    b = w.create_body(wb.Sphere(0.5), mass=1.0)
    w.step(1 / 60)
    ref = wb.World(use_graph=False)
    c = ref.create_body(wb.Sphere(0.5), mass=1.0)
    ref.step(1 / 60)
    np.testing.assert_allclose(b.position, c.position)
    assert w._graph is not None


def _spin(w, inertia_axis_speed, perturb):
    # a box with three distinct principal moments, spinning about its intermediate axis (y)
    b = w.create_body(wb.Box((0.1, 0.3, 0.6)), mass=1.0)
    b.angular_velocity = (perturb, inertia_axis_speed, perturb)
    return b


def test_dzhanibekov_flip_conserves_angular_momentum():
    w = wb.World(gravity=(0, 0, 0))
    b = _spin(w, 5.0, 0.01)
    I = b.inertia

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
    g = w._graph
    w.solver_iterations = 2
    w.step(1 / 60)
    assert w._graph is not g and w.solver_iterations == 2  # re-captured with the new setting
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
    w.step(1 / 60)
    w.apply_forces([t.dynamic[0]], [[0.0, 50.0, 0.0]])
    times = w.profile_step(1 / 60)
    assert {"broadphase", "narrowphase", "solver", "integrate", "islands"} <= set(times)
    assert all(v >= 0.0 for v in times.values()) and times["solver"] > 0.0
    assert w.step_count == 2 and w.time == pytest.approx(2 / 60)
    # user forces last one step, as with step()
    np.testing.assert_array_equal(w.bodies_storage.force.numpy()[t.dynamic[0].index], 0.0)
    assert not w._forces_applied
