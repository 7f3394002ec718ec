"""A sanitized scene on one device, in the structs the integrator takes: each domain uploads its part
(geometry/upload.py the meshes and their BVHs, kept between renders by a geometry/persistent.GeometryCache;
lights/upload.py the emitters; integrator/materials.py the materials; film/camera.py the camera)."""

from __future__ import annotations

from dataclasses import dataclass

import warp as wp

from ..film.camera import CameraParams, camera_params
from ..geometry.device_geometry import Geometry, InstanceSet
from ..geometry.persistent import GeometryCache, geometry_key
from ..geometry.points import upload_points
from ..geometry.upload import upload_geometry
from ..geometry.visibility import upload_visibility
from ..integrator.features import Features
from ..integrator.materials import Materials, upload_materials
from ..integrator.textures import TextureSet, upload_textures
from ..lights.choice import LightSet
from ..lights.environment import EnvironmentMap, upload_environment
from ..lights.power import LightSelection, scene_lights
from ..lights.upload import upload_lights
from ..options import DEFAULT_OPTIONS, RenderOptions
from ..runtime import device_array, init_warp
from ..scene import Scene


@dataclass
class DeviceScene:
    """A sanitized scene resident on ``device``: geometry with its BVHs, materials, lights, world and camera."""

    device: str
    width: int
    height: int
    num_triangles: int
    geometry: Geometry
    materials: Materials
    textures: TextureSet
    light_set: LightSet
    selection: LightSelection
    light_bvh: wp.Bvh
    instances: InstanceSet
    keep_alive: list
    """Warp objects the structs refer to by id (meshes, BVHs), which must outlive them."""
    world: wp.vec3
    environment: EnvironmentMap
    camera: CameraParams
    reused_geometry: bool = False
    """Whether ``geometry`` and ``instances`` came from a persistent.GeometryCache."""


def upload_scene(scene: Scene, device: str, features: Features, options: RenderOptions = DEFAULT_OPTIONS,
                 cache: GeometryCache | None = None) -> DeviceScene:
    """Copy a sanitized scene to ``device`` as the kernel for ``features`` reads it: its meshes with BVHs built
    as ``options`` say for the device, its lights (light objects split out of the distribution, and the light
    tree, where ``features`` say so), materials, world and camera. With a ``cache``, the meshes and their BVHs
    come from it when the last render it holds had the same geometry."""
    init_warp()
    emitters = scene_lights(scene, features.split_lights)
    bvh_options = options.bvh_for(device)
    key = geometry_key(scene, device, bvh_options) if cache is not None else None
    meshes = cache.get(key) if cache is not None else None
    reused = meshes is not None
    if meshes is None:
        if cache is not None:
            cache.clear()  # the last render's meshes go before these are made, not after
        meshes = upload_geometry(scene, device, bvh_options)
        if cache is not None:
            cache.put(key, meshes)
    geo = Geometry()
    geo.bvh = meshes.bvh
    geo.points = meshes.points
    geo.indices = meshes.indices
    geo.vertex_normals = meshes.vertex_normals
    geo.triangle_material = device_array(scene.triangle_material, wp.int32, device)
    geo.point_cloud, point_objects = upload_points(scene, device)
    upload_visibility(geo, scene, device, features.visibility or features.holdout)
    lights = upload_lights(scene, emitters, features.tree_lights, device)
    return DeviceScene(
        device=device,
        width=scene.width,
        height=scene.height,
        num_triangles=len(scene.triangles),
        geometry=geo,
        materials=upload_materials(scene, device),
        textures=upload_textures(scene, device),
        light_set=lights.light_set,
        selection=lights.selection,
        light_bvh=lights.light_bvh,
        instances=meshes.instances,
        keep_alive=meshes.keep_alive + point_objects,
        reused_geometry=reused,
        world=wp.vec3(*scene.world_radiance),
        environment=upload_environment(scene, scene.textures.luminance, device),
        camera=camera_params(scene.camera, scene.film, device),
    )
