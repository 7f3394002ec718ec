"""Shader graphs folded at export against Cycles' render of the same graphs.

Every case is one emissive quad whose Emission Color is fed by the graph under test. An orthographic camera
sees the quads with nothing else in the scene (black world, no lights), so each quad's pixels hold exactly
its emitted radiance, in Cycles and in warptrace alike, at any sample count: the comparison has no noise, and
a fold that differs from Cycles' SVM node by more than float32 rounding fails.
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip("bpy")

import numpy as np  # noqa: E402

from blend_scenes.builders import group_socket  # noqa: E402
from support.blender import orthographic_stage, render_to_exr  # noqa: E402

QUAD_PIXELS = 6
"""Pixels across one quad's cell; the quad fills the middle 0.8 of it, and the middle pixel is read, so that
neither renderer's pixel filter (1.5 px) reaches past the quad's edge."""

ROUNDING = 1e-5
"""Relative bound for folds that Cycles computes in float32 and warptrace in float64 (then stored as float32):
float32 rounding (6e-8 relative per operation) through the longest chain here (about ten operations), and
the few ulps of Cycles' float32 sin, exp and pow."""

BLACKBODY = 3e-3
"""Relative bound for Blackbody: Cycles evaluates a rational fit of the Planckian locus, warptrace its
definition (Planck's law with the CIE 1931 observer, blackbody.py); the fit departs from the definition by
about 1e-3 (docs/accuracy.md gives the figures per temperature)."""

# -- building graphs ---------------------------------------------------------------------------------------------


def socket(sockets, key):
    """A socket by identifier (Mix's A and B sockets share names), else by name or index."""
    if isinstance(key, int):
        return sockets[key]
    return next((s for s in sockets if s.identifier == key), None) or sockets[key]


def node(nt, kind, inputs=None, **props):
    """A new node of ``kind`` with properties ``props`` and input values or links ``inputs``."""
    n = nt.nodes.new(kind)
    for name, value in props.items():
        setattr(n, name, value)
    for key, value in (inputs or {}).items():
        target = socket(n.inputs, key)
        if hasattr(value, "is_output"):
            nt.links.new(value, target)
        else:
            target.default_value = value
    return n


def rgb(nt, colour):
    n = nt.nodes.new("ShaderNodeRGB")
    n.outputs[0].default_value = (*colour, 1.0)
    return n.outputs[0]


def value(nt, v):
    n = nt.nodes.new("ShaderNodeValue")
    n.outputs[0].default_value = v
    return n.outputs[0]


A, B = (0.8, 0.3, 0.1), (0.2, 0.6, 0.9)

MATH_CASES = [
    ("ADD", 0.3, 0.7, 0), ("SUBTRACT", 1.3, 0.7, 0), ("MULTIPLY", 1.3, 0.7, 0), ("DIVIDE", 1.3, 0.7, 0),
    ("DIVIDE", 1.3, 0.0, 0), ("MULTIPLY_ADD", 1.3, 0.7, 0.4), ("POWER", 1.3, 0.7, 0), ("POWER", -1.3, 0.5, 0),
    ("POWER", -1.5, 2.0, 0), ("LOGARITHM", 2.3, 1.7, 0), ("SQRT", 1.3, 0, 0), ("INVERSE_SQRT", 1.3, 0, 0),
    ("ABSOLUTE", -0.6, 0, 0), ("EXPONENT", 1.3, 0, 0), ("MINIMUM", 1.3, 0.7, 0), ("MAXIMUM", 1.3, 0.7, 0),
    ("LESS_THAN", 0.3, 0.7, 0), ("GREATER_THAN", 0.3, 0.7, 0), ("SIGN", -0.3, 0, 0), ("SIGN", 0.3, 0, 0),
    ("COMPARE", 0.3, 0.35, 0.1), ("SMOOTH_MIN", 1.3, 0.7, 0.8), ("SMOOTH_MAX", 1.3, 0.7, 0.8),
    ("ROUND", 1.5, 0, 0), ("FLOOR", 1.7, 0, 0), ("CEIL", 1.2, 0, 0), ("TRUNC", 1.7, 0, 0), ("FRACT", 1.3, 0, 0),
    ("FRACT", -1.3, 0, 0), ("MODULO", 1.3, 0.7, 0), ("FLOORED_MODULO", 1.3, 0.7, 0), ("WRAP", 1.3, 0.7, 0.4),
    ("SNAP", 1.3, 0.4, 0), ("PINGPONG", 1.3, 0.7, 0), ("SINE", 1.3, 0, 0), ("COSINE", 1.3, 0, 0),
    ("TANGENT", 1.1, 0, 0), ("SINH", 1.3, 0, 0), ("COSH", 1.3, 0, 0), ("TANH", 1.3, 0, 0), ("ARCSINE", 0.3, 0, 0),
    ("ARCCOSINE", 0.3, 0, 0), ("ARCTANGENT", 1.3, 0, 0), ("ARCTAN2", 1.3, 0.7, 0), ("RADIANS", 45.0, 0, 0),
    ("DEGREES", 0.01, 0, 0),
]
BLEND_MODES = ["MIX", "DARKEN", "MULTIPLY", "BURN", "LIGHTEN", "SCREEN", "DODGE", "ADD", "OVERLAY", "SOFT_LIGHT",
               "LINEAR_LIGHT", "DIFFERENCE", "EXCLUSION", "SUBTRACT", "DIVIDE", "HUE", "SATURATION", "COLOR", "VALUE"]


