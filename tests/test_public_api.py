"""One table walks every public function and property with bad input (issue 17): NaN, ±inf, values
beyond float32, complex numbers and arrays, wrong types, wrong shapes, stale, forged and foreign
handles, constraints of another world, wrong-type handles.

The rule it checks, case by case: the call raises one of warpbody's own exceptions
(``wb.WarpbodyError``: ``InvalidArgumentError`` / ``InvalidHandleError``; never a bare ValueError,
TypeError, KeyError, IndexError, AttributeError, nor a numpy warning on the way: warnings are
errors here), its message names the argument, and everything a call could change is as it was:
every body and joint buffer of each world, the state hash, body count, capacity, handle
validity, the constraints and their parameters, the debug mode, the clock, the cameras, the
picker, the application, the log level (``fingerprint``).

The table (``TABLE``) has one entry per public callable or property: ``T(key, call, arg=(good,
bads[, says]))``. ``call(ctx, **args)`` makes the call with good values for every argument but
the one under test. ``bads`` are the generators below (by kind: ``scalar()``, ``vec3()``,
``handles()``, ...), with the entry's own extra values (a range's ends). ``says`` lists the words
of which the message must hold one (default: the argument's name).

Completeness (``test_every_public_name_has_a_table_entry``): every name of ``wb.__all__`` and of
``wb.scenes``, every public method, property (getter and setter), slot attribute and value-taking
operator (``__getitem__``, ``__mul__``, ``__rmul__``) of each class there, and every public
instance attribute of a sample instance, has a ``TABLE`` entry or an explicit entry of
``NO_VALUE`` (no value argument; the reason says why) or ``ATTRIBUTES`` (a plain attribute; the
reason says why it is not validated). New API must be added to one of them. A member is keyed on
the class that defines it (a preset constraint's ``set_limit`` is ``Generic6DofConstraint``'s);
each class has its own constructor key (``HingeConstraint()``).

``OWNER_FIXES`` marks (strict xfail) the cases whose fix belongs to a file this table's change
could not edit, with the fix; the day it lands, the mark must go. A value a reader might expect
among the bad ones but that is documented as valid is left out, with the entry's ``_note``.

Cases share worlds (``ctx``, built once and rebuilt only after a case changed something), so the
5000-odd cases run in about 30 s.
"""

import enum
import inspect
import math
import os
import re
import warnings

import numpy as np
import pytest

import warpbody as wb

BOX = wb.Box((0.5, 0.5, 0.5))
nan, inf = math.nan, math.inf


# ---- bad values, by kind ---------------------------------------------------------------------
class C:
    """A value made from the context (handles, constraints, files)."""

    def __init__(self, make):
        self.make = make


def _value(v, x):
    return v.make(x) if isinstance(v, C) else v


def _drop(bads, *labels):
    return [b for b in bads if b[0] not in labels]


NON_FINITE = [("nan", nan), ("+inf", inf), ("-inf", -inf), ("1e39", 1e39), ("-1e39", -1e39)]
NOT_A_NUMBER = [("str", "1"), ("object", object()), ("None", None), ("bool", True), ("np.bool_", np.bool_(True)),
                ("complex", 1 + 2j), ("np.complex128", np.complex128(1.0)), ("list", [1.0, 2.0]),
                ("array", np.array([1.0, 2.0])), ("1-element list", [1.0])]


def scalar(*extra, none_ok=False, inf_ok=False, arrays_ok=False):
    """One real number: non-finite and float32-overflowing values, wrong types, arrays."""
    bads = NON_FINITE + NOT_A_NUMBER + list(extra)
    if none_ok:
        bads = _drop(bads, "None")
    if inf_ok:
        bads = _drop(bads, "+inf")
    if arrays_ok:
        bads = _drop(bads, "list", "array", "1-element list")
    return bads


def integer(*extra, none_ok=False):
    bads = [("nan", nan), ("inf", inf), ("1.5", 1.5), ("str", "1"), ("None", None), ("bool", True),
            ("complex", 1 + 0j), ("object", object()), ("list", [1]), ("array", np.array([1, 2])),
            ("1e39", 1e39)] + list(extra)
    return _drop(bads, "None") if none_ok else bads


def flag(none_ok=False):
    """A bool: never read as truthy (``"no"`` is not True)."""
    bads = [("str", "no"), ("empty str", ""), ("None", None), ("object", object()), ("int 2", 2), ("float", 0.5),
            ("nan", nan), ("array", np.array([True, False])), ("list", [True])]
    return _drop(bads, "None") if none_ok else bads


def choice(*extra, none_ok=False):
    bads = [("unknown", "nope"), ("empty", ""), ("None", None), ("int", 5), ("object", object()),
            ("list", ["x"]), ("bytes", b"x")] + list(extra)
    return _drop(bads, "None") if none_ok else bads


def vec(n, *extra, none_ok=False, rows_ok=False):
    """n real components (3: a vector, 4: a quaternion)."""
    z = [0.0] * n
    bads = [("nan", [nan] + z[1:]), ("+inf", z[:1] + [inf] + z[2:]), ("-inf", z[:-1] + [-inf]),
            ("1e39", [1e39] + z[1:]), ("complex", [1 + 2j] + z[1:]), ("complex array", np.ones(n, complex)),
            ("str", "abc"), ("strs", ["1"] * n), ("object", object()), ("None", None), ("bools", [True] * n),
            (f"shape ({n - 1},)", z[1:]), (f"shape ({n + 1},)", z + [0.0]), ("0-d", 1.0),
            ("ragged", [[1.0, 2.0], [3.0]]), (f"shape (1, {n})", [z]), ("object array", np.array(z, dtype=object))]
    bads += list(extra)
    if none_ok:
        bads = _drop(bads, "None")
    if rows_ok:
        bads = _drop(bads, f"shape (1, {n})", "0-d")
    return bads


def vec3(*extra, **kw):
    return vec(3, *extra, **kw)


def quat(*extra, **kw):
    return vec(4, ("zero", [0.0] * 4), ("norm 2", [0.0, 0.0, 0.0, 2.0]), *extra, **kw)


def batch(n, width, *extra, none_ok=False):
    """(n, width) real arrays: non-finite rows, other dtypes, other shapes."""
    good = np.zeros((n, width))

    def row(v):
        a = good.copy()
        a[-1, 0] = v
        return a

    bads = [("nan row", row(nan)), ("+inf row", row(inf)), ("-inf row", row(-inf)), ("1e39 row", row(1e39)),
            ("complex", good + 1j), ("strings", np.full((n, width), "1")), ("objects", good.astype(object)),
            ("bools", np.ones((n, width), bool)), (f"({n}, {width - 1})", np.zeros((n, width - 1))),
            (f"({n}, {width + 1})", np.zeros((n, width + 1))), (f"({n + 1}, {width})", np.zeros((n + 1, width))),
            (f"({width},)", np.zeros(width)), ("0-d", 1.0), ("ragged", [[0.0] * width] * (n - 1) + [[0.0]]),
            ("str", "abc"), ("object", object()), ("None", None)] + list(extra)
    return _drop(bads, "None") if none_ok else bads


def per_body(n, *extra, none_ok=False):
    """One number for all n bodies, or n of them."""
    return scalar(*extra, none_ok=none_ok, arrays_ok=True) + [
        (f"({n + 1},)", np.ones(n + 1)), (f"({n}, 3)", np.ones((n, 3))), ("complex array", np.ones(n, complex)),
        ("nan in array", np.r_[np.ones(n - 1), nan]), ("1e39 in array", np.r_[np.ones(n - 1), 1e39]),
        ("str array", np.full(n, "1")), ("ragged", [[1.0], [1.0, 2.0]])]


def filter_bits(*extra, none_ok=False):
    bads = [("1.5", 1.5), ("2**40", 2 ** 40), ("-2**40", -2 ** 40), ("str", "x"), ("bool", True), ("nan", nan),
            ("inf", inf), ("complex", 1 + 0j), ("object", object()), ("array", np.array([1, 2])), ("None", None)]
    return _drop(bads + list(extra), "None") if none_ok else bads + list(extra)


def _other(name):
    return C(lambda x: getattr(x, name))


STALE = ("stale", _other("stale"))
FOREIGN = ("foreign", _other("ob"))
FORGED = [("forged slot", C(lambda x: wb.Body(x.w, 999, 0))),
          ("forged generation", C(lambda x: wb.Body(x.w, x.b[0].index, x.b[0].generation + 7)))]
HANDLE_WORDS = ("body", "bodies", "handle", "handles")


def handles(*extra, none_ok=True):
    """The ``bodies`` of a batch call (None: every live body)."""
    bads = [STALE, ("list with stale", C(lambda x: [x.b[0], x.stale])), FOREIGN, ("foreign BodyArray", _other("oarr")),
            ("list with foreign", C(lambda x: [x.b[0], x.ob])), *FORGED, ("str", "x"), ("int", 5), ("float", 1.5),
            ("object", object()), ("constraint", _other("c")), ("list with str", C(lambda x: [x.b[0], "x"])),
            ("slot array", np.array([0, 1])), ("dict", {}), ("set", C(lambda x: {x.b[0]})), ("bool", True),
            ("None", None), ("camera", _other("cam"))] + list(extra)
    return _drop(bads, "None") if none_ok else bads


def body(*extra, none_ok=False):
    """One handle."""
    bads = [STALE, FOREIGN, *FORGED, ("str", "x"), ("None", None), ("int", 5), ("object", object()),
            ("constraint", _other("c")), ("BodyArray", _other("b")), ("list", C(lambda x: [x.b[0]])),
            ("camera", _other("cam"))] + list(extra)
    return _drop(bads, "None") if none_ok else bads


SELF_BODY = [STALE, *FORGED]  # the handle a Body member is called on
BODY_A = _drop(body(), "foreign")  # a constraint's first body: one of another world makes that world's constraint


def constraint(*extra):
    return [("str", "x"), ("None", None), ("body", C(lambda x: x.b[0])), ("object", object()), ("int", 5),
            ("another world's", _other("oc")), ("on another world's bodies", _other("ofree")),
            ("class", wb.FixedConstraint)] + list(extra)


def camera(none_ok=False):
    bads = [("str", "x"), ("None", None), ("object", object()), ("transform", wb.Transform()), ("int", 5),
            ("class", wb.Camera)]
    return _drop(bads, "None") if none_ok else bads


def world():
    return [("str", "x"), ("None", None), ("object", object()), ("camera", _other("cam")), ("int", 5),
            ("class", wb.World)]


def shape():
    return [("str", "box"), ("None", None), ("object", object()), ("base Shape", wb.Shape()), ("class", wb.Box),
            ("int", 5), ("tuple", (0.5, 0.5, 0.5))]


def transform(none_ok=False):
    bads = [("str", "x"), ("tuple", (0.0, 0.0, 0.0)), ("object", object()), ("int", 5), ("class", wb.Transform),
            ("None", None), ("body", C(lambda x: x.b[0]))]
    return _drop(bads, "None") if none_ok else bads


def mode(none_ok=False):
    bads = [("str", "wireframe"), ("float", 2.5), ("negative", -1), ("bool", True), ("None", None),
            ("unknown bit", 1 << 20), ("nan", nan), ("array", np.array([1])), ("object", object())]
    return _drop(bads, "None") if none_ok else bads


def state():
    return [("7", 7), ("0", 0), ("bool", True), ("str", "ACTIVE_TAG"), ("float", 1.0), ("None", None),
            ("array", np.array([1, 2])), ("nan", nan), ("object", object())]


