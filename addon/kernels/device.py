"""Which Warp device renders: CUDA where there is a GPU, otherwise the CPU on all its cores."""

from __future__ import annotations

import os

import warp as wp

_initialized = False


def init_warp() -> None:
    """Initialize Warp once, quietly (Blender's console is no place for Warp's banner)."""
    global _initialized
    if not _initialized:
        wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)
        wp.init()
        _initialized = True


def cuda_devices() -> list[str]:
    init_warp()
    return [str(d) for d in wp.get_cuda_devices()]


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


def resolve_device(preference: str = "AUTO") -> tuple[str, str | None]:
    """Map the user's setting ('AUTO', 'CPU', 'CUDA' or a Warp device name) to a Warp device.

    Returns ``(device, warning)``; the warning is set when CUDA was asked for and none is there, in which case
    the CPU renders instead (a render should never fail for want of a GPU).
    """
    pref = (preference or "AUTO").upper()
    if pref == "CPU":
        return "cpu", None
    gpus = cuda_devices()
    if pref.startswith("CUDA:"):
        name = pref.lower()
        if name in gpus:
            return name, None
        pref = "CUDA"
    if gpus:
        return gpus[0], None
    if pref == "CUDA":
        return "cpu", "no CUDA device is available: rendering on the CPU"
    return "cpu", None


def describe_device(device: str) -> str:
    """A short name for the stats line: the GPU's name, or the CPU and its thread count."""
    init_warp()
    if device.startswith("cuda"):
        return f"CUDA {wp.get_device(device).name}"
    return f"CPU ({cpu_threads()} threads)"
