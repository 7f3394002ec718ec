"""Samplers and their pdfs, written as named twins (``sample_x`` / ``pdf_x``) side by side: maps of uniform
numbers in [0, 1)² to directions and points (Mitsuba calls them warps).

The integrator's MIS weights call the very same ``pdf_x`` functions, and the χ² tests in
tests/test_sampling_chi2.py draw from ``sample_x`` and integrate ``pdf_x``, so that sampling and pdf can never
drift apart.
"""

from __future__ import annotations

import warp as wp

PI = wp.constant(3.141592653589793)
INV_PI = wp.constant(0.31830988618379067)
TWO_PI = wp.constant(6.283185307179586)
INV_TWO_PI = wp.constant(0.15915494309189535)


@wp.func
def sample_cosine_hemisphere(u1: float, u2: float) -> wp.vec3:
    """Cosine-weighted direction about +Z by Malley's method: a uniform point on the unit disk lifted to the
    hemisphere (Pharr, Jakob, Humphreys, PBRT 4th ed., 13.6.3). Polar disk mapping, radius sqrt(u1)."""
    r = wp.sqrt(u1)
    phi = TWO_PI * u2
    x = r * wp.cos(phi)
    y = r * wp.sin(phi)
    return wp.vec3(x, y, wp.sqrt(wp.max(0.0, 1.0 - u1)))


@wp.func
def pdf_cosine_hemisphere(cos_theta: float) -> float:
    """Solid-angle density of :func:`sample_cosine_hemisphere`: max(cos θ, 0) / π."""
    return wp.max(cos_theta, 0.0) * INV_PI


@wp.func
def basis_to_world(n: wp.vec3, local: wp.vec3) -> wp.vec3:
    """Rotate ``local`` (about +Z) into the frame of the unit vector ``n``.

    Branchless orthonormal basis of Duff, Burgess, Christensen, Hery, Kensler, Liani, Villemin,
    "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017."""
    sign = wp.where(n[2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    t = wp.vec3(1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0])
    s = wp.vec3(b, sign + n[1] * n[1] * a, -n[1])
    return local[0] * t + local[1] * s + local[2] * n


@wp.func
def sample_concentric_disk(u1: float, u2: float) -> wp.vec2:
    """Shirley and Chiu's low-distortion map of the square to the unit disk (PBRT 4th ed. A.5.1)."""
    a = 2.0 * u1 - 1.0
    b = 2.0 * u2 - 1.0
    if a == 0.0 and b == 0.0:
        return wp.vec2(0.0, 0.0)
    r = float(0.0)
    theta = float(0.0)
    if wp.abs(a) > wp.abs(b):
        r = a
        theta = 0.7853981633974483 * (b / a)
    else:
        r = b
        theta = 1.5707963267948966 - 0.7853981633974483 * (a / b)
    return wp.vec2(r * wp.cos(theta), r * wp.sin(theta))


@wp.func
def pdf_concentric_disk() -> float:
    """Area density of :func:`sample_concentric_disk` on the unit disk: 1 / π."""
    return INV_PI


@wp.func
def sample_triangle_uniform(u1: float, u2: float) -> wp.vec2:
    """Uniform barycentrics (b0, b1) on a triangle; the point is b0 p0 + b1 p1 + (1 - b0 - b1) p2.
    (Shirley and Chiu's square-to-triangle warp; PBRT 4th ed. 6.5.4 names the density.)"""
    su = wp.sqrt(u1)
    return wp.vec2(1.0 - su, u2 * su)


@wp.func
def pdf_triangle_uniform(area: float) -> float:
    """Area density of :func:`sample_triangle_uniform`: 1 / area."""
    return 1.0 / area


@wp.func
def sample_discrete_cdf(cdf: wp.array(dtype=float), count: int, u: float) -> int:
    """Index i with probability cdf[i] - cdf[i-1], by binary search for the first cdf[i] > u.
    ``cdf`` is inclusive and ends at exactly 1; zero-probability entries are never returned."""
    return sample_cdf_range(cdf, 0, count, u)


@wp.func
def sample_cdf_range(cdf: wp.array(dtype=float), start: int, count: int, u: float) -> int:
    """:func:`sample_discrete_cdf` of the ``count`` entries from ``start`` (one row of a table of CDFs),
    numbered from 0."""
    lo = int(0)
    hi = count - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if cdf[start + mid] > u:
            hi = mid
        else:
            lo = mid + 1
    return lo


@wp.func
def remap_in_cdf_cell(cdf: wp.array(dtype=float), start: int, i: int, u: float) -> float:
    """The position of ``u`` within the CDF step of entry i (a fresh uniform number in [0, 1)), so that one
    number picks a cell and a point inside it."""
    lo = float(0.0)
    if i > 0:
        lo = cdf[start + i - 1]
    width = cdf[start + i] - lo
    if width <= 0.0:
        return 0.5
    return wp.clamp((u - lo) / width, 0.0, 0.99999994)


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
    """Solid-angle density of :func:`sample_uniform_cone`: 1 / (2π (1 - cos θmax))."""
    return INV_TWO_PI / one_minus_cos_max
