"""The scene camera, converted as Cycles' ``blender/camera.cpp`` converts it.

Sensor fit AUTO fits the larger of ``res_x * aspect_x`` and ``res_y * aspect_y`` to the sensor width;
HORIZONTAL fits the width to ``sensor_width``, VERTICAL the height to ``sensor_height``. Along the fitted axis
the view plane at distance 1 has half extent ``sensor / (2 lens)`` (orthographic: ``ortho_scale / 2`` in scene
units); the other axis is scaled by the aspect ratio. Shift moves the view plane by ``shift`` times the fitted
(full) extent. Depth of field: a round aperture of radius ``lens / (2 f-stop)`` (lens in metres), focused on
the plane through the focus object or at the focus distance. The Blender camera looks along its local -Z.
"""

from __future__ import annotations

import numpy as np

from ...kernels.scene import Camera
from ..errors import ErrorLog, ExportError


def render_resolution(render) -> tuple[int, int]:
    """Pixels rendered: resolution scaled by the percentage, as Blender's BKE_render_resolution does."""
    w = render.resolution_x * render.resolution_percentage // 100
    h = render.resolution_y * render.resolution_percentage // 100
    return max(1, w), max(1, h)


def view_plane(width: int, height: int, aspect_x: float, aspect_y: float, fitted_extent: float,
               sensor_fit: str, shift_x: float, shift_y: float) -> tuple[float, ...]:
    """(half_x, half_y, shift_x, shift_y) of the view plane. ``fitted_extent`` is its full extent along the
    fitted axis: sensor / lens for a perspective camera (at distance 1), ortho_scale for an orthographic one."""
    x_ratio = width * aspect_x
    y_ratio = height * aspect_y
    horizontal = x_ratio > y_ratio if sensor_fit == "AUTO" else sensor_fit == "HORIZONTAL"
    fitted = 0.5 * fitted_extent
    if horizontal:
        half_x, half_y = fitted, fitted * y_ratio / x_ratio
    else:
        half_x, half_y = fitted * x_ratio / y_ratio, fitted
    return half_x, half_y, 2.0 * fitted * shift_x, 2.0 * fitted * shift_y


def camera_to_world(matrix_world) -> np.ndarray:
    """The camera's world matrix without scale (float64)."""
    m = np.array(matrix_world, np.float64)
    for i in range(3):
        norm = np.linalg.norm(m[:3, i])
        if norm > 0:
            m[:3, i] /= norm
    return m


def focus_distance(cam, ob_eval, depsgraph) -> float:
    """Distance of the focal plane, as Cycles measures it: along the view axis to the focus object, else the
    camera's focus distance."""
    dof = cam.dof
    if dof.focus_object is not None:
        view = -np.array(ob_eval.matrix_world.col[2][:3], np.float64)
        view /= max(np.linalg.norm(view), 1e-30)
        target = np.array(dof.focus_object.evaluated_get(depsgraph).matrix_world.translation, np.float64)
        return abs(float(view @ (target - np.array(ob_eval.matrix_world.translation, np.float64))))
    return float(dof.focus_distance)


def export_camera(scene, depsgraph, log: ErrorLog) -> Camera:
    """The scene's active camera; a scene without one cannot render (ExportError)."""
    ob = scene.camera
    if ob is None:
        raise ExportError("the scene has no camera: add one, or set Scene > Camera")
    ob_eval = ob.evaluated_get(depsgraph)
    width, height = render_resolution(scene.render)
    r = scene.render
    result = Camera(to_world=camera_to_world(ob_eval.matrix_world))
    if ob.type != "CAMERA":
        # Cycles renders from any object set as the scene camera, with the default camera's settings.
        log.warn(f"scene camera '{ob.name}' is a {ob.type.lower()}, not a camera; default lens used")
        half_x, half_y, sx, sy = view_plane(width, height, r.pixel_aspect_x, r.pixel_aspect_y, 36.0 / 50.0,
                                            "AUTO", 0.0, 0.0)
        result.half_x, result.half_y, result.clip_start, result.clip_end = half_x, half_y, 0.1, 1000.0
        return result
    cam = ob_eval.data
    if cam.type == "ORTHO":
        result.projection = "ORTHO"
        extent = cam.ortho_scale
    else:
        if cam.type != "PERSP":
            log.warn(f"camera '{ob.name}': {cam.type.lower()} projection is not supported; rendered as perspective")
        sensor = cam.sensor_height if cam.sensor_fit == "VERTICAL" else cam.sensor_width
        extent = sensor / max(cam.lens, 1e-6)
    result.half_x, result.half_y, result.shift_x, result.shift_y = view_plane(
        width, height, r.pixel_aspect_x, r.pixel_aspect_y, extent, cam.sensor_fit, cam.shift_x, cam.shift_y)
    result.clip_start, result.clip_end = max(float(cam.clip_start), 0.0), float(cam.clip_end)
    depth_of_field(result, ob, ob_eval, depsgraph, log)
    return result


