"""The exporter against what Blender holds: transforms, modifiers, material slots, camera and world."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("bpy")

import numpy as np  # noqa: E402

from addon.engine.errors import ErrorLog  # noqa: E402
from addon.engine.export import export_scene  # noqa: E402

pytestmark = pytest.mark.usefixtures("bpy_addon")


def export(bpy):
    log = ErrorLog()
    return export_scene(bpy.context.evaluated_depsgraph_get(), log), log


def test_world_space_modifiers_and_material_slots(bpy_addon):
    bpy = bpy_addon
    from blend_scenes import builders

    builders.empty_scene(32, 16)
    cam = builders.camera((1.0, 2.0, 3.0), (90.0, 0.0, 0.0))
    red = builders.material("Red", "diffuse", (1.0, 0.0, 0.0))
    lamp = builders.material("Lamp", "emission", (1.0, 0.5, 0.25), strength=4.0)
    v, f = builders.box_mesh(1.0, 1.0, 1.0)
    ob = builders.mesh_object("Box", v, f, red, location=(10.0, 0.0, 0.0), rotation_z=90.0)
    ob.data.materials.append(lamp)
    ob.data.polygons[1].material_index = 1  # the top face emits
    ob.scale = (2.0, 2.0, 2.0)
    mod = ob.modifiers.new("Array", "ARRAY")
    mod.count = 3
    s, log = export(bpy)

    assert s.num_triangles == 3 * 12, "modifiers are applied (array of 3 boxes of 12 triangles)"
    world = s.vertices.astype(np.float64) + s.origin
    assert np.allclose(s.origin, cam.location), "positions are relative to the camera"
    # The box spans z in [0, 2] (scale 2) and is rotated 90 degrees about z: the array's x offset becomes y.
    assert np.isclose(world[:, 2].min(), 0.0, atol=1e-5) and np.isclose(world[:, 2].max(), 2.0, atol=1e-5)
    assert np.isclose(world[:, 1].max() - world[:, 1].min(), 2.0 * 3, atol=1e-4)
    emitting = np.flatnonzero(s.material_emission[s.triangle_material].sum(axis=1) > 0)
    assert len(emitting) == 3 * 2, "one quad (two triangles) per array copy uses the second slot"
    assert np.allclose(s.material_emission[s.triangle_material[emitting[0]]], [4.0, 2.0, 1.0])
    assert np.allclose(s.material_albedo[s.triangle_material[0]], [1.0, 0.0, 0.0])
    assert (s.width, s.height) == (32, 16)
    assert log.messages == []


def test_camera_as_cycles_computes_it(bpy_addon):
    bpy = bpy_addon
    from blend_scenes import builders

    scene = builders.empty_scene(200, 100)
    cam = builders.camera((0.0, 0.0, 0.0), (90.0, 0.0, 0.0), lens=50.0, sensor=36.0)
    cam.data.shift_x = 0.1
    scene.render.resolution_percentage = 50
    s, _ = export(bpy)
    assert (s.width, s.height) == (100, 50)
    # AUTO fit, landscape: the width fits the 36 mm sensor; half extent 18 / 50 at distance 1.
    assert math.isclose(s.camera.half_x, 0.36) and math.isclose(s.camera.half_y, 0.18)
    assert math.isclose(s.camera.shift_x, 0.1 * 0.72, rel_tol=1e-6)  # shift is a float32 property
    cam.data.sensor_fit = "VERTICAL"
    cam.data.sensor_height = 24.0
    s, _ = export(bpy)
    assert math.isclose(s.camera.half_y, 0.24, rel_tol=1e-6) and math.isclose(s.camera.half_x, 0.48, rel_tol=1e-6)
    # The camera looks along its local -Z: rotated 90 degrees about x, that is world +Y.
    assert np.allclose(-s.camera.to_world[:3, 2], [0.0, 1.0, 0.0], atol=1e-6)


def test_no_material_and_no_world(bpy_addon):
    bpy = bpy_addon
    from blend_scenes import builders

    scene = builders.empty_scene(4, 4)
    builders.camera((0.0, -3.0, 0.0), (90.0, 0.0, 0.0))
    builders.mesh_object("Bare", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
    scene.world = None
    s, log = export(bpy)
    assert np.allclose(s.material_albedo[s.triangle_material], 0.8), "no material: Blender's default grey"
    assert np.allclose(s.world_radiance, 0.0)


def test_no_camera_is_a_clear_error(bpy_addon):
    """Blender itself refuses F12 without a camera ('Cannot render, no camera'); the exporter says the same
    where it is called directly (scripts, other entry points)."""
    bpy = bpy_addon
    from addon.engine.errors import ExportError
    from blend_scenes import builders

    builders.empty_scene(4, 4)
    with pytest.raises(ExportError, match="no camera"):
        export(bpy)
    with pytest.raises(RuntimeError, match="no camera"):
        bpy.context.scene.render.engine = "WARPTRACE"
        bpy.ops.render.render()


@pytest.mark.parametrize("shape", ["icosphere", "monkey_sharp", "cube_flat"])
def test_mesh_arrays_read_what_loop_triangles_hold(bpy_addon, shape):
    """compat.mesh_arrays' fast paths (all-triangle faces read as ``.corner_vert``, per-vertex normals read
    per vertex) give exactly the triangles that Blender's ``loop_triangles`` give, and the exported per-vertex
    normals (corners split where their normals differ) exactly its ``corner_normals``, item by item: an
    all-triangle smooth mesh (no vertex split), a mixed one with a sharp edge (some split), a flat cube (no
    normals)."""
    bpy = bpy_addon
    from addon.engine import compat
    from addon.engine.export.meshes import read_local_mesh
    from blend_scenes import builders

    builders.empty_scene(8, 8)
    if shape == "icosphere":
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=3)
        bpy.ops.object.shade_smooth()
    elif shape == "monkey_sharp":
        bpy.ops.mesh.primitive_monkey_add()
        bpy.ops.object.shade_smooth()
        me = bpy.context.object.data
        sharp = me.attributes.new("sharp_edge", "BOOLEAN", "EDGE")
        for k in range(0, len(me.edges), 40):  # a few sharp edges, inner ones among them
            sharp.data[k].value = True
    else:
        bpy.ops.mesh.primitive_cube_add()
    ob = bpy.context.object.evaluated_get(bpy.context.evaluated_depsgraph_get())
    local = read_local_mesh(ob)
    me = ob.to_mesh()
    try:
        verts, tris, slots, normals = compat.mesh_arrays(me)
        lt = me.loop_triangles
        expected = np.empty(len(lt) * 3, np.int32)
        lt.foreach_get("vertices", expected)
        assert np.array_equal(tris.reshape(-1), expected)
        # the exported mesh has the same corners where Blender has them
        assert np.array_equal(local.vertices[local.triangles].reshape(-1, 3), verts[expected])
        if shape == "cube_flat":
            assert normals is None and local.normals is None
        else:
            corners = np.empty(len(lt) * 3, np.int32)
            lt.foreach_get("loops", corners)
            cn = np.empty(len(me.loops) * 3, np.float32)
            me.corner_normals.foreach_get("vector", cn)
            exported = local.normals[local.triangles].reshape(-1, 3)
            assert np.abs(exported - cn.reshape(-1, 3)[corners]).max() < 1e-5
            split = len(local.vertices) - len(verts)
            if shape == "monkey_sharp":
                assert me.normals_domain == "CORNER"
                assert 0 < split < len(expected) // 4  # a sharp edge splits the corners along it, not all
            else:
                assert split == 0
    finally:
        ob.to_mesh_clear()
