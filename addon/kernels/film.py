"""The film: per-pixel sums of radiance, coverage (alpha) and radiance squared, in float64 on the device.

Each pixel is owned by one kernel thread per pass and its samples are added in sample order, so the sums are
bitwise the same however the samples were grouped into passes, and 65,536 samples and more accumulate without
float32 drift. The squares give each pixel's sample variance: the noise estimate that statistical tests and
adaptive sampling use.
"""

from __future__ import annotations

import numpy as np
import warp as wp


class Film:
    def __init__(self, width: int, height: int, device: str, transparent: bool = False):
        self.width = width
        self.height = height
        self.device = device
        self.transparent = transparent
        self.sum = wp.zeros(width * height, dtype=wp.vec4d, device=device)
        self.sum_sq = wp.zeros(width * height, dtype=wp.vec3d, device=device)
        self.bad_samples = wp.zeros(1, dtype=wp.int32, device=device)
        self.rays = wp.zeros(width * height, dtype=wp.int64, device=device)
        self.samples = 0
        """Samples taken in every pixel so far."""

    def _image(self, arr: wp.array) -> np.ndarray:
        return arr.numpy().reshape(self.height, self.width, -1)

    def mean(self) -> np.ndarray:
        """(H, W, 3) float64 pixel estimates; black before the first sample."""
        return self._image(self.sum)[..., :3] / max(self.samples, 1)

    def alpha(self) -> np.ndarray:
        """(H, W) float64 coverage: the fraction of camera rays that hit something (1 unless the film is
        transparent)."""
        return self._image(self.sum)[..., 3] / max(self.samples, 1)

    def variance_of_mean(self) -> np.ndarray:
        """(H, W, 3) float64 unbiased estimate of each pixel estimate's variance, s² / n."""
        n = self.samples
        if n < 2:
            return np.full((self.height, self.width, 3), np.inf)
        total = self._image(self.sum)[..., :3]
        mean = total / n
        s2 = np.maximum(self._image(self.sum_sq) - total * mean, 0.0) / (n - 1)
        return s2 / n

    def rgba(self) -> np.ndarray:
        """(H, W, 4) float32 combined pass (premultiplied alpha, as Blender's), row 0 at the bottom: what the
        render result takes."""
        out = (self._image(self.sum) / max(self.samples, 1)).astype(np.float32)
        if not self.transparent or self.samples == 0:
            out[..., 3] = 1.0
        return out

    def num_bad_samples(self) -> int:
        return int(self.bad_samples.numpy()[0])

    def num_rays(self) -> int:
        """Rays traced into this film so far (camera, continuation and shadow rays), for rays/s."""
        return int(self.rays.numpy().sum())
