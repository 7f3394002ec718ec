"""The world's environment image as a light (scene.Environment): its radiance in a direction, and next-event
estimation's sampler of directions with its solid-angle pdf, twins as everywhere else.

Directions are sampled by the image's luminance: a piecewise-constant density over the image's (u, v) square,
texel (i, j) weighted by its luminance times sin θ at its row's centre (the solid angle a texel spans is
2π² sin θ du dv), drawn as a row from the marginal distribution and a texel from that row's conditional one, a
point uniform inside the texel (PBRT 4th ed. 12.5, "Image infinite lights"; Cycles builds the same
distribution). The pdf in solid angle is p(u, v) / (2π² sin θ). A texel whose weight is zero is never sampled:
cosine sampling, combined by MIS, finds what the bilinear lookup spreads into it.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ..runtime import device_array
from ..sampling.image_lookup import EXTEND, REPEAT, Image, image_lookup
from ..sampling.samplers import remap_in_cdf_cell, sample_cdf_range
from ..scene import Scene

PI = wp.constant(math.pi)
TWO_PI_SQUARED = wp.constant(2.0 * math.pi * math.pi)


@wp.struct
class EnvironmentMap:
    pixels: wp.array(dtype=wp.vec4)
    image: Image
    marginal: wp.array(dtype=float)
    """Inclusive CDF over the rows (row 0 at the bottom)."""
    conditional: wp.array(dtype=float)
    """Row i's inclusive CDF over its texels at i * width."""
    mean_weight: float
    """The mean of the texels' weights (luminance sin θ): p(u, v) of texel (i, j) is its weight over this."""
    to_image: wp.mat33
    present: int
    visible_camera: int


@wp.struct
class EnvironmentSample:
    direction: wp.vec3
    pdf: float
    """Solid-angle density; 0: no direction (an image that is black everywhere)."""
    radiance: wp.vec3


def texel_weights(pixels: np.ndarray, luminance: np.ndarray) -> np.ndarray:
    """(H, W) float64 luminance times sin θ at each row's centre (never negative)."""
    h = pixels.shape[0]
    lum = np.maximum(pixels[..., :3].astype(np.float64) @ np.asarray(luminance, np.float64), 0.0)
    theta = np.pi * (1.0 - (np.arange(h) + 0.5) / h)  # row 0 at the bottom: v = 0 is the nadir
    return lum * np.sin(theta)[:, None]


def distribution(weights: np.ndarray):
    """(marginal (H,), conditional (H, W), mean weight) inclusive CDFs of texel weights, each ending at 1 (a
    row of zeros gets a uniform CDF that the marginal never picks)."""
    h, w = weights.shape
    rows = weights.sum(axis=1)
    conditional = np.where(rows[:, None] > 0, np.cumsum(weights, axis=1) / np.where(rows > 0, rows, 1.0)[:, None],
                           (np.arange(1, w + 1) / w)[None, :])
    conditional[:, -1] = 1.0
    total = rows.sum()
    marginal = np.cumsum(rows) / total if total > 0 else np.arange(1, h + 1) / h
    marginal[-1] = 1.0
    return marginal, conditional, total / (h * w)


def upload_environment(scene: Scene, luminance: np.ndarray, device: str) -> EnvironmentMap:
    """The scene's environment on ``device`` (a one-texel black placeholder where it has none)."""
    env = scene.environment
    e = EnvironmentMap()
    pixels = np.asarray(env.pixels, np.float32) if env.present else np.zeros((1, 1, 4), np.float32)
    h, w = pixels.shape[:2]
    marginal, conditional, mean = distribution(texel_weights(pixels, luminance))
    e.pixels = device_array(pixels.reshape(-1, 4), wp.vec4, device)
    img = Image()
    img.start, img.width, img.height = 0, w, h
    img.interpolation = int(env.interpolation)
    img.extension = REPEAT
    img.extension_y = EXTEND
    e.image = img
    e.marginal = device_array(marginal.astype(np.float32), wp.float32, device)
    e.conditional = device_array(conditional.reshape(-1).astype(np.float32), wp.float32, device)
    e.mean_weight = float(mean)
    e.to_image = wp.mat33(*np.asarray(env.to_image, np.float32).reshape(-1))
    e.present = int(env.present)
    e.visible_camera = int(env.visible_camera)
    return e


@wp.func
def equirect_uv(d: wp.vec3) -> wp.vec2:
    """Cycles' equirectangular coordinates of unit direction d (in the image's frame)."""
    u = 0.5 - wp.atan2(d[1], d[0]) / (2.0 * PI)
    v = 1.0 - wp.acos(wp.clamp(d[2], -1.0, 1.0)) / PI
    return wp.vec2(u, v)


@wp.func
def equirect_direction(u: float, v: float) -> wp.vec3:
    """The inverse of :func:`equirect_uv`."""
    phi = PI * (1.0 - 2.0 * u)
    theta = PI * (1.0 - v)
    s = wp.sin(theta)
    return wp.vec3(s * wp.cos(phi), s * wp.sin(phi), wp.cos(theta))


@wp.func
def environment_radiance(env: EnvironmentMap, d: wp.vec3) -> wp.vec3:
    """The image's radiance towards unit world direction d (its columns wrap, its rows stop at the poles)."""
    uv = equirect_uv(env.to_image @ d)
    c = image_lookup(env.pixels, env.image, uv[0], uv[1])
    return wp.vec3(c[0], c[1], c[2])


@wp.func
def pdf_environment(env: EnvironmentMap, d: wp.vec3) -> float:
    """Solid-angle density with which :func:`sample_environment` draws unit world direction d."""
    local = env.to_image @ d
    uv = equirect_uv(local)
    sin_theta = wp.sqrt(wp.max(0.0, 1.0 - local[2] * local[2]))
    if sin_theta <= 0.0 or env.mean_weight <= 0.0:
        return 0.0
    w = env.image.width
    h = env.image.height
    i = wp.clamp(int(uv[1] * float(h)), 0, h - 1)
    j = wp.clamp(int((uv[0] - wp.floor(uv[0])) * float(w)), 0, w - 1)
    below = float(0.0)
    if i > 0:
        below = env.marginal[i - 1]
    row = env.marginal[i] - below
    left = float(0.0)
    if j > 0:
        left = env.conditional[i * w + j - 1]
    texel_p = row * (env.conditional[i * w + j] - left) * float(w * h)
    return texel_p / (TWO_PI_SQUARED * sin_theta)


@wp.func
def sample_environment(env: EnvironmentMap, u1: float, u2: float) -> EnvironmentSample:
    """A direction drawn by the image's luminance (the module's docstring), its pdf and the radiance there."""
    s = EnvironmentSample()
    w = env.image.width
    h = env.image.height
    i = sample_cdf_range(env.marginal, 0, h, u1)
    fv = remap_in_cdf_cell(env.marginal, 0, i, u1)
    j = sample_cdf_range(env.conditional, i * w, w, u2)
    fu = remap_in_cdf_cell(env.conditional, i * w, j, u2)
    local = equirect_direction((float(j) + fu) / float(w), (float(i) + fv) / float(h))
    s.direction = wp.transpose(env.to_image) @ local
    s.pdf = pdf_environment(env, s.direction)
    s.radiance = environment_radiance(env, s.direction)
    return s
