"""The renderer without Blender: determinism, progressive stop, odd scenes, exact answers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import warp as wp

from addon.kernels import Renderer, Scene, render_progressive
from support.analytic_scenes import furnace, look_at_camera, plane_under_point_lights, uv_sphere
from support.stats import z_against_exact, z_critical


def test_same_seed_same_image_whatever_the_passes(device):
    scene = furnace(0.7, 1.0, size=8)
    with Renderer(scene, device=device, max_bounces=8, seed=3) as a:
        a.add_samples(12)
        one_pass = a.film.sum.numpy().copy()
    with Renderer(scene, device=device, max_bounces=8, seed=3) as b:
        for n in (1, 4, 7):
            b.add_samples(n)
        assert np.array_equal(b.film.sum.numpy(), one_pass), "pass grouping changed the image"
    with Renderer(scene, device=device, max_bounces=8, seed=4) as c:
        c.add_samples(12)
        assert not np.array_equal(c.film.sum.numpy(), one_pass), "the seed has no effect"


def test_stop_keeps_the_partial_image(device):
    calls = []

    def stop_after_two_checks():
        calls.append(1)
        return len(calls) > 2

    updates = []
    with Renderer(furnace(0.5, 1.0, size=8), device=device, max_bounces=16) as r:
        outcome = render_progressive(r, samples=10**6, should_stop=stop_after_two_checks,
                                     on_update=updates.append)
        image = r.film.rgba()
    assert outcome.stopped_by == "cancel"
    assert 0 < outcome.samples_done < 10**6
    assert updates and updates[-1].samples_done == outcome.samples_done, "the final image was not delivered"
    assert np.all(np.isfinite(image)) and np.all(image[..., 3] == 1.0)
    # The furnace's 2 from the samples taken before the stop: within 5 %, many standard errors of an 8 x 8
    # image's mean after a pass (a path's radiance here varies by about 0.5 around 2).
    assert abs(image[..., :3].mean() - 2.0) < 0.1


def test_time_limit_stops_the_render(device):
    with Renderer(furnace(0.5, 1.0, size=8), device=device, max_bounces=16) as r:
        outcome = render_progressive(r, samples=10**9, time_limit=0.5)
    assert outcome.stopped_by == "time_limit"
    assert outcome.seconds < 0.5 + 1.0  # at most one pass (about 0.25 s) past the limit, plus slack for CI


def test_empty_scene_shows_the_world_exactly(device):
    scene = Scene(width=5, height=3, camera=look_at_camera((0, 0, 0), (0, 1, 0)), vertices=np.zeros((0, 3)),
                  triangles=np.zeros((0, 3)), triangle_material=np.zeros(0), material_albedo=np.zeros((0, 3)),
                  material_emission=np.zeros((0, 3)), world_radiance=[0.25, 0.5, 1.0])
    with Renderer(scene, device=device) as r:
        render_progressive(r, samples=4)
        assert np.array_equal(r.film.mean(), np.broadcast_to([0.25, 0.5, 1.0], (3, 5, 3)))


def test_convex_object_under_uniform_world_is_rho_times_world(device):
    # One bounce off a convex object sees only the world: L = ρ Lw on every visible point, exactly.
    v, t = uv_sphere(1.0, 16, 32)
    rho, lw = 0.6, 2.0
    scene = Scene(width=16, height=16, camera=look_at_camera((0, -3, 0), (0, 0, 0), fov_deg=25), vertices=v,
                  triangles=t, triangle_material=np.zeros(len(t)), material_albedo=[[rho] * 3],
                  material_emission=[[0, 0, 0]], world_radiance=[lw] * 3)
    with Renderer(scene, device=device, max_bounces=4) as r:
        render_progressive(r, samples=16)
        centre = r.film.mean()[6:10, 6:10]
    assert np.allclose(centre, rho * lw, rtol=1e-5), centre.mean()


def test_bad_geometry_is_dropped_with_a_warning_and_no_nan(device):
    scene = furnace(0.5, 1.0, size=8)
    v = scene.vertices.copy()
    t = scene.triangles
    extra_v = np.array([[np.nan, 0, 0], [0, 0, 0], [0, 0, 0], [1, 1, 1]], np.float32)
    base = len(v)
    extra_t = np.array([[base, base + 1, base + 2], [base + 1, base + 2, base + 3], [base + 1, base + 1, base + 3]])
    scene = Scene(width=8, height=8, camera=scene.camera, vertices=np.vstack([v, extra_v]),
                  triangles=np.vstack([t, extra_t]),
                  triangle_material=np.zeros(len(t) + 3), material_albedo=[[1.5, 0.5, -0.1]],
                  material_emission=[[1, 1, 1]],
                  triangle_object=np.r_[np.zeros(len(t)), np.ones(3)], object_names=["Sphere", "Broken"],
                  material_names=["Hot"])
    with Renderer(scene, device=device, max_bounces=4) as r:
        render_progressive(r, samples=4)
        assert np.all(np.isfinite(r.film.mean()))
        assert r.scene.num_triangles == len(t)
        text = " ".join(r.warnings)
    assert "NaN" in text and "Broken" in text, r.warnings
    assert "degenerate" in text, r.warnings
    assert "clamped" in text and "Hot" in text, r.warnings


def test_full_frame_emitter_is_exact(device):
    # An emissive quad filling the frame: every pixel is exactly Le, with zero variance.
    le = [3.0, 2.0, 0.5]
    v = np.array([[-10, 5, -10], [10, 5, -10], [10, 5, 10], [-10, 5, 10]], np.float32)
    scene = Scene(width=6, height=4, camera=look_at_camera((0, 0, 0), (0, 1, 0), fov_deg=60, aspect=1.5),
                  vertices=v, triangles=[[0, 1, 2], [0, 2, 3]], triangle_material=[0, 0],
                  material_albedo=[[0.5] * 3], material_emission=[le])
    with Renderer(scene, device=device, max_bounces=0) as r:
        render_progressive(r, samples=8)
        mean, var = r.film.mean(), r.film.variance_of_mean()
    z = z_against_exact(mean, var, le)
    assert np.all(np.abs(z) < z_critical(3)), z
    assert np.allclose(var, 0.0, atol=1e-12)


def test_nothing_emits_renders_black_at_once(device):
    scene = furnace(0.5, 0.0, size=16)  # albedo, no emission, black world
    with Renderer(scene, device=device, max_bounces=8) as r:
        outcome = render_progressive(r, samples=1 << 20)
        assert r.nothing_emits and outcome.samples_done == 1 << 20
        assert np.all(r.film.rgba()[..., :3] == 0) and np.all(r.film.rgba()[..., 3] == 1)
    assert outcome.seconds < 5.0


def test_cuda_launch_changes_speed_not_image(device):
    """A launch that caps the registers (options.CudaLaunch: spills to local memory) computes the same
    arithmetic, so the same image. (A CPU builds one kernel whatever the launch: nothing to compare there.)"""
    from addon.kernels.options import DEFAULT_CUDA_LAUNCH, DEFAULT_OPTIONS, CudaLaunch

    if not wp.get_device(device).is_cuda:
        pytest.skip("a CPU builds one kernel whatever the launch")
    scene, _ = plane_under_point_lights(12, size=16)
    images = []
    for launch in (DEFAULT_CUDA_LAUNCH, CudaLaunch(128, 5)):
        options = dataclasses.replace(DEFAULT_OPTIONS, cuda_launch=launch)
        with Renderer(scene, device=device, max_bounces=6, seed=1, options=options) as r:
            r.add_samples(8)
            images.append(r.film.sum.numpy().copy())
            assert r.cuda_launch == launch
    assert np.allclose(images[0], images[1], rtol=1e-5, atol=1e-6), np.abs(images[0] - images[1]).max()


def test_zero_and_non_finite_vertex_normals_shade_with_the_triangles_own(device):
    """A zero vertex normal (a flat object among smooth ones) and a NaN one (sanitized to zero) shade the plane
    under point lights as no normals at all: same seed, the same image. Tilted normals change it (so the
    normals are read) by far more than the noise."""
    scene, _ = plane_under_point_lights(3, size=12)
    images = {}
    normals = {"none": None, "zero": np.zeros((4, 3), np.float32),
               "nan": np.array([[np.nan, 0, 1], [0, 0, 0], [0, np.inf, 0], [0, 0, 0]], np.float32),
               "tilted": np.tile(np.array([0.6, 0.0, 0.8], np.float32), (4, 1))}
    for name, n in normals.items():
        scene.vertex_normals = n
        with Renderer(scene, device=device, max_bounces=1, seed=5) as r:
            assert r.features.smooth_normals == (n is not None)
            r.add_samples(16)
            images[name] = (r.film.mean(), r.film.variance_of_mean())
    (flat, flat_var), (zero, _), (nan, _), (tilted, tilted_var) = (images[k] for k in normals)
    np.testing.assert_array_equal(zero, flat)
    np.testing.assert_array_equal(nan, flat)
    # The standard error of each image mean: pixels independent, its three channels at worst fully correlated
    # (a factor 3 on the variance of their sum).
    z = (tilted.mean() - flat.mean()) / np.sqrt((tilted_var.sum() + flat_var.sum()) / tilted_var.size ** 2 * 3)
    assert abs(z) > 10, z


def test_overflowing_samples_are_counted_and_kept_off_the_film(device):
    """A furnace whose emission (3e38) is finite but whose paths overflow float32 (3e38 plus half of it again
    is past the largest float, 3.4e38): each such sample counts as black and is counted, and the film, its
    estimates and its variance stay finite."""
    with Renderer(furnace(0.5, 3e38, size=4), device=device, max_bounces=4) as r:
        r.add_samples(4)
        bad = r.film.num_bad_samples()
        assert bad > 0, "no sample was counted as non-finite"
        assert bad <= 4 * 16
        for what, values in (("rgba", r.film.rgba()), ("mean", r.film.mean()),
                             ("variance", r.film.variance_of_mean())):
            assert np.all(np.isfinite(values)), f"the film's {what} is not finite"
    print(f"\nMEASURED overflowing furnace on {device}: {bad} of 64 samples counted as non-finite, film finite")


def test_absurd_emission_is_warned_and_rendered_as_set():
    """Emission of 1e30 (a typo for 1e3, or a unit mistake) renders as set, as in Cycles, but is named in one
    warning; a light alike; an ordinary bright emitter (1e6) is not warned about."""
    from addon.kernels.scene import sanitize_scene

    scene, _ = plane_under_point_lights(2)
    scene = dataclasses.replace(scene, material_emission=np.array([[1e30, 1e30, 1e30]], np.float32),
                                material_names=["typo"])
    scene.lights.radiance[0] = 1e6
    scene.lights.radiance[1] = 1e31
    clean, warnings = sanitize_scene(scene)
    assert clean.material_emission[0, 0] == np.float32(1e30)
    assert [w for w in warnings if "emission above 1e+12" in w and "(materials: typo)" in w], warnings
    assert [w for w in warnings if w.startswith("1 light(s) brighter") and "(Point.1)" in w], warnings


def test_rgba_is_the_films_mean_and_coverage(device):
    """The pass Blender receives (film.rgba) holds each pixel's mean radiance (film.mean) and, with a
    transparent film, its coverage (film.alpha), both as float32 of the same float64 estimates: exactly."""
    v, t = uv_sphere(1.0, 8, 16)
    for transparent in (False, True):
        scene = Scene(width=12, height=8, camera=look_at_camera((0, -4, 0), (0, 0, 0), fov_deg=40, aspect=1.5),
                      vertices=v, triangles=t, triangle_material=np.zeros(len(t)), material_albedo=[[0.5] * 3],
                      material_emission=[[0.2, 0.4, 0.8]], world_radiance=[0.1, 0.1, 0.1])
        scene.film.transparent = transparent
        with Renderer(scene, device=device, max_bounces=2, seed=7) as r:
            r.add_samples(5)
            rgba, mean, alpha = r.film.rgba(), r.film.mean(), r.film.alpha()
        np.testing.assert_array_equal(rgba[..., :3], mean.astype(np.float32))
        np.testing.assert_array_equal(rgba[..., 3], alpha.astype(np.float32) if transparent else 1.0)
        if transparent:
            assert 0 < alpha.mean() < 1, "the sphere covers part of the frame"


QUIET_START = r"""
import os, sys
sys.path.insert(0, ROOT)
from addon.kernels.runtime import NO_CUDA_DRIVER, init_warp, without_line
init_warp()
without_line("drop me", lambda: os.write(2, b"keep this line\nplease drop me\n"))
print("started")
"""


def test_a_start_without_a_gpu_says_nothing_of_cuda():
    """Warp's native notice that a machine has no CUDA driver (printed on every start of a CPU-only machine,
    where rendering on the CPU is what should happen) is dropped; anything else native code writes to stderr
    while Warp starts is kept."""
    import subprocess
    import sys

    from tests.conftest import ROOT

    proc = subprocess.run([sys.executable, "-c", QUIET_START.replace("ROOT", repr(ROOT))], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and "started" in proc.stdout, proc.stderr
    assert "CUDA driver" not in proc.stderr, proc.stderr
    assert "keep this line" in proc.stderr and "drop me" not in proc.stderr, proc.stderr


def test_a_stop_in_the_middle_of_a_pass_keeps_the_slices_done():
    """A pass on the CPU is cut into slices (options.cpu_slice_pixels); a stop that comes while it runs leaves
    the slices not yet started out (Esc within a slice's time at any resolution). The slices done hold exactly
    the samples a whole pass gives them; the others none; the image is finite."""
    import dataclasses as dc

    from addon.kernels.options import DEFAULT_OPTIONS

    v, t = uv_sphere(1.0, 16, 32)
    scene = Scene(width=64, height=64, camera=look_at_camera((0, -3, 0), (0, 0, 0), fov_deg=40), vertices=v,
                  triangles=t, triangle_material=np.zeros(len(t)), material_albedo=[[0.6] * 3],
                  material_emission=[[0, 0, 0]], world_radiance=[1.0] * 3)
    options = dc.replace(DEFAULT_OPTIONS, cpu_slice_pixels=1024)  # 4 slices of 16 rows
    with Renderer(scene, device="cpu", threads=1, options=options) as whole:
        assert whole.add_samples(1)  # the progressive loop's first pass is one sample (it measures the speed)
        full = whole.film.mean()
    calls = []

    def stop_after_two_slices():
        calls.append(1)
        return len(calls) > 2  # the loop's check before the pass, then one between slices: 1 and 2 run

    with Renderer(scene, device="cpu", threads=1, options=options) as r:
        outcome = render_progressive(r, samples=2, should_stop=stop_after_two_slices)
        counts = r.film.pixel_samples()
        partial = r.film.mean()
        assert np.all(np.isfinite(r.film.rgba()))
    assert outcome.stopped_by == "cancel" and outcome.samples_done == 0
    assert np.array_equal(counts[:32], np.full((32, 64), 1)) and np.all(counts[32:] == 0)
    assert np.array_equal(partial[:32], full[:32])
