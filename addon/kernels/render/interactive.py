"""Interactive progressive rendering, for Blender's Rendered viewport: each update adds samples for a bounded
time and returns, so that the caller (the viewport's redraw) stays responsive; a moved view or a resized region
restarts it.

After a restart the first updates render a coarse frame, 1/d of the region's width and height, one sample
each, d halving from the device's start divider to 1; then the full frame accumulates samples. An update
samples for what is left of ``InteractiveOptions.frame_seconds`` once the time between updates (Blender
drawing) is taken off. Where one sample of the whole frame would take longer, an update samples one of several
interleaved sets of rows (``Renderer.set_active``), and a pixel not yet sampled at this resolution shows the
last complete coarser image, so the picture is never black once the first level is done. The time a pixel
sample takes is measured as it goes (:class:`UpdateCost`), so the number of row sets follows the scene and the
machine; at most MAX_ROW_SETS, so that an update always samples a good part of the frame.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from ..options import InteractiveOptions
from ..scene import Camera
from .renderer import Renderer

MAX_ROW_SETS = 16
"""The most sets of rows a frame's sample is split into (where even a sixteenth of the frame takes longer than
an update's budget, the updates come less often instead)."""
GAP_LIMIT = 0.5
"""Seconds between two updates beyond which the gap is not Blender's drawing but the user pausing (a redraw
that came from an event): not counted in the time between updates."""


