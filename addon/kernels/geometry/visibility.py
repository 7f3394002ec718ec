"""Object visibility, as Cycles honours Blender's Object > Visibility settings on meshes and point clouds: a ray
passes through the surfaces of objects that its kind does not see (Ray Visibility: Camera for camera rays,
Diffuse for the rays of diffuse bounces, Shadow for shadow rays), and a camera ray that meets a holdout
object makes its sample transparent and black (integrator/path.py).

A scene that sets none of them compiles none of this (``Features.visibility``). Where one is set, a ray that
meets an unseen surface is traced on from just beyond it (offset as every continuation is: offset.py), at most
MAX_PASSED_SURFACES times; a shadow ray pays for it only when something blocks it at all.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..runtime import device_array
from ..scene import ALL_VISIBLE, OBJECT_VISIBILITY, Scene
from .device_geometry import POINT_HIT, Geometry, InstanceSet, SurfaceHit
from .hits import hit_position
from .offset import offset_ray_origin
from .traversal import closest_hit, occluded

SEEN_BY_CAMERA = wp.constant(OBJECT_VISIBILITY["CAMERA"])
SEEN_BY_DIFFUSE = wp.constant(OBJECT_VISIBILITY["DIFFUSE"])
SEEN_BY_SHADOW = wp.constant(OBJECT_VISIBILITY["SHADOW"])
HOLDOUT = wp.constant(OBJECT_VISIBILITY["HOLDOUT"])
MAX_PASSED_SURFACES = wp.constant(16)
"""Unseen surfaces one ray passes through before it counts as having met nothing (a bound on the work, as
Cycles bounds transparent bounces)."""


@wp.func
def hit_visibility(geo: Geometry, h: SurfaceHit) -> int:
    """The OBJECT_VISIBILITY flags of the object a hit is on."""
    if h.instance == POINT_HIT:
        return geo.point_visibility[h.face]
    if h.instance < 0:
        return geo.triangle_visibility[h.face]
    return geo.instance_visibility[h.instance]


@wp.func
def visible_hit(geo: Geometry, inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float, seen_by: int,
                instanced: bool, wide: bool, points: bool) -> SurfaceHit:
    """The nearest surface along the ray (unit d) within t_max of an object that rays of kind ``seen_by`` (a
    visibility bit) meet; its t is from ``o``."""
    h = closest_hit(geo, inst, o, d, t_max, instanced, wide, points)
    travelled = float(0.0)
    for _ in range(MAX_PASSED_SURFACES):
        if not h.found:
            break
        if (hit_visibility(geo, h) & seen_by) != 0:
            break
        # On from just beyond the unseen surface, on the side the ray leaves it through.
        p, p_error = hit_position(geo, inst, h)
        start = offset_ray_origin(p, p_error, wp.where(wp.dot(h.normal, d) > 0.0, h.normal, -h.normal))
        travelled = wp.dot(start - o, d)
        h = closest_hit(geo, inst, start, d, t_max - travelled, instanced, wide, points)
    if h.found:
        if (hit_visibility(geo, h) & seen_by) == 0:
            h.found = False  # more unseen surfaces than the bound: nothing met
            h.t = t_max
    h.t = wp.min(h.t + travelled, t_max)
    return h


@wp.func
def shadowed(geo: Geometry, inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float, instanced: bool,
             wide: bool, points: bool, visibility: bool) -> bool:
    """Whether a surface that casts shadows lies on the shadow ray before t_max (in units of |d|);
    ``visibility`` (compile-time): objects may be unseen by shadow rays."""
    if not occluded(geo, inst, o, d, t_max, instanced, wide, points):
        return False
    if not visibility:
        return True
    length = wp.length(d)
    return visible_hit(geo, inst, o, d / length, t_max * length, SEEN_BY_SHADOW, instanced, wide, points).found


def uses_visibility(scene: Scene) -> tuple[bool, bool]:
    """(whether some object is unseen by some kind of ray, whether some object is a holdout)."""
    flags = scene.object_visibility
    if flags is None or len(flags) == 0:
        return False, False
    flags = np.asarray(flags)
    holdout = OBJECT_VISIBILITY["HOLDOUT"]
    return bool(np.any((flags & ALL_VISIBLE) != ALL_VISIBLE)), bool(np.any(flags & holdout))


def upload_visibility(geo: Geometry, scene: Scene, device: str, used: bool) -> None:
    """Each world-mesh triangle's, instance's and point's object flags onto ``geo`` (placeholders unless
    ``used``)."""
    flags = np.asarray(scene.object_visibility if scene.object_visibility is not None else [], np.int32)
    parts = (scene.triangle_object, scene.instances.instance_object, scene.points.object)
    arrays = [flags[np.asarray(part, np.int64)] if used and len(part) else np.full(1, ALL_VISIBLE, np.int32)
              for part in parts]
    geo.triangle_visibility, geo.instance_visibility, geo.point_visibility = (
        device_array(a.astype(np.int32), wp.int32, device) for a in arrays)
