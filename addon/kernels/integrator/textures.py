"""Materials that vary over their surface: the albedo or emission at a hit, from images and colour attributes
read per hit (scene.Textures: a sum of terms, each a constant colour times a product of factors).

Images are looked up as Cycles does (sampling/image_lookup.py); they are scene-linear already (decoded at
export), so interpolation is in linear light.

Only a kernel compiled for a scene with textures (Features.textures) carries this code; the others read the
constant arrays of materials.py and pay nothing."""

from __future__ import annotations

from typing import Any

import numpy as np
import warp as wp

from ..geometry.device_geometry import POINT_HIT, InstanceSet, SurfaceHit
from ..runtime import device_array
from ..sampling.image_lookup import Image, image_lookup
from ..scene import FACTOR_SOURCES, TEXTURE_CHANNELS, Scene

IMAGE = wp.constant(FACTOR_SOURCES["IMAGE"])
ALPHA = wp.constant(TEXTURE_CHANNELS["ALPHA"])
LUMINANCE = wp.constant(TEXTURE_CHANNELS["LUMINANCE"])


@wp.struct
class Factor:
    source: int
    """0: an image, 1: a colour attribute (scene.FACTOR_SOURCES)."""
    index: int
    uv: int
    channel: int
    clamp: int
    map_u: wp.vec3
    """(u, v, 1) . map_u is the image's x; map_v its y (a Mapping node)."""
    map_v: wp.vec3


@wp.struct
class Term:
    weight: wp.vec3
    first_factor: int
    end_factor: int


@wp.struct
class TextureSet:
    pixels: wp.array(dtype=wp.vec4)
    images: wp.array(dtype=Image)
    factors: wp.array(dtype=Factor)
    terms: wp.array(dtype=Term)
    material_terms: wp.array(dtype=wp.vec4i)
    """Per material: albedo's first and end term, emission's first and end term."""
    corner_uv: wp.array(dtype=wp.vec2)
    """Layer l, triangle t, corner k at (l T + t) 3 + k; the world mesh's T triangles."""
    corner_colour: wp.array(dtype=wp.vec4)
    instance_corner_uv: wp.array(dtype=wp.vec2)
    instance_corner_colour: wp.array(dtype=wp.vec4)
    num_triangles: int
    num_instance_triangles: int
    luminance: wp.vec3


def _or_one(a: np.ndarray, shape: tuple) -> np.ndarray:
    """Warp arrays need at least one element: an empty array becomes one zero element."""
    return a if a.size else np.zeros(shape, a.dtype)


def upload_textures(scene: Scene, device: str) -> TextureSet:
    """The scene's textures, factors and terms on ``device`` (one-element placeholders where it has none)."""
    t = scene.textures
    s = TextureSet()
    s.pixels = device_array(_or_one(np.asarray(t.pixels, np.float32).reshape(-1, 4), (1, 4)), wp.vec4, device)
    images = np.zeros(max(len(t.image_width), 1), dtype=Image.numpy_dtype())
    n = len(t.image_width)
    images["start"][:n] = t.image_start
    images["width"][:n] = t.image_width
    images["height"][:n] = t.image_height
    images["interpolation"][:n] = t.image_interpolation
    images["extension"][:n] = t.image_extension
    images["extension_y"][:n] = t.image_extension
    s.images = wp.array(images, dtype=Image, device=device)
    factors = np.zeros(max(len(t.factor_source), 1), dtype=Factor.numpy_dtype())
    n = len(t.factor_source)
    for name, values in (("source", t.factor_source), ("index", t.factor_index), ("uv", t.factor_uv),
                         ("channel", t.factor_channel), ("clamp", t.factor_clamp)):
        factors[name][:n] = values
    mapping = np.asarray(t.factor_mapping, np.float32).reshape(-1, 2, 3)
    factors["map_u"][:n] = mapping[:, 0]
    factors["map_v"][:n] = mapping[:, 1]
    s.factors = wp.array(factors, dtype=Factor, device=device)
    terms = np.zeros(max(len(t.term_weight), 1), dtype=Term.numpy_dtype())
    n = len(t.term_weight)
    terms["weight"][:n] = t.term_weight
    terms["first_factor"][:n] = t.term_factor_start[:-1]
    terms["end_factor"][:n] = t.term_factor_start[1:]
    s.terms = wp.array(terms, dtype=Term, device=device)
    ranges = np.zeros((len(scene.material_albedo), 4), np.int32)
    if len(t.material_albedo_terms):
        ranges[:, 0:2] = t.material_albedo_terms
    if len(t.material_emission_terms):
        ranges[:, 2:4] = t.material_emission_terms
    s.material_terms = device_array(_or_one(ranges, (1, 4)), wp.vec4i, device)
    s.corner_uv = device_array(_or_one(np.asarray(t.corner_uv, np.float32).reshape(-1, 2), (1, 2)), wp.vec2, device)
    s.corner_colour = device_array(_or_one(np.asarray(t.corner_colour, np.float32).reshape(-1, 4), (1, 4)),
                                   wp.vec4, device)
    s.instance_corner_uv = device_array(
        _or_one(np.asarray(t.instance_corner_uv, np.float32).reshape(-1, 2), (1, 2)), wp.vec2, device)
    s.instance_corner_colour = device_array(
        _or_one(np.asarray(t.instance_corner_colour, np.float32).reshape(-1, 4), (1, 4)), wp.vec4, device)
    s.num_triangles = len(scene.triangles)
    s.num_instance_triangles = len(scene.instances.triangles)
    s.luminance = wp.vec3(*np.asarray(t.luminance, np.float32))
    return s