def path_out(*extra):
    """A file to write."""
    return [("None", None), ("int", 5), ("object", object()), ("float", 1.5),
            ("missing folder", C(lambda x: os.path.join(x.tmp, "no", "such", "folder", "f.out")))] + list(extra)


def path_in(*extra):
    """A file to read."""
    return [("None", None), ("int", 5), ("object", object()), ("missing", C(lambda x: os.path.join(x.tmp, "none.x"))),
            ("folder", C(lambda x: x.tmp)), ("text file", C(lambda x: x.text_file))] + list(extra)


def device():
    return [("unknown", "nope"), ("int", 5), ("object", object()), ("cuda:99", "cuda:99"), ("list", ["cpu"])]


def pixel_scalar(*extra):
    return scalar(*extra)


# ---- the table ---------------------------------------------------------------------------------
class Arg:
    def __init__(self, good, bads, says=None):
        self.good, self.bads, self.says = good, bads, says


class Entry:
    def __init__(self, key, call, args, note=""):
        self.key, self.call, self.args, self.note = key, call, args, note


TABLE = []


def T(_key, _call, _note="", **args):
    """An entry: ``_call(ctx, **args)``; each argument ``(good, bads)`` or ``(good, bads, says)``;
    ``_note`` says why a value a reader might expect among the bad ones is valid."""
    TABLE.append(Entry(_key, _call, {k: v if isinstance(v, Arg) else Arg(*v) for k, v in args.items()}, _note))


def setter(obj, name):
    """``call`` of a property setter: ``obj(ctx).name = value``."""
    return lambda x, value: setattr(obj(x), name, value)


SELF = (C(lambda x: x.b[1]), SELF_BODY, HANDLE_WORDS)
G3 = (0.0, 0.0, 0.0)
Q0 = (0.0, 0.0, 0.0, 1.0)
FAR = ("2e18", (2e18, 0.0, 0.0))  # beyond wb.validation.MAX_LENGTH / MAX_SPEED
NEG = ("-1", -1.0)
ZERO = ("0", 0.0)
W = lambda x: x.w  # noqa: E731

# -- World ---------------------------------------------------------------------------------------
T("World()", lambda x, **kw: wb.World(**kw),
  gravity=(G3, vec3()), device=("cpu", device()), solver_substeps=(8, integer(("0", 0), ("-1", -1))),
  use_graph=(None, flag(none_ok=True)), initial_capacity=(4, integer(("0", 0), ("-1", -1))),
  sleeping=(True, flag()), on_non_finite=("raise", choice(("upper case", "RAISE"))),
  worlds=(1, integer(("0", 0), ("-1", -1), ("2**21", 2 ** 21))))
T("World.step", lambda x, dt, max_substeps, fixed_dt: x.w.step(dt, max_substeps, fixed_dt),
  dt=(1 / 60, scalar(NEG)), max_substeps=(1, integer(("-1", -1))), fixed_dt=(1 / 60, scalar(ZERO, NEG)))
T("World.profile_step", lambda x, dt: x.w.profile_step(dt), dt=(1 / 60, scalar(ZERO, NEG)))
T("World.gravity=", setter(W, "gravity"), value=(G3, vec3(), ("gravity",)))
T("World.solver_iterations=", setter(W, "solver_iterations"),
  value=(2, integer(("0", 0), ("-1", -1)), ("solver_iterations",)))
T("World.deactivation_time=", setter(W, "deactivation_time"), value=(2.0, scalar(NEG), ("deactivation_time",)))
T("World.sleeping=", setter(W, "sleeping"), value=(True, flag(), ("sleeping",)))
T("World.on_non_finite=", setter(W, "on_non_finite"), value=("raise", choice(), ("on_non_finite",)))
T("World.save", lambda x, path: x.w.save(path), path=(C(lambda x: os.path.join(x.tmp, "s.npz")), path_out()))
T("World.restore_state", lambda x, snapshot: x.w.restore_state(snapshot),
  snapshot=(C(lambda x: x.snap), [("None", None), ("int", 5), ("object", object()),
                                  ("another world's", C(lambda x: x.osnap)),
                                  ("missing file", C(lambda x: os.path.join(x.tmp, "none.npz"))),
                                  ("text file", C(lambda x: x.text_file)), ("folder", C(lambda x: x.tmp))],
            ("snapshot", "file", "restore_state")))
T("World.set_debug_mode", lambda x, mode: x.w.set_debug_mode(mode), mode=(1, mode(), ("debug mode",)))
T("World.toggle_debug_flag", lambda x, flag: x.w.toggle_debug_flag(flag), flag=(2, mode(), ("debug mode",)))
T("World.debug_lines", lambda x, **kw: x.w.debug_lines(**kw), flags=(None, mode(none_ok=True), ("debug mode",)),
  world_index=(None, integer(("1 (one world)", 1), ("-1", -1), none_ok=True), ("world_index",)))
def _draw_world(x, **kw):
    """debug_draw_world through a drawer set for the call only (the world's own stays as it was)."""
    before = x.w.get_debug_drawer()
    x.w.set_debug_drawer(wb.DebugDrawer())
    try:
        return x.w.debug_draw_world(**kw)
    finally:
        x.w.set_debug_drawer(before)


T("World.debug_draw_world", _draw_world,
  world_index=(None, integer(("1 (one world)", 1), ("-1", -1), none_ok=True), ("world_index",)))
T("World.set_debug_drawer", lambda x, drawer: x.w.set_debug_drawer(drawer),
  drawer=(None, [("str", "x"), ("object", object()), ("int", 5), ("class", wb.DebugDrawer)], ("drawer",)))
T("World.handle", lambda x, slot: x.w.handle(slot),
  slot=(0, integer(("-1", -1), ("999", 999), ("free slot", C(lambda x: x.stale.index))), ("slot",)))
T("World.create_body",
  lambda x, **kw: x.w.create_body(**kw),
  shape=(BOX, shape()), mass=(1.0, scalar(NEG, ("1e31", 1e31), ("1e-31", 1e-31))),
  color=((0.5, 0.5, 0.5), vec3(("2", (2.0, 0.0, 0.0)), ("-1", (-1.0, 0.0, 0.0)))),
  position=((0.0, 40.0, 0.0), vec3(FAR)), rotation=(Q0, quat()),
  friction=(0.5, scalar(NEG, ("1e19", 1e19))), restitution=(0.0, scalar(NEG, ("2", 2.0))),
  linear_velocity=(G3, vec3(FAR)), angular_velocity=(G3, vec3(FAR)),
  collision_group=(None, filter_bits(none_ok=True)), collision_mask=(None, filter_bits(none_ok=True)),
  inertia=(None, vec3(("negative", (1.0, -1.0, 1.0)), ("1e70", (1e70, 1.0, 1.0)), ("1e-40", (1e-40, 1.0, 1.0)),
                      none_ok=True)),
  world=(None, integer(("1 (one world)", 1), ("-2", -2), ("SHARED_WORLD for a dynamic body", wb.SHARED_WORLD),
                       none_ok=True), ("world", "SHARED_WORLD")))
T("World.create_bodies",
  lambda x, **kw: x.w.create_bodies(**kw),
  shapes=(BOX, shape() + [("wrong count", [BOX] * 3), ("list with str", [BOX, "x"]), ("empty list", [])]),
  masses=(1.0, per_body(2, NEG, ("1e31", 1e31)), ("masses", "mass")),
  positions=(np.array([[0.0, 40.0, 0.0], [3.0, 40.0, 0.0]]),
             _drop(batch(2, 3, ("far row", np.array([[0.0] * 3, [2e18, 0, 0]]))), "(3, 3)")),
  rotations=(None, batch(2, 4, ("zero row", np.zeros((2, 4))), none_ok=True)),
  colors=(None, [("nan", (nan, 0, 0)), ("complex", (1j, 0, 0)), ("str", "abc"), ("object", object()),
                  ("(2,)", (0.5, 0.5)), ("(3, 3)", np.full((3, 3), 0.5)), ("out of [0, 1]", (2.0, 0.0, 0.0)),
                  ("bools", (True, False, True)), ("ragged", [[0.5] * 3, [0.5]]), ("1e39", (1e39, 0, 0))]),
  friction=(0.5, per_body(2, NEG, ("1e19", 1e19))), restitution=(0.0, per_body(2, NEG, ("2", 2.0))),
  linear_velocities=(None, _drop(batch(2, 3, ("far row", np.array([[0.0] * 3, [2e18, 0, 0]])), none_ok=True),
                                 "(3,)")),
  angular_velocities=(None, _drop(batch(2, 3, ("far row", np.array([[0.0] * 3, [2e18, 0, 0]])), none_ok=True),
                                  "(3,)")),
  collision_group=(None, _drop(filter_bits(("(3,)", np.ones(3, int)), none_ok=True), "array")),
  collision_mask=(None, _drop(filter_bits(("(3,)", np.ones(3, int)), none_ok=True), "array")),
  inertias=(None, [("nan row", [[1.0] * 3, [nan, 1.0, 1.0]]), ("1e39 row", [[1.0] * 3, [1e39, 1.0, 1.0]]),
                   ("a tiny moment", [[1.0] * 3, [1.0, 1e-40, 1.0]]), ("negative", [[1.0] * 3, [1.0, 1.0, -1.0]]),
                   ("(2, 2)", np.ones((2, 2))), ("(3, 3)", np.ones((3, 3))), ("complex", np.ones((2, 3)) + 1j),
                   ("str", "abc"), ("object", object()), ("ragged", [[1.0] * 3, [1.0]])], ("inertias", "inertia")),
  worlds=(None, integer(("1 (one world)", 1), ("(3,)", np.zeros(3, int)), ("-1 for dynamic bodies", np.array([-1, -1])),
                        none_ok=True), ("worlds", "SHARED_WORLD")),
  _note="one (3,) velocity, color, filter or inertia for all n bodies is valid (as one mass): create_bodies' "
        "docstring")
T("World.destroy_body", lambda x, body: x.w.destroy_body(body), body=(C(lambda x: x.b[0]), body(), HANDLE_WORDS))
T("World.destroy_bodies", lambda x, bodies: x.w.destroy_bodies(bodies),
  bodies=(C(lambda x: [x.b[0]]), handles(("twice", C(lambda x: [x.b[0], x.b[0]])), none_ok=False), HANDLE_WORDS))
for _get in ("get_positions", "get_rotations", "get_linear_velocities", "get_angular_velocities",
             "get_interpolated_positions", "get_interpolated_rotations", "get_activation_states"):
    T(f"World.{_get}", lambda x, bodies, _n=_get: getattr(x.w, _n)(bodies), bodies=(None, handles(), HANDLE_WORDS))
for _set, _width, _plural, _extra in (("set_positions", 3, "positions", [FAR]),
                                      ("set_rotations", 4, "rotations", [("zero row", np.zeros((4, 4)))]),
                                      ("set_linear_velocities", 3, "linear_velocities", [FAR]),
                                      ("set_angular_velocities", 3, "angular_velocities", [FAR])):
    _now = {"set_positions": "get_positions", "set_rotations": "get_rotations"}.get(_set)
    T(f"World.{_set}", lambda x, bodies, values, _n=_set: getattr(x.w, _n)(bodies, values),
      bodies=(C(lambda x: x.b), handles(), HANDLE_WORDS),
      values=(C(lambda x, _n=_now, _k=_width: np.zeros((4, _k)) if _n is None else np.array(getattr(x.w, _n)(x.b))),
              batch(4, _width, *[(lab, np.tile(np.asarray(v, float), (4, 1))) if np.ndim(v) == 1 else (lab, v)
                                 for lab, v in _extra]), (_plural, "values")))
