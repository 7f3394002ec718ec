"""Ray queries over the whole scene: the flattened world-space mesh and, where the scene has them, instances
(a top-level BVH over instance bounds, one Warp mesh per unique mesh, rays moved into object space).

The object-space ray keeps the world direction's scale (it is not renormalized), so ``t`` is the same world
distance in every instance and the closest hit over all of them is a plain minimum. Warp's top-level query
visits candidates in no particular order; each mesh query is bounded by the best t so far. Both levels use
Warp's own traversal, whose 32-entry stack its builders respect (../shared/docs/warp.md).
"""

from __future__ import annotations

import warp as wp

from .offset import GAMMA_7, SQRT_3, barycentric_point, max_abs


@wp.struct
class Geometry:
    mesh: wp.uint64
    points: wp.array(dtype=wp.vec3)
    indices: wp.array(dtype=wp.int32)
    corner_normals: wp.array(dtype=wp.vec3)
    """Three per triangle (smooth shading); a placeholder when all faces are flat."""
    triangle_material: wp.array(dtype=wp.int32)


@wp.struct
class InstanceSet:
    tlas: wp.uint64
    count: int
    mesh_ids: wp.array(dtype=wp.uint64)
    mesh_triangle_start: wp.array(dtype=wp.int32)
    instance_mesh: wp.array(dtype=wp.int32)
    to_world: wp.array(dtype=wp.mat44)
    to_object: wp.array(dtype=wp.mat44)
    material_start: wp.array(dtype=wp.int32)
    materials: wp.array(dtype=wp.int32)
    triangle_slot: wp.array(dtype=wp.int32)
    corner_normals: wp.array(dtype=wp.vec3)


@wp.struct
class SurfaceHit:
    found: bool
    t: float
    u: float
    v: float
    face: int
    """Triangle index in the world mesh, or in its instance's mesh."""
    instance: int
    """-1 for the world mesh."""
    normal: wp.vec3
    """Unit geometric normal in world space, oriented by the triangle's winding."""


@wp.func
def normal_matrix(to_object: wp.mat44) -> wp.mat33:
    """Normals transform by the inverse transpose of the object-to-world matrix: the transpose of the
    world-to-object matrix's 3 x 3 part."""
    m = to_object
    return wp.transpose(wp.mat33(m[0, 0], m[0, 1], m[0, 2], m[1, 0], m[1, 1], m[1, 2], m[2, 0], m[2, 1], m[2, 2]))


@wp.func
def closest_hit(geo: Geometry, inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float,
                instanced: bool) -> SurfaceHit:
    """The nearest surface along the ray (unit d) within t_max. ``instanced`` is a compile-time constant."""
    h = SurfaceHit()
    q = wp.mesh_query_ray(geo.mesh, o, d, t_max)
    h.found = q.result
    h.t = wp.where(q.result, q.t, t_max)
    h.u = q.u
    h.v = q.v
    h.face = q.face
    h.instance = -1
    h.normal = q.normal
    if instanced:
        query = wp.bvh_query_ray(inst.tlas, o, d)
        i = int(0)
        while wp.bvh_query_next(query, i, h.t):
            m = inst.to_object[i]
            ol = wp.transform_point(m, o)
            dl = wp.transform_vector(m, d)
            qi = wp.mesh_query_ray(inst.mesh_ids[inst.instance_mesh[i]], ol, dl, h.t)
            if qi.result and qi.t < h.t:
                h.found = True
                h.t = qi.t
                h.u = qi.u
                h.v = qi.v
                h.face = qi.face
                h.instance = i
                h.normal = wp.normalize(normal_matrix(m) @ qi.normal)
    return h


@wp.func
def occluded(geo: Geometry, inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float, instanced: bool) -> bool:
    """Whether anything lies on the ray before t_max (in units of |d|): shadow rays."""
    if wp.mesh_query_ray_anyhit(geo.mesh, o, d, t_max):
        return True
    if instanced:
        query = wp.bvh_query_ray(inst.tlas, o, d)
        i = int(0)
        while wp.bvh_query_next(query, i, t_max * wp.length(d)):
            m = inst.to_object[i]
            if wp.mesh_query_ray_anyhit(inst.mesh_ids[inst.instance_mesh[i]], wp.transform_point(m, o),
                                        wp.transform_vector(m, d), t_max):
                return True
    return False


@wp.func
def abs_row_sum(m: wp.mat44) -> float:
    """The largest row sum of |m| over the 3 x 3 part: how much m can stretch a per-component error."""
    r0 = wp.abs(m[0, 0]) + wp.abs(m[0, 1]) + wp.abs(m[0, 2])
    r1 = wp.abs(m[1, 0]) + wp.abs(m[1, 1]) + wp.abs(m[1, 2])
    r2 = wp.abs(m[2, 0]) + wp.abs(m[2, 1]) + wp.abs(m[2, 2])
    return wp.max(r0, wp.max(r1, r2))


@wp.func
def hit_position(geo: Geometry, inst: InstanceSet, h: SurfaceHit):
    """World-space hit point rebuilt from barycentrics, and its error bound (offset.py); for an instance,
    rebuilt in object space and transformed, with the transform's own rounding added."""
    if h.instance < 0:
        return barycentric_point(geo.points[geo.indices[3 * h.face + 0]], geo.points[geo.indices[3 * h.face + 1]],
                                 geo.points[geo.indices[3 * h.face + 2]], h.u, h.v)
    mesh = inst.mesh_ids[inst.instance_mesh[h.instance]]
    p0 = wp.mesh_get_point(mesh, 3 * h.face + 0)
    p1 = wp.mesh_get_point(mesh, 3 * h.face + 1)
    p2 = wp.mesh_get_point(mesh, 3 * h.face + 2)
    pl, el = barycentric_point(p0, p1, p2, h.u, h.v)
    m = inst.to_world[h.instance]
    p = wp.transform_point(m, pl)
    error = el * abs_row_sum(m) + SQRT_3 * GAMMA_7 * 4.0 * (max_abs(p) + abs_row_sum(m) * max_abs(pl))
    return p, error


@wp.func
def hit_material(geo: Geometry, inst: InstanceSet, h: SurfaceHit) -> int:
    if h.instance < 0:
        return geo.triangle_material[h.face]
    slot = inst.triangle_slot[inst.mesh_triangle_start[inst.instance_mesh[h.instance]] + h.face]
    return inst.materials[inst.material_start[h.instance] + slot]


@wp.func
def hit_shading_normal(geo: Geometry, inst: InstanceSet, h: SurfaceHit, winding_sign: float, n: wp.vec3) -> wp.vec3:
    """The interpolated corner normal in world space, turned to the side the ray arrived on, or the geometric
    normal ``n`` where the two disagree about that side."""
    ns = wp.vec3(0.0)
    if h.instance < 0:
        ns = h.u * geo.corner_normals[3 * h.face + 0] + h.v * geo.corner_normals[3 * h.face + 1] \
            + (1.0 - h.u - h.v) * geo.corner_normals[3 * h.face + 2]
    else:
        base = 3 * (inst.mesh_triangle_start[inst.instance_mesh[h.instance]] + h.face)
        nl = h.u * inst.corner_normals[base + 0] + h.v * inst.corner_normals[base + 1] \
            + (1.0 - h.u - h.v) * inst.corner_normals[base + 2]
        ns = normal_matrix(inst.to_object[h.instance]) @ nl
    length = wp.length(ns)
    if length <= 0.0:
        return n
    ns = ns * (winding_sign / length)
    if wp.dot(ns, n) <= 0.0:
        return n
    return ns
