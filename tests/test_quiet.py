"""Quiet by default (issue 15): a new user's first ``wb.World()`` prints nothing, neither Warp's
banner nor its kernel-load lines nor, on a CPU-only run, its CUDA driver warning;
``WARPBODY_VERBOSE=1`` / ``wb.set_log_level`` bring Warp's lines back, and warpbody's own warnings
are never swallowed. Each check runs in a fresh interpreter (Warp initializes once per process)."""

import os
import pathlib
import subprocess
import sys

import pytest
import warp as wp

import warpbody as wb
from warpbody import log

ROOT = pathlib.Path(__file__).resolve().parent.parent
FIRST_WORLD = "import warpbody as wb; wb.World().step(1/60)"


def run(code=FIRST_WORLD, **env):
    """``python -c code`` from the repository root, the source tree on PYTHONPATH, without
    WARPBODY_VERBOSE unless given."""
    e = {k: v for k, v in os.environ.items() if k != log.ENVIRONMENT_VARIABLE}
    e["PYTHONPATH"] = str(ROOT)
    e.update(env)
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=e, capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, f"exit {r.returncode}\nstdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    return r


def test_the_first_world_prints_nothing():
    r = run()
    assert r.stdout == "" and r.stderr == ""


def test_the_first_world_prints_nothing_with_a_cold_kernel_cache(tmp_path):
    # every kernel module compiles here (tens of seconds): compilation must be silent too
    r = run(WARP_CACHE_PATH=str(tmp_path))
    assert r.stdout == "" and r.stderr == ""
    assert any(tmp_path.rglob("*.o")) or any(tmp_path.rglob("*.meta"))  # it did compile into the cold cache


def test_verbose_shows_warps_banner_and_module_loads_but_not_the_cuda_driver_warning():
    r = run(**{log.ENVIRONMENT_VARIABLE: "1"})
    assert f"Warp {wp.config.version} initialized:" in r.stdout
    assert "Module warpbody.kernels." in r.stdout and "load on device 'cpu'" in r.stdout
    assert log.CUDA_DRIVER_WARNING not in r.stderr  # device="cpu": irrelevant, whatever the level


def test_set_log_level_before_the_first_world_shows_warps_lines():
    r = run("import warpbody as wb; wb.set_log_level('info'); wb.World().step(1/60)")
    assert "initialized:" in r.stdout and "Module warpbody.kernels." in r.stdout


def test_our_own_warnings_still_show():
    r = run("import warpbody as wb; w = wb.World(); wb.render(w, wb.Camera(width=32, height=24))")
    assert r.stdout == ""
    assert "WarpbodyWarning" in r.stderr and "nothing in view" in r.stderr


def test_only_the_cuda_driver_line_is_dropped_around_warps_init():
    # a stand-in for wp.init that writes the driver warning and another line on fd 2, as the native
    # library does: the other line must come through
    code = (
        "import os, warp as wp, warpbody.log as log\n"
        "real = wp.init\n"
        "def init():\n"
        "    os.write(2, b'before\\n' + log.CUDA_DRIVER_WARNING.encode() + b'. GPU execution will not be available.\\n')\n"
        "    os.write(2, b'Warp Error: something real\\n')\n"
        "    real()\n"
        "wp.init = init\n"
        "log.init_warp('cpu')\n"
        "print('done')\n"
    )
    r = run(code)
    assert r.stderr == "before\nWarp Error: something real\n"
    assert r.stdout == "done\n"


@pytest.fixture
def restore_level():
    before = wp.config.log_level
    yield
    wp.config.log_level = before


def test_levels_and_the_environment_switch(restore_level):
    for name, value in (("info", wp.LOG_INFO), ("debug", wp.LOG_DEBUG), ("quiet", wp.LOG_WARNING)):
        wb.set_log_level(name)
        assert wp.config.log_level == value and wb.get_log_level() == name
    wb.set_log_level(wp.LOG_ERROR)
    assert wb.get_log_level() == wp.LOG_ERROR
    for bad in ("loud", -1, True, 2.5, None):
        with pytest.raises(wb.InvalidArgumentError):
            wb.set_log_level(bad)
    for raw, name in (("1", "info"), ("true", "info"), ("2", "debug"), ("0", "quiet"), ("", "quiet")):
        log.apply_environment({log.ENVIRONMENT_VARIABLE: raw})
        assert wb.get_log_level() == name
    wp.config.log_level = wp.LOG_INFO  # Warp's default, nobody asked: quiet
    log.apply_environment({})
    assert wb.get_log_level() == "quiet"
    wp.config.log_level = wp.LOG_ERROR  # set by the program before importing warpbody: kept
    log.apply_environment({})
    assert wp.config.log_level == wp.LOG_ERROR
    with pytest.warns(wb.WarpbodyWarning, match="WARPBODY_VERBOSE"):
        log.apply_environment({log.ENVIRONMENT_VARIABLE: "loud"})
    assert wb.get_log_level() == "quiet"
