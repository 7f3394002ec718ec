"""What a scene needs of the integrator. Each combination compiles its own kernel (branches on these flags are
resolved by ``wp.static`` at compile time), so a scene pays for no feature it lacks: a pinhole camera carries
no lens code, a flat-shaded scene no normal interpolation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bvh import uses_wide_bvh
from .scene import LIGHT_FLAGS, LIGHT_KINDS, Scene


@dataclass(frozen=True)
class Features:
    ortho: bool = False
    dof: bool = False
    transparent: bool = False
    smooth_normals: bool = False
    analytic_lights: bool = False
    """Blender light objects to sample."""
    hittable_lights: bool = False
    """Lights with extent that camera or BSDF rays can meet."""
    suns: bool = False
    """Suns with an angle, which rays leaving the scene can look into."""
    instances: bool = False
    """Instanced meshes: a top-level BVH over them."""
    tree_lights: bool = False
    """Many emitters: next-event estimation picks one by a light tree (light_tree.py) instead of by power
    alone."""
    random_pattern: bool = False
    """Independent random numbers instead of the Owen-scrambled Sobol sequence (the "Random" pattern)."""
    split_lights: bool = False
    """Few light objects: next-event estimation samples every one of them at each vertex (see
    ``splits_lights``) instead of picking one."""
    wide_bvh: bool = False
    """Meshes are traced through wide trees (bvh.WideBvh) instead of binary ones: a choice per kind of device
    (bvh.WIDE_BVH), not the scene's."""


SPLIT_MAX_LIGHTS = 8
"""Up to this many light objects, each shading point sends one shadow ray to every one of them ("light
splitting", Cycles' former "Sample All Direct Lights"). Picking one light by power wastes most samples when
the strongest light is occluded where it matters: in blend_scenes/bench/sun_room a sun through a window took
97.6 % of the picks and the room's bulb 2.4 %. With a handful of lights the extra shadow rays cost less than
the variance they remove (benchmarks/bench.py measures it)."""


def splits_lights(scene: Scene) -> bool:
    return 0 < len(scene.lights) <= SPLIT_MAX_LIGHTS


def light_entries(scene: Scene) -> int:
    """Entries of the light distribution, at most: emissive triangles, and the light objects unless they are
    split."""
    emissive = np.asarray(scene.material_emission, np.float64).reshape(-1, 3).max(axis=1, initial=0.0) > 0
    tris = int(np.count_nonzero(emissive[np.asarray(scene.triangle_material)])) if len(scene.triangles) else 0
    return tris + (0 if splits_lights(scene) else len(scene.lights))


TREE_MIN_ENTRIES = 5
"""From this many entries on, the light tree picks (below, the power distribution alone)."""


def tree_lights(scene: Scene) -> bool:
    """Enough entries for the tree (suns among them stand beside its root, light_tree.py)."""
    return light_entries(scene) >= TREE_MIN_ENTRIES


PATTERNS = ("SOBOL_BURLEY", "RANDOM")
"""Sampling patterns: Owen-scrambled Sobol (qmc.py; the default, as in Cycles) or independent random numbers."""


def features_of(scene: Scene, pattern: str = "SOBOL_BURLEY", device: str = "cpu") -> Features:
    """What ``scene`` needs of the integrator, sampled with ``pattern``, on ``device``."""
    if pattern not in PATTERNS:
        raise ValueError(f"sampling pattern {pattern!r}: expected one of {PATTERNS}")
    cam = scene.camera
    ortho = cam.projection == "ORTHO"
    return Features(
        ortho=ortho,
        dof=(not ortho) and cam.aperture_radius > 0.0,
        transparent=bool(scene.film.transparent),
        smooth_normals=scene.vertex_normals is not None or scene.instances.vertex_normals is not None,
        analytic_lights=len(scene.lights) > 0,
        hittable_lights=bool(np.any(hittable_with_extent(scene))),
        suns=bool(np.any(meetable_suns(scene))),
        instances=len(scene.instances) > 0,
        split_lights=splits_lights(scene),
        tree_lights=tree_lights(scene),
        random_pattern=pattern == "RANDOM",
        wide_bvh=uses_wide_bvh(device),
    )


def _meetable(scene: Scene) -> np.ndarray:
    return (scene.lights.flags & (LIGHT_FLAGS["VISIBLE_CAMERA"] | LIGHT_FLAGS["HITTABLE"])) != 0


def hittable_with_extent(scene: Scene) -> np.ndarray:
    """Lights with extent (point and spot of radius > 0, area) that camera or BSDF rays can meet."""
    L = scene.lights
    point_like = (L.kind == LIGHT_KINDS["POINT"]) | (L.kind == LIGHT_KINDS["SPOT"])
    area = (L.kind == LIGHT_KINDS["AREA_RECT"]) | (L.kind == LIGHT_KINDS["AREA_ELLIPSE"])
    return _meetable(scene) & ((point_like & (L.radius > 0)) | area)


def meetable_suns(scene: Scene) -> np.ndarray:
    L = scene.lights
    return _meetable(scene) & (L.kind == LIGHT_KINDS["SUN"]) & (L.one_minus_cos_half > 0)