@wp.func
def corner_triangle(inst: InstanceSet, hit_face: int, instance: int) -> int:
    """The index of a hit's triangle among the corner arrays of its mesh set (world or instanced)."""
    if instance < 0:
        return hit_face
    return inst.mesh_triangle_start[inst.instance_mesh[instance]] + hit_face


@wp.func
def at_corners(values: wp.array(dtype=Any), i: int, b0: float, b1: float):
    """The three corner values from ``values[i]`` interpolated at barycentrics (b0, b1)."""
    return b0 * values[i] + b1 * values[i + 1] + (1.0 - b0 - b1) * values[i + 2]


@wp.func
def factor_value(tex: TextureSet, f: Factor, tri: int, instanced: bool, b0: float, b1: float) -> wp.vec3:
    """One factor at barycentrics (b0, b1) of triangle ``tri`` (corner numbering of corner_triangle)."""
    rgba = wp.vec4(0.0)
    count = wp.where(instanced, tex.num_instance_triangles, tex.num_triangles)
    if f.source == IMAGE:
        i = 3 * (f.uv * count + tri)
        uv = wp.vec2(0.0)
        if instanced:
            uv = at_corners(tex.instance_corner_uv, i, b0, b1)
        else:
            uv = at_corners(tex.corner_uv, i, b0, b1)
        p = wp.vec3(uv[0], uv[1], 1.0)
        rgba = image_lookup(tex.pixels, tex.images[f.index], wp.dot(f.map_u, p), wp.dot(f.map_v, p))
    else:
        i = 3 * (f.index * count + tri)
        if instanced:
            rgba = at_corners(tex.instance_corner_colour, i, b0, b1)
        else:
            rgba = at_corners(tex.corner_colour, i, b0, b1)
    value = wp.vec3(rgba[0], rgba[1], rgba[2])
    if f.channel == ALPHA:
        value = wp.vec3(rgba[3])
    elif f.channel == LUMINANCE:
        value = wp.vec3(wp.dot(value, tex.luminance))
    if f.clamp != 0:
        value = wp.vec3(wp.clamp(value[0], 0.0, 1.0), wp.clamp(value[1], 0.0, 1.0), wp.clamp(value[2], 0.0, 1.0))
    return value


@wp.func
def sum_of_terms(tex: TextureSet, first: int, end: int, tri: int, instanced: bool, b0: float, b1: float) -> wp.vec3:
    total = wp.vec3(0.0)
    for k in range(first, end):
        term = tex.terms[k]
        w = term.weight
        for f in range(term.first_factor, term.end_factor):
            w = wp.cw_mul(w, factor_value(tex, tex.factors[f], tri, instanced, b0, b1))
        total += w
    return total


@wp.func
def albedo_at(tex: TextureSet, mat: int, constant: wp.vec3, tri: int, instanced: bool, b0: float,
              b1: float) -> wp.vec3:
    """The albedo of material ``mat`` at barycentrics (b0, b1) of triangle ``tri``: its terms clamped to [0, 1]
    (energy conservation, as the constants are at export), or ``constant`` where it has none."""
    r = tex.material_terms[mat]
    if r[0] == r[1]:
        return constant
    a = sum_of_terms(tex, r[0], r[1], tri, instanced, b0, b1)
    return wp.vec3(wp.clamp(a[0], 0.0, 1.0), wp.clamp(a[1], 0.0, 1.0), wp.clamp(a[2], 0.0, 1.0))


@wp.func
def emission_at(tex: TextureSet, mat: int, constant: wp.vec3, tri: int, instanced: bool, b0: float,
                b1: float) -> wp.vec3:
    """The emitted radiance of material ``mat`` there: its terms, never negative, or ``constant``."""
    r = tex.material_terms[mat]
    if r[2] == r[3]:
        return constant
    e = sum_of_terms(tex, r[2], r[3], tri, instanced, b0, b1)
    return wp.vec3(wp.max(e[0], 0.0), wp.max(e[1], 0.0), wp.max(e[2], 0.0))


@wp.func
def hit_albedo(tex: TextureSet, inst: InstanceSet, hit: SurfaceHit, mat: int, constant: wp.vec3) -> wp.vec3:
    if hit.instance == POINT_HIT:  # points carry no UVs or corner colours: the material's mean
        return constant
    return albedo_at(tex, mat, constant, corner_triangle(inst, hit.face, hit.instance), hit.instance >= 0,
                     hit.u, hit.v)


@wp.func
def hit_emission(tex: TextureSet, inst: InstanceSet, hit: SurfaceHit, mat: int, constant: wp.vec3) -> wp.vec3:
    if hit.instance == POINT_HIT:
        return constant
    return emission_at(tex, mat, constant, corner_triangle(inst, hit.face, hit.instance), hit.instance >= 0,
                       hit.u, hit.v)
