"""The path tracer's kernel: Lambertian surfaces and two-sided emission, next-event estimation combined with
cosine sampling by multiple importance sampling, Russian roulette, a bounce limit. Each pixel's thread adds its
samples to the film in sample order.

Bounce counting: the camera ray's hit is vertex 0. ``max_bounces`` N is the largest number of diffuse
reflections light may make on its way to the camera, so a closed furnace of albedo ρ and emission Le gives
Le (1 - ρ^(N+1)) / (1 - ρ) (../shared/docs/accuracy.md). Cycles counts one fewer: its Max Bounces 0 already
includes direct lighting, so Cycles' Max Bounces B matches warptrace's max_bounces B + 1.

A path's vertex, in order: what the ray meets (the surface, light objects it passes: emission.py; the world
and suns where it leaves), the surface's emission (MIS-weighted), next-event estimation (direct.py), then the
continuation by cosine sampling and Russian roulette (roulette.py).

``trace_kernel(features, roulette, launch)`` builds the kernel for one combination of :class:`Features` and
the options that change its code; each is compiled once and cached by Warp (on disk) and here (in memory).
"""

from __future__ import annotations

import threading

import warp as wp

from ..film.camera import CameraParams, generate_camera_ray
from ..film.data_passes import FirstHit, add_miss, add_seen_light, add_surface, read_first_hit, write_first_hit
from ..film.film import FilmArrays, add_sample, read_pixel, write_pixel
from ..geometry.device_geometry import Geometry, InstanceSet, SurfaceHit
from ..geometry.hits import hit_material, hit_position, hit_shading_normal
from ..geometry.offset import offset_ray_origin
from ..geometry.traversal import closest_hit
from ..geometry.visibility import HOLDOUT, SEEN_BY_CAMERA, SEEN_BY_DIFFUSE, hit_visibility, visible_hit
from ..lights.choice import LightSet, choose_light
from ..lights.emissive_triangles import sample_triangle_light
from ..lights.environment import EnvironmentMap, environment_radiance, pdf_environment
from ..sampling.mis import power_heuristic
from ..options import DEFAULT_CUDA_LAUNCH, DEFAULT_OPTIONS, CudaLaunch, RenderOptions, RouletteOptions, is_cuda
from ..portable import integrator_flags, is_compiled, set_cpu_flags
from ..runtime import init_warp
from ..sampling.patterns import pattern_block, pixel_seed
from ..sampling.samplers import basis_to_world, pdf_cosine_hemisphere, sample_cosine_hemisphere
from .direct import ENVIRONMENT_BLOCKS, SPLIT_LIGHT_BLOCKS, direct_from_environment, direct_from_light, \
    direct_from_triangle
from .emission import add_light_hits, add_sun_pickup, emission_at_hit
from .features import Features
from .materials import Materials, max_component
from .textures import TextureSet, emission_at, hit_albedo, hit_emission
from .roulette import survival_probability

# Blocks of four sample dimensions (sampling/patterns.py): the camera's, then per bounce b one for next-event
# estimation (light point u, v first, as Sobol's best pair; light choice; Russian roulette) and one for the
# continuation (direction u, v; the first split light's point); further split lights have blocks of their own
# (direct.SPLIT_LIGHT_BLOCKS).
CAMERA_BLOCK = wp.constant(0)

_kernels: dict = {}
_load_locks: dict[str, threading.Lock] = {}
"""One load at a time of each kernel: a render may leave one compiling in a thread of its own when it is
cancelled (engine/final_render.py), the viewport loads in its worker, and a render on the portable build
compiles the native one in the background. Different kernels load at once (Warp's own ``load_module`` compiles
modules on parallel threads), so that a render that only loads the portable build does not wait for another's
compile."""
_locks_lock = threading.Lock()


def _load_lock(module) -> threading.Lock:
    with _locks_lock:
        return _load_locks.setdefault(module.name, threading.Lock())


