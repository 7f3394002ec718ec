"""The RenderEngine Blender sees (id WARPTRACE). Thin, as Cycles' is: each method forwards to a module."""

from __future__ import annotations

import bpy

from . import final_render
from .ui import ENGINE_ID


class WarptraceRenderEngine(bpy.types.RenderEngine):
    bl_idname = ENGINE_ID
    bl_label = "Warp Trace"
    bl_use_preview = False
    # False keeps Blender's own shader nodes (Principled BSDF, Diffuse BSDF, Emission) for our materials.
    bl_use_shading_nodes_custom = False
    bl_use_postprocess = True

    def render(self, depsgraph):
        final_render.render(self, depsgraph)


def register():
    bpy.utils.register_class(WarptraceRenderEngine)


def unregister():
    bpy.utils.unregister_class(WarptraceRenderEngine)