T("World.apply_impulses", lambda x, bodies, impulses, points: x.w.apply_impulses(bodies, impulses, points),
  bodies=(C(lambda x: x.b), handles(), HANDLE_WORDS), impulses=(np.zeros((4, 3)), batch(4, 3)),
  points=(None, batch(4, 3, ("far", np.full((4, 3), 2e18)), none_ok=True)))
T("World.apply_forces", lambda x, bodies, forces, points: x.w.apply_forces(bodies, forces, points),
  bodies=(C(lambda x: x.b), handles(), HANDLE_WORDS), forces=(np.zeros((4, 3)), batch(4, 3)),
  points=(None, batch(4, 3, ("far", np.full((4, 3), 2e18)), none_ok=True)))
T("World.apply_torques", lambda x, bodies, torques: x.w.apply_torques(bodies, torques),
  bodies=(C(lambda x: x.b), handles(), HANDLE_WORDS), torques=(np.zeros((4, 3)), batch(4, 3)))
T("World.set_activation_states", lambda x, bodies, state: x.w.set_activation_states(bodies, state),
  bodies=(C(lambda x: x.b[3]), handles(), HANDLE_WORDS), state=(wb.ISLAND_SLEEPING, state(), ("activation state",)))
T("World.activate", lambda x, bodies: x.w.activate(bodies), bodies=(C(lambda x: x.b[3]), handles(), HANDLE_WORDS))
T("World.set_sleeping_thresholds",
  lambda x, bodies, linear, angular: x.w.set_sleeping_thresholds(bodies, linear, angular),
  bodies=(C(lambda x: x.b), handles(), HANDLE_WORDS), linear=(0.8, scalar(NEG), ("linear threshold", "linear")),
  angular=(1.0, scalar(NEG), ("angular threshold", "angular")))
T("World.add_constraint", lambda x, constraint, flag: x.w.add_constraint(constraint, flag),
  constraint=(C(lambda x: x.free), constraint(("already added", _other("c"))), ("constraint",)),
  flag=(False, flag(), ("disable_collisions_between_linked_bodies",)))
T("World.add_constraints", lambda x, constraints, flag: x.w.add_constraints(constraints, flag),
  constraints=(C(lambda x: [x.free]), [
      ("one constraint", _other("free")), ("str", "x"), ("None", None), ("int", 5),
      ("list with str", C(lambda x: [x.free, "x"])), ("list with another world's", C(lambda x: [x.ofree])),
      ("listed twice", C(lambda x: [x.free, x.free])), ("list with an added one", C(lambda x: [x.free, x.c])),
      ("list with a body", C(lambda x: [x.b[0]]))], ("constraint", "constraints")),
  flag=(False, flag(), ("disable_collisions_between_linked_bodies",)))
T("World.remove_constraint", lambda x, constraint: x.w.remove_constraint(constraint),
  constraint=(C(lambda x: x.c), constraint(("not added", _other("free"))), ("constraint",)))
_RAY_KW = dict(collision_group=(1, filter_bits()), collision_mask=(-1, filter_bits()),
               exclude_static=(False, flag()), exclude=((), handles(none_ok=True), HANDLE_WORDS + ("exclude",)))
for _ray in ("ray_test", "ray_test_all"):
    T(f"World.{_ray}", lambda x, _n=_ray, **kw: getattr(x.w, _n)(**kw),
      ray_from=((0.0, 5.0, 0.0), vec3(FAR)), ray_to=((0.0, -5.0, 0.0), vec3(FAR, ("= ray_from", (0.0, 5.0, 0.0))),
                                                     ("ray_to", "ray_from")),
      world=(None, integer(("1 (one world)", 1), ("-1", -1), none_ok=True)), **_RAY_KW)
_RAYS = np.array([[0.0, 5.0, 0.0], [3.0, 5.0, 0.0]])
for _ray in ("ray_cast_batch", "ray_cast_batch_all"):
    _more = {"max_hits": (4, integer(("0", 0), ("-1", -1)))} if _ray.endswith("all") else {}
    T(f"World.{_ray}", lambda x, _n=_ray, **kw: getattr(x.w, _n)(**kw),
      origins=(_RAYS, batch(2, 3, ("far", _RAYS + (2e18, 0, 0))), ("origins",)),
      ends=(_RAYS - (0, 10, 0), batch(2, 3), ("ends",)),
      worlds=(None, integer(("1 (one world)", 1), ("(3,)", np.zeros(3, int)), none_ok=True)), **_RAY_KW, **_more)
_WORLD_INDEX = integer(("1 (one world)", 1), ("-1", -1))
T("World.set_default_world", lambda x, index: x.w.set_default_world(index),
  index=(None, _drop(_WORLD_INDEX, "None"), ("world",)))
T("World.in_world", lambda x, index: x.w.in_world(index), index=(0, _WORLD_INDEX, ("world",)))
T("World.bodies_in_world", lambda x, **kw: x.w.bodies_in_world(**kw), index=(0, _WORLD_INDEX, ("world",)),
  dynamic_only=(False, flag()), with_shared=(False, flag()))
T("World.bodies_by_world", lambda x, **kw: x.w.bodies_by_world(**kw), dynamic_only=(True, flag()))
T("World.reset_worlds", lambda x, **kw: x.w.reset_worlds(**kw),
  worlds=(0, [("1 (one world)", 1), ("-1", -1), ("1.5", 1.5), ("str", "x"), ("None", None), ("object", object()),
              ("float array", np.array([0.5])), ("mask of 2", np.array([True, False])), ("2-d", np.zeros((1, 1), int))],
          ("worlds",)),
  state=(C(lambda x: x.snap), [("None", None), ("int", 5), ("object", object()), ("another world's", C(lambda x: x.osnap)),
                               ("a path", C(lambda x: os.path.join(x.tmp, "none.npz")))], ("snapshot",)))
T("World.shoot_box", lambda x, x_, **kw: x.w.shoot_box(x=x_, **kw),
  camera=(C(lambda x: x.cam), camera()), x_=(80, pixel_scalar()), y=(60, pixel_scalar()),
  speed=(40.0, scalar(NEG, ("1e30", 1e30))), half_extents=((0.5, 0.5, 0.5), vec3(("0", (0.0, 0.5, 0.5)))),
  mass=(1.0, scalar(ZERO, NEG, ("1e31", 1e31))), color=((0.5, 0.0, 1.0), vec3(("2", (2.0, 0.0, 0.0)))),
  world=(None, integer(("1 (one world)", 1), ("SHARED_WORLD", wb.SHARED_WORLD), none_ok=True), ("world",)))
T("World.destroy_at", lambda x, x_, **kw: x.w.destroy_at(x=x_, **kw),
  camera=(C(lambda x: x.cam), camera()), x_=(0, pixel_scalar()), y=(0, pixel_scalar()),
  world=(None, integer(("1 (one world)", 1), ("-1", -1), none_ok=True), ("world",)))

# -- Body (a handle): every member refuses a stale or forged handle ---------------------------------
for _name in ("position", "rotation", "linear_velocity", "angular_velocity", "color", "friction", "restitution",
              "linear_damping", "angular_damping", "collision_group", "collision_mask", "activation_state",
              "interpolated_position", "interpolated_rotation", "transform", "mass", "inertia", "is_static",
              "shape", "is_sleeping", "sleeping_thresholds"):
    T(f"Body.{_name}", lambda x, self, _n=_name: getattr(self, _n), self=SELF)
_SETTERS = {
    "position": vec3(FAR), "rotation": quat(), "linear_velocity": vec3(FAR), "angular_velocity": vec3(FAR),
    "color": vec3(("2", (2.0, 0.0, 0.0))), "friction": scalar(NEG, ("1e19", 1e19)),
    "restitution": scalar(NEG, ("2", 2.0)), "linear_damping": scalar(NEG, ("2", 2.0)),
    "angular_damping": scalar(NEG, ("2", 2.0)), "collision_group": filter_bits(), "collision_mask": filter_bits(),
    "activation_state": state()}
for _name, _bads in _SETTERS.items():
    T(f"Body.{_name}=", lambda x, self, value, _n=_name: setattr(self, _n, value), self=SELF,
      value=(C(lambda x, _n=_name: getattr(x.b[1], _n)), _bads, ("activation state",) if _name == "activation_state"
             else (_name, _name.replace("_", " "))))
T("Body.activate", lambda x, self: self.activate(), self=SELF)
T("Body.set_sleeping_thresholds", lambda x, self, linear, angular: self.set_sleeping_thresholds(linear, angular),
  self=SELF, linear=(0.8, scalar(NEG), ("linear threshold", "linear")),
  angular=(1.0, scalar(NEG), ("angular threshold", "angular")))
T("Body.apply_impulse", lambda x, self, impulse, point: self.apply_impulse(impulse, point),
  self=SELF, impulse=(G3, vec3()), point=(None, vec3(FAR, none_ok=True)))
T("Body.apply_force", lambda x, self, force, point: self.apply_force(force, point),
  self=SELF, force=(G3, vec3()), point=(None, vec3(FAR, none_ok=True)))
T("Body.apply_torque", lambda x, self, torque: self.apply_torque(torque), self=SELF, torque=(G3, vec3()))
T("Body.set_ignore_collision_check", lambda x, self, other, ignore: self.set_ignore_collision_check(other, ignore),
  self=SELF, other=(C(lambda x: x.b[2]), body(("itself", C(lambda x: x.b[1]))), HANDLE_WORDS + ("other", "itself")),
  ignore=(True, flag()))
T("Body.check_collide_with", lambda x, self, other: self.check_collide_with(other), self=SELF,
  other=(C(lambda x: x.b[2]), body(), HANDLE_WORDS + ("other",)))
T("BodyArray.__getitem__", lambda x, key: x.b[key],
  key=(0, [("str", "x"), ("float", 1.5), ("None", None), ("out of range", 99), ("-99", -99), ("object", object()),
           ("index array out of range", np.array([0, 99])), ("float array", np.array([0.5])), ("nan", nan),
           ("list out of range", [0, 99]), ("bool", True), ("tuple", (0, 1))], ("index",)))

# -- constraints ------------------------------------------------------------------------------------
T("Generic6DofConstraint()", lambda x, **kw: wb.Generic6DofConstraint(**kw),
  body_a=(C(lambda x: x.b[0]), BODY_A, HANDLE_WORDS + ("body_a",)), frame_a=(None, transform(none_ok=True)),
  body_b=(None, body(("same as body_a", C(lambda x: x.b[0])), none_ok=True), HANDLE_WORDS + ("body_b",)),
  frame_b=(None, transform(none_ok=True)))
T("PointToPointConstraint()", lambda x, **kw: wb.PointToPointConstraint(**kw),
  body_a=(C(lambda x: x.b[0]), BODY_A, HANDLE_WORDS + ("body_a",)), pivot_a=(G3, vec3(), ("pivot_a", "origin")),
  body_b=(None, body(none_ok=True), HANDLE_WORDS + ("body_b",)),
  pivot_b=(None, vec3(none_ok=True), ("pivot_b", "origin")))
T("HingeConstraint()", lambda x, **kw: wb.HingeConstraint(**kw),
  body_a=(C(lambda x: x.b[0]), BODY_A, HANDLE_WORDS + ("body_a",)), pivot_a=(G3, vec3(), ("pivot_a", "origin")),
  axis_a=((1.0, 0.0, 0.0), vec3(("zero", G3))), body_b=(None, body(none_ok=True), HANDLE_WORDS + ("body_b",)),
  pivot_b=(None, vec3(none_ok=True), ("pivot_b", "origin")), axis_b=(None, vec3(("zero", G3), none_ok=True)),
  lower=(1.0, scalar(("-4", -4.0)), ("lower", "limit", "limits")),
  upper=(-1.0, scalar(("4", 4.0)), ("upper", "limit", "limits")))
