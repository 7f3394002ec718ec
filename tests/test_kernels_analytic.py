"""Scenes with exact answers, z-tested with the renderer's own variance: emitters over a diffuse plane,
long accumulation, and the extremes of image size."""

from __future__ import annotations

import numpy as np
import pytest

from addon.kernels import Renderer, Scene, render_progressive
from addon.kernels.integrator.features import features_of
from addon.kernels.options import LightOptions

SPLIT_MAX_LIGHTS = LightOptions().split_max_lights
from support.analytic_scenes import (
    furnace,
    look_at_camera,
    plane_under_light,
    plane_under_point_lights,
    plane_under_rect_lights,
)
from support.stats import z_against_exact, z_critical, z_regions_against_exact


DETECTABLE_BIAS = 0.02
"""The relative error of a light's brightness that the plane tests must catch: an export or pdf mistake (a
factor of π, 4 or 2 in a formula, an area 5 % off) is larger. The samples (1,024 a pixel) are chosen so that
the family's z threshold times the image mean's standard error is below it: at 64 it was 6 %."""


@pytest.mark.parametrize("light", ["sphere", "tiny"])
def test_emitter_over_a_plane(device, light):
    """Direct light from a sphere light (P/(4πd²)·cos θ for a sphere; Lambert's exact formula for its
    triangles) and from a 2 mm light of radiance 1e6, per region of the image."""
    scene, expected = plane_under_light(light)
    with Renderer(scene, device=device, max_bounces=1, seed=2) as r:
        render_progressive(r, samples=1024)
        mean, var = r.film.mean(), r.film.variance_of_mean()
    assert np.all(np.isfinite(mean))
    z = z_regions_against_exact(mean, var, expected[..., None])
    crit = z_critical(2 * len(z) * 3)  # two lights in this family
    bad = {k: v.round(2) for k, v in z.items() if np.any(np.abs(v) > crit)}
    print(f"\nMEASURED {light} light over a plane on {device}: "
          f"image {(mean.mean() / expected.mean() - 1) * 100:+.2f} % vs exact, "
          f"max region |z| {max(np.abs(v).max() for v in z.values()):.2f} (threshold {crit:.2f})")
    assert not bad, f"{light}: {bad}; image mean {mean.mean():.5f} vs exact {expected.mean():.5f}"
    # The test's power: the image mean's threshold must lie within DETECTABLE_BIAS of the exact mean, so that a
    # light that far off would fail the z-test above rather than pass in the noise.
    se = np.sqrt(var.sum() / var.size ** 2 * 3)  # pixels independent, channels at worst fully correlated
    assert crit * se < DETECTABLE_BIAS * expected.mean(), f"{light}: the test cannot see a 2 % bias"


def test_rectangle_lights_over_a_plane(device):
    """Direct light from three rectangle lights, two sampled uniformly in solid angle (Ureña et al. 2013) and a
    small far one by area, MIS-combined with the BSDF rays that hit them: against Lambert's exact formula, per
    region of the image."""
    scene, expected = plane_under_rect_lights()
    with Renderer(scene, device=device, max_bounces=1, seed=3) as r:
        render_progressive(r, samples=1024)
        mean, var = r.film.mean(), r.film.variance_of_mean()
    assert np.all(np.isfinite(mean))
    z = z_regions_against_exact(mean, var, expected)
    crit = z_critical(len(z) * 3)
    worst = max(np.abs(v).max() for v in z.values())
    print(f"\nMEASURED rectangle lights over a plane on {device}: image "
          f"{(mean.mean() / expected.mean() - 1) * 100:+.3f} % vs exact, max region |z| {worst:.2f} "
          f"(threshold {crit:.2f})")
    assert worst < crit, {k: v.round(2) for k, v in z.items()}
    se = np.sqrt(var.sum() / var.size ** 2 * 3)  # the test's power, as in test_emitter_over_a_plane
    assert crit * se < DETECTABLE_BIAS * expected.mean(), "the test cannot see a 2 % bias"


