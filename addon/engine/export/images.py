"""Images read for the constant that stands in for a texture until the kernels sample textures (issue 20): the
mean colour, decoded to scene-linear."""

from __future__ import annotations

import numpy as np


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB transfer function's inverse (IEC 61966-2-1)."""
    return np.where(c <= 0.04045, c / 12.92, np.power((np.maximum(c, 0.0) + 0.055) / 1.055, 2.4))


def image_pixels(image) -> np.ndarray | None:
    """(H, W, 4) float32 RGBA of an image as Blender holds it (byte images as their stored values / 255), or
    None where it has no pixels (a missing file, a generated image not yet made)."""
    try:
        width, height = image.size
        channels = image.channels
        if width <= 0 or height <= 0 or channels <= 0:
            return None
        flat = np.empty(width * height * channels, np.float32)
        image.pixels.foreach_get(flat)
    except (RuntimeError, ValueError, AttributeError):
        return None
    px = flat.reshape(height, width, channels)
    if channels == 4:
        return px
    grey = px[..., :1] if channels <= 2 else None
    rgb = px[..., :3] if channels >= 3 else np.repeat(grey, 3, axis=-1)
    alpha = px[..., 1:2] if channels == 2 else np.ones(px.shape[:2] + (1,), np.float32)
    return np.concatenate([rgb, alpha], axis=-1)


def image_mean_rgba(image, environment: bool = False) -> np.ndarray | None:
    """(4,) float64 mean RGBA of ``image`` in scene-linear: byte images in the sRGB colour space decoded (Blender
    holds them encoded), Non-Color and float images as they are. An equirectangular ``environment`` weights each
    row by the solid angle it covers (sin θ), so the mean is the uniform world of the same power."""
    px = image_pixels(image)
    if px is None:
        return None
    rgb = px[..., :3].astype(np.float64)
    rgb[~np.isfinite(rgb)] = 0.0  # as sanitize_scene sets such texels for the per-hit lookups
    space = getattr(getattr(image, "colorspace_settings", None), "name", "sRGB")
    if not image.is_float and space == "sRGB":
        rgb = srgb_to_linear(rgb)
    if environment:
        h = rgb.shape[0]
        weights = np.sin((np.arange(h) + 0.5) / h * np.pi)[:, None]
        mean = (rgb * weights[..., None]).sum(axis=(0, 1)) / (weights.sum() * rgb.shape[1])
        alpha = float((px[..., 3] * weights).sum() / (weights.sum() * rgb.shape[1]))
    else:
        mean, alpha = rgb.mean(axis=(0, 1)), float(px[..., 3].mean())
    return np.array([*mean, alpha])
