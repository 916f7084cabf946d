"""Activation states and debug-draw modes as enums (issue 15): Bullet's values, printed and refused
by name; the kernels keep plain int constants of the same values."""

import numpy as np
import pytest

import warpbody as wb
from warpbody.kernels import debug_draw as debug_draw_kernels
from warpbody.kernels import island as island_kernels

BULLET_STATES = {"ACTIVE_TAG": 1, "ISLAND_SLEEPING": 2, "WANTS_DEACTIVATION": 3, "DISABLE_DEACTIVATION": 4,
                 "DISABLE_SIMULATION": 5}
BULLET_MODES = {"DBG_NO_DEBUG": 0, "DBG_DRAW_WIREFRAME": 1, "DBG_DRAW_AABB": 2, "DBG_DRAW_CONTACT_POINTS": 8,
                "DBG_NO_DEACTIVATION": 16, "DBG_DRAW_CONSTRAINTS": 2048, "DBG_DRAW_CONSTRAINT_LIMITS": 4096,
                "DBG_DRAW_NORMALS": 16384, "DBG_DRAW_FRAMES": 32768}


def test_activation_states_are_an_int_enum_with_bullets_values():
    assert {s.name: int(s) for s in wb.ActivationState} == BULLET_STATES  # the alias is not listed
    for name, value in BULLET_STATES.items():
        member = getattr(wb, name)
        assert member is wb.ActivationState[name] and member == value and isinstance(member, int)
        # the kernels' constants are plain ints of the same value
        k = getattr(island_kernels, name)
        assert type(k) is int and k == value
        assert getattr(debug_draw_kernels, name) == value
    assert wb.ACTIVE is wb.ACTIVE_TAG is wb.ActivationState.ACTIVE
    assert wb.ActivationState(3) is wb.WANTS_DEACTIVATION


def test_activation_states_print_by_name():
    assert str(wb.ACTIVE_TAG) == "ACTIVE_TAG"
    assert repr(wb.ISLAND_SLEEPING) == "<ActivationState.ISLAND_SLEEPING: 2>"
    assert f"{wb.WANTS_DEACTIVATION}" == "WANTS_DEACTIVATION"
    assert f"{wb.DISABLE_SIMULATION:d}" == "5" and f"{wb.DISABLE_DEACTIVATION:>22}".strip() == "DISABLE_DEACTIVATION"
    assert str(wb.ACTIVE) == "ACTIVE_TAG"


def test_a_body_reports_its_state_as_a_member():
    w = wb.World(gravity=(0, 0, 0))
    ground = w.create_body(wb.Box((5, 0.5, 5)), mass=0.0, position=(0, -2, 0))
    b = w.create_body(wb.Sphere(0.5), mass=1.0)
    s = b.activation_state
    assert s is wb.ACTIVE_TAG and s.name == "ACTIVE_TAG" and str(s) == "ACTIVE_TAG"
    assert f"box is {s}" == "box is ACTIVE_TAG"
    assert ground.activation_state is wb.ISLAND_SLEEPING  # static: as Bullet's addRigidBody sets it
    for state in wb.ActivationState:
        b.activation_state = state
        assert b.activation_state is state
    b.activation_state = 4  # the int value is accepted too
    assert b.activation_state is wb.DISABLE_DEACTIVATION
    b.activation_state = np.int32(1)
    assert b.activation_state is wb.ACTIVE_TAG
    # the batch getter stays an int array; it compares with the members, which name its values
    states = w.get_activation_states()
    assert states.dtype.kind == "i" and states.tolist() == [wb.ISLAND_SLEEPING, wb.ACTIVE_TAG]
    assert [wb.ActivationState(v).name for v in states] == ["ISLAND_SLEEPING", "ACTIVE_TAG"]


