"""One small scene per feature that warptrace must render as Cycles does (issue: fidelity). Each function
builds its scene in the current file; ``tests/test_fidelity.py`` renders them with warptrace and compares
with the Cycles references in ``blend_scenes/refs/fidelity_<name>.exr`` (``make fidelity-refs``).

    .venv/bin/python blend_scenes/fidelity/build_fidelity_scenes.py [NAME ...]      (writes the .blend files)

They use Blender 4.1+ light settings (soft falloff, normalize), so they are built with the bpy module of the
main target (5.3) and open in Blender 5.x.
"""

from __future__ import annotations

import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
import builders  # noqa: E402

SIZE = 64


def _settings(scene, samples: int = 64, bounces: int = 5) -> None:
    """``bounces``: Cycles' Max Bounces, Total and Diffuse (the references' Cycles renders make as many)."""
    builders.warptrace_settings(scene, samples=samples, max_bounces=bounces, diffuse_bounces=bounces)


def _room(scene, light_strength: float = 12.0, world: float = 0.05):
    """A floor and a back wall, an emissive ceiling quad, a dim world: a neutral stage for one feature."""
    white = builders.material("Stage", "diffuse", (0.7, 0.7, 0.7))
    builders.mesh_object("Floor", [(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)], [(0, 1, 2, 3)], white)
    builders.mesh_object("Back", [(-4, 3, 0), (4, 3, 0), (4, 3, 5), (-4, 3, 5)], [(0, 1, 2, 3)], white)
    lamp = builders.material("Panel", "emission", (1.0, 0.95, 0.9), strength=light_strength)
    builders.mesh_object("Panel", [(-1, -0.5, 3.5), (1, -0.5, 3.5), (1, 1.5, 3.5), (-1, 1.5, 3.5)],
                         [(0, 3, 2, 1)], lamp)
    builders.set_world_colour(scene.world, (1.0, 1.0, 1.0), world)


def _light(name: str, kind: str, location, rotation_deg=(0.0, 0.0, 0.0), **props):
    data = bpy.data.lights.new(name, kind)
    for key, value in props.items():
        setattr(data, key, value)
    ob = bpy.data.objects.new(name, data)
    ob.location = location
    ob.rotation_euler = tuple(math.radians(a) for a in rotation_deg)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _dark_stage(scene, world: float = 0.02):
    """A floor and a back wall under a dim world, for scenes lit by light objects."""
    white = builders.material("Stage", "diffuse", (0.7, 0.7, 0.7))
    builders.mesh_object("Floor", [(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)], [(0, 1, 2, 3)], white)
    builders.mesh_object("Back", [(-4, 3, 0), (4, 3, 0), (4, 3, 5), (-4, 3, 5)], [(0, 1, 2, 3)], white)
    builders.set_world_colour(scene.world, (1.0, 1.0, 1.0), world)
    grey = builders.material("Grey", "diffuse", (0.8, 0.8, 0.8))
    ball = builders.uv_sphere_object("Ball", 0.6, grey, segments=32, rings=16)
    ball.location = (0.5, 0.8, 0.6)


def lights_point():
    """Three point lights: a sphere (soft falloff off), a soft-falloff disk, a radius-0 delta light; the two
    with extent are in view of the camera."""
    scene = builders.empty_scene(SIZE, SIZE)
    _dark_stage(scene)
    _light("Sphere", "POINT", (-1.5, 0.0, 1.2), energy=150.0, shadow_soft_size=0.3, use_soft_falloff=False,
           color=(1.0, 0.8, 0.6))
    _light("Soft", "POINT", (1.6, -0.5, 1.8), energy=120.0, shadow_soft_size=0.25, use_soft_falloff=True,
           color=(0.6, 0.8, 1.0))
    _light("Delta", "POINT", (0.0, 2.0, 3.0), energy=200.0, shadow_soft_size=0.0)
    _camera_on_stage()
    _settings(scene)
    return scene


def lights_spot():
    """Spot lights: a hard-edged small one and a soft, blended one with radius, one on a scaled object (an
    elliptic cone)."""
    scene = builders.empty_scene(SIZE, SIZE)
    _dark_stage(scene)
    _light("Hard", "SPOT", (-1.2, -0.5, 3.0), (20.0, 0.0, 0.0), energy=400.0, spot_size=math.radians(35),
           spot_blend=0.0, shadow_soft_size=0.0)
    _light("Soft", "SPOT", (1.2, -1.0, 2.5), (35.0, 0.0, 20.0), energy=500.0, spot_size=math.radians(70),
           spot_blend=0.5, shadow_soft_size=0.2, use_soft_falloff=False, color=(1.0, 0.7, 0.4))
    ob = _light("Ellipse", "SPOT", (0.3, 1.5, 3.5), (0.0, 0.0, 0.0), energy=300.0, spot_size=math.radians(40),
                spot_blend=0.2, shadow_soft_size=0.05)
    ob.scale = (2.0, 0.7, 1.0)
    _camera_on_stage()
    _settings(scene)
    return scene


