"""Point clouds as spheres (geometry/points.py) against exact answers: emissive spheres seen head-on cover
exactly their disks, a camera inside a sphere sees the closed furnace's Le / (1 - ρ) (the inside hit and its
offsets leak nothing), and a sphere between a point light and a plane casts an umbra of exactly nothing while
the plane around it keeps Lambert's irradiance; bad points are dropped with a warning."""

from __future__ import annotations

import dataclasses

import numpy as np

from addon.kernels import Camera, Renderer, Scene, render_progressive
from addon.kernels.integrator.features import features_of
from addon.kernels.scene import Film, Points, sanitize_scene
from support.analytic_scenes import PIXEL_POINTS, look_at_camera, plane_hits, plane_under_point_lights
from support.stats import z_against_exact, z_critical

SIZE = 32


def emissive_spheres() -> tuple[Scene, np.ndarray]:
    """Three spheres (radii 0.3, 0.12 and 0.02: a few pixels, one below a pixel) of radiance 2 in a black world,
    seen by an orthographic camera over [-1, 1]²: each pixel's exact value is 2 x the part of it their disks
    cover (computed here on a 64 x 64 grid of points a pixel)."""
    centres = np.array([[-0.4, 0.3, 0.0], [0.5, -0.2, 0.4], [0.1, -0.6, -0.3]], np.float32)
    radius = np.array([0.3, 0.12, 0.02], np.float32)
    m = np.eye(4)
    m[2, 3] = 5.0
    scene = Scene(width=SIZE, height=SIZE, camera=Camera(to_world=m, projection="ORTHO", half_x=1.0, half_y=1.0),
                  film=Film(filter_type="BOX", filter_width=1.0), vertices=np.zeros((0, 3)),
                  triangles=np.zeros((0, 3)), triangle_material=np.zeros(0), material_albedo=[[0.0] * 3],
                  material_emission=[[2.0] * 3],
                  points=Points(centres, radius, np.zeros(3, np.int32), np.zeros(3, np.int32)))
    k = 64
    c = (np.arange(SIZE * k) + 0.5) / (SIZE * k) * 2 - 1
    x, y = np.meshgrid(c, c)
    inside = np.zeros_like(x, bool)
    for (cx, cy, _), r in zip(centres, radius):
        inside |= (x - cx) ** 2 + (y - cy) ** 2 < r * r
    return scene, 2.0 * inside.reshape(SIZE, k, SIZE, k).mean(axis=(1, 3))


def test_emissive_spheres_cover_their_disks(device):
    scene, expected = emissive_spheres()
    assert features_of(scene).points
    with Renderer(scene, device=device, max_bounces=0, seed=1) as r:
        render_progressive(r, samples=256)
        mean, var = r.film.mean(), r.film.variance_of_mean()
    z = z_against_exact(mean[..., :1], var[..., :1], expected.mean())
    crit = z_critical(1)
    print(f"\nMEASURED emissive spheres on {device}: covered area {mean[..., 0].mean() / expected.mean() - 1:+.4f} "
          f"relative to the exact, z {float(z[0]):.2f} (threshold {crit:.2f})")
    assert abs(float(z[0])) < crit
    # Pixels wholly inside or outside every disk are exact: no sample misses, none strays.
    whole = (expected == 0.0) | (expected == 2.0)
    assert np.abs(mean[..., 0] - expected)[whole].max() == 0.0


def test_inside_a_sphere_is_a_furnace(device):
    """The camera at the centre of a sphere of albedo ρ and emission Le: Le (1 - ρ^(N+1)) / (1 - ρ) after N
    bounces, in every pixel (each path's weight is exactly that: cosine sampling's weight is ρ)."""
    rho, le, bounces = 0.5, 1.0, 6
    scene = Scene(width=8, height=8, camera=look_at_camera((0, 0, 0), (1, 0.2, 0.1), fov_deg=90),
                  vertices=np.zeros((0, 3)), triangles=np.zeros((0, 3)), triangle_material=np.zeros(0),
                  material_albedo=[[rho] * 3], material_emission=[[le] * 3],
                  points=Points(np.array([[0.3, -0.2, 0.1]], np.float32), np.array([1e3], np.float32),
                                np.zeros(1, np.int32), np.zeros(1, np.int32)))
    with Renderer(scene, device=device, max_bounces=bounces, seed=2) as r:
        render_progressive(r, samples=256)
        mean, var = r.film.mean(), r.film.variance_of_mean()
    exact = le * (1 - rho ** (bounces + 1)) / (1 - rho)
    # Russian roulette (from bounce 4) reweights paths, so the estimate is exact in expectation only: z-test.
    z = z_against_exact(mean, var, exact)
    crit = z_critical(3)
    print(f"\nMEASURED furnace inside a sphere of radius 1e3 on {device}: image {mean.mean() / exact - 1:+.4f} "
          f"relative, z {np.abs(z).max():.2f} (threshold {crit:.2f})")
    assert np.all(np.isfinite(mean)) and np.abs(z).max() < crit


