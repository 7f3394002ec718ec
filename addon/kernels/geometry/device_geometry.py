"""The geometry as the kernels read it: Warp structs of the meshes' trees (one layout or the other, bvh.py), the
world mesh, the instances, and what a ray query returns (:class:`SurfaceHit`). upload.py fills them."""

from __future__ import annotations

import warp as wp

from .bvh import CHILDREN4, NODE, NODE4


@wp.struct
class TriangleBvh:
    """One or more meshes' trees, concatenated (each mesh's root is a node index): binary (bvh.FlatBvh, in
    ``nodes`` and ``children``) or wide (bvh.WideBvh, in ``wide_nodes`` and ``wide_children``), as the
    device's options.BvhOptions.wide chooses; the other pair holds one unused element."""
    nodes: wp.array(dtype=NODE)
    children: wp.array(dtype=wp.vec4i)
    """Per inner node: child 0, child 1 (>= 0 an inner node, < 0 a leaf -(first slot) - 1), their counts."""
    wide_nodes: wp.array(dtype=NODE4)
    wide_children: wp.array(dtype=CHILDREN4)
    """Per wide node: four references (as in ``children``), then their counts."""
    leaf_points: wp.array(dtype=wp.vec3)
    """Three vertices per leaf slot, so that a leaf's triangles are read without lookups."""
    leaf_triangles: wp.array(dtype=wp.int32)
    """The triangle in each leaf slot, numbered within its mesh."""


@wp.struct
class PointSet:
    """Point clouds as spheres (points.py): Warp's BVH over their bounds, centre and radius, material."""
    bvh: wp.uint64
    spheres: wp.array(dtype=wp.vec4)
    """Centre (x, y, z) and radius."""
    material: wp.array(dtype=wp.int32)
    count: int


@wp.struct
class Geometry:
    bvh: TriangleBvh
    """The world mesh's tree, whose root is node 0."""
    points: wp.array(dtype=wp.vec3)
    indices: wp.array(dtype=wp.int32)
    vertex_normals: wp.array(dtype=wp.vec3)
    """One per vertex of ``points`` (smooth shading; zero: the triangle's own); a placeholder when all faces are
    flat."""
    triangle_material: wp.array(dtype=wp.int32)
    point_cloud: PointSet
    triangle_visibility: wp.array(dtype=wp.int32)
    """Object visibility flags (scene.OBJECT_VISIBILITY) of each world-mesh triangle, each instance and each
    point (geometry/visibility.py); one-element placeholders where every object is seen by every ray."""
    instance_visibility: wp.array(dtype=wp.int32)
    point_visibility: wp.array(dtype=wp.int32)


@wp.struct
class InstanceSet:
    tlas: wp.uint64
    """Warp's BVH over the instances' world bounds, walked by the binary traversal (0 with a wide one)."""
    top_nodes: wp.array(dtype=NODE4)
    top_children: wp.array(dtype=CHILDREN4)
    """The same bounds' wide tree (bvh.WideBvh), walked by the wide traversal (one unused node otherwise)."""
    top_items: wp.array(dtype=wp.int32)
    """The instance in each of the wide tree's leaf slots."""
    count: int
    bvh: TriangleBvh
    """Every unique mesh's tree."""
    mesh_root: wp.array(dtype=wp.int32)
    """Each unique mesh's root node in ``bvh``."""
    mesh_triangle_start: wp.array(dtype=wp.int32)
    instance_mesh: wp.array(dtype=wp.int32)
    to_world: wp.array(dtype=wp.mat44)
    to_object: wp.array(dtype=wp.mat44)
    material_start: wp.array(dtype=wp.int32)
    materials: wp.array(dtype=wp.int32)
    triangle_slot: wp.array(dtype=wp.int32)
    indices: wp.array(dtype=wp.int32)
    """Three per triangle of every unique mesh (as ``mesh_triangle_start`` numbers them): its vertices among all
    meshes' ``vertex_normals``; a placeholder when all faces are flat."""
    vertex_normals: wp.array(dtype=wp.vec3)


@wp.struct
class SurfaceHit:
    found: bool
    t: float
    u: float
    v: float
    face: int
    """Triangle index in the world mesh, or in its instance's mesh."""
    slot: int
    """The triangle's leaf slot in its TriangleBvh (where its vertices are)."""
    instance: int
    """-1 for the world mesh, POINT_HIT for a point's sphere (``face`` is the point)."""
    normal: wp.vec3
    """Unit geometric normal in world space, oriented by the triangle's winding."""


POINT_HIT = wp.constant(-2)


@wp.func
def normal_matrix(to_object: wp.mat44) -> wp.mat33:
    """Normals transform by the inverse transpose of the object-to-world matrix: the transpose of the
    world-to-object matrix's 3 x 3 part."""
    m = to_object
    return wp.transpose(wp.mat33(m[0, 0], m[0, 1], m[0, 2], m[1, 0], m[1, 1], m[1, 2], m[2, 0], m[2, 1], m[2, 2]))