def depth_of_field(result: Camera, ob, ob_eval, depsgraph, log: ErrorLog) -> None:
    """The aperture and focus of camera object ``ob`` (evaluated: ``ob_eval``) set on ``result``, where its
    depth of field is on."""
    cam = ob_eval.data
    if not cam.dof.use_dof:
        return
    if cam.type == "ORTHO":
        log.warn(f"camera '{ob.name}': depth of field of orthographic cameras is not supported; ignored")
        return
    # Cycles' aperture: lens in millimetres to metres, radius lens / (2 f-stop).
    result.aperture_radius = cam.lens * 1e-3 / (2.0 * max(cam.dof.aperture_fstop, 1e-5))
    result.focus_distance = max(focus_distance(cam, ob_eval, depsgraph), 1e-6)
    if cam.dof.aperture_blades >= 3 or abs(cam.dof.aperture_ratio - 1.0) > 1e-6:
        log.warn(f"camera '{ob.name}': aperture blades and ratio are not modelled; a round aperture is used")


def camera_from_view(view_matrix, window_matrix, is_perspective: bool) -> Camera:
    """The camera that sees what a view of Blender's viewport shows: ``view_matrix`` (world to view, a rigid
    transform) and ``window_matrix`` (view to clip space, OpenGL's conventions) of a ``RegionView3D``, or of a
    camera (``matrix_world`` inverted, ``calc_matrix_camera``). The view plane and clipping planes are read back
    from the projection. Perspective (glFrustum of l, r, b, t, n, f): P00 = 2n / (r - l), P02 = (r + l) / (r - l),
    P22 = -(f + n) / (f - n), P23 = -2fn / (f - n), so at distance 1 the plane spans l/n to r/n: half width
    1 / P00 about a centre (the shift) P02 / P00; n = P23 / (P22 - 1), f = P23 / (P22 + 1). Orthographic (glOrtho):
    P00 = 2 / (r - l), P03 = -(r + l) / (r - l), P22 = -2 / (f - n), P23 = -(f + n) / (f - n): half width 1 / P00
    about -P03 / P00; n = (P23 + 1) / P22, f = (P23 - 1) / P22. Rows y likewise. A near plane behind the view
    point (Blender's orthographic views clip from behind it) moves the camera back onto it, the kernels' rays
    starting at the camera. The translation is in world space: the caller makes it relative to the scene's
    origin."""
    p = np.array(window_matrix, np.float64)
    result = Camera(to_world=camera_to_world(np.linalg.inv(np.array(view_matrix, np.float64))))
    result.half_x, result.half_y = 1.0 / p[0, 0], 1.0 / p[1, 1]
    if is_perspective:
        result.shift_x, result.shift_y = p[0, 2] / p[0, 0], p[1, 2] / p[1, 1]
        near, far = p[2, 3] / (p[2, 2] - 1.0), p[2, 3] / (p[2, 2] + 1.0)
    else:
        result.projection = "ORTHO"
        result.shift_x, result.shift_y = -p[0, 3] / p[0, 0], -p[1, 3] / p[1, 1]
        near, far = (p[2, 3] + 1.0) / p[2, 2], (p[2, 3] - 1.0) / p[2, 2]
        if near < 0.0:
            result.to_world[:3, 3] += result.to_world[:3, 2] * -near  # along +Z: back, away from the view
            near, far = 0.0, far - near
    result.clip_start, result.clip_end = float(near), float(far)
    return result


def region_camera(region_data, depsgraph, log: ErrorLog) -> Camera:
    """The camera of a 3D viewport's region (``context.region_data``) as it shows the scene: its own view, or,
    looking through the scene camera, that camera's as the region frames it (the region's window matrix holds
    the camera's lens, shift, sensor fit, and the view's zoom and offset), with its depth of field."""
    result = camera_from_view(region_data.view_matrix, region_data.window_matrix, region_data.is_perspective)
    ob = depsgraph.scene_eval.camera
    if region_data.view_perspective == "CAMERA" and ob is not None and ob.type == "CAMERA":
        depth_of_field(result, ob, ob.evaluated_get(depsgraph), depsgraph, log)
    return result
