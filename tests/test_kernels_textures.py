"""Textures and colour attributes read per hit (integrator/textures.py), against exact answers: a textured
emitter seen head-on is its image, a textured diffuse plane under a uniform white world is its albedo (each
sample exactly: cosine sampling of a world of radiance 1 gives the albedo), and a textured emitter lighting a
plane through next-event estimation and MIS equals the same emitter cut into one constant quad per texel."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from addon.kernels import Camera, Renderer, Scene, render_progressive
from addon.kernels.integrator.features import features_of
from addon.kernels.scene import FACTOR_SOURCES, IMAGE_EXTENSION, IMAGE_INTERPOLATION, TEXTURE_CHANNELS, Textures
from addon.kernels.scene import Film, Instances, sanitize_scene
from support.stats import assert_agrees

SIZE = 16
EXACT = 2e-6
"""float32 rounding of a lookup and of the film's mean, where every sample of a pixel reads the same value."""
POINT_FILTER_WIDTH = 1e-3
"""Pixels wide (the narrowest filter the film makes): samples within 5e-4 px of the pixel's centre."""
LINEAR_EXACT = 4e-4
"""What varies linearly changes across that jitter: 5e-4 px is 3.9e-4 texels of the head-on test's image
(2.5 x 5 texels over 16 px), times a texel step below 0.95 (random_image), so below 3.7e-4."""


def reference_lookup(rgba: np.ndarray, x: np.ndarray, y: np.ndarray, interpolation: str, extension: str):
    """numpy's own lookup, written from Cycles' rules (textures.py's docstring), to compare the kernel with."""
    h, w = rgba.shape[:2]

    def wrap(i, n):
        if extension == "REPEAT":
            return i % n, np.ones_like(i, bool)
        if extension == "MIRROR":
            r = i % (2 * n)
            return np.where(r >= n, 2 * n - 1 - r, r), np.ones_like(i, bool)
        if extension == "CLIP":
            return np.clip(i, 0, n - 1), (i >= 0) & (i < n)
        return np.clip(i, 0, n - 1), np.ones_like(i, bool)

    def tap(ix, iy):
        xi, okx = wrap(ix, w)
        yi, oky = wrap(iy, h)
        return rgba[yi, xi] * (okx & oky)[..., None]

    if interpolation == "Closest":
        return tap(np.floor(x * w).astype(int), np.floor(y * h).astype(int))
    fx, fy = x * w - 0.5, y * h - 0.5
    x0, y0 = np.floor(fx), np.floor(fy)
    tx, ty = (fx - x0)[..., None], (fy - y0)[..., None]
    ix, iy = x0.astype(int), y0.astype(int)
    bottom = (1 - tx) * tap(ix, iy) + tx * tap(ix + 1, iy)
    top = (1 - tx) * tap(ix, iy + 1) + tx * tap(ix + 1, iy + 1)
    return (1 - ty) * bottom + ty * top


def quad(x0=-1.0, y0=-1.0, x1=1.0, y1=1.0, z=0.0, down=False):
    """Two triangles over [x0, x1] x [y0, y1] at height z, facing up (or down), and their corners' UVs
    ((0, 0) at (x0, y0), (1, 1) at (x1, y1))."""
    v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], np.float32)
    t = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    if down:
        t = t[:, ::-1].copy()
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)[t]
    return v, t, uv


def top_camera(half=1.0) -> Camera:
    m = np.eye(4)
    m[2, 3] = 5.0
    return Camera(to_world=m, projection="ORTHO", half_x=half, half_y=half, clip_start=1e-3, clip_end=100.0)


def point_film() -> Film:
    """A box filter POINT_FILTER_WIDTH wide: every sample at (nearly) the pixel's centre."""
    return Film(filter_type="BOX", filter_width=POINT_FILTER_WIDTH)


