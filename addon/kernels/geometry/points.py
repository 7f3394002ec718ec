"""Point clouds as spheres, as Cycles draws them: intersected exactly (not as triangles), through Warp's BVH
over their bounds, in the same closest-hit and shadow queries as the meshes (traversal.py), only in kernels
compiled for a scene with points (Features.points).

The ray-sphere test is the numerically careful one of Haines, Günther and Akenine-Möller, "Precision
Improvements for Ray/Sphere Intersection", Ray Tracing Gems (2019), ch. 7: the discriminant from the distance
of the centre to the ray's line (no cancellation of b² - c for spheres small beside their distance), and the
near root from the far one by Vieta's formula (no cancellation of -b + √Δ). The hit point is projected back
onto the sphere (pbrt-v4, 6.8.5), so its error is the rounding of c + r n, bounded by γ₇ of its magnitude."""

from __future__ import annotations

import numpy as np
import warp as wp

from ..runtime import device_array
from ..scene import Scene
from .device_geometry import POINT_HIT, PointSet, SurfaceHit
from .offset import GAMMA_7, SQRT_3, max_abs


def upload_points(scene: Scene, device: str) -> tuple[PointSet, list]:
    """The scene's spheres on ``device`` with a BVH over their bounds (a placeholder with count 0 without
    points), and the Warp objects to keep alive."""
    pts = scene.points
    s = PointSet()
    s.count = len(pts)
    if len(pts) == 0:
        s.bvh = wp.uint64(0)
        s.spheres = wp.zeros(1, dtype=wp.vec4, device=device)
        s.material = wp.zeros(1, dtype=wp.int32, device=device)
        return s, []
    centres = np.asarray(pts.centres, np.float64)
    radius = np.asarray(pts.radius, np.float64)[:, None]
    # Bounds padded by a relative margin, so that float32 rounding never leaves a sphere's edge outside its box.
    pad = radius + 1e-6 * (np.abs(centres) + radius)
    lowers = wp.array((centres - pad).astype(np.float32), dtype=wp.vec3, device=device)
    uppers = wp.array((centres + pad).astype(np.float32), dtype=wp.vec3, device=device)
    bvh = wp.Bvh(lowers, uppers)
    s.bvh = bvh.id
    s.spheres = device_array(np.hstack([centres, radius]).astype(np.float32), wp.vec4, device)
    s.material = device_array(pts.material, wp.int32, device)
    return s, [bvh, lowers, uppers]


@wp.func
def intersect_sphere(o: wp.vec3, d: wp.vec3, sphere: wp.vec4, t_max: float) -> float:
    """The nearest t in (0, t_max) where o + t d (d unit) meets the sphere, or -1 (the module's docstring)."""
    c = wp.vec3(sphere[0], sphere[1], sphere[2])
    r = sphere[3]
    f = o - c
    b = wp.dot(f, d)
    off_axis = f - b * d
    disc = r * r - wp.dot(off_axis, off_axis)
    if disc < 0.0:
        return -1.0
    q = -b - wp.where(b >= 0.0, 1.0, -1.0) * wp.sqrt(disc)
    if q == 0.0:
        return -1.0
    t_far = q
    t_near = (wp.dot(f, f) - r * r) / q
    t0 = wp.min(t_near, t_far)
    t1 = wp.max(t_near, t_far)
    if t0 > 0.0 and t0 < t_max:
        return t0
    if t1 > 0.0 and t1 < t_max:
        return t1
    return -1.0


@wp.func
def points_query(pts: PointSet, o: wp.vec3, d: wp.vec3, t_max: float, any_hit: bool) -> SurfaceHit:
    """The nearest sphere along the ray within t_max (``any_hit``: the first one found)."""
    h = SurfaceHit()
    h.found = False
    h.t = t_max
    h.instance = POINT_HIT
    query = wp.bvh_query_ray(pts.bvh, o, d)
    item = int(0)
    while wp.bvh_query_next(query, item, h.t):
        t = intersect_sphere(o, d, pts.spheres[item], h.t)
        if t > 0.0:
            h.found = True
            h.t = t
            h.face = item
            if any_hit:
                return h
    if h.found:
        s = pts.spheres[h.face]
        h.normal = wp.normalize(o + h.t * d - wp.vec3(s[0], s[1], s[2]))
    return h


@wp.func
def point_hit_position(pts: PointSet, h: SurfaceHit):
    """The hit projected onto its sphere, and its error bound (offset.py's convention: one scalar)."""
    s = pts.spheres[h.face]
    c = wp.vec3(s[0], s[1], s[2])
    p = c + s[3] * h.normal
    return p, SQRT_3 * GAMMA_7 * 2.0 * (max_abs(c) + s[3] + max_abs(p))
