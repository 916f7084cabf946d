"""Input checks shared by the host API. They raise InvalidArgumentError and never mutate.

Every value the engine keeps is stored in float32, so every check runs in that precision: a number
must be finite *after* conversion to float32 (|x| <= FLOAT32_MAX, 3.4e38), not merely in float64.
Only real numbers pass: complex, bool, str, bytes and object values are refused by name (numpy
would drop an imaginary part with a warning, or turn True into 1.0, silently). Where the physics
needs a range, the range is checked too (the constants below; README, "Conventions").
"""

import math
import numbers
import os

import numpy as np

from .errors import InvalidArgumentError

QUAT_NORMALIZE_TOLERANCE = 1.0e-3  # |q| within this of 1 is renormalised; beyond, rejected
FLOAT32_MAX = float(np.finfo(np.float32).max)  # 3.4028235e38: what the stored precision holds
# [m] the largest coordinate (positions, points, plane offsets) and size (half extents, radii, half
# heights), and the smallest size: squares, sums and differences of two of them stay finite (and
# sizes' squares non-zero) in float32, as the kernels' distance tests need
MAX_LENGTH = 1.0e18
MIN_SIZE = 1.0e-18
MAX_SPEED = 1.0e18  # [m/s] and [rad/s]: |component| of linear and angular velocities
MASS_MIN = 1.0e-30  # [kg] a dynamic body's mass lies in [MASS_MIN, MASS_MAX] (0: static); its
MASS_MAX = 1.0e30  # inverse and its inertia (mass × size²) must also be finite and non-zero in float32
FRICTION_MAX = 1.0e18  # a pair's sqrt(μa·μb) stays finite in float32
RESTITUTION_MAX = 1.0  # restitution in [0, 1]: above 1 a bounce would add energy

# Plain floats and ints (Python's or numpy's scalars, not bool): the host calls' common case,
# checked without numpy's array machinery (a numpy check of one value costs ~5 µs, a create_body
# made ten). Values near a limit, and everything else, take the numpy path, which compares in float32.
_PLAIN = (float, int, np.float64, np.float32, np.int64, np.int32)
_SAFE = FLOAT32_MAX * 0.5  # below this, finite float64 is finite in float32 with room to spare


def _plain(values, limit):
    """True when every value is a plain float or int, finite, and clearly within ``limit`` (and
    float32's range), so that the numpy checks would pass; False sends them to those checks."""
    bound = _SAFE if limit is None else min(_SAFE, limit)
    for x in values:  # through float: numpy's int64 overflows in abs() (abs(-2**63) < 0)
        if type(x) not in _PLAIN or not abs(float(x)) <= bound:  # NaN fails the comparison
            return False
    return True


_KINDS = {"c": "complex numbers", "b": "booleans", "U": "strings", "S": "bytes", "O": "objects",
          "M": "datetimes", "m": "timedeltas", "V": "raw records"}


def _kind(a):
    return f"{_KINDS.get(a.dtype.kind, 'non-numbers')} (dtype {a.dtype})"


def real_array(value, name, what="numbers", copy=True):
    """``value`` (numpy, a sequence, a Warp array) as a numpy array of real numbers (float64 unless
    ``copy`` is False, then its own real dtype); complex, bool, str, bytes and object arrays are
    refused by name, ragged sequences as not ``what``."""
    if hasattr(value, "numpy") and not isinstance(value, np.ndarray):  # a wp.array (of vec3, ...)
        value = value.numpy()
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as e:  # ragged, or refuses conversion
        raise InvalidArgumentError(f"{name} must be {what}, got {value!r:.80}") from e
    if a.dtype.kind not in "fiu":
        raise InvalidArgumentError(f"{name} must be {what} (real numbers), got {_kind(a)}")
    return a.astype(np.float64) if copy else a


