"""Denoising a render with Intel Open Image Denoise (OIDN), through its C API (ctypes), from whichever copy of
the library the caller found: Blender's own (bpy and Blender 4.x+ builds ship libOpenImageDenoise), or the one
in the ``pyoidn`` package where the Blender build has none (engine/denoising.py finds it).

The filter is OIDN's "RT" (ray-traced images), in HDR mode, on the CPU device (the images are numpy arrays in
host memory). The auxiliary images follow Cycles' three input choices (RGB, RGB + albedo, RGB + albedo +
normal) and its three prefilter modes:

- NONE: the albedo and normal are taken as noise-free (OIDN's ``cleanAux``);
- FAST: they are used as they are, OIDN told they may be noisy;
- ACCURATE: they are denoised first by filters of their own, then used as noise-free (OIDN's recommended
  "prefiltering" for high quality, OIDN documentation, "Denoising with prefiltering").

The API calls used (oidnNewDevice, oidnNewFilter, oidnSetSharedFilterImage, oidnSetFilterBool, oidnCommitFilter,
oidnExecuteFilter, oidnGetDeviceError) are those of OIDN 2's C API reference.
"""

from __future__ import annotations

import ctypes

import numpy as np

DEVICE_TYPE_CPU = 1
FORMAT_FLOAT3 = 3
PREFILTERS = ("NONE", "FAST", "ACCURATE")


class DenoiseError(RuntimeError):
    """OIDN could not be loaded or reported an error."""


class Denoiser:
    """OIDN's RT filter from the library at ``library_path`` (one device, made once, reused per image)."""

    def __init__(self, library_path: str):
        try:
            self._lib = ctypes.CDLL(library_path)
        except OSError as e:
            raise DenoiseError(f"could not load OpenImageDenoise from {library_path}: {e}") from None
        lib = self._lib
        lib.oidnNewDevice.restype = ctypes.c_void_p
        lib.oidnNewDevice.argtypes = [ctypes.c_int]
        lib.oidnCommitDevice.argtypes = [ctypes.c_void_p]
        lib.oidnReleaseDevice.argtypes = [ctypes.c_void_p]
        lib.oidnGetDeviceError.restype = ctypes.c_int
        lib.oidnGetDeviceError.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_char_p)]
        lib.oidnNewFilter.restype = ctypes.c_void_p
        lib.oidnNewFilter.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        lib.oidnSetSharedFilterImage.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int,
                                                 ctypes.c_size_t, ctypes.c_size_t, ctypes.c_size_t, ctypes.c_size_t,
                                                 ctypes.c_size_t]
        lib.oidnSetFilterBool.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_bool]
        lib.oidnCommitFilter.argtypes = [ctypes.c_void_p]
        lib.oidnExecuteFilter.argtypes = [ctypes.c_void_p]
        lib.oidnReleaseFilter.argtypes = [ctypes.c_void_p]
        self._device = lib.oidnNewDevice(DEVICE_TYPE_CPU)
        if not self._device:
            raise DenoiseError("OpenImageDenoise could not create a CPU device")
        lib.oidnCommitDevice(self._device)
        self._check()

    def _check(self) -> None:
        message = ctypes.c_char_p()
        if self._lib.oidnGetDeviceError(self._device, ctypes.byref(message)):
            raise DenoiseError(f"OpenImageDenoise: {(message.value or b'error').decode(errors='replace')}")

    def _filter(self, images: dict[str, np.ndarray], output: np.ndarray, flags: dict[str, bool]) -> None:
        """One execution of the RT filter on float32 (H, W, 3) C-contiguous ``images`` into ``output``."""
        lib = self._lib
        height, width = output.shape[:2]
        f = lib.oidnNewFilter(self._device, b"RT")
        try:
            for name, image in {**images, "output": output}.items():
                lib.oidnSetSharedFilterImage(f, name.encode(), image.ctypes.data, FORMAT_FLOAT3, width, height,
                                             0, 12, 12 * width)
            for name, value in flags.items():
                lib.oidnSetFilterBool(f, name.encode(), value)
            lib.oidnCommitFilter(f)
            lib.oidnExecuteFilter(f)
            self._check()
        finally:
            lib.oidnReleaseFilter(f)

    def denoise(self, color: np.ndarray, albedo: np.ndarray | None = None, normal: np.ndarray | None = None,
                prefilter: str = "ACCURATE") -> np.ndarray:
        """(H, W, 3) float32 denoised ``color`` (linear, HDR), guided by ``albedo`` and ``normal`` where given
        (a normal only with an albedo, as OIDN requires)."""
        if prefilter not in PREFILTERS:
            raise ValueError(f"prefilter {prefilter!r}: expected one of {PREFILTERS}")
        if normal is not None and albedo is None:
            raise ValueError("OIDN takes a normal only together with an albedo")

        def image(a, lo=None, hi=None):
            a = np.asarray(a, np.float32)[..., :3]
            if lo is not None:
                a = np.clip(a, lo, hi)  # OIDN's ranges: albedo in [0, 1], normal in [-1, 1]
            return np.ascontiguousarray(np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0))

        inputs = {"color": image(color)}
        aux = {}
        if albedo is not None:
            aux["albedo"] = image(albedo, 0.0, 1.0)
        if normal is not None:
            aux["normal"] = image(normal, -1.0, 1.0)
        if prefilter == "ACCURATE":
            for name, a in aux.items():
                clean = np.empty_like(a)
                self._filter({name: a}, clean, {})
                aux[name] = clean
        out = np.empty_like(inputs["color"])
        self._filter({**inputs, **aux}, out, {"hdr": True, "cleanAux": bool(aux) and prefilter != "FAST"})
        return out

    def close(self) -> None:
        if self._device:
            self._lib.oidnReleaseDevice(self._device)
            self._device = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def denoise_file(path: str, library_path: str) -> None:
    """Denoise the images of the .npz ``path`` (color, and albedo, normal where present; prefilter) into
    ``path`` + ".out.npy": the body of a denoiser run in a process of its own (engine/denoising.py says when)."""
    with np.load(path) as data:
        images = {k: data[k] for k in data.files}
    prefilter = str(images.pop("prefilter"))
    with Denoiser(library_path) as d:
        out = d.denoise(images["color"], images.get("albedo"), images.get("normal"), prefilter)
    np.save(path + ".out.npy", out)


if __name__ == "__main__":  # python denoise.py IMAGES.npz LIBRARY (this file alone: it imports numpy only)
    import sys

    denoise_file(sys.argv[1], sys.argv[2])
