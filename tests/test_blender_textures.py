"""Image textures and colour attributes read per hit, against Cycles' render of the same graphs.

As in test_blender_shader_graph.py, each case is an emissive quad (here 8 x 8 pixels, its texture 4 x 4 texels)
seen by an orthographic camera in a black world, so its pixels hold its emitted radiance, which both renderers
compute without noise. Both use a box filter 0.01 px wide, so each sample reads (nearly) the pixel's centre;
with Closest interpolation texel edges fall between pixel centres.
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip("bpy")

import numpy as np  # noqa: E402

from support.blender import orthographic_stage, render_cycles_and_warptrace, render_to_exr  # noqa: E402
from tests.test_blender_shader_graph import node, quad_material, rgb  # noqa: E402

CELL = 8
"""Pixels across one case's quad (which fills its cell)."""
TEXELS = 4
EXACT = 2e-5
"""Cases where every sample of a pixel reads the same texel: float32 rounding of the sRGB decoding and of a
Mix (Cycles decodes in float32 by its own formula)."""
CYCLES_SAMPLES = 64
LINEAR = 1e-2
"""Cases that interpolate (Linear images, colour attributes). warptrace's samples lie within 0.005 px of the
pixel's centre, but Cycles' still spread about ±0.1 px with a 0.01 px box (its filter table's resolution; seen
as a spread of 0.015 in a ramp of 0.125 a pixel at 4 samples). A ramp's mean over a symmetric spread is its
value at the centre, so at CYCLES_SAMPLES the difference is Cycles' noise, 0.015 / 8 = 0.002 of the quad's
brightest pixel, and, where a bilinear texture bends at a texel centre within 0.1 px of a pixel's, the bend's
share: 0.1 px x 0.5 texels a pixel x the steps (< 0.9) on its two sides, below 0.01 (observed: 0.005)."""


def make_image(bpy, name, float_buffer=False, colorspace="sRGB", seed=0, size=TEXELS):
    img = bpy.data.images.new(name, size, size, alpha=True, float_buffer=float_buffer)
    img.colorspace_settings.name = colorspace
    px = np.random.default_rng(seed).uniform(0.05, 0.95, (size, size, 4)).astype(np.float32)
    px[..., 3] = 1.0
    img.pixels.foreach_set(px.reshape(-1))
    img.pack()
    return img


def texture(nt, image, interpolation="Closest", vector=None, extension="REPEAT"):
    n = node(nt, "ShaderNodeTexImage", interpolation=interpolation, extension=extension)
    n.image = image
    if vector is not None:
        nt.links.new(vector, n.inputs["Vector"])
    return n


