"""A renderer for one scene on one device: sanitize, upload, and add samples to the film on demand.

On CUDA a pass is one launch over all pixels. On the CPU, Warp runs a launch on one thread but releases the
GIL, so the image is cut into row slices that a thread pool launches concurrently (more slices than threads,
so that a slow part of the image does not leave a core idle).
"""

from __future__ import annotations

import gc
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

from .device import cpu_threads, init_warp
from .qmc import sobol_table_array
from .film import Film
from .features import Features, features_of
from .integrator import FilmArrays, trace_kernel
from .scene import Scene
from .upload import upload_scene
from .validate import sanitize_scene

SLICES_PER_THREAD = 4


def load_kernels(device: str, features: Features | None = None) -> None:
    """Compile the integrator for ``device`` and ``features``, or load it from Warp's kernel cache (seconds the
    first time, milliseconds after), before any thread launches it, so that none waits on another."""
    init_warp()
    wp.load_module(trace_kernel(features or Features()).module, device=device)


class Renderer:
    """Renders ``scene`` progressively: each :meth:`add_samples` call adds samples to every pixel."""

    def __init__(self, scene: Scene, device: str = "cpu", max_bounces: int = 8, seed: int = 0,
                 threads: int | None = None, pattern: str = "SOBOL_BURLEY"):
        init_warp()
        self.scene, self.warnings = sanitize_scene(scene)
        self.device = device
        self.max_bounces = max(0, int(max_bounces))
        self.seed = int(seed)
        self.gpu = wp.get_device(device).is_cuda
        self.features = features_of(self.scene, pattern)
        self.kernel = trace_kernel(self.features)
        self.dscene = upload_scene(self.scene, device)
        self.region = self.scene.film.region(self.scene.width, self.scene.height)
        self.film = Film(self.region[2], self.region[3], device, transparent=self.scene.film.transparent)
        # Nothing emits and the world is black: every path carries zero, so the image is black at once (a
        # transparent film still needs its camera rays for the alpha).
        self.nothing_emits = (not np.any(self.scene.material_emission > 0) and len(self.scene.lights) == 0
                              and not np.any(self.scene.world_radiance > 0) and not self.scene.film.transparent)
        self._film_arrays = FilmArrays()
        self._film_arrays.sum = self.film.sum
        self._film_arrays.sum_sq = self.film.sum_sq
        self._film_arrays.bad_samples = self.film.bad_samples
        self._film_arrays.rays = self.film.rays
        n_pixels = self.region[2] * self.region[3]
        self.threads = 1 if self.gpu else max(1, threads or cpu_threads())
        n_slices = 1 if self.threads == 1 else min(n_pixels, self.threads * SLICES_PER_THREAD)
        bounds = np.linspace(0, n_pixels, n_slices + 1).astype(int)
        self._slices = [(int(a), int(b - a)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
        self._pool = ThreadPoolExecutor(self.threads) if len(self._slices) > 1 else None
        self._sobol = sobol_table_array(device)
        load_kernels(device, self.features)

    def _launch(self, pixel_offset: int, count: int, first_sample: int, num_samples: int) -> None:
        d = self.dscene
        wp.launch(
            self.kernel,
            dim=count,
            inputs=[d.geometry, d.instances, d.materials, d.light_set, d.world, d.camera, d.width, d.height,
                    wp.vec4i(*self.region), pixel_offset, first_sample, num_samples, self.seed, self.max_bounces, self._film_arrays, self._sobol],
            device=self.device,
        )

    def add_samples(self, count: int, first: int | None = None) -> None:
        """Take ``count`` more samples in every pixel (blocks until they are on the film): by default the next
        sample indices of this film; ``first`` chooses them (a chunk of a frame split between devices)."""
        if count <= 0:
            return
        if self.nothing_emits:
            self.film.samples += count
            return
        first = self.film.samples if first is None else first
        if self._pool is None:
            for offset, n in self._slices:
                self._launch(offset, n, first, count)
        else:
            list(self._pool.map(lambda s: self._launch(s[0], s[1], first, count), self._slices))
        wp.synchronize_device(self.device)
        self.film.samples += count

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def is_out_of_memory(error: BaseException) -> bool:
    text = str(error).lower()
    return "failed to allocate" in text or "out of memory" in text


def create_renderer(scene: Scene, device: str, max_bounces: int = 8, seed: int = 0,
                    pattern: str = "SOBOL_BURLEY") -> tuple[Renderer, str | None]:
    """A Renderer on ``device``; if a GPU runs out of memory for this scene, one on the CPU instead, with a
    warning that says so (a render should not fail because the GPU is too small for it)."""
    try:
        return Renderer(scene, device=device, max_bounces=max_bounces, seed=seed, pattern=pattern), None
    except RuntimeError as e:
        if not (wp.get_device(device).is_cuda and is_out_of_memory(e)):
            raise
        name = wp.get_device(device).name
    gc.collect()  # give back what the failed upload allocated before the CPU copy is made
    renderer = Renderer(scene, device="cpu", max_bounces=max_bounces, seed=seed, pattern=pattern)
    return renderer, (f"the GPU ({name}) ran out of memory for this scene: rendering on the CPU instead "
                      "(set Device to CPU to skip the GPU)")