def _finite32(a, name, value_text):
    """Raise unless every entry of float64 ``a`` is finite once stored as float32."""
    if not np.all(np.isfinite(a)):
        raise InvalidArgumentError(f"{name} must be finite, got {value_text()}")
    if np.any(np.abs(a) > FLOAT32_MAX):
        with np.errstate(over="ignore"):
            stored = a.astype(np.float32)
        if not np.all(np.isfinite(stored)):
            raise InvalidArgumentError(
                f"{name} must be finite in float32, the stored precision (|x| <= {FLOAT32_MAX:.4g}), "
                f"got {value_text()}")


def check_magnitude(a, name, limit, unit="", value_text=None):
    """Raise unless every |entry| of ``a`` is at most ``limit``, compared in float32, the stored
    precision (a velocity stored at the limit, 1e18, written to USD in degrees and read back, is
    1.0000000019e18 in float64 and the same float32 as before)."""
    with np.errstate(over="ignore"):
        a32 = np.abs(np.asarray(a, dtype=np.float64)).astype(np.float32)
    if np.any(a32 > np.float32(limit)):
        got = value_text() if value_text else (np.ravel(a)[np.argmax(np.abs(np.ravel(a)))].item())
        raise InvalidArgumentError(f"{name} must lie within ±{limit:g}{unit}, got {got}")


def check_range(a, name, lo, hi, what=None):
    """Raise unless every entry of ``a`` lies in [lo, hi] (``what`` describes the range)."""
    if type(a) is list and len(a) <= 4 and all(lo <= x <= hi for x in a):
        return  # a vector's few plain floats (vec3_floats'): Python comparisons
    if isinstance(a, np.ndarray) and a.size <= 4 and all(lo <= x <= hi for x in a.ravel().tolist()):
        return  # a vector's few entries: Python comparisons, ~5× cheaper than the array ones
    a = np.asarray(a)
    bad = (a < lo) | (a > hi)
    if np.any(bad):
        v = a[bad].ravel()[0].item()
        if what is None:
            what = f">= {lo:g}" if hi == np.inf else f"in [{lo:g}, {hi:g}]"
        raise InvalidArgumentError(f"{name} must be {what}, got {v}")


def read_only(a):
    """``a`` with its writeable flag off: a getter's copy, so that ``body.position[1] += 1``
    raises instead of editing a copy nobody reads. Scalars pass through."""
    if isinstance(a, np.ndarray):
        a.flags.writeable = False
    return a


def vec3_floats(value, name="vector", limit=None, unit=""):
    """``vec3(value, name, limit, unit)`` as a list of three Python floats (a tuple, list or float
    array of plain numbers never builds an array: the single-body calls pass their vectors on)."""
    t = type(value)
    if (t is tuple or t is list) and len(value) == 3 and _plain(value, limit):
        return [float(x) for x in value]
    if t is np.ndarray and value.shape == (3,) and value.dtype.kind == "f":
        v = value.tolist()
        if _plain(v, limit):
            return v
    return vec3(value, name, limit, unit).tolist()


def quat_floats(value, name="rotation"):
    """``quat(value, name)`` as a list of four Python floats (the same values, bit for bit)."""
    t = type(value)
    if t is np.ndarray and value.shape == (4,) and value.dtype.kind == "f":
        value = value.tolist()
        t = list
    if (t is tuple or t is list) and len(value) == 4 and _plain(value, None):
        v = [float(x) for x in value]
        n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3])
        if abs(n - 1.0) <= QUAT_NORMALIZE_TOLERANCE:
            return [x / n for x in v]
    return quat(value, name).tolist()


def vec3(value, name="vector", limit=None, unit=""):
    """A finite (3,) float64 copy of ``value`` (never a view of the caller's array), finite in
    float32, each |component| at most ``limit`` when given."""
    if type(value) in (tuple, list) and len(value) == 3 and _plain(value, limit):
        return np.array(value, dtype=np.float64)
    if type(value) is np.ndarray and value.shape == (3,) and value.dtype.kind == "f" and \
            _plain(value.tolist(), limit):
        return value.astype(np.float64)  # a copy, never the caller's array
    a = real_array(value, name, "3 numbers")
    if a.shape != (3,):
        raise InvalidArgumentError(f"{name} must have 3 components, got shape {a.shape}")
    _finite32(a, name, lambda: a.tolist())
    if limit is not None:
        check_magnitude(a, name, limit, unit, lambda: a.tolist())
    return a


