"""The film's data passes (film/data_passes.py) on scenes whose every pass value is known exactly, and the
noise and sample-count passes against the film's own statistics."""

from __future__ import annotations

import numpy as np

from addon.kernels import Renderer, Scene, render_progressive
from addon.kernels.film.data_passes import MISSED_DEPTH
from support.analytic_scenes import look_at_camera

HEIGHT = 3.0
ALBEDO = (0.2, 0.5, 0.8)
EMISSION = (0.3, 0.0, 0.1)
WORLD = (0.25, 0.5, 1.0)


def plane_below_camera(half_size: float) -> Scene:
    """The square |x|, |y| <= ``half_size`` of the plane z = 0, seen straight down from height HEIGHT (the view
    axis is the plane's normal, so every hit's camera-space depth is HEIGHT exactly), under a uniform world."""
    s = half_size
    cam = look_at_camera((0, 0, HEIGHT), (0, 0, 0), up=(0, 1, 0), fov_deg=60)
    return Scene(width=12, height=12, camera=cam,
                 vertices=np.array([[-s, -s, 0], [s, -s, 0], [s, s, 0], [-s, s, 0]], np.float32),
                 triangles=np.array([[0, 1, 2], [0, 2, 3]], np.int32), triangle_material=np.zeros(2, np.int32),
                 material_albedo=[ALBEDO], material_emission=[EMISSION], world_radiance=WORLD)


def test_a_plane_filling_the_frame_has_its_exact_passes(device):
    with Renderer(plane_below_camera(100.0), device=device, data_passes=True) as r:
        render_progressive(r, samples=8)
        passes = r.film.passes()
    # float32 hit points: depth and position are exact to a few ulps of the 100 m plane's coordinates.
    assert np.allclose(passes["Depth"], HEIGHT, atol=1e-5)
    assert np.allclose(passes["Position"][..., 2], 0.0, atol=1e-5)
    # The first sample's position lies in its pixel's footprint: x grows along the row, y up the image.
    row = passes["Position"][6, :, 0]
    assert np.all(np.diff(row) > 0)
    assert np.allclose(passes["Normal"], [0, 0, 1], atol=1e-6)
    # Camera space (x right, y up, z forward): the normal faces the camera, along -z.
    assert np.allclose(passes["Denoising Normal"], [0, 0, -1], atol=1e-6)
    # Denoising Depth is the distance along the ray (Cycles 5.3's): sqrt(HEIGHT² + x² + y²) at the pixel's
    # centre, to the distance's spread over a pixel's footprint (0.29 m wide at 3 m: at most 3 %).
    centres = (np.arange(12) + 0.5) / 12 * 2 * HEIGHT * np.tan(np.radians(30)) - HEIGHT * np.tan(np.radians(30))
    distance = np.sqrt(HEIGHT**2 + centres[None, :] ** 2 + centres[:, None] ** 2)
    assert np.allclose(passes["Denoising Depth"][..., 0], distance, rtol=0.03)
    assert passes["Denoising Depth"].min() >= HEIGHT - 1e-5
    assert np.allclose(passes["Emission"], EMISSION, atol=1e-7)
    # Cycles' denoising albedo: the surface's albedo plus the light the camera sees on it directly.
    assert np.allclose(passes["Denoising Albedo"], np.add(ALBEDO, EMISSION), atol=1e-6)


def test_pixels_that_see_only_the_world_read_as_misses(device):
    # A 1.2 m square under the camera's 3.5 m wide view (0.29 m a pixel, samples spread ±0.75 px by the
    # filter): the corner pixels miss it in every sample, the central ones never do.
    with Renderer(plane_below_camera(0.6), device=device, data_passes=True) as r:
        render_progressive(r, samples=4)
        passes = r.film.passes()
    corner = (slice(0, 3), slice(0, 3))
    assert np.all(passes["Depth"][corner] == MISSED_DEPTH)
    assert np.all(passes["Normal"][corner] == 0.0)
    assert np.all(passes["Position"][corner] == 0.0)
    assert np.all(passes["Emission"][corner] == 0.0)  # the world is Cycles' Environment pass, not Emission
    assert np.allclose(passes["Denoising Albedo"][corner], WORLD, atol=1e-7)
    assert np.allclose(passes["Depth"][6, 6], HEIGHT, atol=1e-5)


def test_data_passes_leave_the_image_as_it_was(device):
    # Recording the first hit takes no random numbers and changes no path: the same bits with and without.
    scene = plane_below_camera(0.5)
    images = []
    for passes in (False, True):
        with Renderer(scene, device=device, max_bounces=3, data_passes=passes) as r:
            render_progressive(r, samples=6)
            images.append(r.film.rgba())
    assert np.array_equal(images[0], images[1])


def test_noise_and_sample_count_passes_are_the_films_statistics(device):
    scene = plane_below_camera(0.5)
    with Renderer(scene, device=device) as r:
        render_progressive(r, samples=5)
        passes = r.film.passes()
        variance = r.film.variance_of_mean()
    assert "Depth" not in passes  # no data passes were asked for
    assert np.array_equal(passes["Debug Sample Count"][..., 0], np.full((12, 12), 5.0, np.float32))
    assert np.allclose(passes["Noise"] ** 2, variance, rtol=1e-5)
    # The edge pixels, half on the square and half on the world, are noisy; the world alone is exact.
    assert passes["Noise"][0, 0].max() == 0.0
    assert passes["Noise"].max() > 0.0
