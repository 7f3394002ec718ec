"""The speed-versus-error benchmark's scenes (``make bench``), each built here with bpy 5.3:

- ``cornell``: the Cornell box (blend_scenes/cornell_box.blend);
- ``sun_room``: a closed room lit through a window by a sun and by a small sphere light inside (hard
  indirect light: most of the image is lit by light that bounced);
- ``million``: over a million triangles (a subdivided sphere and a displaced ground) under an area light;
- ``instanced``: 2,500 instances of a 5,000-triangle mesh;
- ``many_lights``: 225 point lights and 7,200 emissive triangles (the fidelity scene lights_many).

    .venv/bin/python blend_scenes/bench/build_bench_scenes.py [NAME ...]        (writes the .blend files)

Every light here maps exactly to Mitsuba 3 as well (benchmarks/mitsuba_scene.py): suns of angle 0,
soft-falloff point lights, rectangle area lights, mesh emitters.
"""

from __future__ import annotations

import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
SCENES_DIR = os.path.dirname(HERE)
sys.path.insert(0, SCENES_DIR)
import builders  # noqa: E402
from fidelity import build_fidelity_scenes as fidelity  # noqa: E402

SIZE = 96


def _finish(scene, bounces: int = 7) -> None:
    """``bounces``: Cycles' Max Bounces, Total and Diffuse."""
    for ob in scene.objects:
        if ob.type == "LIGHT" and ob.data.type == "AREA":
            # Mitsuba cannot hide one emitter from the camera (Blender's new lights are): make them visible.
            ob.visible_camera = True
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    # A 1-pixel box filter: the one filter all three renderers have (Mitsuba has no Blackman-Harris).
    builders.warptrace_settings(scene, samples=64, max_bounces=bounces, diffuse_bounces=bounces,
                                pixel_filter_type="BOX", filter_width=1.0)


def cornell():
    bpy.ops.wm.open_mainfile(filepath=os.path.join(SCENES_DIR, "cornell_box.blend"))
    _finish(bpy.context.scene)


def sun_room():
    scene = builders.empty_scene(SIZE, SIZE)
    white = builders.material("Walls", "diffuse", (0.75, 0.72, 0.68))
    # A 6 x 6 x 3 m room; the right wall (x = 3) has a 1.6 x 1.2 m window.
    builders.mesh_object("Floor", [(-3, -3, 0), (3, -3, 0), (3, 3, 0), (-3, 3, 0)], [(0, 1, 2, 3)], white)
    builders.mesh_object("Ceiling", [(-3, -3, 3), (-3, 3, 3), (3, 3, 3), (3, -3, 3)], [(0, 1, 2, 3)], white)
    builders.mesh_object("Back", [(-3, 3, 0), (3, 3, 0), (3, 3, 3), (-3, 3, 3)], [(0, 1, 2, 3)], white)
    builders.mesh_object("Front", [(-3, -3, 0), (-3, -3, 3), (3, -3, 3), (3, -3, 0)], [(0, 1, 2, 3)], white)
    builders.mesh_object("Left", [(-3, -3, 0), (-3, 3, 0), (-3, 3, 3), (-3, -3, 3)], [(0, 1, 2, 3)], white)
    y0, y1, z0, z1 = -0.8, 0.8, 1.0, 2.2
    v = [(3, -3, 0), (3, 3, 0), (3, 3, 3), (3, -3, 3), (3, y0, z0), (3, y1, z0), (3, y1, z1), (3, y0, z1)]
    builders.mesh_object("Right", v, [(0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)], white)
    red = builders.material("Sofa", "diffuse", (0.6, 0.15, 0.1))
    bv, bf = builders.box_mesh(1.6, 0.8, 0.7)
    builders.mesh_object("Sofa", bv, bf, red, location=(-1.5, 1.8, 0.0), rotation_z=10.0)
    table = builders.material("Table", "diffuse", (0.5, 0.4, 0.3))
    tv, tf = builders.box_mesh(1.0, 1.0, 0.5)
    builders.mesh_object("Table", tv, tf, table, location=(0.8, 0.4, 0.0), rotation_z=-25.0)
    fidelity._light("Sun", "SUN", (6.0, 0.0, 5.0), (0.0, 58.0, 0.0), energy=8.0, angle=0.0,
                    color=(1.0, 0.92, 0.8))
    fidelity._light("Bulb", "POINT", (-1.0, -1.0, 2.4), energy=25.0, shadow_soft_size=0.05,
                    use_soft_falloff=True, color=(1.0, 0.8, 0.6))
    builders.set_world_colour(scene.world, (0.0, 0.0, 0.0), 0.0)
    builders.camera((-2.6, -2.6, 1.6), (82.0, 0.0, -50.0), lens=20.0)
    _finish(scene)


def million():
    scene = builders.empty_scene(SIZE, SIZE)
    grey = builders.material("Clay", "diffuse", (0.7, 0.65, 0.6))
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=9, radius=1.0, location=(0.0, 0.5, 1.0))
    ball = bpy.context.object
    bpy.ops.object.shade_smooth()
    ball.data.materials.append(grey)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=400, y_subdivisions=400, size=10.0)
    ground = bpy.context.object
    ground.data.materials.append(builders.material("Ground", "diffuse", (0.5, 0.55, 0.5)))
    # A gentle displacement, applied in the mesh so that every exporter sees the same triangles.
    for vert in ground.data.vertices:
        x, y = vert.co.x, vert.co.y
        vert.co.z = 0.08 * math.sin(2.1 * x) * math.cos(1.7 * y)
    fidelity._light("Key", "AREA", (2.0, -2.0, 4.0), (35.0, 0.0, 45.0), energy=600.0, shape="RECTANGLE",
                    size=2.0, size_y=1.0)
    builders.set_world_colour(scene.world, (0.6, 0.7, 0.9), 0.3)
    builders.camera((0.0, -5.0, 2.2), (72.0, 0.0, 0.0), lens=35.0)
    _finish(scene)


def instanced():
    scene = builders.empty_scene(SIZE, SIZE)
    builders.mesh_object("Floor", [(-30, -30, 0), (30, -30, 0), (30, 30, 0), (-30, 30, 0)], [(0, 1, 2, 3)],
                         builders.material("Floor", "diffuse", (0.6, 0.6, 0.6)))
    grid = builders.mesh_object("Grid", [(x * 0.8 - 20.0, y * 0.8 - 10.0, 0.3) for x in range(50) for y in range(50)],
                                [])
    grid.instance_type = "VERTS"
    bpy.ops.mesh.primitive_uv_sphere_add(segments=71, ring_count=36, radius=0.3)
    ball = bpy.context.object
    bpy.ops.object.shade_smooth()
    ball.data.materials.append(builders.material("Ball", "diffuse", (0.8, 0.4, 0.2)))
    ball.parent = grid
    fidelity._light("Key", "AREA", (0.0, 0.0, 8.0), (0.0, 0.0, 0.0), energy=3000.0, shape="RECTANGLE",
                    size=6.0, size_y=4.0)
    builders.set_world_colour(scene.world, (0.6, 0.7, 0.9), 0.2)
    builders.camera((0.0, -24.0, 9.0), (68.0, 0.0, 0.0), lens=35.0)
    _finish(scene)


def many_lights():
    fidelity.lights_many()
    _finish(bpy.context.scene, bounces=5)


SCENES = {"cornell": cornell, "sun_room": sun_room, "million": million, "instanced": instanced,
          "many_lights": many_lights}


if __name__ == "__main__":
    builders.build_scenes(SCENES, HERE)