def lights_sun():
    """A sun of 10 degrees' angle at a grazing elevation (soft shadows, the disk itself out of view)."""
    scene = builders.empty_scene(SIZE, SIZE)
    _dark_stage(scene)
    _light("Sun", "SUN", (0.0, 0.0, 5.0), (55.0, 0.0, 35.0), energy=3.0, angle=math.radians(10.0),
           color=(1.0, 0.9, 0.8))
    _light("SharpSun", "SUN", (0.0, 0.0, 5.0), (20.0, 0.0, -60.0), energy=1.0, angle=0.0, color=(0.3, 0.4, 1.0))
    _camera_on_stage()
    _settings(scene)
    return scene


def lights_area():
    """The four area light shapes (square, rectangle, disk, ellipse), one on a scaled object, some seen by
    the camera from the front and one from behind (one-sided)."""
    scene = builders.empty_scene(SIZE, SIZE)
    _dark_stage(scene)
    _light("Square", "AREA", (-1.8, 0.0, 2.2), (0.0, 0.0, 0.0), energy=80.0, shape="SQUARE", size=0.6)
    _light("Rectangle", "AREA", (1.5, 0.5, 2.0), (30.0, 0.0, 0.0), energy=100.0, shape="RECTANGLE", size=1.0,
           size_y=0.3, color=(1.0, 0.6, 0.3))
    _light("Disk", "AREA", (0.0, -1.5, 0.8), (-90.0, 0.0, 0.0), energy=30.0, shape="DISK", size=0.5,
           color=(0.4, 0.7, 1.0))
    ob = _light("Ellipse", "AREA", (0.5, 2.6, 1.5), (90.0, 0.0, 0.0), energy=60.0, shape="ELLIPSE", size=0.8,
                size_y=0.4)
    ob.scale = (1.5, 1.0, 1.0)
    _camera_on_stage()
    _settings(scene)
    return scene