@pytest.mark.parametrize("bad", ["sleep", "ISLAND_SLEEPING", True, False, 9, 0, -1, None, 2.5, [1]])
def test_a_bad_activation_state_is_refused_by_name(bad):
    w = wb.World(gravity=(0, 0, 0))
    b = w.create_body(wb.Sphere(0.5), mass=1.0)
    with pytest.raises(wb.InvalidArgumentError) as e:
        b.activation_state = bad
    msg = str(e.value)
    assert "ACTIVE_TAG" in msg and "ISLAND_SLEEPING" in msg and "DISABLE_SIMULATION" in msg  # by name
    assert repr(bad) in msg
    with pytest.raises(wb.InvalidArgumentError):
        w.set_activation_states([b], bad)
    assert b.activation_state is wb.ACTIVE_TAG  # unchanged


def test_debug_draw_modes_are_an_int_flag_with_bullets_values():
    assert {m.name: int(m) for m in wb.DebugDrawModes.__members__.values()} == BULLET_MODES
    for name, value in BULLET_MODES.items():
        member = getattr(wb, name)
        assert member is wb.DebugDrawModes[name] and member == value and isinstance(member, int)
    for name in ("DBG_DRAW_WIREFRAME", "DBG_DRAW_AABB", "DBG_DRAW_CONTACT_POINTS", "DBG_DRAW_NORMALS",
                 "DBG_DRAW_FRAMES"):
        k = getattr(debug_draw_kernels, name)
        assert type(k) is int and k == BULLET_MODES[name]
    both = wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_AABB
    assert isinstance(both, wb.DebugDrawModes) and both == 3
    assert str(both) == "DBG_DRAW_WIREFRAME|DBG_DRAW_AABB" and f"{both}" == str(both) and f"{both:d}" == "3"
    assert str(wb.DBG_NO_DEBUG) == "DBG_NO_DEBUG" and str(wb.DBG_DRAW_FRAMES) == "DBG_DRAW_FRAMES"
    assert "DBG_DRAW_WIREFRAME" in repr(both) and "DBG_DRAW_AABB" in repr(both)


def _world():
    w = wb.World()
    wb.scenes.ground(w)
    w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0, 0.5, 0))
    w.step(1 / 60)
    return w


def test_a_flag_combination_round_trips_and_draws_as_its_int():
    w = _world()
    mode = wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_AABB
    w.set_debug_mode(mode)
    assert w.get_debug_mode() == mode
    assert str(wb.DebugDrawModes(w.get_debug_mode())) == "DBG_DRAW_WIREFRAME|DBG_DRAW_AABB"
    w.toggle_debug_flag(wb.DBG_DRAW_AABB)
    assert w.get_debug_mode() == wb.DBG_DRAW_WIREFRAME
    w.set_debug_mode(3)  # the plain int is the same mode
    assert w.get_debug_mode() == mode
    # the flags reach the kernels as the plain int: the same lines either way
    for flags in (mode, wb.DBG_DRAW_CONTACT_POINTS | wb.DBG_DRAW_FRAMES, wb.DBG_DRAW_NORMALS):
        a, b = w.debug_lines(flags), w.debug_lines(int(flags))
        assert len(a[0]) > 0
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("bad, says", [
    (wb.DBG_DRAW_WIREFRAME | 4, "4 (Bullet's DBG_DrawFeaturesText"),
    (64, "DBG_DrawText"),
    (1 << 16, "65536"),
    (-1, "negative"),
    (1.0, "float"),
    ("1", "str"),
    (True, "bool"),
    ([1], "list"),
])
def test_a_bad_debug_mode_is_refused_by_name(bad, says):
    w = _world()
    w.set_debug_mode(wb.DBG_DRAW_WIREFRAME)
    for call in (w.set_debug_mode, w.debug_lines, w.toggle_debug_flag):
        with pytest.raises(wb.InvalidArgumentError) as e:
            call(bad)
        msg = str(e.value)
        assert says in msg and "DBG_DRAW_WIREFRAME (1)" in msg and "DBG_DRAW_FRAMES (32768)" in msg
    assert w.get_debug_mode() == wb.DBG_DRAW_WIREFRAME  # unchanged
