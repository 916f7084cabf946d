"""One consistent API (issue 15): bodies first in every batch call, messages that speak of what was
passed, falsy missed rays, read-only getter copies, Transform maths, and docstrings everywhere."""

import enum
import inspect

import numpy as np
import pytest

import warpbody as wb

ACCEPTED = "a Body, a BodyArray, a list of Body, or None for all"


@pytest.fixture
def scene():
    w = wb.World()
    ground = w.create_body(wb.Box((10, 0.5, 10)), mass=0.0, position=(0, -0.5, 0))
    boxes = w.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0,
                            positions=[(0, 2, 0), (3, 2, 0), (6, 2, 0)])
    w.set_linear_velocities(boxes, [(1, 0, 0), (0, 1, 0), (0, 0, 1)])
    return w, ground, boxes


def _state(w):
    """Everything a batch call could change, copied."""
    return (np.array(w.positions), np.array(w.rotations), np.array(w.linear_velocities),
            np.array(w.angular_velocities), np.array(w.get_activation_states()),
            [b.sleeping_thresholds for b in w.bodies])


def _same(a, b):
    for x, y in zip(a, b):
        if isinstance(x, list):
            assert x == y
        else:
            np.testing.assert_array_equal(x, y)


# ---- 1. bodies first -----------------------------------------------------------------------
N3 = np.full((3, 3), 0.25)
Q3 = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
SWAPPED = [  # (name, call with the value first, the signature the message quotes)
    ("set_positions", lambda w, b: w.set_positions(N3, b), "set_positions(bodies, values)"),
    ("set_rotations", lambda w, b: w.set_rotations(Q3, b), "set_rotations(bodies, values)"),
    ("set_linear_velocities", lambda w, b: w.set_linear_velocities(N3, b),
     "set_linear_velocities(bodies, values)"),
    ("set_angular_velocities", lambda w, b: w.set_angular_velocities(N3, b),
     "set_angular_velocities(bodies, values)"),
    ("apply_impulses", lambda w, b: w.apply_impulses(N3, b), "apply_impulses(bodies, impulses, points=None)"),
    ("apply_forces", lambda w, b: w.apply_forces(N3, b), "apply_forces(bodies, forces, points=None)"),
    ("apply_torques", lambda w, b: w.apply_torques(N3, b), "apply_torques(bodies, torques)"),
    ("set_activation_states", lambda w, b: w.set_activation_states(wb.DISABLE_SIMULATION, b),
     "set_activation_states(bodies, state)"),
    ("set_sleeping_thresholds", lambda w, b: w.set_sleeping_thresholds(3.0, 3.0, b),
     "set_sleeping_thresholds(bodies, linear, angular)"),
]


@pytest.mark.parametrize("name,call,signature", SWAPPED, ids=[s[0] for s in SWAPPED])
@pytest.mark.parametrize("as_", ["BodyArray", "list"])
def test_swapped_arguments_say_bodies_come_first_and_change_nothing(scene, name, call, signature, as_):
    w, _, boxes = scene
    bodies = boxes if as_ == "BodyArray" else list(boxes)
    before = _state(w)
    with pytest.raises(wb.InvalidArgumentError) as e:
        call(w, bodies)
    msg = str(e.value)
    assert msg.startswith(signature + ": bodies come first — got ")
    assert "where the bodies go, and handles where the values go" in msg
    _same(_state(w), before)
    w.step(1 / 60)  # a force that slipped through would show now
    np.testing.assert_allclose(w.get_linear_velocities(boxes)[:, [0, 2]], before[2][1:, [0, 2]], atol=1e-6)


