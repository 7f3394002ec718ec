"""The path tracer: Lambertian surfaces and two-sided emission, next-event estimation combined with cosine
sampling by multiple importance sampling, Russian roulette, a bounce limit.

Bounce counting: the camera ray's hit is vertex 0. ``max_bounces`` N is the largest number of diffuse
reflections light may make on its way to the camera, so a closed furnace of albedo ρ and emission Le gives
Le (1 - ρ^(N+1)) / (1 - ρ) (../shared/docs/accuracy.md). Cycles counts one fewer: its Max Bounces 0 already
includes direct lighting, so Cycles' Max Bounces B matches warptrace's max_bounces B + 1.

``trace_kernel(features)`` builds the kernel for one combination of :class:`Features`; each is compiled once
and cached by Warp (on disk) and here (in memory).
"""

from __future__ import annotations

from dataclasses import dataclass

import warp as wp

from .camera import CameraParams, generate_camera_ray
from .features import Features
from .analytic_lights import (
    HITTABLE,
    SUN,
    VISIBLE_CAMERA,
    VISIBLE_DIFFUSE,
    AnalyticLight,
    emitted,
    intersect_light,
    pdf_light,
    pdf_uniform_cone,
    sample_light,
    sun_pickup,
)
from .light_choice import LightSet, choose_light
from .light_tree import pmf_light_tree
from .lights import pdf_emissive_triangle, sample_triangle_light
from .traversal import Geometry, InstanceSet, closest_hit, hit_material, hit_position, hit_shading_normal, occluded
from .offset import offset_ray_origin
from .qmc import pixel_seed, sobol_block
from .sampling import (
    INV_PI,
    basis_to_world,
    pdf_cosine_hemisphere,
    random_block,
    power_heuristic,
    sample_cosine_hemisphere,
)

# Russian roulette starts once this many bounces are done, so that short paths, which carry most of the
# image, never pay its variance (Cycles also waits a few bounces). A path survives with probability
# q = min(sqrt(m), 1), m its throughput's largest component, as Cycles does ("terminate a bit later on
# average"): the reweighted throughput's largest component is then sqrt(m) <= 1 (albedo <= 1), so it stays
# bounded, where a cap on q below 1 would make the variance infinite for albedo near 1 (q < ρ lets the
# reweighted throughput grow as (ρ/q)^k while paths survive as q^k). Measured (efficiency 1 / (relMSE x s)
# against the bench references, 4 seeds, CPU, renders of the bench .npz scenes): q = m from bounce 3
# (before) / q = sqrt(m) from bounce 3 / 4 / 5: cornell 1174 / 1392 / 1500 / 1479, sun_room 131 / 149 / 152 /
# 153, many_lights 270 / 280 / 275, instanced 1885 / 1906 / 1964 (benchmarks/roulette.py): killing paths
# early costs more variance than their remaining bounces cost time in these closed and half-closed scenes.
RR_START_BOUNCE = wp.constant(4)
RR_SQRT = wp.constant(True)
"""Survival probability sqrt(m) (True) or m (False, for benchmarks/roulette.py)."""

# Blocks of four sample dimensions (qmc.sobol_block): the camera's, then per bounce b one for next-event
# estimation (light point u, v first, as Sobol's best pair; light choice; Russian roulette) and one for the
# continuation (direction u, v; the first split light's point); further split lights have blocks of their own.
CAMERA_BLOCK = wp.constant(0)
SPLIT_LIGHT_BLOCKS = wp.constant(1 << 20)


@wp.struct
class Materials:
    albedo: wp.array(dtype=wp.vec3)
    emission: wp.array(dtype=wp.vec3)


@wp.struct
class FilmArrays:
    sum: wp.array(dtype=wp.vec4d)
    """Per pixel: sums of RGB radiance and of alpha (coverage) over its samples."""
    sum_sq: wp.array(dtype=wp.vec3d)
    bad_samples: wp.array(dtype=wp.int32)
    rays: wp.array(dtype=wp.int64)
    """Per pixel: rays traced (closest-hit and shadow), for rays/s."""
    counts: wp.array(dtype=wp.int32)
    """Per pixel: samples taken."""


@wp.func
def max_component(v: wp.vec3) -> float:
    return wp.max(v[0], wp.max(v[1], v[2]))