def lights_many():
    """Hundreds of lights and thousands of emissive triangles: 225 small coloured point lights over the
    floor, and a back wall of 7,200 emissive triangles with a gradient of strengths. Choosing lights by power
    keeps the noise down where few of them matter."""
    scene = builders.empty_scene(SIZE, SIZE)
    _dark_stage(scene)
    for i in range(15):
        for j in range(15):
            hue = (i * 15 + j) / 225.0
            colour = (0.5 + 0.5 * math.cos(6.283 * hue), 0.5 + 0.5 * math.cos(6.283 * (hue - 0.33)),
                      0.5 + 0.5 * math.cos(6.283 * (hue - 0.67)))
            _light(f"L{i}_{j}", "POINT", (-3.5 + 0.5 * i, -3.0 + 0.4 * j, 0.3 + 0.1 * ((i + j) % 3)),
                   energy=2.0 + (i * j) % 5, shadow_soft_size=0.03, color=colour)
    n = 60
    verts = [(-4 + 8 * x / n, 2.9, 0.2 + 4 * z / n) for z in range(n + 1) for x in range(n + 1)]
    faces = [(z * (n + 1) + x, z * (n + 1) + x + 1, (z + 1) * (n + 1) + x + 1, (z + 1) * (n + 1) + x)
             for z in range(n) for x in range(n)]
    wall = builders.mesh_object("GlowWall", verts, faces, builders.material("Glow0", "emission", (1.0, 0.9, 0.7),
                                                                           strength=0.3))
    wall.data.materials.append(builders.material("Glow1", "emission", (0.7, 0.8, 1.0), strength=1.5))
    for k, poly in enumerate(wall.data.polygons):
        poly.material_index = 1 if (k // n) % 7 == 0 else 0
    _camera_on_stage()
    _settings(scene)
    return scene


def lights_visibility():
    """A light hidden from render (skipped), one invisible to the camera but lighting the stage, and a
    portal (emits nothing)."""
    scene = builders.empty_scene(SIZE, SIZE)
    _dark_stage(scene)
    hidden = _light("Hidden", "POINT", (0.0, 0.0, 2.0), energy=1000.0, shadow_soft_size=0.2)
    hidden.hide_render = True
    unseen = _light("Unseen", "AREA", (0.0, -1.0, 1.5), (60.0, 0.0, 0.0), energy=60.0, shape="SQUARE", size=0.8)
    unseen.visible_camera = False
    _light("Key", "POINT", (-1.5, -1.0, 2.5), energy=100.0, shadow_soft_size=0.1)
    _camera_on_stage()
    _settings(scene)
    return scene


def _camera_on_stage(lens: float = 35.0):
    cam = builders.camera((0.0, -6.0, 2.0), (78.0, 0.0, 0.0), lens=lens)
    return cam


def smooth_normals():
    """A low-poly sphere shaded smooth, a cylinder with sharp edges (auto smooth), a flat cube, side by side:
    interpolated normals must neither darken facets (terminator) nor leak light."""
    scene = builders.empty_scene(SIZE, SIZE)
    _room(scene)
    grey = builders.material("Grey", "diffuse", (0.8, 0.8, 0.8))
    bpy.ops.mesh.primitive_uv_sphere_add(segments=10, ring_count=6, radius=0.8, location=(-1.4, 0.5, 0.8))
    bpy.ops.object.shade_smooth()
    bpy.context.object.data.materials.append(grey)
    bpy.ops.mesh.primitive_cylinder_add(vertices=8, radius=0.6, depth=1.4, location=(0.4, 0.8, 0.7))
    bpy.ops.object.shade_smooth()
    cyl = bpy.context.object
    cyl.data.materials.append(grey)
    if bpy.app.version < (4, 1, 0):
        cyl.data.use_auto_smooth = True
        cyl.data.auto_smooth_angle = math.radians(30)
    else:  # 4.1+: smooth by angle is a modifier-based operator
        bpy.ops.object.shade_smooth_by_angle(angle=math.radians(30))
    bpy.ops.mesh.primitive_cube_add(size=0.9, location=(1.9, 0.3, 0.45))
    bpy.context.object.data.materials.append(grey)
    _camera_on_stage()
    _settings(scene)
    return scene


def _cornell_box(width: int = SIZE, height: int = SIZE):
    """The project's Cornell box (blend_scenes/cornell_box.blend), opened and resized."""
    bpy.ops.wm.open_mainfile(filepath=os.path.join(os.path.dirname(HERE), "cornell_box.blend"))
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = width, height
    return scene


def camera_orthographic():
    """The Cornell box through an orthographic camera with shift."""
    scene = _cornell_box()
    cam = scene.camera.data
    cam.type = "ORTHO"
    cam.ortho_scale = 2.6
    cam.shift_x = 0.06
    cam.shift_y = -0.04
    _settings(scene, bounces=7)
    return scene


def camera_framing():
    """The Cornell box, 2:1 pixel aspect, vertical sensor fit, vertical shift and a render region (not
    cropped: Blender fills the rest of the frame with nothing)."""
    scene = _cornell_box(SIZE, SIZE // 2)
    r = scene.render
    r.pixel_aspect_x, r.pixel_aspect_y = 2.0, 1.0
    cam = scene.camera.data
    cam.sensor_fit = "VERTICAL"
    cam.sensor_height = 30.0
    cam.shift_y = 0.05
    r.use_border = True
    r.use_crop_to_border = False
    r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = 0.2, 0.85, 0.1, 0.9
    _settings(scene, bounces=7)
    return scene


def camera_depth_of_field():
    """Three spheres at 3, 6 and 10 m, focused on the middle one at f/0.35: a strong, measurable blur."""
    scene = builders.empty_scene(SIZE, SIZE)
    _room(scene, light_strength=20.0)
    colours = [(0.8, 0.2, 0.2), (0.2, 0.8, 0.2), (0.2, 0.2, 0.8)]
    for i, (y, x) in enumerate([(-3.0, -0.8), (0.0, 0.0), (2.5, 1.0)]):
        mat = builders.material(f"Ball{i}", "diffuse", colours[i])
        ob = builders.uv_sphere_object(f"Ball{i}", 0.5, mat, segments=24, rings=12)
        ob.location = (x, y, 0.5)
    cam = builders.camera((0.0, -6.0, 0.9), (87.0, 0.0, 0.0), lens=50.0)
    cam.data.dof.use_dof = True
    cam.data.dof.focus_distance = 6.0
    cam.data.dof.aperture_fstop = 0.35
    _settings(scene)
    return scene


def film_wide_filter():
    """The Cornell box with a Blackman-Harris filter 3 pixels wide (Cycles' filter, wider than its default)."""
    scene = _cornell_box()
    builders.warptrace_settings(scene, samples=64, max_bounces=7, diffuse_bounces=7,
                                pixel_filter_type="BLACKMAN_HARRIS", filter_width=3.0)
    return scene


def film_transparent():
    """Objects on a transparent film, lit by a bright world that camera rays do not see: alpha is coverage."""
    scene = builders.empty_scene(SIZE, SIZE)
    builders.set_world_colour(scene.world, (0.9, 0.95, 1.0), 1.5)
    grey = builders.material("Grey", "diffuse", (0.7, 0.6, 0.5))
    builders.uv_sphere_object("Ball", 1.0, grey, segments=32, rings=16)
    builders.mesh_object("Ground", [(-1.5, -1.5, -1), (1.5, -1.5, -1), (1.5, 1.5, -1), (-1.5, 1.5, -1)],
                         [(0, 1, 2, 3)], grey)
    builders.camera((0.0, -5.0, 1.0), (80.0, 0.0, 0.0), lens=40.0)
    scene.render.film_transparent = True
    _settings(scene)
    return scene


def material_mix():
    """Mix Shader (diffuse and emission, factor 0.3), Add Shader (two diffuse BSDFs), and a cube with one
    material per face (slots)."""
    scene = builders.empty_scene(SIZE, SIZE)
    _room(scene)
    mix = bpy.data.materials.new("Mixed")
    tree = builders._use_nodes(mix)
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    m = tree.nodes.new("ShaderNodeMixShader")
    m.inputs[0].default_value = 0.3
    d = tree.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (0.8, 0.2, 0.1, 1.0)
    e = tree.nodes.new("ShaderNodeEmission")
    e.inputs["Color"].default_value = (0.2, 0.6, 1.0, 1.0)
    e.inputs["Strength"].default_value = 2.0
    tree.links.new(d.outputs[0], m.inputs[1])
    tree.links.new(e.outputs[0], m.inputs[2])
    tree.links.new(m.outputs[0], out.inputs["Surface"])
    ball = builders.uv_sphere_object("MixBall", 0.7, mix, segments=24, rings=12)
    ball.location = (-1.2, 0.5, 0.7)

    add = bpy.data.materials.new("Added")
    tree = builders._use_nodes(add)
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    a = tree.nodes.new("ShaderNodeAddShader")
    d1 = tree.nodes.new("ShaderNodeBsdfDiffuse")
    d1.inputs["Color"].default_value = (0.3, 0.1, 0.1, 1.0)
    d2 = tree.nodes.new("ShaderNodeBsdfDiffuse")
    d2.inputs["Color"].default_value = (0.1, 0.4, 0.2, 1.0)
    tree.links.new(d1.outputs[0], a.inputs[0])
    tree.links.new(d2.outputs[0], a.inputs[1])
    tree.links.new(a.outputs[0], out.inputs["Surface"])
    ball = builders.uv_sphere_object("AddBall", 0.5, add, segments=24, rings=12)
    ball.location = (0.1, 0.2, 0.5)

    v, f = builders.box_mesh(1.0, 1.0, 1.0)
    cube = builders.mesh_object("Slots", v, f, builders.material("SlotRed", "diffuse", (0.8, 0.1, 0.1)),
                                location=(1.5, 0.6, 0.0), rotation_z=30.0)
    cube.data.materials.append(builders.material("SlotBlue", "diffuse", (0.1, 0.2, 0.8)))
    cube.data.materials.append(builders.material("SlotGlow", "emission", (1.0, 0.8, 0.3), strength=3.0))
    for i, poly in enumerate(cube.data.polygons):
        poly.material_index = i % 3
    _camera_on_stage()
    _settings(scene)
    return scene


def instancing():
    """The same meshes drawn many times: a collection instanced five times (rotated, scaled), and a sphere
    instanced on the vertices of a grid (Instancing > Vertices), with a smooth and a flat mesh."""
    scene = builders.empty_scene(SIZE, SIZE)
    _room(scene)
    coll = bpy.data.collections.new("Props")
    red = builders.material("Red", "diffuse", (0.8, 0.2, 0.1))
    v, f = builders.box_mesh(0.4, 0.4, 0.4)
    box = builders.mesh_object("PropBox", v, f, red)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, radius=0.2, location=(0.0, 0.0, 0.6))
    bpy.ops.object.shade_smooth()
    ball = bpy.context.object
    ball.data.materials.append(builders.material("Blue", "diffuse", (0.2, 0.3, 0.8)))
    for ob in (box, ball):
        for c in list(ob.users_collection):
            c.objects.unlink(ob)
        coll.objects.link(ob)
    for i in range(5):
        empty = bpy.data.objects.new(f"Props.{i}", None)
        empty.instance_type = "COLLECTION"
        empty.instance_collection = coll
        empty.location = (-2.0 + i, 0.5 + 0.3 * (i % 2), 0.0)
        empty.rotation_euler = (0.0, 0.0, 0.4 * i)
        empty.scale = (1.0, 1.0, 0.6 + 0.2 * i)
        scene.collection.objects.link(empty)
    grid = builders.mesh_object("Grid", [(x * 0.5 - 1.0, y * 0.5 + 1.5, 1.6) for x in range(5) for y in range(3)], [])
    grid.instance_type = "VERTS"
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=0.15, location=(0.0, 0.0, 0.0))
    pebble = bpy.context.object
    pebble.data.materials.append(builders.material("Green", "diffuse", (0.2, 0.7, 0.3)))
    pebble.parent = grid
    _camera_on_stage()
    _settings(scene)
    return scene


