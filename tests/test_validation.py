"""Input validation (issue 17, items 5–7): every bad input raises warpbody's own exception with a
clear message, in the precision the value is stored in (float32), and leaves the world exactly as
it was — every field of every slot, the counts and the capacity, the constraints, the clock.

The ranges checked are ``wb.validation``'s constants (README, "Conventions")."""

import math
import warnings

import numpy as np
import pytest
import warp as wp

import warpbody as wb
from warpbody import validation as V

E = wb.InvalidArgumentError
BOX = wb.Box((0.5, 0.5, 0.5))


# ---- 5. beyond float32, silently -------------------------------------------------------------
@pytest.fixture
def scene():
    w = wb.World()
    ground = w.create_body(wb.Box((10, 0.5, 10)), mass=0.0, position=(0, -0.5, 0))
    boxes = w.create_bodies(BOX, masses=1.0, positions=[(0, 2, 0), (3, 2, 0), (6, 2, 0)])
    return w, ground, boxes


def _raises_cleanly(call, exc=E, match=None):
    """``call`` raises ``exc`` (matching ``match``) and issues no warning on the way (numpy's
    ComplexWarning, an overflow in a cast): the check came first."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(exc, match=match) as e:
            call()
    return str(e.value)


BEYOND_FLOAT32 = [  # (name, call(world, ground, boxes)): each value is finite in float64 only
    ("position", lambda w, g, b: w.create_body(BOX, position=(1e39, 0, 0))),
    ("positions", lambda w, g, b: w.create_bodies(BOX, masses=1.0, positions=[(0, 0, 0), (0, -1e39, 0)])),
    ("set_positions", lambda w, g, b: w.set_positions(b, [(0, 0, 0), (0, 0, 0), (4e38, 0, 0)])),
    ("body.position", lambda w, g, b: setattr(b[0], "position", (0, 0, 3.5e38))),
    ("linear_velocity", lambda w, g, b: w.create_body(BOX, linear_velocity=(1e39, 0, 0))),
    ("set_linear_velocities", lambda w, g, b: w.set_linear_velocities(b, np.full((3, 3), 1e39))),
    ("angular_velocity", lambda w, g, b: setattr(b[1], "angular_velocity", (0, -1e300, 0))),
    ("impulse", lambda w, g, b: b[0].apply_impulse((1e39, 0, 0))),
    ("impulses", lambda w, g, b: w.apply_impulses(b, np.full((3, 3), -1e39))),
    ("forces", lambda w, g, b: w.apply_forces(b, np.full((3, 3), 1e39))),
    ("torques", lambda w, g, b: w.apply_torques(b, np.full((3, 3), 1e39))),
    ("mass", lambda w, g, b: w.create_body(BOX, mass=1e300)),
    ("masses", lambda w, g, b: w.create_bodies(BOX, masses=[1.0, 1e39], positions=np.zeros((2, 3)))),
    ("box size", lambda w, g, b: wb.Box((1e39, 1, 1))),
    ("sphere radius", lambda w, g, b: wb.Sphere(1e39)),
    ("capsule half height", lambda w, g, b: wb.Capsule(1.0, 1e39)),
    ("plane offset", lambda w, g, b: wb.Plane((0, 1, 0), 1e39)),
    ("friction", lambda w, g, b: w.create_body(BOX, friction=1e39)),
    ("restitution", lambda w, g, b: setattr(b[0], "restitution", 1e39)),
    ("sleeping thresholds", lambda w, g, b: w.set_sleeping_thresholds(b, 1e39, 1.0)),
    ("ray", lambda w, g, b: w.ray_test((0, 1e39, 0), (0, 0, 0))),
    ("gravity", lambda w, g, b: setattr(w, "gravity", (0, -1e39, 0))),
    ("limit", lambda w, g, b: wb.Generic6DofConstraint(b[0]).set_limit(0, -1e39, 1.0)),
]


@pytest.mark.parametrize("name,call", BEYOND_FLOAT32, ids=[c[0] for c in BEYOND_FLOAT32])
def test_values_beyond_float32_are_refused_before_anything_is_stored(scene, name, call):
    w, g, b = scene
    before = snapshot(w)
    msg = _raises_cleanly(lambda: call(w, g, b))
    assert "float32" in msg or "within" in msg or "in [" in msg, msg
    same(snapshot(w), before)


def test_mass_range_and_the_float32_inertia():
    w = wb.World()
    for bad in (1e300, 1e31, 1e-31, 1e-300, -1.0, np.inf, np.nan):
        _raises_cleanly(lambda: w.create_body(BOX, mass=bad))
        _raises_cleanly(lambda: w.create_bodies(BOX, masses=[1.0, bad], positions=np.zeros((2, 3))))
    assert w.body_count == 0
    heavy = w.create_body(BOX, mass=V.MASS_MAX)  # the ends of the range are valid
    light = w.create_body(BOX, mass=V.MASS_MIN, position=(3, 0, 0))
    for b, m in ((heavy, V.MASS_MAX), (light, V.MASS_MIN)):
        assert not b.is_static and b.mass == pytest.approx(m, rel=1e-6)
        assert np.all(np.isfinite(b.inertia)) and np.all(b.inertia > 0)
        b.linear_velocity = (1.0, 0.0, 0.0)  # a dynamic body takes velocities
    # the mass is in range but its inertia (mass × size²) or its inverse is not, in float32
    msg = _raises_cleanly(lambda: w.create_body(wb.Sphere(1e5), mass=1e30))
    assert "inertia" in msg
    msg = _raises_cleanly(lambda: w.create_body(wb.Sphere(1e-15), mass=1e-29))
    assert "inertia" in msg
    assert w.body_count == 2


def test_sizes_have_a_range_and_huge_ones_still_make_bodies():
    for make in (lambda: wb.Sphere(2e18), lambda: wb.Box((1, 1, 2e18)), lambda: wb.Capsule(1e-19, 1.0),
                 lambda: wb.Cylinder(1.0, 1e-40), lambda: wb.Sphere(1e-46), lambda: wb.Plane((0, 1, 0), 2e18),
                 lambda: wb.Plane((1e39, 0, 0))):
        _raises_cleanly(make)
    w = wb.World()
    big = w.create_body(wb.Cylinder(1e15, 1e15), mass=0.0, position=(0, -1e15, 0))  # the issue's huge body
    hit = w.ray_test((0, 2e15, 0), (0, -2e15, 0))
    assert big.shape.radius == 1e15 and hit.body == big and hit.fraction == pytest.approx(0.5, rel=1e-6)
    w.create_body(wb.Sphere(V.MAX_LENGTH), mass=0.0, position=(0, 0, V.MAX_LENGTH))
    w.create_body(wb.Box((V.MIN_SIZE,) * 3), mass=0.0)


def test_coordinates_and_speeds_have_a_range():
    w = wb.World()
    b = w.create_body(BOX, position=(V.MAX_LENGTH, -V.MAX_LENGTH, 0))  # the ends are valid
    for bad in ((2e18, 0, 0), (0, -2e18, 0)):
        _raises_cleanly(lambda: w.create_body(BOX, position=bad), match="1e\\+18")
        _raises_cleanly(lambda: setattr(b, "position", bad), match="1e\\+18")
        _raises_cleanly(lambda: b.apply_impulse((1, 0, 0), point=bad), match="1e\\+18")
        _raises_cleanly(lambda: setattr(b, "linear_velocity", bad), match="1e\\+18")
        _raises_cleanly(lambda: w.set_angular_velocities(b, [bad]), match="1e\\+18")
    b.linear_velocity = (V.MAX_SPEED, 0, 0)
    assert w.body_count == 1


def test_complex_bool_str_and_object_values_are_refused_by_name():
    w = wb.World()
    b = w.create_body(BOX)
    cases = [  # (call, what the message names)
        (lambda: w.create_body(BOX, position=(1 + 2j, 0, 0)), "complex"),
        (lambda: w.create_body(BOX, mass=1 + 0j), "complex"),
        (lambda: w.create_body(BOX, mass=np.complex128(2.0)), "complex"),
        (lambda: w.create_bodies(BOX, masses=np.array([1 + 1j]), positions=np.zeros((1, 3))), "complex"),
        (lambda: w.set_positions(b, np.array([[1, 2, 3]], dtype=complex)), "complex"),
        (lambda: w.ray_cast_batch(np.zeros((1, 3), complex), np.ones((1, 3))), "complex"),
        (lambda: w.create_body(BOX, mass=True), "bool"),
        (lambda: w.create_body(BOX, mass=np.bool_(True)), "bool"),
        (lambda: w.create_body(BOX, color=(True, False, True)), "boolean"),
        (lambda: w.create_bodies(BOX, masses=1.0, positions=np.ones((2, 3), bool)), "boolean"),
        (lambda: w.create_body(BOX, mass="2"), "str"),
        (lambda: setattr(b, "friction", "0.5"), "str"),
        (lambda: w.create_bodies(BOX, masses=1.0, positions=np.array([["1", "2", "3"]])), "string"),
        (lambda: w.create_bodies(BOX, masses=1.0, positions=np.array([[1.0, 2.0, None]], dtype=object)), "object"),
        (lambda: w.create_bodies(BOX, masses=np.array([1.0, "x"], dtype=object), positions=np.zeros((2, 3))),
         "object"),
        (lambda: wb.Sphere(1 + 0j), "complex"),
        (lambda: wb.Box(("1", "1", "1")), "string"),
        (lambda: wb.Generic6DofConstraint(b).set_linear_limits((1j, 0, 0), (0, 0, 0)), "complex"),
    ]
    for call, what in cases:
        msg = _raises_cleanly(call)
        assert what in msg, msg
    assert w.body_count == 1


def test_restitution_friction_and_damping_ranges():
    w = wb.World()
    b = w.create_body(BOX)
    for name, bad in (("restitution", 1.5), ("restitution", 1e30), ("restitution", -0.1), ("friction", -1.0),
                      ("friction", 1e19), ("friction", np.inf), ("linear_damping", 1.5),
                      ("angular_damping", -0.5)):
        _raises_cleanly(lambda: setattr(b, name, bad))
    for kw in ({"restitution": 1e30}, {"restitution": [0.5, 1.01]}, {"friction": [0.5, 1e19]},
               {"friction": [0.5, -1.0]}):
        _raises_cleanly(lambda: w.create_bodies(BOX, masses=1.0, positions=np.zeros((2, 3)), **kw))
    b.restitution, b.friction = V.RESTITUTION_MAX, V.FRICTION_MAX  # the ends are valid
    assert b.restitution == 1.0 and b.friction == pytest.approx(V.FRICTION_MAX, rel=1e-6)
    assert w.body_count == 1


# ---- 6. undocumented exceptions --------------------------------------------------------------
def test_a_warp_array_of_vec3_is_accepted_by_create_bodies_as_by_set_positions():
    w = wb.World()
    p = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]])
    bodies = w.create_bodies(BOX, masses=1.0, positions=wp.array(p, dtype=wp.vec3),
                             rotations=wp.array(np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)), dtype=wp.quat),
                             linear_velocities=wp.array(p, dtype=wp.vec3), colors=wp.array(p / 5, dtype=wp.vec3))
    np.testing.assert_allclose(w.get_positions(bodies), p)
    np.testing.assert_allclose(w.get_linear_velocities(bodies), p)
    w.set_positions(bodies, wp.array(p + 1, dtype=wp.vec3))
    np.testing.assert_allclose(w.get_positions(bodies), p + 1)
    more = w.create_bodies(BOX, masses=wp.array([1.0, 2.0], dtype=float), positions=wp.array(p, dtype=float))
    assert [b.mass for b in more] == [1.0, 2.0]


def test_the_issues_undocumented_exceptions_are_ours():
    w = wb.World()
    bodies = w.create_bodies(BOX, masses=1.0, positions=np.zeros((2, 3)))
    calls = [
        lambda: w.set_activation_states(bodies, np.array([1, 2])),
        lambda: w.set_activation_states(bodies, np.array(2.5)),
        lambda: w.create_bodies(BOX, masses=1.0, positions=np.array([["a", "b", "c"]])),
        lambda: w.create_bodies(BOX, masses=1.0, positions=np.array([[1, 2, object()]], dtype=object)),
        lambda: w.create_bodies(BOX, masses=1.0, positions=[[1, 2, 3], [4, 5]]),  # ragged
        lambda: w.create_bodies(BOX, masses="abc", positions=np.zeros((2, 3))),
        lambda: w.create_bodies(BOX, masses=1.0, positions=np.zeros((2, 3)), friction="x"),
        lambda: w.create_bodies(BOX, masses=1.0, positions=np.zeros((2, 3)), colors=[[1, 0, 0], "x"]),
        lambda: w.create_bodies(BOX, masses=1.0, positions=np.zeros((2, 3)), collision_group="x"),
        lambda: w.create_bodies(BOX, masses=1.0, positions="abc"),
        lambda: w.create_bodies(BOX, masses=1.0, positions=None),
        lambda: w.create_bodies(BOX, masses=1.0, positions=5.0),
        lambda: setattr(bodies[0], "friction", [0.1, 0.2]),
        lambda: setattr(bodies[0], "linear_damping", None),
    ]
    for call in calls:
        try:
            call()
        except wb.WarpbodyError:
            pass
        else:
            raise AssertionError("accepted")
    assert w.body_count == 2


LIMIT_SETTERS = [
    ("set_limit", lambda c, lo, hi: c.set_limit(0, lo, hi)),
    ("set_linear_limits", lambda c, lo, hi: c.set_linear_limits((lo, 0, 0), (hi, 0, 0))),
    ("set_angular_limits", lambda c, lo, hi: c.set_angular_limits((lo, 0, 0), (hi, 0, 0))),
    ("set_limit angular", lambda c, lo, hi: c.set_limit(3, lo, hi)),
]


@pytest.mark.parametrize("name,setter", LIMIT_SETTERS, ids=[s[0] for s in LIMIT_SETTERS])
def test_every_limit_setter_follows_one_rule_for_infinities(name, setter):
    """One rule (README, "Constraints"): limits are finite numbers; an axis without a stop is
    freed with lower > upper (a one-sided limit takes a far finite bound, as load_usd's
    LIMIT_INFINITY). ±inf and NaN are refused by every setter, and nothing changes."""
    w = wb.World()
    b = w.create_body(BOX)
    c = wb.Generic6DofConstraint(b)
    w.add_constraint(c)
    lo0, hi0 = c.lower_limits.copy(), c.upper_limits.copy()
    for lo, hi in ((-math.inf, math.inf), (-math.inf, 0.5), (0.0, math.inf), (math.inf, -math.inf),
                   (math.nan, 1.0), (0.0, np.float64("nan"))):
        msg = _raises_cleanly(lambda: setter(c, lo, hi))
        assert "finite" in msg and "lower > upper" in msg, msg
    np.testing.assert_array_equal(c.lower_limits, lo0)
    np.testing.assert_array_equal(c.upper_limits, hi0)
    setter(c, 1.0, -1.0)  # free
    setter(c, -0.5, 0.5)  # limited
    assert c.lower_limits[3 if "angular" in name else 0] == -0.5


# ---- 7. a rejected call changes nothing ------------------------------------------------------
def snapshot(w):
    """Everything a call could change: every body field of every slot, the slots' bookkeeping, the
    constraints and their parameters, the world's settings and clock."""
    st = w.bodies_storage
    s = {f"body.{name}": a.numpy().copy() for name, a in st.arrays.items()}
    s.update({f"joint.{name}": a.numpy().copy() for name, a in w.joint_storage.arrays.items()})
    s.update(alive=st.alive.copy(), generation=st.generation.copy(), body_count=w.body_count,
             capacity=w.capacity, live=st.live_indices().copy(), shapes=list(st.shapes),
             constraints=[id(c) for c in w.constraints], gravity=w.gravity.copy(), time=w.time,
             local_time=w.local_time, step_count=w.step_count, sleeping=w.sleeping,
             deactivation_time=w.deactivation_time, iterations=w.solver_iterations,
             debug_mode=int(w.get_debug_mode()), drawer=w.get_debug_drawer(),
             excluded=w.ray_caster.excluded.numpy().copy() if w.ray_caster.capacity else None,
             forces_applied=w.pipeline.forces_applied, has_restitution=w.pipeline.has_restitution,
             pose_version=st.pose_version, topology_version=st.topology_version)
    for k, c in enumerate(w.constraints):
        s[f"c{k}"] = (c.lower_limits.copy(), c.upper_limits.copy(), c.stop_cfm.copy(), c.stop_erp.copy(),
                      c.max_force, c.frame_a.origin.copy(), c.frame_a.rotation.copy(), c.frame_b.origin.copy(),
                      c.frame_b.rotation.copy(), c.disable_collisions, c.is_added)
    return s