def test_a_sphere_shadows_the_plane(device):
    """One point light of radius 0 over the lit plane and a sphere of radius 0.15 halfway between it and the
    plane point at the view's centre: the
    exact image is Lambert's irradiance at each of a pixel's sub-pixel points whose segment to the light misses
    the sphere (averaged over the pixel, as the plane's own test does), z-tested per region; the umbra, where
    every sub-pixel point is shadowed, is exactly black."""
    scene, _ = plane_under_point_lights(1)
    light = scene.lights.position[0].astype(np.float64)
    intensity = scene.lights.radiance[0].astype(np.float64)
    centre, radius = 0.5 * (light + np.array([0.0, -3.0, 0.0])), 0.15  # halfway to the view's centre
    scene = dataclasses.replace(scene, points=Points(centre[None].astype(np.float32), np.array([radius], np.float32),
                                                     np.zeros(1, np.int32), np.zeros(1, np.int32)))
    hits = plane_hits(scene.camera, scene.width).reshape(-1, 3)
    seg = light - hits
    t = np.clip(np.einsum("ij,ij->i", centre - hits, seg) / np.einsum("ij,ij->i", seg, seg), 0.0, 1.0)
    visible = np.linalg.norm(hits + t[:, None] * seg - centre, axis=1) > radius
    d2 = np.einsum("ij,ij->i", seg, seg)
    e = intensity[None] * (seg[:, 2] / np.sqrt(d2) / d2 * visible)[:, None]
    k = PIXEL_POINTS
    expected = (0.5 / np.pi) * e.reshape(scene.height, k, scene.width, k, 3).mean(axis=(1, 3))
    shadowed = ~visible.reshape(scene.height, k, scene.width, k).any(axis=(1, 3))
    # Pixels whose neighbours are wholly shadowed too: the sub-pixel points do not reach a pixel's very edge.
    umbra = shadowed.copy()
    umbra[1:-1, 1:-1] = np.all([np.roll(np.roll(shadowed, dy, 0), dx, 1)[1:-1, 1:-1]
                                for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
    umbra[[0, -1], :] = umbra[:, [0, -1]] = False
    with Renderer(scene, device=device, max_bounces=1, seed=3) as r:
        render_progressive(r, samples=256)
        mean, var = r.film.mean(), r.film.variance_of_mean()
    assert umbra.sum() >= 4, umbra.sum()
    assert np.all(mean[umbra] == 0.0), "light leaks through the sphere"
    # The camera sees the sphere itself where its sub-pixel rays cross it: those pixels are left out.
    eye = scene.camera.to_world[:3, 3]
    ray = hits - eye
    s = np.clip(np.einsum("j,ij->i", centre - eye, ray) / np.einsum("ij,ij->i", ray, ray), 0.0, 1.0)
    seen = np.linalg.norm(eye + s[:, None] * ray - centre, axis=1) < radius * 1.01
    plane = ~seen.reshape(scene.height, k, scene.width, k).any(axis=(1, 3))
    n = plane.sum()
    z = (mean[plane].mean(axis=0) - expected[plane].mean(axis=0)) / np.sqrt(var[plane].sum(axis=0) / n**2)
    crit = z_critical(3)
    print(f"\nMEASURED sphere shadow on {device}: {umbra.sum()} umbra pixels black; the {n} pixels of the plane "
          f"{(mean[plane].mean() / expected[plane].mean() - 1) * 100:+.3f} % vs exact, |z| {np.abs(z).max():.2f} "
          f"(threshold {crit:.2f})")
    assert np.abs(z).max() < crit


def test_bad_points_are_dropped_with_a_warning():
    scene, _ = emissive_spheres()
    pts = scene.points
    bad = Points(np.vstack([pts.centres, [[np.nan, 0, 0], [0.2, 0.2, 0.2]]]).astype(np.float32),
                 np.r_[pts.radius, 0.1, 0.0].astype(np.float32), np.zeros(5, np.int32), np.zeros(5, np.int32))
    clean, warnings = sanitize_scene(dataclasses.replace(scene, points=bad, object_names=["cloud"]))
    assert len(clean.points) == 3
    assert any("1 points with a NaN or infinite position or radius were dropped (objects: cloud)" in w
               for w in warnings), warnings
    assert any("1 points with a radius of 0 or less were dropped" in w for w in warnings), warnings