LIBRARY = os.path.join(HERE, "library_nodes.blend")


def build_node_library() -> None:
    """library_nodes.blend: the node group "Painted" (a Color Ramp read at a factor that a Math node scales
    from the group's input), for material_node_graphs to link, as studios share node groups."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    group = bpy.data.node_groups.new("Painted", "ShaderNodeTree")
    builders.group_socket(group, "Factor", "INPUT", "NodeSocketFloat")
    builders.group_socket(group, "Color", "OUTPUT", "NodeSocketColor")
    gin, gout = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    scale = group.nodes.new("ShaderNodeMath")
    scale.operation = "MULTIPLY"
    scale.inputs[1].default_value = 0.8
    ramp = group.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.9, 0.3, 0.1, 1.0)
    ramp.color_ramp.elements[1].color = (0.1, 0.3, 0.9, 1.0)
    group.links.new(gin.outputs[0], scale.inputs[0])
    group.links.new(scale.outputs[0], ramp.inputs["Fac"])
    group.links.new(ramp.outputs["Color"], gout.inputs[0])
    group.use_fake_user = True
    bpy.ops.wm.save_as_mainfile(filepath=LIBRARY, compress=True)


def _node_material(name: str, build):
    """A material whose Output's Surface is what ``build(tree)`` returns (a shader socket)."""
    mat = bpy.data.materials.new(name)
    tree = builders._use_nodes(mat)
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(build(tree), out.inputs["Surface"])
    return mat


