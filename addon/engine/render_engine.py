"""The RenderEngine Blender sees (id WARPTRACE). Thin, as Cycles' is: each method forwards to a module.

F12 and thumbnails go to ``final_render`` (``preview`` picks a thumbnail's settings), the Rendered viewport to
``viewport``. These need warp-lang and are imported on the first render or redraw, not at registration,
so that the engine is there even where warp-lang is missing: a render then says, in one line, what to install
and where, instead of Blender's "engine not found" or a traceback at start-up."""

from __future__ import annotations

import importlib.util
import sys
import threading

import bpy

from .interrupt import interrupt_stops
from .passes import register_passes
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
    # Material, light and world thumbnails are rendered by warptrace (render() with is_preview: preview.py).
    bl_use_preview = True
    # Material Preview shading is drawn by EEVEE, as with Cycles; Rendered shading by view_draw below.
    bl_use_eevee_viewport = True
    # False keeps Blender's own shader nodes (Principled BSDF, Diffuse BSDF, Emission) for our materials.
    bl_use_shading_nodes_custom = False
    bl_use_postprocess = True

    def update_render_passes(self, scene=None, renderlayer=None):
        register_passes(self, scene, renderlayer)

    def render(self, depsgraph):
        message = missing_warp_message()
        if message is not None:
            self.report({"ERROR"}, message)
            return
        interrupted = threading.Event()
        try:
            with interrupt_stops(interrupted):  # from before the import: a first one (warp-lang's) takes seconds
                from . import final_render

                final_render.render(self, depsgraph, interrupted)
        except KeyboardInterrupt:  # a Ctrl+C that came before the handler was in place: a cancel all the same
            self.report({"INFO"}, "Warp Trace: cancelled (Ctrl+C)")

    def view_update(self, context, depsgraph):
        message = missing_warp_message()
        if message is not None:
            self.update_stats("", message)
            return
        from . import viewport

        viewport.view_update(self, context, depsgraph)

    def view_draw(self, context, depsgraph):
        if missing_warp_message() is not None:
            return
        from . import viewport

        viewport.view_draw(self, context, depsgraph)

    def __del__(self):
        viewport = sys.modules.get(f"{__package__}.viewport")  # only where a viewport was ever drawn
        if viewport is not None:
            viewport.free(self)


def register():
    bpy.utils.register_class(WarptraceRenderEngine)
    message = missing_warp_message()
    if message is not None:
        print(message, file=sys.stderr)


def unregister():
    bpy.utils.unregister_class(WarptraceRenderEngine)