def same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, tuple):
            for u, v in zip(x, y):
                np.testing.assert_array_equal(u, v, err_msg=k)
        elif isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=k)
        else:
            assert x == y, k


@pytest.fixture
def busy():
    """A world with something in every state: a ground, boxes asleep and awake with running
    sleep timers, forces pending, a constraint, a debug mode, leftover time."""
    w = wb.World()
    ground = w.create_body(wb.Box((20, 0.5, 20)), mass=0.0, position=(0, -0.5, 0))
    boxes = w.create_bodies(BOX, masses=1.0, positions=[(0, 0.5, 0), (3, 0.5, 0), (6, 3, 0), (-3, 0.5, 0)])
    c = w.add_constraint(wb.PointToPointConstraint(boxes[2], (0, 0.5, 0)))
    for _ in range(10):
        w.step(1 / 60)
    w.step(1 / 200)  # leftover time
    w.set_activation_states(boxes[3], wb.ISLAND_SLEEPING)
    w.apply_forces(boxes[1], [(0, 1, 0)])
    w.set_debug_mode(wb.DBG_DRAW_WIREFRAME)
    assert w.ray_test((0, 5, 0), (0, -5, 0)).body == boxes[0]  # the ray caster's buffers exist
    cam = wb.Camera(position=(0, 4, 14), target=(0, 0.5, 0), width=160, height=120)
    stale = w.create_body(BOX, position=(9, 9, 9))
    w.destroy_body(stale)
    assert w.bodies_storage.sleep_timer.numpy()[boxes[0].index] > 0  # the timers run
    return w, ground, boxes, c, cam, stale