def _new(tree, kind: str, **inputs):
    node = tree.nodes.new(kind)
    for key, value in inputs.items():
        node.inputs[key.replace("_", " ")].default_value = value
    return node


def material_node_graphs():
    """Node graphs folded at export, in a lit room: a node group linked from library_nodes.blend, a Mix and a
    Hue/Saturation/Value, a Blackbody panel whose strength a Math node sets, an area light with a node tree,
    and curves, text and a metaball drawn as their meshes."""
    build_node_library()
    scene = builders.empty_scene(SIZE, SIZE)
    _room(scene, light_strength=6.0)
    with bpy.data.libraries.load(LIBRARY, link=True, relative=True) as (_, target):
        target.node_groups = ["Painted"]
    painted = bpy.data.node_groups["Painted"]

    def from_library(tree):
        group = tree.nodes.new("ShaderNodeGroup")
        group.node_tree = painted
        group.inputs[0].default_value = 0.6
        bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
        bsdf.inputs["Specular IOR Level"].default_value = 0.0  # its diffuse base alone, which warptrace models
        tree.links.new(group.outputs[0], bsdf.inputs["Base Color"])
        return bsdf.outputs[0]

    def mixed(tree):
        mix = _new(tree, "ShaderNodeMixRGB", Fac=0.4, Color1=(0.7, 0.6, 0.2, 1.0), Color2=(0.2, 0.8, 0.5, 1.0))
        mix.blend_type = "MULTIPLY"
        hsv = _new(tree, "ShaderNodeHueSaturation", Hue=0.4, Saturation=1.3)
        tree.links.new(mix.outputs[0], hsv.inputs["Color"])
        diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
        tree.links.new(hsv.outputs[0], diffuse.inputs["Color"])
        return diffuse.outputs[0]

    def blackbody_panel(tree):
        emission = tree.nodes.new("ShaderNodeEmission")
        tree.links.new(_new(tree, "ShaderNodeBlackbody", Temperature=2700.0).outputs[0], emission.inputs["Color"])
        strength = tree.nodes.new("ShaderNodeMath")
        strength.operation = "MULTIPLY"
        strength.inputs[0].default_value, strength.inputs[1].default_value = 1.5, 2.0
        tree.links.new(strength.outputs[0], emission.inputs["Strength"])
        return emission.outputs[0]

    ball = builders.uv_sphere_object("LibraryBall", 0.6, _node_material("FromLibrary", from_library),
                                     segments=24, rings=12)
    ball.location = (-1.3, 0.6, 0.6)
    v, f = builders.box_mesh(0.8, 0.8, 0.8)
    builders.mesh_object("MixedBox", v, f, _node_material("Mixed", mixed), location=(0.2, 1.2, 0.0),
                         rotation_z=25.0)
    builders.mesh_object("Warm", [(1.6, 2.9, 0.5), (2.6, 2.9, 0.5), (2.6, 2.9, 1.5), (1.6, 2.9, 1.5)],
                         [(0, 1, 2, 3)], _node_material("WarmPanel", blackbody_panel))

    lamp = _light("NodeLight", "AREA", (-1.5, -0.5, 2.5), (20.0, 0.0, 0.0), size=0.6, energy=60.0)
    tree = lamp.data.node_tree if lamp.data.node_tree is not None else builders._use_nodes(lamp.data)
    emission = next(n for n in tree.nodes if n.type == "EMISSION")
    tree.links.new(_new(tree, "ShaderNodeBlackbody", Temperature=8000.0).outputs[0], emission.inputs["Color"])

    yellow = builders.material("Yellow", "diffuse", (0.8, 0.7, 0.1))
    curve = bpy.data.curves.new("Tube", "CURVE")
    curve.dimensions, curve.bevel_depth, curve.bevel_resolution = "3D", 0.08, 2
    spline = curve.splines.new("BEZIER")
    spline.bezier_points.add(2)
    for p, co in zip(spline.bezier_points, [(-2.0, 0.0, 0.1), (-0.5, -0.8, 0.6), (1.0, -0.4, 0.1)]):
        p.co = co
        p.handle_left_type = p.handle_right_type = "AUTO"
    curve.materials.append(yellow)
    text = bpy.data.curves.new("Label", "FONT")
    text.body, text.extrude, text.size = "W", 0.05, 0.9
    text.materials.append(builders.material("Ink", "diffuse", (0.1, 0.1, 0.6)))
    blob = bpy.data.metaballs.new("Blob")
    blob.elements.new().radius = 0.5
    blob.materials.append(builders.material("Blob", "diffuse", (0.7, 0.2, 0.5)))
    for data, location, rotation in ((curve, (0, 0, 0), (0, 0, 0)), (text, (1.2, 0.0, 0.05), (90, 0, -20)),
                                     (blob, (1.9, 0.9, 0.35), (0, 0, 0))):
        ob = bpy.data.objects.new(data.name, data)
        ob.location = location
        ob.rotation_euler = tuple(math.radians(a) for a in rotation)
        scene.collection.objects.link(ob)
    _camera_on_stage()
    _settings(scene)
    return scene


