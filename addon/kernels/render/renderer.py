"""A renderer for one scene on one device: sanitize, upload, and add samples to the film on demand.

On CUDA a pass is one launch over all pixels. On the CPU, Warp runs a launch on one thread but releases the
GIL, so the image is cut into row slices that a thread pool launches concurrently (more slices than threads,
so that a slow part of the image does not leave a core idle).
"""

from __future__ import annotations

import dataclasses
import gc
import threading
from concurrent.futures import ThreadPoolExecutor, wait

import numpy as np
import warp as wp

from ..film.camera import camera_params
from ..film.film import Film
from ..geometry.persistent import GeometryCache
from ..integrator.features import features_of
from ..integrator.compile_process import load_kernels_in_background
from ..integrator.path import device_kernel, load_kernels
from ..options import DEFAULT_OPTIONS, RenderOptions
from ..runtime import cpu_threads, device_bytes, init_warp
from ..sampling.sobol import sobol_table_array
from ..scene import Camera, Scene, sanitize_scene
from .device_scene import upload_scene

SLICES_PER_THREAD = 4
STOP_POLL_SECONDS = 0.05
"""How often a pass on the CPU looks for a stop while its slices run."""


class Renderer:
    """Renders ``scene`` progressively: each :meth:`add_samples` call adds samples to every active pixel."""

    per_pixel_indices = True
    """Each pixel's samples continue from its own count, so pixels may pause and resume (adaptive sampling's
    budget allocation); a MultiDeviceRenderer lacks it."""

    def __init__(self, scene: Scene, device: str = "cpu", max_bounces: int = 8, seed: int = 0,
                 threads: int | None = None, pattern: str = "SOBOL_BURLEY",
                 options: RenderOptions = DEFAULT_OPTIONS, geometry_cache: GeometryCache | None = None,
                 sample_offset: int = 0, data_passes: bool = False):
        init_warp()
        self.scene, self.warnings = sanitize_scene(scene)
        self.device = device
        self.max_bounces = max(0, int(max_bounces))
        self.seed = int(seed)
        self.pattern = pattern
        self.sample_offset = max(0, int(sample_offset))
        """Index of the first sample this renderer takes in each pixel (a render farm's subset of a frame)."""
        self.options = options
        self.gpu = wp.get_device(device).is_cuda
        self.features = features_of(self.scene, pattern, device, options, data_passes)
        self.cuda_launch = options.launch_for(device)
        """The launch the kernel is built for (on a CPU the default, whatever the options say)."""
        portable = load_kernels(device, self.features, options)
        self.kernel = device_kernel(self.features, device, options, portable)
        self._native_kernel = device_kernel(self.features, device, options)
        self.native_compile = None
        """While the render runs the portable integrator (integrator.path.starts_portable): the future of the
        native one's compile in the background, which :meth:`add_samples` switches to once it is done."""
        self._compile_native_after_pass = portable
        """The native compile (a process of its own, integrator/compile_process.py) starts once the first pass
        is on the film, which thus has every core."""
        self.dscene = upload_scene(self.scene, device, self.features, options, cache=geometry_cache)
        self.reused_geometry = self.dscene.reused_geometry
        """Whether the meshes and their BVHs came from ``geometry_cache`` (Persistent Data)."""
        self.region = self.scene.film.region(self.scene.width, self.scene.height)
        self.film = Film(self.region[2], self.region[3], device,
                         transparent=self.scene.film.transparent or self.features.holdout,
                         data_passes=data_passes)
        """The image; with ``data_passes``, also the first hits' data passes (film/data_passes.py)."""
        # Nothing emits and the world is black: every path carries zero, so the image is black at once (a
        # transparent film still needs its camera rays for the alpha).
        sc = self.scene
        self.nothing_emits = (not np.any(sc.material_emission > 0) and len(sc.lights) == 0
                              and not np.any(np.diff(sc.textures.material_emission_terms, axis=1))
                              and not np.any(sc.world_radiance > 0) and not np.any(sc.environment.pixels[..., :3] > 0)
                              and not sc.film.transparent)
        self.threads = 1 if self.gpu else max(1, threads or cpu_threads())
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        self.active_mask = np.ones((self.region[3], self.region[2]), bool)
        """(H, W) the pixels that take further samples (adaptive sampling clears converged ones)."""
        self.set_active(self.active_mask)
        self._sobol = sobol_table_array(device)
        self._zero_base = None  # made on the first chunk with explicit sample indices (multi-device)

    @property
    def kernel_build(self) -> str:
        """Which build of the integrator the next pass runs: "native" (compiled on this machine) or "portable"
        (the package's, while the native one compiles)."""
        return "native" if self.kernel is self._native_kernel else "portable"

    def _switch_to_native(self) -> None:
        """The native integrator from the next pass on, once its compile in the background is done (a compile
        that failed leaves the render on the portable build, which renders the same image)."""
        if self.native_compile is not None and self.native_compile.done():
            if self.native_compile.exception() is None:
                self.kernel = self._native_kernel
            self.native_compile = None

    def set_active(self, mask: np.ndarray) -> None:
        """Only the pixels where ``mask`` (H, W, row 0 at the bottom) is true take further samples."""
        self.active_mask = np.asarray(mask, bool).reshape(self.region[3], self.region[2]).copy()
        active = np.flatnonzero(self.active_mask.reshape(-1)).astype(np.int32)
        self.num_active = len(active)
        self._active = wp.array(active if len(active) else np.zeros(1, np.int32), dtype=wp.int32,
                                device=self.device)
        # On the CPU, more slices than threads, so that a slow part of the image does not leave a core idle, and
        # none larger than the options' bound, so that a stop does not wait for a whole pass of a large image.
        n_slices = 1 if self.gpu else min(max(self.num_active, 1), max(
            self.threads * SLICES_PER_THREAD if self.threads > 1 else 1,
            -(-self.num_active // max(self.options.cpu_slice_pixels, 1))))
        bounds = np.linspace(0, self.num_active, n_slices + 1).astype(int)
        self._slices = [(int(a), int(b - a)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]

    def set_view(self, camera: Camera, width: int, height: int) -> bool:
        """Look through ``camera`` (translation relative to the scene's ``origin``) at a ``width`` x ``height``
        frame, all of it (no render region), keeping everything uploaded: meshes and their BVHs, lights,
        materials, world. The film starts again, empty. False, and nothing changed, where ``camera`` needs
        another kernel than this renderer's (the other projection, or depth of field where there was none or
        the reverse): a new Renderer is needed for it. The viewport's camera moves and its frame resizes so."""
        full_frame = dataclasses.replace(self.scene.film, region_x=0, region_y=0, region_width=0, region_height=0)
        scene = dataclasses.replace(self.scene, camera=camera, width=max(1, int(width)), height=max(1, int(height)),
                                    film=full_frame)
        kind = features_of(scene, self.pattern, self.device, self.options)
        if (kind.ortho, kind.dof) != (self.features.ortho, self.features.dof):
            return False
        self.scene = scene
        self.dscene.camera = camera_params(camera, scene.film, self.device)
        self.dscene.width, self.dscene.height = scene.width, scene.height
        self.region = scene.film.region(scene.width, scene.height)
        self.film = Film(self.region[2], self.region[3], self.device,
                         transparent=scene.film.transparent or self.features.holdout,
                         data_passes=self.features.data_passes)
        self._zero_base = None
        self.set_active(np.ones((self.region[3], self.region[2]), bool))
        return True

    def _launch(self, pixel_offset: int, count: int, base: wp.array, first_sample: int, num_samples: int) -> None:
        d = self.dscene
        wp.launch(
            self.kernel,
            dim=count,
            inputs=[d.geometry, d.instances, d.materials, d.textures, d.light_set, d.world, d.environment, d.camera,
                    d.width, d.height,
                    wp.vec4i(*self.region), self._active, pixel_offset, base, first_sample, num_samples,
                    self.seed, self.max_bounces, self.film.arrays, self._sobol],
            device=self.device,
            block_dim=self.cuda_launch.threads if self.gpu else None,
        )

    def add_samples(self, count: int, first: int | None = None, should_stop=None) -> bool:
        """Take ``count`` more samples in every active pixel (blocks until they are on the film): by default
        each pixel's next sample indices (``sample_offset`` + its own count); ``first`` chooses them, the same
        for every pixel (a chunk of a frame split between devices, whose pixels all have the same count).

        On the CPU, ``should_stop()`` is looked at while the slices run: once it is true, the slices not yet
        started are left out, and False is returned (their pixels have fewer samples; every estimate divides by
        its own pixel's count, so the image stays right). True: every active pixel took the samples."""
        if count <= 0:
            return True
        self._switch_to_native()
        if first is None:
            base, first = self.film.counts, self.sample_offset
        else:
            if self._zero_base is None:
                self._zero_base = wp.zeros(self.region[2] * self.region[3], dtype=wp.int32, device=self.device)
            base = self._zero_base
        if self.nothing_emits or self.num_active == 0:
            self._count_without_tracing(count)
            return True
        complete = self._launch_slices(base, first, count, should_stop)
        wp.synchronize_device(self.device)
        if self._compile_native_after_pass:
            self._compile_native_after_pass = False
            self.native_compile = load_kernels_in_background(self.device, self.features, self.options)
        if complete:
            self.film.samples += count
        return complete

    def _launch_slices(self, base: wp.array, first: int, count: int, should_stop) -> bool:
        """Every slice launched (on the pool's threads where there are several), unless a stop comes first:
        whether all of them ran."""
        stop = threading.Event()

        def run(s) -> bool:
            if stop.is_set():
                return False
            self._launch(s[0], s[1], base, first, count)
            return True

        if self._pool is None or len(self._slices) == 1:
            for i, s in enumerate(self._slices):
                if i > 0 and should_stop is not None and should_stop():  # the caller looked before the first
                    stop.set()
                run(s)
            return not stop.is_set()
        futures = [self._pool.submit(run, s) for s in self._slices]
        pending = set(futures)
        while pending:
            # A stop is looked for only while slices are still running after a poll's wait.
            _, pending = wait(pending, timeout=STOP_POLL_SECONDS)
            if pending and should_stop is not None and not stop.is_set() and should_stop():
                stop.set()
        return all(f.result() for f in futures)

    def _count_without_tracing(self, count: int) -> None:
        """Samples that need no rays: nothing emits (every sample is black, the sums stay 0), or no pixel is
        still sampling. Active pixels still count them, so that estimates divide by the right number."""
        if self.nothing_emits and self.num_active:
            counts = self.film.counts.numpy()
            counts[self.active_mask.reshape(-1)] += count
            self.film.counts.assign(counts)
        self.film.samples += count

    def device_bytes(self) -> int:
        """Bytes this render holds on its device: the scene's arrays and BVHs, the film, the sample tables."""
        return device_bytes([self.dscene, vars(self.film), self._sobol, self._active])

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
                    pattern: str = "SOBOL_BURLEY", options: RenderOptions = DEFAULT_OPTIONS,
                    geometry_cache: GeometryCache | None = None, sample_offset: int = 0,
                    data_passes: bool = False) -> tuple[Renderer, str | None]:
    """A Renderer on ``device``; if a GPU runs out of memory for this scene, one on the CPU instead, with a
    warning that says so (a render should not fail because the GPU is too small for it)."""
    try:
        return Renderer(scene, device=device, max_bounces=max_bounces, seed=seed, pattern=pattern, options=options,
                        geometry_cache=geometry_cache, sample_offset=sample_offset, data_passes=data_passes), None
    except RuntimeError as e:
        if not (wp.get_device(device).is_cuda and is_out_of_memory(e)):
            raise
        name = wp.get_device(device).name
    if geometry_cache is not None:
        geometry_cache.clear()
    gc.collect()  # give back what the failed upload allocated before the CPU copy is made
    renderer = Renderer(scene, device="cpu", max_bounces=max_bounces, seed=seed, pattern=pattern, options=options,
                        geometry_cache=geometry_cache, sample_offset=sample_offset, data_passes=data_passes)
    return renderer, (f"the GPU ({name}) ran out of memory for this scene: rendering on the CPU instead "
                      "(set Device to CPU to skip the GPU)")
