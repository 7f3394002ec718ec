"""The exporter against what Blender holds: transforms, modifiers, material slots, camera and world."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("bpy")

import numpy as np  # noqa: E402
import warp as wp  # noqa: E402
from mathutils import Vector  # noqa: E402

from addon.engine.errors import ErrorLog  # noqa: E402
from addon.engine.export import export_scene  # noqa: E402
from addon.kernels.film.camera import CameraParams, generate_camera_ray  # noqa: E402
from addon.kernels.runtime import init_warp  # noqa: E402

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


def light_object(bpy, name: str, kind: str, location, rotation_deg=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0), **props):
    data = bpy.data.lights.new(name, kind)
    for key, value in props.items():
        setattr(data, key, value)
    ob = bpy.data.objects.new(name, data)
    ob.location, ob.rotation_euler, ob.scale = location, [math.radians(a) for a in rotation_deg], scale
    bpy.context.scene.collection.objects.link(ob)
    return ob


def test_light_radiance_per_type_follows_cycles_formula(bpy_addon):
    """Each light type's exported radiance is the formula of Cycles 4.x-5.x for it (../shared/docs/blender.md,
    "Cycles' light conventions"), worked out here from the light's own settings: strength S = colour x power x
    2^exposure; a point or spot of radius r: S / (4π² r²), of radius 0: the intensity S / (4π); a sun of angle θ:
    S / (π sin²(θ/2)), of angle 0: the irradiance S; an area light: S / (π A), A its area with the object's
    scale (π/4 of the box for a disk or ellipse); without Normalize: S / π. Exact to float32 rounding, so a
    factor a few per cent off fails."""
    bpy = bpy_addon
    from blend_scenes import builders

    if bpy.app.version < (4, 5, 0):
        pytest.skip("the formulas here are Blender 4.5's and later's")
    builders.empty_scene(8, 8)
    builders.camera((0.0, -10.0, 0.0), (90.0, 0.0, 0.0))
    colour = (1.0, 0.5, 0.25)
    common = dict(color=colour, exposure=1.0)
    obs = {
        "sphere": light_object(bpy, "Sphere", "POINT", (0, 0, 1), energy=100.0, shadow_soft_size=0.25,
                               use_soft_falloff=False, **common),
        "soft disk": light_object(bpy, "Soft", "POINT", (1, 0, 1), energy=60.0, shadow_soft_size=0.5, **common),
        "point r=0": light_object(bpy, "Delta", "POINT", (2, 0, 1), energy=40.0, shadow_soft_size=0.0, **common),
        "spot": light_object(bpy, "Spot", "SPOT", (3, 0, 1), energy=80.0, shadow_soft_size=0.1, spot_size=1.0,
                             spot_blend=0.3, **common),
        "sun 10°": light_object(bpy, "Sun", "SUN", (0, 0, 5), energy=3.0, angle=math.radians(10.0), **common),
        "sun 0°": light_object(bpy, "Sharp", "SUN", (0, 0, 5), energy=2.0, angle=0.0, **common),
        "square": light_object(bpy, "Square", "AREA", (0, 2, 1), scale=(2.0, 3.0, 1.0), energy=50.0, size=0.5,
                               shape="SQUARE", **common),
        "rectangle": light_object(bpy, "Rect", "AREA", (1, 2, 1), energy=50.0, size=0.5, size_y=0.2,
                                  shape="RECTANGLE", **common),
        "disk": light_object(bpy, "Disk", "AREA", (2, 2, 1), energy=50.0, size=0.6, shape="DISK", **common),
        "ellipse": light_object(bpy, "Ellipse", "AREA", (3, 2, 1), scale=(1.5, 1.0, 1.0), energy=50.0, size=0.6,
                                size_y=0.3, shape="ELLIPSE", **common),
        "area, not normalized": light_object(bpy, "Raw", "AREA", (4, 2, 1), energy=50.0, size=0.5, shape="SQUARE",
                                             normalize=False, **common),
    }
    s, _ = export(bpy)
    strength = {k: np.array(colour) * ob.data.energy * 2.0 for k, ob in obs.items()}
    expected = {
        "sphere": strength["sphere"] / (4 * math.pi**2 * 0.25**2),
        "soft disk": strength["soft disk"] / (4 * math.pi**2 * 0.5**2),
        "point r=0": strength["point r=0"] / (4 * math.pi),
        "spot": strength["spot"] / (4 * math.pi**2 * 0.1**2),
        "sun 10°": strength["sun 10°"] / (math.pi * math.sin(math.radians(5.0)) ** 2),
        "sun 0°": strength["sun 0°"],
        "square": strength["square"] / (math.pi * (0.5 * 2.0) * (0.5 * 3.0)),
        "rectangle": strength["rectangle"] / (math.pi * 0.5 * 0.2),
        "disk": strength["disk"] / (math.pi * math.pi / 4 * 0.6 * 0.6),
        "ellipse": strength["ellipse"] / (math.pi * math.pi / 4 * (0.6 * 1.5) * 0.3),
        "area, not normalized": strength["area, not normalized"] / math.pi,
    }
    names = list(s.lights.names)
    for key, ob in obs.items():
        got = s.lights.radiance[names.index(ob.name)].astype(np.float64)
        print(f"\nMEASURED {key} light radiance: exported {got.round(4).tolist()}, formula "
              f"{expected[key].round(4).tolist()}")
        np.testing.assert_allclose(got, expected[key], rtol=1e-6, err_msg=key)


@wp.kernel
def rays_through(cam: CameraParams, px: wp.array(dtype=int), py: wp.array(dtype=int), ux: wp.array(dtype=float),
                 uy: wp.array(dtype=float), width: int, height: int, ortho: bool, origins: wp.array(dtype=wp.vec3),
                 dirs: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    ray = generate_camera_ray(cam, px[i], py[i], width, height, ux[i], uy[i], 0.5, 0.5, ortho, False)
    origins[i] = ray.origin
    dirs[i] = ray.direction


CAMERAS = {
    "perspective, landscape, shift": dict(type="PERSP", lens=35.0, shift_x=0.1, shift_y=-0.05),
    "perspective, vertical fit, 2:1 pixels": dict(type="PERSP", lens=50.0, sensor_fit="VERTICAL",
                                                  sensor_height=24.0, aspect=(2.0, 1.0)),
    "orthographic, shift": dict(type="ORTHO", ortho_scale=6.0, shift_x=-0.15),
}


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_world_points_project_to_their_pixels(bpy_addon, name):
    """A world point that Blender projects to a place in the frame (bpy_extras' world_to_camera_view, which
    reads the camera's view frame: lens, sensor fit, shift, pixel aspect) lies on the camera ray the kernels
    generate through that place of the exported camera (film/camera.generate_camera_ray, box filter of 1 px
    so that the sample's offset puts it anywhere in its pixel). A field of view 1 % off misses by 1 % of a
    point's distance from the view axis."""
    bpy = bpy_addon
    from bpy_extras.object_utils import world_to_camera_view

    from addon.kernels.film.camera import camera_params
    from blend_scenes import builders

    init_warp()

    settings = dict(CAMERAS[name])
    aspect = settings.pop("aspect", (1.0, 1.0))
    scene = builders.empty_scene(64, 40)
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = aspect
    cam = builders.camera((0.5, -6.0, 1.0), (80.0, 0.0, 10.0))
    for key, value in settings.items():
        setattr(cam.data, key, value)
    scene.warptrace.pixel_filter_type, scene.warptrace.filter_width = "BOX", 1.0
    s, _ = export(bpy)
    rng = np.random.default_rng(1)
    points = np.array(cam.matrix_world)[:3, :3] @ np.c_[rng.uniform(-3, 3, (400, 2)), -rng.uniform(2, 12, 400)].T
    points = points.T + np.array(cam.matrix_world.translation)
    frame = np.array([tuple(world_to_camera_view(scene, cam, Vector(p))) for p in points])
    inside = (frame[:, 0] > 0.01) & (frame[:, 0] < 0.99) & (frame[:, 1] > 0.01) & (frame[:, 1] < 0.99)
    assert inside.sum() > 50, "the points should fill the frame"
    points, frame = points[inside], frame[inside]
    x, y = frame[:, 0] * s.width, frame[:, 1] * s.height  # pixel coordinates, row 0 at the bottom
    px, py = np.floor(x).astype(np.int32), np.floor(y).astype(np.int32)
    # A 1-px box filter's table runs linearly from -0.5 to 0.5 px: u = the offset from the pixel's corner.
    ux, uy = (x - px).astype(np.float32), (y - py).astype(np.float32)
    params = camera_params(s.camera, s.film, "cpu")
    n = len(points)
    origins, dirs = wp.empty(n, dtype=wp.vec3, device="cpu"), wp.empty(n, dtype=wp.vec3, device="cpu")
    arr = lambda a, dt: wp.array(a, dtype=dt, device="cpu")  # noqa: E731
    wp.launch(rays_through, n, [params, arr(px, int), arr(py, int), arr(ux, float), arr(uy, float), s.width,
                                s.height, s.camera.projection == "ORTHO", origins, dirs], device="cpu")
    o, d = origins.numpy().astype(np.float64), dirs.numpy().astype(np.float64)
    q = points - s.origin  # the kernels' positions are relative to the scene's origin
    along = np.einsum("ij,ij->i", q - o, d)
    miss = np.linalg.norm(q - o - along[:, None] * d, axis=1)
    # Float32 rays (the origin, the unit direction, the filter table's interpolation): a few 1e-7 of the
    # distance; 1e-5 of it is 1 % of the field of view's 1e-3 per pixel here.
    print(f"\nMEASURED camera {name}: {n} points, largest miss {np.max(miss / along):.1e} of their distance")
    assert np.all(along > 0)
    assert np.all(miss < 1e-5 * along), f"{name}: a point misses its ray by {np.max(miss / along):.2e} of its distance"


def test_curves_text_surfaces_and_metaballs_drawn_once_as_their_meshes(bpy_addon):
    """Each non-mesh object is drawn once, with the triangles Blender's own conversion to a mesh gives; hair
    curves, which warptrace does not draw, are named in one warning (an empty point cloud draws nothing:
    point clouds are spheres, test_blender_points.py)."""
    bpy = bpy_addon
    from blend_scenes import builders

    builders.empty_scene(16, 16)
    builders.camera((0.0, -20.0, 0.0), (90.0, 0.0, 0.0))
    curve = bpy.data.curves.new("tube", "CURVE")
    curve.dimensions = "3D"
    curve.bevel_depth = 0.2
    spline = curve.splines.new("BEZIER")
    spline.bezier_points.add(1)
    spline.bezier_points[1].co = (3.0, 1.0, 0.0)
    for p in spline.bezier_points:
        p.handle_left_type = p.handle_right_type = "AUTO"
    text = bpy.data.curves.new("label", "FONT")
    text.body = "Warp"
    text.extrude = 0.1
    ball = bpy.data.metaballs.new("blob")
    ball.elements.new().co = (0.0, 0.0, 0.0)
    for k, data in enumerate((curve, text, ball)):
        ob = bpy.data.objects.new(data.name, data)
        ob.location = (4.0 * k - 6.0, 0.0, 0.0)
        bpy.context.scene.collection.objects.link(ob)
    bpy.ops.surface.primitive_nurbs_surface_sphere_add(location=(6.0, 0.0, 0.0))
    bpy.context.object.name = "sheet"
    if hasattr(bpy.data, "pointclouds"):
        bpy.context.scene.collection.objects.link(bpy.data.objects.new("dust", bpy.data.pointclouds.new("dust")))
    if hasattr(bpy.data, "hair_curves"):
        bpy.context.scene.collection.objects.link(bpy.data.objects.new("fur", bpy.data.hair_curves.new("fur")))
    s, log = export(bpy)
    names = ["tube", "label", "blob", "sheet"]
    drawn = {n: int(np.count_nonzero(np.array(s.object_names)[s.triangle_object] == n)) for n in names}

    for ob in list(bpy.context.scene.objects):
        ob.select_set(ob.name in names)
    bpy.context.view_layer.objects.active = bpy.context.scene.objects["tube"]
    bpy.ops.object.convert(target="MESH")
    converted, _ = export(bpy)
    # A converted metaball is a new object ("blob.001"): count by name prefix.
    converted_names = np.array([n.split(".")[0] for n in converted.object_names])
    expected = {n: int(np.count_nonzero(converted_names[converted.triangle_object] == n)) for n in names}
    assert all(expected[n] > 0 for n in names), expected
    assert drawn == expected, "each object drawn once, as its mesh"
    undrawn = [m for m in log.messages if "is not drawn" in m]
    assert len(undrawn) == hasattr(bpy.data, "hair_curves"), log.messages
