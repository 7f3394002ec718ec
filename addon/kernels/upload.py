"""Scene upload: the numpy :class:`Scene` becomes Warp arrays and a BVH on one device."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .bvh import (CHILDREN4, NODE, NODE4, FlatBvh, TreeTooDeep, WideBvh, build_box_bvh, build_bvh,
                  build_bvh_in_halves, collapse, concatenate, leaf_points)
from .camera import CameraParams, camera_params
from .sah import build_sah
from .device import cpu_threads, init_warp
from .analytic_lights import AnalyticLight
from .features import hittable_with_extent, meetable_suns, splits_lights
from .integrator import Materials
from .light_choice import LightSet
from .light_tree import LightTree, LightTreeArrays, build_light_tree
from .traversal import Geometry, InstanceSet, TriangleBvh
from .lights import SELECTION_WEIGHTS, LightSelection, build_light_selection
from .persistent import GeometryCache, geometry_key
from .scene import LIGHT_FLAGS, LIGHT_KINDS, Lights
from .scene import Scene
from .validate import triangle_areas


@dataclass
class DeviceScene:
    """A sanitized scene resident on ``device``: geometry with its BVH (bvh.py), materials, lights, world and camera,
    in the structs the integrator takes."""

    device: str
    width: int
    height: int
    num_triangles: int
    geometry: Geometry
    materials: Materials
    light_set: LightSet
    selection: LightSelection
    light_bvh: wp.Bvh
    instances: InstanceSet
    keep_alive: list
    """Warp objects the structs refer to by id (meshes, BVHs), which must outlive them."""
    world: wp.vec3
    camera: CameraParams
    reused_geometry: bool = False
    """Whether ``geometry`` and ``instances`` came from a persistent.GeometryCache."""


SMALL_MESH_LEAF_SIZE = {"cpu": 2, "cuda": None}
"""Most triangles per BVH leaf of a mesh of at most ``SMALL_MESH_TRIANGLES``, per kind of device (None: Warp's
default, 4). Measured (benchmarks/levers.py, lever ``leaf``): on the CPU, leaves of 2 trace the Cornell box
about 20% faster than leaves of 4 and a 1.6M-triangle mesh no faster, while its SAH build takes 0.1-0.4 s
longer; so larger meshes keep Warp's default."""
SMALL_MESH_TRIANGLES = 100_000


def mesh_leaf_size(device: str, num_triangles: int) -> int | None:
    if num_triangles > SMALL_MESH_TRIANGLES:
        return None
    return SMALL_MESH_LEAF_SIZE["cuda" if str(device).startswith("cuda") else "cpu"]


MESH_BVH_BUILDER = {"cpu": "sah", "cuda": None}
"""Warp's BVH builder for meshes of at most ``SMALL_MESH_TRIANGLES``, per kind of device (None: Warp's default,
SAH on the CPU and LBVH on CUDA; or "sah", "median", "lbvh", "cubql")."""
LARGE_MESH_BVH_BUILDER = {"cpu": "cubql", "cuda": None}
"""The same for larger meshes. Measured on the CPU (``benchmarks/render_npz.py --builder sah cubql``, 160²,
48 spp, two runs each): cuBQL's tree traces as fast at 1.6 M triangles (million: 0.89-0.92 against 0.90-0.95 M
samples/s) and its setup is 0.6 s shorter (0.79-0.90 against 1.42-1.56 s), while on small meshes SAH's tree is
5-13 % faster (cornell 1.43 against 1.35, many_lights 1.72 against 1.50, instanced 0.73 against 0.70)."""


TOP_LEVEL_LEAF_SIZE = 1
"""Most instances per leaf of the wide top-level tree (Warp's SAH builder on the instance bounds). Measured on
the CPU (instanced, 2,500 instances, 160², 48 spp, two runs each): leaves of 1 / 2 / 4 give 1.13 / 1.03-1.07 /
0.99 M samples/s, since each instance's own box is then tested in its parent node."""


OWN_SAH_TRIANGLES = (1_000, 20_000)
"""CPU meshes of more than the first and at most the second count of triangles get our own binned-SAH tree
(sah.build_sah) instead of Warp's. Measured (one CPU thread, diffuse rays, wide trees, same hits): our tree
traces many_lights' 8,164 triangles at 8.3-9.0 against 6.3-6.7 M rays/s, the instanced 4,970-triangle sphere at
2.0-2.1 against 1.85-1.9, wavy grids of 968 to 9,800 triangles 4-6 % faster, but the Cornell box's 42 11 %
slower; it builds in about 10 µs per triangle (0.07 s at 10k, 1.1 s at 100k, where Warp's takes 0.05 s)."""