def material_stand_ins():
    """Shaders warptrace draws as a diffuse surface of their colour, lit by the panel: a Mix Shader of Glossy
    and Glass, a Sheen BSDF, a Translucent BSDF, a metallic Principled BSDF. Its Cycles reference renders the
    same stand-ins (make fidelity-refs: --diffuse-stand-ins), so that it checks the mix weights and colours
    warptrace exports, not the BSDFs it leaves out."""
    scene = builders.empty_scene(SIZE, SIZE)
    _room(scene)

    def shader(tree, kind: str, colour):
        node = tree.nodes.new(kind)
        node.inputs["Color"].default_value = (*colour, 1.0)
        return node.outputs[0]

    def glossy_glass(tree):
        mix = _new(tree, "ShaderNodeMixShader", Fac=0.35)
        tree.links.new(shader(tree, "ShaderNodeBsdfGlossy", (0.8, 0.1, 0.1)), mix.inputs[1])
        tree.links.new(shader(tree, "ShaderNodeBsdfGlass", (0.2, 0.4, 0.9)), mix.inputs[2])
        return mix.outputs[0]

    def metallic(tree):
        bsdf = _new(tree, "ShaderNodeBsdfPrincipled", Base_Color=(0.9, 0.6, 0.2, 1.0), Metallic=1.0, Roughness=0.3)
        return bsdf.outputs[0]

    placed = [("GlossyGlass", glossy_glass, (-1.5, 0.6, 0.55)),
              ("Sheen", lambda t: shader(t, "ShaderNodeBsdfSheen", (0.2, 0.7, 0.3)), (-0.3, 1.2, 0.55)),
              ("Translucent", lambda t: shader(t, "ShaderNodeBsdfTranslucent", (0.7, 0.7, 0.2)), (0.9, 0.6, 0.55)),
              ("Metallic", metallic, (1.9, 1.4, 0.55))]
    for name, build, location in placed:
        ball = builders.uv_sphere_object(name, 0.5, _node_material(name, build), segments=24, rings=12)
        ball.location = location
    _camera_on_stage()
    _settings(scene)
    return scene


