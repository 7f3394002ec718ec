"""The viewport's sampling without Blender: Renderer.set_view (another camera and frame size, nothing uploaded
again) and InteractiveRender (coarse levels, then the full frame in sets of rows), checked against renders of
a fresh Renderer, which they must equal to the bit: the samples of a pixel do not depend on how they were
grouped into updates."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from addon.kernels import Renderer
from addon.kernels.options import InteractiveOptions
from addon.kernels.render.interactive import MAX_ROW_SETS, InteractiveRender, UpdateCost, resample_nearest
from support.analytic_scenes import look_at_camera, plane_under_point_lights

WIDTH, HEIGHT = 40, 24


def plane_scene():
    scene, _ = plane_under_point_lights(3, size=8)
    return scene


def moved_camera(aspect: float = WIDTH / HEIGHT):
    return look_at_camera((1.0, -6.0, 2.5), (0.5, -2.0, 0.0), fov_deg=40, aspect=aspect)


def fresh_render(scene, camera, width, height, samples, device):
    """film sums of a new Renderer of ``scene`` seen by ``camera`` at ``width`` x ``height``."""
    with Renderer(dataclasses.replace(scene, camera=camera, width=width, height=height), device=device,
                  max_bounces=4, seed=5) as r:
        r.add_samples(samples)
        return r.film.sum.numpy().copy(), r.film.rgba()


def test_set_view_keeps_the_upload_and_renders_as_a_new_renderer_would(device):
    scene = plane_scene()
    with Renderer(scene, device=device, max_bounces=4, seed=5) as r:
        geometry, materials = r.dscene.geometry, r.dscene.materials
        r.add_samples(2)
        assert r.set_view(moved_camera(), WIDTH, HEIGHT)
        assert r.dscene.geometry is geometry and r.dscene.materials is materials, "set_view uploaded again"
        assert (r.region[2], r.region[3]) == (WIDTH, HEIGHT) and int(r.film.counts.numpy().sum()) == 0
        r.add_samples(3)
        expected, _ = fresh_render(scene, moved_camera(), WIDTH, HEIGHT, 3, device)
        assert np.array_equal(r.film.sum.numpy(), expected)


def test_set_view_refuses_a_camera_that_needs_another_kernel(device):
    scene = plane_scene()
    with Renderer(scene, device=device, max_bounces=4, seed=5) as r:
        film = r.film
        ortho = dataclasses.replace(moved_camera(), projection="ORTHO", half_x=3.0, half_y=1.8)
        assert not r.set_view(ortho, WIDTH, HEIGHT)
        assert r.film is film and r.scene.camera.projection == "PERSP", "a refused view changed the renderer"


def test_interactive_render_goes_coarse_to_full_and_ends_as_a_render_of_its_samples(device):
    scene = plane_scene()
    with Renderer(scene, device=device, max_bounces=4, seed=5) as r:
        view = InteractiveRender(r, max_samples=5, options=InteractiveOptions(cpu_start_divider=4,
                                                                               cuda_start_divider=4))
        assert view.restart(moved_camera(), WIDTH, HEIGHT)
        sizes = []
        while not view.done:
            sizes.append(view.frame_size)
            view.update()
            image = view.image()
            assert image.shape == (view.frame_size[1], view.frame_size[0], 4)
        # One update at a quarter and at half the size (each a whole frame: the first level has no cost
        # measured yet, and the second is small), then the full frame.
        assert sizes[0] == (10, 6) and (20, 12) in sizes and sizes[-1] == (WIDTH, HEIGHT), sizes
        assert sizes == sorted(sizes), sizes
        expected, rgba = fresh_render(scene, moved_camera(), WIDTH, HEIGHT, 5, device)
        assert np.array_equal(r.film.sum.numpy(), expected)
        assert np.array_equal(view.image(), rgba)
        assert view.update() == 0.0 and view.full_samples == 5, "updates went on after the samples were done"


def test_row_sets_keep_an_update_short_and_show_the_coarser_image_where_unsampled(device):
    scene = plane_scene()
    # A budget no sample of a whole frame fits: every frame after the first is taken in the most row sets.
    tiny = InteractiveOptions(frame_seconds=1e-6, min_update_seconds=1e-6, cpu_start_divider=2,
                              cuda_start_divider=2)
    with Renderer(scene, device=device, max_bounces=4, seed=5) as r:
        view = InteractiveRender(r, max_samples=2, options=tiny)
        assert view.restart(moved_camera(), WIDTH, HEIGHT)
        view.update()  # the half-size frame, whole (no cost was measured yet)
        assert view.divider == 1 and view.row_sets == MAX_ROW_SETS, (view.divider, view.row_sets)
        view.update()  # rows 0, 16 of the full frame
        counts = r.film.counts.numpy().reshape(HEIGHT, WIDTH)
        first = np.arange(HEIGHT) % MAX_ROW_SETS == 0
        assert counts[first].min() == 1 and counts[~first].max() == 0
        image = view.image()
        assert np.array_equal(image[first], r.film.rgba()[first])
        _, half = fresh_render(scene, moved_camera(), WIDTH // 2, HEIGHT // 2, 1, device)
        assert np.array_equal(image[~first], resample_nearest(half, HEIGHT, WIDTH)[~first]), \
            "unsampled pixels do not show the half-size frame"
        assert np.all(image[..., :3].max(axis=-1) > 0), "an unsampled pixel shows black"
        while not view.done:
            view.update()
        expected, _ = fresh_render(scene, moved_camera(), WIDTH, HEIGHT, 2, device)
        assert np.array_equal(r.film.sum.numpy(), expected)


def test_update_cost_weighs_updates_by_their_size_and_forgets_old_ones():
    cost = UpdateCost(decay=0.5)
    assert not cost.known
    cost.add(1000, 0.004)  # 4 us a pixel sample, launching included
    cost.add(9000, 0.009)  # 1 us
    assert cost.per_pixel_sample() == pytest.approx((0.5 * 0.004 + 0.009) / (0.5 * 1000 + 9000))
    for _ in range(40):
        cost.add(2000, 0.004)
    assert cost.per_pixel_sample() == pytest.approx(2e-6, rel=1e-9)


def test_resample_nearest_takes_the_pixel_under_each_centre():
    image = np.arange(2 * 3, dtype=np.float32).reshape(2, 3, 1)
    out = resample_nearest(image, 4, 6)
    assert out.shape == (4, 6, 1)
    assert np.array_equal(out[..., 0], np.repeat(np.repeat(image[..., 0], 2, axis=0), 2, axis=1))
