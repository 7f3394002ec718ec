"""Blender's light objects with Cycles' conventions (4.x-5.x): point and spot lights (a sphere of radius r,
or with soft falloff a disk facing the shading point, or a delta light at r = 0), sun (a cone of directions),
area lights (rectangle or ellipse, one-sided towards the light's local -Z).

Each type has its sampler and its pdf side by side (next-event estimation draws from ``sample_*``; MIS weights
of BSDF rays that hit a light use ``pdf_*``, which is the density the sampler would have produced), and an
``intersect_*`` for the rays that hit it. Lights do not block rays: a ray picks up every light it passes and
goes on, as in Cycles. Sources: Cycles' kernel/light/{point,spot,distant,area}.h for the conventions; PBRT 4th
ed. 12.2 and A.5 for the sampling (uniform cone with its small-angle form, concentric disk).
"""

from __future__ import annotations

import warp as wp

from .offset import GAMMA_7, SQRT_3, max_abs
from .scene import LIGHT_FLAGS, LIGHT_KINDS
from .sampling import basis_to_world, sample_concentric_disk

POINT = wp.constant(LIGHT_KINDS["POINT"])
SPOT = wp.constant(LIGHT_KINDS["SPOT"])
SUN = wp.constant(LIGHT_KINDS["SUN"])
AREA_RECT = wp.constant(LIGHT_KINDS["AREA_RECT"])
AREA_ELLIPSE = wp.constant(LIGHT_KINDS["AREA_ELLIPSE"])

VISIBLE_CAMERA = wp.constant(LIGHT_FLAGS["VISIBLE_CAMERA"])
"""Camera rays see the light (Object > Visibility > Camera)."""
HITTABLE = wp.constant(LIGHT_FLAGS["HITTABLE"])
"""BSDF rays hit it and MIS combines them with next-event estimation (Cycles: multiple importance on and a
light with extent)."""
VISIBLE_DIFFUSE = wp.constant(LIGHT_FLAGS["VISIBLE_DIFFUSE"])
"""It lights diffuse surfaces (Object > Visibility > Diffuse)."""

TWO_PI = wp.constant(6.283185307179586)
INV_TWO_PI = wp.constant(0.15915494309189535)
PI = wp.constant(3.141592653589793)


@wp.struct
class AnalyticLight:
    kind: int
    flags: int
    soft_falloff: int
    """Point and spot: 1 for Cycles' soft falloff (a disk facing the shading point), 0 for a sphere."""
    position: wp.vec3
    direction: wp.vec3
    """Unit direction the light travels: the spot's axis, the area light's normal on its emitting side, the
    sun's rays (from the sun into the scene)."""
    axis_u: wp.vec3
    """Area light: half the extent along the light's local X (world vector, object scale included)."""
    axis_v: wp.vec3
    spot_x: wp.vec3
    """Spot: rows of the inverse object matrix (world to light space), so that scale makes the cone elliptic."""
    spot_y: wp.vec3
    spot_z: wp.vec3
    radiance: wp.vec3
    """Radiance L; intensity I (W/sr) for a point or spot of radius 0; irradiance for a sun of angle 0."""
    radius: float
    cos_half: float
    """Spot: cos(spot_size / 2); sun: cos(angle / 2)."""
    one_minus_cos_half: float
    """Sun: 1 - cos(angle / 2), computed without cancellation."""
    spot_smooth: float
    """Spot: 1 / ((1 - cos_half) * spot_blend); very large for a hard edge."""
    area: float
    pmf: float
    """Probability that next-event estimation picks this light."""


@wp.struct
class LightSample:
    """A point (or a direction, for the sun) on a light, seen from a shading point."""

    valid: int
    direction: wp.vec3
    """Unit direction from the shading point to the light."""
    distance: float
    """To the light point (a very large value for the sun)."""
    position: wp.vec3
    error: float
    normal: wp.vec3
    """At the light point, facing the shading point (for the shadow ray's end offset)."""
    radiance: wp.vec3
    """Including the spot's mask; for delta lights, intensity / distance² (or irradiance)."""
    pdf: float
    """Solid-angle density without the light's pmf; 0 for a delta light."""