def mesh_bvh_builder(device: str, num_triangles: int) -> str | None:
    kind = "cuda" if str(device).startswith("cuda") else "cpu"
    return (MESH_BVH_BUILDER if num_triangles <= SMALL_MESH_TRIANGLES else LARGE_MESH_BVH_BUILDER)[kind]


def device_array(a: np.ndarray, dtype, device: str) -> wp.array:
    """``a`` as a Warp array on ``device``; an empty ``a`` becomes one element of zeros (Warp needs at least
    one per array). On the CPU it shares numpy's memory instead of copying it (the uploaded arrays are only
    read, and the Warp array keeps ``a`` alive): 0.1 s less for 1.6 M triangles."""
    a = np.ascontiguousarray(a)
    if not len(a):
        a = np.zeros((1,) + a.shape[1:], a.dtype)
    return wp.array(a, dtype=dtype, device=device, copy=False)


def mesh_bvh(points: wp.array, indices: wp.array, wide: bool = False) -> FlatBvh | WideBvh:
    """A mesh's BVH, laid out by bvh.py, binary or (``wide``) collapsed to a BVH4: on the CPU our own SAH tree
    for ``OWN_SAH_TRIANGLES``, and large meshes built in two halves at once; otherwise Warp's
    ``mesh_bvh_builder`` with leaves of ``mesh_leaf_size``."""
    device, n = str(points.device), indices.shape[0] // 3
    leaf = mesh_leaf_size(device, n)
    if device == "cpu" and OWN_SAH_TRIANGLES[0] < n <= OWN_SAH_TRIANGLES[1]:
        corners = points.numpy()[indices.numpy().reshape(-1, 3)]
        tree = build_sah(corners.min(axis=1), corners.max(axis=1))
    elif device == "cpu" and n > SMALL_MESH_TRIANGLES and cpu_threads() > 1:
        try:
            return build_bvh_in_halves(points, indices.numpy().reshape(-1, 3), mesh_bvh_builder(device, n), leaf,
                                       wide)
        except TreeTooDeep:  # cuBQL went deeper than the stack: SAH stops splitting in time
            tree = build_bvh(points, indices, "sah", leaf)
    else:
        try:
            tree = build_bvh(points, indices, mesh_bvh_builder(device, n), leaf)
        except TreeTooDeep:
            tree = build_bvh(points, indices, "sah", leaf)
    # Every tree here fits the binary stack, so its collapse fits the wide one.
    return collapse(tree) if wide else tree


def upload_triangle_bvh(tree: FlatBvh | WideBvh, points: wp.array, device: str,
                        indices: wp.array | None = None) -> TriangleBvh:
    """``tree`` on ``device``, its leaves' vertices gathered from ``points`` and ``indices`` (three per
    triangle), or, without ``indices``, ``points`` those vertices already (three per leaf slot). The pair of
    node arrays of the other width holds one unused element."""
    b = TriangleBvh()
    wide = isinstance(tree, WideBvh)
    b.nodes = wp.zeros(1, dtype=NODE, device=device) if wide else wp.array(tree.nodes, dtype=NODE, device=device)
    b.children = device_array(np.zeros((0, 4), np.int32) if wide else tree.children, wp.vec4i, device)
    b.wide_nodes = (wp.array(tree.nodes, dtype=NODE4, device=device) if wide
                    else wp.zeros(1, dtype=NODE4, device=device))
    b.wide_children = device_array(tree.children if wide else np.zeros((0, 8), np.int32), CHILDREN4, device)
    b.leaf_triangles = device_array(tree.leaf_triangles, wp.int32, device)
    b.leaf_points = points if indices is None else leaf_points(points, indices, b.leaf_triangles)
    return b


@dataclass
class MeshGeometry:
    """The part of a DeviceScene that a render with the same geometry can reuse (persistent.GeometryCache):
    the world mesh's tree, vertices, indices and normals, and the instances."""

    bvh: TriangleBvh
    points: wp.array
    indices: wp.array
    vertex_normals: wp.array
    instances: InstanceSet
    keep_alive: list


