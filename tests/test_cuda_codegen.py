"""Every kernel module also compiles for CUDA (sm_90 PTX through NVRTC), even on a machine
without a GPU: the same kernels must run unchanged there."""

import importlib
import pkgutil

import pytest
import warp as wp

importlib.import_module("warpbody")  # maps the kernels/ folder as warpbody.kernels

# every stage module of kernels/ (common.py holds only the helpers the stages share)
MODULES = sorted(m.name for m in pkgutil.iter_modules(importlib.import_module("warpbody.kernels").__path__)
                 if m.name != "common")


@pytest.mark.parametrize("name", MODULES)
def test_kernel_module_compiles_for_cuda(name, tmp_path):
    module = importlib.import_module("warpbody.kernels." + name)
    try:
        paths = wp.compile_aot_module(module, device=None, arch=90, module_dir=str(tmp_path), use_ptx=True)
    except RuntimeError as e:  # a Warp build without NVRTC
        if "NVRTC" in str(e) or "nvrtc" in str(e):
            pytest.skip(str(e))
        raise
    assert paths and all(p.stat().st_size > 0 for p in paths)
