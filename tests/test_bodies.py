"""Bodies, shapes, mass properties, handles, batch access and bad input (issue 2)."""

import numpy as np
import pytest

import warpbody as wb


def _numeric_inertia(inside, extent, n=90):
    """Inertia of a uniform unit-mass solid from a dense grid over [-extent, extent]³."""
    ax = [np.linspace(-e, e, n) for e in extent]
    x, y, z = np.meshgrid(*ax, indexing="ij")
    m = inside(x, y, z)
    pts = np.stack([x[m], y[m], z[m]], 1)
    w = 1.0 / len(pts)
    return w * np.array([
        np.sum(pts[:, 1] ** 2 + pts[:, 2] ** 2), np.sum(pts[:, 0] ** 2 + pts[:, 2] ** 2),
        np.sum(pts[:, 0] ** 2 + pts[:, 1] ** 2),
    ])


SHAPES = [
    (wb.Box((0.5, 1.0, 1.5)), (0.5, 1.0, 1.5), lambda x, y, z: np.ones_like(x, bool)),
    (wb.Sphere(0.7), (0.7,) * 3, lambda x, y, z: x * x + y * y + z * z <= 0.49),
    (wb.Cylinder(0.5, 1.2), (0.5, 1.2, 0.5), lambda x, y, z: x * x + z * z <= 0.25),
    (wb.Capsule(0.4, 0.8), (0.4, 1.2, 0.4),
     lambda x, y, z: x * x + z * z + np.maximum(np.abs(y) - 0.8, 0) ** 2 <= 0.16),
]


@pytest.mark.parametrize("shape,extent,inside", SHAPES, ids=lambda s: type(s).__name__)
def test_inertia_analytic_and_numeric(world, shape, extent, inside):
    mass = 2.5
    b = world.create_body(shape, mass=mass)
    num = mass * _numeric_inertia(inside, extent)
    np.testing.assert_allclose(b.inertia, num, rtol=0.03)
    np.testing.assert_allclose(b.inertia, shape.principal_inertia(mass), rtol=1e-6)
    assert b.mass == pytest.approx(mass)


def test_inertia_closed_forms():
    m = 3.0
    np.testing.assert_allclose(wb.Box((1, 2, 3)).principal_inertia(m), m / 3 * np.array([13, 10, 5]))
    np.testing.assert_allclose(wb.Sphere(2).principal_inertia(m), [0.4 * m * 4] * 3)
    c = wb.Cylinder(1, 2).principal_inertia(m)
    np.testing.assert_allclose(c, [m * (3 + 16) / 12, m / 2, m * (3 + 16) / 12])
    # a capsule with a tiny segment tends to a sphere
    np.testing.assert_allclose(wb.Capsule(1, 1e-6).principal_inertia(m), [0.4 * m] * 3, rtol=1e-4)


def test_static_body(world):
    g = world.create_body(wb.Box((50, 1, 50)), mass=0.0, position=(0, -1, 0))
    assert g.is_static and g.mass == 0.0
    np.testing.assert_array_equal(g.inertia, 0.0)
    for _ in range(10):
        world.step(1 / 60)
    np.testing.assert_allclose(g.position, (0, -1, 0))
    plane = world.create_body(wb.Plane((0, 2, 0), 0.5), mass=0)
    assert plane.shape.normal == (0.0, 1.0, 0.0)


def test_handle_properties(world):
    b = world.create_body(wb.Sphere(0.5), mass=2.0, color=(0.1, 0.2, 0.3), position=(1, 2, 3),
                          friction=0.3, restitution=0.4)
    np.testing.assert_allclose(b.position, (1, 2, 3))
    np.testing.assert_allclose(b.rotation, (0, 0, 0, 1))
    np.testing.assert_allclose(b.color, (0.1, 0.2, 0.3), rtol=1e-6)
    assert b.friction == pytest.approx(0.3) and b.restitution == pytest.approx(0.4)
    assert isinstance(b.shape, wb.Sphere) and not b.is_static
    b.linear_velocity = (1, 0, 0)
    b.angular_velocity = (0, 2, 0)
    b.friction = 0.9
    np.testing.assert_allclose(b.linear_velocity, (1, 0, 0))
    np.testing.assert_allclose(b.angular_velocity, (0, 2, 0))
    assert b.friction == pytest.approx(0.9)
    q = np.array([0, np.sin(0.3), 0, np.cos(0.3)])
    b.rotation = q
    np.testing.assert_allclose(b.rotation, q, atol=1e-7)


