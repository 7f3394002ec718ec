"""A sanitized scene's geometry on a device: the world mesh's vertices, indices, normals and tree, and the
instances' meshes, transforms, material tables and top-level tree, in the structs of device_geometry.py."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..options import BvhOptions
from ..runtime import cpu_threads, device_array
from ..scene import Scene
from .bounds import point_bounds
from .build import mesh_bvh, own_sah_choice
from .bvh import CHILDREN4, NODE, NODE4, FlatBvh, WideBvh, collapse, concatenate, leaf_points
from .device_geometry import InstanceSet, TriangleBvh
from .warp_bvh import build_box_bvh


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


def upload_geometry(scene: Scene, device: str, options: BvhOptions) -> MeshGeometry:
    """The sanitized scene's meshes on ``device`` with their BVHs, built and laid out as ``options`` say."""
    tris = np.ascontiguousarray(scene.triangles, np.int32)
    # Warp needs at least one element per array, and a BVH at least one triangle: a scene without triangles
    # gets one of zero area, which the watertight test never hits (its determinant is 0).
    verts = scene.vertices if len(tris) else np.zeros((3, 3), np.float32)
    flat = tris.reshape(-1) if len(tris) else np.zeros(3, np.int32)
    points = device_array(verts, wp.vec3, device)
    indices = device_array(flat, wp.int32, device)
    # Our own SAH trees within the options' budget: the flattened mesh first, then the most instanced meshes.
    inst = scene.instances
    own_sah = own_sah_choice([len(tris)] + np.diff(inst.mesh_triangle_start).tolist(),
                             [np.inf] + np.bincount(inst.instance_mesh, minlength=inst.num_meshes).tolist(), options)
    world_bvh = mesh_bvh(points, indices, options, own_sah[0])
    smooth = scene.vertex_normals is not None or scene.instances.vertex_normals is not None
    normals = scene.vertex_normals if len(tris) else None
    if normals is None:
        # flat here (and smooth in the instances, or nowhere): zero normals, the triangles' own
        normals = np.zeros((len(verts) if smooth else 1, 3), np.float32)
    instances, instance_objects = upload_instances(scene, device, smooth, options, own_sah[1:])
    return MeshGeometry(upload_triangle_bvh(world_bvh, points, device, indices), points, indices,
                        device_array(normals, wp.vec3, device), instances, instance_objects)


def upload_instances(scene: Scene, device: str, smooth: bool, options: BvhOptions,
                     own_sah: list[bool]) -> tuple[InstanceSet, list]:
    """Each unique mesh's BVH (one TriangleBvh for all; ``own_sah``: which get our own SAH tree; on the CPU built
    on a thread per core), the instance transforms both ways, and a BVH over instance bounds."""
    instances = scene.instances
    s = InstanceSet()
    keep: list = []

    # A mesh whose every triangle was dropped gets a zero-area stand-in that nothing hits; with no instances at
    # all, one stand-in tree that nothing reaches (the top level is empty).
    stand_in = (np.zeros((3, 3), np.float32), np.array([[0, 1, 2]], np.int32))
    meshes = []
    for m in range(instances.num_meshes):
        t = instances.triangles[instances.mesh_triangle_start[m]:instances.mesh_triangle_start[m + 1]]
        v = instances.vertices[instances.mesh_vertex_start[m]:instances.mesh_vertex_start[m + 1]]
        meshes.append((v, t) if len(t) else stand_in)
    def build(mesh) -> tuple:
        (v, t), own = mesh
        points, indices = device_array(v, wp.vec3, device), device_array(t.reshape(-1), wp.int32, device)
        tree = mesh_bvh(points, indices, options, own)
        return tree, leaf_points(points, indices, device_array(tree.leaf_triangles, wp.int32, device))

    work = list(zip(meshes, own_sah)) if meshes else [(stand_in, False)]
    with ThreadPoolExecutor(cpu_threads() if wp.get_device(device).is_cpu and len(work) > 1 else 1) as pool:
        trees, corners = (list(x) for x in zip(*pool.map(build, work)))
    tree, roots = concatenate(trees)
    all_corners = wp.empty(sum(c.shape[0] for c in corners), dtype=wp.vec3, device=device)
    for c, start in zip(corners, np.cumsum([0] + [c.shape[0] for c in corners])):
        wp.copy(all_corners, c, dest_offset=int(start))
    s.count = len(instances)
    s.bvh = upload_triangle_bvh(tree, all_corners, device)
    s.mesh_root = device_array(roots, wp.int32, device)
    s.mesh_triangle_start = device_array(instances.mesh_triangle_start[:-1].astype(np.int32), wp.int32, device)
    s.instance_mesh = device_array(instances.instance_mesh, wp.int32, device)
    to_world = instances.instance_transform.astype(np.float64)
    to_object = np.linalg.inv(to_world) if len(instances) else np.zeros((0, 4, 4))
    s.to_world = device_array(to_world.astype(np.float32), wp.mat44, device)
    s.to_object = device_array(to_object.astype(np.float32), wp.mat44, device)
    s.material_start = device_array(instances.instance_material_start, wp.int32, device)
    s.materials = device_array(instances.instance_materials, wp.int32, device)
    s.triangle_slot = device_array(instances.triangle_slot, wp.int32, device)
    normals = instances.vertex_normals
    if normals is None:
        normals = np.zeros((len(instances.vertices) if smooth else 1, 3), np.float32)
    s.vertex_normals = device_array(normals, wp.vec3, device)
    if smooth:  # each triangle's vertices among all meshes' (the normals' numbering)
        mesh_of_triangle = np.repeat(np.arange(instances.num_meshes), np.diff(instances.mesh_triangle_start))
        vertex_start = instances.mesh_vertex_start[:-1].astype(np.int32)[mesh_of_triangle]
        s.indices = device_array((instances.triangles + vertex_start[:, None]).reshape(-1), wp.int32, device)
    else:
        s.indices = wp.zeros(1, dtype=wp.int32, device=device)
    # Instance bounds: the 8 corners of each mesh's box, transformed (float64), padded by a relative margin.
    if len(instances):
        lowers, uppers = (np.array(corner) for corner in zip(*(point_bounds(v) for v, _ in meshes)))
        lo, hi = lowers[instances.instance_mesh], uppers[instances.instance_mesh]
        corners = np.stack([np.where(np.array([(k >> j) & 1 for j in range(3)], bool), hi, lo) for k in range(8)], 1)
        world = corners @ to_world[:, :3, :3].transpose(0, 2, 1) + to_world[:, None, :3, 3]
        wlo, whi = world.min(axis=1), world.max(axis=1)
        pad = 1e-6 * (np.abs(world).max(axis=1) + (whi - wlo))
        wlo, whi = (wlo - pad).astype(np.float32), (whi + pad).astype(np.float32)
    else:
        wlo = whi = np.full((1, 3), 1e30, np.float32)
    lowers, uppers = wp.array(wlo, dtype=wp.vec3, device=device), wp.array(whi, dtype=wp.vec3, device=device)
    if options.wide:
        top = collapse(build_box_bvh(lowers, uppers, "sah", options.top_level_leaf_size))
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