NAN3 = np.full((4, 3), np.nan)
GOOD3 = np.zeros((4, 3))
_MUTATORS = [  # (name, call(w, ground, boxes, constraint, camera, stale handle)) with a bad input
    # creation
    ("create_body shape", lambda w, g, b, c, cam, s: w.create_body("box")),
    ("create_body plane mass", lambda w, g, b, c, cam, s: w.create_body(wb.Plane(), mass=1.0)),
    ("create_body mass", lambda w, g, b, c, cam, s: w.create_body(BOX, mass=-1.0)),
    ("create_body rotation", lambda w, g, b, c, cam, s: w.create_body(BOX, rotation=(0, 0, 0, 0))),
    ("create_body color", lambda w, g, b, c, cam, s: w.create_body(BOX, color=(2, 0, 0))),
    ("create_body restitution", lambda w, g, b, c, cam, s: w.create_body(BOX, restitution=2.0)),
    ("create_body group", lambda w, g, b, c, cam, s: w.create_body(BOX, collision_group=1.5)),
    ("create_body static velocity", lambda w, g, b, c, cam, s: w.create_body(BOX, mass=0.0,
                                                                             linear_velocity=(np.nan, 0, 0))),
    ("create_bodies growing, last restitution bad", lambda w, g, b, c, cam, s: w.create_bodies(
        BOX, masses=1.0, positions=np.zeros((200, 3)), restitution=np.r_[np.zeros(199), 5.0])),
    ("create_bodies growing, last mask bad", lambda w, g, b, c, cam, s: w.create_bodies(
        BOX, masses=1.0, positions=np.zeros((200, 3)), collision_mask=np.r_[np.ones(199), 2 ** 40])),
    ("create_bodies shapes count", lambda w, g, b, c, cam, s: w.create_bodies([BOX], masses=1.0,
                                                                             positions=np.zeros((2, 3)))),
    ("create_bodies rotations", lambda w, g, b, c, cam, s: w.create_bodies(BOX, masses=1.0, positions=GOOD3,
                                                                          rotations=np.zeros((4, 4)))),
    ("create_bodies velocities", lambda w, g, b, c, cam, s: w.create_bodies(BOX, masses=1.0, positions=GOOD3,
                                                                           angular_velocities=NAN3)),
    # destruction
    ("destroy_body stale", lambda w, g, b, c, cam, s: w.destroy_body(s)),
    ("destroy_bodies one stale", lambda w, g, b, c, cam, s: w.destroy_bodies([b[0], b[1], s])),
    ("destroy_bodies twice", lambda w, g, b, c, cam, s: w.destroy_bodies([b[0], b[1], b[0]])),
    ("destroy_bodies not handles", lambda w, g, b, c, cam, s: w.destroy_bodies([b[0], "x"])),
    # batch setters
    ("set_positions nan", lambda w, g, b, c, cam, s: w.set_positions(b, NAN3)),
    ("set_positions shape", lambda w, g, b, c, cam, s: w.set_positions(b, np.zeros((3, 3)))),
    ("set_positions stale", lambda w, g, b, c, cam, s: w.set_positions([b[0], s], np.zeros((2, 3)))),
    ("set_rotations", lambda w, g, b, c, cam, s: w.set_rotations(b, np.zeros((4, 4)))),
    ("set_linear_velocities static", lambda w, g, b, c, cam, s: w.set_linear_velocities(
        [b[3], g], [(1, 0, 0), (1, 0, 0)])),
    ("set_angular_velocities", lambda w, g, b, c, cam, s: w.set_angular_velocities(b, NAN3)),
    ("swapped", lambda w, g, b, c, cam, s: w.set_positions(GOOD3, b)),
    # impulses, forces, torques
    ("apply_impulses nan points", lambda w, g, b, c, cam, s: w.apply_impulses(b, np.ones((4, 3)), NAN3)),
    ("apply_impulses far points", lambda w, g, b, c, cam, s: w.apply_impulses(b, np.ones((4, 3)),
                                                                             np.full((4, 3), 1e19))),
    ("apply_impulses nan", lambda w, g, b, c, cam, s: w.apply_impulses(b, NAN3)),
    ("apply_forces nan points", lambda w, g, b, c, cam, s: w.apply_forces(b, np.ones((4, 3)), NAN3)),
    ("apply_forces shape", lambda w, g, b, c, cam, s: w.apply_forces(b, np.ones((3, 3)))),
    ("apply_torques", lambda w, g, b, c, cam, s: w.apply_torques(b, NAN3)),
    ("apply_impulse point", lambda w, g, b, c, cam, s: b[3].apply_impulse((1, 0, 0), point=(np.nan, 0, 0))),
    ("apply_force", lambda w, g, b, c, cam, s: b[3].apply_force((np.inf, 0, 0))),
    ("apply_torque", lambda w, g, b, c, cam, s: b[3].apply_torque((0, 0))),
    # activation
    ("set_activation_states value", lambda w, g, b, c, cam, s: w.set_activation_states(b, 7)),
    ("set_activation_states array", lambda w, g, b, c, cam, s: w.set_activation_states(b, np.array([1, 2]))),
    ("set_activation_states str", lambda w, g, b, c, cam, s: w.set_activation_states(b, "ACTIVE_TAG")),
    ("set_activation_states stale", lambda w, g, b, c, cam, s: w.set_activation_states([b[3], s], 1)),
    ("activation_state", lambda w, g, b, c, cam, s: setattr(b[3], "activation_state", True)),
    ("activate", lambda w, g, b, c, cam, s: w.activate([b[3], "x"])),
    ("set_sleeping_thresholds", lambda w, g, b, c, cam, s: w.set_sleeping_thresholds(b, -1.0, 1.0)),
    ("set_sleeping_thresholds nan", lambda w, g, b, c, cam, s: w.set_sleeping_thresholds(b, 1.0, np.nan)),
    ("body.set_sleeping_thresholds", lambda w, g, b, c, cam, s: b[3].set_sleeping_thresholds(1.0, -1.0)),
    # body setters
    ("body.position", lambda w, g, b, c, cam, s: setattr(b[3], "position", (np.nan, 0, 0))),
    ("body.rotation", lambda w, g, b, c, cam, s: setattr(b[3], "rotation", (0, 0, 0, 2))),
    ("body.linear_velocity static", lambda w, g, b, c, cam, s: setattr(g, "linear_velocity", (1, 0, 0))),
    ("body.angular_velocity", lambda w, g, b, c, cam, s: setattr(b[3], "angular_velocity", (1e19, 0, 0))),
    ("body.color", lambda w, g, b, c, cam, s: setattr(b[0], "color", (0, 0, -1))),
    ("body.friction", lambda w, g, b, c, cam, s: setattr(b[0], "friction", -1.0)),
    ("body.restitution", lambda w, g, b, c, cam, s: setattr(b[0], "restitution", 1.5)),
    ("body.linear_damping", lambda w, g, b, c, cam, s: setattr(b[0], "linear_damping", 1.5)),
    ("body.collision_group", lambda w, g, b, c, cam, s: setattr(b[0], "collision_group", 2 ** 40)),
    ("body.collision_mask", lambda w, g, b, c, cam, s: setattr(b[0], "collision_mask", "all")),
    ("stale body.position", lambda w, g, b, c, cam, s: setattr(s, "position", (0, 0, 0))),
    # constraints
    ("add_constraint not one", lambda w, g, b, c, cam, s: w.add_constraint("joint")),
    ("add_constraint twice", lambda w, g, b, c, cam, s: w.add_constraint(c)),
    ("add_constraints one bad", lambda w, g, b, c, cam, s: w.add_constraints(
        [wb.PointToPointConstraint(b[0], (0, 0.5, 0)), "joint"])),
    ("remove_constraint not added", lambda w, g, b, c, cam, s: w.remove_constraint(wb.FixedConstraint(b[0]))),
    ("set_limit axis", lambda w, g, b, c, cam, s: c.set_limit(7, 0.0, 1.0)),
    ("set_limit inf", lambda w, g, b, c, cam, s: c.set_limit(0, -np.inf, np.inf)),
    ("set_linear_limits inf", lambda w, g, b, c, cam, s: c.set_linear_limits((-np.inf, 0, 0), (np.inf, 0, 0))),
    ("set_angular_limits range", lambda w, g, b, c, cam, s: c.set_angular_limits((-4, 0, 0), (4, 0, 0))),
    ("set_param erp", lambda w, g, b, c, cam, s: c.set_param(wb.STOP_ERP, 2.0, 0)),
    ("set_param cfm", lambda w, g, b, c, cam, s: c.set_param(wb.STOP_CFM, -1.0)),
    ("set_param unknown", lambda w, g, b, c, cam, s: c.set_param(99, 1.0)),
    ("set_frequency", lambda w, g, b, c, cam, s: c.set_frequency(0, -1.0)),
    ("max_force", lambda w, g, b, c, cam, s: setattr(c, "max_force", -1.0)),
    ("frame_a", lambda w, g, b, c, cam, s: setattr(c, "frame_a", "frame")),
    # the world
    ("gravity", lambda w, g, b, c, cam, s: setattr(w, "gravity", (0, np.nan, 0))),
    ("deactivation_time", lambda w, g, b, c, cam, s: setattr(w, "deactivation_time", -1.0)),
    ("solver_iterations", lambda w, g, b, c, cam, s: setattr(w, "solver_iterations", 0)),
    ("step dt", lambda w, g, b, c, cam, s: w.step(-1.0)),
    ("step substeps", lambda w, g, b, c, cam, s: w.step(1 / 60, max_substeps=-1)),
    ("step fixed_dt", lambda w, g, b, c, cam, s: w.step(1 / 60, fixed_dt=0.0)),
    ("set_debug_mode", lambda w, g, b, c, cam, s: w.set_debug_mode("wireframe")),
    ("toggle_debug_flag", lambda w, g, b, c, cam, s: w.toggle_debug_flag(2.5)),
    ("set_debug_drawer", lambda w, g, b, c, cam, s: w.set_debug_drawer(5)),
    # queries that flag bodies (the exclusions must not stay behind), shooting, picking
    ("ray_test exclude stale", lambda w, g, b, c, cam, s: w.ray_test((0, 5, 0), (0, -5, 0), exclude=[b[0], s])),
    ("ray_test long", lambda w, g, b, c, cam, s: w.ray_test((0, 5, 0), (0, -2e18, 0), exclude=[b[0]])),
    ("ray_cast_batch_all", lambda w, g, b, c, cam, s: w.ray_cast_batch_all(GOOD3, GOOD3 + 1, max_hits=0)),
    ("shoot_box pixel", lambda w, g, b, c, cam, s: w.shoot_box(cam, np.nan, 1)),
    ("shoot_box size", lambda w, g, b, c, cam, s: w.shoot_box(cam, 80, 60, half_extents=(0.5, 0, 0.5))),
    ("shoot_box mass", lambda w, g, b, c, cam, s: w.shoot_box(cam, 80, 60, mass=1e300)),
    ("destroy_at", lambda w, g, b, c, cam, s: w.destroy_at(cam, "x", 1)),
    ("pick", lambda w, g, b, c, cam, s: wb.Picker(w, cam).pick(np.inf, 60)),
]


