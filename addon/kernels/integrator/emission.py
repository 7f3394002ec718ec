"""Emission that rays meet: emissive triangles hit by a path, light objects with extent a ray passes through
(lights never block rays: each one met adds its emission and the ray goes on, as in Cycles), and suns that a
ray leaving the scene looks into. Where next-event estimation could have sampled the same light from the
vertex the ray left, the emission is weighted by MIS against it (the power heuristic), with the pdf next-event
estimation would have used: the pmf of the light choice (by power, or the light tree's recomputed for that
vertex) times the light's own solid-angle pdf."""

from __future__ import annotations

import warp as wp

from ..geometry.device_geometry import SurfaceHit
from ..lights.choice import LightSet
from ..lights.emissive_triangles import pdf_emissive_triangle
from ..lights.light_objects import (
    HITTABLE,
    VISIBLE_CAMERA,
    VISIBLE_DIFFUSE,
    emitted,
    intersect_light,
    pdf_light,
    sun_pickup,
)
from ..lights.tree import pmf_light_tree
from ..sampling.mis import power_heuristic
from ..sampling.samplers import pdf_uniform_cone
from .materials import max_component


@wp.func
def emission_at_hit(le: wp.vec3, lights: LightSet, hit: SurfaceHit, cos_in: float, bounce: int,
                    bsdf_pdf: float, prev_p: wp.vec3, prev_ns: wp.vec3, throughput: wp.vec3, radiance: wp.vec3,
                    tree: bool) -> wp.vec3:
    """``radiance`` plus the radiance ``le`` the hit surface emits towards the ray (two-sided), times
    ``throughput``; MIS-weighted where next-event estimation from the previous vertex (prev_p, prev_ns) could
    have picked the triangle (``cos_in``: the geometric normal's cosine with the ray; ``tree``: a compile-time
    constant). Instanced meshes hold no lights (emitters are flattened), nor do point clouds (their emission is
    found by BSDF rays alone), so their pmf is 0."""
    if max_component(le) > 0.0:
        w = float(1.0)
        face = hit.face
        if bounce > 0 and hit.instance == -1 and lights.triangle_pmf[face] > 0.0:
            pmf = lights.triangle_pmf[face]
            if tree:
                pmf = pmf_light_tree(lights.tree, prev_p, prev_ns, lights.triangle_entry[face])
            light_pdf = pdf_emissive_triangle(pmf, lights.areas[face], hit.t, cos_in)
            w = power_heuristic(bsdf_pdf, light_pdf)
        # Added here, in the one expression (a compiler that fuses multiply-adds fuses it the same way
        # wherever this function is inlined).
        return radiance + w * wp.cw_mul(throughput, le)
    return radiance


@wp.func
def add_light_hits(lights: LightSet, origin: wp.vec3, direction: wp.vec3, t_end: float, camera_ray: bool,
                   bsdf_pdf: float, prev_p: wp.vec3, prev_ns: wp.vec3, tree: bool) -> wp.vec3:
    """Radiance from every light with extent that the segment (origin, direction, t < t_end) passes through:
    lights do not block rays, so each one met adds its emission (weighted by MIS for BSDF rays) and the ray
    goes on, as in Cycles. A BSDF ray left the vertex (prev_p, prev_ns); ``tree``: lights were picked there
    by the light tree (compile-time constant)."""
    total = wp.vec3(0.0)
    query = wp.bvh_query_ray(lights.bvh, origin, direction)
    item = int(0)
    while wp.bvh_query_next(query, item, t_end):
        index = lights.bvh_lights[item]
        light = lights.lights[index]
        if camera_ray:
            if (light.flags & VISIBLE_CAMERA) == 0:
                continue
        elif (light.flags & HITTABLE) == 0 or (light.flags & VISIBLE_DIFFUSE) == 0:
            continue
        t = intersect_light(light, origin, direction, t_end)
        if t > 0.0:
            le = emitted(light, origin, origin + t * direction)
            w = float(1.0)
            if not camera_ray:
                pmf = light.pmf
                if tree:
                    pmf = pmf_light_tree(lights.tree, prev_p, prev_ns, lights.num_triangles + index)
                w = power_heuristic(bsdf_pdf, pdf_light(light, origin, direction, t, pmf))
            total += w * le
    return total


@wp.func
def add_sun_pickup(lights: LightSet, direction: wp.vec3, camera_ray: bool, bsdf_pdf: float, prev_p: wp.vec3,
                   prev_ns: wp.vec3, tree: bool) -> wp.vec3:
    """Radiance of the suns whose disk a ray leaving the scene looks into; a BSDF ray left the vertex (prev_p,
    prev_ns), where ``tree`` (compile-time constant) says the light tree picked lights."""
    total = wp.vec3(0.0)
    for k in range(lights.num_suns):
        light = lights.lights[lights.suns[k]]
        if sun_pickup(light, direction) > 0.0:
            if camera_ray:
                if (light.flags & VISIBLE_CAMERA) != 0:
                    total += light.radiance
            elif (light.flags & HITTABLE) != 0 and (light.flags & VISIBLE_DIFFUSE) != 0:
                pmf = light.pmf
                if tree:
                    pmf = pmf_light_tree(lights.tree, prev_p, prev_ns, lights.num_triangles + lights.suns[k])
                w = power_heuristic(bsdf_pdf, pmf * pdf_uniform_cone(light.one_minus_cos_half))
                total += w * light.radiance
    return total
