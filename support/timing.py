"""One timed render of a numpy scene, as tools/render_npz.py and the benchmarks report it."""

from __future__ import annotations

import time

import numpy as np

from addon.kernels import Renderer, RenderOptions, Scene, describe_device, render_progressive
from addon.kernels.options import DEFAULT_OPTIONS


def bench(scene: Scene, device: str, samples: int, bounces: int, seed: int = 0, pattern: str = "SOBOL_BURLEY",
          options: RenderOptions = DEFAULT_OPTIONS, noise_threshold: float = 0.0) -> tuple[dict, np.ndarray]:
    """Speed figures of one render (and its (H, W, 3) image, row 0 at the bottom)."""
    t0 = time.perf_counter()
    renderer = Renderer(scene, device=device, max_bounces=bounces, seed=seed, pattern=pattern, options=options)
    t_setup = time.perf_counter() - t0
    with renderer:
        t0 = time.perf_counter()
        renderer.add_samples(1)  # warm-up: first launch
        t_first = time.perf_counter() - t0
        rays0 = renderer.film.num_rays()
        t0 = time.perf_counter()
        outcome = render_progressive(renderer, samples + 1, noise_threshold=noise_threshold)
        seconds = time.perf_counter() - t0
        done = outcome.samples_done - 1
        image = renderer.film.mean()
        rays = renderer.film.num_rays() - rays0
        mean_spp = float(renderer.film.pixel_samples().mean()) - 1
    pixels = scene.width * scene.height
    return {
        "device": device, "device_name": describe_device(device), "pattern": pattern,
        "cuda_launch": str(options.launch_for(device)),
        "width": scene.width, "height": scene.height,
        "triangles": int(scene.num_triangles), "bounces": bounces, "samples": done,
        "setup_s": round(t_setup, 4), "first_pass_s": round(t_first, 4), "render_s": round(seconds, 4),
        "msamples_per_s": round(pixels * mean_spp / seconds / 1e6, 3), "grays_per_s": round(rays / seconds / 1e9, 4),
        "rays_per_sample": round(rays / max(pixels * mean_spp, 1), 3), "image_mean": image.mean(axis=(0, 1)).tolist(),
        "finite": bool(np.all(np.isfinite(image))), "noise_threshold": noise_threshold,
        "mean_pixel_samples": round(mean_spp, 1), "stopped_by": outcome.stopped_by,
    }, image
