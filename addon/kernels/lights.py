"""Emissive triangles as lights: choose one by power, then a uniform point on it.

``build_light_distribution`` runs once on the host (numpy); ``sample_emissive_triangle`` and
``pdf_emissive_triangle`` run in the integrator and are twins: the pdf that MIS uses when a BSDF-sampled ray
hits an emitter is the density with which next-event estimation would have produced that point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .offset import barycentric_point
from .sampling import sample_discrete_cdf, sample_triangle_uniform

# Rec. 709 luminance weights: what "power" means for choosing among coloured lights.
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


@dataclass
class LightDistribution:
    """Which triangles emit, and with what probability next-event estimation picks each."""

    triangles: np.ndarray
    """(L,) int32 indices of the emissive triangles."""
    cdf: np.ndarray
    """(L,) float32 inclusive cumulative probabilities, ending at exactly 1."""
    pmf: np.ndarray
    """(T,) float32 probability of picking each triangle of the scene (0 for non-emitters)."""
    total_power: float


def build_light_distribution(emission: np.ndarray, areas: np.ndarray) -> LightDistribution:
    """Power of a two-sided Lambertian emitter is 2 π A L; the factor 2π is common, so A · luminance(L)."""
    power = areas.astype(np.float64) * np.maximum(emission.astype(np.float64) @ LUMINANCE, 0.0)
    emitters = np.flatnonzero(power > 0).astype(np.int32)
    pmf = np.zeros(len(areas), np.float32)
    if len(emitters) == 0:
        return LightDistribution(emitters, np.ones(1, np.float32), pmf, 0.0)
    p = power[emitters]
    total = p.sum()
    cdf = np.cumsum(p) / total
    cdf[-1] = 1.0
    pmf[emitters] = (p / total).astype(np.float32)
    return LightDistribution(emitters, cdf.astype(np.float32), pmf, float(total * 2 * np.pi))


@wp.struct
class LightSample:
    triangle: int
    position: wp.vec3
    error: float
    """Bound on how far ``position`` may be off its surface (for the shadow ray's end point offset)."""
    normal: wp.vec3
    """Unit geometric normal of the chosen triangle (by winding; emission is two-sided)."""
    pdf_area: float
    """Probability density of ``position`` per unit area: pmf(triangle) / area(triangle)."""


@wp.func
def sample_emissive_triangle(
    light_triangles: wp.array(dtype=wp.int32),
    light_cdf: wp.array(dtype=float),
    num_lights: int,
    pmf: wp.array(dtype=float),
    areas: wp.array(dtype=float),
    indices: wp.array(dtype=wp.int32),
    points: wp.array(dtype=wp.vec3),
    u_select: float,
    u1: float,
    u2: float,
) -> LightSample:
    k = sample_discrete_cdf(light_cdf, num_lights, u_select)
    tri = light_triangles[k]
    p0 = points[indices[3 * tri + 0]]
    p1 = points[indices[3 * tri + 1]]
    p2 = points[indices[3 * tri + 2]]
    b = sample_triangle_uniform(u1, u2)
    s = LightSample()
    s.triangle = tri
    position, error = barycentric_point(p0, p1, p2, b[0], b[1])
    s.position = position
    s.error = error
    # The area comes from the host's float64 computation, the same number pdf_emissive_triangle uses.
    s.normal = wp.normalize(wp.cross(p1 - p0, p2 - p0))
    s.pdf_area = pmf[tri] / areas[tri]
    return s


@wp.func
def pdf_emissive_triangle(pmf_triangle: float, area: float, distance: float, cos_light: float) -> float:
    """Solid-angle density, seen from a shading point, with which NEE picks a point on a triangle:
    pmf / area converted by the Jacobian distance² / |cos θ_light|."""
    c = wp.abs(cos_light)
    if c <= 0.0 or area <= 0.0:
        return 0.0
    return pmf_triangle / area * distance * distance / c
