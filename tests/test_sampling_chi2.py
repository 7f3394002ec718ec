"""χ² tests of every sampler the integrator uses, against the pdf functions its MIS weights use: the cosine
hemisphere, emissive triangles, every light object's shape (rectangle, sphere, soft-falloff disk, ellipse, the
sun's cone), the environment image, the light choice by power, the concentric disk of the lens, and the pixel
filters' tables. (The light tree's choice has its χ² test in test_light_tree.py, the Sobol pattern its own in
test_qmc.py.)

Samples and pdf values come from Warp kernels that call the integrator's own ``sample_*`` and ``pdf_*``
functions, so a change to either that makes them disagree fails here.
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from addon.kernels.film.pixel_filter import (
    cdf_filter_table,
    filter_cdf,
    filter_table,
    sample_filter,
)
from addon.kernels.lights.emissive_triangles import (
    pdf_emissive_triangle,
    sample_triangle_light,
)
from addon.kernels.lights.environment import EnvironmentMap, pdf_environment, sample_environment, upload_environment
from addon.kernels.lights.light_objects import (
    LightObject,
    intersect_light,
    pdf_light,
    sample_light,
    sun_pickup,
)
from addon.kernels.lights.power import build_light_selection
from addon.kernels.lights.upload import light_object_structs
from addon.kernels.runtime import init_warp
from addon.kernels.sampling.samplers import (
    basis_to_world,
    pdf_concentric_disk,
    pdf_cosine_hemisphere,
    pdf_uniform_cone,
    sample_concentric_disk,
    sample_cosine_hemisphere,
    sample_discrete_cdf,
)
from addon.kernels.sampling.spherical_rectangle import spherical_rect
from addon.kernels import Camera, Scene
from addon.kernels.scene import LIGHT_KINDS, Environment, Lights
from addon.kernels.scene.validate import triangle_areas
from support.analytic_scenes import rect_lights
from tests.chi2 import chi2_test, direction_cells, integrate_pdf

N_SAMPLES = 1_000_000
RES_THETA, RES_PHI = 16, 33
NUM_TESTS = 15
"""The χ² tests in this file, for Šidák's correction: three normals of the cosine hemisphere, triangles, five
light shapes, the discrete choice, the concentric disk, three pixel filters, the environment."""
PDF_INTEGRAL = 1e-3
"""How far from 1 a solid-angle pdf may integrate over the sphere: integrate_pdf's quadrature (a fine grid along
the support's edges) gets every pdf here to within 1e-4 of 1, so a pdf whose scale is off by 0.1 % (a wrong area
or cone factor, which the χ² test alone would take 10⁶ samples to see only at about 0.3 %) fails."""


@wp.kernel
def draw_cosine(n: wp.vec3, seed: int, out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    rng = wp.rand_init(seed, i)
    local = sample_cosine_hemisphere(wp.randf(rng), wp.randf(rng))
    out[i] = wp.normalize(basis_to_world(n, local))


@wp.kernel
def eval_cosine(n: wp.vec3, dirs: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = pdf_cosine_hemisphere(wp.dot(n, dirs[i]))


@wp.kernel
def draw_light_directions(p: wp.vec3, light_triangles: wp.array(dtype=wp.int32), cdf: wp.array(dtype=float),
                          num_lights: int, pmf: wp.array(dtype=float), areas: wp.array(dtype=float),
                          indices: wp.array(dtype=wp.int32), points: wp.array(dtype=wp.vec3), seed: int,
                          out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    rng = wp.rand_init(seed, i)
    u0 = wp.randf(rng)
    u1 = wp.randf(rng)
    u2 = wp.randf(rng)
    tri = light_triangles[sample_discrete_cdf(cdf, num_lights, u0)]
    s = sample_triangle_light(tri, pmf, areas, indices, points, u1, u2)
    out[i] = wp.normalize(s.position - p)


@wp.kernel
def eval_light_pdf(mesh: wp.uint64, p: wp.vec3, dirs: wp.array(dtype=wp.vec3), pmf: wp.array(dtype=float),
                   areas: wp.array(dtype=float), out: wp.array(dtype=float)):
    i = wp.tid()
    d = dirs[i]
    hit = wp.mesh_query_ray(mesh, p, d, 1.0e30)
    out[i] = 0.0
    if hit.result:
        out[i] = pdf_emissive_triangle(pmf[hit.face], areas[hit.face], hit.t, wp.dot(hit.normal, d))


@wp.kernel
def draw_discrete(cdf: wp.array(dtype=float), count: int, seed: int, out: wp.array(dtype=wp.int32)):
    i = wp.tid()
    rng = wp.rand_init(seed, i)
    out[i] = sample_discrete_cdf(cdf, count, wp.randf(rng))


def expected_counts(kernel, inputs_before, inputs_after, device, sub: int = 8) -> np.ndarray:
    """N_SAMPLES times the integral over each cell of the pdf that ``kernel`` evaluates per direction."""

    def pdf_of(dirs):
        out = wp.empty(len(dirs), dtype=float, device=device)
        wp.launch(kernel, len(dirs), inputs=[*inputs_before, wp.array(dirs, dtype=wp.vec3, device=device),
                                             *inputs_after, out], device=device)
        return out.numpy()

    return N_SAMPLES * integrate_pdf(pdf_of, RES_THETA, RES_PHI, sub=sub)


def observed_counts(dirs: wp.array) -> np.ndarray:
    return np.bincount(direction_cells(dirs.numpy(), RES_THETA, RES_PHI), minlength=RES_THETA * RES_PHI)


def test_cosine_hemisphere_about_an_arbitrary_normal(device):
    init_warp()
    for k, n in enumerate([(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.48, -0.6, 0.64)]):
        n = wp.vec3(*n)
        out = wp.empty(N_SAMPLES, dtype=wp.vec3, device=device)
        wp.launch(draw_cosine, N_SAMPLES, inputs=[n, 17 + k, out], device=device)
        expected = expected_counts(eval_cosine, [n], [], device)
        passed, p, text = chi2_test(observed_counts(out), expected, NUM_TESTS)
        print(f"\nMEASURED χ² cosine hemisphere about {n} on {device}: {text}")
        assert passed, f"normal {n}: {text}"


def light_set():
    """Three emissive triangles of different size, orientation and colour around the origin, none hiding
    another as seen from the origin, and one black triangle that must never be chosen. They stay away from
    the poles of the binning grid, whose thin cells would need a finer quadrature."""
    v = np.array([
        [-1, 2, -1], [1, 2, -1], [0, 2, 1.5],          # ahead, facing the origin
        [2, -1, 0], [2.5, 1, 0.5], [2, 0, 2],          # to the side, tilted
        [-0.6, -3, -0.4], [0.8, -3.2, -0.5], [0, -3, 0.9],  # behind, small and bright
        [-3, 0, 0], [-3, 1, 0], [-3, 0, 1],            # black
    ], np.float32)
    t = np.arange(12, dtype=np.int32).reshape(4, 3)
    emission = np.array([[1, 1, 1], [0.2, 0.5, 2.0], [8, 4, 1], [0, 0, 0]], np.float32)
    return v, t, emission


def test_emissive_triangle_sampling_matches_its_solid_angle_pdf(device):
    init_warp()
    v, t, emission = light_set()
    areas = triangle_areas(v, t).astype(np.float32)
    dist = build_light_selection(emission, areas)
    assert dist.triangle_pmf[3] == 0.0 and 3 not in dist.triangles
    pts = wp.array(v, dtype=wp.vec3, device=device)
    idx = wp.array(t.reshape(-1), dtype=wp.int32, device=device)
    mesh = wp.Mesh(points=pts, indices=idx)
    arr = lambda a, dt: wp.array(a, dtype=dt, device=device)  # noqa: E731
    pmf, area_arr = arr(dist.triangle_pmf, float), arr(areas, float)
    p = wp.vec3(0.0, 0.0, 0.0)
    out = wp.empty(N_SAMPLES, dtype=wp.vec3, device=device)
    wp.launch(draw_light_directions, N_SAMPLES,
              inputs=[p, arr(dist.triangles, wp.int32), arr(dist.cdf, float), len(dist.triangles), pmf, area_arr,
                      idx, pts, 5, out], device=device)
    expected = expected_counts(eval_light_pdf, [mesh.id, p], [pmf, area_arr], device)
    assert abs(expected.sum() / N_SAMPLES - 1) < PDF_INTEGRAL, "the solid-angle pdf does not integrate to 1"
    passed, p_value, text = chi2_test(observed_counts(out), expected, NUM_TESTS)
    print(f"\nMEASURED χ² emissive triangles (solid angle) on {device}: {text}; "
          f"pdf integrates to {expected.sum() / N_SAMPLES:.5f}")
    assert passed, text


@wp.kernel
def draw_area_light(light: LightObject, p: wp.vec3, seed: int, out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    rng = wp.rand_init(seed, i)
    s = sample_light(light, p, wp.randf(rng), wp.randf(rng))
    out[i] = wp.where(s.valid != 0, s.direction, wp.vec3(0.0))


@wp.kernel
def eval_area_light(light: LightObject, p: wp.vec3, dirs: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    i = wp.tid()
    t = intersect_light(light, p, dirs[i], 1.0e30)
    out[i] = wp.where(t > 0.0, pdf_light(light, p, dirs[i], t, 1.0), 0.0)


@wp.kernel
def rect_solid_angle(light: LightObject, p: wp.vec3, out: wp.array(dtype=float)):
    out[0] = spherical_rect(light.position, light.axis_u, light.axis_v, p).solid_angle


def test_rectangle_light_sampling_matches_its_solid_angle_pdf(device):
    """A large tilted rectangle light close to the point is sampled uniformly in its solid angle (Ureña et al.
    2013), and pdf_light, which MIS uses for the BSDF rays that hit it, is that density. (A rectangle small
    enough to be sampled by area fits in one cell of the grid; the exact plane of test_kernels_analytic checks
    it.)"""
    init_warp()
    lights = rect_lights([(0.3, 1.2, 0.2)], [(1.0, 0.2, 0.0)], [(-0.08, 0.4, 0.7)], np.ones((1, 3)))
    light = light_object_structs(lights, np.ones(1))[0]
    p = wp.vec3(0.0, 0.0, 0.0)
    assert np.dot(lights.direction[0], -lights.position[0]) > 0, "the light faces the point"
    omega = wp.zeros(1, dtype=float, device=device)
    wp.launch(rect_solid_angle, 1, inputs=[light, p, omega], device=device)
    out = wp.empty(N_SAMPLES, dtype=wp.vec3, device=device)
    wp.launch(draw_area_light, N_SAMPLES, inputs=[light, p, 11, out], device=device)
    assert np.all(np.abs(np.linalg.norm(out.numpy(), axis=1) - 1) < 1e-4), "invalid samples"
    expected = expected_counts(eval_area_light, [light, p], [], device)
    passed, p_value, text = chi2_test(observed_counts(out), expected, NUM_TESTS)
    print(f"\nMEASURED χ² rectangle light (solid angle {omega.numpy()[0]:.3f} sr) on {device}: {text}; pdf integrates "
          f"to {expected.sum() / N_SAMPLES:.5f}")
    assert omega.numpy()[0] > 0.5, "sampled in solid angle"
    assert abs(expected.sum() / N_SAMPLES - 1) < PDF_INTEGRAL, "the pdf does not integrate to 1"
    assert passed, text


def test_discrete_sampling_by_power(device):
    init_warp()
    weights = np.array([0.0, 3.0, 1e-3, 0.0, 5.0, 1.0, 0.0, 2.5], np.float64)
    dist = build_light_selection(np.ones((len(weights), 3)), weights)
    out = wp.empty(N_SAMPLES, dtype=wp.int32, device=device)
    wp.launch(draw_discrete, N_SAMPLES, inputs=[wp.array(dist.cdf, dtype=float, device=device), len(dist.cdf), 9,
                                                out], device=device)
    observed = np.bincount(dist.triangles[out.numpy()], minlength=len(weights))
    assert np.all(observed[weights == 0] == 0), "a zero-power light was chosen"
    expected = N_SAMPLES * weights / weights.sum()
    passed, p, text = chi2_test(observed[weights > 0], expected[weights > 0], NUM_TESTS)
    print(f"\nMEASURED χ² light choice by power on {device}: {text}")
    assert passed, text
    assert np.allclose(dist.triangle_pmf, weights / weights.sum(), rtol=1e-6)


def one_light(kind: str, position, direction=(0.0, 0.0, -1.0), axis_u=(0.0, 0.0, 0.0), axis_v=(0.0, 0.0, 0.0),
              radius: float = 0.0, soft_falloff: int = 0, half_angle: float = 0.0) -> Lights:
    """One light object (a Lights row) of ``kind`` (LIGHT_KINDS), lit from the origin's side."""
    u, v = np.asarray(axis_u, np.float64), np.asarray(axis_v, np.float64)
    area = 4 * np.linalg.norm(np.cross(u, v))
    if kind == "AREA_ELLIPSE":
        area *= np.pi / 4
    row = lambda a, shape=(3,): np.asarray(a, np.float32).reshape(1, *shape)  # noqa: E731
    return Lights(kind=np.array([LIGHT_KINDS[kind]], np.int32), flags=np.array([6], np.int32),
                  soft_falloff=np.array([soft_falloff], np.int32), position=row(position),
                  direction=row(np.asarray(direction) / np.linalg.norm(direction)), axis_u=row(u), axis_v=row(v),
                  spot_rows=np.eye(3, dtype=np.float32)[None], radiance=np.ones((1, 3), np.float32),
                  radius=np.array([radius], np.float32), cos_half=np.array([np.cos(half_angle)], np.float32),
                  one_minus_cos_half=np.array([2 * np.sin(half_angle / 2) ** 2], np.float32),
                  spot_smooth=np.zeros(1, np.float32), area=np.array([area], np.float32), names=[kind])


