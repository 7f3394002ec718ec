"""Blender's real window for the viewport's tests and benchmark: Debian's blender 3.4 under Xvfb, driven by a
scenario of timer steps that runs inside it, with a 3D view whose region is REGION pixels (the window's other
3D views turned into text editors), and screenshots of that region read back as display values.

A scenario is Python source run inside Blender after :data:`IN_BLENDER` (whose helpers it uses); it calls
``run_steps([...])`` with functions that each return None when done (the next one runs) or the seconds after
which to call it again, and reports with ``result(name, value)``, which :func:`run_scenario` collects.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import zlib

import numpy as np

WINDOW = (720, 480)
"""Blender's window: small, since under Xvfb each redraw swaps the whole window in software (a 1280 x 800
window costs about 45 ms a swap on the 2-core VM, docs/benchmark-history.md)."""
REGION = (480, 270)

IN_BLENDER = r'''
import json, os, sys, time, traceback
import bpy
import numpy as np

REGION = (%(region_w)d, %(region_h)d)
OUT = %(out)r


def result(name, value):
    print("RESULT " + json.dumps({name: value}), flush=True)


def window():
    return bpy.context.window_manager.windows[0]


def view3d_areas():
    return [a for a in window().screen.areas if a.type == "VIEW_3D"]


def viewport_area():
    """The 3D view made by make_region (the lowest, leftmost one)."""
    return min(view3d_areas(), key=lambda a: (a.x, a.y))


def window_region(area):
    return next(r for r in area.regions if r.type == "WINDOW")


def viewport_module(name="viewport"):
    return sys.modules.get("warptrace.engine." + name)


def make_region_steps():
    """Steps that split the first 3D view until one's region is REGION, and make the others text editors
    (the split's factor is the region's size less half a pixel: Blender rounds the split line)."""
    def hide_and_split_vertically():
        area = view3d_areas()[0]
        space = area.spaces.active
        for attr in ("show_region_header", "show_region_toolbar", "show_region_ui", "show_region_tool_header"):
            setattr(space, attr, False)
        with bpy.context.temp_override(window=window(), area=area):
            bpy.ops.screen.area_split(direction="VERTICAL", factor=(REGION[0] - 0.5) / area.width)
    def split_horizontally():
        area = viewport_area()
        if area.width != REGION[0] or area.height == 0:  # the vertical split is not laid out yet
            return 0.1
        with bpy.context.temp_override(window=window(), area=area):
            bpy.ops.screen.area_split(direction="HORIZONTAL", factor=(REGION[1] - 0.5) / area.height)
    def others_to_text():
        target = viewport_area()
        if target.height != REGION[1]:
            return 0.1
        for a in view3d_areas():
            if a != target:
                a.type = "TEXT_EDITOR"
        r = window_region(target)
        result("region", [r.width, r.height])
    return [hide_and_split_vertically, split_horizontally, others_to_text]


def region_pixels(area=None, name="shot"):
    """(h, w, 3) float64 display values in [0, 1] of the 3D view's region as the window shows it (a screenshot
    of the window, cropped), row 0 at the bottom."""
    area = area or viewport_area()
    region = window_region(area)
    path = os.path.join(OUT, name + ".png")
    with bpy.context.temp_override(window=window()):
        bpy.ops.screen.screenshot(filepath=path)
    image = bpy.data.images.load(path)
    w, h = image.size
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    pixels = pixels.reshape(h, w, 4)
    return pixels[region.y:region.y + region.height, region.x:region.x + region.width, :3].astype(np.float64)


def camera_frame(area=None):
    """(x0, y0, x1, y1) region pixels of the scene camera's frame in the 3D view."""
    from bpy_extras.view3d_utils import location_3d_to_region_2d
    area = area or viewport_area()
    scene = bpy.context.scene
    cam = scene.camera
    corners = [cam.matrix_world @ v for v in cam.data.view_frame(scene=scene)]
    pts = np.array([location_3d_to_region_2d(window_region(area), area.spaces.active.region_3d, p)[:]
                    for p in corners])
    return [float(pts[:, 0].min()), float(pts[:, 1].min()), float(pts[:, 0].max()), float(pts[:, 1].max())]