T("SliderConstraint()", lambda x, **kw: wb.SliderConstraint(**kw),
  body_a=(C(lambda x: x.b[0]), BODY_A, HANDLE_WORDS + ("body_a",)), frame_a=(None, transform(none_ok=True)),
  body_b=(None, body(none_ok=True), HANDLE_WORDS + ("body_b",)), frame_b=(None, transform(none_ok=True)),
  lower=(1.0, scalar()), upper=(-1.0, scalar()))
T("FixedConstraint()", lambda x, **kw: wb.FixedConstraint(**kw),
  body_a=(C(lambda x: x.b[0]), BODY_A, HANDLE_WORDS + ("body_a",)),
  body_b=(None, body(none_ok=True), HANDLE_WORDS + ("body_b",)))
_LIMIT_WORDS = ("lower", "upper", "limit", "limits")
T("Generic6DofConstraint.set_linear_limits", lambda x, lower, upper: x.c.set_linear_limits(lower, upper),
  lower=(G3, vec3(), _LIMIT_WORDS), upper=(G3, vec3(), _LIMIT_WORDS))
T("Generic6DofConstraint.set_angular_limits", lambda x, lower, upper: x.c.set_angular_limits(lower, upper),
  lower=(G3, vec3(("-4", (-4.0, 0.0, 0.0))), _LIMIT_WORDS), upper=(G3, vec3(("4", (4.0, 0.0, 0.0))), _LIMIT_WORDS))
T("Generic6DofConstraint.set_limit", lambda x, axis, lower, upper: x.c.set_limit(axis, lower, upper),
  axis=(3, integer(("6", 6), ("-1", -1))), lower=(0.0, scalar(("-4", -4.0)), _LIMIT_WORDS),
  upper=(0.0, scalar(("4", 4.0)), _LIMIT_WORDS))
_PARAM = [("99", 99), ("str", "STOP_CFM"), ("None", None), ("nan", nan), ("float", 4.5), ("0", 0), ("5", 5),
          ("object", object()), ("array", np.array([4, 2]))]
T("Generic6DofConstraint.set_param", lambda x, param, value, axis: x.c.set_param(param, value, axis),
  param=(wb.STOP_CFM, _PARAM, ("parameter", "param", "ERP")),
  value=(0.1, scalar(NEG), ("STOP_CFM", "value")), axis=(None, integer(("6", 6), ("-2", -2), none_ok=True)))
T("Generic6DofConstraint.set_param STOP_ERP", lambda x, value: x.c.set_param(wb.STOP_ERP, value),
  value=(0.5, scalar(ZERO, NEG, ("2", 2.0)), ("ERP", "STOP_ERP")))
T("Generic6DofConstraint.get_param", lambda x, param, axis: x.c.get_param(param, axis),
  param=(wb.STOP_CFM, _PARAM, ("parameter", "param")), axis=(0, integer(("6", 6), ("-1", -1))))


def _motor_hinge(x):
    """A hinge (not added) with a motor on its free axis 3."""
    if not hasattr(x, "motor_hinge"):
        x.motor_hinge = wb.HingeConstraint(x.b[1])
        x.motor_hinge.enable_motor(3)
    return x.motor_hinge


def _ball(x):
    """A ball joint (not added): axes 3-5 free for drives."""
    if not hasattr(x, "ball"):
        x.ball = wb.PointToPointConstraint(x.b[1])
    return x.ball


_DRIVEN_AXIS = integer(("6", 6), ("-1", -1), ("0: locked", 0))
_SPEED = scalar(("1e7", 1e7))
T("Generic6DofConstraint.enable_motor", lambda x, axis, on: _ball(x).enable_motor(axis, on),
  axis=(3, _DRIVEN_AXIS), on=(True, flag()))
T("Generic6DofConstraint.set_motor", lambda x, axis, target_velocity, max_force: _ball(x).set_motor(
  axis, target_velocity, max_force), axis=(3, _DRIVEN_AXIS), target_velocity=(1.0, _SPEED),
  max_force=(5.0, scalar(NEG, inf_ok=True), ("max_motor_force", "max_force")))
T("Generic6DofConstraint.set_target_velocity", lambda x, axis, velocity: _motor_hinge(x).set_target_velocity(
  axis, velocity), axis=(3, integer(("6", 6))), velocity=(2.0, _SPEED, ("target_velocity",)))
T("Generic6DofConstraint.set_max_motor_force", lambda x, axis, force: _motor_hinge(x).set_max_motor_force(axis, force),
  axis=(3, integer(("6", 6))), force=(2.0, scalar(NEG, inf_ok=True), ("max_motor_force",)),
  _note="math.inf is valid: no cap")
T("Generic6DofConstraint.set_servo", lambda x, axis, on: _motor_hinge(x).set_servo(axis, on),
  axis=(3, integer(("6", 6), ("4: no motor", 4))), on=(True, flag()))
T("Generic6DofConstraint.set_servo_target", lambda x, axis, target: _motor_hinge(x).set_servo_target(axis, target),
  axis=(3, integer(("6", 6))), target=(0.5, scalar(("4: past pi", 4.0)), ("servo_target",)))
T("Generic6DofConstraint.set_drive", lambda x, axis, stiffness, damping, target_position, target_velocity, max_force,
  acceleration: _ball(x).set_drive(axis, stiffness, damping, target_position, target_velocity, max_force, acceleration),
  axis=(4, _DRIVEN_AXIS), stiffness=(10.0, scalar(NEG)), damping=(1.0, scalar(NEG)),
  target_position=(0.1, scalar(("4: past pi", 4.0))), target_velocity=(0.0, _SPEED),
  max_force=(10.0, scalar(NEG, inf_ok=True)), acceleration=(False, flag()), _note="math.inf is valid: no cap")
T("Generic6DofConstraint.disable_drive", lambda x, axis: _ball(x).disable_drive(axis), axis=(4, integer(("6", 6))))
T("Generic6DofConstraint.drive", lambda x, axis: _ball(x).drive(axis), axis=(4, integer(("6", 6))))
T("Generic6DofConstraint.set_frequency",
  lambda x, axis, hertz, damping_ratio, dt: x.c.set_frequency(axis, hertz, damping_ratio, dt),
  axis=(None, integer(("6", 6), none_ok=True)), hertz=(5.0, scalar(ZERO, NEG)),
  damping_ratio=(1.0, scalar(NEG)), dt=(1 / 60, scalar(ZERO, NEG)))
T("Generic6DofConstraint.max_force=", setter(lambda x: x.c, "max_force"),
  value=(inf, scalar(ZERO, NEG, inf_ok=True), ("max_force",)),
  _note="math.inf is valid: README, 'max_force (caps the pull ...; math.inf: none)'")
T("Generic6DofConstraint.frame_a=", setter(lambda x: x.c, "frame_a"), value=(None, transform(), ("frame_a", "frame")))
T("Generic6DofConstraint.frame_b=", setter(lambda x: x.c, "frame_b"), value=(None, transform(), ("frame_b", "frame")))
T("Generic6DofConstraint.disable_collisions=", setter(lambda x: x.c, "disable_collisions"),
  value=(None, [("True", True), ("False", False), ("str", "x"), ("None", None)], ("disable_collisions",)),
  _note="refuses every assignment: set by add_constraint(c, disable_collisions_between_linked_bodies=...)")
T("Generic6DofConstraint.applied_force", lambda x, c: c.applied_force,
  c=(C(lambda x: x.c), [("not added", _other("free"))], ("constraint", "world")))
T("Generic6DofConstraint.applied_torque", lambda x, c: c.applied_torque,
  c=(C(lambda x: x.c), [("not added", _other("free"))], ("constraint", "world")))

# -- Transform --------------------------------------------------------------------------------------
T("Transform()", lambda x, origin, rotation: wb.Transform(origin, rotation), origin=(G3, vec3()),
  rotation=(Q0, quat()))
T("Transform.origin=", setter(lambda x: x.c.frame_a, "origin"), value=(G3, vec3(), ("origin",)),
  _note="the frame of an added constraint: a change would reach the joint buffers")
T("Transform.rotation=", setter(lambda x: x.c.frame_a, "rotation"), value=(Q0, quat(), ("rotation",)))
_ROWS = [("(2, 2)", np.zeros((2, 2))), ("(4, 4)", np.zeros((4, 4))), ("(2, 3, 3)", np.zeros((2, 3, 3))),
         ("nan rows", np.full((2, 3), nan)), ("complex rows", np.zeros((2, 3), complex))]
T("Transform.transform_point", lambda x, p: x.tr.transform_point(p),
  p=(G3, vec3(*_ROWS, rows_ok=True), ("p", "points")))
T("Transform.transform_vector", lambda x, v: x.tr.transform_vector(v),
  v=(G3, vec3(*_ROWS, rows_ok=True), ("v", "vectors")))
_NOT_TRANSFORM = [("int", 3), ("array", np.ones(3)), ("str", "x"), ("None", None), ("body", _other("b")),
                  ("camera", _other("cam"))]
T("Transform.__mul__", lambda x, other: x.tr * other, other=(wb.Transform(), _NOT_TRANSFORM, ("Transform",)))
T("Transform.__rmul__", lambda x, other: other * x.tr, other=(None, _drop(_NOT_TRANSFORM, "body"), ("Transform",)),
  _note="only reached for a non-Transform left operand: every value is bad")

# -- Camera -----------------------------------------------------------------------------------------
_CAM = dict(position=((0.0, 4.0, 14.0), vec3(), ("position",)),
            target=((0.0, 0.5, 0.0), vec3(("= position", (0.0, 4.0, 14.0))), ("target",)),
            up=((0.0, 1.0, 0.0), vec3(("zero", G3), ("parallel", (0.0, -3.5, -14.0))), ("up",)),
            fov_y=(60.0, scalar(ZERO, NEG, ("180", 180.0))), near=(0.1, scalar(ZERO, NEG, ("> far", 2000.0))),
            far=(1000.0, scalar(ZERO, NEG, ("< near", 0.05))),
            width=(160, integer(("0", 0), ("-1", -1))), height=(120, integer(("0", 0), ("-1", -1))))
T("Camera()", lambda x, **kw: wb.Camera(**kw), **_CAM)
for _name in ("fov_y", "near", "far", "width", "height"):
    T(f"Camera.{_name}=", setter(lambda x: x.cam, _name), value=(_CAM[_name][0], _CAM[_name][1], (_name,)))
T("Camera.look_at", lambda x, **kw: x.cam.look_at(**kw),
  position=(None, vec3(none_ok=True), ("position",)), target=(None, vec3(("= position", (0.0, 4.0, 14.0)),
                                                                          none_ok=True), ("target", "coincide")),
  up=(None, vec3(("zero", G3), none_ok=True), ("up",)))
T("Camera.orbit", lambda x, yaw, pitch: x.cam.orbit(yaw, pitch), yaw=(0.0, scalar()), pitch=(0.0, scalar()))
T("Camera.zoom", lambda x, factor: x.cam.zoom(factor), factor=(1.0, scalar(ZERO, NEG), ("factor", "zoom factor")))
T("Camera.picking_ray", lambda x, x_, y: x.cam.picking_ray(x_, y),
  x_=(80.0, scalar(("str array", np.array(["1"])), ("complex array", np.ones(2, complex)), arrays_ok=True),
      ("x", "pixel")),
  y=(60.0, scalar(("str array", np.array(["1"])), ("complex array", np.ones(2, complex)), arrays_ok=True),
     ("y", "pixel")),
  _note="scalars or equal-length arrays (README, 'Rays and the camera')")
