"""Launch sizes for kernels that walk a buffer up to a count kept on the device.

Such kernels take the launch size as ``stride`` and give each thread a contiguous block of the
items (``kernels/common.py``: ``block_begin``/``block_end``): on CUDA the launch covers the whole
capacity, so each thread gets one item; on the CPU it is a few threads (Warp runs CPU threads one
after another, a thread with nothing to do still costs ~20 ns, and a block is walked in memory
order), so a capacity-wide launch over a mostly empty buffer costs no more than the work.
"""

CPU_THREADS = 1


def grid_threads(device, capacity):
    return max(1, int(capacity)) if not device.is_cpu else max(1, min(int(capacity), CPU_THREADS))