def upload_geometry(scene: Scene, device: str, wide_bvh: bool) -> MeshGeometry:
    """The sanitized scene's meshes on ``device`` with their BVHs (binary, or wide if ``wide_bvh``)."""
    tris = np.ascontiguousarray(scene.triangles, np.int32)
    # Warp needs at least one element per array, and a BVH at least one triangle: a scene without triangles
    # gets one of zero area, which the watertight test never hits (its determinant is 0).
    verts = scene.vertices if len(tris) else np.zeros((3, 3), np.float32)
    flat = tris.reshape(-1) if len(tris) else np.zeros(3, np.int32)
    points = device_array(verts, wp.vec3, device)
    indices = device_array(flat, wp.int32, device)
    world_bvh = mesh_bvh(points, indices, wide_bvh)
    smooth = scene.vertex_normals is not None or scene.instances.vertex_normals is not None
    normals = scene.vertex_normals if len(tris) else None
    if normals is None:
        # flat here (and smooth in the instances, or nowhere): zero normals, the triangles' own
        normals = np.zeros((len(verts) if smooth else 1, 3), np.float32)
    instances, instance_objects = upload_instances(scene, device, smooth, wide_bvh)
    return MeshGeometry(upload_triangle_bvh(world_bvh, points, device, indices), points, indices,
                        device_array(normals, wp.vec3, device), instances, instance_objects)


def upload_scene(scene: Scene, device: str, light_tree: bool = False, wide_bvh: bool = False,
                 cache: GeometryCache | None = None) -> DeviceScene:
    """Copy a sanitized scene to ``device`` and build its BVHs (binary, or wide if ``wide_bvh``:
    features.wide_bvh), and the light tree if ``light_tree`` (features.tree_lights). With a ``cache``, the
    meshes and their BVHs come from it when the last render it holds had the same geometry."""
    init_warp()
    tris = np.ascontiguousarray(scene.triangles, np.int32)
    emission_per_triangle = scene.material_emission[scene.triangle_material] if len(tris) else np.zeros((0, 3))
    # Areas matter only where a triangle emits (its power, and the pdf of a point on it); elsewhere 0.
    emissive = np.flatnonzero(np.any(emission_per_triangle > 0, axis=1))
    areas = np.zeros(len(tris), np.float32)
    areas[emissive] = triangle_areas(scene.vertices, tris[emissive])
    sun_disc = sun_area(scene)
    selection = build_light_selection(emission_per_triangle, areas, analytic_powers(scene, sun_disc),
                                      splits_lights(scene))

    key = geometry_key(scene, device, wide_bvh) if cache is not None else None
    meshes = cache.get(key) if cache is not None else None
    reused = meshes is not None
    if meshes is None:
        if cache is not None:
            cache.clear()  # the last render's meshes go before these are made, not after
        meshes = upload_geometry(scene, device, wide_bvh)
        if cache is not None:
            cache.put(key, meshes)
    geo = Geometry()
    geo.bvh = meshes.bvh
    geo.points = meshes.points
    geo.indices = meshes.indices
    geo.vertex_normals = meshes.vertex_normals
    geo.triangle_material = device_array(scene.triangle_material, wp.int32, device)

    mats = Materials()
    mats.albedo = device_array(scene.material_albedo, wp.vec3, device)
    mats.emission = device_array(scene.material_emission, wp.vec3, device)

    ls = LightSet()
    ls.cdf = device_array(selection.cdf, wp.float32, device)
    ls.count = selection.count
    ls.triangles = device_array(selection.triangles, wp.int32, device)
    ls.num_triangles = len(selection.triangles)
    ls.triangle_pmf = device_array(selection.triangle_pmf, wp.float32, device)
    ls.areas = device_array(areas, wp.float32, device)
    structs = analytic_structs(scene.lights, selection.analytic_pmf)
    ls.lights = wp.array(structs or [AnalyticLight()], dtype=AnalyticLight, device=device)
    ls.num_lights = len(structs)
    meetable = np.flatnonzero(hittable_with_extent(scene)).astype(np.int32)
    lowers, uppers = light_bounds(scene.lights, meetable)
    bvh = wp.Bvh(wp.array(lowers, dtype=wp.vec3, device=device), wp.array(uppers, dtype=wp.vec3, device=device))
    ls.bvh = bvh.id
    ls.bvh_lights = device_array(meetable, wp.int32, device)
    suns = np.flatnonzero(meetable_suns(scene)).astype(np.int32)
    ls.suns = device_array(suns, wp.int32, device)
    ls.num_suns = len(suns)
    ls.tree = upload_light_tree(light_tree_of(scene, selection, sun_disc, light_tree), device)
    triangle_entry = np.full(len(tris) if light_tree else 1, -1, np.int32)
    if light_tree:
        triangle_entry[selection.triangles] = np.arange(len(selection.triangles), dtype=np.int32)
    ls.triangle_entry = device_array(triangle_entry, wp.int32, device)

    return DeviceScene(
        device=device,
        width=scene.width,
        height=scene.height,
        num_triangles=len(tris),
        geometry=geo,
        materials=mats,
        light_set=ls,
        selection=selection,
        light_bvh=bvh,
        instances=meshes.instances,
        keep_alive=meshes.keep_alive,
        reused_geometry=reused,
        world=wp.vec3(*scene.world_radiance),
        camera=camera_params(scene.camera, scene.film, device),
    )


