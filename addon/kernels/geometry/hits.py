"""What the integrator asks of a hit: its position with an error bound (for the offset of the next ray,
offset.py), its material, and its shading normal, for the world mesh, instances and point clouds' spheres
alike."""

from __future__ import annotations

import warp as wp

from .device_geometry import POINT_HIT, Geometry, InstanceSet, SurfaceHit, normal_matrix
from .offset import GAMMA_7, SQRT_3, barycentric_point, max_abs
from .points import point_hit_position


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
    if h.instance == POINT_HIT:
        return point_hit_position(geo.point_cloud, h)
    if h.instance < 0:
        return barycentric_point(geo.bvh.leaf_points[3 * h.slot + 0], geo.bvh.leaf_points[3 * h.slot + 1],
                                 geo.bvh.leaf_points[3 * h.slot + 2], h.u, h.v)
    p0 = inst.bvh.leaf_points[3 * h.slot + 0]
    p1 = inst.bvh.leaf_points[3 * h.slot + 1]
    p2 = inst.bvh.leaf_points[3 * h.slot + 2]
    pl, el = barycentric_point(p0, p1, p2, h.u, h.v)
    m = inst.to_world[h.instance]
    p = wp.transform_point(m, pl)
    error = el * abs_row_sum(m) + SQRT_3 * GAMMA_7 * 4.0 * (max_abs(p) + abs_row_sum(m) * max_abs(pl))
    return p, error


@wp.func
def hit_material(geo: Geometry, inst: InstanceSet, h: SurfaceHit) -> int:
    if h.instance == POINT_HIT:
        return geo.point_cloud.material[h.face]
    if h.instance < 0:
        return geo.triangle_material[h.face]
    slot = inst.triangle_slot[inst.mesh_triangle_start[inst.instance_mesh[h.instance]] + h.face]
    return inst.materials[inst.material_start[h.instance] + slot]


@wp.func
def hit_shading_normal(geo: Geometry, inst: InstanceSet, h: SurfaceHit, winding_sign: float, n: wp.vec3) -> wp.vec3:
    """The interpolated vertex normal in world space, turned to the side the ray arrived on, or the geometric
    normal ``n`` where the two disagree about that side (or the vertices' normals are zero: flat faces)."""
    ns = wp.vec3(0.0)
    if h.instance == POINT_HIT:
        return n  # a sphere's own normal is already smooth
    if h.instance < 0:
        i = 3 * h.face
        ns = h.u * geo.vertex_normals[geo.indices[i]] + h.v * geo.vertex_normals[geo.indices[i + 1]] \
            + (1.0 - h.u - h.v) * geo.vertex_normals[geo.indices[i + 2]]
    else:
        i = 3 * (inst.mesh_triangle_start[inst.instance_mesh[h.instance]] + h.face)
        nl = h.u * inst.vertex_normals[inst.indices[i]] + h.v * inst.vertex_normals[inst.indices[i + 1]] \
            + (1.0 - h.u - h.v) * inst.vertex_normals[inst.indices[i + 2]]
        ns = normal_matrix(inst.to_object[h.instance]) @ nl
    length = wp.length(ns)
    if length <= 0.0:
        return n
    ns = ns * (winding_sign / length)
    if wp.dot(ns, n) <= 0.0:
        return n
    return ns