@pytest.mark.parametrize("name,call", _MUTATORS, ids=[m[0] for m in _MUTATORS])
def test_a_rejected_call_changes_nothing(busy, name, call):
    w, g, b, c, cam, stale = busy
    before = snapshot(w)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(wb.WarpbodyError):
            call(w, g, b, c, cam, stale)
    same(snapshot(w), before)


def test_the_snapshot_sees_what_a_call_changes(busy):
    """The comparison is not vacuous: each accepted call of this list changes the snapshot."""
    w, g, b, c, cam, stale = busy
    for call in (lambda: w.apply_impulses(b[3], [(0, 1, 0)]), lambda: b[0].set_sleeping_thresholds(0.1, 0.1),
                 lambda: w.apply_forces(b[0], [(1, 0, 0)]), lambda: c.set_limit(0, 0.0, 0.1),
                 lambda: setattr(w, "deactivation_time", 3.0), lambda: w.step(1 / 60),
                 lambda: w.create_bodies(BOX, masses=1.0, positions=np.zeros((200, 3)))):
        before = snapshot(w)
        call()
        with pytest.raises(AssertionError):
            same(snapshot(w), before)


# ---- found by the fuzz (tests/fuzz.py) ---------------------------------------------------------
def test_an_impulse_that_would_pass_the_speed_range_is_refused_and_changes_nothing(busy):
    """A modest impulse at a far point (1e3 N s at 1e18 m: 1e21 rad/s) was applied, and the next
    step went non-finite. An impulse is refused when a body's velocity would leave ±MAX_SPEED."""
    w, g, b, c, cam, stale = busy
    before = snapshot(w)
    for impulses, points in (([(0.0, 0.0, 1e3)], [(1e18, 0.5, 0.0)]), ([(1e19, 0.0, 0.0)], None)):
        msg = _raises_cleanly(lambda: w.apply_impulses(b[3], impulses, points))
        assert "MAX_SPEED" in msg
    same(snapshot(w), before)
    w.apply_impulses(b[3], [(0.0, 0.0, 1e-3)], [(1e18, 0.5, 0.0)])  # 1e15 rad/s: within the range


