"""Render passes: which a view layer asks for (Blender's own pass flags, as Cycles reads them, and warptrace's
``view_layer.warptrace`` for the rest), declaring them to Blender (``update_render_passes``: the Render Layers
node's sockets and the render result's passes) and writing them into the render result.

Names, channels and types are Cycles' (its add-on's engine.py lists them), so that a compositor set up for
Cycles finds the same sockets (the settings are properties.py's WarptraceViewLayerSettings). Noise is
warptrace's own: each pixel's standard error, from the film's variance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from . import compat


@dataclass(frozen=True)
class PassSpec:
    name: str
    channel_ids: str
    kind: str
    """Blender's pass type: 'COLOR', 'VECTOR' or 'VALUE'."""
    wanted: Callable
    """(scene, view_layer) -> whether this view layer asks for the pass."""
    data: bool = True
    """Whether the integrator gathers it (film/data_passes.py); False: from the film's statistics."""


def _ours(view_layer):
    return getattr(view_layer, "warptrace", None)


PASSES = (
    PassSpec("Depth", "Z", "VALUE", lambda s, v: v.use_pass_z),
    PassSpec("Position", "XYZ", "VECTOR", lambda s, v: v.use_pass_position),
    PassSpec("Normal", "XYZ", "VECTOR", lambda s, v: v.use_pass_normal),
    PassSpec("Emission", "RGB", "COLOR", lambda s, v: v.use_pass_emit),
    PassSpec("Debug Sample Count", "X", "VALUE", lambda s, v: _ours(v) and _ours(v).pass_debug_sample_count,
             data=False),
    PassSpec("Noise", "RGB", "COLOR", lambda s, v: _ours(v) and _ours(v).pass_noise, data=False),
    PassSpec("Noisy Image", "RGBA", "COLOR", lambda s, v: s.warptrace.use_denoising, data=False),
    PassSpec("Denoising Albedo", "RGB", "COLOR", lambda s, v: _ours(v) and _ours(v).denoising_store_passes),
    PassSpec("Denoising Normal", "XYZ", "VECTOR", lambda s, v: _ours(v) and _ours(v).denoising_store_passes),
    PassSpec("Denoising Depth", "Z", "VALUE", lambda s, v: _ours(v) and _ours(v).denoising_store_passes),
)
"""Every pass warptrace writes besides Combined, in Cycles' order."""


def requested_passes(scene, view_layer) -> list[PassSpec]:
    """The passes besides Combined that ``view_layer`` of ``scene`` asks for."""
    return [p for p in PASSES if p.wanted(scene, view_layer)]


def needs_data_passes(scene, view_layer) -> bool:
    """Whether the integrator must record first hits: a data pass is asked for, or the denoiser needs its
    albedo and normal."""
    return scene.warptrace.use_denoising or any(p.data for p in requested_passes(scene, view_layer))


def register_passes(engine, scene, view_layer) -> None:
    """``RenderEngine.update_render_passes``: Combined and the passes ``view_layer`` asks for."""
    engine.register_pass(scene, view_layer, "Combined", 4, "RGBA", "COLOR")
    for p in requested_passes(scene, view_layer):
        engine.register_pass(scene, view_layer, p.name, len(p.channel_ids), p.channel_ids, p.kind)


def write_passes(layer, images: dict) -> None:
    """Each image of ``images`` (pass name -> (H, W, C) float32, row 0 at the bottom) into the render result
    ``layer``'s pass of that name, where the layer has it."""
    for render_pass in layer.passes:
        image = images.get(render_pass.name)
        if image is not None and render_pass.name != "Combined":
            compat.write_pass(render_pass, image[..., :render_pass.channels])

