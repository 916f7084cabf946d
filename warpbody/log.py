"""What warpbody lets Warp print: nothing, unless asked.

Warp 1.20 writes three things on a first ``wb.World()``:

* its banner (``Warp 1.20.1 initialized:``, CUDA status, devices, kernel cache: 6-7 lines) and
  one ``Module warpbody.kernels.<name> <hash> load on device 'cpu' took ... ms (cached)`` line per
  kernel module. Both go through Warp's logger at ``LOG_INFO`` (warp/_src/context.py
  ``Runtime.__init__``: ``if warp.config.log_level <= warp.LOG_INFO: ... log_info(greeting)``;
  ``Module.load``: ``ScopedTimer(..., active=warp.config.log_level <= warp.LOG_INFO)``), so
  ``wp.config.log_level = wp.LOG_WARNING`` silences them and keeps Warp's warnings and errors.
  ``wp.config.quiet`` no longer exists in warp 1.20 (warp/config.py has no such setting, nothing
  reads it): setting it does nothing.
* ``Warp CUDA warning: Could not find or load the NVIDIA CUDA driver. GPU execution will not be
  available.`` on a machine without a driver. The native library writes it with
  ``fprintf(stderr, ...)`` (warp/native/cuda_util.cpp ``init_cuda_driver``), from ``cuda_init()``,
  which ``wp_init()`` calls unconditionally in a CUDA build (warp/native/warp.cpp ``wp_init``:
  ``#if WP_ENABLE_CUDA ... cuda_init();``), and ``Runtime.__init__`` calls ``wp_init`` on every
  ``wp.init()``. Warp 1.20 has no switch to initialize the CPU runtime alone: no
  ``wp.config.enable_cuda`` or similar, no environment variable (the Python side reads only
  ``WARP_CACHE_PATH`` and ``WARP_ENABLE_MEMPOOLS_AT_INIT``, the native one ``WARP_DEBUG`` and
  ``WARP_DUMP_LTOIR``). So for a CPU world, ``init_warp`` lets Warp probe CUDA and drops exactly
  that line: it points file descriptor 2 at a temporary file around ``wp.init()`` only, then writes
  back everything else that arrived there (Warp's or anyone's), so no other warning or error is
  lost.

Levels (``set_log_level``; Warp's numeric levels are Python logging's):

=========  ==========================  ==========================================================
level      wp.config.log_level         prints
=========  ==========================  ==========================================================
"quiet"    LOG_WARNING (30)            Warp's warnings and errors only (the default)
"info"     LOG_INFO (20)               also Warp's banner and one line per kernel module load
"debug"    LOG_DEBUG (10)              also Warp's debug output, and the CUDA driver warning of a
                                       CPU world
=========  ==========================  ==========================================================

``import warpbody`` applies ``WARPBODY_VERBOSE`` before Warp initializes: unset, empty, ``0``,
``false``, ``no`` or ``quiet``: quiet; ``1``, ``true``, ``yes`` or ``info``: info; ``2`` or
``debug``: debug. Unset, it leaves a level the program gave Warp itself before importing
warpbody (anything but Warp's default ``LOG_INFO``) as it is.
"""

from __future__ import annotations

import os
import sys
import tempfile
import warnings

import warp as wp

from .errors import InvalidArgumentError, WarpbodyWarning

LEVELS = {"quiet": wp.LOG_WARNING, "info": wp.LOG_INFO, "debug": wp.LOG_DEBUG}
ENVIRONMENT_VARIABLE = "WARPBODY_VERBOSE"
_ENVIRONMENT_VALUES = {"": "quiet", "0": "quiet", "false": "quiet", "no": "quiet", "quiet": "quiet",
                       "1": "info", "true": "info", "yes": "info", "info": "info", "2": "debug", "debug": "debug"}
CUDA_DRIVER_WARNING = "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver"

_initialized = False  # init_warp ran (warp's runtime exists)


def set_log_level(level):
    """How much Warp prints: "quiet" (default: warnings and errors), "info" (also Warp's banner
    and kernel module loads) or "debug"; or a numeric level (``wp.LOG_*`` / ``logging.*``: 10,
    20, 30, 40). Takes effect at once, for the banner only before the first ``wb.World()``."""
    if isinstance(level, str) and level.lower() in LEVELS:
        value = LEVELS[level.lower()]
    elif not isinstance(level, bool) and isinstance(level, int) and level >= 0:
        value = int(level)
    else:
        raise InvalidArgumentError(f"log level must be one of {', '.join(map(repr, LEVELS))} or a numeric level "
                                   f"(wp.LOG_DEBUG 10 ... wp.LOG_ERROR 40), got {level!r}")
    wp.config.log_level = value


def get_log_level():
    """The current level: "quiet", "info" or "debug", or Warp's number for any other."""
    value = wp.config.log_level
    for name, v in LEVELS.items():
        if v == value:
            return name
    return value


def apply_environment(environ=None):
    """``import warpbody``'s step: the level of ``WARPBODY_VERBOSE`` (module docstring)."""
    environ = os.environ if environ is None else environ
    raw = environ.get(ENVIRONMENT_VARIABLE)
    if raw is None:
        if wp.config.log_level == wp.LOG_INFO:  # Warp's default: nobody asked for its output
            set_log_level("quiet")
        return
    name = _ENVIRONMENT_VALUES.get(raw.strip().lower())
    if name is None:
        set_log_level("quiet")
        warnings.warn(f"{ENVIRONMENT_VARIABLE}={raw!r} is not one of {', '.join(sorted(set(_ENVIRONMENT_VALUES)))}; "
                      "warpbody stays quiet", WarpbodyWarning, stacklevel=3)
        return
    set_log_level(name)


def _is_cpu(device):
    return isinstance(device, str) and device.strip().lower() == "cpu"


def init_warp(device="cpu"):
    """``wp.init()`` for a world on ``device``, minus the CUDA driver warning of a CPU world.

    Warp cannot initialize without probing CUDA (module docstring), so for ``device == "cpu"``
    (below the "debug" level) the probe's one stderr line is dropped; every other line written
    to stderr meanwhile is written back. Other devices, and later calls, are plain ``wp.init()``.
    A device Warp does not know on this machine raises InvalidArgumentError."""
    global _initialized
    if not _initialized:
        if _is_cpu(device) and wp.config.log_level > wp.LOG_DEBUG:
            _init_without_cuda_driver_warning()
        else:
            wp.init()
        _initialized = True
    try:  # the device exists (a name Warp knows, on this machine)
        wp.get_device(device)
    except (ValueError, RuntimeError, TypeError) as e:
        raise InvalidArgumentError(f"device must be a Warp device of this machine (\"cpu\", \"cuda:0\", ...), got "
                                   f"{device!r:.60}: {e}") from None


def _init_without_cuda_driver_warning():
    try:
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:
                stream.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no usable fd 2 (an embedded interpreter): say it all
        wp.init()
        return
    with tempfile.TemporaryFile() as captured:
        try:
            os.dup2(captured.fileno(), 2)
            try:
                wp.init()
            finally:
                if sys.stderr is not None:
                    sys.stderr.flush()
                os.dup2(saved, 2)
        finally:
            os.close(saved)
            captured.seek(0)
            text = captured.read().decode("utf-8", errors="replace")
            rest = "".join(line for line in text.splitlines(keepends=True) if not line.startswith(CUDA_DRIVER_WARNING))
            if rest:
                if sys.stderr is not None:
                    sys.stderr.write(rest)
                    sys.stderr.flush()
                else:
                    os.write(2, rest.encode("utf-8"))
