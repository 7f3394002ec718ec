"""The film: per-pixel sums of radiance, coverage (alpha) and radiance squared, in float64 on the device, and
each pixel's sample count; how the integrator adds a sample to them (:func:`read_pixel`, :func:`add_sample`,
:func:`write_pixel`), and how the host reads estimates back.

Each pixel is owned by one kernel thread per pass and its samples are added in sample order, so the sums are
bitwise the same however the samples were grouped into passes, and 65,536 samples and more accumulate without
float32 drift. The squares give each pixel's sample variance: the noise estimate that statistical tests and
adaptive sampling use. With adaptive sampling pixels stop at different counts, so every estimate divides by
its own pixel's count.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .data_passes import DataPassArrays, DataPasses


@wp.struct
class FilmArrays:
    """The film's device arrays, as the integrator writes them."""

    sum: wp.array(dtype=wp.vec4d)
    """Per pixel: sums of RGB radiance and of alpha (coverage) over its samples."""
    sum_sq: wp.array(dtype=wp.vec3d)
    bad_samples: wp.array(dtype=wp.int32)
    rays: wp.array(dtype=wp.int64)
    """Per pixel: rays traced (closest-hit and shadow), for rays/s."""
    counts: wp.array(dtype=wp.int32)
    """Per pixel: samples taken."""
    passes: DataPassArrays
    """The first hits' data passes (data_passes.py), where the render asked for them."""


@wp.struct
class PixelSums:
    """One pixel's sums while a thread adds its samples."""

    sum: wp.vec4d
    sum_sq: wp.vec3d


@wp.func
def finite_vec3(v: wp.vec3) -> bool:
    return wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])


@wp.func
def read_pixel(film: FilmArrays, pixel: int) -> PixelSums:
    sums = PixelSums()
    sums.sum = film.sum[pixel]
    sums.sum_sq = film.sum_sq[pixel]
    return sums


@wp.func
def add_sample(sums: PixelSums, radiance: wp.vec3, alpha: float, film: FilmArrays) -> PixelSums:
    """One sample's radiance and coverage added to a pixel's sums, in float64. A non-finite sample counts as
    black (the pixel stays finite) and is counted in ``film.bad_samples`` for the report."""
    if finite_vec3(radiance):
        r = wp.vec3d(wp.float64(radiance[0]), wp.float64(radiance[1]), wp.float64(radiance[2]))
        sums.sum = sums.sum + wp.vec4d(r[0], r[1], r[2], wp.float64(alpha))
        sums.sum_sq = sums.sum_sq + wp.cw_mul(r, r)
    else:
        wp.atomic_add(film.bad_samples, 0, 1)
        sums.sum = sums.sum + wp.vec4d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0), wp.float64(alpha))
    return sums


@wp.func
def write_pixel(film: FilmArrays, pixel: int, sums: PixelSums, rays: int, samples: int):
    """A pixel's sums back to the film, with the rays and samples the thread added."""
    film.sum[pixel] = sums.sum
    film.sum_sq[pixel] = sums.sum_sq
    film.rays[pixel] = film.rays[pixel] + wp.int64(rays)
    film.counts[pixel] = film.counts[pixel] + samples


