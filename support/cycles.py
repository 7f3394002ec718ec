"""Cycles set up to render the same expected image as warptrace (../shared/docs/accuracy.md, "Fair comparison
with Cycles"): for the references (tools/render_cycles_reference.py) and the benchmark (benchmarks/bench.py)."""

from __future__ import annotations

import bpy  # (before addon_utils, which bpy puts on the path)
import addon_utils


def configure_cycles(scene, samples: int, bounces: int, seed: int, pixel_filter: str = "BLACKMAN_HARRIS",
                     filter_width: float = 1.5) -> None:
    """Cycles settings that give the same expected image as warptrace with ``bounces`` bounces, counted as
    Cycles and warptrace's Max Bounces count them (0: direct light only; addon.engine.properties.effective_bounces
    of a scene's settings). Every kind's limit is set to it, so that what warptrace draws as diffuse (stand-ins
    for glossy or transmissive shaders) ends where Cycles' path does."""
    addon_utils.enable("cycles", default_set=True)
    scene.render.engine = "CYCLES"
    settings = {
        "device": "CPU", "samples": samples, "seed": seed, "use_animated_seed": False,
        "use_adaptive_sampling": False, "use_denoising": False,
        "sample_clamp_direct": 0.0, "sample_clamp_indirect": 0.0,
        "pixel_filter_type": pixel_filter, "filter_width": filter_width,
        "max_bounces": bounces, "diffuse_bounces": bounces, "glossy_bounces": bounces,
        "transmission_bounces": bounces, "transparent_max_bounces": bounces, "volume_bounces": 0,
        "caustics_reflective": True, "caustics_refractive": True, "blur_glossy": 0.0,
    }
    for name, value in settings.items():
        setattr(scene.cycles, name, value)


def use_diffuse_stand_ins() -> int:
    """Replace, in every material of the open file, each shader that warptrace draws as a diffuse stand-in
    (addon/engine/export/shader_graph.py: STAND_IN_BSDFS, and the Principled BSDF's layers in
    compat.PRINCIPLED_UNMODELLED) by what warptrace draws: a Diffuse BSDF fed by the same Color, the
    Principled layers set to their off value. Cycles then renders the model warptrace renders, so a reference
    compares the graph and not the BSDF. Returns the number of shaders replaced."""
    from addon.engine import compat
    from addon.engine.export.shader_graph import STAND_IN_BSDFS

    replaced = 0
    trees = [m.node_tree for m in bpy.data.materials if m.node_tree is not None]
    trees += [g for g in bpy.data.node_groups if g.bl_idname == "ShaderNodeTree" and g.library is None]
    for tree in trees:
        for node in list(tree.nodes):
            if node.type == "BSDF_PRINCIPLED":
                for layer, names, absent in compat.PRINCIPLED_UNMODELLED:
                    name = next((n for n in names if n in node.inputs), None)
                    if layer != "alpha" and name is not None and node.inputs[name].default_value != absent:
                        node.inputs[name].default_value = absent
                        replaced += 1
                continue
            if node.type not in STAND_IN_BSDFS:
                continue
            diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
            colour = node.inputs.get("Color") or node.inputs.get("Base Color")
            if colour is not None:
                diffuse.inputs["Color"].default_value = colour.default_value
                for link in colour.links:
                    tree.links.new(link.from_socket, diffuse.inputs["Color"])
            for link in list(node.outputs[0].links):
                tree.links.new(diffuse.outputs[0], link.to_socket)
            tree.nodes.remove(node)
            replaced += 1
    return replaced
