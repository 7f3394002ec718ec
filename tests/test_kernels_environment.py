"""The environment image as a light (lights/environment.py) against exact answers: a diffuse plane under an
image of constant texels (Closest interpolation) receives Σ L_texel ∫ cos θ dω over the texels above its
horizon, each in closed form; with next-event estimation sampling the image by luminance and without it (only
cosine sampling), z-tested with the renderer's own variance, and the error per sample of each."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from addon.kernels import Camera, Renderer, RenderOptions, Scene, render_progressive
from addon.kernels.integrator.features import features_of
from addon.kernels.scene import Environment, Film, sanitize_scene
from support.analytic_scenes import look_at_camera
from support.stats import z_critical, z_regions_against_exact

SIZE = 12
ALBEDO = 0.5
LUMINANCE = np.array([0.2126729, 0.7151522, 0.0721750])


def sky(height=8, width=16, seed=11, sun=60.0) -> np.ndarray:
    """Noise, a black row, and one bright texel above the horizon (a sun), RGBA."""
    px = np.random.default_rng(seed).uniform(0.0, 1.0, (height, width, 4)).astype(np.float32)
    px[..., 3] = 1.0
    px[height // 2 + 1] *= 0.0
    px[height - 2, 5, :3] = sun
    return px


def upward_irradiance(px: np.ndarray) -> np.ndarray:
    """(3,) ∫ L cos θ dω over the upper hemisphere for an image of constant texels: row i spans
    θ ∈ [π(1 - (i+1)/H), π(1 - i/H)] and each texel 2π/W of φ, so a texel above the horizon gives
    L (2π/W)(sin²θ_max - sin²θ_min)/2."""
    h, w = px.shape[:2]
    total = np.zeros(3)
    for i in range(h // 2, h):
        t_lo, t_hi = np.pi * (1 - (i + 1) / h), np.pi * (1 - i / h)
        solid = (2 * np.pi / w) * (np.sin(t_hi) ** 2 - np.sin(t_lo) ** 2) / 2
        total += px[i, :, :3].sum(axis=0).astype(np.float64) * solid
    return total


def plane_under_sky(px: np.ndarray) -> Scene:
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    m = np.eye(4)
    m[2, 3] = 5.0
    cam = Camera(to_world=m, projection="ORTHO", half_x=1.0, half_y=1.0)
    return Scene(width=SIZE, height=SIZE, camera=cam, film=Film(filter_type="BOX", filter_width=1.0), vertices=v,
                 triangles=np.array([[0, 1, 2], [0, 2, 3]]), triangle_material=np.zeros(2, np.int32),
                 material_albedo=[[ALBEDO] * 3], material_emission=[[0.0] * 3],
                 environment=Environment(pixels=px, interpolation=0, name="sky"))


@pytest.mark.parametrize("sampled", [True, False])
def test_plane_under_an_environment(device, sampled):
    px = sky()
    scene = plane_under_sky(px)
    options = RenderOptions()
    options = dataclasses.replace(options, lights=dataclasses.replace(options.lights, sample_environment=sampled))
    assert features_of(scene, options=options).environment_nee == sampled
    expected = ALBEDO / np.pi * upward_irradiance(px)
    with Renderer(scene, device=device, max_bounces=1, seed=4, options=options) as r:
        render_progressive(r, samples=256)
        mean, var = r.film.mean(), r.film.variance_of_mean()
    z = z_regions_against_exact(mean, var, expected)
    crit = z_critical(2 * len(z) * 3)
    worst = max(np.abs(v).max() for v in z.values())
    rel_se = float(np.sqrt(var.mean()) / expected.mean())
    print(f"\nMEASURED plane under an environment ({'sampled by luminance' if sampled else 'cosine only'}) on "
          f"{device}: image {(mean.mean() / expected.mean() - 1) * 100:+.2f} % vs exact, max region |z| {worst:.2f} "
          f"(threshold {crit:.2f}), relative standard error a pixel at 256 samples {rel_se:.4f}")
    assert worst < crit, {k: v.round(2) for k, v in z.items() if np.any(np.abs(v) > crit)}
    if sampled:
        # The sun holds most of the light: cosine sampling alone leaves 0.33 here; sampling by luminance must
        # cut that by a factor of 3 at least (it cuts it by about 6: 36 times fewer samples for the same error).
        assert rel_se < 0.11


def test_camera_sees_the_environment_unless_hidden(device):
    """An orthographic camera looking along the direction of texel (row 5, column 8)'s centre sees that texel
    in every pixel; hidden from the camera, black (it still lights the scene)."""
    px = sky()
    u, v = (8 + 0.5) / 16, (5 + 0.5) / 8
    phi, theta = np.pi * (1 - 2 * u), np.pi * (1 - v)
    d = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    cam = look_at_camera((0.0, 0.0, 0.0), d, up=(0.0, 0.0, 1.0))
    cam.projection, cam.half_x, cam.half_y = "ORTHO", 1.0, 1.0
    scene = dataclasses.replace(plane_under_sky(px), camera=cam, vertices=np.zeros((0, 3)),
                                triangles=np.zeros((0, 3)), triangle_material=np.zeros(0))
    for visible in (True, False):
        s = dataclasses.replace(scene, environment=dataclasses.replace(scene.environment, visible_camera=visible))
        with Renderer(s, device=device, max_bounces=1, seed=1) as r:
            render_progressive(r, samples=2)
            got = r.film.mean()
        want = px[5, 8, :3] if visible else np.zeros(3)
        assert np.allclose(got, want, atol=1e-6), (visible, got[0, 0], want)


def test_bad_environment_texels_are_repaired():
    px = sky()
    px[3, 4, 0] = np.nan
    px[6, 7, 1] = -2.0
    clean, warnings = sanitize_scene(plane_under_sky(px))
    assert np.all(np.isfinite(clean.environment.pixels)) and clean.environment.pixels.min() >= 0
    assert any("2 texels of the environment 'sky'" in w for w in warnings), warnings
