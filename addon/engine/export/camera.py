"""The scene camera, converted as Cycles' ``blender/camera.cpp`` converts it.

Sensor fit AUTO fits the larger of ``res_x * aspect_x`` and ``res_y * aspect_y`` to the sensor width;
HORIZONTAL fits the width to ``sensor_width``, VERTICAL the height to ``sensor_height``. Along the fitted axis
the view plane at distance 1 has half extent ``sensor / (2 lens)``; the other axis is scaled by the aspect
ratio. Shift moves the view plane by ``shift`` times the fitted (full) extent. The Blender camera looks along
its local -Z.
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


def view_plane(width: int, height: int, aspect_x: float, aspect_y: float, lens: float, sensor_width: float,
               sensor_height: float, sensor_fit: str, shift_x: float, shift_y: float) -> tuple[float, ...]:
    """(tan_half_x, tan_half_y, shift_x, shift_y) of the view plane at distance 1."""
    x_ratio = width * aspect_x
    y_ratio = height * aspect_y
    if sensor_fit == "AUTO":
        horizontal, sensor = x_ratio > y_ratio, sensor_width
    elif sensor_fit == "HORIZONTAL":
        horizontal, sensor = True, sensor_width
    else:
        horizontal, sensor = False, sensor_height
    fitted = 0.5 * sensor / max(lens, 1e-6)
    if horizontal:
        tan_x, tan_y = fitted, fitted * y_ratio / x_ratio
    else:
        tan_x, tan_y = fitted * x_ratio / y_ratio, fitted
    return tan_x, tan_y, 2.0 * fitted * shift_x, 2.0 * fitted * shift_y


def camera_to_world(matrix_world) -> np.ndarray:
    """The camera's world matrix without scale (float64)."""
    m = np.array(matrix_world, np.float64)
    for i in range(3):
        norm = np.linalg.norm(m[:3, i])
        if norm > 0:
            m[:3, i] /= norm
    return m


def export_camera(scene, depsgraph, log: ErrorLog) -> Camera:
    """The scene's active camera; a scene without one cannot render (ExportError)."""
    ob = scene.camera
    if ob is None:
        raise ExportError("the scene has no camera: add one, or set Scene > Camera")
    ob_eval = ob.evaluated_get(depsgraph)
    width, height = render_resolution(scene.render)
    r = scene.render
    if ob.type == "CAMERA":
        cam = ob_eval.data
        if cam.type != "PERSP":
            log.warn(f"camera '{ob.name}': {cam.type.lower()} projection is not supported yet; rendered as perspective")
        params = (cam.lens, cam.sensor_width, cam.sensor_height, cam.sensor_fit, cam.shift_x, cam.shift_y)
        clip = (cam.clip_start, cam.clip_end)
    else:
        # Cycles renders from any object set as the scene camera, with the default camera's settings.
        log.warn(f"scene camera '{ob.name}' is a {ob.type.lower()}, not a camera; default lens used")
        params, clip = (50.0, 36.0, 24.0, "AUTO", 0.0, 0.0), (0.1, 1000.0)
    tan_x, tan_y, sx, sy = view_plane(width, height, r.pixel_aspect_x, r.pixel_aspect_y, *params)
    return Camera(to_world=camera_to_world(ob_eval.matrix_world), tan_half_x=tan_x, tan_half_y=tan_y,
                  shift_x=sx, shift_y=sy, clip_start=max(float(clip[0]), 0.0), clip_end=float(clip[1]))