def cases(bpy):
    srgb = make_image(bpy, "srgb", seed=1)
    data = make_image(bpy, "data", colorspace="Non-Color", seed=2)
    hdr = make_image(bpy, "hdr", float_buffer=True, colorspace="Linear Rec.709", seed=3)

    def plain(nt):
        return texture(nt, srgb).outputs["Color"], EXACT

    def linear_non_color(nt):
        return texture(nt, data, "Linear").outputs["Color"], LINEAR

    def mapped_float(nt):
        coords = node(nt, "ShaderNodeTexCoord")
        mapping = node(nt, "ShaderNodeMapping", vector_type="POINT",
                       inputs={"Vector": coords.outputs["UV"], "Location": (0.25, -0.5, 0.0),
                               "Rotation": (0.0, 0.0, math.radians(90)), "Scale": (2.0, 2.0, 1.0)})
        return texture(nt, hdr, vector=mapping.outputs["Vector"]).outputs["Color"], EXACT

    def texture_mapping_extend(nt):
        mapping = node(nt, "ShaderNodeMapping", vector_type="TEXTURE",
                       inputs={"Location": (0.5, 0.0, 0.0), "Scale": (0.5, 1.0, 1.0)})
        nt.links.new(node(nt, "ShaderNodeUVMap").outputs["UV"], mapping.inputs["Vector"])
        return texture(nt, srgb, vector=mapping.outputs["Vector"], extension="EXTEND").outputs["Color"], EXACT

    def mix_by_texture(nt):
        fac = texture(nt, data).outputs["Color"]  # a colour into a factor: its luminance
        mix = node(nt, "ShaderNodeMix", data_type="RGBA", blend_type="MIX",
                   inputs={"Factor_Float": fac, "A_Color": (0.9, 0.2, 0.1, 1.0), "B_Color": (0.1, 0.3, 0.8, 1.0)})
        return socket_out(mix, "Result_Color"), EXACT

    def multiply(nt):
        mix = node(nt, "ShaderNodeMix", data_type="RGBA", blend_type="MULTIPLY",
                   inputs={"Factor_Float": 0.7, "A_Color": texture(nt, srgb).outputs["Color"],
                           "B_Color": texture(nt, data, vector=node(nt, "ShaderNodeUVMap").outputs["UV"])
                           .outputs["Color"]})
        return socket_out(mix, "Result_Color"), EXACT

    def shader_mix(nt):
        e1 = node(nt, "ShaderNodeEmission", inputs={"Color": texture(nt, srgb).outputs["Color"], "Strength": 2.0})
        e2 = node(nt, "ShaderNodeEmission", inputs={"Color": rgb(nt, (0.2, 0.9, 0.3)), "Strength": 1.0})
        mix = node(nt, "ShaderNodeMixShader", inputs={1: e1.outputs[0], 2: e2.outputs[0]})
        nt.links.new(texture(nt, data).outputs["Color"], mix.inputs[0])  # a colour as the factor: its luminance
        return mix.outputs[0], EXACT

    def strength(nt):
        e = node(nt, "ShaderNodeEmission", inputs={"Color": (1.0, 0.5, 0.25, 1.0),
                                                   "Strength": texture(nt, hdr).outputs["Color"]})
        return e.outputs[0], EXACT

    def corner_colours(nt):
        return node(nt, "ShaderNodeVertexColor", layer_name="corner").outputs["Color"], LINEAR

    def point_colours(nt):
        return node(nt, "ShaderNodeAttribute", attribute_name="point").outputs["Color"], LINEAR

    def colour_times_texture(nt):
        mix = node(nt, "ShaderNodeMix", data_type="RGBA", blend_type="MULTIPLY",
                   inputs={"Factor_Float": 1.0, "A_Color": texture(nt, srgb).outputs["Color"],
                           "B_Color": node(nt, "ShaderNodeVertexColor", layer_name="").outputs["Color"]})
        return socket_out(mix, "Result_Color"), LINEAR

    return {f.__name__: f for f in (plain, linear_non_color, mapped_float, texture_mapping_extend, mix_by_texture,
                                    multiply, shader_mix, strength, corner_colours, point_colours,
                                    colour_times_texture)}


def socket_out(n, identifier):
    return next(s for s in n.outputs if s.identifier == identifier)


def add_colour_attributes(mesh):
    """'corner' (float, per corner, the render colour) and 'point' (byte, per point), each affine in position
    over the quad, so that interpolation over its two triangles has no bend along their shared edge (where
    Cycles' wider sample spread would average a bend differently)."""
    corner = mesh.color_attributes.new("corner", "FLOAT_COLOR", "CORNER")
    corner.data.foreach_set("color", np.array([[1, 0, 0.2, 1], [0, 0, 0.5, 1], [0, 1, 0.9, 1], [1, 1, 0.6, 1]],
                                              np.float32).reshape(-1))
    point = mesh.color_attributes.new("point", "BYTE_COLOR", "POINT")
    point.data.foreach_set("color", np.array([[0.2, 0.8, 0.1, 1], [0.6, 0.7, 0.3, 1], [0.9, 0.2, 0.6, 1],
                                              [0.5, 0.3, 0.4, 1]], np.float32).reshape(-1))
    mesh.color_attributes.render_color_index = 0


