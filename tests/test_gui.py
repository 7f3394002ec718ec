"""Blender's real window (Debian's blender 3.4 under Xvfb): with Warp Trace as the engine, the Render
Properties tab draws warptrace's panels and the Device setting it adds to Blender's own top panel without a
Python error or a missing property (both are printed, not raised, so this is the one place that sees them;
a deliberate error in draw_device and a misspelt property each fail it)."""

from __future__ import annotations

import shutil
import subprocess

from tests.conftest import missing_cli_piece

DRAW_RENDER_TAB = r"""
import bpy, addon_utils
addon_utils.enable("warptrace", default_set=True)
bpy.context.scene.render.engine = "WARPTRACE"
for area in bpy.context.screen.areas:
    if area.type == "PROPERTIES":
        area.spaces.active.context = "RENDER"
state = {"ticks": 0}
def tick():
    state["ticks"] += 1
    for area in bpy.context.screen.areas:
        area.tag_redraw()
    bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=1)
    if state["ticks"] < 4:
        return 0.3
    print("WINDOW DRAWN", flush=True)
    bpy.ops.wm.quit_blender()
bpy.app.timers.register(tick, first_interval=1.0)
"""


def test_render_tab_draws_without_errors(blender_binary, tmp_path):
    xvfb = shutil.which("xvfb-run")
    if not xvfb:
        missing_cli_piece("no xvfb-run for Blender's window (apt-get install xvfb)")
    script = tmp_path / "draw.py"
    script.write_text(DRAW_RENDER_TAB)
    proc = subprocess.run([xvfb, "-a", "-s", "-screen 0 1280x800x24", blender_binary.path, "--factory-startup",
                           "--python-use-system-env", "--python", str(script)], env=blender_binary.env,
                          capture_output=True, text=True, timeout=180)
    log = proc.stdout + proc.stderr
    assert "WINDOW DRAWN" in log, log
    # A draw function's exception is printed as a traceback; a panel naming a property that is not there, as
    # rna_uiItemR's "property not found".
    assert "Traceback" not in log and "Error: Python" not in log and "property not found" not in log, log