def math_case(op, a, b, c, clamp=False):
    def build(nt):
        return node(nt, "ShaderNodeMath", {0: a, 1: b, 2: c}, operation=op, use_clamp=clamp).outputs[0]
    return build


def mix_case(mode, factor=0.6, clamp_result=False):
    def build(nt):
        return socket(node(nt, "ShaderNodeMix", {"Factor_Float": factor, "A_Color": (*A, 1), "B_Color": (*B, 1)},
                           data_type="RGBA", blend_type=mode, clamp_result=clamp_result).outputs, "Result_Color")
    return build


def mix_rgb_case(mode):
    def build(nt):
        return node(nt, "ShaderNodeMixRGB", {"Fac": 0.6, "Color1": (*A, 1), "Color2": (*B, 1)},
                    blend_type=mode).outputs[0]
    return build


def blackbody_case(kelvin):
    def build(nt):
        return node(nt, "ShaderNodeBlackbody", {"Temperature": kelvin}).outputs[0]
    return build


def separate_case(mode, index):
    def build(nt):
        return node(nt, "ShaderNodeSeparateColor", {"Color": rgb(nt, A)}, mode=mode).outputs[index]
    return build


def combine_case(mode):
    def build(nt):
        return node(nt, "ShaderNodeCombineColor", {0: 0.3, 1: 0.6, 2: 0.8}, mode=mode).outputs[0]
    return build


def map_range_case(kind, v, clamp=False):
    def build(nt):
        return node(nt, "ShaderNodeMapRange", {"Value": v, "From Min": 0.2, "From Max": 0.9, "To Min": 0.1,
                                               "To Max": 1.7, "Steps": 3.0},
                    data_type="FLOAT", interpolation_type=kind, clamp=clamp).outputs[0]
    return build


def ramp_case(interpolation, fac, output=0):
    def build(nt):
        n = node(nt, "ShaderNodeValToRGB", {"Fac": fac})
        ramp = n.color_ramp
        ramp.interpolation = interpolation
        ramp.elements[0].color = (0.9, 0.1, 0.2, 0.3)
        ramp.elements[1].color = (0.1, 0.8, 0.6, 1.0)
        mid = ramp.elements.new(0.45)
        mid.color = (0.4, 0.4, 0.05, 0.6)
        return n.outputs[output]
    return build


def curves_case(nt):
    n = node(nt, "ShaderNodeRGBCurve", {"Fac": 0.8, "Color": (*A, 1)})
    n.mapping.curves[3].points.new(0.5, 0.7)  # the combined curve lifts the midtones
    n.mapping.curves[0].points.new(0.3, 0.1)  # red lowered
    n.mapping.update()
    return n.outputs[0]


