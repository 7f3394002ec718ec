"""The viewport's Blender side through the bpy module: the camera read back from a view's matrices
(export/camera.camera_from_view) against the scene camera's export, and which depsgraph updates restart the
viewport (viewport.data_changed, viewport.settings_signature)."""

from __future__ import annotations

import pytest

pytest.importorskip("bpy")

import numpy as np  # noqa: E402

from addon.engine.errors import ErrorLog  # noqa: E402
from addon.engine.export.camera import camera_from_view, export_camera  # noqa: E402

pytestmark = pytest.mark.usefixtures("bpy_addon")

FLOAT32_EPS = 2.0 ** -24
"""Rounding of one float32 operation: Blender's matrices are float32."""


def camera_scene(bpy, width, height, kind="PERSP", fit="AUTO", shift=(0.0, 0.0), aspect=(1.0, 1.0)):
    from blend_scenes import builders

    builders.empty_scene(width, height)
    ob = builders.camera((0.4, -3.0, 1.2), (80.0, 5.0, 12.0), lens=35.0, clip_start=0.1)
    cam = ob.data
    cam.type, cam.sensor_fit = kind, fit
    cam.sensor_height, cam.ortho_scale = 20.0, 3.5
    cam.shift_x, cam.shift_y = shift
    cam.clip_end = 100.0
    r = bpy.context.scene.render
    r.pixel_aspect_x, r.pixel_aspect_y = aspect
    return ob


CASES = {
    "perspective, landscape": dict(width=64, height=36),
    "perspective, portrait, shifted": dict(width=30, height=50, shift=(0.1, -0.2)),
    "perspective, vertical fit, pixel aspect 2": dict(width=40, height=40, fit="VERTICAL", aspect=(2.0, 1.0)),
    "orthographic, shifted": dict(width=48, height=32, kind="ORTHO", shift=(-0.15, 0.05)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_view_of_the_scene_camera_is_the_scene_camera(bpy_addon, case):
    """Looking through the camera with its frame filling the view, the view's matrices (those Blender gives
    the region: the camera's inverse world matrix and ``calc_matrix_camera``) give back the exported camera."""
    bpy = bpy_addon
    spec = CASES[case]
    ob = camera_scene(bpy, **spec)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    r = bpy.context.scene.render
    ob_eval = ob.evaluated_get(depsgraph)
    window = ob_eval.calc_matrix_camera(depsgraph, x=spec["width"], y=spec["height"], scale_x=r.pixel_aspect_x,
                                        scale_y=r.pixel_aspect_y)
    view = camera_from_view(ob_eval.matrix_world.inverted(), window, ob.data.type != "ORTHO")
    expected = export_camera(bpy.context.scene, depsgraph, ErrorLog())
    assert view.projection == expected.projection
    # The view plane comes through a float32 matrix and its inverse: a few float32 roundings of it.
    for name in ("half_x", "half_y", "shift_x", "shift_y"):
        assert getattr(view, name) == pytest.approx(getattr(expected, name), rel=8 * FLOAT32_EPS,
                                                    abs=8 * FLOAT32_EPS * expected.half_x), name
    assert np.allclose(view.to_world, expected.to_world, rtol=0, atol=16 * FLOAT32_EPS * 4.0)
    assert view.clip_start == pytest.approx(expected.clip_start, rel=64 * FLOAT32_EPS)
    # The far plane of a perspective projection is P23 / (P22 + 1), and P22 + 1 = -2n / (f - n) is what is
    # left of P22 = -(f + n) / (f - n) after cancelling 1: its float32 rounding grows by (f + n) / (2n).
    far_rel = 8 * FLOAT32_EPS * (1.0 + (expected.clip_end / expected.clip_start if view.projection == "PERSP" else 0))
    assert view.clip_end == pytest.approx(expected.clip_end, rel=far_rel)


def test_an_orthographic_view_clipping_behind_it_starts_its_rays_on_the_near_plane(bpy_addon):
    """Blender's orthographic user views clip from behind the view point; the kernels' rays start at the
    camera, so the camera moves back onto that plane and clips from 0."""
    from mathutils import Matrix

    near, far = -5.0, 7.0
    p = Matrix.Identity(4)
    p[0][0], p[1][1] = 1 / 2.0, 1 / 1.5
    p[2][2], p[2][3] = -2.0 / (far - near), -(far + near) / (far - near)
    view = Matrix.Translation((0.0, 0.0, -10.0))  # the view point at z = 10, looking down -z
    cam = camera_from_view(view, p, is_perspective=False)
    assert cam.projection == "ORTHO" and (cam.half_x, cam.half_y) == pytest.approx((2.0, 1.5))
    assert cam.to_world[:3, 3] == pytest.approx((0.0, 0.0, 15.0), abs=1e-5)
    assert (cam.clip_start, cam.clip_end) == pytest.approx((0.0, far - near), abs=1e-5)


def updates_after(bpy, edit):
    """(data_changed, (settings_key, objects_key) before, after) for the depsgraph update ``edit`` causes."""
    from addon.engine.viewport import data_changed, objects_key, settings_key

    seen = {}

    def handler(scene, depsgraph):
        seen["changed"] = data_changed(depsgraph)
        seen["after"] = settings_key(depsgraph.scene_eval), objects_key(depsgraph)

    depsgraph = bpy.context.evaluated_depsgraph_get()
    before = settings_key(depsgraph.scene_eval), objects_key(depsgraph)
    bpy.app.handlers.depsgraph_update_post.append(handler)
    try:
        edit()
        bpy.context.view_layer.update()
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(handler)
    assert seen, "no depsgraph update came"
    return seen["changed"], before, seen["after"]


def test_what_restarts_the_viewport(bpy_addon):
    bpy = bpy_addon
    from blend_scenes import builders
    from addon.engine.viewport import settings_key

    builders.empty_scene(32, 32)
    builders.camera((0.0, -4.0, 1.0), (90.0, 0.0, 0.0))
    red = builders.material("Red", "diffuse", (0.8, 0.1, 0.1))
    v, f = builders.box_mesh(1.0, 1.0, 1.0)
    box = builders.mesh_object("Box", v, f, red)
    other = builders.mesh_object("Other", v, f, red, location=(3.0, 0.0, 0.0))
    bpy.context.view_layer.update()

    changed, before, after = updates_after(bpy, lambda: other.select_set(not other.select_get()))
    assert not changed and before == after, "a selection restarted the viewport"
    changed, _, _ = updates_after(bpy, lambda: setattr(red.node_tree.nodes["Diffuse BSDF"].inputs["Color"],
                                                       "default_value", (0.1, 0.1, 0.8, 1.0)))
    assert changed, "a material's colour did not"
    changed, _, _ = updates_after(bpy, lambda: box.location.__setitem__(0, 0.5))
    assert changed, "moving an object did not"
    changed, before, after = updates_after(bpy, lambda: other.hide_set(True))
    assert before[1] != after[1], "hiding an object did not"
    changed, before, after = updates_after(bpy, lambda: setattr(bpy.context.scene.render, "resolution_x", 64))
    assert not changed and before == after, "the output resolution restarted it (the region has its own size)"
    # A render setting set from Python updates no depsgraph: the viewport compares the settings at each redraw.
    before = settings_key(bpy.context.scene)
    bpy.context.scene.warptrace.seed += 1
    assert settings_key(bpy.context.scene) != before, "a render setting did not"