def trace_kernel(features: Features, roulette: RouletteOptions = RouletteOptions(),
                 launch: CudaLaunch = DEFAULT_CUDA_LAUNCH, portable: bool = False,
                 inline_threshold: int = DEFAULT_OPTIONS.cpu_inline_threshold):
    """The integrator kernel specialised for ``features``, with Russian roulette's rule ``roulette``, launched
    as ``launch`` on a GPU (built once per combination; ``launch`` changes nothing on the CPU); ``portable``:
    compiled for the generic CPU target instead of this machine's (kernels/portable.py), the same code;
    ``inline_threshold``: LLVM's inlining threshold for the CPU build (options.RenderOptions)."""
    key = (features, roulette, launch, portable, inline_threshold)
    if key in _kernels:
        return _kernels[key]
    ORTHO = features.ortho
    DOF = features.dof
    TRANSPARENT = features.transparent
    SMOOTH = features.smooth_normals
    OBJECTS_IN_CHOICE = features.light_objects and not features.split_lights
    HIT_LIGHTS = features.hittable_lights
    SUNS = features.suns
    INSTANCES = features.instances
    TEXTURES = features.textures
    ENV = features.environment
    POINTS = features.points
    ENV_NEE = features.environment_nee
    SPLIT = features.split_lights
    TREE = features.tree_lights
    # BSDF rays weigh hits by the light tree's pmf only where the tree picks every light (none are split).
    TREE_PMF = features.tree_lights and not features.split_lights
    WIDE = features.wide_bvh
    PASSES = features.data_passes
    VISIBILITY = features.visibility
    HOLDOUTS = features.holdout
    RR_START = roulette.start_bounce
    RR_SQRT = roulette.sqrt_survival
    draw = pattern_block("RANDOM" if features.random_pattern else "SOBOL_BURLEY")

    def trace_paths(
        geo: Geometry,
        inst: InstanceSet,
        mats: Materials,
        tex: TextureSet,
        lights: LightSet,
        world: wp.vec3,
        env: EnvironmentMap,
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
        sums = read_pixel(film, pixel)
        rays = int(0)
        first = FirstHit()
        if wp.static(PASSES):
            first = read_first_hit(film.passes, pixel)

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
                hit = SurfaceHit()
                if wp.static(VISIBILITY):
                    hit = visible_hit(geo, inst, origin, direction, t_max,
                                      wp.where(bounce == 0, SEEN_BY_CAMERA, SEEN_BY_DIFFUSE), wp.static(INSTANCES),
                                      wp.static(WIDE), wp.static(POINTS))
                else:
                    hit = closest_hit(geo, inst, origin, direction, t_max, wp.static(INSTANCES), wp.static(WIDE),
                                      wp.static(POINTS))
                rays += 1
                if wp.static(HOLDOUTS):
                    if bounce == 0 and hit.found:
                        if (hit_visibility(geo, hit) & HOLDOUT) != 0:
                            # A holdout seen by the camera: a transparent, black sample (as Cycles' holdout).
                            radiance = wp.vec3(0.0)
                            alpha = 0.0
                            break
                if wp.static(HIT_LIGHTS):
                    seen = add_light_hits(lights, origin, direction, hit.t, bounce == 0, bsdf_pdf, prev_p, prev_ns,
                                          wp.static(TREE_PMF))
                    radiance += wp.cw_mul(throughput, seen)
                    if wp.static(PASSES):
                        if bounce == 0:
                            first = add_seen_light(first, seen, True)
                if not hit.found:
                    before_background = radiance
                    if wp.static(TRANSPARENT):
                        if bounce == 0:
                            # Transparent film: the world is hidden from camera rays (it still lights).
                            alpha = 0.0
                            break
                    # The uniform world is not light-sampled: cosine sampling finds it with full weight.
                    radiance += wp.cw_mul(throughput, world)
                    if wp.static(ENV):
                        if bounce > 0 or env.visible_camera != 0:
                            w_env = float(1.0)
                            if wp.static(ENV_NEE):
                                if bounce > 0:
                                    w_env = power_heuristic(bsdf_pdf, pdf_environment(env, direction))
                            radiance += w_env * wp.cw_mul(throughput, environment_radiance(env, direction))
                    if wp.static(SUNS):
                        radiance += wp.cw_mul(throughput, add_sun_pickup(lights, direction, bounce == 0, bsdf_pdf,
                                                                         prev_p, prev_ns, wp.static(TREE_PMF)))
                    if wp.static(PASSES):
                        if bounce == 0:  # throughput is 1: what the camera sees of the background
                            first = add_seen_light(first, radiance - before_background, False)
                            first = add_miss(first, cam, direction, wp.static(ORTHO))
                    break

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
                if wp.static(TEXTURES):
                    le = hit_emission(tex, inst, hit, mat, le)
                radiance = emission_at_hit(le, lights, hit, cos_in, bounce, bsdf_pdf, prev_p, prev_ns, throughput,
                                           radiance, wp.static(TREE))

                if wp.static(PASSES):
                    if bounce == 0:
                        rho0 = mats.albedo[mat]
                        if wp.static(TEXTURES):
                            rho0 = hit_albedo(tex, inst, hit, mat, rho0)
                        first = add_seen_light(first, le, True)
                        first = add_surface(first, sample_base[pixel] + s == 0, p, ns, rho0, cam, wp.static(ORTHO))

                if bounce == max_bounces:
                    break

                rho = mats.albedo[mat]
                if wp.static(TEXTURES):
                    rho = hit_albedo(tex, inst, hit, mat, rho)
                if max_component(rho) <= 0.0:
                    break
                p_out = offset_ray_origin(p, p_error, n)

                # Next-event estimation: one emitter chosen (the emissive triangles, and the light objects unless
                # they are split), one point on it; then, when split, every light object.
                u_nee = wp.static(draw)(sobol, index, pseed, 1 + 2 * bounce)
                u_dir = wp.static(draw)(sobol, index, pseed, 2 + 2 * bounce)
                prev_p = p
                prev_ns = ns
                if lights.count > 0:
                    choice = choose_light(lights, p, ns, u_nee[2], wp.static(TREE))
                    entry = choice.entry
                    # entry -1: the tree found no emitter that can light p.
                    if entry >= 0 and entry < lights.num_triangles:
                        tri = lights.triangles[entry]
                        ls = sample_triangle_light(tri, lights.triangle_pmf, lights.areas, geo.indices, geo.points,
                                                   u_nee[0], u_nee[1])
                        tri_mat = geo.triangle_material[tri]
                        le_light = mats.emission[tri_mat]
                        if wp.static(TEXTURES):  # emitters are never instanced (meshes.py flattens them)
                            le_light = emission_at(tex, tri_mat, le_light, tri, False, ls.b0, ls.b1)
                        d = direct_from_triangle(geo, inst, lights, tri, ls, le_light, choice.pmf, p, p_out, n, ns,
                                                 rho, wp.static(INSTANCES), wp.static(WIDE), wp.static(POINTS),
                                                 wp.static(VISIBILITY))
                        radiance += wp.cw_mul(throughput, d.radiance)
                        rays += d.shadow_rays
                    elif entry >= 0 and wp.static(OBJECTS_IN_CHOICE):
                        d = direct_from_light(geo, inst, lights.lights[entry - lights.num_triangles], choice.pmf, p,
                                              p_out, n, ns, rho, u_nee[0], u_nee[1], wp.static(INSTANCES),
                                              wp.static(WIDE), wp.static(POINTS), wp.static(VISIBILITY))
                        radiance += wp.cw_mul(throughput, d.radiance)
                        rays += d.shadow_rays
                if wp.static(SPLIT):
                    # Every light object (the first one's point from u_dir[2], u_dir[3], split light k > 0 from a
                    # block of its own); in the kernel, not in a function of its own (direct.py says why).
                    for k in range(lights.num_lights):
                        alight = lights.lights[k]
                        if alight.pmf > 0.0:
                            u_light = u_dir
                            if k > 0:
                                u_light = wp.static(draw)(sobol, index, pseed, SPLIT_LIGHT_BLOCKS + 16 * bounce + k)
                            d = direct_from_light(geo, inst, alight, alight.pmf, p, p_out, n, ns, rho, u_light[2],
                                                  u_light[3], wp.static(INSTANCES), wp.static(WIDE),
                                                  wp.static(POINTS), wp.static(VISIBILITY))
                            radiance += wp.cw_mul(throughput, d.radiance)
                            rays += d.shadow_rays

                if wp.static(ENV_NEE):
                    u_env = wp.static(draw)(sobol, index, pseed, ENVIRONMENT_BLOCKS + bounce)
                    d = direct_from_environment(geo, inst, env, p_out, n, ns, rho, u_env[0], u_env[1],
                                                wp.static(INSTANCES), wp.static(WIDE), wp.static(POINTS),
                                                wp.static(VISIBILITY))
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

                if bounce + 1 >= wp.static(RR_START):
                    survive = survival_probability(throughput, wp.static(RR_SQRT))
                    if u_nee[3] >= survive:
                        break
                    throughput = throughput / survive

            sums = add_sample(sums, radiance, alpha, film)

        write_pixel(film, pixel, sums, rays, num_samples)
        if wp.static(PASSES):
            write_first_hit(film.passes, pixel, first)

    on = "_".join(k for k, v in vars(features).items() if v) or "base"
    rr = f"rr{RR_START}{'sqrt' if RR_SQRT else 'm'}"
    # Warp names a module="unique" module by the kernel's name and code: every build that differs in its
    # options must differ in its name, or the builds would share one module (and its last options).
    inline = "" if inline_threshold == DEFAULT_OPTIONS.cpu_inline_threshold else f"_inline{int(inline_threshold)}"
    name = f"trace_paths_{on}_{rr}{inline}{'_portable' if portable else ''}"
    # No backward pass: nothing differentiates the renderer, and it halves the compile time.
    kernel = wp.kernel(trace_paths, name=name, enable_backward=False, module="unique",
                       launch_bounds=launch.launch_bounds)
    set_cpu_flags(kernel.module, integrator_flags(portable, inline_threshold))
    _kernels[key] = kernel
    return kernel


def device_kernel(features: Features, device: str, options: RenderOptions = DEFAULT_OPTIONS,
                  portable: bool = False):
    """The integrator kernel that renders ``features`` on ``device`` with ``options`` (``portable``: its build
    for the generic CPU target)."""
    return trace_kernel(features, options.roulette, options.launch_for(device), portable,
                        options.cpu_inline_threshold)


def starts_portable(features: Features, device: str, options: RenderOptions = DEFAULT_OPTIONS) -> bool:
    """Whether a render of ``features`` on ``device`` starts with the portable integrator (kernels/portable.py):
    on the CPU, with ``options.portable_kernels``, where the native build is not compiled yet and the portable
    one is (shipped in the package)."""
    if is_cuda(device) or not options.portable_kernels:
        return False
    if is_compiled(device_kernel(features, device, options).module):
        return False
    return is_compiled(device_kernel(features, device, options, portable=True).module)


def load_kernels(device: str, features: Features | None = None, options: RenderOptions = DEFAULT_OPTIONS,
                 portable: bool | None = None) -> bool:
    """Compile the integrator for ``device``, ``features`` and ``options``, or load it from Warp's kernel cache
    (seconds the first time, milliseconds after), before any thread launches it, so that none waits on
    another. ``portable``: that build; None: the one a render starts with (:func:`starts_portable`). Whether
    the build loaded is the portable one."""
    init_warp()
    features = features or Features()
    chosen = portable
    if chosen is None:
        chosen = starts_portable(features, device, options)
    module = device_kernel(features, device, options, chosen).module
    try:
        with _load_lock(module):
            wp.load_module(module, device=device)
    except Exception:
        if portable is not None or not chosen:
            raise
        # A shipped object this process cannot load (a damaged or foreign file): the native build, compiled.
        chosen = False
        module = device_kernel(features, device, options).module
        with _load_lock(module):
            wp.load_module(module, device=device)
    return chosen