def scene_radius(scene: Scene) -> float:
    """Radius of a sphere around everything: what a sun's irradiance falls on, for its power."""
    pts = [scene.vertices.reshape(-1, 3), scene.lights.position.reshape(-1, 3)]
    pts = np.concatenate([p for p in pts if len(p)]) if any(len(p) for p in pts) else np.zeros((1, 3))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)


def sun_area(scene: Scene) -> float:
    """π R² of the sphere around the scene: the area a sun's irradiance is counted over as power (1 without a
    sun, where nothing uses it; the scene radius costs a pass over every vertex)."""
    if not np.any(scene.lights.kind == LIGHT_KINDS["SUN"]):
        return 1.0
    return float(np.pi * scene_radius(scene) ** 2)


def analytic_powers(scene: Scene, sun_area: float) -> np.ndarray:
    """Power of each light object, the weight next-event estimation picks it with (0 if it lights no diffuse
    surface). Spot lights count the cone's share of the sphere; suns their irradiance over ``sun_area`` (see
    the function of that name)."""
    L = scene.lights
    if len(L) == 0:
        return np.zeros(0)
    lum = np.maximum(L.radiance.astype(np.float64) @ SELECTION_WEIGHTS, 0.0)
    r = L.radius.astype(np.float64)
    kind = L.kind
    power = np.zeros(len(L))
    point_like = (kind == LIGHT_KINDS["POINT"]) | (kind == LIGHT_KINDS["SPOT"])
    power = np.where(point_like & (r > 0), lum * 4 * np.pi**2 * r**2, power)
    power = np.where(point_like & (r <= 0), lum * 4 * np.pi, power)
    cone = np.clip((1.0 - L.cos_half.astype(np.float64)) / 2.0, 1e-3, 1.0)
    power = np.where(kind == LIGHT_KINDS["SPOT"], power * cone, power)
    omc = L.one_minus_cos_half.astype(np.float64)
    irradiance = np.where(omc > 0, lum * np.pi * omc * (2 - omc), lum)
    power = np.where(kind == LIGHT_KINDS["SUN"], irradiance * sun_area, power)
    area = (kind == LIGHT_KINDS["AREA_RECT"]) | (kind == LIGHT_KINDS["AREA_ELLIPSE"])
    power = np.where(area, lum * np.pi * L.area.astype(np.float64), power)
    return np.where((L.flags & LIGHT_FLAGS["VISIBLE_DIFFUSE"]) != 0, power, 0.0)


def irradiance_per_power(selection: LightSelection, scene: Scene, sun_area: float) -> np.ndarray:
    """Per entry of the light distribution, (E,) float64: the irradiance it gives per unit of its power, at
    unit distance (a sun: at any), in the units its power was counted in (lights.triangle_powers,
    analytic_powers), so that the light tree weighs a triangle and a point light of the same effect alike."""
    tri_scale = np.full(len(selection.triangles), 0.5 / np.pi)  # power 2 π A L, irradiance about A L / d²
    L = scene.lights
    if selection.split_analytic or len(L) == 0:
        return tri_scale
    kind = L.kind
    area = (kind == LIGHT_KINDS["AREA_RECT"]) | (kind == LIGHT_KINDS["AREA_ELLIPSE"])
    # Power π A L for area lights, 4 π I for point and spot lights, E sun_area for suns.
    scale = np.where(kind == LIGHT_KINDS["SUN"], 1.0 / sun_area, np.where(area, 1.0 / np.pi, 0.25 / np.pi))
    return np.concatenate([tri_scale, scale])