def group_case(nt):
    """A group that scales its input by a Math node inside a nested group; the Group Input's default used for
    the second factor."""
    import bpy

    inner = bpy.data.node_groups.new("inner scale", "ShaderNodeTree")
    group_socket(inner, "Value", "INPUT", "NodeSocketFloat")
    group_socket(inner, "Value", "OUTPUT", "NodeSocketFloat")
    gin, gout = inner.nodes.new("NodeGroupInput"), inner.nodes.new("NodeGroupOutput")
    m = node(inner, "ShaderNodeMath", {0: gin.outputs[0], 1: 1.5}, operation="MULTIPLY")
    inner.links.new(m.outputs[0], gout.inputs[0])

    outer = bpy.data.node_groups.new("outer", "ShaderNodeTree")
    group_socket(outer, "Color", "INPUT", "NodeSocketColor")
    group_socket(outer, "Offset", "INPUT", "NodeSocketFloat")
    group_socket(outer, "Result", "OUTPUT", "NodeSocketFloat")
    gin, gout = outer.nodes.new("NodeGroupInput"), outer.nodes.new("NodeGroupOutput")
    g = outer.nodes.new("ShaderNodeGroup")
    g.node_tree = inner
    outer.links.new(gin.outputs[0], g.inputs[0])  # a colour into a value: its luminance
    add = node(outer, "ShaderNodeMath", {0: g.outputs[0], 1: gin.outputs[1]}, operation="ADD")
    reroute = outer.nodes.new("NodeReroute")
    outer.links.new(add.outputs[0], reroute.inputs[0])
    outer.links.new(reroute.outputs[0], gout.inputs[0])

    n = nt.nodes.new("ShaderNodeGroup")
    n.node_tree = outer
    nt.links.new(rgb(nt, A), n.inputs[0])
    n.inputs[1].default_value = 0.25
    return n.outputs[0]


def muted_case(nt):
    """A muted Math node passes its first input through; a muted link is no link."""
    m = node(nt, "ShaderNodeMath", {0: value(nt, 0.35), 1: 4.0}, operation="MULTIPLY")
    m.mute = True
    add = node(nt, "ShaderNodeMath", {0: m.outputs[0], 1: 0.2}, operation="ADD")
    link = nt.links.new(value(nt, 9.0), add.inputs[1])
    link.is_muted = True
    return add.outputs[0]


def reroute_chain_case(nt):
    """Fifty reroutes in a row: long, but no cycle."""
    out = rgb(nt, B)
    for _ in range(50):
        r = nt.nodes.new("NodeReroute")
        nt.links.new(out, r.inputs[0])
        out = r.outputs[0]
    return out


def shader_mix_case(nt):
    e1 = node(nt, "ShaderNodeEmission", {"Color": (*A, 1), "Strength": 2.0})
    e2 = node(nt, "ShaderNodeEmission", {"Color": (*B, 1), "Strength": 0.5})
    add = node(nt, "ShaderNodeAddShader", {0: e1.outputs[0], 1: e2.outputs[0]})
    return node(nt, "ShaderNodeMixShader", {0: value(nt, 0.3), 1: e1.outputs[0], 2: add.outputs[0]}).outputs[0]


def principled_case(nt):
    p = nt.nodes.new("ShaderNodeBsdfPrincipled")
    colour = next(s for s in p.inputs if s.name in {"Emission Color", "Emission"})
    colour.default_value = (*B, 1)
    p.inputs["Emission Strength"].default_value = 1.7
    return p.outputs[0]


def value_chain_case(nt):
    """Gamma, Bright/Contrast, Invert and Hue/Saturation/Value in a row."""
    g = node(nt, "ShaderNodeGamma", {"Color": (*A, 1), "Gamma": 2.2})
    bc = node(nt, "ShaderNodeBrightContrast", {"Color": g.outputs[0], "Bright": 0.1, "Contrast": 0.4})
    inv = node(nt, "ShaderNodeInvert", {"Fac": 0.7, "Color": bc.outputs[0]})
    return node(nt, "ShaderNodeHueSaturation", {"Hue": 0.3, "Saturation": 1.5, "Value": 0.8, "Fac": 0.9,
                                                "Color": inv.outputs[0]}).outputs[0]


