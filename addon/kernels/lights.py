"""Choosing a light, and emissive triangles as lights.

Next-event estimation picks one light per shading point from a single distribution over every emitter of
the scene, emissive triangles and Blender's light objects alike, by power (``build_light_selection``, on the
host). Then, for a triangle, a uniform point on it: ``sample_triangle_light`` and ``pdf_emissive_triangle``
are twins: the pdf that MIS uses when a BSDF-sampled ray hits an emitter is the density with which next-event
estimation would have produced that point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .offset import barycentric_point
from .sampling import sample_triangle_uniform

# What "power" means for choosing among coloured lights: the mean of R, G and B. Luminance weights (Rec. 709)
# would pick a blue light 10x less often than a green one of the same power and leave the blue channel the
# noisiest; relMSE averages the channels, and on blend_scenes/bench/many_lights (225 coloured lights) the mean
# gave 1.2x lower relMSE than luminance with the light tree (128 spp, 8 bounces, this CPU).
SELECTION_WEIGHTS = np.full(3, 1.0 / 3.0)


@dataclass
class LightSelection:
    """The distribution next-event estimation draws a light from: entries [0, T_e) are the emissive
    triangles ``triangles``, entries [T_e, T_e + K) the analytic lights in order."""

    triangles: np.ndarray
    """(T_e,) int32 indices of the emissive triangles."""
    cdf: np.ndarray
    """(T_e + K,) float32 inclusive cumulative probabilities, ending at exactly 1 (a placeholder [1] if empty)."""
    triangle_pmf: np.ndarray
    """(T,) float32 probability of picking each triangle of the scene (0 for non-emitters)."""
    analytic_pmf: np.ndarray
    """(K,) float32 probability of picking each analytic light."""
    total_power: float

    split_analytic: bool = False
    """Every light object is sampled at every vertex; ``cdf`` covers only the emissive triangles."""

    @property
    def count(self) -> int:
        """Entries of ``cdf`` (0: nothing to pick from)."""
        if self.total_power <= 0:
            return 0
        return len(self.triangles) + (0 if self.split_analytic else len(self.analytic_pmf))


def triangle_powers(emission: np.ndarray, areas: np.ndarray) -> np.ndarray:
    """Power of a two-sided Lambertian emitter: 2 π A L (L: the mean of its channels, SELECTION_WEIGHTS)."""
    return 2 * np.pi * areas.astype(np.float64) * np.maximum(emission.astype(np.float64) @ SELECTION_WEIGHTS, 0.0)


def build_light_selection(emission: np.ndarray, areas: np.ndarray,
                          analytic_power: np.ndarray | None = None, split_analytic: bool = False) -> LightSelection:
    """``emission`` and ``areas`` per triangle; ``analytic_power`` per light object (0: never picked).

    With ``split_analytic`` every light object of power > 0 is sampled at every vertex (its "pmf" is 1, the
    factor its MIS pdf carries) and the distribution covers the emissive triangles alone."""
    tri_power = triangle_powers(emission, areas)
    emitters = np.flatnonzero(tri_power > 0).astype(np.int32)
    analytic = np.zeros(0) if analytic_power is None else np.maximum(np.asarray(analytic_power, np.float64), 0)
    split_pmf = (analytic > 0).astype(np.float32)
    power = tri_power[emitters] if split_analytic else np.concatenate([tri_power[emitters], analytic])
    total = power.sum()
    tri_pmf = np.zeros(len(areas), np.float32)
    if total <= 0:
        return LightSelection(emitters, np.ones(1, np.float32), tri_pmf,
                              split_pmf if split_analytic else np.zeros(len(analytic), np.float32), 0.0,
                              split_analytic)
    cdf = np.cumsum(power) / total
    cdf[-1] = 1.0
    tri_pmf[emitters] = (tri_power[emitters] / total).astype(np.float32)
    analytic_pmf = split_pmf if split_analytic else (analytic / total).astype(np.float32)
    return LightSelection(emitters, cdf.astype(np.float32), tri_pmf, analytic_pmf, float(total), split_analytic)


@wp.struct
class TriangleLightSample:
    position: wp.vec3
    error: float
    """Bound on how far ``position`` may be off its surface (for the shadow ray's end point offset)."""
    normal: wp.vec3
    """Unit geometric normal of the triangle (by winding; emission is two-sided)."""
    pdf_area: float
    """Probability density of ``position`` per unit area: pmf(triangle) / area(triangle)."""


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
    return s


@wp.func
def pdf_emissive_triangle(pmf_triangle: float, area: float, distance: float, cos_light: float) -> float:
    """Solid-angle density, seen from a shading point, with which NEE picks a point on a triangle:
    pmf / area converted by the Jacobian distance² / |cos θ_light|."""
    c = wp.abs(cos_light)
    if c <= 0.0 or area <= 0.0:
        return 0.0
    return pmf_triangle / area * distance * distance / c
