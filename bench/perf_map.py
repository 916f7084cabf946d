"""Name Warp's CPU kernels for ``perf``: write /tmp/perf-<pid>.map for the kernel modules this
process has loaded, so that ``perf report`` shows ``module:kernel_cpu_forward`` (and the wp.func
symbols the compiler kept) instead of bare [JIT] addresses.

    import perf_map                       # from bench/, in the process being profiled
    ...build and warm up the world (every module compiled and loaded)...
    perf_map.write_perf_map()             # then attach: perf record -F 4000 -p <pid> -- sleep 6
    perf report -i perf.data --no-children --sort sym

Each loaded module's object file in the kernel cache is read with ``nm``; one of its symbols is
looked up in the JIT (``wp_lookup``) to find where its text section was placed, and every function
symbol is written at that base. Linux only (``nm`` from binutils).
"""

import gc
import os
import subprocess


def write_perf_map(path=None):
    """Write the map (default /tmp/perf-<this pid>.map); returns how many symbols it holds."""
    import warp._src.context as c

    lines = []
    for ex in [o for o in gc.get_objects() if isinstance(o, c.ModuleExec)]:
        if ex.device is None or not ex.device.is_cpu or not ex.handle:
            continue
        obj = getattr(ex, "binary_path", None)
        if not obj or not os.path.exists(obj):
            continue
        out = subprocess.run(["nm", "-S", "--defined-only", obj], capture_output=True, text=True).stdout
        syms = []
        for ln in out.splitlines():
            parts = ln.split()
            if len(parts) == 4 and parts[2] in "Tt":
                syms.append((int(parts[0], 16), int(parts[1], 16), parts[3]))
        base = None
        for off, _, name in syms:
            addr = c.runtime.llvm.wp_lookup(ex.handle.encode(), name.encode())
            if addr:
                base = addr - off
                break
        if base is None:
            continue
        module = os.path.basename(os.path.dirname(obj))
        lines += [f"{base + off:x} {size:x} {module}:{name}" for off, size, name in syms]
    path = path or f"/tmp/perf-{os.getpid()}.map"
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return len(lines)