T("Camera.picking_ray arrays", lambda x, x_, y: x.cam.picking_ray(x_, y),
  x_=(np.zeros(2), [("(3,) for (2,)", np.zeros(3)), ("(2, 2)", np.zeros((2, 2))), ("nan in array", np.r_[0.0, nan])],
      ("x", "pixel", "shape")),
  y=(np.zeros(2), [("(3,) for (2,)", np.zeros(3)), ("1e39 in array", np.r_[0.0, 1e39])], ("y", "pixel", "shape")))
T("Camera.project", lambda x, points, return_depth: x.cam.project(points, return_depth),
  points=(G3, vec3(*_ROWS, rows_ok=True), ("points",)), return_depth=(False, flag()))

# -- Picker -----------------------------------------------------------------------------------------
T("Picker()", lambda x, **kw: wb.Picker(**kw), world=(W, world()), camera=(C(lambda x: x.cam), camera()),
  lock_angular=(True, flag()), max_force=(None, scalar(ZERO, NEG, none_ok=True, inf_ok=True)),
  world_index=(None, integer(("1 (one world)", 1), ("-1", -1), none_ok=True), ("world_index",)))
T("Picker.pick", lambda x, x_, y: x.picker.pick(x_, y), x_=(0.0, pixel_scalar(), ("x", "pixel")),
  y=(0.0, pixel_scalar(), ("y", "pixel")))
T("Picker.drag", lambda x, x_, y: x.picker.drag(x_, y), x_=(0.0, pixel_scalar(), ("x", "pixel")),
  y=(0.0, pixel_scalar(), ("y", "pixel")), _note="nothing held: the coordinates are still checked")
T("Picker.max_force=", setter(lambda x: x.picker, "max_force"),
  value=(100.0, scalar(ZERO, NEG, inf_ok=True), ("max_force",)))

# -- App (headless: the controller needs no window) ------------------------------------------------
T("App()", lambda x, **kw: wb.App(**kw), world=(C(lambda x: x.aw), world()), camera=(C(lambda x: x.acam), camera()),
  fixed_dt=(1 / 60, scalar(ZERO, NEG)), max_substeps=(10, integer(("0", 0), ("-1", -1))),
  scene=(None, [("str", "picking"), ("int", 5), ("object", object())]), hud=(True, flag()))
T("App.from_scene", lambda x, name, width, height: wb.App.from_scene(name, width, height),
  name=("picking", choice(("dict", {}))), width=(80, integer(("0", 0))), height=(60, integer(("0", 0))))
T("App.mouse_press", lambda x, button, x_, y, modifiers: x.app.mouse_press(button, x_, y, modifiers),
  button=("right", choice(("upper case", "LEFT"), ("dict", {}))), x_=(40.0, pixel_scalar(), ("x",)),
  y=(30.0, pixel_scalar(), ("y",)),
  modifiers=((), [("unknown", ("meta",)), ("int", 5), ("None", None), ("list of int", [1]), ("dict", {1: 2})]))
T("App.mouse_move", lambda x, x_, y: x.app.mouse_move(x_, y), x_=(40.0, pixel_scalar(), ("x",)),
  y=(30.0, pixel_scalar(), ("y",)))
T("App.mouse_release", lambda x, button, x_, y: x.app.mouse_release(button, x_, y),
  button=("left", choice(("dict", {}))), x_=(40.0, pixel_scalar(), ("x",)), y=(30.0, pixel_scalar(), ("y",)))
T("App.scroll", lambda x, delta, x_, y: x.app.scroll(delta, x_, y),
  delta=(1.0, scalar(("1e30", 1e30), ("-1e30", -1e30)), ("delta",)), x_=(40.0, pixel_scalar(), ("x",)),
  y=(30.0, pixel_scalar(), ("y",)))
T("App.key_press", lambda x, key, x_, y: x.app.key_press(key, x_, y),
  key=("h", [("int", 5), ("None", None), ("bytes", b"h"), ("list", ["h"]), ("object", object())]),
  x_=(40.0, pixel_scalar(), ("x",)), y=(30.0, pixel_scalar(), ("y",)),
  _note="an unknown key string is ignored (documented); a key that is not a string raises")
T("App.destroy_at", lambda x, x_, y: x.app.destroy_at(x_, y), x_=(40.0, pixel_scalar(), ("x",)),
  y=(30.0, pixel_scalar(), ("y",)))
T("App.update", lambda x, elapsed: x.app.update(elapsed), elapsed=(1 / 60, scalar(NEG)))
T("App.resize", lambda x, width, height: x.app.resize(width, height), width=(80, integer(("0", 0), ("-1", -1))),
  height=(60, integer(("0", 0), ("-1", -1))))


def _run_without_display(x, title, max_fps):
    """App.run with DISPLAY hidden: a check that failed can at worst meet NoDisplayError, never
    open a window that blocks the test."""
    saved = os.environ.pop("DISPLAY", None)
    try:
        x.app.run(title, max_fps)
    finally:
        if saved is not None:
            os.environ["DISPLAY"] = saved


T("App.run", _run_without_display, title=("warpbody", [("int", 5), ("None", None), ("object", object())]),
  max_fps=(60.0, scalar(ZERO, NEG)))
T("App.hud=", setter(lambda x: x.app, "hud"), value=(True, flag(), ("hud",)))
T("App.paused=", setter(lambda x: x.app, "paused"), value=(False, flag(), ("paused",)))
T("App.fixed_dt=", setter(lambda x: x.app, "fixed_dt"), value=(1 / 60, scalar(ZERO, NEG), ("fixed_dt",)))
T("App.max_substeps=", setter(lambda x: x.app, "max_substeps"),
  value=(10, integer(("0", 0), ("-1", -1)), ("max_substeps",)))

# -- shapes -----------------------------------------------------------------------------------------
_SIZE = (ZERO, NEG, ("2e18", 2e18), ("1e-40", 1e-40))
T("Box()", lambda x, half_extents: wb.Box(half_extents),
  half_extents=((0.5, 0.5, 0.5), vec3(("0", (0.0, 1.0, 1.0)), ("-1", (1.0, -1.0, 1.0)), ("2e18", (1, 1, 2e18)))))
T("Sphere()", lambda x, radius: wb.Sphere(radius), radius=(0.5, scalar(*_SIZE)))
for _cls in (wb.Capsule, wb.Cylinder, wb.Cone):
    T(f"{_cls.__name__}()", lambda x, radius, half_height, _c=_cls: _c(radius, half_height),
      radius=(0.5, scalar(*_SIZE)), half_height=(0.5, scalar(*_SIZE)))
T("Plane()", lambda x, normal, offset: wb.Plane(normal, offset), normal=((0.0, 1.0, 0.0), vec3(("zero", G3))),
  offset=(0.0, scalar(("2e18", 2e18))))
CUBE_POINTS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
T("ConvexHull()", lambda x, points, center_of_mass: wb.ConvexHull(points, center_of_mass),
  points=(CUBE_POINTS, batch(8, 3, ("3 points", CUBE_POINTS[:3]), ("coplanar", np.c_[CUBE_POINTS[:, :2], 0 * CUBE_POINTS[:, 0]]),
                             ("2e18", CUBE_POINTS * 4e18), ("repeated", np.ones((8, 3))),
                             ("1e-19 m", CUBE_POINTS * 1e-19)), ("points",)),
  center_of_mass=(None, _drop(vec3(("2e18", (0.0, 2e18, 0.0))), "None"), ("center_of_mass",)))
T("ConvexHull.from_file", lambda x, path: wb.ConvexHull.from_file(path),
  path=(C(lambda x: x.obj_file), path_in(("empty mesh", C(lambda x: x.empty_obj)))))
for _m in ("body_pose", "points_pose"):
    T(f"ConvexHull.{_m}", lambda x, position, rotation, _m=_m: getattr(x.shapes[wb.ConvexHull], _m)(position, rotation),
      position=(G3, vec3()), rotation=(Q0, quat()))
_KID = (BOX, wb.Transform())
T("Compound()", lambda x, children, center_of_mass, principal_axes, masses: wb.Compound(
    children, center_of_mass, principal_axes, masses),
  children=([_KID], [("empty", []), ("int", 5), ("None", None), ("a shape, no pair", [BOX]),
                     ("a pair of shape and tuple", [(BOX, (G3, Q0))]), ("a str shape", [("box", wb.Transform())]),
                     ("a plane child", [(wb.Plane(), wb.Transform())]), ("65 children", [_KID] * 65),
                     ("a triple", [(BOX, wb.Transform(), 1.0)])], ("Compound",)),
  center_of_mass=(None, vec3(("2e18", (0.0, 2e18, 0.0)), none_ok=True), ("center_of_mass",)),
  principal_axes=(None, quat(none_ok=True), ("principal_axes",)),
  masses=(None, [("0", [0.0]), ("-1", [-1.0]), ("nan", [math.nan]), ("inf", [math.inf]), ("1e31", [1e31]),
                 ("two for one child", [1.0, 2.0]), ("empty", []), ("a str", "heavy"), ("a 2-d array", [[1.0]])],
          ("masses",)))
T("Compound() with materials", lambda x, material: wb.Compound([(BOX, wb.Transform(), material)]),
  material=(wb.Material(0.1, 0.5), [("a float", 0.5), ("a pair", (0.1, 0.5)), ("a str", "ice"), ("a Box", BOX)],
            ("Compound",)))
T("Material()", lambda x, friction, restitution: wb.Material(friction, restitution),
  friction=(0.5, scalar(NEG, ("2e18", 2e18)), ("friction",)), restitution=(0.0, scalar(NEG, ("1.5", 1.5)), ("restitution",)))
_TET_V = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
_TET_T = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
_DECOMPOSE = dict(threshold=(0.05, scalar(("0", 0.0), ("2", 2.0), NEG), ("threshold",)),
                  max_hulls=(None, integer(("0", 0), ("65", 65), none_ok=True), ("max_hulls",)),
                  max_hull_vertices=(32, integer(("3", 3), ("300", 300)), ("max_hull_vertices",)),
                  seed=(0, integer(("-1", -1)), ("seed",)))
T("Compound.from_mesh", lambda x, vertices, indices, **kw: wb.Compound.from_mesh(vertices, indices, **kw),
  vertices=(_TET_V, batch(4, 3, ("2e18", [(0, 0, 0), (2e18, 0, 0), (0, 1, 0), (0, 0, 1)])), ("vertices",)),
  indices=(_TET_T, [("out of range", [(0, 1, 7)]), ("negative", [(0, 1, -1)]), ("pairs", [(0, 1)]),
                    ("empty", []), ("None", None), ("str", "012")], ("TriangleMesh",)), **_DECOMPOSE)
T("Compound.from_file", lambda x, path, **kw: wb.Compound.from_file(path, **kw),
  path=(C(lambda x: x.obj_file), path_in(("empty mesh", C(lambda x: x.empty_obj)))), **_DECOMPOSE)
_TRI_V = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)]
T("TriangleMesh()", lambda x, vertices, indices: wb.TriangleMesh(vertices, indices),
  vertices=(_TRI_V, batch(3, 3, ("2e18", [(0, 0, 0), (2e18, 0, 0), (0, 0, 1)])), ("vertices",)),
  indices=([(0, 1, 2)], [("out of range", [(0, 1, 3)]), ("negative", [(0, 1, -1)]), ("pairs", [(0, 1)]),
                         ("empty", []), ("floats", [(0.0, 0.5, 2.0)]), ("None", None), ("str", "012"),
                         ("bool", [(True, False, True)])],
           ("TriangleMesh",)), _note="indices may be flat (3·m) or (m, 3); a sliver of no area is left out "
                                     "with a warning (every one: an error)")