@wp.func
def finite_vec3(v: wp.vec3) -> bool:
    return wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])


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
def direct_from_triangle(geo: Geometry, inst: InstanceSet, mats: Materials, lights: LightSet, tri: int, pmf: float,
                         p: wp.vec3, p_out: wp.vec3, n: wp.vec3, ns: wp.vec3, rho: wp.vec3, u1: float, u2: float,
                         instanced: bool, wide: bool) -> Direct:
    """Reflected radiance at p from one point on emissive triangle ``tri`` (already picked with probability
    ``pmf``), MIS-weighted against cosine sampling; f cos / pdf with f = albedo / π."""
    ls = sample_triangle_light(tri, lights.triangle_pmf, lights.areas, geo.indices, geo.points, u1, u2)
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
    if occluded(geo, inst, p_out, target - p_out, 1.0, instanced, wide):
        return direct(wp.vec3(0.0), 1)
    w = power_heuristic(light_pdf, pdf_cosine_hemisphere(cos_surface))
    return direct((w * cos_surface * INV_PI / light_pdf) * wp.cw_mul(rho, mats.emission[geo.triangle_material[tri]]), 1)


@wp.func
def direct_from_light(geo: Geometry, inst: InstanceSet, alight: AnalyticLight, pmf: float, p: wp.vec3,
                      p_out: wp.vec3, n: wp.vec3, ns: wp.vec3, rho: wp.vec3, u1: float, u2: float,
                      instanced: bool, wide: bool) -> Direct:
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
        blocked = occluded(geo, inst, p_out, als.direction, 1.0e30, instanced, wide)
    else:
        target = offset_ray_origin(als.position, als.error, als.normal)
        blocked = occluded(geo, inst, p_out, target - p_out, 1.0, instanced, wide)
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


_kernels: dict = {}


@dataclass(frozen=True)
class CudaLaunch:
    """How the integrator is launched on a GPU: ``threads`` per block, and ``min_blocks``, the blocks that
    must fit on one multiprocessor at once. ``min_blocks`` > 0 becomes CUDA's ``__launch_bounds__(threads,
    min_blocks)``, which caps the registers of a thread at 65536 / (threads x min_blocks) (spilling the rest to
    local memory); 0 leaves the register count to the compiler. Occupancy, not arithmetic, bounds a path
    tracer's speed on the GPU: each warp waits on memory in BVH traversal, and more resident warps hide it."""

    threads: int = 256
    min_blocks: int = 0

    @staticmethod
    def parse(text: str) -> "CudaLaunch":
        """``"256"`` (threads) or ``"128x5"`` (threads x min_blocks)."""
        threads, _, blocks = str(text).partition("x")
        return CudaLaunch(int(threads), int(blocks or 0))

    def __str__(self) -> str:
        return f"{self.threads}x{self.min_blocks}" if self.min_blocks else str(self.threads)

    @property
    def launch_bounds(self) -> tuple[int, int] | None:
        return (self.threads, self.min_blocks) if self.min_blocks else None


DEFAULT_CUDA_LAUNCH = CudaLaunch(128, 6)