def image_textures(images, interpolation, extension, uv, mapping, *, emission: bool, colours=None) -> Textures:
    """One material (index 0) whose albedo or emission is the product of ``images`` (each through ``mapping``)
    and, with ``colours``, of a colour attribute."""
    pixels = np.concatenate([im.reshape(-1, 4) for im in images]).astype(np.float32)
    starts = np.cumsum([0] + [im.shape[0] * im.shape[1] for im in images])[:-1]
    n = len(images)
    sources = [FACTOR_SOURCES["IMAGE"]] * n + ([FACTOR_SOURCES["ATTRIBUTE"]] if colours is not None else [])
    f = len(sources)
    terms = np.array([[0, 1]], np.int32)
    none = np.zeros((1, 2), np.int32)
    return Textures(
        pixels=pixels, image_start=starts.astype(np.int64),
        image_width=np.array([im.shape[1] for im in images], np.int32),
        image_height=np.array([im.shape[0] for im in images], np.int32),
        image_interpolation=np.full(n, IMAGE_INTERPOLATION[interpolation], np.int32),
        image_extension=np.full(n, IMAGE_EXTENSION[extension], np.int32),
        image_names=[f"image{i}" for i in range(n)],
        corner_uv=uv[None], uv_names=["UVMap"],
        corner_colour=np.zeros((0, 0, 3, 4), np.float32) if colours is None else colours[None],
        colour_names=[] if colours is None else ["Col"],
        term_weight=np.ones((1, 3), np.float32), term_factor_start=np.array([0, f], np.int32),
        factor_source=np.array(sources, np.int32), factor_index=np.array(list(range(n)) + [0] * (f - n), np.int32),
        factor_uv=np.zeros(f, np.int32), factor_mapping=np.repeat(mapping[None], f, 0).astype(np.float32),
        factor_channel=np.full(f, TEXTURE_CHANNELS["COLOR"], np.int32), factor_clamp=np.zeros(f, np.int32),
        material_albedo_terms=none if emission else terms, material_emission_terms=terms if emission else none,
    )


def pixel_uv(size=SIZE):
    c = (np.arange(size) + 0.5) / size
    return np.meshgrid(c, c)  # u across, v up (row 0 at the bottom)


def random_image(h, w, seed):
    rgba = np.random.default_rng(seed).uniform(0.05, 1.0, (h, w, 4)).astype(np.float32)
    rgba[..., 3] = 1.0
    return rgba


@pytest.mark.parametrize("interpolation", ["Closest", "Linear"])
@pytest.mark.parametrize("extension", ["REPEAT", "EXTEND", "CLIP", "MIRROR"])
def test_textured_emitter_seen_head_on_is_its_image(device, interpolation, extension):
    """A 5 x 3 image over [-0.7, 1.8]² of UV (a Mapping's scale and offset), so that every extension mode
    shows, looked up at each pixel's centre: the kernel's lookup against numpy's."""
    image = random_image(3, 5, 1)
    v, t, uv = quad()
    mapping = np.array([[2.5, 0.0, -0.7], [0.0, 2.5, -0.7]])
    scene = Scene(width=SIZE, height=SIZE, camera=top_camera(), film=point_film(), vertices=v, triangles=t,
                  triangle_material=np.zeros(2, np.int32), material_albedo=[[0, 0, 0]],
                  material_emission=[image[..., :3].mean((0, 1))],
                  textures=image_textures([image], interpolation, extension, uv, mapping, emission=True))
    with Renderer(scene, device=device, max_bounces=0, seed=1) as r:
        render_progressive(r, samples=2)
        got = r.film.mean()
    u, vv = pixel_uv()
    expected = reference_lookup(image, 2.5 * u - 0.7, 2.5 * vv - 0.7, interpolation, extension)[..., :3]
    err = np.abs(got - expected).max()
    print(f"\nMEASURED textured emitter {interpolation}/{extension} on {device}: max abs error {err:.2e}")
    assert err < (EXACT if interpolation == "Closest" else LINEAR_EXACT)


