"""Scene export: the evaluated depsgraph becomes the numpy :class:`Scene` (one module per kind of data)."""

from __future__ import annotations

import numpy as np

from ...kernels.scene import Camera, Film, Points, Scene
from ..errors import ErrorLog
from .camera import export_camera, render_resolution
from .lights import export_lights
from .meshes import export_meshes
from .textures import export_textures
from .world import export_world


def export_film(scene) -> Film:
    """Pixel filter (our settings; Cycles' defaults), transparency (Blender's Film > Transparent) and the
    render region (Output > Format > Render Region; Blender itself crops the saved image when asked)."""
    settings = scene.warptrace
    film = Film(filter_type=settings.pixel_filter_type, filter_width=float(settings.filter_width),
                transparent=bool(scene.render.film_transparent))
    r = scene.render
    if r.use_border:
        width, height = render_resolution(r)
        x0, x1 = int(r.border_min_x * width), int(r.border_max_x * width)
        y0, y1 = int(r.border_min_y * height), int(r.border_max_y * height)
        film.region_x, film.region_y = x0, y0
        film.region_width, film.region_height = max(x1 - x0, 1), max(y1 - y0, 1)
    return film


def export_scene(depsgraph, log: ErrorLog, camera: Camera | None = None) -> Scene:
    """Everything the kernels need to render ``depsgraph``'s scene, seen by ``camera`` (world space; the
    viewport's) or else the scene camera. Positions are relative to the camera (float64 subtraction before the
    float32 cast), so scenes far from the world origin keep their precision. Raises ExportError when the scene
    cannot render at all (no camera)."""
    scene = depsgraph.scene_eval
    camera = export_camera(scene, depsgraph, log) if camera is None else camera
    origin = camera.to_world[:3, 3].copy()
    camera.to_world[:3, 3] = 0.0
    meshes, instances = export_meshes(depsgraph, origin, log)
    vertices, triangles, triangle_material, triangle_object, vertex_normals = meshes.arrays()
    materials = meshes.materials
    width, height = render_resolution(scene.render)
    world_radiance, environment = export_world(scene.world, log)
    return Scene(
        width=width,
        height=height,
        camera=camera,
        film=export_film(scene),
        lights=export_lights(depsgraph, origin, log),
        instances=instances,
        textures=export_textures(materials, meshes.corner_uvs, meshes.corner_colours, meshes.instance_corner_uvs,
                                 meshes.instance_corner_colours, log),
        vertices=vertices,
        triangles=triangles,
        triangle_material=triangle_material,
        vertex_normals=vertex_normals,
        material_albedo=np.array([m.albedo for m in materials], np.float32).reshape(-1, 3),
        material_emission=np.array([m.emission for m in materials], np.float32).reshape(-1, 3),
        world_radiance=world_radiance,
        environment=environment,
        points=export_points(meshes),
        origin=origin,
        triangle_object=triangle_object,
        object_names=meshes.object_names,
        object_visibility=np.array(meshes.object_visibility, np.int32),
        material_names=meshes.material_names,
    )


def export_points(meshes) -> Points:
    """The point clouds meshes.add_points read, as one set of spheres."""
    if not meshes.point_radius:
        return Points()
    return Points(np.concatenate(meshes.point_centres), np.concatenate(meshes.point_radius),
                  np.concatenate(meshes.point_material), np.concatenate(meshes.point_object))
