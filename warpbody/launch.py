"""Launch sizes for kernels that walk a buffer at capacity but only up to a count on the device.

Such kernels loop ``for i in range(wp.tid(), count[0], stride)`` over a launch of ``stride``
threads: on CUDA the whole capacity (one thread per item), on the CPU a few (Warp runs CPU threads
one after another, and a thread with nothing to do still costs ~20 ns, so a capacity-wide launch
over a mostly empty buffer would cost more than the work).
"""

CPU_THREADS = 64


def grid_threads(device, capacity):
    return max(1, int(capacity)) if not device.is_cpu else max(1, min(int(capacity), CPU_THREADS))
