"""warptrace's renderer: Warp and numpy only, never bpy, so it runs and is tested without Blender.

    from addon.kernels import Scene, Renderer, render_progressive
    renderer = Renderer(Scene.load_npz("cornell_box.npz"), device="cuda:0", max_bounces=8)
    render_progressive(renderer, samples=64)
    image = renderer.film.rgba()
"""

from .device import describe_device, resolve_device
from .progressive import Outcome, Progress, render_progressive
from .renderer import Renderer
from .scene import DEFAULT_ALBEDO, Camera, Scene

__all__ = [
    "DEFAULT_ALBEDO", "Camera", "Outcome", "Progress", "Renderer", "Scene", "describe_device",
    "render_progressive", "resolve_device",
]
