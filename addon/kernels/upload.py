"""Scene upload: the numpy :class:`Scene` becomes Warp arrays and a BVH on one device."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .device import init_warp
from .lights import LightDistribution, build_light_distribution
from .scene import Scene
from .validate import triangle_areas


@wp.struct
class CameraParams:
    """The camera as the integrator reads it (see :class:`scene.Camera` for the conventions)."""

    position: wp.vec3
    right: wp.vec3
    up: wp.vec3
    back: wp.vec3
    """Camera +Z in world space; the camera looks along -back."""
    tan_half: wp.vec2
    shift: wp.vec2
    clip_start: float
    clip_end: float


def camera_params(scene: Scene) -> CameraParams:
    cam = scene.camera
    m = np.asarray(cam.to_world, np.float64)
    c = CameraParams()
    c.position = wp.vec3(*m[:3, 3].astype(np.float32))
    c.right, c.up, c.back = (wp.vec3(*(m[:3, i] / np.linalg.norm(m[:3, i])).astype(np.float32)) for i in range(3))
    c.tan_half = wp.vec2(cam.tan_half_x, cam.tan_half_y)
    c.shift = wp.vec2(cam.shift_x, cam.shift_y)
    c.clip_start = float(max(cam.clip_start, 0.0))
    c.clip_end = float(max(cam.clip_end, c.clip_start))
    return c


@dataclass
class DeviceScene:
    """A sanitized scene resident on ``device``: geometry, BVH, materials, lights, world and camera."""

    device: str
    width: int
    height: int
    num_triangles: int
    mesh: wp.Mesh
    points: wp.array
    indices: wp.array
    triangle_material: wp.array
    albedo: wp.array
    emission: wp.array
    areas: wp.array
    light_triangles: wp.array
    light_cdf: wp.array
    light_pmf: wp.array
    num_lights: int
    lights: LightDistribution
    world: wp.vec3
    camera: CameraParams


def upload_scene(scene: Scene, device: str) -> DeviceScene:
    """Copy a sanitized scene to ``device`` and build its BVH (Warp's default builder for the device)."""
    init_warp()
    tris = np.ascontiguousarray(scene.triangles, np.int32)
    areas = triangle_areas(scene.vertices, tris).astype(np.float32)
    emission_per_triangle = scene.material_emission[scene.triangle_material] if len(tris) else np.zeros((0, 3))
    lights = build_light_distribution(emission_per_triangle, areas)
    # Warp needs at least one element per array, and a BVH at least one triangle: a scene without triangles
    # gets one of zero area, which the watertight test never hits (its determinant is 0).
    verts = scene.vertices if len(tris) else np.zeros((3, 3), np.float32)
    flat = tris.reshape(-1) if len(tris) else np.zeros(3, np.int32)

    def arr(a, dtype):
        a = np.ascontiguousarray(a)
        return wp.array(a if len(a) else np.zeros((1,) + a.shape[1:], a.dtype), dtype=dtype, device=device)

    points = wp.array(verts, dtype=wp.vec3, device=device)
    indices = wp.array(flat, dtype=wp.int32, device=device)
    mesh = wp.Mesh(points=points, indices=indices)
    return DeviceScene(
        device=device,
        width=scene.width,
        height=scene.height,
        num_triangles=len(tris),
        mesh=mesh,
        points=points,
        indices=indices,
        triangle_material=arr(scene.triangle_material, wp.int32),
        albedo=arr(scene.material_albedo, wp.vec3),
        emission=arr(scene.material_emission, wp.vec3),
        areas=arr(areas, wp.float32),
        light_triangles=arr(lights.triangles, wp.int32),
        light_cdf=arr(lights.cdf, wp.float32),
        light_pmf=arr(lights.pmf, wp.float32),
        num_lights=len(lights.triangles),
        lights=lights,
        world=wp.vec3(*scene.world_radiance),
        camera=camera_params(scene),
    )
