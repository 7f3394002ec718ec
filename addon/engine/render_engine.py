"""The RenderEngine Blender sees (id WARPTRACE). Thin, as Cycles' is: each method forwards to a module.

The renderer (``final_render``, which needs warp-lang) is imported on the first render, not at registration,
so that the engine is there even where warp-lang is missing: a render then says, in one line, what to install
and where, instead of Blender's "engine not found" or a traceback at start-up."""

from __future__ import annotations

import importlib.util
import sys

import bpy

from .ui import ENGINE_ID

WARP_REQUIREMENT = "warp-lang==1.19.0"
"""The warp-lang that warptrace is tested with (requirements.txt pins the same)."""


def missing_warp_message() -> str | None:
    """One line naming the fix where Blender's Python cannot import warp-lang; None where it can."""
    try:
        found = importlib.util.find_spec("warp") is not None
    except (ImportError, ValueError):
        found = False
    if found:
        return None
    return (f"Warp Trace needs {WARP_REQUIREMENT}, which Blender's Python ({sys.executable}) cannot import: "
            f"install it with '{sys.executable} -m pip install {WARP_REQUIREMENT}', or start Blender with a "
            "folder that holds it (and numpy) on PYTHONPATH (README: Install into Blender)")


class WarptraceRenderEngine(bpy.types.RenderEngine):
    bl_idname = ENGINE_ID
    bl_label = "Warp Trace"
    bl_use_preview = False
    # False keeps Blender's own shader nodes (Principled BSDF, Diffuse BSDF, Emission) for our materials.
    bl_use_shading_nodes_custom = False
    bl_use_postprocess = True

    def render(self, depsgraph):
        message = missing_warp_message()
        if message is not None:
            self.report({"ERROR"}, message)
            return
        from . import final_render

        final_render.render(self, depsgraph)


def register():
    bpy.utils.register_class(WarptraceRenderEngine)
    message = missing_warp_message()
    if message is not None:
        print(message, file=sys.stderr)


def unregister():
    bpy.utils.unregister_class(WarptraceRenderEngine)
