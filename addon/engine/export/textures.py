"""The scene's textures as the kernels read them (kernels.scene.Textures): the images the materials' lookups
read (decoded to scene-linear once), the UV maps and colour attributes those lookups name, per triangle corner
of every mesh, and each material's albedo and emission as terms of factors. Nothing is made for a scene whose
materials are all constant, so its kernels carry no texture code."""

from __future__ import annotations

import numpy as np

from ...kernels.scene import FACTOR_SOURCES, IMAGE_EXTENSION, IMAGE_INTERPOLATION, TEXTURE_CHANNELS, Textures
from ..errors import ErrorLog
from .colour import REC709_LUMINANCE
from .images import image_pixels, srgb_to_linear
from .materials import MaterialParams

MAX_TEXELS = 1 << 26
"""Texels of one image kept at full size (64 M: 1 GiB as float32 RGBA); a larger image is halved (2 x 2 box
filter) until it fits, with a warning."""
LINEAR_SPACES = {"Non-Color", "Linear", "Linear Rec.709", "Linear CIE-XYZ E", "Linear CIE-XYZ D65", "Raw"}
"""Colour spaces whose byte values are used as they are (Blender's names; float images are scene-linear
already)."""


def needed_layers(materials: list[MaterialParams], table) -> tuple[set, set]:
    """The UV map and colour attribute names that the materials of slot table ``table`` read."""
    uvs, colours = set(), set()
    for m in table:
        for lookup in materials[m].lookups:
            (uvs if lookup.source == "IMAGE" else colours).add(lookup.uv if lookup.source == "IMAGE" else lookup.name)
    return uvs, colours


