"""Memory: fifty renders in a row hold no more memory than one, and a GPU too small for a scene gives way to
the CPU with a message instead of failing the render."""

from __future__ import annotations

import dataclasses
import gc

import numpy as np
import pytest
import warp as wp

from addon.kernels import Renderer, render_progressive
from addon.kernels.render.renderer import create_renderer
from support.analytic_scenes import furnace


def host_rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def device_bytes(device: str) -> int:
    if wp.get_device(device).is_cuda:
        wp.synchronize_device(device)
        return wp.get_mempool_used_mem_current(device)
    gc.collect()
    return host_rss_bytes()


def test_fifty_renders_do_not_grow_memory(device):
    scene = dataclasses.replace(furnace(0.5, 1.0), width=256, height=256)
    film_bytes = 256 * 256 * 2 * 24  # the two float64 vec3 sums: what a leaked render would keep at least

    def one_render():
        with Renderer(scene, device=device, max_bounces=1) as r:
            render_progressive(r, samples=1)

    for _ in range(5):  # warm-up: kernel loading, allocator pools
        one_render()
    before = device_bytes(device)
    for _ in range(45):
        one_render()
    grown = device_bytes(device) - before
    print(f"\nMEASURED 45 renders on {device}: memory grew by {grown / 1e6:.2f} MB "
          f"(one film is {film_bytes / 1e6:.1f} MB)")
    # Leaking a quarter of a film per render would grow by 45/4 films; allow less than that.
    assert grown < 45 * film_bytes / 4, f"memory grew by {grown / 1e6:.1f} MB over 45 renders on {device}"


def test_gpu_out_of_memory_falls_back_to_the_cpu(device):
    if not wp.get_device(device).is_cuda:
        pytest.skip("needs a GPU to run out of")
    hogs = []
    try:
        for chunk in (1 << 30, 1 << 24, 1 << 16, 1 << 10):  # fill the GPU, coarse to fine
            while True:
                try:
                    hogs.append(wp.empty(chunk, dtype=wp.uint8, device=device))
                except RuntimeError:
                    break
        renderer, warning = create_renderer(furnace(0.5, 1.0, size=8), device, max_bounces=16)
    finally:
        hogs.clear()
        gc.collect()
    with renderer:
        assert renderer.device == "cpu"
        assert warning and "ran out of memory" in warning and "CPU" in warning, warning
        render_progressive(renderer, samples=16)
        # The furnace's 2 to within 5 %: some 20 standard errors of the mean of 8 x 8 pixels at 16 samples;
        # a renderer that drew nothing, or a black or doubled image, is far outside it.
        assert abs(renderer.film.mean().mean() / 2.0 - 1) < 0.05
    assert np.isfinite(renderer.film.mean()).all()