def trace_kernel(features: Features, launch: CudaLaunch = DEFAULT_CUDA_LAUNCH):
    """The integrator kernel specialised for ``features`` and launched as ``launch`` on a GPU (built once per
    combination; ``launch`` changes nothing on the CPU)."""
    key = (features, launch)
    if key in _kernels:
        return _kernels[key]
    ORTHO = features.ortho
    DOF = features.dof
    TRANSPARENT = features.transparent
    SMOOTH = features.smooth_normals
    ANALYTIC = features.analytic_lights
    HIT_LIGHTS = features.hittable_lights
    SUNS = features.suns
    INSTANCES = features.instances
    SPLIT = features.split_lights
    TREE = features.tree_lights
    WIDE = features.wide_bvh
    draw = random_block if features.random_pattern else sobol_block

    def trace_paths(
        geo: Geometry,
        inst: InstanceSet,
        mats: Materials,
        lights: LightSet,
        world: wp.vec3,
        cam: CameraParams,
        width: int,
        height: int,
        region: wp.vec4i,
        active: wp.array(dtype=wp.int32),
        pixel_offset: int,
        sample_base: wp.array(dtype=wp.int32),
        first_sample: int,
        num_samples: int,
        seed: int,
        max_bounces: int,
        film: FilmArrays,
        sobol: wp.array(dtype=wp.uint32),
    ):
        # The pixels still sampling (all of them unless adaptive sampling stopped some), by film index.
        pixel = active[wp.tid() + pixel_offset]
        # The film covers the render region (x, y, width, height) of the full width x height frame.
        px = pixel % region[2] + region[0]
        py = pixel // region[2] + region[1]
        acc = film.sum[pixel]
        acc_sq = film.sum_sq[pixel]
        rays = int(0)

        pseed = pixel_seed(seed, pixel)
        for s in range(num_samples):
            # Sample indices run on per pixel, from its count (adaptive sampling may pause and resume a pixel).
            index = sample_base[pixel] + first_sample + s
            u_cam = wp.static(draw)(sobol, index, pseed, CAMERA_BLOCK)
            ray = generate_camera_ray(cam, px, py, width, height, u_cam[0], u_cam[1], u_cam[2], u_cam[3],
                                      wp.static(ORTHO), wp.static(DOF))
            origin = ray.origin
            direction = ray.direction
            t_max = ray.t_max

            radiance = wp.vec3(0.0)
            alpha = float(1.0)
            throughput = wp.vec3(1.0)
            bsdf_pdf = float(0.0)  # solid-angle pdf of the direction that led to the current vertex
            # The vertex that direction left, as next-event estimation saw it (for the light tree's pmf).
            prev_p = wp.vec3(0.0)
            prev_ns = wp.vec3(0.0, 0.0, 1.0)

            for bounce in range(max_bounces + 1):
                hit = closest_hit(geo, inst, origin, direction, t_max, wp.static(INSTANCES), wp.static(WIDE))
                rays += 1
                if wp.static(HIT_LIGHTS):
                    radiance += wp.cw_mul(throughput, add_light_hits(lights, origin, direction, hit.t, bounce == 0,
                                                                     bsdf_pdf, prev_p, prev_ns,
                                                                     wp.static(TREE and not SPLIT)))
                if not hit.found:
                    if wp.static(TRANSPARENT):
                        if bounce == 0:
                            # Transparent film: the world is hidden from camera rays (it still lights).
                            alpha = 0.0
                            break
                    # The uniform world is not light-sampled: cosine sampling finds it with full weight.
                    radiance += wp.cw_mul(throughput, world)
                    if wp.static(SUNS):
                        radiance += wp.cw_mul(throughput, add_sun_pickup(lights, direction, bounce == 0, bsdf_pdf,
                                                                             prev_p, prev_ns,
                                                                             wp.static(TREE and not SPLIT)))
                    break

                face = hit.face
                mat = hit_material(geo, inst, hit)
                cos_in = wp.dot(hit.normal, direction)
                winding_sign = wp.where(cos_in < 0.0, 1.0, -1.0)
                # Two-sided surfaces: shade on the side the ray arrived from.
                n = hit.normal * winding_sign
                ns = n
                if wp.static(SMOOTH):
                    ns = hit_shading_normal(geo, inst, hit, winding_sign, n)
                p, p_error = hit_position(geo, inst, hit)

                le = mats.emission[mat]
                if max_component(le) > 0.0:
                    w = float(1.0)
                    # Instanced meshes hold no lights (emitters are flattened), so their pmf is 0.
                    if bounce > 0 and hit.instance < 0 and lights.triangle_pmf[face] > 0.0:
                        pmf = lights.triangle_pmf[face]
                        if wp.static(TREE):
                            pmf = pmf_light_tree(lights.tree, prev_p, prev_ns, lights.triangle_entry[face])
                        light_pdf = pdf_emissive_triangle(pmf, lights.areas[face], hit.t, cos_in)
                        w = power_heuristic(bsdf_pdf, light_pdf)
                    radiance += w * wp.cw_mul(throughput, le)

                if bounce == max_bounces:
                    break

                rho = mats.albedo[mat]
                if max_component(rho) <= 0.0:
                    break
                p_out = offset_ray_origin(p, p_error, n)

                # Next-event estimation: one emitter chosen by power (the emissive triangles, and the light
                # objects unless they are split), one point on it; then, when split, every light object.
                u_nee = wp.static(draw)(sobol, index, pseed, 1 + 2 * bounce)
                u_dir = wp.static(draw)(sobol, index, pseed, 2 + 2 * bounce)
                u1 = u_nee[0]
                u2 = u_nee[1]
                prev_p = p
                prev_ns = ns
                if lights.count > 0:
                    choice = choose_light(lights, p, ns, u_nee[2], wp.static(TREE))
                    entry = choice.entry
                    # entry -1: the tree found no emitter that can light p.
                    if entry >= 0 and entry < lights.num_triangles:
                        d = direct_from_triangle(geo, inst, mats, lights, lights.triangles[entry], choice.pmf, p,
                                                 p_out, n, ns, rho, u1, u2, wp.static(INSTANCES), wp.static(WIDE))
                        radiance += wp.cw_mul(throughput, d.radiance)
                        rays += d.shadow_rays
                    elif entry >= 0 and wp.static(ANALYTIC and not SPLIT):
                        d = direct_from_light(geo, inst, lights.lights[entry - lights.num_triangles], choice.pmf,
                                              p, p_out, n, ns, rho, u1, u2, wp.static(INSTANCES), wp.static(WIDE))
                        radiance += wp.cw_mul(throughput, d.radiance)
                        rays += d.shadow_rays
                if wp.static(SPLIT):
                    for k in range(lights.num_lights):
                        alight = lights.lights[k]
                        if alight.pmf > 0.0:
                            u_light = u_dir
                            if k > 0:
                                u_light = wp.static(draw)(sobol, index, pseed, SPLIT_LIGHT_BLOCKS + 16 * bounce + k)
                            u1 = u_light[2]
                            u2 = u_light[3]
                            d = direct_from_light(geo, inst, alight, alight.pmf, p, p_out, n, ns, rho, u1, u2,
                                                  wp.static(INSTANCES), wp.static(WIDE))
                            radiance += wp.cw_mul(throughput, d.radiance)
                            rays += d.shadow_rays

                # Continue by cosine sampling about the shading normal: f cos / pdf = albedo exactly.
                local = sample_cosine_hemisphere(u_dir[0], u_dir[1])
                bsdf_pdf = pdf_cosine_hemisphere(local[2])
                if bsdf_pdf <= 0.0:
                    break
                direction = wp.normalize(basis_to_world(ns, local))
                if wp.static(SMOOTH):
                    # Below the geometric surface the ray would pass through it: the sample is void, as in
                    # Cycles, never a leak.
                    if wp.dot(direction, n) <= 0.0:
                        break
                origin = p_out
                t_max = 1.0e30
                throughput = wp.cw_mul(throughput, rho)

                if bounce + 1 >= RR_START_BOUNCE:
                    m = max_component(throughput)
                    survive = wp.min(wp.where(wp.static(RR_SQRT), wp.sqrt(m), m), 1.0)
                    if u_nee[3] >= survive:
                        break
                    throughput = throughput / survive

            if finite_vec3(radiance):
                r = wp.vec3d(wp.float64(radiance[0]), wp.float64(radiance[1]), wp.float64(radiance[2]))
                acc = acc + wp.vec4d(r[0], r[1], r[2], wp.float64(alpha))
                acc_sq = acc_sq + wp.cw_mul(r, r)
            else:
                # A non-finite sample counts as black (the pixel stays finite) and is counted for the report.
                wp.atomic_add(film.bad_samples, 0, 1)
                acc = acc + wp.vec4d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0), wp.float64(alpha))

        film.sum[pixel] = acc
        film.sum_sq[pixel] = acc_sq
        film.rays[pixel] = film.rays[pixel] + wp.int64(rays)
        film.counts[pixel] = film.counts[pixel] + num_samples

    name = "trace_paths_" + ("_".join(k for k, v in vars(features).items() if v) or "base")
    # No backward pass: nothing differentiates the renderer, and it halves the compile time.
    kernel = wp.kernel(trace_paths, name=name, enable_backward=False, module="unique",
                       launch_bounds=launch.launch_bounds)
    _kernels[key] = kernel
    return kernel
