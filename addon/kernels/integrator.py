"""The path tracer: Lambertian surfaces and two-sided emission, next-event estimation combined with cosine
sampling by multiple importance sampling, Russian roulette, a bounce limit.

Bounce counting: the camera ray's hit is vertex 0. ``max_bounces`` N is the largest number of diffuse
reflections light may make on its way to the camera, so a closed furnace of albedo ρ and emission Le gives
Le (1 - ρ^(N+1)) / (1 - ρ) (../shared/docs/accuracy.md). Cycles counts one fewer: its Max Bounces 0 already
includes direct lighting, so Cycles' Max Bounces B matches warptrace's max_bounces B + 1.
"""

from __future__ import annotations

import warp as wp

from .lights import pdf_emissive_triangle, sample_emissive_triangle
from .offset import barycentric_point, offset_ray_origin
from .sampling import (
    INV_PI,
    basis_to_world,
    pdf_cosine_hemisphere,
    pixel_rng,
    power_heuristic,
    sample_cosine_hemisphere,
)
from .upload import CameraParams

# Russian roulette starts once this many bounces are done, so that short paths, which carry most of the
# image, never pay its variance (Cycles also waits a few bounces). A path survives with probability
# min(max throughput component, 1), as in Cycles: since albedo <= 1 the reweighted throughput stays <= 1, and
# no cap below 1 is applied, which would make the variance infinite for albedo near 1 (a cap q < ρ lets the
# reweighted throughput grow as (ρ/q)^k while paths survive as q^k).
RR_START_BOUNCE = wp.constant(3)


@wp.func
def max_component(v: wp.vec3) -> float:
    return wp.max(v[0], wp.max(v[1], v[2]))


@wp.func
def finite_vec3(v: wp.vec3) -> bool:
    return wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])


@wp.func
def hit_point(points: wp.array(dtype=wp.vec3), indices: wp.array(dtype=wp.int32), face: int, u: float, v: float):
    """The hit point rebuilt from barycentrics (Warp's convention: u p0 + v p1 + (1 - u - v) p2) and its
    rounding-error bound: the error is a few ulps of the vertices, whatever the ray's length."""
    return barycentric_point(points[indices[3 * face + 0]], points[indices[3 * face + 1]],
                             points[indices[3 * face + 2]], u, v)


