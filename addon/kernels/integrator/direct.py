"""Next-event estimation: at a shading point, a light is sampled directly and a shadow ray tells whether it is
seen. The kernel (path.py) picks one emitter (lights/choice.py: by power or by the light tree) and estimates
it here, from an emissive triangle (:func:`direct_from_triangle`) or a light object (:func:`direct_from_light`),
and, where light objects are split, every light object as well; an environment image is sampled at every
vertex besides (:func:`direct_from_environment`). Each estimate is MIS-weighted against cosine
sampling where a BSDF ray could have met the same light, and is f cos / pdf with f = albedo / π.

The choice and the loop over split lights stay in the kernel: a Warp function takes the scene's structs by
value, and on the CPU the compiler does not inline one of that size, so a layer between the kernel and these
estimates copied kilobytes per vertex (docs/decisions.md)."""

from __future__ import annotations

import warp as wp

from ..geometry.device_geometry import Geometry, InstanceSet
from ..geometry.offset import offset_ray_origin
from ..geometry.visibility import shadowed
from ..lights.choice import LightSet
from ..lights.emissive_triangles import TriangleLightSample, pdf_emissive_triangle
from ..lights.environment import EnvironmentMap, sample_environment
from ..lights.light_objects import HITTABLE, SUN, LightObject, sample_light
from ..sampling.mis import power_heuristic
from ..sampling.samplers import INV_PI, pdf_cosine_hemisphere

SPLIT_LIGHT_BLOCKS = wp.constant(1 << 20)
"""Where lights are split, light object k > 0 at bounce b draws the sample block SPLIT_LIGHT_BLOCKS + 16 b + k
(the first one shares the continuation's block: path.py's block layout)."""
ENVIRONMENT_BLOCKS = wp.constant(1 << 21)
"""The environment's sample at bounce b draws block ENVIRONMENT_BLOCKS + b."""


@wp.struct
class Direct:
    """What one next-event estimate adds: reflected radiance, and whether it traced a shadow ray (counted)."""

    radiance: wp.vec3
    shadow_rays: int


@wp.func
def direct(radiance: wp.vec3, shadow_rays: int) -> Direct:
    d = Direct()
    d.radiance = radiance
    d.shadow_rays = shadow_rays
    return d


@wp.func
def direct_from_triangle(geo: Geometry, inst: InstanceSet, lights: LightSet, tri: int, ls: TriangleLightSample,
                         le: wp.vec3, pmf: float, p: wp.vec3, p_out: wp.vec3, n: wp.vec3, ns: wp.vec3, rho: wp.vec3,
                         instanced: bool, wide: bool, points: bool, visibility: bool) -> Direct:
    """Reflected radiance at p from the point ``ls`` on emissive triangle ``tri`` (already picked with
    probability ``pmf``; sample_triangle_light), which emits ``le`` there, MIS-weighted against cosine
    sampling; f cos / pdf with f = albedo / π. The kernel samples the point and reads its emission, so that a
    textured emitter is read where the point fell without this function taking the textures."""
    to_light = ls.position - p
    dist2 = wp.dot(to_light, to_light)
    if dist2 <= 0.0:
        return direct(wp.vec3(0.0), 0)
    dist = wp.sqrt(dist2)
    wi = to_light / dist
    # Above the surface as it is (geometric) and as it is shaded.
    cos_surface = wp.dot(ns, wi)
    cos_light = wp.dot(ls.normal, wi)
    if cos_surface <= 0.0 or wp.dot(n, wi) <= 0.0 or cos_light == 0.0 or ls.pdf_area <= 0.0:
        return direct(wp.vec3(0.0), 0)
    light_pdf = pdf_emissive_triangle(pmf, lights.areas[tri], dist, cos_light)
    # Aim at the light point moved off the light towards us, and stop just before it.
    target = offset_ray_origin(ls.position, ls.error, wp.where(cos_light < 0.0, ls.normal, -ls.normal))
    if shadowed(geo, inst, p_out, target - p_out, 1.0, instanced, wide, points, visibility):
        return direct(wp.vec3(0.0), 1)
    w = power_heuristic(light_pdf, pdf_cosine_hemisphere(cos_surface))
    return direct((w * cos_surface * INV_PI / light_pdf) * wp.cw_mul(rho, le), 1)


@wp.func
def direct_from_light(geo: Geometry, inst: InstanceSet, alight: LightObject, pmf: float, p: wp.vec3,
                      p_out: wp.vec3, n: wp.vec3, ns: wp.vec3, rho: wp.vec3, u1: float, u2: float,
                      instanced: bool, wide: bool, points: bool, visibility: bool) -> Direct:
    """Reflected radiance at p from one sample of light object ``alight``, divided by the probability ``pmf``
    that it was chosen (1 when lights are split); MIS-weighted where BSDF rays can hit it."""
    als = sample_light(alight, p, u1, u2)
    if als.valid == 0:
        return direct(wp.vec3(0.0), 0)
    cos_surface = wp.dot(ns, als.direction)
    if cos_surface <= 0.0 or wp.dot(n, als.direction) <= 0.0:
        return direct(wp.vec3(0.0), 0)
    blocked = bool(False)
    if alight.kind == SUN:
        blocked = shadowed(geo, inst, p_out, als.direction, 1.0e30, instanced, wide, points, visibility)
    else:
        target = offset_ray_origin(als.position, als.error, als.normal)
        blocked = shadowed(geo, inst, p_out, target - p_out, 1.0, instanced, wide, points, visibility)
    if blocked:
        return direct(wp.vec3(0.0), 1)
    weight = cos_surface * INV_PI / pmf
    if als.pdf > 0.0:
        # A light with extent: MIS against BSDF rays that could hit it.
        w = float(1.0)
        if (alight.flags & HITTABLE) != 0:
            w = power_heuristic(pmf * als.pdf, pdf_cosine_hemisphere(cos_surface))
        weight = weight * w / als.pdf
    return direct(weight * wp.cw_mul(rho, als.radiance), 1)


@wp.func
def direct_from_environment(geo: Geometry, inst: InstanceSet, env: EnvironmentMap, p_out: wp.vec3, n: wp.vec3,
                            ns: wp.vec3, rho: wp.vec3, u1: float, u2: float, instanced: bool, wide: bool,
                            points: bool, visibility: bool) -> Direct:
    """Reflected radiance from one direction of the environment drawn by its luminance
    (lights/environment.py), MIS-weighted against cosine sampling, which meets the environment too."""
    es = sample_environment(env, u1, u2)
    if es.pdf <= 0.0:
        return direct(wp.vec3(0.0), 0)
    cos_surface = wp.dot(ns, es.direction)
    if cos_surface <= 0.0 or wp.dot(n, es.direction) <= 0.0:
        return direct(wp.vec3(0.0), 0)
    if shadowed(geo, inst, p_out, es.direction, 1.0e30, instanced, wide, points, visibility):
        return direct(wp.vec3(0.0), 1)
    w = power_heuristic(es.pdf, pdf_cosine_hemisphere(cos_surface))
    return direct((w * cos_surface * INV_PI / es.pdf) * wp.cw_mul(rho, es.radiance), 1)
