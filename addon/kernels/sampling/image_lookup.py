"""Images looked up as Cycles looks them up (kernel/device/cpu/image.h): with Closest interpolation the texel
that holds (x w, y h); with Linear the four texels around (x w - 1/2, y h - 1/2), weighted bilinearly; outside
[0, 1]² the image repeats, extends its edge, mirrors, or (Clip) is transparent black, tap by tap. Row 0 is the
bottom, as Blender stores images. Used by the materials' textures (integrator/textures.py) and the world's
environment (lights/environment.py)."""

from __future__ import annotations

import warp as wp

from ..scene import IMAGE_EXTENSION

REPEAT = wp.constant(IMAGE_EXTENSION["REPEAT"])
EXTEND = wp.constant(IMAGE_EXTENSION["EXTEND"])
CLIP = wp.constant(IMAGE_EXTENSION["CLIP"])
MIRROR = wp.constant(IMAGE_EXTENSION["MIRROR"])


@wp.struct
class Image:
    start: int
    """Its first texel in the pixels array."""
    width: int
    height: int
    interpolation: int
    """0: Closest, 1: Linear."""
    extension: int
    """What lies left and right of [0, 1] (REPEAT, EXTEND, CLIP, MIRROR)."""
    extension_y: int
    """What lies below and above (the same as ``extension`` but for an environment, whose rows stop at the
    poles while its columns wrap)."""


@wp.func
def wrap_texel(i: int, size: int, extension: int) -> int:
    """Texel index ``i`` of a row or column of ``size`` as the extension mode reads it; -1: outside (Clip)."""
    if extension == REPEAT:
        r = i % size
        return wp.where(r < 0, r + size, r)
    if extension == MIRROR:
        period = 2 * size
        r = i % period
        r = wp.where(r < 0, r + period, r)
        return wp.where(r >= size, period - 1 - r, r)
    if extension == CLIP:
        return wp.where(i < 0 or i >= size, -1, i)
    return wp.clamp(i, 0, size - 1)


@wp.func
def texel(pixels: wp.array(dtype=wp.vec4), img: Image, ix: int, iy: int) -> wp.vec4:
    x = wrap_texel(ix, img.width, img.extension)
    y = wrap_texel(iy, img.height, img.extension_y)
    if x < 0 or y < 0:
        return wp.vec4(0.0)
    return pixels[img.start + y * img.width + x]


@wp.func
def image_lookup(pixels: wp.array(dtype=wp.vec4), img: Image, x: float, y: float) -> wp.vec4:
    """RGBA of image ``img`` (its texels in ``pixels``) at (x, y), [0, 1]² spanning it (the module docstring)."""
    fx = x * float(img.width)
    fy = y * float(img.height)
    # Far outside any image, the float-to-int conversion would overflow: Clip is black there, the others
    # repeat or extend, which the texel at the clamped coordinate gives as well as any.
    fx = wp.clamp(fx, -1.0e8, 1.0e8)
    fy = wp.clamp(fy, -1.0e8, 1.0e8)
    if img.interpolation == 0:
        return texel(pixels, img, int(wp.floor(fx)), int(wp.floor(fy)))
    fx = fx - 0.5
    fy = fy - 0.5
    x0 = wp.floor(fx)
    y0 = wp.floor(fy)
    tx = fx - x0
    ty = fy - y0
    ix = int(x0)
    iy = int(y0)
    bottom = (1.0 - tx) * texel(pixels, img, ix, iy) + tx * texel(pixels, img, ix + 1, iy)
    top = (1.0 - tx) * texel(pixels, img, ix, iy + 1) + tx * texel(pixels, img, ix + 1, iy + 1)
    return (1.0 - ty) * bottom + ty * top