T("TriangleMesh.from_file", lambda x, path: wb.TriangleMesh.from_file(path),
  path=(C(lambda x: x.obj_file), path_in(("empty mesh", C(lambda x: x.empty_obj)))))
for _m in ("body_pose", "points_pose"):
    T(f"TriangleMesh.{_m}", lambda x, position, rotation, _m=_m: getattr(x.shapes[wb.TriangleMesh], _m)(position,
                                                                                                      rotation),
      position=(G3, vec3()), rotation=(Q0, quat()))
for _m in ("body_pose", "points_pose"):
    T(f"Compound.{_m}", lambda x, position, rotation, _m=_m: getattr(x.shapes[wb.Compound], _m)(position, rotation),
      position=(G3, vec3()), rotation=(Q0, quat()))
for _cls in (wb.Box, wb.Sphere, wb.Capsule, wb.Cylinder, wb.Cone, wb.ConvexHull, wb.Compound, wb.TriangleMesh,
             wb.Plane):
    T(f"{_cls.__name__}.principal_inertia", lambda x, mass, _c=_cls: x.shapes[_c].principal_inertia(mass),
      mass=(1.0, scalar(NEG)))

# -- module functions -------------------------------------------------------------------------------
T("collide", lambda x, **kw: wb.collide(**kw),
  shape_a=(BOX, shape()), position_a=(G3, vec3()), rotation_a=(Q0, quat()), shape_b=(wb.Plane(), shape()),
  position_b=(G3, vec3()), rotation_b=(Q0, quat()), margin=(0.0, scalar(NEG)))
T("cfm_erp_from_frequency", lambda x, hertz, damping_ratio, dt: wb.cfm_erp_from_frequency(hertz, damping_ratio, dt),
  hertz=(5.0, scalar(ZERO, NEG)), damping_ratio=(1.0, scalar(NEG)), dt=(1 / 60, scalar(ZERO, NEG)))
T("frequency_from_cfm_erp", lambda x, cfm, erp, dt: wb.frequency_from_cfm_erp(cfm, erp, dt),
  cfm=(0.1, scalar(ZERO, NEG)), erp=(0.5, scalar(ZERO, NEG, ("2", 2.0)), ("erp",)), dt=(1 / 60, scalar(ZERO, NEG)))
T("cfm_erp_from_spring", lambda x, stiffness, damping, dt, effective_mass:
  wb.cfm_erp_from_spring(stiffness, damping, dt, effective_mass),
  stiffness=(10.0, scalar(NEG)), damping=(1.0, scalar(NEG)), dt=(1 / 60, scalar(ZERO, NEG)),
  effective_mass=(1.0, scalar(ZERO, NEG)))
T("spring_from_cfm_erp", lambda x, cfm, erp, dt, effective_mass: wb.spring_from_cfm_erp(cfm, erp, dt, effective_mass),
  cfm=(0.1, scalar(ZERO, NEG)), erp=(0.5, scalar(NEG, ("2", 2.0)), ("erp",)), dt=(1 / 60, scalar(ZERO, NEG)),
  effective_mass=(1.0, scalar(ZERO, NEG)))
T("render", lambda x, **kw: wb.render(**kw),
  world=(W, world()), camera=(C(lambda x: x.cam), camera()), debug_mode=(None, mode(none_ok=True), ("debug mode",)),
  width=(None, integer(("0", 0), none_ok=True)), height=(None, integer(("0", 0), none_ok=True)),
  background=((0.0, 0.0, 0.0), vec3(("2", (2.0, 0.0, 0.0)))), light_direction=((0.0, 1.0, 0.0), vec3(("zero", G3))),
  ambient=(0.3, scalar(NEG, ("2", 2.0))), return_ids=(False, flag()),
  line_width=(1, integer(("0", 0), ("33", 33))), line_depth_bias=(1e-3, scalar(NEG)), lines_on_top=(False, flag()),
  line_outline=(True, flag()), interpolated=(False, flag()), smooth_shading=(True, flag()),
  world_index=(None, integer(("1 (one world)", 1), ("-1", -1), none_ok=True), ("world_index",)))
T("render_worlds", lambda x, **kw: wb.render_worlds(**kw),
  world=(W, world()), camera=(C(lambda x: x.cam), camera()),
  worlds=(None, [("1 (one world)", [1]), ("-1", [-1]), ("empty", []), ("float", [0.5]), ("mask", [True]),
                 ("str", "x"), ("2-d", np.zeros((1, 1), int)), ("257", np.zeros(257, int))], ("worlds",)),
  columns=(None, integer(("0", 0), none_ok=True), ("columns",)),
  width=(None, integer(("0", 0), none_ok=True)), ambient=(0.3, scalar(NEG, ("2", 2.0))))
T("save_png", lambda x, image, path: wb.save_png(image, path),
  image=(np.zeros((4, 4, 4), np.uint8), [("float", np.zeros((4, 4, 4))), ("2-D", np.zeros((4, 4), np.uint8)),
                                         ("5 channels", np.zeros((4, 4, 5), np.uint8)), ("str", "x"), ("None", None),
                                         ("complex", np.zeros((4, 4, 4), complex)), ("object", object()),
                                         ("bools", np.zeros((4, 4, 4), bool))]),
  path=(C(lambda x: os.path.join(x.tmp, "i.png")), path_out()))
_REC_OPTIONS = dict(
  background=(None, vec3(("2", (2.0, 0.0, 0.0)), none_ok=True)), ambient=(None, scalar(NEG, none_ok=True)),
  line_width=(None, integer(("0", 0), none_ok=True)), interpolated=(None, flag(none_ok=True)),
  width=(None, integer(("0", 0), none_ok=True)))


def _recorder(x, world, camera, path, fps, debug_mode, **options):
    return wb.Recorder(world, camera, path, fps, debug_mode, **{k: v for k, v in options.items() if v is not None})


T("Recorder()", _recorder, world=(W, world()), camera=(C(lambda x: x.cam), camera()),
  path=(C(lambda x: os.path.join(x.tmp, "r.gif")), [("None", None), ("int", 5), ("object", object()),
                                                      ("bad pattern", C(lambda x: os.path.join(x.tmp, "f{:q}.png")))]),
  fps=(30.0, scalar(ZERO, NEG)), debug_mode=(None, mode(none_ok=True), ("debug mode",)), **_REC_OPTIONS,
  _note="the render options are checked here, not at the first capture()")
T("Recorder() unknown option", lambda x, **kw: wb.Recorder(x.w, x.cam, os.path.join(x.tmp, "r.gif"), **kw),
  return_ids=(None, [("True", True)], ("return_ids",)))
T("Snapshot.save", lambda x, path: x.snap.save(path), path=(C(lambda x: os.path.join(x.tmp, "s.npz")), path_out()))
T("UsdRecorder()", lambda x, **kw: wb.UsdRecorder(**kw), world=(W, world()),
  path=(C(lambda x: os.path.join(x.tmp, "u.usda")), path_out(("not .usd", C(lambda x: os.path.join(x.tmp, "u.txt"))))),
  fps=(60.0, scalar(ZERO, NEG)), up_axis=("Y", choice(("X", "X"))), interpolated=(False, flag()),
  world_index=(None, integer(("1 (one world)", 1), ("-1", -1), none_ok=True), ("world_index",)))
T("UsdRecorder.record", lambda x, time: x.usd.record(time), time=(None, scalar(none_ok=True)),
  _note="a negative time is valid: USD time codes may be negative")
for _name in ("body_path", "geometry_path"):
    T(f"UsdRecorder.{_name}", lambda x, body, _n=_name: getattr(x.usd, _n)(body),
      body=(C(lambda x: x.b[0]), _drop(body(), "stale", "forged slot", "forged generation"), HANDLE_WORDS),
      _note="a destroyed body keeps its path (the recording names it)")
T("load_usd", lambda x, path, device, time, **kw: wb.load_usd(path, device, time, **kw),
  path=(C(lambda x: x.usd_file), path_in()), device=("cpu", device()), time=(None, scalar(none_ok=True)),
  gravity=(G3, vec3(), ("gravity",)), _note="a negative time code is valid in USD")
T("validate_usd", lambda x, path_or_stage: wb.validate_usd(path_or_stage),
  path_or_stage=(C(lambda x: x.usd_file), path_in()))
T("load_world", lambda x, path, device, use_graph: wb.load_world(path, device, use_graph),
  path=(C(lambda x: x.snap_file), path_in(), ("path", "file")), device=("cpu", device()),
  use_graph=(None, flag(none_ok=True)))
T("set_log_level", lambda x, level: wb.set_log_level(level),
  level=("quiet", [("unknown", "loud"), ("None", None), ("float", 20.5), ("bool", True), ("negative", -1),
                   ("object", object()), ("list", ["info"]), ("nan", nan)], ("log level",)))

# -- wb.scenes ---------------------------------------------------------------------------------------
_COUNT = integer(("-1", -1))
T("scenes.ground", lambda x, **kw: wb.scenes.ground(**kw), world=(W, world()),
  half_extents=((1.0, 1.0, 1.0), vec3(("0", (0.0, 1.0, 1.0)))), top=(-50.0, scalar()), friction=(0.5, scalar(NEG)))
T("scenes.chapter4", lambda x, world: wb.scenes.chapter4(world), world=(W, world()))
T("scenes.tower", lambda x, **kw: wb.scenes.tower(**kw), world=(W, world()), n=(2, _COUNT),
  origin=((0.0, 50.0, 0.0), vec3()), with_ground=(False, flag()), gap=(0.0, scalar()))
T("scenes.pyramid", lambda x, **kw: wb.scenes.pyramid(**kw), world=(W, world()), base=(2, _COUNT),
  origin=((0.0, 50.0, 0.0), vec3()), with_ground=(False, flag()))
T("scenes.pen", lambda x, **kw: wb.scenes.pen(**kw), world=(W, world()), inner_half=(4.0, scalar(ZERO, NEG)),
  wall_height=(6.0, scalar(ZERO, NEG)), thickness=(0.5, scalar(ZERO, NEG)))
T("scenes.pile", lambda x, **kw: wb.scenes.pile(**kw), world=(W, world()), n=(2, _COUNT),
  inner_half=(6.0, scalar(ZERO, NEG)), seed=(0, integer(("-1", -1))))
T("scenes.islands", lambda x, **kw: wb.scenes.islands(**kw), world=(W, world()), k=(1, _COUNT), h=(1, _COUNT),
  spacing=(3.0, scalar()))
T("scenes.dominoes", lambda x, **kw: wb.scenes.dominoes(**kw), world=(W, world()), n=(2, _COUNT),
  spacing=(0.6, scalar()), half_extents=((0.05, 0.5, 0.25), vec3(("0", (0.0, 0.5, 0.25)))))
T("scenes.spheres_and_cylinders", lambda x, **kw: wb.scenes.spheres_and_cylinders(**kw), world=(W, world()),
  n=(2, _COUNT))
T("scenes.joint_grid", lambda x, **kw: wb.scenes.joint_grid(**kw), world=(W, world()), n=(2, _COUNT),
  spacing=(0.3, scalar()), radius=(0.1, scalar(ZERO, NEG)), height=(40.0, scalar()), mass=(1.0, scalar(ZERO, NEG)))
T("scenes.terrain", lambda x, **kw: wb.scenes.terrain(**kw), world=(W, world()), half=(1.0, scalar(ZERO, NEG)),
  cells=(2, integer(("0", 0), ("-1", -1), ("257", 257))), relief=(0.1, scalar(NEG)), walls=(False, flag()),
  mesh=(False, flag()))