def test_the_users_examples_of_swapped_calls(scene):
    w, _, boxes = scene
    with pytest.raises(wb.InvalidArgumentError) as e:
        w.set_positions(np.zeros((3, 3)), boxes)
    assert str(e.value) == ("set_positions(bodies, values): bodies come first — got an array where the "
                            "bodies go, and handles where the values go")
    with pytest.raises(wb.InvalidArgumentError) as e:
        w.set_activation_states(wb.ACTIVE_TAG, boxes)  # was a bare TypeError
    assert f"got {wb.ACTIVE_TAG} (a number) where the bodies go" in str(e.value)
    with pytest.raises(wb.InvalidArgumentError) as e:
        w.apply_impulses(np.zeros(3), boxes[0])  # one body, swapped
    assert "bodies come first" in str(e.value)
    with pytest.raises(wb.InvalidArgumentError) as e:
        w.set_positions(boxes, boxes)  # handles in both places
    assert "handles where a value goes" in str(e.value)


@pytest.mark.parametrize("bad", [np.zeros((3, 3)), 7, "boxes", {"a": 1}, 2.5])
def test_a_non_handle_where_the_bodies_go_says_what_is_accepted(scene, bad):
    w, _, _ = scene
    before = _state(w)
    for call in (lambda: w.set_positions(bad, N3), lambda: w.apply_impulses(bad, N3),
                 lambda: w.set_activation_states(bad, wb.ACTIVE_TAG), lambda: w.get_positions(bad),
                 lambda: w.set_sleeping_thresholds(bad, 1.0, 1.0), lambda: w.destroy_bodies(bad)):
        with pytest.raises(wb.InvalidHandleError) as e:
            call()
        assert ACCEPTED in str(e.value)
    _same(_state(w), before)
    assert w.body_count == 4


def test_a_non_handle_inside_the_bodies_names_its_place(scene):
    w, _, boxes = scene
    with pytest.raises(wb.InvalidHandleError) as e:
        w.set_positions([boxes[0], "x", boxes[2]], N3)
    assert "set_positions(bodies, values): bodies[1] is 'x', not a body handle" in str(e.value)


def test_bodies_first_writes_what_it_is_given(scene):
    w, ground, boxes = scene
    new = np.array([[1.0, 5.0, 2.0], [2.0, 6.0, 3.0], [3.0, 7.0, 4.0]])
    w.set_positions(boxes, new)
    np.testing.assert_allclose(w.get_positions(boxes), new, atol=1e-6)
    w.set_angular_velocities(boxes[1:], [(0, 2, 0), (0, 0, 3)])
    np.testing.assert_allclose(w.get_angular_velocities(boxes), [(0, 0, 0), (0, 2, 0), (0, 0, 3)], atol=1e-6)
    w.set_activation_states(boxes[0], wb.DISABLE_DEACTIVATION)
    assert boxes[0].activation_state == wb.DISABLE_DEACTIVATION
    assert boxes[1].activation_state == wb.ACTIVE_TAG
    w.set_sleeping_thresholds(boxes[2], 0.3, 0.4)
    assert boxes[2].sleeping_thresholds == pytest.approx((0.3, 0.4))
    w.apply_impulses(boxes[:1], [(2.0, 0, 0)])
    assert boxes[0].linear_velocity[0] == pytest.approx(1.0 + 2.0)


def test_none_as_the_bodies_of_a_setter_means_every_live_body(scene):
    w, ground, boxes = scene
    w.set_linear_velocities(None, np.zeros((4, 3)))
    assert np.all(w.linear_velocities == 0)
    p = np.array(w.positions)
    p[:, 1] += 1.0
    w.set_positions(None, p)
    np.testing.assert_allclose(w.positions, p, atol=1e-6)
    w.apply_impulses(None, np.tile([0.0, 1.0, 0.0], (4, 1)))
    v = w.linear_velocities
    assert v[0, 1] == 0.0 and np.allclose(v[1:, 1], 1.0)  # the static ground takes none
    with pytest.raises(wb.InvalidArgumentError):
        w.set_positions(None, np.zeros((3, 3)))  # 4 live bodies
    np.testing.assert_allclose(w.positions, p, atol=1e-6)