@wp.kernel
def trace_paths(
    mesh: wp.uint64,
    points: wp.array(dtype=wp.vec3),
    indices: wp.array(dtype=wp.int32),
    triangle_material: wp.array(dtype=wp.int32),
    albedo: wp.array(dtype=wp.vec3),
    emission: wp.array(dtype=wp.vec3),
    areas: wp.array(dtype=float),
    light_triangles: wp.array(dtype=wp.int32),
    light_cdf: wp.array(dtype=float),
    light_pmf: wp.array(dtype=float),
    num_lights: int,
    world: wp.vec3,
    cam: CameraParams,
    width: int,
    height: int,
    pixel_offset: int,
    first_sample: int,
    num_samples: int,
    seed: int,
    max_bounces: int,
    film_sum: wp.array(dtype=wp.vec3d),
    film_sum_sq: wp.array(dtype=wp.vec3d),
    bad_samples: wp.array(dtype=wp.int32),
):
    pixel = wp.tid() + pixel_offset
    px = pixel % width
    py = pixel // width
    acc = film_sum[pixel]
    acc_sq = film_sum_sq[pixel]

    for s in range(num_samples):
        rng = pixel_rng(seed, pixel, first_sample + s)

        # Camera ray through a uniformly jittered point of the pixel (a 1-pixel box filter); row 0 is the bottom.
        sx = (2.0 * (float(px) + wp.randf(rng)) / float(width) - 1.0) * cam.tan_half[0] + cam.shift[0]
        sy = (2.0 * (float(py) + wp.randf(rng)) / float(height) - 1.0) * cam.tan_half[1] + cam.shift[1]
        d_cam = sx * cam.right + sy * cam.up - cam.back
        d_len = wp.length(d_cam)
        direction = d_cam / d_len
        # Clipping is by planes along the view axis, as in Cycles: start on the near plane.
        origin = cam.position + d_cam * cam.clip_start
        t_max = (cam.clip_end - cam.clip_start) * d_len

        radiance = wp.vec3(0.0)
        throughput = wp.vec3(1.0)
        bsdf_pdf = float(0.0)  # solid-angle pdf of the direction that led to the current vertex

        for bounce in range(max_bounces + 1):
            hit = wp.mesh_query_ray(mesh, origin, direction, t_max)
            if not hit.result:
                # The uniform world is not light-sampled: cosine sampling finds it with full weight.
                radiance += wp.cw_mul(throughput, world)
                break

            face = hit.face
            mat = triangle_material[face]
            n_geo = hit.normal
            cos_in = wp.dot(n_geo, direction)
            # Two-sided surfaces: shade on the side the ray arrived from.
            n = wp.where(cos_in < 0.0, n_geo, -n_geo)
            p, p_error = hit_point(points, indices, face, hit.u, hit.v)

            le = emission[mat]
            if max_component(le) > 0.0:
                w = float(1.0)
                if bounce > 0 and num_lights > 0:
                    light_pdf = pdf_emissive_triangle(light_pmf[face], areas[face], hit.t, cos_in)
                    w = power_heuristic(bsdf_pdf, light_pdf)
                radiance += w * wp.cw_mul(throughput, le)

            if bounce == max_bounces:
                break

            rho = albedo[mat]
            if max_component(rho) <= 0.0:
                break
            p_out = offset_ray_origin(p, p_error, n)

            # Next-event estimation: one point on one emissive triangle, chosen by power.
            if num_lights > 0:
                u_sel = wp.randf(rng)
                u1 = wp.randf(rng)
                u2 = wp.randf(rng)
                ls = sample_emissive_triangle(light_triangles, light_cdf, num_lights, light_pmf, areas,
                                              indices, points, u_sel, u1, u2)
                to_light = ls.position - p
                dist2 = wp.dot(to_light, to_light)
                if dist2 > 0.0:
                    dist = wp.sqrt(dist2)
                    wi = to_light / dist
                    cos_surface = wp.dot(n, wi)
                    cos_light = wp.dot(ls.normal, wi)
                    if cos_surface > 0.0 and cos_light != 0.0 and ls.pdf_area > 0.0:
                        light_pdf = pdf_emissive_triangle(light_pmf[ls.triangle], areas[ls.triangle], dist, cos_light)
                        # Aim at the light point moved off the light towards us, and stop just before it.
                        target = offset_ray_origin(ls.position, ls.error,
                                                   wp.where(cos_light < 0.0, ls.normal, -ls.normal))
                        occluded = wp.mesh_query_ray_anyhit(mesh, p_out, target - p_out, 1.0)
                        if not occluded:
                            le_light = emission[triangle_material[ls.triangle]]
                            w = power_heuristic(light_pdf, pdf_cosine_hemisphere(cos_surface))
                            # f cos / pdf with f = albedo / π.
                            contrib = (w * cos_surface * INV_PI / light_pdf) * wp.cw_mul(rho, le_light)
                            radiance += wp.cw_mul(throughput, contrib)

            # Continue by cosine sampling: f cos / pdf = albedo exactly, so no small numbers are divided.
            local = sample_cosine_hemisphere(wp.randf(rng), wp.randf(rng))
            bsdf_pdf = pdf_cosine_hemisphere(local[2])
            if bsdf_pdf <= 0.0:
                break
            direction = wp.normalize(basis_to_world(n, local))
            origin = p_out
            t_max = 1.0e30
            throughput = wp.cw_mul(throughput, rho)

            if bounce + 1 >= RR_START_BOUNCE:
                survive = wp.min(max_component(throughput), 1.0)
                if wp.randf(rng) >= survive:
                    break
                throughput = throughput / survive

        if finite_vec3(radiance):
            r = wp.vec3d(wp.float64(radiance[0]), wp.float64(radiance[1]), wp.float64(radiance[2]))
            acc = acc + r
            acc_sq = acc_sq + wp.cw_mul(r, r)
        else:
            # A non-finite sample counts as black (the pixel stays finite) and is counted for the report.
            wp.atomic_add(bad_samples, 0, 1)

    film_sum[pixel] = acc
    film_sum_sq[pixel] = acc_sq
