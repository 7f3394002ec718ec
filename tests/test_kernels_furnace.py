"""Furnace: the camera inside a closed sphere of albedo ρ and emission Le sees Le / (1 - ρ), and
Le (1 - ρ^(N+1)) / (1 - ρ) with max bounces N. Checks bounce counting, MIS and Russian roulette together
(unbiased termination at ρ = 0.99, where paths are a hundred bounces long)."""

from __future__ import annotations

import numpy as np
import pytest

from addon.kernels import Renderer, render_progressive
from support.analytic_scenes import furnace
from support.stats import z_against_exact, z_critical

LE = 1.0
ALBEDOS = (0.1, 0.5, 0.9, 0.99)
# None: no effective limit. 4096 bounces leave ρ^4097 < 1e-17 even at ρ = 0.99.
BOUNCES = (None, 0, 1, 3, 10)
UNLIMITED = 4096
NUM_TESTS = len(ALBEDOS) * len(BOUNCES) * 3


def render(scene, device, samples, max_bounces, seed=1):
    with Renderer(scene, device=device, max_bounces=max_bounces, seed=seed) as r:
        render_progressive(r, samples)
        return r.film.mean(), r.film.variance_of_mean()


@pytest.mark.parametrize("max_bounces", BOUNCES)
@pytest.mark.parametrize("rho", ALBEDOS)
def test_furnace(device, rho, max_bounces):
    n = UNLIMITED if max_bounces is None else max_bounces
    mean, var = render(furnace(rho, LE, size=16), device, samples=64, max_bounces=n)
    expected = LE * (1 - rho ** (n + 1)) / (1 - rho)
    assert np.all(np.isfinite(mean))
    z = z_against_exact(mean, var, [expected] * 3)
    print(f"\nMEASURED furnace ρ={rho} N={n} on {device}: {mean.mean():.5f} vs {expected:.5f} "
          f"({(mean.mean() / expected - 1) * 100:+.3f} %), max |z| {np.abs(z).max():.2f}")
    assert np.all(np.abs(z) < z_critical(NUM_TESTS)), \
        f"ρ={rho} N={n}: mean {mean.mean():.5f}, expected {expected:.5f}, z {z}"


def test_furnace_within_one_percent(device):
    """The foundation's acceptance number: ρ = 0.5, Le = 1 gives 2 within 1 %."""
    mean, _ = render(furnace(0.5, LE, size=16), device, samples=128, max_bounces=64)
    assert abs(mean.mean() / 2.0 - 1) < 0.01, mean.mean()
