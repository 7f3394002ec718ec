"""Kernels compiled before the first render: when Blender's window loads a file whose scene renders with
warptrace, the integrator kernels its final render needs are compiled in a thread of their own, so that F12
finds them ready instead of waiting for Warp's compile (7 s on a 2-core VM, docs/decisions.md, "Cold start").

The scene is exported as a render would export it (on Blender's main thread, from a timer a moment after the
load, so that opening the file is not slowed), on the devices and with the passes ``final_render
.render_kernels`` chooses, and rendered at 8 x 8 pixels, one sample, in the thread: that compiles every module
the render will load (the integrator, and the BVH builders' and the film's kernels), not only the integrator.
A render that needs the kernel this one compiles waits for it (``integrator.path.load_kernels`` runs one load
of each kernel at a time), unless it starts with the package's portable build (kernels/portable.py). Nothing
happens in background mode (a command-line render starts at once, where a compile ahead would only compete with
it) or for other engines.
"""

from __future__ import annotations

import threading
import traceback

import bpy
from bpy.app.handlers import persistent

from .errors import ErrorLog
from .render_engine import missing_warp_message
from .ui import ENGINE_ID

WARM_UP_PIXELS = 8
"""The side of the image the thread renders (one sample) to have every module compiled."""

START_DELAY = 1.0
"""Seconds after a file loads before its scene is exported for the compile."""

def compile_ahead(depsgraph) -> threading.Thread | None:
    """Start compiling the kernels that rendering ``depsgraph``'s scene will need; the thread, or None where
    the scene cannot be exported (its render will say why) or warp-lang is missing."""
    if missing_warp_message() is not None:
        return None
    from ..kernels.render.renderer import Renderer
    from .export import export_scene
    from .final_render import render_kernels

    log = ErrorLog()
    try:
        scene = export_scene(depsgraph, log)
        devices, data_passes, _ = render_kernels(scene, depsgraph, log)
    except Exception:  # the render reports what is wrong with the scene; a compile ahead only fails to help
        traceback.print_exc()
        return None
    scene.width, scene.height = WARM_UP_PIXELS, WARM_UP_PIXELS
    settings = depsgraph.scene_eval.warptrace

    def compile_all():
        try:
            for device in devices:
                with Renderer(scene, device, seed=settings.seed, pattern=settings.sampling_pattern,
                              data_passes=data_passes) as renderer:
                    renderer.add_samples(1)
        except Exception:  # as above: the render will meet the same problem and say it
            traceback.print_exc()

    thread = threading.Thread(target=compile_all, name="warptrace-compile-ahead", daemon=True)
    thread.start()
    return thread


def _compile_for_open_file():
    scene = bpy.context.scene
    if scene is not None and scene.render.engine == ENGINE_ID:
        compile_ahead(bpy.context.evaluated_depsgraph_get())
    return None  # once


@persistent
def compile_after_load(*_args):
    if not bpy.app.background:
        bpy.app.timers.register(_compile_for_open_file, first_interval=START_DELAY)


def register():
    bpy.app.handlers.load_post.append(compile_after_load)


def unregister():
    if compile_after_load in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(compile_after_load)
