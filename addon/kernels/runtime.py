"""Warp set up once, the CPU's worker threads, and numpy arrays on a device: what every domain of the renderer
needs of its runtime."""

from __future__ import annotations

import os
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import numpy as np
import warp as wp

from .portable import SHIPPED_ROOT, seed_kernel_cache

_initialized = False


NO_CUDA_DRIVER = "Could not find or load the NVIDIA CUDA driver"
"""What Warp's native library writes to stderr on every start on a machine without a GPU driver, where
warptrace renders on the CPU as it should: dropped, every other line of the start kept."""


def init_warp(kernel_cache_dir: str | None = None, portable_root: str | None = None) -> None:
    """Initialize Warp once, quietly (Blender's console is no place for Warp's banner, nor for its notice that a
    CPU-only machine has no CUDA driver).

    ``kernel_cache_dir``: the folder for Warp's compiled kernels, which the host application chooses (inside
    Blender the engine passes Blender's user folder for warptrace); Warp adds its version below it. It takes
    effect on the first initialization only (Warp reads ``warp.config.kernel_cache_dir`` when it starts), and
    never over the user's own choice: ``WARP_CACHE_PATH`` in the environment, or a ``kernel_cache_dir`` already
    set in Warp's config. Without any of them Warp uses its default, the system's user cache folder.

    ``portable_root``: where the portable kernels that go into that cache are shipped (kernels/portable.py): by
    default ``WARPTRACE_PORTABLE_KERNELS`` from the environment where it is set (empty: none, so that a first
    render compiles, as Warp alone would), else the package's own folder."""
    global _initialized
    if not _initialized:
        if kernel_cache_dir and "WARP_CACHE_PATH" not in os.environ and wp.config.kernel_cache_dir is None:
            wp.config.kernel_cache_dir = kernel_cache_dir
        wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)
        without_line(NO_CUDA_DRIVER, wp.init)
        if portable_root is None:
            portable_root = os.environ.get("WARPTRACE_PORTABLE_KERNELS", SHIPPED_ROOT)
        if portable_root:
            seed_kernel_cache(portable_root)
        _initialized = True


def without_line(text: str, call) -> None:
    """Run ``call`` with the process's stderr (file descriptor 2, where native code writes) caught in a temporary
    file, then write what it caught back to stderr less the lines that contain ``text``."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all (a GUI on Windows): nothing to filter
        call()
        return
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            call()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
        caught.seek(0)
        kept = [line for line in caught.read().decode("utf-8", "replace").splitlines(keepends=True)
                if text not in line]
    if kept:
        sys.stderr.write("".join(kept))
        sys.stderr.flush()


def cpu_threads() -> int:
    """Worker threads for the CPU device: one per core this process may use.

    Warp runs a CPU launch on one thread but releases the GIL, so the renderer launches one slice of the image
    per thread (../shared/docs/warp.md). ``WARPTRACE_CPU_THREADS`` overrides the count.
    """
    env = os.environ.get("WARPTRACE_CPU_THREADS")
    if env:
        return max(1, int(env))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


PARALLEL_LAUNCH = 300_000
"""From this many items on, a set-up kernel on the CPU is launched in one slice per core (docs/decisions.md,
"Layout work on the CPU")."""


def launch_in_slices(launch_slice: Callable[[int, int], None], n: int, device) -> None:
    """``launch_slice(first, count)`` over items 0 .. n - 1: on a CPU device with at least
    :data:`PARALLEL_LAUNCH` items, one slice per core on threads of their own (Warp runs a CPU launch on one
    thread and releases the GIL), otherwise one launch of all of them."""
    threads = cpu_threads() if wp.get_device(device).is_cpu and n >= PARALLEL_LAUNCH else 1
    bounds = [n * i // threads for i in range(threads + 1)]
    if threads == 1:
        launch_slice(0, n)
        return
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(lambda i: launch_slice(bounds[i], bounds[i + 1] - bounds[i]), range(threads)))


def device_array(a: np.ndarray, dtype, device: str) -> wp.array:
    """``a`` as a Warp array on ``device``; an empty ``a`` becomes one element of zeros (Warp needs at least
    one per array). On the CPU it shares numpy's memory instead of copying it (the uploaded arrays are only
    read, and the Warp array keeps ``a`` alive)."""
    a = np.ascontiguousarray(a)
    if not len(a):
        a = np.zeros((1,) + a.shape[1:], a.dtype)
    return wp.array(a, dtype=dtype, device=device, copy=False)


def device_bytes(obj, seen: set | None = None) -> int:
    """Bytes of the Warp arrays ``obj`` holds: an array, or a Warp struct, dataclass, list, tuple or dict of
    them, searched through (each array counted once): what a render keeps on its device."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, wp.array):
        return int(obj.capacity or 0)
    if isinstance(obj, (list, tuple)):
        return sum(device_bytes(x, seen) for x in obj)
    if isinstance(obj, dict):
        return sum(device_bytes(x, seen) for x in obj.values())
    fields = getattr(getattr(obj, "_cls", None), "vars", None)  # a Warp struct instance
    if fields is not None:
        return sum(device_bytes(getattr(obj, name), seen) for name in fields)
    if hasattr(obj, "__dataclass_fields__"):
        return sum(device_bytes(getattr(obj, name), seen) for name in obj.__dataclass_fields__)
    return 0
