"""Rendering through Blender itself (the bpy module): what F12 runs, written to a linear EXR and read back."""

from __future__ import annotations

import os

import numpy as np

from addon.engine import compat
from support.exr import read_exr


def render_to_exr(bpy, path: str, engine: str = "WARPTRACE") -> np.ndarray:
    """``bpy.ops.render.render(write_still=True)`` of the current scene with ``engine`` (warptrace unless told;
    Cycles as set up by support.cycles); (H, W, 4) top row first."""
    scene = bpy.context.scene
    if scene.render.engine != engine:  # setting it, even unchanged, frees Persistent Data
        scene.render.engine = engine
    compat.set_still_output(scene.render.image_settings, "OPEN_EXR", "32")
    scene.render.use_file_extension = False
    scene.render.filepath = path
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    assert os.path.exists(path), "the render wrote no image"
    ch = read_exr(path)
    return np.stack([ch[c] for c in "RGBA"], axis=-1)


PASS_CHANNELS = {"Depth": "Z", "Position": "XYZ", "Normal": "XYZ", "Emission": "RGB", "Denoising Albedo": "RGB",
                 "Denoising Normal": "XYZ", "Denoising Depth": "Z", "Debug Sample Count": "X", "Noise": "RGB"}
"""The channels of the passes besides the RGBA ones, in their order (Cycles' names)."""


def render_passes(bpy, path: str, engine: str = "WARPTRACE") -> dict[str, np.ndarray]:
    """F12 of the current scene with ``engine``, saved as a multilayer EXR at ``path``: pass name -> (H, W, C),
    top row first, channels in PASS_CHANNELS' order (RGBA for the others)."""
    scene = bpy.context.scene
    if scene.render.engine != engine:
        scene.render.engine = engine
    compat.set_still_output(scene.render.image_settings, "OPEN_EXR_MULTILAYER", "32")
    scene.render.use_file_extension = False
    scene.render.filepath = path
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    grouped: dict[str, list] = {}
    for name, pixels in read_exr(path).items():  # "<view layer>.<pass>.<channel>"
        layer_pass, _, channel = name.rpartition(".")
        grouped.setdefault(layer_pass.partition(".")[2] or layer_pass, []).append((channel, pixels))
    out = {}
    for name, channels in grouped.items():
        order = PASS_CHANNELS.get(name, "RGBA")
        out[name] = np.stack([p for _, p in sorted(channels, key=lambda cp: order.find(cp[0]))], axis=-1)
    return out


def open_blend(bpy, path: str, percentage: int = 100, samples: int | None = None, seed: int = 0):
    bpy.ops.wm.open_mainfile(filepath=path)
    scene = bpy.context.scene
    scene.render.resolution_percentage = percentage
    if samples is not None:
        scene.warptrace.samples = samples
    scene.warptrace.seed = seed
    scene.warptrace.device = "AUTO"
    return scene


def orthographic_stage(bpy, span: float, pixels: int):
    """The current (new) file's scene seen straight down by an orthographic camera over ``span`` x ``span``
    units around the origin, at ``pixels`` x ``pixels``, in a black world: the stage of the tests that compare
    emissive quads (or points) with Cycles without noise."""
    scene = bpy.context.scene
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = span
    cam.location = (0.0, 0.0, 10.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x = scene.render.resolution_y = pixels
    scene.render.resolution_percentage = 100
    scene.world = None
    return scene


def render_cycles_and_warptrace(bpy, folder, cycles_samples: int, samples: int, filter_type: str = "BOX",
                                filter_width: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The current scene rendered by Cycles (support.cycles, direct light only) and by warptrace (adaptive sampling
    off), both with the same pixel filter: their (H, W, 3) images, top row first."""
    from support.cycles import configure_cycles

    scene = bpy.context.scene
    configure_cycles(scene, samples=cycles_samples, bounces=0, seed=0, pixel_filter=filter_type,
                     filter_width=filter_width)
    cycles = render_to_exr(bpy, os.path.join(str(folder), "cycles.exr"), engine="CYCLES")[..., :3]
    scene.render.engine = "WARPTRACE"
    settings = scene.warptrace
    settings.samples, settings.max_bounces, settings.noise_threshold = samples, 0, 0.0
    settings.pixel_filter_type, settings.filter_width = filter_type, filter_width
    return cycles, render_to_exr(bpy, os.path.join(str(folder), "warptrace.exr"))[..., :3]