def test_generations_destroy_and_reuse(world):
    a = world.create_body(wb.Box((1, 1, 1)), mass=1.0)
    b = world.create_body(wb.Box((1, 1, 1)), mass=1.0, position=(5, 0, 0))
    world.destroy_body(a)
    with pytest.raises(wb.InvalidHandleError):
        a.position
    with pytest.raises(wb.InvalidHandleError):
        world.destroy_body(a)
    world.gravity = (0.0, 0.0, 0.0)
    world.step(1 / 60)  # a freed slot takes a new body once a step has run
    c = world.create_body(wb.Sphere(1), mass=1.0, position=(7, 0, 0))
    assert c.index == a.index and c.generation != a.generation  # slot reused, old handle still dead
    with pytest.raises(wb.InvalidHandleError):
        a.linear_velocity = (1, 0, 0)
    np.testing.assert_allclose(c.position, (7, 0, 0))
    np.testing.assert_allclose(b.position, (5, 0, 0))
    assert world.body_count == 2 and not a.is_valid and c.is_valid
    other = wb.World()
    with pytest.raises(wb.InvalidHandleError):
        other.destroy_body(b)
    with pytest.raises(wb.InvalidHandleError):
        other.get_positions([b])


def test_destroyed_body_stops_simulating(world):
    a = world.create_body(wb.Sphere(1), mass=1.0, position=(0, 10, 0))
    world.destroy_body(a)
    b = world.create_body(wb.Sphere(1), mass=0.0, position=(0, 3, 0))  # reuses the slot, static
    world.step(1 / 60)
    np.testing.assert_allclose(b.position, (0, 3, 0))
    np.testing.assert_allclose(b.linear_velocity, 0.0)


