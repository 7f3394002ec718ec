"""The world's Environment Texture against Cycles: an empty scene seen by a wide camera shows the environment
itself in every pixel, which both renderers compute without noise (camera rays only), so the mapping of
directions to the image (equirectangular coordinates, the Mapping node's rotation, Strength and a Mix with a
colour) is compared pixel by pixel; then what warptrace makes of odd worlds."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("bpy")

import numpy as np  # noqa: E402

from support.blender import render_cycles_and_warptrace  # noqa: E402
from tests.test_blender_shader_graph import node  # noqa: E402

SIZE = 48
TYPICAL, WORST = 2e-3, 1e-2
"""Relative to the image's brightest pixel. The sky is a smooth field (16 x 8 texels, Linear), so a pixel's
value changes little across Cycles' sample spread (about ±0.1 px with a 0.01 px box: test_blender_textures.py);
where two texels' bilinear pieces meet, the spread averages a bend: a few pixels up to a pixel's change
across 0.1 px times the slopes' difference, 5e-3 here. A wrong convention fails by far: u's sign flipped gives a
99th percentile of 0.84."""


def sky_image(bpy, width=16, height=8):
    img = bpy.data.images.new("sky", width, height, float_buffer=True)
    v = (np.arange(height) + 0.5) / height
    u = (np.arange(width) + 0.5) / width
    px = np.zeros((height, width, 4), np.float32)
    px[..., 0] = 0.2 + 0.8 * v[:, None]                         # brighter towards the zenith
    px[..., 1] = 0.5 + 0.4 * np.sin(2 * np.pi * u)[None, :]     # around the horizon
    px[..., 2] = 0.3 + 0.3 * np.cos(3 * np.pi * v)[:, None] * np.cos(2 * np.pi * u)[None, :]
    px[..., 3] = 1.0
    img.pixels.foreach_set(px.reshape(-1))
    img.pack()
    return img


def environment_world(bpy, rotation=(math.radians(30), 0.0, math.radians(90)), strength=2.0):
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    nt = world.node_tree
    nt.nodes.clear()
    coords = node(nt, "ShaderNodeTexCoord")
    mapping = node(nt, "ShaderNodeMapping", vector_type="POINT",
                   inputs={"Vector": coords.outputs["Generated"], "Rotation": rotation})
    env = node(nt, "ShaderNodeTexEnvironment", interpolation="Linear")
    env.image = sky_image(bpy)
    nt.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    mix = node(nt, "ShaderNodeMix", data_type="RGBA", blend_type="MIX",
               inputs={"Factor_Float": 0.25, "A_Color": env.outputs["Color"], "B_Color": (0.1, 0.2, 0.9, 1.0)})
    background = node(nt, "ShaderNodeBackground", inputs={"Strength": strength})
    nt.links.new(next(s for s in mix.outputs if s.identifier == "Result_Color"), background.inputs["Color"])
    nt.links.new(background.outputs[0], node(nt, "ShaderNodeOutputWorld").inputs["Surface"])
    return world


def sky_scene(bpy):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.lens = 12.0  # a wide view: about 113 degrees across
    cam.rotation_euler = (math.radians(70), 0.0, math.radians(20))
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.world = environment_world(bpy)
    return scene


def test_environment_texture_matches_cycles(bpy_addon, tmp_path):
    bpy = bpy_addon
    sky_scene(bpy)
    cycles, ours = render_cycles_and_warptrace(bpy, tmp_path, 64, 4, "BOX", 0.01)
    err = np.abs(ours - cycles) / cycles.max()
    print(f"\nMEASURED environment vs Cycles, per pixel relative to the brightest: median {np.median(err):.1e}, "
          f"99th percentile {np.percentile(err, 99):.1e}, max {err.max():.1e}")
    assert cycles.std() > 0.05, "Cycles' sky is uniform: the scene is not what the test means"
    assert np.median(err) < 1e-4 and np.percentile(err, 99) < TYPICAL and err.max() < WORST
