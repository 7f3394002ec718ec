"""Which light next-event estimation samples at a shading point.

Every emitter (emissive triangles and light objects) is an entry of one distribution by power
(lights.build_light_selection). With few entries, power alone picks (a handful of light objects are split
instead: every one is sampled, features.splits_lights). With many, power ignores where the shading point is,
a light across the room counting as much as the one overhead: a light tree (light_tree.py) picks by the likely
contribution at the point instead, in one walk down the tree, and its pmf has a closed form that MIS uses on
both sides (next-event estimation and BSDF rays that meet an emitter).

Resampled importance sampling (Talbot, Cline and Egbert 2005: candidates drawn by power, one kept by a rough
irradiance at the point) was the choice for many emitters before the tree; on blend_scenes/bench/many_lights
the tree's efficiency was 1.97x resampling's (CPU) and 1.87x (H200), and once suns stood beside its root no
scene was left to resampling, so it was removed.
"""

from __future__ import annotations

import warp as wp

from .analytic_lights import AnalyticLight
from .light_tree import LightTree, sample_light_tree
from .sampling import sample_discrete_cdf


@wp.struct
class LightSet:
    """Every emitter, and the distribution next-event estimation picks one from (lights.LightSelection)."""

    cdf: wp.array(dtype=float)
    count: int
    """Entries of ``cdf``: the emissive triangles, then the analytic lights."""
    triangles: wp.array(dtype=wp.int32)
    num_triangles: int
    triangle_pmf: wp.array(dtype=float)
    """Per triangle of the scene: the probability that next-event estimation picks it by power (0: not a
    light)."""
    areas: wp.array(dtype=float)
    lights: wp.array(dtype=AnalyticLight)
    num_lights: int
    bvh: wp.uint64
    """Over the lights with extent that rays can meet (camera-visible or MIS-hittable)."""
    bvh_lights: wp.array(dtype=wp.int32)
    suns: wp.array(dtype=wp.int32)
    """Suns with an angle, which rays leaving the scene can look into."""
    num_suns: int
    tree: LightTree
    """Over the entries, where the scene samples lights by tree (features.tree_lights; else a placeholder)."""
    triangle_entry: wp.array(dtype=wp.int32)
    """Per triangle of the scene: its entry of the distribution (-1: not a light); only with the tree."""


@wp.struct
class LightChoice:
    entry: int
    """Index into the distribution (``LightSet.cdf``), -1 when no emitter can light the point."""
    pmf: float
    """Probability of the entry: the estimate divides by it, and MIS weighs with it."""


@wp.func
def entry_power_pmf(lights: LightSet, entry: int) -> float:
    """Probability of ``entry`` in the distribution by power."""
    if entry < lights.num_triangles:
        return lights.triangle_pmf[lights.triangles[entry]]
    return lights.lights[entry - lights.num_triangles].pmf


@wp.func
def choose_light(lights: LightSet, p: wp.vec3, ns: wp.vec3, u_select: float, tree: bool) -> LightChoice:
    """The entry to sample from p (see the module's docstring); ``tree`` is a compile-time constant."""
    c = LightChoice()
    if tree:
        pick = sample_light_tree(lights.tree, p, ns, u_select)
        c.entry = pick.entry
        c.pmf = pick.pmf
        return c
    c.entry = sample_discrete_cdf(lights.cdf, lights.count, u_select)
    c.pmf = entry_power_pmf(lights, c.entry)
    return c
