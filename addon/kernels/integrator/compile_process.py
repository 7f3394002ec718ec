"""The native integrator compiled in a process of its own, while a render runs the portable build
(kernels/portable.py).

Warp's code generation is Python that holds the GIL for seconds: compiled in a thread of the render's process,
it slowed everything the render does in Python meanwhile (its first pixel, its answer to Esc, the image it
writes back; docs/decisions.md). A process of its own shares only the cores, and at the lowest priority not even
those while the render keeps them busy: the portable build renders about as fast (options.RenderOptions
.cpu_inline_threshold), so the compile is for the next render, in the machine's idle time. It compiles into
the same kernel cache, from which the render then loads the module in milliseconds; it outlives a render
process that ends first (a command-line render of one frame), so that the next render finds it compiled.

The child imports this package's ``kernels`` folder by its path, under a name of its own: the integrator's
module is named by its code, not by the package (the add-on may be ``addon``, ``warptrace`` or
``bl_ext.user_default.warptrace``, whose parent exists only inside Blender).
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import Future

import warp as wp

from ..options import DEFAULT_OPTIONS, RenderOptions, RouletteOptions, is_cuda
from ..portable import is_compiled, module_folder
from .features import Features
from .path import device_kernel, load_kernels

KERNELS_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHILD_PACKAGE = "warptrace_compile_kernels"

CHILD = f"""
import importlib.util, json, os, sys
if hasattr(os, "nice"):
    os.nice(19)  # the lowest priority: the render's threads come first
spec = importlib.util.spec_from_file_location({CHILD_PACKAGE!r}, os.path.join({KERNELS_DIR!r}, "__init__.py"),
                                              submodule_search_locations=[{KERNELS_DIR!r}])
package = importlib.util.module_from_spec(spec)
sys.modules[{CHILD_PACKAGE!r}] = package
spec.loader.exec_module(package)
from {CHILD_PACKAGE}.integrator.compile_process import compile_native
compile_native(json.loads(sys.argv[1]))
"""

STALE_SECONDS = 600.0
"""A compile marker older than this is taken as left by a process that died, and another compile starts."""
WAIT_POLL_SECONDS = 0.5
"""How often a render whose kernel another process compiles looks whether it is in the cache yet."""


def python_executable() -> str | None:
    """This process's Python interpreter, where it is one (inside Blender ``sys.executable`` is the Python
    Blender runs, as a separate program), else None."""
    exe = sys.executable or ""
    return exe if os.path.basename(exe).lower().startswith("python") and os.path.exists(exe) else None


def compile_native(spec: dict) -> None:
    """In the child: the native integrator for ``spec`` (features and the options of :func:`cpu_kernel_spec`)
    compiled into Warp's kernel cache (``WARP_CACHE_PATH`` from the parent), then its compile marker removed."""
    from ..runtime import init_warp

    try:
        init_warp(portable_root="")
        options = dataclasses.replace(DEFAULT_OPTIONS, roulette=RouletteOptions(**spec["roulette"]),
                                      cpu_inline_threshold=spec["cpu_inline_threshold"])
        wp.load_module(device_kernel(Features(**spec["features"]), "cpu", options).module, device="cpu")
    finally:
        remove_marker(spec["marker"])


def remove_marker(marker: str) -> None:
    """The compile marker gone (the compile ended, or never started)."""
    try:
        os.remove(marker)
    except OSError:
        pass


def marker_age(marker: str) -> float:
    """Seconds since ``marker`` was made; infinite where there is none (the compile ended)."""
    try:
        return time.time() - os.path.getmtime(marker)
    except OSError:
        return float("inf")


def claim(marker: str) -> bool:
    """Whether this process may compile: it created ``marker``, or replaced a stale one. Two renders in two
    processes (frames of a farm, a command-line render after another) compile a kernel once between them."""
    for _ in range(2):
        try:
            os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            return True
        except FileExistsError:
            if marker_age(marker) < STALE_SECONDS:
                return False
            try:
                os.remove(marker)
            except OSError:
                return False
        except OSError:
            return False
    return False


def cpu_kernel_spec(features: Features, options: RenderOptions) -> dict:
    """What the child needs to build the same native CPU integrator as ``device_kernel(features, "cpu",
    options)``: the features and the options that change the CPU build (roulette's rule, the inlining)."""
    return {"features": dataclasses.asdict(features), "roulette": dataclasses.asdict(options.roulette),
            "cpu_inline_threshold": int(options.cpu_inline_threshold)}


def compile_in_child(features: Features, options: RenderOptions, module) -> bool:
    """Compile the native CPU integrator for ``features`` and ``options`` (Warp ``module``) in a child process,
    into this process's kernel cache, and wait for it; where another process compiles it already, wait for that
    one instead. Whether it is compiled (False too where no Python can be started)."""
    exe = python_executable()
    if exe is None or not wp.config.kernel_cache_dir:
        return False
    marker = os.path.join(wp.config.kernel_cache_dir, module_folder(module) + ".compiling")
    if not claim(marker):
        while not is_compiled(module) and marker_age(marker) < STALE_SECONDS:
            time.sleep(WAIT_POLL_SECONDS)
        return is_compiled(module)
    spec = dict(cpu_kernel_spec(features, options), marker=marker)
    # Warp puts its version below WARP_CACHE_PATH: the parent's cache is that folder of its parent.
    env = dict(os.environ, WARP_CACHE_PATH=os.path.dirname(wp.config.kernel_cache_dir),
               PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    flags = subprocess.CREATE_NO_WINDOW | subprocess.IDLE_PRIORITY_CLASS if os.name == "nt" else 0
    try:
        # No pipes: a child writing to the pipe of a parent that ended would be stopped by it.
        run = subprocess.run([exe, "-c", CHILD, json.dumps(spec)], env=env, stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, creationflags=flags)
    except (OSError, subprocess.SubprocessError):
        remove_marker(marker)
        return False
    return run.returncode == 0


_background: dict[str, Future] = {}
_background_lock = threading.Lock()


def load_kernels_in_background(device: str, features: Features, options: RenderOptions = DEFAULT_OPTIONS) -> Future:
    """:func:`load_kernels` in the background: a future that is done (its result None, or the compile's
    exception) once the kernel is loaded. On the CPU the compile runs in a child process
    (:func:`compile_in_child`), which a daemon thread waits for, then loads its module from the cache. One per
    kernel, however many renders ask; a process that ends does not wait for it (Warp moves a compiled module
    into its cache whole, so a compile cut short leaves nothing behind)."""
    module = device_kernel(features, device, options).module
    with _background_lock:
        future = _background.get(module.name)
        if future is not None and not (future.done() and future.exception() is not None):
            return future
        future = Future()
        _background[module.name] = future

    def load():
        try:
            # On the CPU, compiled in a process of its own, then loaded from the cache; where no process can
            # do it, compiled here.
            if not is_cuda(device):
                compile_in_child(features, options, module)
            load_kernels(device, features, options, portable=False)
            future.set_result(None)
        except BaseException as e:  # handed to whoever waits on the future
            future.set_exception(e)

    threading.Thread(target=load, name="warptrace-native-compile", daemon=True).start()
    return future
