"""Progressive rendering: passes of samples until the sample count or the time limit is reached, every pixel
is below the noise threshold (adaptive sampling, film/adaptive.py), or a stop.

Pass sizes adapt to the measured speed so that each pass lasts about ``PASS_SECONDS`` (cancel answers within
that time) and the caller's ``on_update`` sees a fresh image about every ``update_interval`` seconds. The
samples a render ends with do not depend on the pass sizes when it ends by sample count (the film adds them in
sample order), so a render is deterministic for a given seed and device.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from ..film.adaptive import AdaptiveSampling
from .renderer import Renderer

PASS_SECONDS = 0.25


@dataclass
class Progress:
    samples_done: int
    samples_total: int
    elapsed: float
    time_limit: float

    @property
    def fraction(self) -> float:
        f = self.samples_done / max(self.samples_total, 1)
        if self.time_limit > 0:
            f = max(f, self.elapsed / self.time_limit)
        return min(f, 1.0)


@dataclass
class Outcome:
    samples_done: int
    seconds: float
    stopped_by: str
    """'samples', 'time_limit', 'noise_threshold' (every pixel converged) or 'cancel'."""


def render_progressive(
    renderer: Renderer,
    samples: int,
    time_limit: float = 0.0,
    on_update: Callable[[Progress], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    update_interval: float = 1.0,
    clock: Callable[[], float] = time.perf_counter,
    noise_threshold: float = 0.0,
    adaptive_min_samples: int = 0,
) -> Outcome:
    """Add samples to ``renderer`` until ``samples`` are done, ``time_limit`` seconds (0: none) have passed or
    ``should_stop()`` is true. ``on_update`` is called about every ``update_interval`` seconds and once at the
    end, so the caller always receives the final (possibly partial) image. With ``noise_threshold`` > 0, pixels
    stop once their noise is below it (after ``adaptive_min_samples``, 0: automatic) and the render ends when
    none is left."""
    start = clock()
    last_update = start
    per_sample = None  # measured seconds per sample (all pixels)
    batch = 1
    stopped_by = "samples"
    samples = max(1, int(samples))
    adaptive = None
    if noise_threshold > 0:
        budgeted = time_limit > 0 and getattr(renderer, "per_pixel_indices", False)
        adaptive = AdaptiveSampling(noise_threshold, adaptive_min_samples, budgeted)

    def progress() -> Progress:
        return Progress(renderer.film.samples, samples, clock() - start, time_limit)

    while renderer.film.samples < samples:
        if should_stop is not None and should_stop():
            stopped_by = "cancel"
            break
        elapsed = clock() - start
        if time_limit > 0 and elapsed >= time_limit:
            stopped_by = "time_limit"
            break
        remaining = samples - renderer.film.samples
        if per_sample is not None:
            batch = max(1, int(PASS_SECONDS / max(per_sample, 1e-9)))
            if time_limit > 0:
                # Do not start a pass that is predicted to end past the limit (but always take one sample).
                batch = min(batch, max(1, int((time_limit - elapsed) / max(per_sample, 1e-9))))
        batch = min(batch, remaining)
        if adaptive is not None:
            batch = min(batch, adaptive.samples_until_check(renderer.film.samples))
        t0 = clock()
        if not renderer.add_samples(batch, should_stop=should_stop):
            stopped_by = "cancel"  # stopped in the middle of the pass: its later slices were left out
            break
        dt = clock() - t0
        per_sample = dt / batch if per_sample is None else 0.5 * (per_sample + dt / batch)
        if adaptive is not None and adaptive.due(renderer.film.samples):
            active = adaptive.update(renderer.film, renderer.film.samples)
            renderer.set_active(active)
            per_sample = None  # another number of pixels: measure again
            if not active.any():
                stopped_by = "noise_threshold"
                break
        if on_update is not None and clock() - last_update >= update_interval:
            last_update = clock()
            on_update(progress())

    if on_update is not None:
        on_update(progress())
    return Outcome(renderer.film.samples, clock() - start, stopped_by)