class FilmEstimates:
    """Pixel estimates from per-pixel sums (shared by one device's film and a merge of several)."""

    width: int
    height: int
    transparent: bool

    def _sums(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(H, W, 4) sums of RGB and alpha, (H, W, 3) sums of squares, (H, W, 1) sample counts (float64)."""
        raise NotImplementedError

    def estimates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(H, W, 3) pixel estimates, (H, W, 3) the variance of each (s² / n, inf below 2 samples) and (H, W)
        samples per pixel, from one read of the film (what adaptive sampling needs at each check)."""
        total, total_sq, n = self._sums()
        mean = total[..., :3] / np.maximum(n, 1)
        s2 = np.maximum(total_sq - total[..., :3] * mean, 0.0) / np.maximum(n - 1, 1)
        return mean, np.where(n >= 2, s2 / np.maximum(n, 1), np.inf), n[..., 0].astype(np.int64)

    def pixel_samples(self) -> np.ndarray:
        """(H, W) samples taken in each pixel."""
        return self._sums()[2][..., 0].astype(np.int64)

    def mean(self) -> np.ndarray:
        """(H, W, 3) float64 pixel estimates; black before the first sample."""
        total, _, n = self._sums()
        return total[..., :3] / np.maximum(n, 1)

    def alpha(self) -> np.ndarray:
        """(H, W) float64 coverage: the fraction of camera rays that hit something (1 unless the film is
        transparent)."""
        total, _, n = self._sums()
        return total[..., 3] / np.maximum(n[..., 0], 1)

    def variance_of_mean(self) -> np.ndarray:
        """(H, W, 3) float64 unbiased estimate of each pixel estimate's variance, s² / n (inf below 2 samples)."""
        return self.estimates()[1]

    def passes(self, origin=(0.0, 0.0, 0.0)) -> dict[str, np.ndarray]:
        """Blender's pass name -> (H, W, C) float32 image, row 0 at the bottom: the data passes (where this film
        gathered them; positions from the scene's ``origin`` in Blender's world) and the film's own statistics,
        each pixel's noise (the standard error of its estimate, per channel; 0 below 2 samples) and sample count
        (Cycles' Debug Sample Count, not normalized)."""
        _, variance, n = self.estimates()
        out = self._data_passes(n, origin)
        out["Noise"] = np.sqrt(np.where(np.isfinite(variance), variance, 0.0)).astype(np.float32)
        out["Debug Sample Count"] = n[..., None].astype(np.float32)
        return out

    def _data_passes(self, counts: np.ndarray, origin) -> dict[str, np.ndarray]:
        """The first hits' passes, where the film gathered them (film/data_passes.py)."""
        return {}

    def rgba(self) -> np.ndarray:
        """(H, W, 4) float32 combined pass (premultiplied alpha, as Blender's), row 0 at the bottom: what the
        render result takes."""
        total, _, n = self._sums()
        # Straight into float32 (no float64 quotient to copy: the image of a large frame is read at every update).
        out = np.empty(total.shape, np.float32)
        np.divide(total, np.maximum(n, 1.0), out=out, casting="unsafe")
        if not self.transparent or not np.any(n):
            out[..., 3] = 1.0
        return out


class Film(FilmEstimates):
    def __init__(self, width: int, height: int, device: str, transparent: bool = False, data_passes: bool = False):
        self.width = width
        self.height = height
        self.device = device
        self.transparent = transparent
        self.sum = wp.zeros(width * height, dtype=wp.vec4d, device=device)
        self.sum_sq = wp.zeros(width * height, dtype=wp.vec3d, device=device)
        self.counts = wp.zeros(width * height, dtype=wp.int32, device=device)
        self.bad_samples = wp.zeros(1, dtype=wp.int32, device=device)
        self.rays = wp.zeros(width * height, dtype=wp.int64, device=device)
        self.samples = 0
        """Samples taken so far in every pixel still sampling (the next sample index)."""
        self.arrays = FilmArrays()
        """The same arrays, in the struct the integrator takes."""
        self.arrays.sum, self.arrays.sum_sq, self.arrays.counts = self.sum, self.sum_sq, self.counts
        self.arrays.bad_samples, self.arrays.rays = self.bad_samples, self.rays
        self.data_passes = DataPasses(width, height, device, data_passes)
        self.arrays.passes = self.data_passes.arrays

    def _sums(self):
        shape = (self.height, self.width)
        return (self.sum.numpy().reshape(*shape, 4), self.sum_sq.numpy().reshape(*shape, 3),
                self.counts.numpy().reshape(*shape, 1).astype(np.float64))

    def _data_passes(self, counts: np.ndarray, origin) -> dict[str, np.ndarray]:
        return self.data_passes.read(counts, origin) if self.data_passes.enabled else {}

    def pixel_samples(self) -> np.ndarray:
        """(H, W) samples taken in each pixel (read from the counts alone, not the whole film)."""
        return self.counts.numpy().reshape(self.height, self.width).astype(np.int64)

    def num_bad_samples(self) -> int:
        return int(self.bad_samples.numpy()[0])

    def num_rays(self) -> int:
        """Rays traced into this film so far (camera, continuation and shadow rays), for rays/s."""
        return int(self.rays.numpy().sum())