def textured_plane(device_instanced: bool):
    """An albedo of an 8 x 8 sRGB-like image times a colour attribute (red to blue across the quad), under a
    uniform world of radiance 1: each pixel is its albedo exactly. ``device_instanced``: the quad is drawn as
    two instances of one mesh (left and right halves), so the instances' corner arrays are read."""
    image = random_image(8, 8, 2)
    colours_at = np.array([[1, 0, 0, 1], [0, 0, 1, 1], [0, 0, 1, 1], [1, 0, 0, 1]], np.float32) * 0.5 + 0.25
    if not device_instanced:
        v, t, uv = quad()
        colours = colours_at[t]
        tex = image_textures([image], "Closest", "REPEAT", uv, np.eye(2, 3), emission=False, colours=colours)
        scene = Scene(width=SIZE, height=SIZE, camera=top_camera(), film=point_film(), vertices=v, triangles=t,
                      triangle_material=np.zeros(2, np.int32), material_albedo=[[0.5] * 3],
                      material_emission=[[0, 0, 0]], world_radiance=np.ones(3), textures=tex)
        return scene, image, colours_at
    # One mesh, the left half [-1, 0] x [-1, 1] with UV over [0, 0.5] x [0, 1]; instance 2 moved right by 1.
    v, t, uv = quad(-1.0, -1.0, 0.0, 1.0)
    uv = uv * np.array([0.5, 1.0], np.float32)
    colours = (colours_at * 0 + colours_at[0])[t]  # one colour on both, so the halves agree with the flat case
    tex = image_textures([image], "Closest", "REPEAT", np.zeros((0, 3, 2), np.float32), np.eye(2, 3),
                         emission=False)
    shifted = np.eye(4)
    shifted[0, 3] = 1.0
    inst = Instances(vertices=v, triangles=t, triangle_slot=np.zeros(2, np.int32),
                     mesh_vertex_start=np.array([0, 4]), mesh_triangle_start=np.array([0, 2]),
                     instance_mesh=np.zeros(2, np.int32), instance_transform=np.stack([np.eye(4), shifted]),
                     instance_material_start=np.zeros(2, np.int32), instance_materials=np.zeros(1, np.int32),
                     instance_object=np.zeros(2, np.int32))
    tex = dataclasses.replace(tex, corner_uv=np.zeros((1, 0, 3, 2), np.float32), instance_corner_uv=uv[None],
                              instance_corner_colour=colours[None], colour_names=["Col"],
                              factor_source=np.array([0, 1], np.int32), factor_index=np.array([0, 0], np.int32),
                              factor_uv=np.zeros(2, np.int32), factor_mapping=np.repeat(np.eye(2, 3)[None], 2, 0),
                              factor_channel=np.zeros(2, np.int32), factor_clamp=np.zeros(2, np.int32),
                              term_factor_start=np.array([0, 2], np.int32),
                              corner_colour=np.zeros((1, 0, 3, 4), np.float32))
    scene = Scene(width=SIZE, height=SIZE, camera=top_camera(), film=point_film(), vertices=np.zeros((0, 3)),
                  triangles=np.zeros((0, 3)), triangle_material=np.zeros(0), material_albedo=[[0.5] * 3],
                  material_emission=[[0, 0, 0]], world_radiance=np.ones(3), instances=inst, textures=tex)
    return scene, image, colours_at


@pytest.mark.parametrize("instanced", [False, True])
def test_textured_albedo_under_a_white_world_is_exact(device, instanced):
    scene, image, colours_at = textured_plane(instanced)
    assert features_of(scene).textures
    with Renderer(scene, device=device, max_bounces=1, seed=2) as r:
        render_progressive(r, samples=4)
        got = r.film.mean()
    u, v = pixel_uv()
    albedo = reference_lookup(image, u, v, "Closest", "REPEAT")[..., :3]
    if instanced:
        # Each half of the image is the mesh's UV range [0, 0.5]: the texture's left half twice.
        albedo = reference_lookup(image, np.where(u < 0.5, u, u - 0.5), v, "Closest", "REPEAT")[..., :3]
        colour = colours_at[0, :3]
    else:
        # The attribute interpolated over the two triangles (0, 1, 2) and (0, 2, 3): linear in x alone.
        colour = colours_at[0, :3] + (colours_at[1, :3] - colours_at[0, :3]) * u[..., None]
    expected = albedo * colour
    err = np.abs(got - expected).max()
    print(f"\nMEASURED textured albedo ({'instanced' if instanced else 'flat'}) on {device}: max abs error {err:.2e}")
    # The colour attribute changes by 0.5 / 16 a pixel: 1.6e-5 across the filter's jitter (POINT_FILTER_WIDTH).
    assert err < EXACT + 1.6e-5