def quat(value, name="rotation"):
    """One unit quaternion (x, y, z, w), renormalised when within the tolerance of unit norm."""
    if type(value) in (tuple, list) and len(value) == 4 and _plain(value, None):
        n = math.sqrt(sum(float(x) * float(x) for x in value))  # floats: numpy ints wrap when squared
        if abs(n - 1.0) <= QUAT_NORMALIZE_TOLERANCE:
            return np.array(value, dtype=np.float64) / n
    a = real_array(value, name, "a quaternion (x, y, z, w)")
    if a.shape != (4,):
        raise InvalidArgumentError(f"{name} must be a quaternion (x, y, z, w), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidArgumentError(f"{name} must be finite, got {a.tolist()}")
    n = float(np.linalg.norm(a))
    if abs(n - 1.0) > QUAT_NORMALIZE_TOLERANCE:
        raise InvalidArgumentError(
            f"{name} {a.tolist()} is not a unit quaternion (norm {n:.6g}); pass (x, y, z, w) with norm 1")
    return a / n


def quats(a, name="rotations"):
    """(n, 4) array of quaternions: renormalise near-unit ones, reject zero/far-from-unit ones."""
    if not np.all(np.isfinite(a)):
        raise InvalidArgumentError(f"{name} must be finite")
    n = np.linalg.norm(a, axis=-1)
    bad = np.abs(n - 1.0) > QUAT_NORMALIZE_TOLERANCE
    if np.any(bad):
        k = int(np.argmax(bad))
        raise InvalidArgumentError(
            f"{name}[{k}] = {a[k].tolist()} is not a unit quaternion (norm {n[k]:.6g}); "
            "pass (x, y, z, w) with norm 1"
        )
    return a / n[..., None]


def positive(value, name, limit=None):
    """A number > 0 (in float32: one that would round to 0 is refused), at most ``limit``."""
    v = scalar(value, name, limit)
    if not v > 0.0:
        raise InvalidArgumentError(f"{name} must be > 0, got {v}")
    if np.float32(v) == 0.0:
        raise InvalidArgumentError(f"{name} must be > 0 in float32, the stored precision, got {v}")
    return v


def positive_or_inf(value, name):
    """> 0, where math.inf means "no limit" (force caps)."""
    if isinstance(value, (int, float, np.floating)) and not isinstance(value, bool) and value == np.inf:
        return float("inf")
    return positive(value, name)


def non_negative_or_inf(value, name):
    """>= 0, where math.inf means "no limit" (a motor's or a drive's force cap)."""
    if isinstance(value, (int, float, np.floating)) and not isinstance(value, bool) and value == np.inf:
        return float("inf")
    return non_negative(value, name)


def non_negative(value, name, limit=None):
    v = scalar(value, name, limit)
    if v < 0.0:
        raise InvalidArgumentError(f"{name} must be >= 0, got {v}")
    return v


def size(value, name):
    """A shape's length [m]: in [MIN_SIZE, MAX_LENGTH]."""
    v = positive(value, name)
    check_range(v, name, MIN_SIZE, MAX_LENGTH, f"in [{MIN_SIZE:g}, {MAX_LENGTH:g}] m")
    return v


def scalar(value, name, limit=None):
    """One real number, finite in float32 (|x| at most ``limit`` when given); bool, str, bytes,
    complex and arrays of more than one number are refused."""
    if type(value) in _PLAIN and abs(float(value)) <= (_SAFE if limit is None else min(_SAFE, limit)):
        return float(value)
    if isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)) or (
            isinstance(value, np.ndarray) and (value.ndim != 0 or value.dtype.kind not in "fiu")) or (
            not isinstance(value, (numbers.Real, np.ndarray)) and not hasattr(value, "__float__")):
        what = _kind(np.asarray(value)) if isinstance(value, (np.ndarray, np.generic)) else type(value).__name__
        raise InvalidArgumentError(f"{name} must be a number, got {value!r:.60} ({what})")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError) as e:
        raise InvalidArgumentError(f"{name} must be a number, got {value!r:.60}") from e
    _finite32(np.array([v]), name, lambda: v)
    if limit is not None:
        check_magnitude(v, name, limit, value_text=lambda: v)
    return v