def test_growth_past_capacity_keeps_state(world):
    first = world.create_body(wb.Box((1, 1, 1)), mass=1.0, position=(1, 2, 3))
    first.linear_velocity = (0, 0, 4)
    cap0 = world.capacity
    n = cap0 * 3
    grid = np.stack([np.arange(n) % 16, np.full(n, 50.0), np.arange(n) // 16], 1) * [2.0, 1.0, 2.0]
    many = world.create_bodies(wb.Sphere(0.1), masses=1.0, positions=grid)
    assert world.capacity >= cap0 * 3 + 1
    np.testing.assert_allclose(first.position, (1, 2, 3))
    np.testing.assert_allclose(first.linear_velocity, (0, 0, 4))
    world.step(1 / 60)  # the graph is re-captured on the grown arrays
    assert first.position[2] > 3.0 and many[-1].position[1] < 50.0


def test_hundred_thousand_bodies():
    w = wb.World(gravity=(0, 0, 0))
    n = 100_000
    k = np.arange(n)
    pos = np.stack([k % 100, (k // 100) % 100, k // 10000], 1) * 2.0  # 2 m lattice: no contacts
    bodies = w.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0, positions=pos)
    assert len(bodies) == n and w.body_count == n
    v = np.tile([1.0, 0.0, 0.0], (n, 1))
    w.set_linear_velocities(bodies, v)
    w.step(1 / 60)
    np.testing.assert_allclose(w.get_positions(bodies), pos + [1 / 60, 0, 0], atol=1e-4)


def test_batch_access(world, rng):
    n = 50
    pos = rng.uniform(-5, 5, (n, 3))
    bodies = world.create_bodies(wb.Box((0.2, 0.2, 0.2)), masses=rng.uniform(1, 2, n), positions=pos,
                                 colors=(1, 0, 0))
    np.testing.assert_allclose(world.get_positions(bodies), pos, atol=1e-6)
    np.testing.assert_allclose(world.positions, pos, atol=1e-6)  # all live bodies, slot order
    new = rng.uniform(-5, 5, (n, 3))
    world.set_positions(bodies, new)
    np.testing.assert_allclose(world.get_positions(bodies), new, atol=1e-6)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    world.set_rotations(bodies, q)
    got = world.get_rotations(bodies)
    np.testing.assert_allclose(np.abs(np.sum(got * q, 1)), 1.0, atol=1e-6)
    world.set_linear_velocities(bodies, np.ones((n, 3)))
    world.set_angular_velocities(bodies, np.zeros((n, 3)))
    np.testing.assert_allclose(world.linear_velocities, 1.0)
    # subsets and single handles index the same storage
    np.testing.assert_allclose(world.get_positions(bodies[3:5]), new[3:5], atol=1e-6)
    np.testing.assert_allclose(bodies[7].position, new[7], atol=1e-6)


def test_batch_impulses_and_forces():
    w = wb.World(gravity=(0, 0, 0))
    bodies = w.create_bodies(wb.Sphere(1.0), masses=[1.0, 2.0], positions=[[0, 0, 0], [5, 0, 0]])
    w.apply_impulses(bodies, [[1, 0, 0], [1, 0, 0]])
    np.testing.assert_allclose(w.get_linear_velocities(bodies), [[1, 0, 0], [0.5, 0, 0]], atol=1e-6)
    # an off-centre impulse spins the body: Δω = I⁻¹ (r × J)
    s = w.create_body(wb.Sphere(1.0), mass=1.0, position=(0, 10, 0))
    s.apply_impulse((0, 0, 1), point=(1, 10, 0))
    np.testing.assert_allclose(s.angular_velocity, np.cross([1, 0, 0], [0, 0, 1]) / 0.4, atol=1e-5)
    # a force of 2 N on 1 kg for one fixed step of 1/60 s
    w.set_linear_velocities(bodies, np.zeros((2, 3)))
    w.apply_forces(bodies[:1], [[2.0, 0, 0]])
    w.step(1 / 60)
    assert bodies[0].linear_velocity[0] == pytest.approx(2.0 / 60, rel=1e-5)
    w.step(1 / 60)  # forces are cleared after each step() call, as in Bullet
    assert bodies[0].linear_velocity[0] == pytest.approx(2.0 / 60, rel=1e-5)
    w.apply_torques([s], [[0, 0.4, 0]])
    w.set_angular_velocities([s], [[0, 0, 0]])
    w.step(1 / 60)
    np.testing.assert_allclose(s.angular_velocity, [0, 1 / 60, 0], atol=1e-6)


BAD_VECTORS = [(1, 2), (1, 2, 3, 4), (np.nan, 0, 0), (np.inf, 0, 0), "abc", None]


@pytest.mark.parametrize("bad", BAD_VECTORS, ids=repr)
def test_bad_vectors_rejected_world_unchanged(world, bad):
    b = world.create_body(wb.Box((1, 1, 1)), mass=1.0, position=(1, 1, 1))
    n = world.body_count
    with pytest.raises(wb.InvalidArgumentError):
        world.create_body(wb.Box((1, 1, 1)), mass=1.0, position=bad)
    with pytest.raises(wb.InvalidArgumentError):
        b.position = bad
    with pytest.raises(wb.InvalidArgumentError):
        b.linear_velocity = bad
    with pytest.raises(wb.InvalidArgumentError):
        wb.World(gravity=bad)
    assert world.body_count == n
    np.testing.assert_allclose(b.position, (1, 1, 1))


def test_bad_quaternions(world):
    b = world.create_body(wb.Box((1, 1, 1)), mass=1.0)
    for q in [(0, 0, 0, 0), (0, 0, 0, 2), (1, 1, 1, 1), (0, 0, 1)]:
        with pytest.raises(wb.InvalidArgumentError):
            world.create_body(wb.Box((1, 1, 1)), mass=1.0, rotation=q)
        with pytest.raises(wb.InvalidArgumentError):
            b.rotation = q
    near = np.array([0, 0, 0, 1.0004])
    c = world.create_body(wb.Box((1, 1, 1)), mass=1.0, rotation=near)  # near-unit is normalised
    np.testing.assert_allclose(c.rotation, (0, 0, 0, 1), atol=1e-7)
    assert world.body_count == 2


def test_bad_mass_and_sizes(world):
    for make in [lambda: wb.Box((1, 0, 1)), lambda: wb.Box((1, -1, 1)), lambda: wb.Sphere(0),
                 lambda: wb.Sphere(-1), lambda: wb.Capsule(0.5, 0), lambda: wb.Cylinder(-1, 1),
                 lambda: wb.Plane((0, 0, 0)), lambda: wb.Sphere(np.nan)]:
        with pytest.raises(wb.InvalidArgumentError):
            make()
    with pytest.raises(wb.InvalidArgumentError):
        world.create_body(wb.Box((1, 1, 1)), mass=-1.0)
    with pytest.raises(wb.InvalidArgumentError):
        world.create_body(wb.Plane((0, 1, 0), 0), mass=1.0)
    with pytest.raises(wb.InvalidArgumentError):
        world.create_body("box", mass=1.0)
    with pytest.raises(wb.InvalidArgumentError):
        world.create_body(wb.Box((1, 1, 1)), mass=1.0, color=(2, 0, 0))
    assert world.body_count == 0


def test_bad_batches(world):
    bodies = world.create_bodies(wb.Box((1, 1, 1)), masses=1.0, positions=np.zeros((4, 3)))
    before = world.get_positions(bodies)
    for bad in [np.zeros((3, 3)), np.zeros((4, 2)), np.zeros(12), np.array([["a"] * 3] * 4),
                np.full((4, 3), np.nan)]:
        with pytest.raises(wb.InvalidArgumentError):
            world.set_positions(bodies, bad)
    with pytest.raises(wb.InvalidArgumentError):
        world.set_rotations(bodies, np.zeros((4, 4)))
    with pytest.raises(wb.InvalidArgumentError):
        world.create_bodies(wb.Box((1, 1, 1)), masses=[1.0, -1.0], positions=np.zeros((2, 3)))
    with pytest.raises(wb.InvalidArgumentError):
        world.create_bodies(wb.Box((1, 1, 1)), masses=[1.0, 2.0, 3.0], positions=np.zeros((2, 3)))
    with pytest.raises(wb.InvalidArgumentError):
        world.create_bodies([wb.Box((1, 1, 1))], masses=1.0, positions=np.zeros((2, 3)))
    with pytest.raises(wb.InvalidHandleError):
        world.set_positions(["not a body"], np.zeros((1, 3)))
    g = world.create_body(wb.Box((1, 1, 1)), mass=0.0)
    with pytest.raises(wb.InvalidArgumentError):
        g.linear_velocity = (1, 0, 0)
    assert world.body_count == 5
    np.testing.assert_allclose(world.get_positions(bodies), before)


def _angle_between(q0, q1):
    """Rotation angle [rad] between unit quaternions, row by row (sign-insensitive, linear in the
    angle, unlike 1 - |q0·q1|)."""
    d = np.clip(np.abs(np.sum(np.asarray(q0) * np.asarray(q1), axis=-1)), 0.0, 1.0)
    return 2.0 * np.arccos(d)


def test_batch_interpolated_poses_blend_the_last_two_steps(rng):
    """get_interpolated_positions/rotations: Bullet's latency interpolation for a batch, against
    closed forms (constant velocities, zero gravity: lerp of positions, slerp of rotations). The
    spin, 40 rad/s, turns a body 0.67 rad a step: a real slerp, not the nearly-equal lerp."""
    from reference import quat_mul, slerp

    w = wb.World(gravity=(0, 0, 0))
    n = 12
    v = rng.uniform(-3, 3, (n, 3))
    q0 = rng.normal(size=(n, 4))
    q0 /= np.linalg.norm(q0, axis=1, keepdims=True)
    bodies = w.create_bodies(wb.Sphere(0.2), masses=1.0, positions=rng.uniform(-20, 20, (n, 3)), rotations=q0)
    w.set_linear_velocities(bodies, v)
    spin = 40.0
    w.set_angular_velocities(bodies, np.tile([0.0, spin, 0.0], (n, 1)))  # spherical: ω stays constant
    x0 = w.get_positions(bodies)
    h = 1 / 60
    assert w.step(h + 0.3 * h) == 1  # one step, 0.3 of a step left over
    x1, q1 = w.get_positions(bodies), w.get_rotations(bodies)
    np.testing.assert_allclose(x1, x0 + v * h, atol=1e-5)
    np.testing.assert_allclose(w.get_interpolated_positions(bodies), x0 + 0.3 * (x1 - x0), atol=1e-5)
    # the rotation advanced by the spin: q1 = exp(ω h / 2) q0 about the world y axis
    turn = np.array([0.0, np.sin(spin * h / 2), 0.0, np.cos(spin * h / 2)])
    assert _angle_between(q1, [quat_mul(turn, q) for q in q0]).max() < 1e-3
    want = np.array([slerp(a, b, 0.3) for a, b in zip(q0, q1)])
    got = w.get_interpolated_rotations(bodies)
    assert _angle_between(got, want).max() < 1e-3  # 0.3 of the 0.67 rad turn
    assert _angle_between(got, q0).min() == pytest.approx(0.3 * spin * h, rel=2e-3)
    # the batch getters agree with the handles', and cover a subset in its order
    np.testing.assert_allclose(w.get_interpolated_positions([bodies[5], bodies[2]]),
                               [bodies[5].interpolated_position, bodies[2].interpolated_position])


def test_apply_torque_on_a_rotated_box_turns_it_about_the_world_axis():
    """Body.apply_torque: a world-frame torque on a box at rest, turned 30° about z, for one step:
    Δω = h · R I⁻¹ Rᵀ τ (the gyroscopic term vanishes at rest)."""
    from reference import rotation_matrix

    w = wb.World(gravity=(0, 0, 0))
    half = np.array([0.1, 0.3, 0.6])
    q = np.array([0.0, 0.0, np.sin(np.pi / 12), np.cos(np.pi / 12)])
    box = w.create_body(wb.Box(half), mass=2.0, rotation=q)
    i_body = 2.0 / 3.0 * np.array([half[1] ** 2 + half[2] ** 2, half[0] ** 2 + half[2] ** 2,
                                   half[0] ** 2 + half[1] ** 2])
    tau = np.array([0.02, 0.01, 0.0])
    box.apply_torque(tau)
    w.step(1 / 60)
    R = rotation_matrix(q)
    want = (R @ np.diag(1.0 / i_body) @ R.T) @ tau / 60
    np.testing.assert_allclose(box.angular_velocity, want, rtol=2e-3, atol=1e-7)
    # through one step() only, as forces: the next step keeps ω (|L| conserved, torque-free)
    L = np.linalg.norm(rotation_matrix(box.rotation) @ np.diag(i_body) @ rotation_matrix(box.rotation).T
                       @ box.angular_velocity)
    w.step(1 / 60)
    R2 = rotation_matrix(box.rotation)
    L2 = np.linalg.norm(R2 @ np.diag(i_body) @ R2.T @ box.angular_velocity)
    assert L2 == pytest.approx(L, rel=1e-4) and L == pytest.approx(np.linalg.norm(tau) / 60, rel=2e-3)


def test_destroy_bodies_removes_a_batch_and_the_stack_above_falls():
    w = wb.World()
    t = wb.scenes.tower(w, 5)
    for _ in range(180):
        w.step(1 / 60)
    assert w.awake_count == 0
    boxes = list(t.dynamic)
    n0 = w.body_count
    w.destroy_bodies([boxes[1], boxes[3]])
    assert w.body_count == n0 - 2
    for b in (boxes[1], boxes[3]):
        assert not b.is_valid
        with pytest.raises(wb.InvalidHandleError):
            b.position
    with pytest.raises(wb.InvalidArgumentError):
        w.destroy_bodies([boxes[0], boxes[0]])  # listed twice: nothing destroyed
    assert w.body_count == n0 - 2 and boxes[0].is_valid
    gone = [boxes[1].index, boxes[3].index]
    assert not np.isin(w.contacts().body_a, gone).any() and not np.isin(w.contacts().body_b, gone).any()
    for _ in range(120):
        w.step(1 / 60)
    # the rest closes the gaps: boxes 0, 2, 4 stand as a tower of 3 unit boxes
    y = np.array([boxes[k].position[1] for k in (0, 2, 4)])
    np.testing.assert_allclose(y, [0.5, 1.5, 2.5], atol=0.01)
    # a 1 m drop onto a box shifts the landers sideways a little (measured ≤ 1.5 cm)
    np.testing.assert_allclose([boxes[k].position[0] for k in (0, 2, 4)], 0.0, atol=0.04)


def test_create_body_writes_the_rows_create_bodies_writes():
    """create_body takes its own one-body path (plain numbers, element writes): every stored field
    of its body equals, bit for bit, what create_bodies stores for the same arguments, for a
    dynamic body (a near-unit rotation renormalised, restitution, filters given) and a static one."""
    cases = [
        dict(shape=wb.Capsule(0.3, 0.7), mass=2.5, position=(1.0, 2.0, -3.0), rotation=(0.0, 0.6, 0.0, 0.8002),
             color=(0.1, 0.2, 0.3), friction=0.4, restitution=0.3, linear_velocity=(1.0, -2.0, 0.5),
             angular_velocity=(0.0, 3.0, 0.0), collision_group=4, collision_mask=-1 ^ 8),
        dict(shape=wb.Box((1.0, 0.25, 2.0)), mass=0.0, position=(0.0, -0.25, 0.0), rotation=(0, 0, 0, 1),
             color=(0.5, 0.5, 0.5), friction=1.0, restitution=0.0, linear_velocity=(0, 0, 0),
             angular_velocity=(0, 0, 0), collision_group=None, collision_mask=None),
    ]
    for kw in cases:
        one, many = wb.World(), wb.World()
        a = one.create_body(**kw)
        b = many.create_bodies(kw["shape"], kw["mass"], [kw["position"]], rotations=[kw["rotation"]],
                               colors=[kw["color"]], friction=kw["friction"], restitution=kw["restitution"],
                               linear_velocities=[kw["linear_velocity"]],
                               angular_velocities=[kw["angular_velocity"]], collision_group=kw["collision_group"],
                               collision_mask=kw["collision_mask"])[0]
        assert a.index == b.index and a.generation == b.generation
        for name, arr in one.bodies_storage.arrays.items():
            np.testing.assert_array_equal(arr.numpy()[a.index], many.bodies_storage.arrays[name].numpy()[b.index],
                                          err_msg=name)
        for _ in range(3):  # and they move alike
            one.step(1 / 60)
            many.step(1 / 60)
        np.testing.assert_array_equal(a.position, b.position)


def test_a_static_body_given_a_velocity_is_refused():
    """A velocity on a mass-0 body would be dropped (it cannot move): it is refused by name, in
    the one-body and the batch call, and nothing is created."""
    w = wb.World()
    box = wb.Box((0.5, 0.5, 0.5))
    with pytest.raises(wb.InvalidArgumentError, match="static body .* cannot be given a velocity"):
        w.create_body(box, mass=0.0, linear_velocity=(1.0, 0.0, 0.0))
    with pytest.raises(wb.InvalidArgumentError, match="static body .* cannot be given a velocity"):
        w.create_body(box, mass=0.0, angular_velocity=(0.0, 0.0, 2.0))
    with pytest.raises(wb.InvalidArgumentError, match="body 1 has linear velocity"):
        w.create_bodies(box, [1.0, 0.0], np.zeros((2, 3)), linear_velocities=[(1, 0, 0), (0, 3, 0)])
    assert w.body_count == 0
    s = w.create_bodies(box, [1.0, 0.0], np.zeros((2, 3)), linear_velocities=[(1, 0, 0), (0, 0, 0)])
    np.testing.assert_array_equal(s[0].linear_velocity, [1, 0, 0])


def test_one_body_create_and_destroy_recycle_their_slot_cleanly():
    """create_body / destroy_body alternating (their one-body paths) in a stepped world: the
    destroyed body's slot comes back after a step with nothing of the old body in it (a spinning
    2 kg sphere and a resting 1 kg box take turns in it: each reads back its own velocities, mass,
    inertia and shape), the generation moves on, and the resting world stays where it was."""
    w = wb.World()
    scene = wb.scenes.tower(w, 3)
    for _ in range(5):
        w.step(1 / 60)
    rest = w.get_positions(scene.dynamic)
    kinds = [(wb.Sphere(0.3), 2.0, (1.0, 0.0, 0.0), (0.0, 7.0, 0.0)),
             (wb.Box((0.2, 0.2, 0.2)), 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))]
    seen = {}
    for k in range(6):
        shape, mass, v, spin = kinds[k % 2]
        b = w.create_body(shape, mass=mass, position=(5.0, 1.0, 0.0), linear_velocity=v, angular_velocity=spin)
        assert b.generation > seen.get(b.index, -1)
        seen[b.index] = b.generation
        np.testing.assert_array_equal(b.linear_velocity, v)
        np.testing.assert_array_equal(b.angular_velocity, spin)
        assert b.mass == mass
        np.testing.assert_allclose(w.bodies_storage.arrays["inertia"].numpy()[b.index],
                                   shape.principal_inertia(mass), rtol=1e-6)
        assert w.bodies_storage.arrays["shape_type"].numpy()[b.index] == shape.type_id
        w.step(1 / 60)
        w.destroy_body(b)
        w.step(1 / 60)
    assert len(seen) <= 2  # the slot is reused once the pair history no longer names it
    np.testing.assert_allclose(w.get_positions(scene.dynamic), rest, atol=2e-3)


def _everything_a_destroy_meets():
    """A world whose bodies are in each state destroy_body handles: 16 sleeping towers of 3 on a
    static box, one tower woken and flagged WANTS_DEACTIVATION, a ball in flight, 70 spheres
    resting on a second static box (more pairs than the one-body kernel takes), and a static
    box under 20 sleeping one-box islands (more islands than it wakes)."""
    w = wb.World()
    scene = wb.scenes.islands(w, 4, 3)
    pad = w.create_body(wb.Box((4.0, 0.5, 4.0)), mass=0.0, position=(30.0, -0.5, 0.0))
    g = np.stack(np.meshgrid(np.arange(10), np.arange(7), indexing="ij"), -1).reshape(-1, 2)
    balls = w.create_bodies(wb.Sphere(0.2), 1.0, np.c_[26.5 + 0.8 * g[:, 0], np.full(70, 0.2), -2.5 + 0.8 * g[:, 1]])
    shelf = w.create_body(wb.Box((6.0, 0.5, 1.0)), mass=0.0, position=(0.0, -0.5, 40.0))
    cubes = w.create_bodies(wb.Box((0.2, 0.2, 0.2)), 1.0, np.c_[-5.7 + 0.6 * np.arange(20), np.full(20, 0.2),
                                                                np.full(20, 40.0)])
    for _ in range(200):
        w.step(1 / 60)
    assert w.awake_count == 0
    tower = list(scene.dynamic)[:3]
    w.set_activation_states(tower, wb.WANTS_DEACTIVATION)
    flying = w.create_body(wb.Sphere(0.3), 1.0, position=(0.0, 20.0, 20.0), linear_velocity=(1.0, 0.0, 0.0))
    return w, {"ground": scene.static[0], "sleeping middle": list(scene.dynamic)[7],
               "wanting bottom": tower[0], "flying": flying, "pad of 70": pad, "ball": list(balls)[33],
               "shelf of 20 islands": shelf, "cube": list(cubes)[4]}


def _destroy_state(w):
    st = w.bodies_storage
    host = st.state_host()
    host["shapes"] = [type(s).__name__ for s in host["shapes"]]
    del host["hulls"], host["compounds"]
    return ({name: a.numpy().copy() for name, a in st.arrays.items()},
            w.contacts_buffers.manifold_point_count.numpy().copy(), w.awake_count, host)


@pytest.mark.parametrize("which", ["ground", "sleeping middle", "wanting bottom", "flying", "pad of 70", "ball",
                                   "shelf of 20 islands", "cube"])
def test_destroy_body_one_body_kernel_matches_the_batch_path(monkeypatch, which):
    """destroy_body's one-body kernel (bodies.destroy_one: the waking, the pairs' points and the
    free row in one replayed launch) leaves every buffer as the batch path does, bit for bit, and
    the two worlds step on alike; where it cannot (too many pairs or islands) it changes nothing
    and hands over."""
    from warpbody import bodies

    fast, cases = _everything_a_destroy_meets()
    batch, cases_b = _everything_a_destroy_meets()
    for a, b in zip(_destroy_state(fast)[0].values(), _destroy_state(batch)[0].values()):
        np.testing.assert_array_equal(a, b)
    took = []
    real = bodies.destroy_one
    monkeypatch.setattr(bodies, "destroy_one", lambda w, i: took.append(real(w, i)) or took[-1])
    fast.destroy_body(cases[which])
    assert took == [which not in ("pad of 70", "shelf of 20 islands")]
    monkeypatch.setattr(bodies, "destroy_one", lambda w, i: False)
    batch.destroy_body(cases_b[which])
    for s_fast, s_batch in zip(_destroy_state(fast), _destroy_state(batch)):
        if isinstance(s_fast, dict):
            assert s_fast.keys() == s_batch.keys()
            for name in s_fast:
                np.testing.assert_array_equal(s_fast[name], s_batch[name], err_msg=name)
        else:
            np.testing.assert_array_equal(s_fast, s_batch)
    if which in ("ground", "sleeping middle", "wanting bottom", "pad of 70", "shelf of 20 islands"):
        assert fast.awake_count > 0  # what rested on it woke (not only the same as the batch path)
    for _ in range(20):
        fast.step(1 / 60)
        batch.step(1 / 60)
    np.testing.assert_array_equal(fast.bodies_storage.position.numpy(), batch.bodies_storage.position.numpy())
