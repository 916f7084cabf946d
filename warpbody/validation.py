"""Input checks shared by the host API. They raise InvalidArgumentError and never mutate."""

import numpy as np

from .errors import InvalidArgumentError

QUAT_NORMALIZE_TOLERANCE = 1.0e-3  # |q| within this of 1 is renormalised; beyond, rejected


def read_only(a):
    """``a`` with its writeable flag off: a getter's copy, so that ``body.position[1] += 1``
    raises instead of editing a copy nobody reads. Scalars pass through."""
    if isinstance(a, np.ndarray):
        a.flags.writeable = False
    return a


def vec3(value, name="vector"):
    """A finite (3,) float64 copy of ``value`` (never a view of the caller's array)."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InvalidArgumentError(f"{name} must be 3 numbers, got {value!r}") from e
    if a.shape != (3,):
        raise InvalidArgumentError(f"{name} must have 3 components, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidArgumentError(f"{name} must be finite, got {a.tolist()}")
    return a


def quat(value, name="rotation"):
    """One unit quaternion (x, y, z, w), renormalised when within the tolerance of unit norm."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InvalidArgumentError(f"{name} must be a quaternion (x, y, z, w), got {value!r}") from e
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


def positive(value, name):
    v = scalar(value, name)
    if not v > 0.0:
        raise InvalidArgumentError(f"{name} must be > 0, got {v}")
    return v


def positive_or_inf(value, name):
    """> 0, where math.inf means "no limit" (force caps)."""
    if isinstance(value, (int, float, np.floating)) and value == np.inf:
        return float("inf")
    return positive(value, name)


def non_negative(value, name):
    v = scalar(value, name)
    if v < 0.0:
        raise InvalidArgumentError(f"{name} must be >= 0, got {v}")
    return v


def scalar(value, name):
    try:
        v = float(value)
    except (TypeError, ValueError) as e:
        raise InvalidArgumentError(f"{name} must be a number, got {value!r}") from e
    if not np.isfinite(v):
        raise InvalidArgumentError(f"{name} must be finite, got {v}")
    return v


def integer(value, name, lo=None, hi=None, what=None):
    """An int in [lo, hi] (either bound may be None); bools, fractions, NaN and infinities are
    rejected. ``what`` replaces the default description in the message."""
    try:
        ok = not isinstance(value, bool) and int(value) == value
    except (TypeError, ValueError, OverflowError):
        ok = False
    ok = ok and (lo is None or value >= lo) and (hi is None or value <= hi)
    if not ok:
        if what is None:
            what = "an integer" + (f" >= {lo}" if lo is not None and hi is None else "") + \
                (f" in [{lo}, {hi}]" if lo is not None and hi is not None else "")
        raise InvalidArgumentError(f"{name} must be {what}, got {value!r}")
    return int(value)


def batch(values, n, width, name, dtype=np.float64):
    """An (n, width) (or (n,) when width is None) finite array, from numpy, lists or Warp arrays."""
    if hasattr(values, "numpy") and not isinstance(values, np.ndarray):
        values = values.numpy()
    if isinstance(values, np.ndarray) and values.dtype.kind not in "fiu":
        raise InvalidArgumentError(f"{name} must be numeric, got dtype {values.dtype}")
    try:
        a = np.asarray(values, dtype=dtype)
    except (TypeError, ValueError) as e:
        raise InvalidArgumentError(f"{name} must be a numeric array") from e
    want = (n,) if width is None else (n, width)
    if a.shape != want:
        raise InvalidArgumentError(f"{name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidArgumentError(f"{name} must be finite")
    return a