def vector_case(nt):
    """Combine XYZ into a non-uniform vector Mix, read as a colour; Separate XYZ of it into a Clamp."""
    v = node(nt, "ShaderNodeCombineXYZ", {0: 0.2, 1: 1.4, 2: 0.7}).outputs[0]
    mix = node(nt, "ShaderNodeMix", {"Factor_Vector": (0.25, 0.5, 0.75), "A_Vector": v, "B_Vector": (1, 0, 2)},
               data_type="VECTOR", factor_mode="NON_UNIFORM")
    return socket(mix.outputs, "Result_Vector")


def clamp_case(kind):
    def build(nt):
        sep = node(nt, "ShaderNodeSeparateXYZ", {0: (0.2, 1.4, 0.7)})
        return node(nt, "ShaderNodeClamp", {"Value": sep.outputs[1], "Min": 1.0, "Max": 0.3},
                    clamp_type=kind).outputs[0]
    return build


CASES = {
    "rgb": lambda nt: rgb(nt, A),
    "value": lambda nt: value(nt, 0.65),
    **{f"blackbody_{k}": blackbody_case(k) for k in (800, 1500, 3000, 5000, 6500, 12000, 20000)},
    **{f"math_{op.lower()}_{i}": math_case(op, a, b, c) for i, (op, a, b, c) in enumerate(MATH_CASES)},
    "math_clamped": math_case("MULTIPLY", 1.3, 1.7, 0, clamp=True),
    **{f"mix_{mode.lower()}": mix_case(mode) for mode in BLEND_MODES},
    "mix_clamped": mix_case("ADD", 0.9, clamp_result=True),
    "mix_float": lambda nt: socket(node(nt, "ShaderNodeMix", {"Factor_Float": 1.4, "A_Float": 0.2, "B_Float": 0.7},
                                        data_type="FLOAT", clamp_factor=True).outputs, "Result_Float"),
    "mix_vector": vector_case,
    "mix_rgb_legacy": mix_rgb_case("OVERLAY"),
    **{f"separate_{m.lower()}_{i}": separate_case(m, i) for m in ("RGB", "HSV", "HSL") for i in range(3)},
    **{f"combine_{m.lower()}": combine_case(m) for m in ("RGB", "HSV", "HSL")},
    **{f"map_range_{k.lower()}": map_range_case(k, 0.63) for k in ("LINEAR", "STEPPED", "SMOOTHSTEP",
                                                                  "SMOOTHERSTEP")},
    "map_range_clamped": map_range_case("LINEAR", 1.3, clamp=True),
    **{f"clamp_{k.lower()}": clamp_case(k) for k in ("MINMAX", "RANGE")},
    "value_chain": value_chain_case,
    "group": group_case,
    "muted": muted_case,
    "reroutes": reroute_chain_case,
    "shader_mix": shader_mix_case,
    "principled_emission": principled_case,
    # Color Ramp and RGB Curves fold by Blender's own evaluation of the ramp and the curves; Cycles bakes them
    # into tables, yet renders these constant inputs within float32 rounding of that evaluation.
    **{f"ramp_{k.lower()}": ramp_case(k, 0.3) for k in ("LINEAR", "EASE", "CARDINAL", "B_SPLINE", "CONSTANT")},
    "ramp_alpha": ramp_case("LINEAR", 0.7, output=1),
    "rgb_curves": curves_case,
}
def light_blackbody_case(nt, emission):
    """A light's node tree: Blackbody into Emission Color, Strength by a Math node."""
    nt.links.new(node(nt, "ShaderNodeBlackbody", {"Temperature": 3200.0}).outputs[0], emission.inputs["Color"])
    nt.links.new(math_case("MULTIPLY", 0.5, 1.2, 0)(nt), emission.inputs["Strength"])


