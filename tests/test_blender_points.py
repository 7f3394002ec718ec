"""Point clouds drawn as spheres, against Cycles: emissive points of random radii in a black world, seen by an
orthographic camera, so that each pixel holds the part of it the spheres cover times their radiance in both
renderers; a paired per-region test compares the two coverages. The cloud has two materials and a
material_index: Cycles draws every point with the first (its sync gives each point shader 0), and so does
warptrace, with a warning."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("bpy")

import numpy as np  # noqa: E402

from blend_scenes.builders import group_socket  # noqa: E402
from support.blender import orthographic_stage, render_cycles_and_warptrace  # noqa: E402
from support.stats import assert_agrees  # noqa: E402

SIZE = 48


def emission(bpy, name, colour):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    e = nt.nodes.new("ShaderNodeEmission")
    e.inputs["Color"].default_value = (*colour, 1.0)
    nt.links.new(e.outputs[0], nt.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    return mat


def cloud_scene(bpy, count=150):
    """The points made by geometry nodes, as real scenes make them: a mesh's vertices through Mesh to Points,
    each point's radius from the vertices' "radius" attribute, then Set Material of the two materials' first
    (the object's material_index still points half of them at the second)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = orthographic_stage(bpy, 2.0, SIZE)
    rng = np.random.default_rng(5)
    mesh = bpy.data.meshes.new("seeds")
    mesh.from_pydata([tuple(p) for p in rng.uniform(-0.9, 0.9, (count, 3))], [], [])
    radius = mesh.attributes.new("radius", "FLOAT", "POINT")
    radius.data.foreach_set("value", rng.uniform(0.01, 0.12, count).astype(np.float32))
    index = mesh.attributes.new("index_of_material", "INT", "POINT")
    index.data.foreach_set("value", (np.arange(count) % 2).astype(np.int32))
    red, green = emission(bpy, "red", (1.0, 0.1, 0.1)), emission(bpy, "green", (0.1, 1.0, 0.2))
    mesh.materials.append(red)
    mesh.materials.append(green)
    tree = bpy.data.node_groups.new("to points", "GeometryNodeTree")
    group_socket(tree, "Geometry", "INPUT", "NodeSocketGeometry")
    group_socket(tree, "Geometry", "OUTPUT", "NodeSocketGeometry")
    given, out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    to_points = tree.nodes.new("GeometryNodeMeshToPoints")
    attr = tree.nodes.new("GeometryNodeInputNamedAttribute")
    attr.data_type, attr.inputs["Name"].default_value = "FLOAT", "radius"
    material = tree.nodes.new("GeometryNodeSetMaterial")
    material.inputs["Material"].default_value = red
    index_attr = tree.nodes.new("GeometryNodeInputNamedAttribute")
    index_attr.data_type, index_attr.inputs["Name"].default_value = "INT", "index_of_material"
    store = tree.nodes.new("GeometryNodeStoreNamedAttribute")
    store.data_type, store.domain = "INT", "POINT"
    store.inputs["Name"].default_value = "material_index"
    tree.links.new(given.outputs[0], to_points.inputs["Mesh"])
    tree.links.new(attr.outputs["Attribute"], to_points.inputs["Radius"])
    tree.links.new(to_points.outputs[0], material.inputs["Geometry"])
    tree.links.new(material.outputs[0], store.inputs["Geometry"])
    tree.links.new(index_attr.outputs["Attribute"], store.inputs["Value"])
    tree.links.new(store.outputs[0], out.inputs[0])
    ob = bpy.data.objects.new("cloud", mesh)
    ob.modifiers.new("points", "NODES").node_group = tree
    ob.scale = (1.2, 1.2, 1.2)
    ob.rotation_euler = (0.0, 0.0, math.radians(20))
    scene.collection.objects.link(ob)
    return scene


def test_point_cloud_matches_cycles(bpy_addon, tmp_path):
    bpy = bpy_addon
    cloud_scene(bpy)
    cycles, ours = render_cycles_and_warptrace(bpy, tmp_path, 256, 256)
    from addon.engine.errors import ErrorLog
    from addon.engine.export import export_scene

    log = ErrorLog()
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), log)
    assert len(exported.points) == 150 and any("drawn with its first material" in m for m in log.messages)
    assert cycles.mean() > 0.05, "Cycles drew no points: the scene is not what the test means"
    z = assert_agrees(ours, cycles, grid=4, what="point cloud vs Cycles")
    rel = ours.mean(axis=(0, 1)) / cycles.mean(axis=(0, 1)) - 1
    print(f"\nMEASURED point cloud vs Cycles: image mean {np.round(rel * 100, 2).tolist()} %, largest region |z| "
          f"{max(np.abs(v).max() for v in z.values()):.2f}")
