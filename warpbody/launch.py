"""Launch sizes for kernels that walk a buffer up to a count kept on the device.

Such kernels take the launch size as ``stride`` and give each thread a contiguous block of the
items (``kernels/common.py``: ``block_begin``/``block_end``): on CUDA the launch covers the whole
capacity, so each thread gets one item; on the CPU it is one thread that walks the items in memory
order (Warp runs CPU threads one after another, so more threads add no parallelism, and a thread
with nothing to do still costs ~20 ns). A capacity-wide launch over a mostly empty buffer then costs
no more than the work: 64 threads were measured 2–7 % slower on the awake scenes and the wake-one
step than one.
"""

CPU_THREADS = 1


def grid_threads(device, capacity):
    return max(1, int(capacity)) if not device.is_cpu else max(1, min(int(capacity), CPU_THREADS))


def last_value(scan):
    """The last entry of a 1-D device array (an inclusive scan's total) read back to the host; 0 when empty."""
    n = scan.shape[0]
    return int(scan[n - 1: n].numpy()[0]) if n else 0