def test_textured_emitter_lights_a_plane_as_its_texels_would(device):
    """A 4 x 4 texture (Closest) on an emitter above a diffuse plane, against the same emitter cut into 16
    constant quads, one per texel: the same radiance field, estimated differently (one light picked by its
    mean power, or each texel by its own), so the two agree within their noise unless next-event estimation
    reads the texture at another point than it sampled, or MIS weighs the two strategies inconsistently."""
    image = random_image(4, 4, 3) * np.array([4.0, 4.0, 4.0, 1.0], np.float32)
    ev, et, euv = quad(-0.6, -0.6, 0.6, 0.6, z=0.5, down=True)
    pv, pt, _ = quad(-1.0, -1.0, 1.0, 1.0)
    cam = top_camera()
    cam.clip_start = 4.6  # the camera sees the plane through the emitter's height: clip in front of it

    base = dict(width=SIZE, height=SIZE, camera=cam, film=Film(filter_type="BOX", filter_width=1.0))
    textured = Scene(**base, vertices=np.vstack([pv, ev]), triangles=np.vstack([pt, et + 4]),
                     triangle_material=np.array([0, 0, 1, 1], np.int32), material_albedo=[[0.7] * 3, [0, 0, 0]],
                     material_emission=[[0, 0, 0], image[..., :3].mean((0, 1))],
                     textures=dataclasses.replace(
                         image_textures([image], "Closest", "REPEAT", np.vstack([np.zeros((2, 3, 2)), euv]),
                                        np.eye(2, 3), emission=True),
                         material_albedo_terms=np.zeros((2, 2), np.int32),
                         material_emission_terms=np.array([[0, 0], [0, 1]], np.int32)))
    cells_v, cells_t, emission = [pv], [pt], [[0, 0, 0]]
    edges = np.linspace(-0.6, 0.6, 5)
    for iy in range(4):
        for ix in range(4):
            v, t, _ = quad(edges[ix], edges[iy], edges[ix + 1], edges[iy + 1], z=0.5, down=True)
            cells_t.append(t + 4 * len(cells_v))
            cells_v.append(v)
            emission.append(image[iy, ix, :3])
    cut = Scene(**base, vertices=np.vstack(cells_v), triangles=np.vstack(cells_t),
                triangle_material=np.repeat(np.arange(17, dtype=np.int32), 2),
                material_albedo=[[0.7] * 3] + [[0, 0, 0]] * 16, material_emission=emission)
    images = []
    for scene, seed in ((textured, 5), (cut, 6)):
        with Renderer(scene, device=device, max_bounces=1, seed=seed) as r:
            render_progressive(r, samples=256)
            images.append(r.film.mean())
    z = assert_agrees(images[0], images[1], what="textured emitter against its texels")
    print(f"\nMEASURED textured emitter vs 16 constant quads on {device}: image mean "
          f"{(images[0].mean() / images[1].mean() - 1) * 100:+.2f} %, max region |z| "
          f"{max(np.abs(v).max() for v in z.values()):.2f}")


def test_bad_texels_are_repaired_with_a_warning():
    image = random_image(2, 2, 4)
    image[0, 1, 0] = np.nan
    image[1, 1, 2] = np.inf
    v, t, uv = quad()
    scene = Scene(width=4, height=4, camera=top_camera(), vertices=v, triangles=t,
                  triangle_material=np.zeros(2, np.int32), material_albedo=[[0.5] * 3], material_emission=[[0] * 3],
                  textures=image_textures([image], "Closest", "REPEAT", uv, np.eye(2, 3), emission=False))
    clean, warnings = sanitize_scene(scene)
    assert np.all(np.isfinite(clean.textures.pixels))
    assert any("2 texels with NaN or infinite values were set to 0 (images: image0)" in w for w in warnings), warnings