@wp.kernel
def eval_sun(light: LightObject, dirs: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    """The density MIS gives a BSDF ray that looks into the sun (integrator/emission.add_sun_pickup)."""
    i = wp.tid()
    out[i] = sun_pickup(light, dirs[i]) * pdf_uniform_cone(light.one_minus_cos_half)


# Each shape seen from the origin, away from the poles of the binning grid (whose thin cells would need a finer
# quadrature), large enough to cover many cells: the ellipse is tilted, its axes of different lengths (at right
# angles, as Blender's are: a sheared light, the child of a non-uniformly scaled and rotated parent, is drawn
# as the parallelogram its axes span but intersected as if they were perpendicular); its direction is u x v.
LIGHT_SHAPES = {
    "sphere": lambda: one_light("POINT", (0.3, 1.2, 0.4), radius=0.6),
    "soft-falloff disk": lambda: one_light("POINT", (0.3, 1.2, 0.4), radius=0.6, soft_falloff=1),
    "ellipse": lambda: one_light("AREA_ELLIPSE", (0.3, 1.2, 0.2), direction=(-0.03, -0.6, 0.09),
                                 axis_u=(0.9, 0.0, 0.3), axis_v=(-0.2, 0.1, 0.6)),
    "sun cone": lambda: one_light("SUN", (0.0, 0.0, 0.0), direction=(-0.5, -0.7, -0.3), half_angle=np.radians(25)),
}


def test_light_shapes_match_their_solid_angle_pdfs(device):
    """Next-event estimation's directions towards a sphere light (a uniform cone), a soft-falloff disk (a uniform
    disk facing the point), an ellipse (uniform by area) and a sun of 50° (a uniform cone) are distributed as the
    pdf MIS uses for the BSDF rays that meet them: pdf_light at the ray's hit, or for the sun its cone's."""
    init_warp()
    p = wp.vec3(0.0, 0.0, 0.0)
    for k, (name, make) in enumerate(LIGHT_SHAPES.items()):
        lights = make()
        light = light_object_structs(lights, np.ones(1))[0]
        out = wp.empty(N_SAMPLES, dtype=wp.vec3, device=device)
        wp.launch(draw_area_light, N_SAMPLES, inputs=[light, p, 21 + k, out], device=device)
        dirs = out.numpy()
        assert np.all(np.abs(np.linalg.norm(dirs, axis=1) - 1) < 1e-4), f"{name}: invalid samples"
        if name == "sun cone":
            expected = expected_counts(eval_sun, [light], [], device)
        else:
            expected = expected_counts(eval_area_light, [light, p], [], device)
        passed, p_value, text = chi2_test(observed_counts(out), expected, NUM_TESTS)
        integral = expected.sum() / N_SAMPLES
        print(f"\nMEASURED χ² {name} light on {device}: {text}; pdf integrates to {integral:.5f}")
        assert abs(integral - 1) < PDF_INTEGRAL, f"{name}: the pdf integrates to {integral}"
        assert passed, f"{name}: {text}"


@wp.kernel
def draw_disk_lifted(seed: int, out: wp.array(dtype=wp.vec3)):
    """Concentric-disk points lifted to the hemisphere (Malley): uniform on the disk if and only if the lifted
    directions are cosine-distributed, so the sphere's χ² harness tests the disk."""
    i = wp.tid()
    rng = wp.rand_init(seed, i)
    d = sample_concentric_disk(wp.randf(rng), wp.randf(rng))
    out[i] = wp.vec3(d[0], d[1], wp.sqrt(wp.max(0.0, 1.0 - d[0] * d[0] - d[1] * d[1])))


@wp.kernel
def eval_disk_lifted(dirs: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    """The disk's area density carried to the hemisphere: dA = cos θ dω, so pdf_ω = pdf_A cos θ."""
    i = wp.tid()
    out[i] = pdf_concentric_disk() * wp.max(dirs[i][2], 0.0)


def test_concentric_disk_is_uniform(device):
    """The lens's sampler (film/camera.py's depth of field) puts points uniformly on the unit disk."""
    init_warp()
    out = wp.empty(N_SAMPLES, dtype=wp.vec3, device=device)
    wp.launch(draw_disk_lifted, N_SAMPLES, inputs=[31, out], device=device)
    expected = expected_counts(eval_disk_lifted, [], [], device)
    passed, p_value, text = chi2_test(observed_counts(out), expected, NUM_TESTS)
    print(f"\nMEASURED χ² concentric disk on {device}: {text}")
    assert passed, text


@wp.kernel
def draw_filter_offsets(table: wp.array(dtype=float), seed: int, out: wp.array(dtype=float)):
    i = wp.tid()
    rng = wp.rand_init(seed, i)
    out[i] = sample_filter(table, wp.randf(rng))


FILTERS = [("BOX", 1.0), ("BLACKMAN_HARRIS", 1.5), ("BLACKMAN_HARRIS", 3.0)]
FILTER_CELLS = 61


@pytest.mark.parametrize("filter_type, width", FILTERS)
def test_pixel_filter_offsets_follow_the_filter_table(filter_type, width, device):
    """The camera's pixel offsets (filter importance sampling: sample_filter on the tabulated inverse CDF) are
    distributed as the table says (pixel_filter.cdf_filter_table, its twin): one-dimensional χ² over the
    filter's support."""
    init_warp()
    table_np = filter_table(filter_type, width)
    table = wp.array(table_np, dtype=float, device=device)
    out = wp.empty(N_SAMPLES, dtype=float, device=device)
    wp.launch(draw_filter_offsets, N_SAMPLES, inputs=[table, 41, out], device=device)
    x = out.numpy().astype(np.float64)
    half = 0.5 * width * (1 if filter_type == "BOX" else 2)
    assert np.all(np.abs(x) <= half * (1 + 1e-6)), "an offset outside the filter's support"
    edges = np.linspace(-half, half, FILTER_CELLS + 1)
    observed = np.histogram(np.clip(x, -half, half), edges)[0]
    expected = N_SAMPLES * np.diff(cdf_filter_table(table_np, edges))
    passed, p_value, text = chi2_test(observed, expected, NUM_TESTS)
    print(f"\nMEASURED χ² pixel filter {filter_type} {width} px on {device}: {text}")
    assert passed, text


TABLE_CDF_ERROR = 1e-5
"""How far the table's entries may sit off the filter's exact CDF, in probability: filter_table integrates the
window by the trapezoid rule on 4,097 points and inverts it by linear interpolation between them, each step
off by at most (Δx)² max|f'| / 8 ≈ 1e-7 at Δx = 3 px / 4096 (|f'| is below 3 per px² for these widths); the
bound leaves a margin of 100, and a wrong window or width moves the entries by 1e-2 or more."""


@pytest.mark.parametrize("filter_type, width", FILTERS)
def test_pixel_filter_table_is_the_filters_inverse_cdf(filter_type, width):
    """The table the sampler reads is the filter's inverse CDF: at each entry the filter's exact CDF
    (pixel_filter.filter_cdf, in closed form) is the entry's probability, so the sampled distribution is
    within one table step, 1/1023 in probability, of the filter's everywhere."""
    table = filter_table(filter_type, width)
    u = np.linspace(0.0, 1.0, len(table))
    error = np.abs(filter_cdf(filter_type, width, table.astype(np.float64)) - u)
    # The entries are float32: their rounding moves the CDF by up to f(x) ulp(x) ≈ 1e-7 as well.
    print(f"\nMEASURED pixel filter {filter_type} {width} px table: largest CDF error at an entry {error.max():.1e}")
    assert error.max() < TABLE_CDF_ERROR, error.max()


@wp.kernel
def draw_environment(env: EnvironmentMap, seed: int, out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    rng = wp.rand_init(seed, i)
    out[i] = sample_environment(env, wp.randf(rng), wp.randf(rng)).direction


@wp.kernel
def eval_environment(env: EnvironmentMap, dirs: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = pdf_environment(env, dirs[i])


def test_environment_sampling_matches_its_solid_angle_pdf(device):
    """An 8 x 16 image with a bright spot, a black band and noise, turned by a rotation: directions drawn by
    luminance against the pdf MIS uses (a mismatch in the sin θ factor, the row order or the rotation fails)."""
    init_warp()
    rng = np.random.default_rng(7)
    pixels = rng.uniform(0.0, 1.0, (8, 16, 4)).astype(np.float32)
    pixels[2] = 0.0  # a black row: never drawn, pdf 0
    pixels[5, 3, :3] = 40.0  # a sun
    c, s = np.cos(0.7), np.sin(0.7)
    rotation = np.array([[c, -s, 0.0], [s * 0.6, c * 0.6, 0.8], [-s * 0.8, -c * 0.8, 0.6]])
    scene = Scene(width=1, height=1, camera=Camera(), vertices=np.zeros((0, 3)), triangles=np.zeros((0, 3)),
                  triangle_material=np.zeros(0), material_albedo=np.zeros((0, 3)), material_emission=np.zeros((0, 3)),
                  environment=Environment(pixels=pixels, interpolation=0, to_image=rotation))
    env = upload_environment(scene, np.array([0.2126729, 0.7151522, 0.0721750]), device)
    out = wp.empty(N_SAMPLES, dtype=wp.vec3, device=device)
    wp.launch(draw_environment, N_SAMPLES, inputs=[env, 23, out], device=device)
    # The pdf steps at every texel's edge, inside the cells too: a 64 x 64 midpoint rule in every cell (the
    # harness refines only along a support's edges) keeps the quadrature's error far below the noise.
    expected = expected_counts(eval_environment, [env], [], device, sub=64)
    passed, p, text = chi2_test(observed_counts(out), expected, NUM_TESTS)
    print(f"\nMEASURED χ² environment on {device}: {text}")
    assert passed, text
    integral = expected.sum() / N_SAMPLES
    assert abs(integral - 1.0) < PDF_INTEGRAL, f"the environment's pdf integrates to {integral}"
