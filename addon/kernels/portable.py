"""Portable CPU kernels, compiled when the package is built and shipped in it, so that a first render waits for
no compile.

Warp compiles a CPU module for the machine at hand (``-march=native``) on its first use: the fastest code, but
the first render of each kind of scene waits seconds for it (a precompiled header once per process, then the
integrator: docs/decisions.md, "Cold start"). Warp's other CPU target, the generic one (compiler flags ``""``:
x86-64 with SSE2 only, or plain arm64), runs on every CPU of its architecture and operating system, so its
objects can be compiled once, by ``tools/build_portable_kernels.py``, and shipped in ``kernels/portable/<key>/``
(``key``: Warp's ``get_cpu_kernel_cache_key`` of the generic target: Warp's version, the OS, the architecture
and its LLVM), one folder per module as in Warp's kernel cache.

- The set-up kernels (our SAH builder, BVH layout, triangle boxes, scene validation) are always portable
  (:func:`portable_kernel`): they run briefly, once per render.
- The integrator has both builds (``integrator.path.trace_kernel(..., portable=...)``), each with LLVM's
  inlining threshold raised (:func:`integrator_flags`), which makes the portable one about as fast as the native
  one. A render whose native integrator is not compiled yet starts with the portable one where it is shipped,
  while the native one compiles in a process of its own at the lowest priority (integrator/compile_process.py),
  and switches to it between passes once it is ready (render/renderer.py); the next render starts native.

:func:`seed_kernel_cache` copies the shipped folders into Warp's kernel cache when Warp starts (what is there
already is left alone), so Warp finds them as if it had compiled them itself.
"""

from __future__ import annotations

import os
import shutil

import warp as wp

PORTABLE_FLAGS = ""
"""Warp's CPU compiler flags for the generic target of the architecture (``warp.config.cpu_compiler_flags``)."""

SHIPPED_ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "portable")
"""Where the package keeps its portable kernels (built by tools/build_portable_kernels.py; not in git)."""


SETUP_KERNELS: list = []
"""Every :func:`portable_kernel` defined (what the package ships besides the integrators)."""


NATIVE_FLAGS = "-march=native"
"""The CPU compiler flag for this machine's own instruction set (Warp's default flags add inlining and SLP
settings of their own, which :func:`integrator_flags` replaces for the integrator)."""


def integrator_flags(portable: bool, inline_threshold: int) -> str:
    """The CPU compiler flags of an integrator build: the generic target's (``portable``) or this machine's, with
    LLVM's inlining threshold ``inline_threshold`` (options.RenderOptions.cpu_inline_threshold; 0: LLVM's own)."""
    flags = PORTABLE_FLAGS if portable else NATIVE_FLAGS
    if inline_threshold > 0:
        flags = f"{flags} -mllvm -inline-threshold={int(inline_threshold)}".strip()
    return flags


def set_cpu_flags(module, flags: str) -> None:
    """Compile ``module`` (a ``warp.Module``) for the CPU with ``flags`` (:func:`integrator_flags`)."""
    wp.set_module_options({"cpu_compiler_flags": flags}, module)


def portable_kernel(function):
    """A Warp kernel (no backward pass) compiled for the generic CPU target, in a module of its own: Warp names
    such a module by the kernel and its code, so the shipped folder is found whatever package name the add-on
    is installed under (a Python module's kernels would be named after it: ``addon.``, ``warptrace.``,
    ``bl_ext.user_default.warptrace.``...)."""
    kernel = wp.kernel(function, enable_backward=False, module="unique",
                       module_options={"cpu_compiler_flags": PORTABLE_FLAGS})
    SETUP_KERNELS.append(kernel)
    return kernel


def shipped_dir(root: str = SHIPPED_ROOT) -> str:
    """The folder of ``root`` that holds the portable kernels this Warp, OS and architecture can load."""
    return os.path.join(root, wp.get_cpu_kernel_cache_key(cpu_compiler_flags=PORTABLE_FLAGS))


def seed_kernel_cache(root: str = SHIPPED_ROOT) -> int:
    """Copy the shipped portable modules that Warp's kernel cache lacks into it (Warp must be initialized):
    how many were copied. Nothing where the package ships none."""
    source = shipped_dir(root)
    if not os.path.isdir(source) or not wp.config.kernel_cache_dir:
        return 0
    copied = 0
    for name in os.listdir(source):
        target = os.path.join(wp.config.kernel_cache_dir, name)
        if os.path.isdir(os.path.join(source, name)) and not os.path.exists(target):
            # Copied beside the target and renamed into place, so that a process that stops halfway leaves no
            # half module for Warp to load.
            staging = f"{target}.seeding{os.getpid()}"
            shutil.copytree(os.path.join(source, name), staging, dirs_exist_ok=True)
            try:
                os.rename(staging, target)
                copied += 1
            except OSError:  # another process seeded it meanwhile
                shutil.rmtree(staging, ignore_errors=True)
    return copied


def cpu_block_dim() -> int:
    """The block size Warp gives a CPU launch that names none (ours): part of a module's identifier in the
    cache (Warp 1.19's ``_resolve_launch_block_dim``, which Warp does not export)."""
    return wp._src.context._resolve_launch_block_dim(wp.get_device("cpu"), None)


def module_folder(module) -> str:
    """The folder of Warp ``module``'s CPU build in a kernel cache (and in the shipped folder)."""
    return module.get_module_identifier(block_dim=cpu_block_dim())


def is_compiled(module) -> bool:
    """Whether Warp ``module`` is loaded on the CPU, or its CPU binary is in Warp's kernel cache (so that loading
    it compiles nothing)."""
    if any(context is None for context, _ in module.execs):  # Warp keys its CPU executables by context None
        return True
    binary = module._get_compile_output_name(wp.get_device("cpu"), block_dim=cpu_block_dim())
    return os.path.exists(os.path.join(wp.config.kernel_cache_dir, module_folder(module), binary))


def ship_module(module, root: str = SHIPPED_ROOT) -> str:
    """Compile Warp ``module`` for the CPU (with the module's own flags: portable where :func:`set_cpu_flags`
    made it so) as a render would load it, and copy it from Warp's kernel cache into the shipped folder of
    ``root``, without its generated source (only the object and the metadata are loaded): the module's folder
    there."""
    wp.load_module(module, device="cpu")
    folder = os.path.join(shipped_dir(root), module_folder(module))
    shutil.copytree(os.path.join(wp.config.kernel_cache_dir, module_folder(module)), folder, dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns("*.cpp"))
    return folder
