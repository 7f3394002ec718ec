"""warptrace's renderer: Warp and numpy only, never bpy, so it runs and is tested without Blender.

    from addon.kernels import RenderOptions, Renderer, Scene, render_progressive
    renderer = Renderer(Scene.load_npz("cornell_box.npz"), device="cuda:0", max_bounces=8)
    render_progressive(renderer, samples=64)
    image = renderer.film.rgba()

The folders are the domains, each importing only those before it in this order (docs/architecture.md;
tests/test_architecture.py checks it): scene, sampling, geometry, lights, film, integrator, render. Three
modules at the root serve all of them: options.py (every tunable decision, one RenderOptions), runtime.py
(Warp set up once, CPU threads, device arrays) and portable.py (the CPU kernels shipped compiled).
"""

import warp as _wp

# Before anything initializes Warp (some declarations do): Blender's console is no place for its banner.
_wp.config.log_level = _wp.LOG_WARNING

from .options import RenderOptions  # noqa: E402
from .render.devices import describe_device, resolve_device  # noqa: E402
from .render.progressive import Outcome, Progress, render_progressive  # noqa: E402
from .render.renderer import Renderer  # noqa: E402
from .scene import DEFAULT_ALBEDO, Camera, Scene  # noqa: E402

__all__ = [
    "DEFAULT_ALBEDO", "Camera", "Outcome", "Progress", "RenderOptions", "Renderer", "Scene", "describe_device",
    "render_progressive", "resolve_device",
]