def test_range_ends_are_checked_in_float32_so_stored_values_read_back():
    """A mass of MASS_MAX is stored as the float32 1.00000002e30, which a save to USD wrote and the
    load refused (> 1e30 in float64); a speed of MAX_SPEED came back from degrees as 1.0000000019e18.
    Both are the same float32 as the limit, and accepted."""
    w = wb.World()
    heavy = w.create_body(BOX, mass=float(np.float32(V.MASS_MAX)))
    assert heavy.mass == pytest.approx(V.MASS_MAX, rel=1e-6)
    heavy.angular_velocity = (1.0000000018979341e18, 0.0, 0.0)
    with pytest.raises(E):
        heavy.angular_velocity = (1.001e18, 0.0, 0.0)


# ---- the plain-number fast paths agree with the array checks --------------------------------------
class _Seq(tuple):
    """A tuple by another type: it takes the array path of the checks, never the fast one."""


_EDGES = [0.0, -0.0, 1.0, -2.5, 7, 2 ** 40, 1e18, np.nextafter(1e18, 2e18), -1e18 * (1 + 2e-16), 1.0e30,
          V.FLOAT32_MAX, -V.FLOAT32_MAX, 3.4028236e38, 3.5e38, 1e300, math.inf, -math.inf, math.nan, 1e-45,
          np.float32(2.5), np.float64(-3.0), np.int64(-4), np.int32(9), np.int64(-2 ** 63), np.int64(2 ** 32),
          np.int32(-2 ** 31), True, np.bool_(False), 1 + 0j]