# ---- 2. single-body messages -----------------------------------------------------------------
def test_single_body_calls_speak_of_one_body(scene):
    w, _, boxes = scene
    b = boxes[1]
    slot, gen = b.index, b.generation
    w.destroy_body(b)
    one = f"body handle (slot {slot}, generation {gen}) refers to a destroyed body"
    calls = [lambda: w.destroy_body(b), lambda: b.position, lambda: setattr(b, "position", (0, 1, 0)),
             lambda: b.activate(), lambda: w.activate(b), lambda: b.activation_state,
             lambda: setattr(b, "activation_state", wb.ACTIVE_TAG), lambda: b.apply_impulse((1, 0, 0)),
             lambda: b.apply_force((1, 0, 0)), lambda: b.apply_torque((1, 0, 0)),
             lambda: b.set_sleeping_thresholds(1, 1), lambda: b.transform, lambda: w.get_positions(b)]
    for call in calls:
        with pytest.raises(wb.InvalidHandleError) as e:
            call()
        assert str(e.value) == one
    with pytest.raises(wb.InvalidHandleError) as e:  # a batch still names the entry
        w.destroy_bodies([boxes[0], b])
    assert "handle 1 of the batch" in str(e.value)
    assert w.body_count == 3


def test_one_rotation_one_velocity_in_the_messages(scene):
    w, _, boxes = scene
    n = w.body_count
    with pytest.raises(wb.InvalidArgumentError) as e:
        w.create_body(wb.Box((1, 1, 1)), rotation=(0, 0, 0, 0))
    assert str(e.value).startswith("rotation [0.0, 0.0, 0.0, 0.0] is not a unit quaternion (norm 0)")
    assert w.body_count == n
    b = boxes[0]
    before = _state(w)
    with pytest.raises(wb.InvalidArgumentError) as e:
        b.rotation = (0, 0, 0, 2)
    assert str(e.value).startswith("rotation [0.0, 0.0, 0.0, 2.0] is not a unit quaternion (norm 2)")
    with pytest.raises(wb.InvalidArgumentError) as e:
        b.linear_velocity = (np.nan, 0, 0)
    assert str(e.value) == "linear_velocity must be finite, got [nan, 0.0, 0.0]"
    with pytest.raises(wb.InvalidArgumentError) as e:
        b.angular_velocity = (1, 2)
    assert str(e.value).startswith("angular_velocity must have 3 components")
    with pytest.raises(wb.InvalidArgumentError) as e:
        b.friction = -1
    assert str(e.value) == "friction must be >= 0, got -1.0"
    with pytest.raises(wb.InvalidArgumentError) as e:
        w.set_linear_velocities(boxes, np.full((3, 3), np.inf))
    assert str(e.value).startswith("linear_velocities must")  # a batch: the plural, spelt right
    _same(_state(w), before)


# ---- 3. a missed ray is falsy ----------------------------------------------------------------
def test_a_missed_ray_is_falsy_and_a_hit_truthy(scene):
    w, _, boxes = scene
    miss = w.ray_test((50, 5, 50), (50, 4, 50))
    assert not miss and miss.has_hit is False and bool(miss) is False
    hit = w.ray_test((0, 10, 0), (0, -10, 0))
    assert hit and bool(hit) is True and hit.body == boxes[0]
    assert [bool(h) for h in w.ray_test_all((0, 10, 0), (0, -10, 0))] == [True, True]


# ---- 4. getters' copies are read-only ---------------------------------------------------------
def test_editing_a_body_getter_in_place_raises_and_moves_nothing(scene):
    w, _, boxes = scene
    b = boxes[0]
    p0 = np.array(b.position)
    with pytest.raises(ValueError, match="read-only"):
        b.position[1] += 10
    np.testing.assert_array_equal(b.position, p0)
    for name in ("position", "rotation", "linear_velocity", "angular_velocity", "color", "inertia",
                 "interpolated_position", "interpolated_rotation"):
        a = getattr(b, name)
        assert isinstance(a, np.ndarray) and not a.flags.writeable, name
        doc = getattr(type(b), name).__doc__
        assert "read-only copy" in doc, name
    b.position = p0 + (0, 10, 0)  # the documented way
    np.testing.assert_allclose(b.position, p0 + (0, 10, 0), atol=1e-6)


