"""Robust, scale-independent ray origins.

Wächter and Binder, "A Fast and Robust Method for Avoiding Self-Intersection", Ray Tracing Gems (2019), ch. 6:
move the hit point along the geometric normal, towards the side the new ray leaves, by a fixed number of units
in the last place of each coordinate, and by a fixed distance near the origin where ulps become tiny. The
paper adds integers to the float bits; here the same step is written in float arithmetic: for |x| >= 1/32 an
ulp of x lies in [|x| 2^-24, |x| 2^-23], so ``|x| * INT_SCALE * 2^-23`` is between 128 and 256 ulps, which keeps
the paper's margin over the few-ulp error of a reconstructed hit point. No epsilon depends on the scene's size.
"""

from __future__ import annotations

import warp as wp

ORIGIN = wp.constant(1.0 / 32.0)
FLOAT_SCALE = wp.constant(1.0 / 65536.0)
# INT_SCALE (256) ulps, times 2^-23 (one ulp of 1.0 relative to the value).
ULP_STEP = wp.constant(256.0 / 8388608.0)


@wp.func
def offset_component(x: float, n: float) -> float:
    m = wp.abs(x)
    step = wp.where(m < ORIGIN, FLOAT_SCALE, m * ULP_STEP)
    return x + n * step


@wp.func
def offset_ray_origin(p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """``p`` moved off its surface along ``n`` (the geometric normal, flipped to the side the ray leaves)."""
    return wp.vec3(offset_component(p[0], n[0]), offset_component(p[1], n[1]), offset_component(p[2], n[2]))
