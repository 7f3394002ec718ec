"""Furnace: the camera inside a closed sphere of albedo ρ and emission Le sees Le / (1 - ρ), and
Le (1 - ρ^(N+1)) / (1 - ρ) with max bounces N. Checks bounce counting, MIS and Russian roulette together."""

from __future__ import annotations

import numpy as np
import pytest

from addon.kernels import Renderer, render_progressive
from tests.analytic_scenes import furnace
from tests.stats import z_against_exact, z_critical

RHO, LE = 0.5, 1.0


def render(scene, device, samples, max_bounces, seed=1):
    with Renderer(scene, device=device, max_bounces=max_bounces, seed=seed) as r:
        render_progressive(r, samples)
        return r.film.mean(), r.film.variance_of_mean()


def test_furnace_converges_to_le_over_one_minus_rho(device):
    # 64 bounces: the truncation ρ^65 is far below the noise, so the answer is Le / (1 - ρ) = 2.
    mean, var = render(furnace(RHO, LE, size=16), device, samples=128, max_bounces=64)
    expected = LE / (1 - RHO)
    assert np.all(np.isfinite(mean))
    rel = abs(mean.mean() / expected - 1)
    assert rel < 0.01, f"furnace mean {mean.mean():.5f}, expected {expected} within 1%"
    z = z_against_exact(mean, var, [expected] * 3)
    assert np.all(np.abs(z) < z_critical(3)), f"z = {z}"


@pytest.mark.parametrize("max_bounces", [0, 1, 2, 3, 6])
def test_furnace_truncated_at_max_bounces(device, max_bounces):
    mean, var = render(furnace(RHO, LE, size=16), device, samples=64, max_bounces=max_bounces)
    expected = LE * (1 - RHO ** (max_bounces + 1)) / (1 - RHO)
    z = z_against_exact(mean, var, [expected] * 3)
    # Five bounce limits are tested in this family, three channels each.
    assert np.all(np.abs(z) < z_critical(15)), f"N={max_bounces}: mean {mean.mean():.5f}, expected {expected}, z {z}"
    assert abs(mean.mean() / expected - 1) < 0.01
