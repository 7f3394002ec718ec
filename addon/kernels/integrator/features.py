"""What a scene needs of the integrator. Each combination compiles its own kernel (branches on these flags are
resolved by ``wp.static`` at compile time), so a scene pays for no feature it lacks: a pinhole camera carries
no lens code, a flat-shaded scene no normal interpolation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.visibility import uses_visibility
from ..lights.choice import splits_lights, uses_light_tree
from ..lights.light_objects import hittable_with_extent, meetable_suns
from ..options import DEFAULT_OPTIONS, RenderOptions
from ..sampling.patterns import PATTERNS
from ..scene import Scene


@dataclass(frozen=True)
class Features:
    ortho: bool = False
    dof: bool = False
    transparent: bool = False
    smooth_normals: bool = False
    light_objects: bool = False
    """Blender light objects to sample."""
    hittable_lights: bool = False
    """Lights with extent that camera or BSDF rays can meet."""
    suns: bool = False
    """Suns with an angle, which rays leaving the scene can look into."""
    instances: bool = False
    """Instanced meshes: a top-level BVH over them."""
    tree_lights: bool = False
    """Many emitters: next-event estimation picks one by a light tree (lights/tree.py) instead of by power
    alone."""
    random_pattern: bool = False
    """Independent random numbers instead of the Owen-scrambled Sobol sequence (the "Random" pattern)."""
    split_lights: bool = False
    """Few light objects: next-event estimation samples every one of them at each vertex (see
    lights.choice.splits_lights) instead of picking one."""
    textures: bool = False
    """Materials that read images or colour attributes per hit (integrator/textures.py)."""
    points: bool = False
    """Point clouds: spheres in the closest-hit and shadow queries (geometry/points.py)."""
    environment: bool = False
    """An environment image around the scene (lights/environment.py)."""
    environment_nee: bool = False
    """Next-event estimation samples the environment by its luminance (options.LightOptions
    .sample_environment), besides cosine sampling."""
    visibility: bool = False
    """Some object is unseen by some kind of ray (Blender's Ray Visibility: geometry/visibility.py)."""
    holdout: bool = False
    """Some object is a holdout: camera rays that meet it leave the sample transparent and black."""
    data_passes: bool = False
    """The render asked for data passes (Depth, Normal, Position, Emission, the denoiser's albedo and normal:
    film/data_passes.py): the camera ray's first hit is recorded. What the render wants, not the scene."""
    wide_bvh: bool = False
    """Meshes are traced through wide trees (geometry/bvh.py WideBvh) instead of binary ones: a choice per kind
    of device (options.BvhOptions.wide), not the scene's."""


def features_of(scene: Scene, pattern: str = "SOBOL_BURLEY", device: str = "cpu",
                options: RenderOptions = DEFAULT_OPTIONS, data_passes: bool = False) -> Features:
    """What ``scene`` needs of the integrator, sampled with ``pattern``, on ``device``, with ``options``, and
    with the first hits' ``data_passes`` where the render asks for them."""
    if pattern not in PATTERNS:
        raise ValueError(f"sampling pattern {pattern!r}: expected one of {PATTERNS}")
    cam = scene.camera
    ortho = cam.projection == "ORTHO"
    visibility, holdout = uses_visibility(scene)
    return Features(
        ortho=ortho,
        dof=(not ortho) and cam.aperture_radius > 0.0,
        transparent=bool(scene.film.transparent),
        smooth_normals=scene.vertex_normals is not None or scene.instances.vertex_normals is not None,
        light_objects=len(scene.lights) > 0,
        hittable_lights=bool(np.any(hittable_with_extent(scene))),
        suns=bool(np.any(meetable_suns(scene))),
        instances=len(scene.instances) > 0,
        split_lights=splits_lights(scene, options.lights),
        tree_lights=uses_light_tree(scene, options.lights),
        random_pattern=pattern == "RANDOM",
        textures=scene.textures.varying,
        points=len(scene.points) > 0,
        environment=scene.environment.present,
        environment_nee=scene.environment.present and options.lights.sample_environment,
        visibility=visibility,
        holdout=holdout,
        data_passes=data_passes,
        wide_bvh=options.bvh_for(device).wide,
    )