def linear_pixels(image, log: ErrorLog) -> np.ndarray | None:
    """(H, W, 4) float32 scene-linear RGBA of a Blender image (row 0 at the bottom), halved while too large;
    None without pixels."""
    px = image_pixels(image)
    if px is None:
        return None
    space = getattr(getattr(image, "colorspace_settings", None), "name", "sRGB")
    if not image.is_float:
        if space == "sRGB":
            px = np.concatenate([srgb_to_linear(px[..., :3]), px[..., 3:]], axis=-1).astype(np.float32)
        elif space not in LINEAR_SPACES:
            log.warn(f"image '{image.name}': colour space {space} is read as linear (warptrace decodes sRGB only)")
    size = px.shape[:2]
    while px.shape[0] * px.shape[1] > MAX_TEXELS:
        h, w = (px.shape[0] // 2) * 2, (px.shape[1] // 2) * 2
        px = px[:h, :w].reshape(h // 2, 2, w // 2, 2, 4).mean(axis=(1, 3), dtype=np.float32)
    if px.shape[:2] != size:
        log.warn(f"image '{image.name}' ({size[1]} x {size[0]}) is read at {px.shape[1]} x {px.shape[0]} to fit "
                 f"warptrace's {MAX_TEXELS >> 20} M texels an image")
    return np.ascontiguousarray(px, np.float32)


def corner_arrays(parts: list[tuple[int, dict]], names: list[str], width: int) -> np.ndarray:
    """(L, T, 3, width): layer ``names`` of every part (triangle count, {name: (n, 3, width)}), zero where a
    part lacks one."""
    total = sum(n for n, _ in parts)
    out = np.zeros((len(names), total, 3, width), np.float32)
    for layer, name in enumerate(names):
        start = 0
        for n, layers in parts:
            if name in layers:
                out[layer, start:start + n] = layers[name]
            start += n
    return out


def export_textures(materials: list[MaterialParams], world_uv: list, world_colour: list, instance_uv: list,
                    instance_colour: list, log: ErrorLog) -> Textures:
    """Textures for ``materials``; the corner data of the world mesh's and the instanced meshes' triangles as
    lists of (triangle count, {layer name: array}) in triangle order."""
    lookups = sorted(set().union(*(m.lookups for m in materials)), key=lambda lk: lk.key())
    if not lookups:
        return Textures()
    uv_names = sorted({lk.uv for lk in lookups if lk.source == "IMAGE"})
    colour_names = sorted({lk.name for lk in lookups if lk.source == "ATTRIBUTE"})
    blender_images = {img.name_full: img for m in materials for img in m.images}

    pixels, starts, sizes, entries, image_names = [], [], [], {}, []
    first_texel = {}
    count = 0
    factor_image = []
    for lk in lookups:
        if lk.source != "IMAGE":
            factor_image.append(-1)
            continue
        if lk.name not in first_texel:
            px = linear_pixels(blender_images[lk.name], log)
            if px is None:  # read when the graph was (a missing file stands in there): gone since
                px = np.array([[[1.0, 0.0, 1.0, 1.0]]], np.float32)
            first_texel[lk.name] = (count, px.shape[1], px.shape[0])
            pixels.append(px.reshape(-1, 4))
            count += px.shape[0] * px.shape[1]
        key = (lk.name, lk.interpolation, lk.extension)
        if key not in entries:
            entries[key] = len(entries)
            start, w, h = first_texel[lk.name]
            starts.append(start)
            sizes.append((w, h))
            image_names.append(lk.name)
        factor_image.append(entries[key])
    interp = [IMAGE_INTERPOLATION[k[1]] for k in entries]
    extension = [IMAGE_EXTENSION.get(k[2], IMAGE_EXTENSION["REPEAT"]) for k in entries]

    index_of = {lk: i for i, lk in enumerate(lookups)}
    weights, factor_start, ranges = [], [0], []
    occurrences: list = []  # each term's factors, one after the other (a lookup in two terms is there twice)
    for m in materials:
        row = []
        for v in (m.albedo_varying, m.emission_varying):
            first = len(weights)
            if v is not None:
                for term_factors, w in v.terms.items():
                    weights.append(w)
                    occurrences += term_factors
                    factor_start.append(len(occurrences))
            row.append((first, len(weights)))
        ranges.append(row)
    ranges = np.array(ranges, np.int32).reshape(-1, 2, 2)
    return Textures(
        pixels=np.concatenate(pixels) if pixels else np.zeros((0, 4), np.float32),
        image_start=np.array(starts, np.int64),
        image_width=np.array([s[0] for s in sizes], np.int32),
        image_height=np.array([s[1] for s in sizes], np.int32),
        image_interpolation=np.array(interp, np.int32),
        image_extension=np.array(extension, np.int32),
        image_names=image_names,
        corner_uv=corner_arrays(world_uv, uv_names, 2),
        corner_colour=corner_arrays(world_colour, colour_names, 4),
        instance_corner_uv=corner_arrays(instance_uv, uv_names, 2),
        instance_corner_colour=corner_arrays(instance_colour, colour_names, 4),
        uv_names=[n or "(active render UV map)" for n in uv_names],
        colour_names=[n or "(active render colour attribute)" for n in colour_names],
        term_weight=np.array(weights, np.float32).reshape(-1, 3),
        term_factor_start=np.array(factor_start, np.int32),
        factor_source=np.array([FACTOR_SOURCES[lk.source] for lk in occurrences], np.int32),
        factor_index=np.array([factor_image[index_of[lk]] if lk.source == "IMAGE" else colour_names.index(lk.name)
                               for lk in occurrences], np.int32),
        factor_uv=np.array([uv_names.index(lk.uv) if lk.source == "IMAGE" else 0 for lk in occurrences], np.int32),
        factor_mapping=np.array([lk.mapping for lk in occurrences], np.float32).reshape(-1, 2, 3),
        factor_channel=np.array([TEXTURE_CHANNELS[lk.channel] for lk in occurrences], np.int32),
        factor_clamp=np.array([int(lk.clamp) for lk in occurrences], np.int32),
        material_albedo_terms=ranges[:, 0],
        material_emission_terms=ranges[:, 1],
        luminance=np.asarray(REC709_LUMINANCE, np.float32),
    )
