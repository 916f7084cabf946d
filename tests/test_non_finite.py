"""A step that leaves a pose or velocity non-finite is found on the device, rolled back, and
either raises wb.SimulationError naming the bodies or takes them out of the simulation
(World.on_non_finite).

Valid input does not get there (the fuzz and the soak check that; velocities are capped at the
documented range), so these tests plant a fault the way an engine bug would: a NaN written
straight into a body's force buffer, past validation. The force is not part of the rollback (a
step never writes it), so the same step fails again until the fault is removed."""

import warnings

import numpy as np
import pytest

import warpbody as wb
from warpbody import bodies as body_module

NAN_FORCE = [[np.nan, 0.0, 0.0]]


def _plant_nan_force(world, body):
    world.bodies_storage.write("force", [body.index], np.asarray(NAN_FORCE))


def _clear_force(world, body):
    world.bodies_storage.write("force", [body.index], np.zeros((1, 3)))


def _scene(**kwargs):
    w = wb.World(**kwargs)
    ground = w.create_body(wb.Box((10.0, 1.0, 10.0)), mass=0.0)
    ball = w.create_body(wb.Sphere(0.5), mass=1.0, position=(0.0, 1.6, 0.0))
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(3.0, 3.0, 0.0))
    return w, ground, ball, box


def _body_buffers(world):
    """The bodies' part of a snapshot: every body buffer, copied."""
    return {k: v for k, v in world.save_state().buffers.items() if k.startswith("bodies/")}


@pytest.mark.parametrize("use_graph", [True, False])
def test_a_step_that_goes_non_finite_raises_naming_the_body_and_leaves_the_world_as_before(use_graph):
    w, _, ball, box = _scene(use_graph=use_graph)
    for _ in range(10):
        w.step(1 / 60)
    _plant_nan_force(w, ball)
    before, buffers = w.state_hash(), _body_buffers(w)
    time, count, local = w.time, w.step_count, w.local_time
    with pytest.raises(wb.SimulationError) as info:
        w.step(1 / 60)
    err = info.value
    assert isinstance(err, wb.WarpbodyError)
    assert list(err.bodies) == [ball] and err.step == count + 1
    assert "slot 1" in str(err) and f"step {count + 1}" in str(err)
    assert w.state_hash() == before
    after = _body_buffers(w)
    for name, value in buffers.items():  # bit for bit, but the flag the rollback re-derives
        if name != "bodies/awake_changed":
            np.testing.assert_array_equal(after[name], value, err_msg=name)
    assert (w.time, w.step_count, w.local_time) == (time, count, local)
    # the fault is still there, so the same step fails the same way; without it, the world goes on
    with pytest.raises(wb.SimulationError):
        w.step(1 / 60)
    assert w.state_hash() == before
    _clear_force(w, ball)
    for _ in range(60):
        w.step(1 / 60)
    assert w.step_count == count + 60
    assert w.get_positions(box)[0, 1] == pytest.approx(1.5, abs=0.02)  # landed on the ground's top y = 1


def test_a_failure_inside_a_batch_keeps_the_steps_before_it_bit_for_bit():
    """A box at rest asleep carries the fault, harmless while it sleeps; a box dropped on it wakes
    it in the middle of one step() call of 120 steps. The steps before that one count, the woken
    box is back asleep, and the world equals a run of just those steps from the same start."""
    w, _, ball, box = _scene()
    w.destroy_body(ball)
    for _ in range(200):
        w.step(1 / 60)
    assert w.get_activation_states(box)[0] == wb.ISLAND_SLEEPING
    _plant_nan_force(w, box)
    falling = w.create_body(wb.Sphere(0.3), mass=1.0, position=(3.0, 6.0, 0.0))
    snap = w.save_state()
    count = w.step_count
    with pytest.raises(wb.SimulationError) as info:
        w.step(2.0, max_substeps=120)
    ran = w.step_count - count
    assert 20 < ran < 120 and info.value.step == w.step_count + 1
    assert box in list(info.value.bodies)
    assert w.get_activation_states(box)[0] == wb.ISLAND_SLEEPING
    failed, failed_buffers = w.state_hash(), _body_buffers(w)
    w.restore_state(snap)
    w.step(ran / 60, max_substeps=ran)
    assert w.step_count == count + ran and w.state_hash() == failed
    replay = _body_buffers(w)
    for name in body_module.STEP_FIELDS:
        np.testing.assert_array_equal(failed_buffers[f"bodies/{name}"], replay[f"bodies/{name}"], err_msg=name)
    assert falling.is_valid


