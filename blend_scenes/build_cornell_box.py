"""Build blend_scenes/cornell_box.blend: the Cornell box, lit by an emissive quad that fills a hole in the
ceiling (so one-sided and two-sided emitters agree: ../shared/docs/accuracy.md).

    blender -b --factory-startup --python blend_scenes/build_cornell_box.py      (Debian's 3.4: preferred)
    python blend_scenes/build_cornell_box.py [out.blend]                          (the bpy module)

The box is 2 m wide, deep and high, open at the front (y = 0); walls use the Diffuse BSDF, the two blocks the
Principled BSDF and the light the Emission shader, so that all three material paths are exercised.
"""

from __future__ import annotations

import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import builders  # noqa: E402

WHITE, RED, GREEN = (0.725, 0.71, 0.68), (0.63, 0.065, 0.05), (0.14, 0.45, 0.091)
LIGHT_RADIANCE = (17.0, 12.0, 4.0)
HOLE = (-0.25, 0.25, 0.75, 1.25)  # x0, x1, y0, y1 of the light in the ceiling


def build(path: str, width: int = 256, height: int = 256, samples: int = 128) -> None:
    scene = builders.empty_scene(width, height)
    white = builders.material("White", "diffuse", WHITE)
    red = builders.material("Red", "diffuse", RED)
    green = builders.material("Green", "diffuse", GREEN)
    blocks = builders.material("Blocks", "principled", WHITE)
    light = builders.material("Light", "emission", (1.0, 1.0, 1.0), 1.0)
    light.node_tree.nodes["Emission"].inputs["Color"].default_value = (*LIGHT_RADIANCE, 1.0)

    builders.mesh_object("Floor", [(-1, 0, 0), (1, 0, 0), (1, 2, 0), (-1, 2, 0)], [(0, 1, 2, 3)], white)
    builders.mesh_object("BackWall", [(-1, 2, 0), (1, 2, 0), (1, 2, 2), (-1, 2, 2)], [(0, 1, 2, 3)], white)
    builders.mesh_object("LeftWall", [(-1, 0, 0), (-1, 2, 0), (-1, 2, 2), (-1, 0, 2)], [(0, 1, 2, 3)], red)
    builders.mesh_object("RightWall", [(1, 0, 0), (1, 0, 2), (1, 2, 2), (1, 2, 0)], [(0, 1, 2, 3)], green)
    # The ceiling is a ring of four quads around the hole; the light reuses the hole's corners exactly, so
    # the watertight ray test sees no crack between them.
    x0, x1, y0, y1 = HOLE
    ceiling = [(-1, 0, 2), (1, 0, 2), (1, 2, 2), (-1, 2, 2), (x0, y0, 2), (x1, y0, 2), (x1, y1, 2), (x0, y1, 2)]
    builders.mesh_object("Ceiling", ceiling, [(0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)], white)
    builders.mesh_object("Light", ceiling[4:], [(0, 1, 2, 3)], light)  # winding faces down, into the box

    v, f = builders.box_mesh(0.6, 0.6, 0.6)
    builders.mesh_object("ShortBlock", v, f, blocks, location=(0.35, 0.7, 0.0), rotation_z=-18.0)
    v, f = builders.box_mesh(0.6, 0.6, 1.2)
    builders.mesh_object("TallBlock", v, f, blocks, location=(-0.35, 1.3, 0.0), rotation_z=17.0)

    builders.camera(location=(0.0, -2.9, 1.0), rotation_deg=(90.0, 0.0, 0.0), lens=50.0, sensor=36.0)
    # Stored as plain ID properties, so the add-on need not be installed in Blender 3.4 to build the file:
    # 5.x converts them on load. (5.x builders use builders.warptrace_settings, which says why.)
    # Cycles' Max Bounces 7 (Total and Diffuse), in the settings' current meaning (addon/engine/versioning.py).
    scene["warptrace"] = {"samples": samples, "max_bounces": 7, "diffuse_bounces": 7, "settings_version": 1}
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(path), compress=True)


if __name__ == "__main__":
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    argv = [a for a in argv if a.endswith(".blend")]
    build(argv[0] if argv else os.path.join(os.path.dirname(os.path.abspath(__file__)), "cornell_box.blend"))