def _outcome(call):
    try:
        return ("ok", np.asarray(call()).tolist())
    except E as e:
        return ("raised", type(e))


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the array path's norm of 1e300
@pytest.mark.parametrize("seed", range(4))
def test_plain_number_checks_agree_with_the_array_checks(seed):
    """vec3, quat and scalar take a fast path for plain numbers (tuples, lists, numpy float vectors,
    scalars): over edge values (limits and just past them, float32's largest and just past it,
    inf, NaN, bools, complex, numpy scalars) each accepts exactly what the array path accepts and
    returns the same numbers."""
    rng = np.random.default_rng(seed)
    for _ in range(400):
        v = [_EDGES[k] for k in rng.integers(0, len(_EDGES), 3)]
        for limit in (None, V.MAX_LENGTH, V.MAX_SPEED):
            slow = _outcome(lambda: V.vec3(_Seq(v), "v", limit))
            assert _outcome(lambda: V.vec3(tuple(v), "v", limit)) == slow, (v, limit)
            assert _outcome(lambda: V.vec3(list(v), "v", limit)) == slow, (v, limit)
            if all(isinstance(x, (float, np.floating)) for x in v):
                assert _outcome(lambda: V.vec3(np.array(v, np.float64), "v", limit)) == slow, (v, limit)
            assert _outcome(lambda: V.scalar(v[0], "s", limit)) == _outcome(lambda: V.scalar(np.array(v[0]), "s", limit)), v
        q = [float(x) for x in rng.normal(size=4)] if rng.random() < 0.5 else [0.0, 0.0, 0.0, 1.0 + rng.normal() * 1e-3]
        q[rng.integers(0, 4)] = _EDGES[rng.integers(0, len(_EDGES))] if rng.random() < 0.3 else q[0]
        assert _outcome(lambda: V.quat(tuple(q))) == _outcome(lambda: V.quat(_Seq(q))), q
    # a numpy int squared wraps (2**32 squared is 0 in int64): the norm is taken in floats
    for q in [(np.int64(2 ** 32), 0, 0, 1), (0, np.int32(2 ** 16), 0, 1), (np.int64(0), 0, 0, np.int64(1))]:
        assert _outcome(lambda: V.quat(q)) == _outcome(lambda: V.quat(_Seq(q))), q
