"""Emissive triangles as lights: a uniform point on a triangle already picked (next-event estimation), and the
solid-angle density of that point seen from a shading point, which MIS uses when a BSDF ray hits the
triangle. ``sample_triangle_light`` and ``pdf_emissive_triangle`` are twins: the pdf is the density with which
next-event estimation would have produced that point."""

from __future__ import annotations

import warp as wp

from ..geometry.offset import barycentric_point
from ..sampling.samplers import sample_triangle_uniform


@wp.struct
class TriangleLightSample:
    position: wp.vec3
    error: float
    """Bound on how far ``position`` may be off its surface (for the shadow ray's end point offset)."""
    normal: wp.vec3
    """Unit geometric normal of the triangle (by winding; emission is two-sided)."""
    pdf_area: float
    """Probability density of ``position`` per unit area: pmf(triangle) / area(triangle)."""
    b0: float
    """The barycentrics of ``position`` (weights of the triangle's vertices 0 and 1), for a textured emitter."""
    b1: float


@wp.func
def sample_triangle_light(tri: int, pmf: wp.array(dtype=float), areas: wp.array(dtype=float),
                          indices: wp.array(dtype=wp.int32), points: wp.array(dtype=wp.vec3), u1: float,
                          u2: float) -> TriangleLightSample:
    """A uniform point on emissive triangle ``tri`` (already chosen with probability pmf[tri])."""
    p0 = points[indices[3 * tri + 0]]
    p1 = points[indices[3 * tri + 1]]
    p2 = points[indices[3 * tri + 2]]
    b = sample_triangle_uniform(u1, u2)
    s = TriangleLightSample()
    position, error = barycentric_point(p0, p1, p2, b[0], b[1])
    s.position = position
    s.error = error
    s.normal = wp.normalize(wp.cross(p1 - p0, p2 - p0))
    # The area comes from the host's float64 computation, the same number pdf_emissive_triangle uses.
    s.pdf_area = pmf[tri] / areas[tri]
    s.b0 = b[0]
    s.b1 = b[1]
    return s


@wp.func
def pdf_emissive_triangle(pmf_triangle: float, area: float, distance: float, cos_light: float) -> float:
    """Solid-angle density, seen from a shading point, with which NEE picks a point on a triangle:
    pmf / area converted by the Jacobian distance² / |cos θ_light|."""
    c = wp.abs(cos_light)
    if c <= 0.0 or area <= 0.0:
        return 0.0
    return pmf_triangle / area * distance * distance / c