T("scenes.hull_pile", lambda x, **kw: wb.scenes.hull_pile(**kw), world=(W, world()), n=(2, _COUNT),
  points=(8, integer(("3", 3), ("33", 33))), seed=(0, integer(("-1", -1))), mesh=(False, flag()))
T("scenes.pendulum", lambda x, **kw: wb.scenes.pendulum(**kw), world=(W, world()), length=(1.0, scalar(ZERO, NEG)),
  origin=((0.0, 50.0, 0.0), vec3()), half_extents=((0.1, 0.1, 0.1), vec3(("0", (0.0, 0.1, 0.1)))),
  mass=(1.0, scalar(ZERO, NEG)))
T("scenes.replicate", lambda x, **kw: wb.scenes.replicate(**kw), world=(W, world()),
  builder=(wb.scenes.chapter4, [("str", "x"), ("None", None), ("int", 5), ("object", object())], ("builder",)))
T("scenes.Scene.max_drift", lambda x, world: x.scene.max_drift(world),
  world=(W, world() + [("another world", _other("o"))]))

for _e in TABLE:  # defaults given as a function of the context (``W``) become C values
    for _a in _e.args.values():
        if _a.good is W:
            _a.good = C(W)

# Members without a value argument: the reason says why. Getters of Body are in TABLE (their
# handle is their argument); every other read-only property reads state and takes nothing.
NO_VALUE = {}


def _no_value(reason, *keys):
    for k in keys:
        NO_VALUE[k] = reason


_no_value("read-only property: takes no value (assigning raises AttributeError: test_read_only_properties_refuse_"
          "assignment)",
          *[f"World.{n}" for n in ("angular_velocities", "awake_count", "bodies", "body_count", "capacity",
                                   "constraints", "linear_velocities", "local_time", "positions", "rotations",
                                   "solver_substeps", "step_count", "time", "uses_graph", "num_worlds")],
          "Body.is_valid", "Body.world", "Body.index", "Body.generation", "BodyArray.indices", "BodyArray.generations",
          *[f"Camera.{n}" for n in ("aspect", "basis", "distance", "forward", "position", "target", "up",
                                    "tan_half_fov")],
          *[f"Generic6DofConstraint.{n}" for n in (
              "angular_lower_limit", "angular_upper_limit", "linear_lower_limit", "linear_upper_limit",
              "lower_limits", "upper_limits", "stop_cfm", "stop_erp", "is_added", "slot", "body_a", "body_b",
              "motor_enabled", "servo_enabled", "target_velocities", "max_motor_forces", "servo_targets", "motor_cfms",
              "motor_erps")],
          "Picker.force", "Picker.is_holding", "Picker.target", *[f"App.{n}" for n in ("fps", "timings_ms",
                                                                                         "last_timings_ms", "world")],
          *[f"Snapshot.{n}" for n in ("body_count", "buffers", "capacity", "nbytes", "step_count", "time")],
          *[f"UsdRecorder.{n}" for n in ("constraints", "frame_count", "time_codes")], "scenes.Scene.initial_positions")
_no_value("the getter of a settable property: takes no value (its setter is the TABLE entry 'key=')",
          *[f"World.{n}" for n in ("gravity", "solver_iterations", "deactivation_time", "sleeping", "on_non_finite",
                                   "default_world")],
          *[f"Camera.{n}" for n in ("fov_y", "near", "far", "width", "height")],
          *[f"Generic6DofConstraint.{n}" for n in ("max_force", "frame_a", "frame_b", "disable_collisions")],
          "Transform.origin", "Transform.rotation", "Picker.max_force",
          *[f"App.{n}" for n in ("hud", "paused", "fixed_dt", "max_substeps")])
_no_value("takes no argument", "World.contacts", "World.save_state", "World.state_hash", "World.get_debug_mode",
          "World.get_debug_drawer", "Transform.copy", "Transform.inverse",
          "Camera.view_matrix", "Camera.projection_matrix", "Picker.release", "App.frame", "App.hud_lines",
          "App.reset", "App.contact_count", "Recorder.capture", "Recorder.save", "UsdRecorder.save",
          "get_log_level", "DebugDrawer()", *[f"{s}.{m}" for s in ("Box", "Sphere", "Capsule", "Cylinder", "Cone", "ConvexHull",
                                                                      "Compound", "TriangleMesh", "Plane")
                                               for m in ("params", "volume")])
_no_value("abstract base: wb.Shape() holds nothing and every method raises NotImplementedError; a shape argument "
          "refuses it (check_shape)", "Shape()", "Shape.params", "Shape.volume", "Shape.principal_inertia")
_no_value("a callback: the engine calls it with valid values, users override it", "DebugDrawer.draw_line",
          "DebugDrawer.draw_contact_point", "DebugDrawer.report_error_warning", "DebugDrawer.draw_3d_text")
_no_value("made by the engine (create_bodies, world.bodies, world.handle); a hand-made handle is checked where it "
          "is used (the forged cases of handles())", "Body()", "BodyArray()")
_no_value("made by world.save_state(); restore_state refuses anything else", "Snapshot()")
_no_value("a result record made by the engine (plain data)", "RayHit()", "RayCastResult()", "RayCastAllResult()",
          "Contacts()", "ContactManifold()", "scenes.Scene()")

# Public instance attributes (plain data, no property): the reason says why none is validated.
ATTRIBUTES = {}


def _attributes(reason, *keys):
    for k in keys:
        ATTRIBUTES[k] = reason


_attributes("the façade's parts (docs/INTERNALS.md), not user input", *[f"World.{n}" for n in (
    "bodies_storage", "broadphase", "constraint_graph", "contacts_buffers", "device", "interpolation", "islands",
    "joint_storage", "pipeline", "ray_caster", "viz")])
_attributes("fields of a result record (plain data the engine filled)",
            *[f"RayHit.{n}" for n in ("body", "fraction", "has_hit", "normal", "point")],
            *[f"RayCastResult.{n}" for n in ("body", "fraction", "hit", "normal", "point")],
            *[f"RayCastAllResult.{n}" for n in ("body", "count", "fraction", "normal", "overflow", "point")],
            *[f"Contacts.{n}" for n in ("body_a", "body_b", "normal", "normal_impulse", "position", "separation")],
            *[f"ContactManifold.{n}" for n in ("features", "normal", "points_a", "points_b", "separations")],
            *[f"scenes.Scene.{n}" for n in ("dynamic", "extra", "name", "static")])
_attributes("frozen dataclass field: assigning raises FrozenInstanceError (an AttributeError)", "Box.half_extents",
            "Sphere.radius", "Capsule.radius", "Capsule.half_height", "Cylinder.radius", "Cylinder.half_height",
            "Cone.radius", "Cone.half_height", "Plane.normal", "Plane.offset", "Material.friction",
            "Material.restitution")
_attributes("a hull's computed geometry: assigning raises AttributeError (ConvexHull is immutable), the arrays are "
            "read-only", *[f"ConvexHull.{n}" for n in ("points", "vertices", "faces", "edges", "center", "rotation",
                                                       "half_extents", "center_of_mass", "centroid")])
_attributes("a compound's computed frame and children: assigning raises AttributeError (Compound is immutable), "
            "the arrays are read-only", *[f"Compound.{n}" for n in ("children", "local_children", "center", "rotation",
                                                                    "half_extents", "center_of_mass",
                                                                    "principal_axes", "materials", "masses",
                                                                    "mass_fractions")])
_attributes("a mesh's computed frame and triangles: assigning raises AttributeError (TriangleMesh is immutable), the "
            "arrays are read-only", *[f"TriangleMesh.{n}" for n in ("points", "vertices", "triangles", "center",
                                                                    "rotation", "half_extents")])
_attributes("NOT VALIDATED on assignment (a plain attribute; needs its own issue: make it a validated or read-only "
            "property)",
            "Picker.body", "Picker.camera", "Picker.world_index",
            "Picker.constraint", "Picker.lock_angular", "Picker.world", "App.camera", "App.picker",
            "App.quit_requested", "App.show_help", "Recorder.camera", "Recorder.debug_mode", "Recorder.fps",
            "Recorder.frames", "Recorder.gif", "Recorder.path", "Recorder.render_kwargs", "Recorder.world",
            "UsdRecorder.fps", "UsdRecorder.interpolated", "UsdRecorder.path", "UsdRecorder.up_axis",
            "UsdRecorder.world", "UsdRecorder.world_index")

# Known failures whose fix belongs to a file this change may not edit (the report gives the fix):
# (entry, argument) -> reason. Strict: the day the fix lands, the mark must go.
OWNER_FIXES = {}  # none left: every case the table found is fixed at its cause


# ---- the context: worlds and objects the cases share ------------------------------------------------
class Ctx:
    """A busy world (a ground, boxes asleep and awake, forces pending, a constraint, a debug mode,
    leftover time, a stale handle), another world (foreign handles and constraints), a camera, a
    picker, an application on a third world, recorders, snapshots and files."""

    def __init__(self, tmp):
        self.tmp = tmp
        self.dirty = False
        w = self.w = wb.World()
        self.g = w.create_body(wb.Box((20, 0.5, 20)), mass=0.0, position=(0, -0.5, 0))
        self.b = w.create_bodies(BOX, masses=1.0, positions=[(0, 0.5, 0), (3, 0.5, 0), (6, 3, 0), (-3, 0.5, 0)])
        self.c = w.add_constraint(wb.PointToPointConstraint(self.b[2], (0, 0.5, 0)))
        self.free = wb.Generic6DofConstraint(self.b[1])  # of this world, not added
        for _ in range(10):
            w.step(1 / 60)
        w.step(1 / 200)  # leftover time
        w.set_activation_states(self.b[3], wb.ISLAND_SLEEPING)
        w.apply_forces(self.b[1], [(0, 1, 0)])
        w.set_debug_mode(wb.DBG_DRAW_WIREFRAME)
        w.ray_test((0, 5, 0), (0, -5, 0))  # the ray caster's buffers exist
        stale = w.create_body(BOX, position=(9, 9, 9))
        w.destroy_body(stale)
        self.stale = stale
        self.cam = wb.Camera(position=(0, 4, 14), target=(0, 0.5, 0), width=160, height=120)
        self.picker = wb.Picker(w, self.cam)
        self.tr = wb.Transform((1, 2, 3))
        self.shapes = {type(s): s for s in (BOX, wb.Sphere(0.5), wb.Capsule(0.5, 0.5), wb.Cylinder(0.5, 0.5),
                                            wb.Cone(0.5, 0.5), wb.ConvexHull(CUBE_POINTS), wb.Plane(),
                                            wb.Compound([(BOX, wb.Transform((0.5, 0, 0))), _KID]),
                                            wb.TriangleMesh(_TRI_V, [(0, 1, 2)]))}
        self.snap = w.save_state()
        self.scene = wb.scenes.Scene("boxes", self.b, [self.g], {"initial_positions": np.zeros((4, 3))})
        o = self.o = wb.World()
        self.ob = o.create_body(BOX)
        self.oarr = o.create_bodies(BOX, masses=1.0, positions=[(3, 0, 0), (6, 0, 0)])
        self.oc = o.add_constraint(wb.PointToPointConstraint(self.ob, (0, 0.5, 0)))
        self.ofree = wb.FixedConstraint(self.oarr[0])
        self.osnap = o.save_state()
        aw = self.aw = wb.World()
        aw.create_body(wb.Box((5, 0.5, 5)), mass=0.0, position=(0, -0.5, 0))
        aw.create_body(BOX, position=(0, 0.5, 0))
        self.acam = wb.Camera(position=(0, 3, 8), target=(0, 0.5, 0), width=80, height=60)
        self.app = wb.App(aw, self.acam)
        self.usd = wb.UsdRecorder(w, os.path.join(tmp, "ctx.usda"))
        self.text_file = os.path.join(tmp, "text.txt")
        with open(self.text_file, "w") as f:
            f.write("not a snapshot, not USD\n")
        self.obj_file = os.path.join(tmp, "cube.obj")
        with open(self.obj_file, "w") as f:
            f.write("".join(f"v {a} {b} {c}\n" for a, b, c in CUBE_POINTS) + "f 1 2 4 3\nf 5 6 8 7\n")
        self.empty_obj = os.path.join(tmp, "empty.obj")
        with open(self.empty_obj, "w") as f:
            f.write("# no vertices\n")
        self.snap_file = os.path.join(tmp, "ctx.npz")
        self.usd_file = os.path.join(tmp, "ctx_file.usda")
        if not os.path.exists(self.snap_file):
            w.save(self.snap_file)
            rec = wb.UsdRecorder(o, self.usd_file)
            rec.record()
            rec.save()
        self.handles = [self.g, *self.b, self.stale, self.ob, *self.oarr]
        self.constraints = [self.c, self.free, self.oc, self.ofree]
        self.fingerprint = fingerprint(self)