def build_scene(bpy, make_builders):
    """A new file with one quad per case of ``make_builders(bpy)`` (called after the file is new, so that the
    images it makes live in it)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    builders = make_builders(bpy)
    n = math.ceil(math.sqrt(len(builders)))
    scene = orthographic_stage(bpy, n, n * CELL)
    cells = {}
    for index, (name, build) in enumerate(builders.items()):
        i, j = index % n, index // n
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata([(-0.5, -0.5, 0), (0.5, -0.5, 0), (0.5, 0.5, 0), (-0.5, 0.5, 0)], [], [(0, 1, 2, 3)])
        uv = mesh.uv_layers.new(name="UVMap")
        uv.data.foreach_set("uv", np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32).reshape(-1))
        add_colour_attributes(mesh)
        obj = bpy.data.objects.new(name, mesh)
        obj.location = (i + 0.5 - n / 2, n / 2 - j - 0.5, 0.0)
        scene.collection.objects.link(obj)
        bounds = []

        def surface(nt, build=build):
            result, bound = build(nt)
            bounds.append(bound)
            return result

        mesh.materials.append(quad_material(bpy, name, surface))
        cells[name] = ((j * CELL, (j + 1) * CELL), (i * CELL, (i + 1) * CELL), bounds[0])
    return scene, cells


def render_both(bpy, tmp_path, make_builders):
    _, cells = build_scene(bpy, make_builders)
    cycles, warptrace = render_cycles_and_warptrace(bpy, tmp_path, CYCLES_SAMPLES, 4, "BOX", 0.01)
    return cells, cycles, warptrace


def test_textures_and_colour_attributes_match_cycles(bpy_addon, tmp_path):
    bpy = bpy_addon
    cells, cycles, warptrace = render_both(bpy, tmp_path, cases)
    assert np.all(np.isfinite(warptrace))
    worst, bad = {}, {}
    for name, ((y0, y1), (x0, x1), bound) in cells.items():
        c, w = cycles[y0:y1, x0:x1, :3], warptrace[y0:y1, x0:x1, :3]
        assert c.std() > 0.01, f"{name}: Cycles' quad is uniform: the texture was not read"
        err = float(np.abs(w - c).max() / max(c.max(), 1e-6))
        worst[name] = err
        if err > bound:
            bad[name] = round(err, 6)
    print("\nMEASURED per-hit textures vs Cycles, max error relative to the quad's brightest pixel: "
          + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
    assert not bad, bad


def odd_cases(bpy):
    """Textures that real files bring: a missing file, a 1 x 1 image, one 16384 texels wide, a UV map the mesh
    lacks, NaN texels."""
    missing = bpy.data.images.new("missing", 4, 4)
    missing.source = "FILE"  # a saved file whose image has since moved
    missing.filepath = "/nonexistent/warptrace-texture.png"
    tiny = make_image(bpy, "tiny", size=1, seed=4)
    wide = bpy.data.images.new("wide", 16384, 4, float_buffer=True)
    ramp = np.zeros((4, 16384, 4), np.float32)
    ramp[..., 0] = np.linspace(0.0, 1.0, 16384)[None]
    ramp[..., 1:] = 0.5
    wide.pixels.foreach_set(ramp.reshape(-1))
    nan = make_image(bpy, "nan", float_buffer=True, colorspace="Linear Rec.709", seed=5)
    px = np.array(nan.pixels[:], np.float32).reshape(TEXELS, TEXELS, 4)
    px[1, 2, :3] = np.nan
    nan.pixels.foreach_set(px.reshape(-1))

    def case(image, uv_map=None, interpolation="Linear"):
        def build(nt):
            vector = node(nt, "ShaderNodeUVMap", uv_map=uv_map).outputs["UV"] if uv_map else None
            return texture(nt, image, interpolation, vector=vector).outputs["Color"], EXACT
        return build

    return {"missing_file": case(missing), "one_texel": case(tiny), "wide": case(wide),
            "no_such_uv_map": case(tiny, uv_map="nope"), "nan_texels": case(nan, interpolation="Closest")}


def test_odd_textures_render_with_a_warning_each(bpy_addon, tmp_path):
    from addon.engine.errors import ErrorLog
    from addon.engine.export import export_scene

    bpy = bpy_addon
    _, cells = build_scene(bpy, odd_cases)
    log = ErrorLog()
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), log)
    text = "\n".join(log.messages)
    assert "'missing_file'" in text and "no image: magenta" in text, text
    assert "'no_such_uv_map' lacks UV map 'nope', which its materials read" in text, text
    assert exported.textures.varying and "wide" in exported.textures.image_names
    scene = bpy.context.scene
    scene.warptrace.samples = 2
    scene.warptrace.pixel_filter_type = "BOX"  # each pixel its own quad's alone
    scene.warptrace.filter_width = 0.01
    image = render_to_exr(bpy, str(tmp_path / "odd.exr"))
    assert np.all(np.isfinite(image))

    def cell(name):
        (y0, y1), (x0, x1), _ = cells[name]
        return image[y0:y1, x0:x1, :3]

    assert np.allclose(cell("missing_file"), [1.0, 0.0, 1.0], atol=1e-6), "a missing image is magenta, as in Cycles"
    tiny = np.array(bpy.data.images["tiny"].pixels[:4])
    assert np.allclose(cell("one_texel"), cell("one_texel")[0, 0]) and cell("one_texel").max() > 0
    red = cell("wide")[..., 0]
    assert np.all(np.diff(red, axis=1) > 0), "16384 texels across: the ramp rises across the quad"
    # A UV map the mesh lacks reads (0, 0), as Cycles reads a missing attribute: the one texel anyway.
    assert np.allclose(cell("no_such_uv_map"), cell("one_texel"))
    nan = cell("nan_texels")
    assert np.all(np.isfinite(nan)) and np.count_nonzero(np.all(nan == 0.0, axis=-1)) == (CELL // TEXELS) ** 2
    assert tiny[3] == 1.0
    assert not any("NaN" in m and "emission" in m for m in log.messages), "NaN texels are not NaN emission"