def _image(name: str, pixels, colorspace: str = "sRGB", float_buffer: bool = False):
    """An image of ``pixels`` ((H, W, 3) rows from the bottom), packed into the file."""
    import numpy as np

    px = np.asarray(pixels, np.float32)
    h, w = px.shape[:2]
    img = bpy.data.images.new(name, w, h, alpha=True, float_buffer=float_buffer)
    img.colorspace_settings.name = colorspace
    rgba = np.concatenate([px, np.ones((h, w, 1), np.float32)], axis=-1)
    img.pixels.foreach_set(rgba.reshape(-1))
    img.pack()
    return img


def _uv_quad(name: str, corners, mat, uv_scale=(1.0, 1.0)):
    """A quad with a UV map from (0, 0) at its first corner to ``uv_scale`` at its third."""
    import numpy as np

    ob = builders.mesh_object(name, corners, [(0, 1, 2, 3)], mat)
    uv = ob.data.uv_layers.new(name="UVMap")
    su, sv = uv_scale
    uv.data.foreach_set("uv", np.array([[0, 0], [su, 0], [su, sv], [0, sv]], np.float32).reshape(-1))
    return ob


def material_textures():
    """Colour read per hit, lit by the panel: an sRGB image (Closest, repeated twice) on the back wall, a
    Non-Color image (Linear) as the Mix factor of two colours on the floor, a box coloured by a colour
    attribute per point, and a second emitter whose Emission Color is an image (next-event estimation picks
    it by its mean)."""
    import numpy as np

    scene = builders.empty_scene(SIZE, SIZE)
    _room(scene, light_strength=10.0)
    rng = np.random.default_rng(20)
    tiles = _image("tiles", rng.uniform(0.1, 0.9, (4, 4, 3)))
    mask = _image("mask", rng.uniform(0.0, 1.0, (8, 8, 1)).repeat(3, axis=-1), colorspace="Non-Color")
    glow = _image("glow", np.stack(np.meshgrid(np.linspace(0.1, 1.0, 4), np.linspace(1.0, 0.2, 2)), -1)
                  .reshape(2, 4, 2)[..., [0, 1, 0]] * np.array([1.0, 0.6, 0.3]))

    def texture(tree, image, interpolation):
        tex = tree.nodes.new("ShaderNodeTexImage")
        tex.image, tex.interpolation = image, interpolation
        return tex.outputs["Color"]

    def shader(tree, kind, colour, **inputs):
        node = _new(tree, kind, **inputs)
        tree.links.new(colour, node.inputs["Color"])
        return node.outputs[0]

    def floor(tree):
        mix = tree.nodes.new("ShaderNodeMix")
        mix.data_type = "RGBA"
        socket = {s.identifier: s for s in mix.inputs}
        socket["A_Color"].default_value = (0.8, 0.3, 0.1, 1.0)
        socket["B_Color"].default_value = (0.1, 0.4, 0.8, 1.0)
        tree.links.new(texture(tree, mask, "Linear"), socket["Factor_Float"])
        return shader(tree, "ShaderNodeBsdfDiffuse", next(s for s in mix.outputs if s.identifier == "Result_Color"))

    def painted(tree):
        attr = tree.nodes.new("ShaderNodeVertexColor")
        attr.layer_name = "paint"
        return shader(tree, "ShaderNodeBsdfDiffuse", attr.outputs["Color"])

    def wall(tree):
        return shader(tree, "ShaderNodeBsdfDiffuse", texture(tree, tiles, "Closest"))

    def glowing(tree):
        return shader(tree, "ShaderNodeEmission", texture(tree, glow, "Closest"), Strength=6.0)

    for name in ("Floor", "Back"):
        bpy.data.objects.remove(bpy.data.objects[name])
    _uv_quad("Floor", [(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)], _node_material("Floor", floor))
    _uv_quad("Back", [(-4, 3, 0), (4, 3, 0), (4, 3, 5), (-4, 3, 5)], _node_material("Wall", wall), (2.0, 1.0))
    v, f = builders.box_mesh(1.0, 1.0, 1.2)
    box = builders.mesh_object("Box", v, f, _node_material("Painted", painted), location=(-1.0, 0.8, 0.0),
                               rotation_z=25.0)
    paint = box.data.color_attributes.new("paint", "BYTE_COLOR", "POINT")
    paint.data.foreach_set("color", rng.uniform(0.05, 0.95, (8, 4)).astype(np.float32).reshape(-1))
    _uv_quad("Glow", [(2.6, 2.0, 0.3), (2.6, 0.4, 0.3), (2.6, 0.4, 1.5), (2.6, 2.0, 1.5)],
             _node_material("Glowing", glowing))
    _camera_on_stage()
    _settings(scene)
    return scene


