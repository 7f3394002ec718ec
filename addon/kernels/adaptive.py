"""Adaptive sampling: pixels whose estimated noise is below a threshold stop taking samples, so the time goes
where the error is. The threshold means what Cycles' Noise Threshold means, so that a scene's setting gives
about the same noise in both engines.

Cycles' test (``film_adaptive_sampling_convergence_check``, after section 2.1 of Dammertz et al., "A
hierarchical automatic stopping condition for Monte Carlo global illumination", WSCG 2009): a pixel has
converged when ``sum_c |I_c - A_c| / (1e-4 + N(sum_c I_c)) < 5 x threshold``, where I is the mean of all its
samples, A the mean of half of them, N(x) = sqrt(x) below 1 and x above (dark pixels are judged relative to
the square root of their brightness, bright ones to their brightness), and the factor 5 is Cycles' own
(``Integrator::get_adaptive_sampling``). I - A is half the difference of the two halves' means, so its
variance is the variance of the pixel estimate, var_c / n, and its expected magnitude sqrt(2 / pi) sqrt(var_c
/ n) for normal errors. warptrace uses that expectation, from the film's own per-sample variance, instead of
one draw of the difference, whose chance smallness would stop a pixel early. For Sobol samples the variance
estimate is an overestimate (they converge faster than independent samples), so pixels stop later than they
could, never earlier. The automatic minimum is Cycles' too: ceil(16 / threshold^0.3) samples (32 at 0.1, 64
at 0.01, 128 at 0.001), at least 4.

Checks happen at fixed sample counts (``next_check``), never in the middle of a pass, so which pixels stop
when depends only on the samples, not on timing: an adaptive render is as deterministic as a plain one. A pixel
next to one still sampling keeps sampling (the unconverged set is dilated by one pixel, as Cycles does), and a
pixel below the threshold never restarts.

With a time limit there is a second rule, which spends the budget where it lowers the error most. The mean
relative error over the image is sum_i v_i / n_i (v_i: pixel i's relative variance per sample, n_i: its
samples; relative to its squared brightness floored at ``FLOOR``, the form of the relMSE the benchmarks
measure); one more sample in pixel i lowers it by about v_i / n_i², so until the next check only the pixels
whose v_i / n_i² is at least the median of those still sampling take samples. Repeated, this drives every
pixel's v_i / n_i² to the same value, that is n_i proportional to sqrt(v_i): the allocation that minimises
the mean error for a given number of samples (a Lagrange-multiplier argument; e.g. Owen, "Monte Carlo theory,
methods and examples", 2013, section 8.4 on optimal allocation in stratified sampling). Paused pixels resume
when their turn comes, which needs per-pixel sample indices (Renderer.per_pixel_indices).
"""

from __future__ import annotations

import numpy as np

FLOOR = 0.1
BUDGET_QUANTILE = 0.5
"""With a time limit, the pixels whose marginal gain is at least this quantile of those still sampling take
the samples until the next check (0.5: the upper half). Measured with a 1.5-s limit on cornell, many_lights and
instanced: 0.25 was worse on all three, 0.75 no better than 0.5."""
THRESHOLD_SCALE = 5.0
"""Cycles compares a pixel's error with five times the Noise Threshold set in its panel."""
MEAN_ABS_NORMAL = float(np.sqrt(2.0 / np.pi))
"""E|X| / sigma for a normal X of mean 0."""


def min_samples(setting: int, threshold: float) -> int:
    """Samples every pixel takes before it may stop: ``setting``, or where it is 0 (automatic) Cycles' guess,
    ceil(16 / threshold^0.3), enough for the variance estimate to mean something in pixels lit by rare paths;
    at least 4 either way."""
    if setting > 0:
        return max(4, int(setting))
    return max(4, int(np.ceil(16.0 / float(threshold) ** 0.3)))


def pixel_error(mean: np.ndarray, var_of_mean: np.ndarray) -> np.ndarray:
    """(H, W) each pixel's error as Cycles' convergence test measures it (module docstring), from (H, W, 3)
    estimates and their variances: the expected sum over R, G, B of |I - A|, over N(R + G + B)."""
    intensity = np.maximum(mean.sum(axis=-1), 0.0)
    normalize = np.where(intensity < 1.0, np.sqrt(intensity), intensity)
    return MEAN_ABS_NORMAL * np.sqrt(var_of_mean).sum(axis=-1) / (1e-4 + normalize)


def next_check(samples: int, first: int) -> int:
    """The next sample count at which convergence is checked: ``first``, then every quarter more (at least 8),
    so that a long render spends little time checking and passes stay long enough to keep every core busy
    (passes of a few samples over half the pixels ran at 60 % of the speed of full passes on the CPU)."""
    if samples < first:
        return first
    return samples + max(8, samples // 4)


def relative_variance_of_mean(mean: np.ndarray, var_of_mean: np.ndarray) -> np.ndarray:
    """(H, W) each pixel estimate's variance relative to its squared brightness (floored), averaged over the
    channels: the square of its relative standard error."""
    return np.mean(var_of_mean / (mean * mean + FLOOR * FLOOR), axis=-1)


def dilate(mask: np.ndarray) -> np.ndarray:
    """``mask`` grown by one pixel in each direction (diagonals included)."""
    grown = mask.copy()
    grown[1:, :] |= mask[:-1, :]
    grown[:-1, :] |= mask[1:, :]
    grown[:, 1:] |= grown[:, :-1].copy()
    grown[:, :-1] |= grown[:, 1:].copy()
    return grown


class AdaptiveSampling:
    """Which pixels sample next, updated at check points (see the module's docstring)."""

    def __init__(self, threshold: float, min_samples_setting: int, budgeted: bool):
        self.threshold = float(threshold)
        self.first = min_samples(min_samples_setting, self.threshold)
        self.check = next_check(0, self.first)
        self.budgeted = budgeted
        self.unconverged = None

    def due(self, samples: int) -> bool:
        return samples >= self.check

    def samples_until_check(self, samples: int) -> int:
        return max(1, self.check - samples)

    def update(self, film, samples: int) -> np.ndarray:
        """The pixels to sample until the next check (empty: all converged). A pixel keeps sampling while its
        error (``pixel_error``) is at or above five times the threshold or a neighbour's is, and never
        restarts once below; with a budget, only those whose marginal gain v_i / n_i² = rel. variance of the
        mean / n_i is in the upper part take the next samples."""
        mean, var, n = film.estimates()
        if self.unconverged is None:
            self.unconverged = np.ones((film.height, film.width), bool)
        self.unconverged &= dilate(pixel_error(mean, var) >= THRESHOLD_SCALE * self.threshold)
        self.check = next_check(samples, self.check)
        active = self.unconverged
        if self.budgeted and active.any():
            gain = relative_variance_of_mean(mean, var) / np.maximum(n, 1)
            active = active & (gain >= np.quantile(gain[active], BUDGET_QUANTILE))
        return active