def wait_until(condition, timeout, what, interval=0.1):
    """A step that waits until condition() is true, or fails after timeout seconds."""
    state = {}
    def step():
        start = state.setdefault("start", time.perf_counter())
        if condition():
            return None
        if time.perf_counter() - start > timeout:
            raise TimeoutError(f"waited {timeout} s for {what}")
        return interval
    return step


def run_steps(steps):
    """Run the steps one after another from Blender's timers (each in a tick of its own, so that Blender
    redraws between them), then quit; an exception is reported as the result 'error' (with its traceback on
    the console) and quits too."""
    state = {"i": 0}
    def tick():
        try:
            if state["i"] < len(steps):
                wait = steps[state["i"]]()
                if wait is not None:
                    return wait
                state["i"] += 1
                return 0.05
            result("finished", True)
        except Exception as e:
            traceback.print_exc()
            result("error", f"step {state['i']}: {type(e).__name__}: {e}")
        bpy.ops.wm.quit_blender()
        return None
    bpy.app.timers.register(tick, first_interval=0.5)


import addon_utils
addon_utils.enable("warptrace", default_set=False)
'''


def addon_environment(root: str, folder: str, pythonpath: str) -> dict:
    """The environment Blender runs in with warptrace (the checkout at ``root``) as a user add-on under
    ``folder``, and ``pythonpath`` (numpy and warp-lang for Blender's own Python) on PYTHONPATH."""
    addons = os.path.join(folder, "scripts", "addons")
    os.makedirs(addons, exist_ok=True)
    link = os.path.join(addons, "warptrace")
    if not os.path.lexists(link):
        os.symlink(os.path.join(root, "addon"), link)
    return dict(os.environ, BLENDER_USER_SCRIPTS=os.path.join(folder, "scripts"), PYTHONPATH=pythonpath,
                PYTHONUNBUFFERED="1")


def run_scenario(blender: str, env: dict, blend: str, scenario: str, out_dir: str,
                 timeout: float = 300) -> tuple[dict, str]:
    """Run ``scenario`` (source, after IN_BLENDER) in Blender's window under Xvfb with ``blend`` open; returns
    its results and the console's text. Screenshots go to ``out_dir``."""
    xvfb = shutil.which("xvfb-run")
    if xvfb is None:
        raise FileNotFoundError("xvfb-run (apt-get install xvfb)")
    os.makedirs(out_dir, exist_ok=True)
    script = os.path.join(out_dir, "scenario.py")
    with open(script, "w") as f:
        f.write(IN_BLENDER % {"region_w": REGION[0], "region_h": REGION[1], "out": out_dir} + scenario)
    cmd = [xvfb, "-a", "-s", "-screen 0 1280x800x24", blender, "--factory-startup", "-p", "0", "0",
           str(WINDOW[0]), str(WINDOW[1]), blend, "--python-use-system-env", "--python", script]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    log = proc.stdout + proc.stderr
    results = {}
    for line in log.splitlines():
        if line.startswith("RESULT "):
            results.update(json.loads(line[len("RESULT "):]))
    return results, log


def write_png(path: str, rgb: np.ndarray) -> int:
    """Write (h, w, 3) display values in [0, 1], row 0 at the bottom, as an 8-bit RGB PNG, each row with the
    filter of the five of the PNG specification that leaves it the smallest sum of absolute differences (the
    specification's suggested heuristic: noisy renders compress to about two thirds of Blender's own PNG);
    returns the file's size."""
    h, w, _ = rgb.shape
    x = np.clip(np.round(rgb * 255.0), 0, 255).astype(np.int16)[::-1].reshape(h, w * 3)
    a, b, c = np.zeros_like(x), np.zeros_like(x), np.zeros_like(x)
    a[:, 3:], b[1:], c[1:, 3:] = x[:, :-3], x[:-1], x[:-1, :-3]  # left, up and up-left neighbours
    p = a + b - c
    pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
    paeth = np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))
    filtered = np.stack([x, x - a, x - b, x - (a + b) // 2, x - paeth]) % 256  # None, Sub, Up, Average, Paeth
    signed = np.where(filtered > 127, 256 - filtered, filtered).sum(axis=2)
    best = np.argmin(signed, axis=0)
    rows = np.concatenate([best[:, None], filtered[best, np.arange(h)]], axis=1).astype(np.uint8)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(rows.tobytes(), 9)) + chunk(b"IEND", b""))
    with open(path, "wb") as f:
        f.write(png)
    return len(png)