def test_disable_simulation_takes_the_bodies_out_and_the_others_go_on():
    w, _, ball, box = _scene(on_non_finite="disable_simulation")
    for _ in range(3):
        w.step(1 / 60)
    rest = w.get_positions(ball).copy()
    _plant_nan_force(w, ball)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert w.step(1 / 60) == 1
    messages = [str(c.message) for c in caught if issubclass(c.category, wb.WarpbodyWarning)]
    assert len(messages) == 1 and "DISABLE_SIMULATION" in messages[0] and "slot 1" in messages[0]
    assert w.get_activation_states(ball)[0] == wb.DISABLE_SIMULATION
    assert w.step_count == 4
    np.testing.assert_array_equal(w.get_positions(ball), rest)
    for _ in range(90):
        w.step(1 / 60)
    assert np.isfinite(w.get_positions()).all()
    np.testing.assert_array_equal(w.get_positions(ball), rest)
    assert w.get_positions(box)[0, 1] == pytest.approx(1.5, abs=0.02)


def test_the_option_is_checked():
    with pytest.raises(wb.InvalidArgumentError, match="on_non_finite"):
        wb.World(on_non_finite="ignore")
    w = wb.World()
    assert w.on_non_finite == "raise"
    for bad in ("", None, 1, ["raise"], np.array(["raise"])):
        with pytest.raises(wb.InvalidArgumentError, match="on_non_finite"):
            w.on_non_finite = bad
    assert w.on_non_finite == "raise"
    w.on_non_finite = "disable_simulation"
    assert w.on_non_finite == "disable_simulation"


def test_the_rollback_backs_up_every_field_a_step_writes():
    """Every body field the rollback leaves out (STEP_CONSTANT_FIELDS) stays bit-identical through
    steps that move, collide, sleep and wake bodies on joints; force and torque stay as the host
    wrote them inside the step (the host clears them after the step() call), the interpolated pose
    is written by interpolation, after the steps."""
    w = wb.World()
    wb.scenes.ground(w)
    tower = wb.scenes.tower(w, n=6, with_ground=False).dynamic
    hanging = w.create_body(wb.Box((0.2, 0.2, 0.2)), mass=1.0, position=(4.0, 3.0, 0.0))
    anchor = w.create_body(wb.Sphere(0.1), mass=0.0, position=(4.0, 4.0, 0.0))
    w.add_constraint(wb.PointToPointConstraint(hanging, pivot_a=(0.0, 1.0, 0.0), body_b=anchor,
                                               pivot_b=(0.0, 0.0, 0.0)))
    w.set_linear_velocities(hanging, [[1.0, 0.0, 0.0]])
    storage = w.bodies_storage
    checked = [n for n in body_module.STEP_CONSTANT_FIELDS if n not in ("interp_position", "interp_rotation")]
    awake = []
    for k in range(400):
        if k in (0, 300):
            w.apply_torques(tower[5], [[0.0, 0.0, 0.01]])
        before = {n: storage.arrays[n].numpy().copy() for n in checked}
        w.pipeline.run_fixed_steps(1, 1 / 60, on_non_finite=lambda slots: None)
        for n in checked:
            if n in ("force", "torque"):
                continue  # cleared by the host after the step (run_fixed_steps' bookkeeping)
            np.testing.assert_array_equal(storage.arrays[n].numpy(), before[n], err_msg=n)
        awake.append(w.awake_count)
    # on the way the tower fell asleep (the pendulum swings on) and woke again
    assert max(awake[:100]) == 7 and min(awake[100:300]) <= 1 and awake[300] == 7


def test_profile_step_rolls_back_and_raises_too():
    """profile_step runs the same stages uncaptured: a failed step is rolled back and reported the
    same way (it used to retry forever, a RecursionError)."""
    w, _, ball, _ = _scene()
    w.step(1 / 60)
    _plant_nan_force(w, ball)
    before = w.state_hash()
    with pytest.raises(wb.SimulationError) as info:
        w.profile_step(1 / 60)
    assert list(info.value.bodies) == [ball] and w.state_hash() == before
    _clear_force(w, ball)
    assert "solver" in w.profile_step(1 / 60) and w.step_count == 2