def test_world_batch_getters_are_read_only(scene):
    w, _, boxes = scene
    p0 = np.array(w.positions)
    arrays = [w.positions, w.rotations, w.linear_velocities, w.angular_velocities, w.get_positions(boxes),
              w.get_rotations(), w.get_linear_velocities(boxes), w.get_angular_velocities(),
              w.get_interpolated_positions(), w.get_interpolated_rotations(boxes), w.get_activation_states(),
              w.gravity]
    for a in arrays:
        assert not a.flags.writeable
    with pytest.raises(ValueError):
        w.positions[0, 1] = 5.0
    with pytest.raises(ValueError):
        w.gravity[1] = 0.0
    np.testing.assert_array_equal(w.positions, p0)
    assert w.gravity[1] == pytest.approx(-9.81)
    for name in ("get_positions", "get_rotations", "get_linear_velocities", "get_angular_velocities",
                 "get_interpolated_positions", "get_interpolated_rotations", "get_activation_states"):
        assert "read-only copy" in getattr(wb.World, name).__doc__, name
    w.step(1 / 60)  # the engine itself never writes into them
    assert np.isfinite(w.positions).all()


def test_frames_limits_and_hits_are_read_only(scene):
    w, _, boxes = scene
    c = w.add_constraint(wb.HingeConstraint(boxes[0], (0.5, 0, 0), (0, 0, 1), boxes[1], (-0.5, 0, 0), (0, 0, 1)))
    o = np.array(c.frame_b.origin)
    with pytest.raises(ValueError, match="read-only"):
        c.frame_b.origin[1] += 1
    np.testing.assert_array_equal(c.frame_b.origin, o)
    for a in (c.frame_a.origin, c.frame_a.rotation, c.lower_limits, c.upper_limits, c.stop_cfm, c.stop_erp,
              c.linear_lower_limit, c.linear_upper_limit, c.angular_lower_limit, c.angular_upper_limit):
        assert not a.flags.writeable
    w.step(1 / 60)
    assert not c.applied_force.flags.writeable and not c.applied_torque.flags.writeable
    c.frame_b.origin = o + (0, 1, 0)  # the documented way still works
    np.testing.assert_allclose(c.frame_b.origin, o + (0, 1, 0))
    hit = w.ray_test((6, 10, 0), (6, -10, 0))
    assert not hit.point.flags.writeable and not hit.normal.flags.writeable


def test_a_transform_does_not_alias_the_array_it_was_given():
    origin = np.array([1.0, 2.0, 3.0])
    t = wb.Transform(origin)
    origin[0] = 99.0
    assert t.origin[0] == 1.0


