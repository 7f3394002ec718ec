"""Every difference between the Blender versions warptrace supports (3.4, 5.0, 5.3) lives here, nowhere else.

Facts from ../shared/docs/blender.md, checked against each version's API.
"""

from __future__ import annotations

import bpy

VERSION = bpy.app.version

# Material, light and world panels became EEVEE-only (new names) in 4.2.
_PANELS_4_2 = ("EEVEE_MATERIAL_PT_context_material", "EEVEE_MATERIAL_PT_surface", "DATA_PT_EEVEE_light",
               "DATA_PT_spot", "EEVEE_WORLD_PT_surface")
_PANELS_3_X = ("EEVEE_MATERIAL_PT_context_material", "EEVEE_MATERIAL_PT_surface", "DATA_PT_light",
               "DATA_PT_EEVEE_light", "DATA_PT_spot", "EEVEE_WORLD_PT_surface", "DATA_PT_area")
# Panels of BLENDER_RENDER that make no sense for a path tracer.
EXCLUDED_PANELS = frozenset({"VIEWLAYER_PT_filter", "VIEWLAYER_PT_layer_passes"})


def extra_panel_names() -> tuple[str, ...]:
    """Material, light and world panels to show for our engine besides those marked BLENDER_RENDER."""
    return _PANELS_4_2 if VERSION >= (4, 2, 0) else _PANELS_3_X


def principled_emission_color(node):
    """The Principled BSDF's emission colour socket: 'Emission Color' since 4.0, 'Emission' before."""
    return node.inputs.get("Emission Color") or node.inputs.get("Emission")


def uses_nodes(idblock) -> bool:
    """Whether a material or world is defined by its node tree. ``use_nodes`` is deprecated in 5.0 (node
    trees are always used there) but still readable; 3.4 needs it."""
    if getattr(idblock, "node_tree", None) is None:
        return False
    if VERSION >= (5, 0, 0):
        return True
    return bool(getattr(idblock, "use_nodes", False))


def output_node(node_tree):
    """The active output node that Cycles would use (targets 'CYCLES' or 'ALL')."""
    try:
        return node_tree.get_output_node("CYCLES")
    except (AttributeError, TypeError):  # world trees before they had it; keep the first active output
        for node in node_tree.nodes:
            if node.type in {"OUTPUT_MATERIAL", "OUTPUT_WORLD"} and node.is_active_output:
                return node
    return None


def mesh_loop_triangles(mesh):
    """Triangulated faces of an evaluated mesh (calc_loop_triangles computes them where they are lazy)."""
    mesh.calc_loop_triangles()
    return mesh.loop_triangles


def write_pass(render_pass, pixels) -> None:
    """Copy (H, W, C) float32 pixels into a render pass. Blender 3.4's ``rect.foreach_set`` takes one item
    per pixel (an (N, C) array); 4.x and later take the flat array."""
    channels = pixels.shape[-1]
    if VERSION >= (4, 0, 0):
        render_pass.rect.foreach_set(pixels.reshape(-1))
    else:
        render_pass.rect.foreach_set(pixels.reshape(-1, channels))


# Principled BSDF layers warptrace does not model: (what to call it, socket names 4.0+ then 3.x, value at
# which the layer is absent).
PRINCIPLED_UNMODELLED = (
    ("metallic", ("Metallic",), 0.0),
    ("specular", ("Specular IOR Level", "Specular"), 0.0),
    ("transmission", ("Transmission Weight", "Transmission"), 0.0),
    ("coat", ("Coat Weight", "Clearcoat"), 0.0),
    ("sheen", ("Sheen Weight", "Sheen"), 0.0),
    ("subsurface", ("Subsurface Weight", "Subsurface"), 0.0),
    ("alpha", ("Alpha",), 1.0),
)


def principled_unmodelled_layers(node) -> list[str]:
    """The Principled BSDF's layers that are switched on but not rendered by warptrace, e.g. ['specular 0.5']."""
    found = []
    for label, names, absent in PRINCIPLED_UNMODELLED:
        socket = next((node.inputs[n] for n in names if n in node.inputs), None)
        if socket is None:
            continue
        value = float(socket.default_value)
        if socket.is_linked or abs(value - absent) > 1e-6:
            found.append(f"{label} {'(linked)' if socket.is_linked else round(value, 3)}")
    return found
