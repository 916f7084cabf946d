"""Every kernel module also compiles for CUDA (sm_90 PTX through NVRTC), even on a machine
without a GPU: the same kernels must run unchanged there."""

import importlib
import os
import pkgutil

import pytest
import warp as wp

importlib.import_module("warpbody")  # maps the kernels/ folder as warpbody.kernels


def _kernel_modules():
    """Every module under kernels/ (packages walked) that defines a kernel: the stages, and in the
    narrowphase package its dispatch module (the others hold the functions it calls)."""
    root = importlib.import_module("warpbody.kernels")
    out = []
    prefix = root.__name__ + "."
    for m in pkgutil.walk_packages(root.__path__, prefix=prefix):
        mod = importlib.import_module(m.name)
        if any(isinstance(v, wp.Kernel) and v.func.__module__ == mod.__name__ for v in (getattr(mod, n) for n in dir(mod))):
            out.append(m.name[len(prefix):])
    return sorted(out)


MODULES = _kernel_modules()


def _ptx_dir(tmp_path):
    """Beside Warp's kernel cache: the PTX files are named by the module's content hash, so a module
    that compiled once is not compiled again until it changes (as the CPU kernel cache; NVRTC took
    ~2.5 min of the suite for every module on every run)."""
    wp.init()
    cache = getattr(wp.config, "kernel_cache_dir", None)
    return os.path.join(cache, "warpbody_cuda_ptx") if cache else str(tmp_path)


@pytest.mark.parametrize("name", MODULES)
def test_kernel_module_compiles_for_cuda(name, tmp_path):
    module = importlib.import_module("warpbody.kernels." + name)
    try:
        paths = wp.compile_aot_module(module, device=None, arch=90, module_dir=_ptx_dir(tmp_path), use_ptx=True)
    except RuntimeError as e:  # a Warp build without NVRTC
        if "NVRTC" in str(e) or "nvrtc" in str(e):
            pytest.skip(str(e))
        raise
    assert paths and all(p.stat().st_size > 0 for p in paths)