def resample_nearest(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """``image`` (h, w, C) resized to (height, width, C) by taking, for each pixel, the one whose area holds its
    centre."""
    h, w = image.shape[:2]
    rows = np.minimum(((np.arange(height) + 0.5) * h / height).astype(np.int64), h - 1)
    cols = np.minimum(((np.arange(width) + 0.5) * w / width).astype(np.int64), w - 1)
    return image[rows][:, cols]


class UpdateCost:
    """Seconds a pixel sample takes: the time of the recent updates over the pixel samples they took, each
    update weighing ``decay`` times the one after it. The ratio of sums weighs an update by its size, so the
    small ones, where launching dominates, count little (a least-squares line with a fixed part per update was
    tried: on the shared 2-core VM its fixed part swung to most of the budget, and the row sets with it, 35
    where 7 were needed, in benchmarks/viewport_rate.py)."""

    def __init__(self, decay: float = 0.8):
        self.decay = decay
        self._seconds = 0.0
        self._pixel_samples = 0.0

    def add(self, pixel_samples: int, seconds: float) -> None:
        self._seconds = self.decay * self._seconds + seconds
        self._pixel_samples = self.decay * self._pixel_samples + pixel_samples

    @property
    def known(self) -> bool:
        return self._pixel_samples > 0

    def per_pixel_sample(self) -> float:
        return self._seconds / max(self._pixel_samples, 1e-30)


class InteractiveRender:
    """A :class:`Renderer` driven by :meth:`update` calls: call :meth:`restart` with a view, then
    :meth:`update` and :meth:`image` on every redraw until :attr:`done`."""

    def __init__(self, renderer: Renderer, max_samples: int, options: InteractiveOptions | None = None,
                 clock: Callable[[], float] = time.perf_counter):
        self.renderer = renderer
        self.options = options if options is not None else renderer.options.interactive
        self.max_samples = max(1, int(max_samples))
        """Samples per pixel of the full frame after which updates stop."""
        self.clock = clock
        self.cost = UpdateCost()
        self.between_updates: float | None = None
        """Measured seconds from the end of an update to the start of the next (running mean)."""
        self._last_end: float | None = None
        self.width = self.height = 0
        self.divider = 1
        """The frame rendered now is 1/divider of the region's width and height."""
        self.row_sets = 1
        """Interleaved sets of rows the frame's samples are taken in, one set an update."""
        self.next_set = 0
        self.full_samples = 0
        """Samples every pixel of the full frame has."""
        self.updates = 0
        """Updates since the last restart."""
        self._camera: Camera | None = None
        self._fallback: np.ndarray | None = None

    def restart(self, camera: Camera, width: int, height: int) -> bool:
        """Render ``camera``'s view of a ``width`` x ``height`` region from the start (coarse first). False where
        the renderer cannot take this camera (Renderer.set_view: another kernel is needed)."""
        self.width, self.height = max(1, int(width)), max(1, int(height))
        self._camera = camera
        self._fallback = None
        self.full_samples = self.updates = 0
        divider = self.options.start_divider(self.renderer.device)
        while divider > 1 and (self.width < divider or self.height < divider):
            divider //= 2
        self.divider = divider
        return self._start_level()

    def _start_level(self, coarser: np.ndarray | None = None) -> bool:
        """Start the frame of this divider; ``coarser`` is the image of the level before (shown where this one
        has no sample yet)."""
        w, h = math.ceil(self.width / self.divider), math.ceil(self.height / self.divider)
        if not self.renderer.set_view(self._camera, w, h):
            return False
        self.next_set = 0
        self.row_sets = self._row_sets(w * h)
        self._fallback = None if coarser is None or self.row_sets == 1 else resample_nearest(coarser, h, w)
        return True

    @property
    def budget(self) -> float:
        """Seconds the next update may sample: the frame's period less the time between updates."""
        o = self.options
        return max(o.min_update_seconds, o.frame_seconds - (self.between_updates or 0.0))

    def _row_sets(self, pixels: int) -> int:
        """How many sets of rows keep an update of one sample within the budget (1 until a cost is measured:
        the first level is the coarsest)."""
        if not self.cost.known:
            return 1
        sets = math.ceil(self.cost.per_pixel_sample() * pixels / self.budget)
        return max(1, min(self.renderer.region[3], MAX_ROW_SETS, sets))

    @property
    def done(self) -> bool:
        return self.divider == 1 and self.full_samples >= self.max_samples

    @property
    def frame_size(self) -> tuple[int, int]:
        """(width, height) of the frame rendered now."""
        return self.renderer.region[2], self.renderer.region[3]

    def update(self) -> float:
        """Add one update's samples: one sample to the next set of rows (to the whole frame where that fits
        the budget; at full resolution, as many samples as fit). Returns the seconds it took."""
        if self.done or self._camera is None:
            return 0.0
        start = self.clock()
        if self._last_end is not None and start - self._last_end < GAP_LIMIT:
            gap = start - self._last_end
            self.between_updates = gap if self.between_updates is None else 0.5 * (self.between_updates + gap)
        r = self.renderer
        w, h = self.frame_size
        count = 1
        if self.row_sets > 1:
            rows = np.arange(h) % self.row_sets == self.next_set
            r.set_active(np.broadcast_to(rows[:, None], (h, w)))
        else:
            if r.num_active != w * h:
                r.set_active(np.ones((h, w), bool))
            if self.divider == 1 and self.cost.known:
                fit = int(self.budget / max(self.cost.per_pixel_sample() * w * h, 1e-12))
                count = max(1, min(fit, self.max_samples - self.full_samples))
        pixel_samples = r.num_active * count
        t0 = self.clock()
        r.add_samples(count)
        seconds = self.clock() - t0
        self.cost.add(pixel_samples, seconds)
        self.updates += 1
        self.next_set += 1
        if self.next_set == self.row_sets:  # every pixel of this frame has `count` more samples
            self.next_set = 0
            if self.divider > 1:
                self.divider //= 2
                self._start_level(r.film.rgba())
            else:
                self.full_samples += count
                self.row_sets = self._row_sets(w * h)
                self._fallback = None
        self._last_end = self.clock()
        return seconds

    def image(self) -> np.ndarray:
        """(h, w, 4) float32 what to show, scene-linear premultiplied RGBA, row 0 at the bottom, at the frame's
        resolution (:attr:`frame_size`): the film, and where a pixel has no sample yet, the last complete
        coarser image."""
        r = self.renderer
        w, h = self.frame_size
        rgba = r.film.rgba()
        if self._fallback is not None:
            sampled = r.film.counts.numpy().reshape(h, w, 1) > 0
            rgba = np.where(sampled, rgba, self._fallback)
        return rgba
