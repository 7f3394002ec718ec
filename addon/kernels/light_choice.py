"""Which light next-event estimation samples at a shading point.

Every emitter (emissive triangles and light objects) is an entry of one distribution by power
(lights.build_light_selection). With many entries, power alone ignores where the shading point is: a light
across the room counts as much as the one overhead. Resampled importance sampling (Talbot, Cline and Egbert,
"Importance Resampling for Global Illumination", EGSR 2005) fixes that at little cost: RIS_CANDIDATES entries
are drawn by power, stratified over the distribution with one shared offset, each is weighted by a rough
unshadowed irradiance factor G at the point (distance, cosine; no ray), and one is kept with probability
G_j / sum G. Its estimate is multiplied by ``mean(G) / G_kept``, which replaces 1 / pmf's share of the
target: for any G > 0 wherever a light can contribute, the estimate stays unbiased, and the closer G is to the
true contribution, the lower its variance. (For stratified candidates the expectation over the choice leaves
(1/M) sum_j f(x_j) / p(x_j), a stratified estimate, hence unbiased.)

MIS weights keep using the power pmf on both sides (NEE and BSDF hits), so they still sum to one.
G gives a light below the shading point's horizon HORIZON_WEIGHT of its weight rather than none, so that an
area light whose centre is below the horizon but part above keeps its support.

With many emitters and no sun, a light tree (light_tree.py) replaces both: it picks by importance at the point
in one walk down the tree, and its pmf, unlike resampling's, has a closed form that MIS uses on both sides.
"""

from __future__ import annotations

import warp as wp

from .analytic_lights import AnalyticLight
from .light_tree import LightTree, sample_light_tree
from .sampling import sample_discrete_cdf

RIS_CANDIDATES = 4
"""Measured on blend_scenes/bench/many_lights (225 lights, 128 spp, this 2-core CPU): 4 candidates lower relMSE
1.34x for 1-18 % more time per sample; 8 and 32 lower it no further with Sobol samples and cost more."""
HORIZON_WEIGHT = wp.constant(0.05)


@wp.struct
class LightSet:
    """Every emitter, and the distribution next-event estimation picks one from (lights.LightSelection)."""

    cdf: wp.array(dtype=float)
    count: int
    """Entries of ``cdf``: the emissive triangles, then the analytic lights."""
    triangles: wp.array(dtype=wp.int32)
    num_triangles: int
    triangle_pmf: wp.array(dtype=float)
    """Per triangle of the scene: the probability that next-event estimation picks it (0: not a light)."""
    areas: wp.array(dtype=float)
    lights: wp.array(dtype=AnalyticLight)
    num_lights: int
    bvh: wp.uint64
    """Over the lights with extent that rays can meet (camera-visible or MIS-hittable)."""
    bvh_lights: wp.array(dtype=wp.int32)
    suns: wp.array(dtype=wp.int32)
    """Suns with an angle, which rays leaving the scene can look into."""
    num_suns: int
    entry_geometry: wp.array(dtype=wp.vec4)
    entry_scale: wp.array(dtype=float)
    """Per entry, for resampling: (centre, floor²) and irradiance per unit power (upload.resampling_geometry)."""
    tree: LightTree
    """Over the entries, where the scene samples lights by tree (features.tree_lights; else a placeholder)."""
    triangle_entry: wp.array(dtype=wp.int32)
    """Per triangle of the scene: its entry of the distribution (-1: not a light); only with the tree."""



@wp.struct
class LightChoice:
    entry: int
    """Index into the distribution (``LightSet.cdf``)."""
    pmf: float
    """Probability of the entry: the estimate divides by it, and MIS weighs with it (the power pmf unless
    the tree picked it)."""
    weight: float
    """Factor on the entry's estimate: 1 without resampling."""


@wp.func
def irradiance_factor(lights: LightSet, entry: int, p: wp.vec3, ns: wp.vec3) -> float:
    """G: irradiance at p from entry ``entry`` per unit of its power, roughly (centre point, no visibility,
    no emitter-side cosine), the way its power was counted (lights.triangle_powers, upload.analytic_powers)."""
    g = lights.entry_geometry[entry]
    scale = lights.entry_scale[entry]
    centre = wp.vec3(g[0], g[1], g[2])
    if scale < 0.0:  # a sun: centre is the direction towards it
        return -scale * (wp.max(wp.dot(ns, centre), 0.0) + HORIZON_WEIGHT)
    to = centre - p
    d2 = wp.dot(to, to)
    cos_s = float(1.0)
    if d2 > 0.0:
        cos_s = wp.dot(ns, to) / wp.sqrt(d2)
    return scale * (wp.max(cos_s, 0.0) + HORIZON_WEIGHT) / wp.max(d2, wp.max(g[3], 1.0e-12))


@wp.func
def entry_power_pmf(lights: LightSet, entry: int) -> float:
    """Probability of ``entry`` in the distribution by power."""
    if entry < lights.num_triangles:
        return lights.triangle_pmf[lights.triangles[entry]]
    return lights.lights[entry - lights.num_triangles].pmf


@wp.func
def choose_light(lights: LightSet, p: wp.vec3, ns: wp.vec3, u_select: float, u_keep: float,
                 resample: bool, tree: bool) -> LightChoice:
    """The entry to sample from p (see the module's docstring), -1 if none can light it; ``resample`` and
    ``tree`` are compile-time constants."""
    c = LightChoice()
    c.weight = 1.0
    if tree:
        pick = sample_light_tree(lights.tree, p, ns, u_select)
        c.entry = pick.entry
        c.pmf = pick.pmf
        return c
    if not resample:
        c.entry = sample_discrete_cdf(lights.cdf, lights.count, u_select)
        c.pmf = entry_power_pmf(lights, c.entry)
        return c
    total = float(0.0)
    kept = int(-1)
    kept_g = float(0.0)
    u = u_keep
    for j in range(RIS_CANDIDATES):
        entry = sample_discrete_cdf(lights.cdf, lights.count, (float(j) + u_select) / float(RIS_CANDIDATES))
        g = irradiance_factor(lights, entry, p, ns)
        total += g
        # Streaming choice with one uniform, rescaled after each test so it stays uniform.
        share = g / total
        if u < share:
            kept = entry
            kept_g = g
            u = u / share
        else:
            u = (u - share) / (1.0 - share)
    c.entry = kept
    if kept < 0:
        c.pmf = 0.0
        return c
    c.pmf = entry_power_pmf(lights, kept)
    c.weight = (total / float(RIS_CANDIDATES)) / kept_g
    return c
