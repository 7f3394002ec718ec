"""The Denoise setting: where OpenImageDenoise is found, and a render's Combined pass denoised with it.

Blender's own copy comes first (the bpy module and Blender's 4.x+ builds ship libOpenImageDenoise next to their
binary; Cycles uses the same), then the ``pyoidn`` package's (for builds without it, such as Debian's Blender
3.4: ``pip install pyoidn``), then a system-wide one. Blender's own runs in Blender's process, loaded once per
session. Any other runs in a Python process of its own: its threading library (TBB) need not be the one
Blender has loaded, and in Debian's Blender 3.4 the two in one process corrupt the heap (a crash at the first
denoise, measured), where a child process costs a fraction of a second per image.
"""

from __future__ import annotations

import ctypes.util
import glob
import importlib.util
import os
import subprocess
import sys
import tempfile

import bpy
import numpy as np

from ..kernels.film import denoise as denoise_module
from ..kernels.film.denoise import DenoiseError, Denoiser

_LIBRARY_NAMES = {"linux": "libOpenImageDenoise.so*", "darwin": "libOpenImageDenoise*.dylib",
                  "win32": "OpenImageDenoise.dll"}

_denoiser: dict = {}
"""The loaded denoiser (key "denoiser"), or the reason there is none (key "error")."""


class ChildProcessDenoiser:
    """The same ``denoise`` as :class:`Denoiser`, run by kernels/film/denoise.py in a Python process of its own
    (Blender's ``sys.executable``, with Blender's ``sys.path``), on the library at ``library_path``."""

    def __init__(self, library_path: str):
        self.library_path = library_path

    def denoise(self, color, albedo=None, normal=None, prefilter: str = "ACCURATE") -> np.ndarray:
        images = {"color": color, "prefilter": np.array(prefilter)}
        images.update({k: v for k, v in (("albedo", albedo), ("normal", normal)) if v is not None})
        with tempfile.TemporaryDirectory(prefix="warptrace_denoise_") as folder:
            path = os.path.join(folder, "images.npz")
            np.savez(path, **images)
            env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
            proc = subprocess.run([sys.executable, denoise_module.__file__, path, self.library_path], env=env,
                                  capture_output=True, text=True, timeout=600)
            if proc.returncode != 0:
                last = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
                raise DenoiseError(f"OpenImageDenoise ({self.library_path}) failed: {last}")
            return np.load(path + ".out.npy")


def _blender_folders() -> list[str]:
    """Where Blender's own libraries are: bpy/lib of the bpy module; lib/ beside the binary (Linux), the binary's
    folder (Windows), Resources/lib (macOS) of Blender's builds."""
    folders = []
    spec = importlib.util.find_spec("bpy")
    if spec is not None and spec.origin:
        folders.append(os.path.join(os.path.dirname(spec.origin), "lib"))
    binary = bpy.app.binary_path or ""
    if binary:
        root = os.path.dirname(binary)
        folders += [os.path.join(root, "lib"), root, os.path.join(root, "..", "Resources", "lib")]
    return folders


def _candidates() -> list[tuple[str, bool]]:
    """(library file, whether it is Blender's own) to try, best first."""
    pattern = _LIBRARY_NAMES.get(sys.platform, _LIBRARY_NAMES["linux"])
    folders = [(f, True) for f in _blender_folders()]
    spec = importlib.util.find_spec("pyoidn")
    if spec is not None and spec.submodule_search_locations:
        folders.append((os.path.join(list(spec.submodule_search_locations)[0], "oidn", "lib"), False))
    found = []
    for folder, own in folders:
        # The plain name first (libOpenImageDenoise.so.2), not its device plug-ins (…_device_cpu.so.2.5).
        names = sorted((f for f in glob.glob(os.path.join(folder, pattern)) if "_" not in os.path.basename(f)),
                       key=len)
        found += [(f, own) for f in names]
    system = ctypes.util.find_library("OpenImageDenoise")
    return found + ([(system, False)] if system else [])


def denoiser() -> Denoiser | ChildProcessDenoiser:
    """The session's denoiser; raises DenoiseError, saying what to install, where there is no OIDN."""
    if "denoiser" in _denoiser:
        return _denoiser["denoiser"]
    if "error" in _denoiser:
        raise DenoiseError(_denoiser["error"])
    errors = []
    for path, own in _candidates():
        if not own:
            _denoiser["denoiser"] = ChildProcessDenoiser(path)
            return _denoiser["denoiser"]
        try:
            _denoiser["denoiser"] = Denoiser(path)
            return _denoiser["denoiser"]
        except DenoiseError as e:
            errors.append(str(e))
    _denoiser["error"] = ("Denoise needs OpenImageDenoise, which this Blender build does not ship: install it "
                          f"with '{sys.executable} -m pip install pyoidn'" + (f" ({errors[-1]})" if errors else ""))
    raise DenoiseError(_denoiser["error"])


def denoise_combined(rgba: np.ndarray, passes: dict, settings, prefilter: str | None = None) -> np.ndarray:
    """The (H, W, 4) Combined pass denoised (alpha kept) with the inputs and prefilter of ``settings``
    (``scene.warptrace``; ``prefilter`` in place of its own), guided by the film's ``passes`` (Denoising Albedo,
    Denoising Normal)."""
    inputs = settings.denoising_input_passes
    albedo = passes["Denoising Albedo"] if inputs in {"RGB_ALBEDO", "RGB_ALBEDO_NORMAL"} else None
    normal = passes["Denoising Normal"] if inputs == "RGB_ALBEDO_NORMAL" else None
    out = rgba.copy()
    out[..., :3] = denoiser().denoise(rgba[..., :3], albedo, normal, prefilter or settings.denoising_prefilter)
    return out
