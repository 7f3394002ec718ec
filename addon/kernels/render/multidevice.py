"""One frame's samples spread over several devices (every CUDA GPU of a host, or CPU threads standing in for
them), merged into the image one device would make.

The unit of work is a chunk of sample indices: (first, count). Every sample's random numbers depend only on
(seed, pixel, sample index) (sampling/patterns.py), so rendering chunks [0, a) on one device and [a, b) on
another and adding their films gives the same estimate as one device rendering [0, b): merging is a sum of
the per-pixel sums, weighted by nothing but the sample counts themselves. A render farm can hand whole
machines such chunks the same way (same seed, disjoint sample ranges) and merge with ``merge_films``.

Each pass splits its samples in proportion to each device's measured speed, so that all devices finish
together; progress, cancel and the time limit work unchanged (``render_progressive`` drives this renderer
like a single one).
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..film.film import FilmEstimates
from ..options import DEFAULT_OPTIONS, RenderOptions
from ..scene import Scene
from .renderer import Renderer


@dataclass(frozen=True)
class SampleChunk:
    first: int
    count: int


def split_samples(first: int, count: int, weights: Sequence[float]) -> list[SampleChunk]:
    """Contiguous chunks of [first, first + count) in proportion to ``weights`` (largest remainders)."""
    w = np.maximum(np.asarray(weights, np.float64), 0.0)
    if w.sum() <= 0:
        w = np.ones(len(w))
    exact = count * w / w.sum()
    sizes = np.floor(exact).astype(int)
    for i in np.argsort(-(exact - sizes))[: count - sizes.sum()]:
        sizes[i] += 1
    starts = first + np.concatenate([[0], np.cumsum(sizes)[:-1]])
    return [SampleChunk(int(s), int(n)) for s, n in zip(starts, sizes)]


class MergedFilm(FilmEstimates):
    """The films of several devices seen as one (same interface as :class:`film.Film` for reading)."""

    def __init__(self, films: list):
        self.films = films
        self.width, self.height = films[0].width, films[0].height
        self.transparent = films[0].transparent

    @property
    def samples(self) -> int:
        return sum(f.samples for f in self.films)

    def _sums(self):
        parts = [f._sums() for f in self.films]
        return tuple(sum(p[k] for p in parts) for k in range(3))

    def num_bad_samples(self) -> int:
        return sum(f.num_bad_samples() for f in self.films)

    def num_rays(self) -> int:
        return sum(f.num_rays() for f in self.films)


def merge_films(films: list) -> MergedFilm:
    """Films that rendered disjoint sample chunks of one frame, as one film."""
    return MergedFilm(films)


class MultiDeviceRenderer:
    """A Renderer per device; :meth:`add_samples` splits each pass between them by their measured speed.
    Sample indices are global (chunks), so with adaptive sampling a pixel may stop but not resume."""

    per_pixel_indices = False

    def __init__(self, scene: Scene, devices: Sequence[str], max_bounces: int = 8, seed: int = 0,
                 threads_per_device: int | None = None, pattern: str = "SOBOL_BURLEY",
                 options: RenderOptions = DEFAULT_OPTIONS, sample_offset: int = 0):
        self.renderers = [Renderer(scene, device=d, max_bounces=max_bounces, seed=seed,
                                   threads=threads_per_device, pattern=pattern, options=options) for d in devices]
        self.devices = list(devices)
        self.film = MergedFilm([r.film for r in self.renderers])
        self.scene = self.renderers[0].scene
        self.warnings = self.renderers[0].warnings
        self.region = self.renderers[0].region
        self.device = ", ".join(self.devices)
        self.seconds_per_sample = np.zeros(len(devices))
        """Measured per device, for the next split (0 until measured: an even split)."""
        self._pool = ThreadPoolExecutor(len(devices))
        self._next_sample = max(0, int(sample_offset))
        """The next sample index to hand out (a render farm's subset starts past 0)."""

    def add_samples(self, count: int, should_stop=None) -> bool:
        """``count`` samples split between the devices by their measured speeds; each device's chunk runs to
        its end (GPUs: a pass is short), so ``should_stop`` is not looked at, and True is returned."""
        if count <= 0:
            return True
        measured = self.seconds_per_sample > 0
        weights = np.where(measured, 1.0 / np.where(measured, self.seconds_per_sample, 1.0), 1.0)
        if measured.any() and not measured.all():
            weights[~measured] = weights[measured].mean()
        chunks = split_samples(self._next_sample, count, weights)

        def run(i: int) -> float:
            t = time.perf_counter()
            self.renderers[i].add_samples(chunks[i].count, first=chunks[i].first)
            return time.perf_counter() - t

        times = list(self._pool.map(run, range(len(self.renderers))))
        for i, (chunk, dt) in enumerate(zip(chunks, times)):
            if chunk.count > 0:
                rate = dt / chunk.count
                old = self.seconds_per_sample[i]
                self.seconds_per_sample[i] = rate if old == 0 else 0.5 * (old + rate)
        self._next_sample += count
        return True

    def set_active(self, mask: np.ndarray) -> None:
        """Only the pixels where ``mask`` (H, W) is true take further samples, on every device."""
        for r in self.renderers:
            r.set_active(mask)

    @property
    def active_mask(self) -> np.ndarray:
        return self.renderers[0].active_mask

    def device_bytes(self) -> int:
        """Bytes held on all devices together (each one's scene and film)."""
        return sum(r.device_bytes() for r in self.renderers)

    def close(self) -> None:
        for r in self.renderers:
            r.close()
        self._pool.shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