def _arrays(storage):
    return tuple((n, a.numpy().tobytes()) for n, a in storage.arrays.items())


def fingerprint(x):
    """Everything a call could change, as comparable values."""
    f = {}
    for tag, w in (("world", x.w), ("other world", x.o), ("app world", x.app.world)):
        st = w.bodies_storage
        f[tag] = (w.state_hash(), w.body_count, w.capacity, st.alive.tobytes(), st.generation.tobytes(),
                  tuple(id(c) for c in w.constraints), tuple(w.gravity.tolist()), w.time, w.local_time, w.step_count,
                  w.sleeping, w.deactivation_time, w.solver_iterations, int(w.get_debug_mode()),
                  id(w.get_debug_drawer()), w.pipeline.forces_applied, st.pose_version, st.topology_version,
                  tuple(st.shapes), getattr(w, "on_non_finite", None), w.viz.renderer is None,
                  w.ray_caster.excluded.numpy().tobytes() if w.ray_caster.capacity else None)
        f[tag + " bodies"] = _arrays(st)
        f[tag + " joints"] = _arrays(w.joint_storage)
    f["handles"] = tuple(h.is_valid for h in x.handles)
    f["constraints"] = tuple(
        (c.lower_limits.tobytes(), c.upper_limits.tobytes(), c.stop_cfm.tobytes(), c.stop_erp.tobytes(), c.max_force,
         c.frame_a.origin.tobytes(), c.frame_a.rotation.tobytes(), c.frame_b.origin.tobytes(),
         c.frame_b.rotation.tobytes(), c.is_added, c.disable_collisions, c.body_a, c.body_b) for c in x.constraints)
    f["cameras"] = tuple((cam.position.tobytes(), cam.target.tobytes(), cam.up.tobytes(), cam.fov_y, cam.near, cam.far,
                          cam.width, cam.height) for cam in (x.cam, x.acam))
    f["picker"] = (x.picker.is_holding, x.picker.max_force, x.picker.lock_angular, x.picker.world, x.picker.camera)
    f["transform"] = (x.tr.origin.tobytes(), x.tr.rotation.tobytes())
    a = x.app
    f["app"] = (id(a.world), a.paused, a.show_help, a.quit_requested, a.hud, a.fixed_dt, a.max_substeps, id(a.picker),
                a.picker.is_holding)
    f["log level"] = wb.get_log_level()
    f["recorders"] = (x.usd.frame_count, x.usd.fps)
    return f


_CTX = {}


@pytest.fixture
def ctx(tmp_path_factory):
    x = _CTX.get("ctx")
    if x is None or x.dirty:
        tmp = _CTX.setdefault("tmp", str(tmp_path_factory.mktemp("public_api")))
        x = _CTX["ctx"] = Ctx(tmp)
    return x


# ---- the walk ------------------------------------------------------------------------------------
def _cases():
    for e in TABLE:
        for arg, a in e.args.items():
            labels = [lab for lab, _ in a.bads]
            assert len(set(labels)) == len(labels), (e.key, arg, labels)
            for label, value in a.bads:
                marks = ()
                reason = OWNER_FIXES.get((e.key, arg, label)) or OWNER_FIXES.get((e.key, arg))
                if reason:
                    marks = pytest.mark.xfail(strict=True, reason=reason)
                yield pytest.param(e, arg, value, id=f"{e.key}|{arg.rstrip('_')}={label}", marks=marks)


CASES = list(_cases())


def _names(msg, words):
    return any(re.search(rf"(?<![A-Za-z0-9]){re.escape(w)}(?![A-Za-z0-9])", msg, re.I) for w in words)


@pytest.mark.parametrize("entry,arg,bad", CASES)
def test_bad_input_raises_our_error_naming_the_argument_and_changes_nothing(ctx, entry, arg, bad):
    kwargs = {k: _value(a.good, ctx) for k, a in entry.args.items()}
    kwargs[arg] = bad = _value(bad, ctx)
    before = ctx.fingerprint
    ctx.dirty = True  # until the case has passed
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            entry.call(ctx, **kwargs)
        except wb.WarpbodyError as e:
            error = e
        except Exception as e:  # noqa: BLE001 - the point: any other exception is a failure
            raise AssertionError(f"{entry.key}({arg}={bad!r:.60}) raised {type(e).__name__}, not a "
                                 f"wb.WarpbodyError: {e}") from e
        else:
            raise AssertionError(f"{entry.key}({arg}={bad!r:.60}) was accepted")
    after = fingerprint(ctx)
    changed = [k for k in before if before[k] != after[k]]
    assert not changed, f"{entry.key}({arg}={bad!r:.60}) raised but changed {changed}"
    says = entry.args[arg].says or (arg.rstrip("_"),)
    assert _names(str(error), says), f"{entry.key}: the message does not name {says}: {error}"
    ctx.dirty = False


# ---- completeness ---------------------------------------------------------------------------------
VALUE_DUNDERS = ("__getitem__", "__setitem__", "__mul__", "__rmul__", "__call__")


def _owner(cls, name):
    """The class of ``cls``'s MRO that defines ``name`` (without reading a ``__dict__``)."""
    return next(a.defining_class for a in inspect.classify_class_attrs(cls) if a.name == name)


def _classes():
    """(qualified prefix, class) of every class of wb.__all__ and wb.scenes (no enums, exceptions)."""
    out = []
    for n in wb.__all__:
        o = getattr(wb, n)
        if inspect.isclass(o) and not issubclass(o, (enum.Enum, BaseException)):
            out.append((n, o))
    for n, o in inspect.getmembers(wb.scenes, inspect.isclass):
        if o.__module__ == wb.scenes.__name__:
            out.append((f"scenes.{n}", o))
    return out


def _prefix(cls):
    return next(p for p, c in _classes() if c is cls)


def public_surface():
    """{key: kind} of every public name: functions, constructors, methods, properties (getter, and
    setter as ``key=``), slot attributes, value-taking operators."""
    keys = {}
    for n in wb.__all__:
        o = getattr(wb, n)
        if inspect.isfunction(o):
            keys[n] = "function"
    for n, o in inspect.getmembers(wb.scenes, inspect.isfunction):
        if o.__module__ == wb.scenes.__name__ and not n.startswith("_"):
            keys[f"scenes.{n}"] = "function"
    for prefix, cls in _classes():
        keys[f"{prefix}()"] = "constructor"
        for name, attr in inspect.getmembers(cls):
            if name.startswith("_") and name not in VALUE_DUNDERS:
                continue
            owner = _owner(cls, name)
            if owner is object:
                continue
            p = _prefix(owner) if any(c is owner for _, c in _classes()) else prefix
            if isinstance(attr, property):
                keys[f"{p}.{name}"] = "getter"
                if attr.fset is not None:
                    keys[f"{p}.{name}="] = "setter"
            elif inspect.ismemberdescriptor(attr):
                keys[f"{p}.{name}"] = "slot attribute"
            elif callable(attr):
                keys[f"{p}.{name}"] = "method"
    return keys


def _samples(x):
    """A sample instance of each class, for its instance attributes."""
    w = x.w
    return [w, x.b[0], x.b, x.cam, x.tr, x.c, x.free, wb.HingeConstraint(x.b[0]), wb.SliderConstraint(x.b[0]),
            wb.FixedConstraint(x.b[0]), x.picker, x.app, x.snap, w.contacts(), wb.DebugDrawer(),
            w.ray_test((0, 5, 0), (0, -5, 0)), w.ray_cast_batch(np.zeros((1, 3)), np.ones((1, 3))),
            w.ray_cast_batch_all(np.zeros((1, 3)), np.ones((1, 3))), *x.shapes.values(),
            wb.collide(BOX, (0, 0, 0), (0, 0, 0, 1), wb.Plane(), (0, 0, 0), (0, 0, 0, 1)),
            wb.Recorder(w, x.cam, os.path.join(x.tmp, "sample.gif")), x.usd, x.scene, wb.Material(0.5)]


def instance_attributes(x):
    keys = set()
    for obj in _samples(x):
        cls = type(obj)
        for name in set(dir(obj)) - set(dir(cls)):
            if not name.startswith("_"):
                keys.add(f"{_prefix(cls)}.{name}")
    return keys


def test_every_public_name_has_a_table_entry(ctx):
    """New API must be added to TABLE (with its bad values), NO_VALUE or ATTRIBUTES (with a reason)."""
    table = {e.key for e in TABLE}
    surface = public_surface()
    missing = sorted(k for k in surface if k not in table and k not in NO_VALUE)
    assert not missing, f"public names without a table entry (TABLE, or NO_VALUE with the reason): {missing}"
    attrs = instance_attributes(ctx)
    missing = sorted(attrs - set(ATTRIBUTES) - table - set(NO_VALUE))
    assert not missing, f"public instance attributes without an entry (TABLE or ATTRIBUTES): {missing}"
    # and nothing stale: every key names something that exists
    known = set(surface) | attrs
    extra = sorted(k.split(" ")[0] for k in table | set(NO_VALUE) | set(ATTRIBUTES)
                   if k.split(" ")[0] not in known)
    assert not extra, f"table keys that name nothing public: {extra}"
    # every value-taking callable has at least one argument with bad values in the table
    for e in TABLE:
        assert e.args and all(a.bads for a in e.args.values()), e.key
    # the setters the table walks are the settable properties
    for k, kind in surface.items():
        if kind == "setter":
            assert k in table or k in NO_VALUE, k


def test_read_only_properties_refuse_assignment(ctx):
    """A read-only property, slot attribute or frozen field is never silently overwritten."""
    objs = {type(o): o for o in _samples(ctx)}
    for key, kind in public_surface().items():
        if kind not in ("getter", "slot attribute") or f"{key}=" in public_surface():
            continue
        prefix, name = key.rsplit(".", 1)
        cls = next(c for p, c in _classes() if p == prefix)
        obj = objs.get(cls) or next((o for t, o in objs.items() if issubclass(t, cls)), None)
        if obj is None:
            continue
        before = fingerprint(ctx)
        try:
            value = getattr(obj, name)
        except wb.WarpbodyError:  # e.g. applied_force of a constraint in no world
            value = None
        with pytest.raises(AttributeError):
            setattr(obj, name, value)
        assert fingerprint(ctx) == before, key


def test_the_table_is_large_and_every_case_names_its_entry():
    assert len(TABLE) > 150 and len(CASES) > 2000
    ids = [c.id for c in CASES]
    assert len(set(ids)) == len(ids)