def upload_light_tree(arrays: LightTreeArrays, device: str) -> LightTree:
    """The tree on ``device``: per node (lower corner, Φ) and (upper corner, radius), and the distant emitters."""
    t = LightTree()
    t.lower = device_array(np.c_[arrays.lower, arrays.intensity].astype(np.float32), wp.vec4, device)
    t.upper = device_array(np.c_[arrays.upper, arrays.radius].astype(np.float32), wp.vec4, device)
    t.children = device_array(arrays.children, wp.vec2i, device)
    t.parent = device_array(arrays.parent, wp.int32, device)
    t.entry_leaf = device_array(arrays.entry_leaf, wp.int32, device)
    t.root = arrays.root
    t.distant = device_array(arrays.distant, wp.vec4, device)
    t.distant_cone = device_array(arrays.distant_cone, wp.vec2, device)
    t.distant_entry = device_array(arrays.distant_entry, wp.int32, device)
    t.num_distant = len(arrays.distant_entry)
    return t


def light_tree_of(scene: Scene, selection: LightSelection, sun_area: float, use_tree: bool) -> LightTreeArrays:
    """The light tree over the entries of ``selection``: emissive triangles bounded by their boxes, light
    objects by ``light_bounds``, suns as distant emitters, each weighing its pmf times its irradiance per unit
    power (``irradiance_per_power``). A one-node placeholder where the scene does not use it."""
    if not use_tree or selection.count == 0:
        return build_light_tree(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    v = scene.vertices[scene.triangles[selection.triangles]].astype(np.float64)
    lowers, uppers = [v.min(axis=1)], [v.max(axis=1)]
    pmf = [selection.triangle_pmf[selection.triangles].astype(np.float64)]
    directions = [np.full((len(selection.triangles), 3), np.nan)]
    cos_half = [np.ones(len(selection.triangles))]
    L = scene.lights
    if not selection.split_analytic and len(L):
        lo, hi = light_bounds(L, np.arange(len(L)))
        lowers.append(lo)
        uppers.append(hi)
        pmf.append(selection.analytic_pmf.astype(np.float64))
        # Suns are distant emitters: the direction towards them (their Φ: an irradiance).
        sun = L.kind == LIGHT_KINDS["SUN"]
        directions.append(np.where(sun[:, None], -L.direction.astype(np.float64), np.nan))
        cos_half.append(1.0 - L.one_minus_cos_half.astype(np.float64))
    phi = np.concatenate(pmf) * irradiance_per_power(selection, scene, sun_area)
    return build_light_tree(np.concatenate(lowers), np.concatenate(uppers), phi,
                            np.concatenate(directions), np.concatenate(cos_half))


def analytic_structs(L: Lights, pmf: np.ndarray) -> list:
    out = []
    for i in range(len(L)):
        s = AnalyticLight()
        s.kind, s.flags, s.soft_falloff = int(L.kind[i]), int(L.flags[i]), int(L.soft_falloff[i])
        s.position, s.direction = wp.vec3(*L.position[i]), wp.vec3(*L.direction[i])
        s.axis_u, s.axis_v = wp.vec3(*L.axis_u[i]), wp.vec3(*L.axis_v[i])
        s.spot_x, s.spot_y, s.spot_z = (wp.vec3(*L.spot_rows[i][k]) for k in range(3))
        s.radiance = wp.vec3(*L.radiance[i])
        s.radius, s.cos_half = float(L.radius[i]), float(L.cos_half[i])
        s.one_minus_cos_half, s.spot_smooth = float(L.one_minus_cos_half[i]), float(L.spot_smooth[i])
        s.area, s.pmf = float(L.area[i]), float(pmf[i])
        out.append(s)
    return out


def light_bounds(L: Lights, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned boxes of the lights ``indices`` for the light BVH (one far-away empty box if none)."""
    if len(indices) == 0:
        far = np.full((1, 3), 1e30, np.float32)
        return far, far
    c = L.position[indices].astype(np.float64)
    ext = np.abs(L.axis_u[indices]) + np.abs(L.axis_v[indices]) + L.radius[indices, None]
    pad = 1e-6 * (np.abs(c).max(axis=1, keepdims=True) + ext.max(axis=1, keepdims=True))
    return (c - ext - pad).astype(np.float32), (c + ext + pad).astype(np.float32)


def upload_instances(scene: Scene, device: str, smooth: bool, wide: bool) -> tuple[InstanceSet, list]:
    """Each unique mesh's BVH (one TriangleBvh for all), the instance transforms both ways, and a BVH over
    instance bounds."""
    I = scene.instances
    s = InstanceSet()
    keep: list = []

    # A mesh whose every triangle was dropped gets a zero-area stand-in that nothing hits; with no instances at
    # all, one stand-in tree that nothing reaches (the top level is empty).
    stand_in = (np.zeros((3, 3), np.float32), np.array([[0, 1, 2]], np.int32))
    meshes = []
    for m in range(I.num_meshes):
        t = I.triangles[I.mesh_triangle_start[m]:I.mesh_triangle_start[m + 1]]
        meshes.append((I.vertices[I.mesh_vertex_start[m]:I.mesh_vertex_start[m + 1]], t) if len(t) else stand_in)
    trees, corners = [], []
    for v, t in meshes or [stand_in]:
        points, indices = device_array(v, wp.vec3, device), device_array(t.reshape(-1), wp.int32, device)
        trees.append(mesh_bvh(points, indices, wide))
        corners.append(leaf_points(points, indices, device_array(trees[-1].leaf_triangles, wp.int32, device)))
    tree, roots = concatenate(trees)
    all_corners = wp.empty(sum(c.shape[0] for c in corners), dtype=wp.vec3, device=device)
    for c, start in zip(corners, np.cumsum([0] + [c.shape[0] for c in corners])):
        wp.copy(all_corners, c, dest_offset=int(start))
    s.count = len(I)
    s.bvh = upload_triangle_bvh(tree, all_corners, device)
    s.mesh_root = device_array(roots, wp.int32, device)
    s.mesh_triangle_start = device_array(I.mesh_triangle_start[:-1].astype(np.int32), wp.int32, device)
    s.instance_mesh = device_array(I.instance_mesh, wp.int32, device)
    to_world = I.instance_transform.astype(np.float64)
    to_object = np.linalg.inv(to_world) if len(I) else np.zeros((0, 4, 4))
    s.to_world = device_array(to_world.astype(np.float32), wp.mat44, device)
    s.to_object = device_array(to_object.astype(np.float32), wp.mat44, device)
    s.material_start = device_array(I.instance_material_start, wp.int32, device)
    s.materials = device_array(I.instance_materials, wp.int32, device)
    s.triangle_slot = device_array(I.triangle_slot, wp.int32, device)
    normals = I.vertex_normals
    if normals is None:
        normals = np.zeros((len(I.vertices) if smooth else 1, 3), np.float32)
    s.vertex_normals = device_array(normals, wp.vec3, device)
    if smooth:  # each triangle's vertices among all meshes' (the normals' numbering)
        mesh_of_triangle = np.repeat(np.arange(I.num_meshes), np.diff(I.mesh_triangle_start))
        vertex_start = I.mesh_vertex_start[:-1].astype(np.int32)[mesh_of_triangle]
        s.indices = device_array((I.triangles + vertex_start[:, None]).reshape(-1), wp.int32, device)
    else:
        s.indices = wp.zeros(1, dtype=wp.int32, device=device)
    # Instance bounds: the 8 corners of each mesh's box, transformed (float64), padded by a relative margin.
    if len(I):
        lowers, uppers = np.array([v.min(axis=0) for v, _ in meshes]), np.array([v.max(axis=0) for v, _ in meshes])
        lo, hi = lowers[I.instance_mesh], uppers[I.instance_mesh]
        corners = np.stack([np.where(np.array([(k >> j) & 1 for j in range(3)], bool), hi, lo) for k in range(8)], 1)
        world = corners @ to_world[:, :3, :3].transpose(0, 2, 1) + to_world[:, None, :3, 3]
        wlo, whi = world.min(axis=1), world.max(axis=1)
        pad = 1e-6 * (np.abs(world).max(axis=1) + (whi - wlo))
        wlo, whi = (wlo - pad).astype(np.float32), (whi + pad).astype(np.float32)
    else:
        wlo = whi = np.full((1, 3), 1e30, np.float32)
    lowers, uppers = wp.array(wlo, dtype=wp.vec3, device=device), wp.array(whi, dtype=wp.vec3, device=device)
    if wide:
        top = collapse(build_box_bvh(lowers, uppers, "sah", TOP_LEVEL_LEAF_SIZE))
        s.tlas = wp.uint64(0)
        s.top_nodes = wp.array(top.nodes, dtype=NODE4, device=device)
        s.top_children = device_array(top.children, CHILDREN4, device)
        s.top_items = device_array(top.leaf_triangles, wp.int32, device)
    else:
        tlas = wp.Bvh(lowers, uppers)
        keep.append(tlas)
        s.tlas = tlas.id
        s.top_nodes = wp.zeros(1, dtype=NODE4, device=device)
        s.top_children = wp.zeros(1, dtype=CHILDREN4, device=device)
        s.top_items = wp.zeros(1, dtype=wp.int32, device=device)
    return s, keep
