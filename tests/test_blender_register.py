"""Register, unregister, register again: Blender is left clean and the engine works again."""

from __future__ import annotations

import pytest

pytest.importorskip("bpy")  # and OpenEXR, which comes with it in the environments that have bpy

import numpy as np

from support.blender import render_to_exr

ENGINE = "WARPTRACE"


def engine_registered(bpy) -> bool:
    from addon.engine.render_engine import WarptraceRenderEngine

    return WarptraceRenderEngine.is_registered


def engine_selectable(bpy) -> bool:
    """Whether Render Properties > Render Engine accepts the id (it refuses unknown engines)."""
    render = bpy.context.scene.render
    try:
        render.engine = ENGINE
    except TypeError:
        return False
    return render.engine == ENGINE


def device_drawn(bpy) -> bool:
    """Whether warptrace's Device setting is drawn in Blender's top render panel (appended, as Cycles does)."""
    from addon.engine.ui import draw_device

    return draw_device in getattr(bpy.types.RENDER_PT_context.draw, "_draw_funcs", [])


def panels_listing_engine(bpy):
    """Blender's panels (not ours: those of the add-on's own modules) that list the engine in their
    COMPAT_ENGINES."""
    return [p.__name__ for p in bpy.types.Panel.__subclasses__()
            if ENGINE in getattr(p, "COMPAT_ENGINES", ()) and not p.__module__.startswith("addon.")]


def test_register_unregister_register(bpy_addon, tmp_path):
    bpy = bpy_addon
    import addon

    assert engine_registered(bpy) and engine_selectable(bpy)
    assert "DATA_PT_lens" in panels_listing_engine(bpy), "Blender's camera panel is not shown for the engine"
    shown = panels_listing_engine(bpy)
    for panel in ("EEVEE_MATERIAL_PT_surface", "EEVEE_WORLD_PT_surface", "RENDER_PT_format", "RENDER_PT_output"):
        assert panel in shown, f"Blender's {panel} is not shown for the engine"
    assert "DATA_PT_light" not in shown and "NODE_DATA_PT_light" not in shown, \
        "Blender's type-only Light panel is shown beside warptrace's own (tests/test_blender_conventions.py)"
    assert bpy.types.RENDER_PT_warptrace_sampling.is_registered
    assert device_drawn(bpy), "the Device setting is not under the Render Engine selector"

    addon.unregister()
    assert not device_drawn(bpy), "unregister left the Device setting in Blender's render panel"
    assert not engine_registered(bpy) and not engine_selectable(bpy)
    assert not hasattr(bpy.types.Scene, "warptrace")
    assert panels_listing_engine(bpy) == [], "unregister left the engine in panels' COMPAT_ENGINES"
    assert not hasattr(bpy.types, "RENDER_PT_warptrace_sampling")
    assert not hasattr(bpy.types, "WarptraceRenderSettings")

    addon.register()
    assert engine_registered(bpy) and engine_selectable(bpy)
    from blend_scenes import builders

    scene = builders.empty_scene(4, 4)
    builders.camera((0.0, 0.0, 0.0), (90.0, 0.0, 0.0))
    builders.set_world_colour(scene.world, (0.5, 0.5, 0.5), 1.0)
    assert scene.warptrace.samples == 64, "the settings' defaults are back"
    scene.warptrace.samples = 2
    image = render_to_exr(bpy, str(tmp_path / "again.exr"))
    assert np.allclose(image[..., :3], 0.5)


MISSING_WARP = r"""
import sys
sys.modules["warp"] = None  # as if warp-lang were not installed: every import of it fails
sys.path.insert(0, ROOT)
import bpy
import addon
addon.register()
scene = bpy.context.scene
scene.render.engine = "WARPTRACE"
scene.render.resolution_x = scene.render.resolution_y = 8
try:
    bpy.ops.render.render()
    print("RENDER FINISHED")
except RuntimeError as e:
    print("RENDER ERROR:", e)
"""


def test_missing_warp_is_one_clear_line(tmp_path):
    """Without warp-lang the engine still registers (so '-E WARPTRACE' and the engine menu find it), start-up
    prints one line naming the fix, and a render fails with that line, not with a traceback."""
    import subprocess
    import sys

    from tests.conftest import ROOT

    proc = subprocess.run([sys.executable, "-c", MISSING_WARP.replace("ROOT", repr(ROOT))], capture_output=True,
                          text=True, timeout=300)
    out = proc.stdout + proc.stderr
    fix = "-m pip install warp-lang==1.19.0"
    assert proc.returncode == 0, out
    assert sum(fix in line for line in proc.stderr.splitlines()) == 1, proc.stderr
    assert "RENDER ERROR:" in proc.stdout and fix in proc.stdout, out
    assert "Traceback" not in out and "ModuleNotFoundError" not in out, out