def light_mix_case(nt, emission):
    """A light's node tree: two Emission shaders mixed (Cycles weights a light's closures as a surface's)."""
    other = node(nt, "ShaderNodeEmission", {"Color": (*B, 1), "Strength": 2.0})
    emission.inputs["Color"].default_value = (*A, 1)
    out = next(n for n in nt.nodes if n.type == "OUTPUT_LIGHT")
    nt.links.new(node(nt, "ShaderNodeMixShader", {0: 0.25, 1: emission.outputs[0], 2: other.outputs[0]}).outputs[0],
                 out.inputs["Surface"])


LIGHT_CASES = {"light_blackbody": light_blackbody_case, "light_mix": light_mix_case}
"""Area lights whose node trees feed their emission; each a square the size of a quad, facing the camera,
with power chosen so that its radiance is the node tree's emission (Cycles: power / (area pi))."""


def quad_material(bpy, name: str, build):
    """A material whose surface is what ``build(node_tree)`` returns: a shader, or a colour or value that an
    Emission of strength 1 emits."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    result = build(nt)
    if result.type != "SHADER":
        emission = node(nt, "ShaderNodeEmission", inputs={"Strength": 1.0})
        nt.links.new(result, emission.inputs["Color"])
        result = emission.outputs[0]
    nt.links.new(result, out.inputs["Surface"])
    return mat


def build_grid(bpy, cases: dict, light_cases: dict):
    """One quad per case on a square grid in front of an orthographic camera, then one area light per light
    case; returns each case's pixel."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    n = math.ceil(math.sqrt(len(cases) + len(light_cases)))
    # A black world: nothing lights the quads, so each pixel is its quad's emission alone.
    scene = orthographic_stage(bpy, n, n * QUAD_PIXELS)
    pixels = {}
    for index, (name, build) in enumerate(cases.items()):
        i, j = index % n, index // n
        mesh = bpy.data.meshes.new(name)
        h = 0.4
        mesh.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
        obj = bpy.data.objects.new(name, mesh)
        obj.location = (i + 0.5 - n / 2, n / 2 - j - 0.5, 0.0)
        scene.collection.objects.link(obj)
        mesh.materials.append(quad_material(bpy, name, build))
        pixels[name] = (j * QUAD_PIXELS + QUAD_PIXELS // 2, i * QUAD_PIXELS + QUAD_PIXELS // 2)
    for index, (name, build) in enumerate(light_cases.items(), start=len(cases)):
        i, j = index % n, index // n
        light = bpy.data.lights.new(name, "AREA")
        light.size = 0.8
        light.energy = 0.64 * math.pi  # radiance 1 before its nodes
        light.use_nodes = True
        nt = light.node_tree
        build(nt, next(nd for nd in nt.nodes if nd.type == "EMISSION"))
        obj = bpy.data.objects.new(name, light)
        obj.location = (i + 0.5 - n / 2, n / 2 - j - 0.5, 0.0)
        obj.rotation_euler = (math.pi, 0.0, 0.0)  # emitting up, into the camera
        obj.visible_camera = True  # off by default for a new light object
        scene.collection.objects.link(obj)
        pixels[name] = (j * QUAD_PIXELS + QUAD_PIXELS // 2, i * QUAD_PIXELS + QUAD_PIXELS // 2)
    return scene, pixels


def render_both(bpy, tmp_path, cases, light_cases):
    """Cycles' and warptrace's pixel of every case, (n, 3) each, the same scene rendered by both."""
    from support.cycles import configure_cycles

    scene, pixels = build_grid(bpy, cases, light_cases)
    configure_cycles(scene, samples=1, bounces=0, seed=0)
    cycles = render_to_exr(bpy, str(tmp_path / "cycles.exr"), engine="CYCLES")
    scene.render.engine = "WARPTRACE"
    scene.warptrace.samples = 1
    scene.warptrace.max_bounces = 0  # direct light only, as Cycles'
    warptrace = render_to_exr(bpy, str(tmp_path / "warptrace.exr"))
    at = np.array(list(pixels.values()))
    return cycles[at[:, 0], at[:, 1], :3], warptrace[at[:, 0], at[:, 1], :3]


def mismatches(names, cycles, warptrace, rel, absolute=0.0):
    """The cases where warptrace's pixel differs from Cycles' by more than the bound. Cycles renders negative
    emission as it is; warptrace sets it to 0, with a warning (tests/test_hard_cases.py), so that is the
    expected value there."""
    cycles = np.maximum(cycles, 0.0)
    bound = rel * np.abs(cycles) + absolute + 1e-6
    bad = np.any(np.abs(warptrace - cycles) > bound, axis=1)
    return {name: (cycles[k].round(5).tolist(), warptrace[k].round(5).tolist())
            for k, name in enumerate(names) if bad[k]}


def test_folded_graphs_match_cycles(bpy_addon, tmp_path):
    bpy = bpy_addon
    legacy = hasattr(bpy.types, "ShaderNodeMixRGB")
    cases = {name: build for name, build in CASES.items() if legacy or name != "mix_rgb_legacy"}
    cycles, warptrace = render_both(bpy, tmp_path, cases, LIGHT_CASES)
    names = list(cases) + list(LIGHT_CASES)
    assert np.all(np.isfinite(cycles)) and np.all(np.isfinite(warptrace))
    assert np.max(cycles) > 0.5, "Cycles rendered the quads black: the grid misses the camera"
    blackbody = [k for k, n in enumerate(names) if "blackbody" in n]
    exact = [k for k in range(len(names)) if k not in blackbody]
    pick = lambda ks: ([names[k] for k in ks], cycles[ks], warptrace[ks])  # noqa: E731
    assert mismatches(*pick(exact), ROUNDING) == {}
    assert mismatches(*pick(blackbody), BLACKBODY) == {}


# -- stand-ins and odd graphs ------------------------------------------------------------------------------------


def exported_materials(bpy, materials: dict, fresh: bool = True):
    """Export a scene (a new one, or the current file's) with one quad more per material; the albedo and
    emission each material exported to (None where its surface is not drawn), and the log's messages."""
    from addon.engine.errors import ErrorLog
    from addon.engine.export import export_scene
    from blend_scenes import builders

    if fresh:
        builders.empty_scene(8, 8)
    if bpy.context.scene.camera is None:
        builders.camera((0.0, 0.0, 10.0), (0.0, 0.0, 0.0))
    quad = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    for k, (name, build) in enumerate(materials.items()):
        mat = bpy.data.materials.new(name)
        mat.diffuse_color = (0.1, 0.2, 0.3, 1.0)
        mat.use_nodes = True
        nt = mat.node_tree
        nt.nodes.clear()
        build(nt)
        builders.mesh_object(name, quad, [(0, 1, 2, 3)], mat, location=(3.0 * k, 0.0, 0.0))
    log = ErrorLog()
    scene = export_scene(bpy.context.evaluated_depsgraph_get(), log)
    drawn = set(scene.triangle_material.tolist())
    out = {}
    for index, name in enumerate(scene.material_names):
        if name in materials:
            out[name] = (scene.material_albedo[index], scene.material_emission[index]) if index in drawn else None
    return out, log.messages


def surface(nt, shader_socket):
    nt.links.new(shader_socket, nt.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])


def bsdf(nt, kind, colour):
    n = nt.nodes.new(kind)
    n.inputs["Color"].default_value = (*colour, 1.0)
    return n.outputs[0]


def glossy_glass(nt):
    mix = node(nt, "ShaderNodeMixShader", {0: 0.25, 1: bsdf(nt, "ShaderNodeBsdfGlossy", (1, 0, 0)),
                                          2: bsdf(nt, "ShaderNodeBsdfGlass", (0, 0, 1))})
    surface(nt, mix.outputs[0])


def missing_image(nt):
    import bpy

    tex = nt.nodes.new("ShaderNodeTexImage")
    image = bpy.data.images.new("missing", 4, 4)
    image.source = "FILE"  # as a saved file whose image has since moved
    image.filepath = "/nonexistent/warptrace-test.png"
    tex.image = image
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(tex.outputs["Color"], d.inputs["Color"])
    surface(nt, d.outputs[0])


def float_image(nt):
    import bpy

    image = bpy.data.images.new("ramp image", 4, 2, float_buffer=True)
    px = np.zeros((2, 4, 4), np.float32)
    px[..., 0] = np.arange(8).reshape(2, 4) / 8.0  # red: mean 3.5 / 8
    px[..., 1] = 0.25
    px[..., 3] = 1.0
    image.pixels.foreach_set(px.ravel())
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = image
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(tex.outputs["Color"], d.inputs["Color"])
    surface(nt, d.outputs[0])


def too_many_reroutes(nt):
    """More reroutes in one path than MAX_DEPTH: cut, the socket's own value."""
    from addon.engine.export.shader_graph import MAX_DEPTH

    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (0.3, 0.3, 0.3, 1)
    out = rgb(nt, (1.0, 0.0, 0.0))
    for _ in range(MAX_DEPTH + 10):
        r = nt.nodes.new("NodeReroute")
        nt.links.new(out, r.inputs[0])
        out = r.outputs[0]
    nt.links.new(out, d.inputs["Color"])
    surface(nt, d.outputs[0])


def too_deep(nt):
    """A chain of 600 Math nodes, far past MAX_DEPTH (and Python's stack): cut, with a warning; the last nodes
    before the cut still add their 0.001 each."""
    out = value(nt, 0.0)
    for _ in range(600):
        out = node(nt, "ShaderNodeMath", {0: out, 1: 0.001}, operation="ADD").outputs[0]
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(out, d.inputs["Color"])
    surface(nt, d.outputs[0])


def transparent(nt):
    surface(nt, bsdf(nt, "ShaderNodeBsdfTransparent", (1, 1, 1)))


def no_output(nt):
    nt.nodes.new("ShaderNodeBsdfDiffuse")


def with_volume(nt):
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(bsdf(nt, "ShaderNodeBsdfDiffuse", (0.4, 0.5, 0.6)), out.inputs["Surface"])
    nt.links.new(nt.nodes.new("ShaderNodeVolumePrincipled").outputs[0], out.inputs["Volume"])


def test_stand_ins_and_odd_graphs_export_with_one_warning_each(bpy_addon):
    bpy = bpy_addon
    cases = {"glossy_glass": glossy_glass, "missing_image": missing_image,
             "float_image": float_image, "too_many_reroutes": too_many_reroutes, "too_deep": too_deep,
             "transparent": transparent, "no_output": no_output, "with_volume": with_volume}
    materials, messages = exported_materials(bpy, cases)

    def said(name, *words):
        lines = [m for m in messages if f"material '{name}'" in m]
        assert len(lines) == 1, f"one warning for '{name}': {messages}"
        assert all(w in lines[0] for w in words), lines[0]

    assert np.allclose(materials["glossy_glass"][0], [0.75, 0.0, 0.25])  # (1 - 0.25) red + 0.25 blue
    said("glossy_glass", "Glossy BSDF", "Glass BSDF", "diffuse")
    assert np.allclose(materials["missing_image"][0], [1.0, 0.0, 1.0]), "a missing image is magenta, as in Cycles"
    said("missing_image", "no image")
    assert np.allclose(materials["float_image"][0], [3.5 / 8.0, 0.25, 0.0], atol=1e-6)
    # Read per hit (its mean is the constant lights are chosen by): nothing stood in, but the quad has no UV map.
    assert not [m for m in messages if "material 'float_image'" in m], messages
    assert any("object 'float_image' lacks a UV map, which its materials read" in m for m in messages), messages
    assert np.allclose(materials["too_many_reroutes"][0], [0.3, 0.3, 0.3])
    said("too_many_reroutes", "cut at")
    assert np.all(np.isfinite(materials["too_deep"][0])) and 0.0 < materials["too_deep"][0][0] < 0.6
    said("too_deep", "cut at")
    assert materials["transparent"] is None, "a wholly transparent surface is not drawn"
    said("transparent", "not drawn")
    assert np.allclose(materials["no_output"][0], 0.0) and np.allclose(materials["no_output"][1], 0.0)
    said("no_output", "no Material Output")
    assert np.allclose(materials["with_volume"][0], [0.4, 0.5, 0.6])
    said("with_volume", "volume shader is not rendered")


def test_group_from_a_library_and_from_a_missing_one(bpy_addon, tmp_path):
    """A node group linked from another .blend folds like a local one; when that file is gone, the material
    still exports (the group's output as if unlinked) and its warning names the library."""
    bpy = bpy_addon
    from blend_scenes import builders

    library = str(tmp_path / "library.blend")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    group = bpy.data.node_groups.new("tint", "ShaderNodeTree")
    group_socket(group, "Color", "OUTPUT", "NodeSocketColor")
    mix = node(group, "ShaderNodeMix", {"Factor_Float": 0.5, "A_Color": (*A, 1), "B_Color": (*B, 1)},
               data_type="RGBA", blend_type="MULTIPLY")
    group.links.new(socket(mix.outputs, "Result_Color"), group.nodes.new("NodeGroupOutput").inputs[0])
    group.use_fake_user = True
    bpy.ops.wm.save_as_mainfile(filepath=library)

    def scene_using_library():
        with bpy.data.libraries.load(library, link=True) as (source, target):
            target.node_groups = ["tint"]
        return bpy.data.node_groups["tint"]

    main = str(tmp_path / "main.blend")
    builders.empty_scene(8, 8)
    linked = scene_using_library()
    assert linked.library is not None

    def build(nt):
        g = nt.nodes.new("ShaderNodeGroup")
        g.node_tree = linked
        diffuse = nt.nodes.new("ShaderNodeBsdfDiffuse")
        diffuse.inputs["Color"].default_value = (0.3, 0.3, 0.3, 1)
        nt.links.new(g.outputs[0], diffuse.inputs["Color"])
        surface(nt, diffuse.outputs[0])

    materials, messages = exported_materials(bpy, {"linked": build}, fresh=False)
    expected = np.array(A) * (0.5 + 0.5 * np.array(B))  # MULTIPLY: A ((1 - t) + t B)
    assert np.allclose(materials["linked"][0], expected, atol=1e-6)
    assert messages == []

    bpy.ops.wm.save_as_mainfile(filepath=main)
    import os

    os.remove(library)
    bpy.ops.wm.open_mainfile(filepath=main)
    from addon.engine.errors import ErrorLog
    from addon.engine.export import export_scene

    log = ErrorLog()
    scene = export_scene(bpy.context.evaluated_depsgraph_get(), log)
    index = scene.material_names.index("linked")
    assert np.all(np.isfinite(scene.material_albedo[index]))
    assert any("material 'linked'" in m and "library.blend" in m for m in log.messages), log.messages


def test_world_and_light_graphs_fold_and_a_light_that_does_not_emit_gives_no_light(bpy_addon):
    """The world's Background fed by an RGB node and a Math strength folds like a material's; a light whose
    node tree holds a Diffuse BSDF gives no light in Cycles, so in warptrace (with a warning)."""
    bpy = bpy_addon
    from addon.engine.errors import ErrorLog
    from addon.engine.export import export_scene
    from blend_scenes import builders

    scene = builders.empty_scene(8, 8)
    builders.camera((0.0, 0.0, 10.0), (0.0, 0.0, 0.0))
    nt = scene.world.node_tree
    background = next(n for n in nt.nodes if n.type == "BACKGROUND")
    nt.links.new(rgb(nt, B), background.inputs["Color"])
    nt.links.new(math_case("MULTIPLY", 0.5, 3.0, 0)(nt), background.inputs["Strength"])
    lamp = bpy.data.lights.new("Dark", "POINT")
    lamp.use_nodes = True
    lt = lamp.node_tree
    out = next(n for n in lt.nodes if n.type == "OUTPUT_LIGHT")
    lt.links.new(bsdf(lt, "ShaderNodeBsdfDiffuse", (1, 1, 1)), out.inputs["Surface"])
    scene.collection.objects.link(bpy.data.objects.new("Dark", lamp))
    log = ErrorLog()
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), log)
    assert np.allclose(exported.world_radiance, np.array(B) * 1.5, atol=1e-6)
    lights = exported.lights
    assert all(np.all(lights.radiance[k] == 0) for k, name in enumerate(lights.names) if name == "Dark")
    assert any("light 'Dark'" in m and "emits nothing" in m for m in log.messages), log.messages