@pytest.mark.parametrize("pattern", ["SOBOL_BURLEY", "RANDOM"])
@pytest.mark.parametrize("count, suns", [(3, 0), (SPLIT_MAX_LIGHTS + 4, 0), (SPLIT_MAX_LIGHTS + 4, 2)])
def test_point_lights_over_a_plane(device, pattern, count, suns):
    """Direct light of several coloured point lights (and suns), ρ/π (Σ I cos θ / d² + Σ E cos θ_sun), per
    region: with few lights each is sampled at every vertex (split), with more one is picked by the light tree
    (the suns beside its root; the sun with a disk is also met by BSDF rays, weighed by MIS with the tree's
    pmf); both sampling patterns.

    The z-scores use the film's per-sample variance, which for Sobol samples overstates the variance of the
    mean (they converge faster than independent ones): the test stays a test of bias, only more lenient."""
    scene, expected = plane_under_point_lights(count, suns=suns)
    assert features_of(scene).split_lights == (count <= SPLIT_MAX_LIGHTS)
    assert features_of(scene).tree_lights == (count > SPLIT_MAX_LIGHTS)
    assert features_of(scene).suns == (suns > 1)
    with Renderer(scene, device=device, max_bounces=1, seed=4, pattern=pattern) as r:
        render_progressive(r, samples=32)
        mean, var = r.film.mean(), r.film.variance_of_mean()
    z = z_regions_against_exact(mean, var, expected)
    crit = z_critical(12 * len(z) * 3)  # 2 patterns x 3 light sets x 2 devices at most, per region and channel
    worst = max(np.abs(v).max() for v in z.values())
    print(f"\nMEASURED {count} point lights, {suns} suns, {pattern}, on {device}: image "
          f"{(mean.mean() / expected.mean() - 1) * 100:+.3f} % vs exact, max region |z| {worst:.2f}")
    assert worst < crit


def test_long_accumulation_does_not_drift(device):
    """65,536 samples: a zero-variance pixel keeps its exact value, and a noisy one stays unbiased."""
    le = np.float32(0.1)  # not a dyadic fraction: a float32 running sum would drift
    v = np.array([[-10, 5, -10], [10, 5, -10], [10, 5, 10], [-10, 5, 10]], np.float32)
    quad = Scene(width=2, height=1, camera=look_at_camera((0, 0, 0), (0, 1, 0)), vertices=v,
                 triangles=[[0, 1, 2], [0, 2, 3]], triangle_material=[0, 0], material_albedo=[[0, 0, 0]],
                 material_emission=[[le] * 3])
    with Renderer(quad, device=device, max_bounces=0) as r:
        render_progressive(r, samples=65536)
        assert r.film.samples == 65536
        assert np.all(r.film.mean() == np.float64(le)), r.film.mean()
    with Renderer(furnace(0.5, 1.0, size=2), device=device, max_bounces=64) as r:
        render_progressive(r, samples=65536)
        z = z_against_exact(r.film.mean(), r.film.variance_of_mean(), [2.0] * 3)
        print(f"\nMEASURED 65,536 samples on {device}: furnace {r.film.mean().mean():.6f} vs 2, "
              f"|z| {np.abs(z).max():.2f}")
    assert np.all(np.abs(z) < z_critical(3)), z


@pytest.mark.parametrize("size", [(1, 1), (7680, 4320)])
def test_extreme_image_sizes(device, size):
    """1 x 1 and 8K: a full-frame emitter is exactly Le in every pixel (one ray a sample keeps 8K fast)."""
    le = [0.75, 1.5, 3.0]
    v = np.array([[-10, 5, -10], [10, 5, -10], [10, 5, 10], [-10, 5, 10]], np.float32)
    scene = Scene(width=size[0], height=size[1], camera=look_at_camera((0, 0, 0), (0, 1, 0), fov_deg=60,
                                                                        aspect=size[0] / size[1]),
                  vertices=v, triangles=[[0, 1, 2], [0, 2, 3]], triangle_material=[0, 0],
                  material_albedo=[[0.5] * 3], material_emission=[le])
    with Renderer(scene, device=device, max_bounces=0) as r:
        render_progressive(r, samples=1 if size[0] > 1 else 16)
        image = r.film.rgba()
    assert image.shape == (size[1], size[0], 4)
    assert np.all(image[..., :3] == np.array(le, np.float32)) and np.all(image[..., 3] == 1)