@wp.func
def smoothstep01(x: float) -> float:
    t = wp.clamp(x, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@wp.func
def spot_mask(light: AnalyticLight, from_light: wp.vec3) -> float:
    """Cycles' spot attenuation for the direction ``from_light`` (light to shading point, any length)."""
    if light.kind != SPOT:
        return 1.0
    local = wp.vec3(wp.dot(light.spot_x, from_light), wp.dot(light.spot_y, from_light),
                    wp.dot(light.spot_z, from_light))
    length = wp.length(local)
    if length <= 0.0:
        return 0.0
    cos_axis = -local[2] / length  # the spot shines along its local -Z
    return smoothstep01((cos_axis - light.cos_half) * light.spot_smooth)


@wp.func
def one_minus_cos_from_sin2(sin2: float) -> float:
    """1 - sqrt(1 - sin²) without cancellation for small angles (Taylor: sin²/2 + sin⁴/8)."""
    if sin2 < 1.0e-3:
        return 0.5 * sin2 + 0.125 * sin2 * sin2
    return 1.0 - wp.sqrt(wp.max(0.0, 1.0 - sin2))


@wp.func
def sample_uniform_cone(axis: wp.vec3, one_minus_cos_max: float, u1: float, u2: float) -> wp.vec3:
    """Uniform direction within the cone about ``axis`` (PBRT 4th ed. A.5.4), written in 1 - cos θ so that
    tiny cones keep their precision."""
    omc = u1 * one_minus_cos_max
    cos_t = 1.0 - omc
    sin_t = wp.sqrt(wp.max(0.0, omc * (2.0 - omc)))
    phi = TWO_PI * u2
    return wp.normalize(basis_to_world(axis, wp.vec3(sin_t * wp.cos(phi), sin_t * wp.sin(phi), cos_t)))


@wp.func
def pdf_uniform_cone(one_minus_cos_max: float) -> float:
    return INV_TWO_PI / one_minus_cos_max


@wp.func
def sphere_one_minus_cos(light: AnalyticLight, p: wp.vec3) -> float:
    """1 - cos θmax of the sphere seen from p; 0 when p is inside it (then next-event estimation skips it)."""
    to_c = light.position - p
    d2 = wp.dot(to_c, to_c)
    r2 = light.radius * light.radius
    if d2 <= r2:
        return 0.0
    return one_minus_cos_from_sin2(r2 / d2)


@wp.func
def intersect_sphere(light: AnalyticLight, o: wp.vec3, d: wp.vec3, t_max: float) -> float:
    """Nearest t in (0, t_max) where the ray meets the sphere, else -1 (stable form of the quadratic)."""
    oc = o - light.position
    b = wp.dot(oc, d)
    # |oc|² - b² as the squared distance of the centre from the ray, which keeps precision for small spheres.
    perp = oc - b * d
    disc = light.radius * light.radius - wp.dot(perp, perp)
    if disc < 0.0:
        return -1.0
    root = wp.sqrt(disc)
    t0 = -b - root
    t1 = -b + root
    t = wp.where(t0 > 0.0, t0, t1)
    if t <= 0.0 or t >= t_max:
        return -1.0
    return t


@wp.func
def intersect_facing_disk(light: AnalyticLight, o: wp.vec3, d: wp.vec3, t_max: float) -> float:
    """Soft falloff: the disk of radius r at the light, facing the ray origin ``o``."""
    n = wp.normalize(o - light.position)
    denom = wp.dot(d, n)
    if denom >= 0.0:
        return -1.0
    t = wp.dot(light.position - o, n) / denom
    if t <= 0.0 or t >= t_max:
        return -1.0
    q = o + t * d - light.position
    if wp.dot(q, q) > light.radius * light.radius:
        return -1.0
    return t


@wp.func
def disk_pdf(light: AnalyticLight, p: wp.vec3, q: wp.vec3) -> float:
    """Solid-angle density from p of a uniform point q on the disk of radius r facing p."""
    n = wp.normalize(p - light.position)
    w = p - q
    dist2 = wp.dot(w, w)
    cos_l = wp.dot(n, w) / wp.sqrt(dist2)
    if cos_l <= 0.0:
        return 0.0
    return dist2 / (PI * light.radius * light.radius * cos_l)


@wp.func
def area_local(light: AnalyticLight, q: wp.vec3) -> wp.vec2:
    r = q - light.position
    return wp.vec2(wp.dot(r, light.axis_u) / wp.dot(light.axis_u, light.axis_u),
                   wp.dot(r, light.axis_v) / wp.dot(light.axis_v, light.axis_v))


@wp.func
def intersect_area(light: AnalyticLight, o: wp.vec3, d: wp.vec3, t_max: float) -> float:
    """The rectangle or ellipse, from its emitting side only (Cycles' area lights are one-sided)."""
    denom = wp.dot(d, light.direction)
    if denom >= 0.0:
        return -1.0
    t = wp.dot(light.position - o, light.direction) / denom
    if t <= 0.0 or t >= t_max:
        return -1.0
    uv = area_local(light, o + t * d)
    if light.kind == AREA_RECT:
        if wp.abs(uv[0]) > 1.0 or wp.abs(uv[1]) > 1.0:
            return -1.0
    elif uv[0] * uv[0] + uv[1] * uv[1] > 1.0:
        return -1.0
    return t


@wp.func
def area_pdf(light: AnalyticLight, p: wp.vec3, q: wp.vec3) -> float:
    """Solid-angle density from p of a uniform point q on the area light (1 / area per unit area)."""
    w = p - q
    dist2 = wp.dot(w, w)
    cos_l = wp.dot(light.direction, w) / wp.sqrt(dist2)
    if cos_l <= 0.0:
        return 0.0
    return dist2 / (light.area * cos_l)


MIN_RECT_SOLID_ANGLE = wp.constant(1.0e-2)
"""Below this solid angle (sr) a rectangle light is sampled by area instead: the solid angle is a sum of four
angles less 2π, whose float32 rounding (about 1e-6) would bias the estimate beyond 0.01 %; a rectangle that
small and far is sampled almost ideally by area anyway (its 1/r² and cosine vary little over it)."""


@wp.struct
class SphericalRect:
    """A rectangle light as seen from a point o, for sampling it uniformly in solid angle (Ureña, Fajardo and
    King, "An Area-Preserving Parametrization for Spherical Rectangles", EGSR 2013, as Cycles does): a frame
    (x, y along the sides, z away from the rectangle's plane on o's side), the rectangle's extent in it
    (x0..x1, y0..y1 at height z0 < 0), and the spherical rectangle's solid angle ``solid_angle`` with the
    constants b0, b1, k of the parametrization. ``solid_angle`` is 0 where the rectangle cannot be sampled so
    (too small, or sides not at right angles): then it is sampled by area."""
    o: wp.vec3
    x: wp.vec3
    y: wp.vec3
    z: wp.vec3
    x0: float
    x1: float
    y0: float
    y1: float
    z0: float
    b0: float
    b1: float
    k: float
    solid_angle: float


@wp.func
def inner_angle(a: wp.vec3, b: wp.vec3) -> float:
    """The angle between two great-circle edges with unit normals a and b: acos(-a . b)."""
    return wp.acos(wp.clamp(-wp.dot(a, b), -1.0, 1.0))


@wp.func
def spherical_rect(light: AnalyticLight, o: wp.vec3) -> SphericalRect:
    r = SphericalRect()
    r.o = o
    lu = wp.length(light.axis_u)
    lv = wp.length(light.axis_v)
    if lu <= 0.0 or lv <= 0.0:
        return r
    r.x = light.axis_u / lu
    r.y = light.axis_v / lv
    if wp.abs(wp.dot(r.x, r.y)) > 1.0e-4:  # a sheared rectangle is a parallelogram
        return r
    r.z = wp.normalize(wp.cross(r.x, r.y))
    d = light.position - light.axis_u - light.axis_v - o  # from o to the corner
    r.z0 = wp.dot(d, r.z)
    if r.z0 > 0.0:
        r.z = -r.z
        r.z0 = -r.z0
    r.x0 = wp.dot(d, r.x)
    r.y0 = wp.dot(d, r.y)
    r.x1 = r.x0 + 2.0 * lu
    r.y1 = r.y0 + 2.0 * lv
    # The unit normals of the four great-circle edges between the corners (x0|x1, y0|y1, z0) as seen from o:
    # the normalized cross products of successive corners, which reduce to these (Ureña et al. 2013, eq. 5).
    z0 = r.z0
    n0 = wp.vec3(0.0, z0, -r.y0) / wp.sqrt(z0 * z0 + r.y0 * r.y0)
    n1 = wp.vec3(-z0, 0.0, r.x1) / wp.sqrt(z0 * z0 + r.x1 * r.x1)
    n2 = wp.vec3(0.0, -z0, r.y1) / wp.sqrt(z0 * z0 + r.y1 * r.y1)
    n3 = wp.vec3(z0, 0.0, -r.x0) / wp.sqrt(z0 * z0 + r.x0 * r.x0)
    g0 = inner_angle(n0, n1)
    g1 = inner_angle(n1, n2)
    g2 = inner_angle(n2, n3)
    g3 = inner_angle(n3, n0)
    r.b0 = n0[2]
    r.b1 = n2[2]
    r.k = TWO_PI - g2 - g3
    solid_angle = g0 + g1 - r.k
    if solid_angle >= MIN_RECT_SOLID_ANGLE and wp.isfinite(solid_angle):
        r.solid_angle = solid_angle
    return r


@wp.func
def sample_spherical_rect(r: SphericalRect, u1: float, u2: float) -> wp.vec3:
    """The point of the rectangle in the direction drawn uniformly from its solid angle by (u1, u2) (Ureña et
    al. 2013, section 3): u1 picks the x of the point by the solid angle left of it, u2 its y along the
    great circle through x."""
    au = u1 * r.solid_angle + r.k
    sin_au = wp.sin(au)
    fu = (wp.cos(au) * r.b0 - r.b1) / wp.where(wp.abs(sin_au) > 1.0e-12, sin_au, 1.0e-12)
    cu = wp.clamp(wp.where(fu > 0.0, 1.0, -1.0) / wp.sqrt(fu * fu + r.b0 * r.b0), -1.0, 1.0)
    xu = wp.clamp(-(cu * r.z0) / wp.max(wp.sqrt(1.0 - cu * cu), 1.0e-12), r.x0, r.x1)
    dist = wp.sqrt(xu * xu + r.z0 * r.z0)
    h0 = r.y0 / wp.sqrt(dist * dist + r.y0 * r.y0)
    h1 = r.y1 / wp.sqrt(dist * dist + r.y1 * r.y1)
    hv = h0 + u2 * (h1 - h0)
    yv = r.y1
    if hv * hv < 1.0 - 1.0e-6:
        yv = wp.clamp(hv * dist / wp.sqrt(1.0 - hv * hv), r.y0, r.y1)
    return r.o + xu * r.x + yv * r.y + r.z0 * r.z


@wp.func
def intersect_light(light: AnalyticLight, o: wp.vec3, d: wp.vec3, t_max: float) -> float:
    """Where a ray meets a light with extent (never the sun: see ``sun_pickup``), else -1."""
    if light.kind == POINT or light.kind == SPOT:
        if light.radius <= 0.0:
            return -1.0
        if light.soft_falloff != 0:
            return intersect_facing_disk(light, o, d, t_max)
        return intersect_sphere(light, o, d, t_max)
    if light.kind == AREA_RECT or light.kind == AREA_ELLIPSE:
        return intersect_area(light, o, d, t_max)
    return -1.0


@wp.func
def pdf_light(light: AnalyticLight, o: wp.vec3, d: wp.vec3, t: float, pmf: float) -> float:
    """Solid-angle density with which next-event estimation from ``o`` would pick the point the ray (o, d)
    meets at t, times ``pmf``, the probability that it picks the light: the MIS twin of ``sample_light``."""
    q = o + t * d
    pdf = float(0.0)
    if light.kind == POINT or light.kind == SPOT:
        if light.soft_falloff != 0:
            pdf = disk_pdf(light, o, q)
        else:
            omc = sphere_one_minus_cos(light, o)
            if omc > 0.0:
                pdf = pdf_uniform_cone(omc)
    elif light.kind == AREA_RECT or light.kind == AREA_ELLIPSE:
        pdf = area_pdf(light, o, q)
        if light.kind == AREA_RECT and pdf > 0.0:
            solid_angle = spherical_rect(light, o).solid_angle
            if solid_angle > 0.0:
                pdf = 1.0 / solid_angle
    return pdf * pmf


@wp.func
def emitted(light: AnalyticLight, o: wp.vec3, q: wp.vec3) -> wp.vec3:
    """Radiance the light sends from its point q towards o (spot mask included)."""
    return light.radiance * spot_mask(light, o - q)


@wp.func
def sample_light(light: AnalyticLight, p: wp.vec3, u1: float, u2: float) -> LightSample:
    """Next-event estimation towards ``light`` from p: a direction, distance, radiance and solid-angle pdf."""
    s = LightSample()
    s.valid = 0
    s.pdf = 0.0
    if light.kind == SUN:
        towards_sun = -light.direction
        if light.one_minus_cos_half > 0.0:
            s.direction = sample_uniform_cone(towards_sun, light.one_minus_cos_half, u1, u2)
            s.pdf = pdf_uniform_cone(light.one_minus_cos_half)
        else:
            s.direction = towards_sun
        s.distance = 1.0e30
        s.radiance = light.radiance
        s.valid = 1
        return s
    q = wp.vec3(0.0)
    n = wp.vec3(0.0)
    if light.kind == POINT or light.kind == SPOT:
        if light.radius <= 0.0:
            q = light.position
            to_l = q - p
            dist2 = wp.dot(to_l, to_l)
            if dist2 <= 0.0:
                return s
            s.direction = to_l / wp.sqrt(dist2)
            s.distance = wp.sqrt(dist2)
            s.position = q
            s.error = SQRT_3 * GAMMA_7 * max_abs(q)
            s.normal = -s.direction
            s.radiance = light.radiance * (spot_mask(light, p - q) / dist2)
            s.valid = 1
            return s
        if light.soft_falloff != 0:
            n = wp.normalize(p - light.position)
            disk = sample_concentric_disk(u1, u2)
            q = light.position + basis_to_world(n, wp.vec3(disk[0], disk[1], 0.0)) * light.radius
            s.pdf = disk_pdf(light, p, q)
        else:
            omc = sphere_one_minus_cos(light, p)
            if omc <= 0.0:
                return s  # inside the sphere: BSDF rays find it with full weight
            axis = wp.normalize(light.position - p)
            d = sample_uniform_cone(axis, omc, u1, u2)
            t = intersect_sphere(light, p, d, 1.0e30)
            if t <= 0.0:
                # At the very rim rounding can miss: take the tangent point's distance.
                to_c = light.position - p
                t = wp.sqrt(wp.max(0.0, wp.dot(to_c, to_c) - light.radius * light.radius))
            q = p + t * d
            n = wp.normalize(q - light.position)
            s.pdf = pdf_uniform_cone(omc)
    else:
        # Area: is p on the emitting side?
        if wp.dot(p - light.position, light.direction) <= 0.0:
            return s
        rect_solid_angle = float(0.0)
        if light.kind == AREA_RECT:
            rect = spherical_rect(light, p)
            rect_solid_angle = rect.solid_angle
            if rect_solid_angle > 0.0:
                q = sample_spherical_rect(rect, u1, u2)
            else:
                q = light.position + (2.0 * u1 - 1.0) * light.axis_u + (2.0 * u2 - 1.0) * light.axis_v
        else:
            r = wp.sqrt(u1)
            phi = TWO_PI * u2
            q = light.position + (r * wp.cos(phi)) * light.axis_u + (r * wp.sin(phi)) * light.axis_v
        n = light.direction
        s.pdf = area_pdf(light, p, q)
        if rect_solid_angle > 0.0 and s.pdf > 0.0:
            s.pdf = 1.0 / rect_solid_angle
    to_l = q - p
    dist = wp.length(to_l)
    if dist <= 0.0 or s.pdf <= 0.0:
        return s
    s.direction = to_l / dist
    s.distance = dist
    s.position = q
    s.error = SQRT_3 * GAMMA_7 * (max_abs(q) + light.radius + max_abs(light.axis_u) + max_abs(light.axis_v))
    s.normal = wp.where(wp.dot(n, s.direction) < 0.0, n, -n)
    s.radiance = emitted(light, p, q)
    s.valid = 1
    return s


@wp.func
def sun_pickup(light: AnalyticLight, d: wp.vec3) -> float:
    """Whether a ray leaving the scene in direction d looks into the sun's disk (1) or not (0)."""
    if light.kind != SUN or light.one_minus_cos_half <= 0.0:
        return 0.0
    return wp.where(wp.dot(d, -light.direction) >= light.cos_half, 1.0, 0.0)