INT_MIN, INT_MAX = -(2 ** 31), 2 ** 31 - 1  # what an int the engine keeps (int32) holds


def integer(value, name, lo=None, hi=None, what=None):
    """An int in [lo, hi] (either bound may be None) that fits in int32, as the engine keeps its
    counts, axes, sizes and slots; bools, fractions, NaN, infinities, complex numbers, strings and
    arrays are rejected. ``what`` replaces the default description in the message."""
    try:
        ok = not isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)) and \
            not (isinstance(value, np.ndarray) and value.ndim) and int(value) == value
    except (TypeError, ValueError, OverflowError):
        ok = False
    ok = ok and INT_MIN <= value <= INT_MAX and (lo is None or value >= lo) and (hi is None or value <= hi)
    if not ok:
        if what is None:
            what = "an integer" + (f" >= {lo}" if lo is not None and hi is None else "") + \
                (f" in [{lo}, {hi}]" if lo is not None and hi is not None else "") + \
                (" that fits in int32" if hi is None else "")
        raise InvalidArgumentError(f"{name} must be {what}, got {value!r:.60}")
    return int(value)


def flag(value, name):
    """A bool (Python's or numpy's): 0, 1, None, strings and arrays are refused by name, never read
    as truthy ("no" is not True)."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"{name} must be True or False, got {value!r:.60} ({type(value).__name__})")
    return bool(value)


def path(value, name="path", must_exist=False, folder_must_exist=False):
    """A file system path (str or os.PathLike) as a str; with ``must_exist`` the file must be there,
    with ``folder_must_exist`` the folder it would be written in."""
    try:
        p = os.fspath(value)
    except TypeError:
        p = None
    if not isinstance(p, str):
        raise InvalidArgumentError(f"{name} must be a path (str or os.PathLike), got {value!r:.60}")
    if must_exist and not os.path.isfile(p):
        raise InvalidArgumentError(f"{name}: no file {p!r}" + (" (a folder)" if os.path.isdir(p) else ""))
    if folder_must_exist and not os.path.isdir(os.path.dirname(os.path.abspath(p))):
        raise InvalidArgumentError(f"{name}: the folder of {p!r} does not exist")
    return p


def world(value, name="world"):
    """A wb.World."""
    from .world import World  # the world imports this module

    if not isinstance(value, World):
        raise InvalidArgumentError(f"{name} must be a wb.World, got {value!r:.60}")
    return value


def batch(values, n, width, name, dtype=np.float64, limit=None, unit=""):
    """An (n, width) (or (n,) when width is None) array from numpy, lists or Warp arrays (a
    ``wp.array`` of vec3 counts as (n, 3)), finite in float32 and, with ``limit``, within ±limit.
    ``n`` None takes any length."""
    a = real_array(values, name, "a numeric array").astype(dtype, copy=False)
    ok = a.ndim == (1 if width is None else 2) and (width is None or a.shape[1] == width) and \
        (n is None or a.shape[0] == n)
    if not ok:
        want = ("n" if n is None else n,) + (() if width is None else (width,))
        raise InvalidArgumentError(f"{name} must have shape ({', '.join(map(str, want))}"
                                   f"{',' if width is None else ''}), got {a.shape}")
    _finite32(a, name, lambda: _first_bad(a))
    if limit is not None:
        check_magnitude(a, name, limit, unit, lambda: _first_bad(a, limit))
    return a


def _first_bad(a, limit=FLOAT32_MAX):
    """The first row of ``a`` holding a non-finite value or one beyond ``limit``, for a message."""
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(a) | (np.abs(a) > limit)
    flat = np.flatnonzero(bad.reshape(len(a), -1).any(axis=1)) if a.ndim else [0]
    k = int(flat[0]) if len(flat) else 0
    return f"[{k}] = {np.asarray(a[k]).tolist()}" if a.ndim else a.item()