# ---- 5. transform maths ----------------------------------------------------------------------
def _random_rigid(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return q, rng.normal(scale=3.0, size=3)


def _matrix(q, t):
    """4×4 of a rotation (x, y, z, w) and translation, from the textbook formula."""
    x, y, z, w = q
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, t
    return m


def _of(tr):
    return _matrix(tr.rotation, tr.origin)


def _apply(m, p):
    return (m[:3, :3] @ np.atleast_2d(p).T).T + m[:3, 3]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_transform_maths_match_4x4_matrices(seed):
    rng = np.random.default_rng(seed)
    (qa, ta), (qb, tb) = _random_rigid(rng), _random_rigid(rng)
    a, b = wb.Transform(ta, qa), wb.Transform(tb, qb)
    A, B = _matrix(qa, ta), _matrix(qb, tb)
    pts = rng.normal(scale=2.0, size=(7, 3))
    np.testing.assert_allclose(a.transform_point(pts), _apply(A, pts), atol=1e-12)
    np.testing.assert_allclose(a.transform_point(pts[0]), _apply(A, pts[0])[0], atol=1e-12)
    assert a.transform_point(pts[0]).shape == (3,) and a.transform_point(pts).shape == (7, 3)
    np.testing.assert_allclose(a.transform_vector(pts), (A[:3, :3] @ pts.T).T, atol=1e-12)
    np.testing.assert_allclose(a.transform_vector(pts[2]), A[:3, :3] @ pts[2], atol=1e-12)
    np.testing.assert_allclose(_of(a.inverse()), np.linalg.inv(A), atol=1e-12)
    np.testing.assert_allclose(_of(a * b), A @ B, atol=1e-12)
    np.testing.assert_allclose((a * b).transform_point(pts), a.transform_point(b.transform_point(pts)), atol=1e-12)
    np.testing.assert_allclose((a * a.inverse()).transform_point(pts), pts, atol=1e-12)
    assert not np.allclose(_of(b * a), A @ B)  # order matters: the test can tell


def test_body_transform_is_the_pose_and_a_fresh_copy(scene):
    w, _, boxes = scene
    b = boxes[0]
    q = np.array([np.sin(0.4), 0.0, 0.0, np.cos(0.4)])
    b.rotation = q
    t = b.transform
    assert isinstance(t, wb.Transform)
    np.testing.assert_allclose(_of(t), _matrix(b.rotation, b.position), atol=1e-12)
    np.testing.assert_allclose(t.inverse().transform_point(b.position), 0.0, atol=1e-6)
    corner = t.transform_point((0.5, 0.5, 0.5))  # a corner of the box, in the world
    np.testing.assert_allclose(b.transform.inverse().transform_point(corner), (0.5, 0.5, 0.5), atol=1e-6)
    p0 = np.array(b.position)
    t.origin = (9, 9, 9)
    np.testing.assert_array_equal(b.position, p0)  # the copy does not move the body


def test_bad_transform_inputs_raise_our_errors():
    t = wb.Transform((1, 2, 3))
    for bad in (lambda: t * 3, lambda: 3 * t, lambda: np.ones(3) * t, lambda: t * np.ones(3),
                lambda: t.transform_point((1, 2)), lambda: t.transform_point(np.zeros((4, 4))),
                lambda: t.transform_vector([np.nan, 0, 0]), lambda: t.transform_point("abc")):
        with pytest.raises(wb.InvalidArgumentError):
            bad()
    np.testing.assert_array_equal(t.origin, (1, 2, 3))


# ---- 6. docstrings ---------------------------------------------------------------------------
# every class warpbody exports (enums and exceptions document themselves by name)
DOCUMENTED = [getattr(wb, n) for n in sorted(dir(wb)) if not n.startswith("_") and inspect.isclass(getattr(wb, n))
              and not issubclass(getattr(wb, n), (enum.Enum, BaseException))]


@pytest.mark.parametrize("cls", DOCUMENTED, ids=[c.__name__ for c in DOCUMENTED])
def test_every_public_method_has_a_docstring(cls):
    assert (cls.__doc__ or "").strip()
    missing = []
    for name, attr in inspect.getmembers(cls):
        if name.startswith("_") and name not in ("__bool__", "__mul__", "__len__"):
            continue
        if isinstance(attr, property) or inspect.isfunction(attr):
            if not (inspect.getdoc(attr) or "").strip():  # an override inherits its base's
                missing.append(name)
    assert not missing, f"{cls.__name__}: no docstring on {missing}"


def test_the_clock_is_documented_and_local_time_is_read_only():
    w = wb.World()
    for name in ("time", "local_time", "step_count"):
        assert "[s]" in getattr(wb.World, name).__doc__ or name == "step_count"
    w.step(1 / 60 + 1 / 240)
    assert w.step_count == 1 and w.time == pytest.approx(1 / 60) and w.local_time == pytest.approx(1 / 240)
    with pytest.raises(AttributeError):
        w.local_time = 0.0


def test_every_exported_function_has_a_docstring():
    missing = [n for n in dir(wb) if not n.startswith("_") and inspect.isfunction(getattr(wb, n))
               and not (getattr(wb, n).__doc__ or "").strip()]
    assert not missing, missing