def world_environment():
    """An object on a floor lit only by an environment image (made here: a sky gradient and a small, bright
    sun 40 degrees up, which holds most of the light), turned by a Mapping node; next-event estimation must
    find the sun by sampling the image by luminance."""
    import numpy as np

    scene = builders.empty_scene(SIZE, SIZE)
    h, w = 32, 64
    v = (np.arange(h) + 0.5) / h
    sky = np.zeros((h, w, 3))
    sky[...] = (0.15 + 0.6 * np.clip(v - 0.5, 0, 1) * 2)[:, None, None] * np.array([0.5, 0.7, 1.0])
    sky[: h // 2] = np.array([0.12, 0.1, 0.08])  # the ground below the horizon
    sun_row = int(h * (0.5 + 40.0 / 180.0))
    sky[sun_row:sun_row + 2, 20:22] = np.array([400.0, 350.0, 300.0])
    image = _image("sky", sky, colorspace="Linear Rec.709", float_buffer=True)
    world = scene.world
    tree = builders._use_nodes(world)
    tree.nodes.clear()
    coords = tree.nodes.new("ShaderNodeTexCoord")
    mapping = tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(60.0))
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = image
    background = tree.nodes.new("ShaderNodeBackground")
    background.inputs["Strength"].default_value = 1.0
    tree.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    tree.links.new(env.outputs["Color"], background.inputs["Color"])
    tree.links.new(background.outputs[0], tree.nodes.new("ShaderNodeOutputWorld").inputs["Surface"])
    white = builders.material("Ground", "diffuse", (0.6, 0.6, 0.6))
    builders.mesh_object("Floor", [(-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0)], [(0, 1, 2, 3)], white)
    ball = builders.uv_sphere_object("Ball", 0.8, builders.material("Ball", "diffuse", (0.8, 0.5, 0.3)),
                                     segments=32, rings=16)
    ball.location = (0.0, 0.8, 0.8)
    v_, f_ = builders.box_mesh(0.8, 0.8, 1.4)
    builders.mesh_object("Post", v_, f_, builders.material("Post", "diffuse", (0.3, 0.6, 0.4)),
                         location=(1.6, 1.6, 0.0))
    _camera_on_stage()
    _settings(scene)
    return scene


def geometry_points():
    """A point cloud drawn as spheres (Cycles' point cloud primitive), lit by the panel: 400 points of radii
    0.03 to 0.15 in a loose heap on the floor, one diffuse material, casting shadows on each other and the
    floor."""
    import numpy as np

    scene = builders.empty_scene(SIZE, SIZE)
    _room(scene)
    rng = np.random.default_rng(9)
    count = 400
    radius = rng.uniform(0.03, 0.15, count)
    xy = rng.normal(0.0, 0.7, (count, 2)) + np.array([0.0, 0.8])
    z = radius + np.abs(rng.normal(0.0, 0.35, count)) * np.exp(-np.sum((xy - [0.0, 0.8]) ** 2, axis=1))
    cloud = bpy.data.pointclouds.new("heap")
    cloud.resize(count)
    cloud.attributes["position"].data.foreach_set("vector", np.c_[xy, z].astype(np.float32).reshape(-1))
    r = cloud.attributes.get("radius") or cloud.attributes.new("radius", "FLOAT", "POINT")
    r.data.foreach_set("value", radius.astype(np.float32))
    cloud.materials.append(builders.material("Pebbles", "diffuse", (0.75, 0.45, 0.2)))
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("heap", cloud))
    _camera_on_stage()
    _settings(scene)
    return scene


SCENES = {
    "instancing": instancing,
    "lights_point": lights_point,
    "lights_spot": lights_spot,
    "lights_sun": lights_sun,
    "lights_area": lights_area,
    "lights_many": lights_many,
    "lights_visibility": lights_visibility,
    "smooth_normals": smooth_normals,
    "camera_orthographic": camera_orthographic,
    "camera_framing": camera_framing,
    "camera_depth_of_field": camera_depth_of_field,
    "film_wide_filter": film_wide_filter,
    "film_transparent": film_transparent,
    "material_mix": material_mix,
    "material_node_graphs": material_node_graphs,
    "material_stand_ins": material_stand_ins,
    "material_textures": material_textures,
    "world_environment": world_environment,
    "geometry_points": geometry_points,
}


if __name__ == "__main__":
    builders.build_scenes(SCENES, HERE)
