"""The film's data passes: what the camera ray's first hit sees, besides the light it carries (Cycles' Depth,
Position, Normal, Emission and the denoiser's Albedo, Normal and Depth), and how the host reads them.

The integrator gathers them only when a render asks for one (``Features.data_passes``: a kernel variant, so
that a render without passes pays nothing). Their conventions are Cycles' (kernel/film/data_passes.h,
denoising_passes.h, light_passes.h and film/read.h in Cycles' source):

- Depth and Position are the pixel's first sample's, not an average (an average of depths across an edge is a
  depth of nothing); Depth is the camera-space z distance (along the view axis, not the ray's length), and
  where the first sample hit nothing it reads 1e10.
- Normal is the mean world-space shading normal facing the ray; Denoising Normal the same in camera space
  (x right, y up, z forward); misses add a zero normal (OIDN's "no surface here").
- Denoising Albedo is the mean albedo of the first surface plus the light the camera sees directly (an
  emitter's or the background's radiance), as Cycles writes it; Denoising Depth the mean distance from the
  camera along the ray (Cycles 5.x's, which follows the ray: for an orthographic camera, the z distance); a
  ray that meets nothing counts as reaching the far clip plane.
- Position is in Blender's world space: the scene is exported relative to the camera (``Scene.origin``), which
  the host adds back.
- Emission is the mean emission the camera sees directly (surfaces and lights, not the world: that is
  Cycles' Environment pass).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .camera import CameraParams

MISSED_DEPTH = 1.0e10
"""Depth where the first sample met nothing (Cycles' film/read.h)."""


@wp.struct
class DataPassArrays:
    """Per pixel, the first hits' sums (and the first sample's depth and position), as the integrator writes
    them; one-element arrays where the render asked for no data pass."""

    depth: wp.array(dtype=float)
    position: wp.array(dtype=wp.vec3)
    normal: wp.array(dtype=wp.vec3)
    albedo: wp.array(dtype=wp.vec3)
    denoising_normal: wp.array(dtype=wp.vec3)
    denoising_depth: wp.array(dtype=float)
    emission: wp.array(dtype=wp.vec3)


@wp.struct
class FirstHit:
    """One thread's sums of its pixel's first hits over the samples of a pass."""

    depth: float
    position: wp.vec3
    normal: wp.vec3
    albedo: wp.vec3
    denoising_normal: wp.vec3
    denoising_depth: float
    emission: wp.vec3


@wp.func
def read_first_hit(passes: DataPassArrays, pixel: int) -> FirstHit:
    h = FirstHit()
    h.depth = passes.depth[pixel]
    h.position = passes.position[pixel]
    h.normal = passes.normal[pixel]
    h.albedo = passes.albedo[pixel]
    h.denoising_normal = passes.denoising_normal[pixel]
    h.denoising_depth = passes.denoising_depth[pixel]
    h.emission = passes.emission[pixel]
    return h


@wp.func
def add_surface(h: FirstHit, first_sample: bool, p: wp.vec3, ns: wp.vec3, albedo: wp.vec3, cam: CameraParams,
                ortho: bool) -> FirstHit:
    """The camera ray met a surface at ``p`` with shading normal ``ns`` (facing the ray) and ``albedo``
    (``ortho``: an orthographic camera, a compile-time constant)."""
    z = -wp.dot(p - cam.position, cam.back)  # the camera looks along -back
    if first_sample:
        h.depth = z
        h.position = p
    h.normal = h.normal + ns
    h.denoising_normal = h.denoising_normal + wp.vec3(wp.dot(ns, cam.right), wp.dot(ns, cam.up),
                                                      -wp.dot(ns, cam.back))
    # From the pinhole (a thin lens's aperture is small against the distances the denoiser compares).
    distance = wp.length(p - cam.position)
    if ortho:
        distance = z
    h.denoising_depth = h.denoising_depth + distance
    h.albedo = h.albedo + albedo
    return h


@wp.func
def add_miss(h: FirstHit, cam: CameraParams, direction: wp.vec3, ortho: bool) -> FirstHit:
    """The camera ray along ``direction`` met nothing: its denoising depth is the far clip plane's."""
    distance = cam.clip_end
    if not ortho:
        distance = cam.clip_end / wp.max(-wp.dot(direction, cam.back), 1.0e-6)
    h.denoising_depth = h.denoising_depth + distance
    return h


@wp.func
def add_seen_light(h: FirstHit, radiance: wp.vec3, is_emission: bool) -> FirstHit:
    """Light the camera ray sees directly: an emitter's (``is_emission``, also the Emission pass) or the
    background's. Either adds to the denoising albedo, as in Cycles."""
    h.albedo = h.albedo + radiance
    if is_emission:
        h.emission = h.emission + radiance
    return h


@wp.func
def write_first_hit(passes: DataPassArrays, pixel: int, h: FirstHit):
    passes.depth[pixel] = h.depth
    passes.position[pixel] = h.position
    passes.normal[pixel] = h.normal
    passes.albedo[pixel] = h.albedo
    passes.denoising_normal[pixel] = h.denoising_normal
    passes.denoising_depth[pixel] = h.denoising_depth
    passes.emission[pixel] = h.emission


class DataPasses:
    """The data passes' device arrays for a film of ``width`` x ``height`` (one element each when off)."""

    def __init__(self, width: int, height: int, device: str, enabled: bool):
        self.enabled = enabled
        self.width, self.height = width, height
        n = width * height if enabled else 1
        self.arrays = DataPassArrays()
        a = self.arrays
        a.depth = wp.zeros(n, dtype=float, device=device)
        a.position = wp.zeros(n, dtype=wp.vec3, device=device)
        a.normal = wp.zeros(n, dtype=wp.vec3, device=device)
        a.albedo = wp.zeros(n, dtype=wp.vec3, device=device)
        a.denoising_normal = wp.zeros(n, dtype=wp.vec3, device=device)
        a.denoising_depth = wp.zeros(n, dtype=float, device=device)
        a.emission = wp.zeros(n, dtype=wp.vec3, device=device)

    def read(self, counts: np.ndarray, origin=(0.0, 0.0, 0.0)) -> dict[str, np.ndarray]:
        """Blender's pass name -> (H, W, C) float32 (row 0 at the bottom), from the sums and each pixel's
        sample count ``counts`` (H, W); ``origin``: where the scene's coordinates start in Blender's world."""
        if not self.enabled:
            raise RuntimeError("this render gathered no data passes (Features.data_passes is off)")
        shape = (self.height, self.width)
        n = np.maximum(counts.reshape(*shape, 1), 1).astype(np.float64)
        a = self.arrays

        def mean(arr, channels):
            return (arr.numpy().reshape(*shape, channels) / n).astype(np.float32)

        depth = a.depth.numpy().reshape(*shape, 1)
        hit = depth != 0.0
        position = np.where(hit, a.position.numpy().reshape(*shape, 3) + np.asarray(origin, np.float64), 0.0)
        return {
            "Depth": np.where(hit, depth, MISSED_DEPTH).astype(np.float32),
            "Position": position.astype(np.float32),
            "Normal": mean(a.normal, 3),
            "Emission": mean(a.emission, 3),
            "Denoising Albedo": mean(a.albedo, 3),
            "Denoising Normal": mean(a.denoising_normal, 3),
            "Denoising Depth": mean(a.denoising_depth, 1),
        }
