"""Blender's real window (Debian's blender 3.4 under Xvfb): with Warp Trace as the engine, the Render
Properties tab draws warptrace's panels and the Device setting it adds to Blender's own top panel without a
Python error or a missing property (both are printed, not raised, so this is the one place that sees them;
a deliberate error in draw_device and a misspelt property each fail it)."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from support.stats import z_critical
from support.viewport_gui import addon_environment, run_scenario
from tests.conftest import CORNELL_BLEND, ROOT, missing_cli_piece, run_in_window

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
    log = run_in_window(blender_binary, DRAW_RENDER_TAB, tmp_path)
    assert "WINDOW DRAWN" in log, log
    # A draw function's exception is printed as a traceback; a panel naming a property that is not there, as
    # rna_uiItemR's "property not found".
    assert "Traceback" not in log and "Error: Python" not in log and "property not found" not in log, log


# The Rendered viewport, Material Preview and the material tab's thumbnail, in one run of Blender's window
# (support/viewport_gui.py: a 480 x 270 region looking through the Cornell box's camera). The scenario
# reports what it saw; each test below checks one part of it.

VIEW_SAMPLES = 32
"""Samples the viewport stops at, and the F12 render it is compared with takes (both images then have the
same noise per pixel, so the display transform's curvature biases both alike)."""

VIEWPORT_SCENARIO = r'''
VIEW_SAMPLES = %(samples)d
state = {"ticks": []}


def setup():
    scene = bpy.context.scene
    scene.render.engine = "WARPTRACE"
    scene.warptrace.samples = VIEW_SAMPLES
    space = viewport_area().spaces.active
    space.overlay.show_overlays = False
    space.show_gizmo = False
    space.shading.type = "RENDERED"
    space.region_3d.view_perspective = "CAMERA"
    state["ticks"].append(time.perf_counter())  # from here on, the viewport starts with the next redraw


def loading():
    """While the worker prepares the renderer: what the viewport says, and how often Blender's timers still
    run (a frozen UI would leave long gaps between them)."""
    now = time.perf_counter()
    state["ticks"].append(now)
    view = viewport_module().last_view if viewport_module() else {}
    if view.get("error"):
        raise RuntimeError(view["error"])
    if view.get("stage") not in (None, "Sampling") and view["stage"] not in state.setdefault("stages", []):
        state["stages"].append(view["stage"])
    if view.get("stage") == "Sampling" or now - state["ticks"][0] > 240:
        gaps = np.diff(state["ticks"])
        result("loading", {"stages": state.get("stages", []), "seconds": now - state["ticks"][0],
                           "first_gap": float(gaps[0]) if len(gaps) else 0.0,
                           "longest_later_gap": float(gaps[1:].max()) if len(gaps) > 1 else 0.0})
        return None
    return 0.05


def viewport_done():
    vm = viewport_module()
    if vm is not None and vm.last_view.get("error"):
        raise RuntimeError(vm.last_view["error"])
    return vm is not None and vm.last_view.get("done", False)


def capture_viewport():
    np.save(os.path.join(OUT, "viewport.npy"), region_pixels())
    result("frame", camera_frame())
    result("view", {k: v for k, v in viewport_module().last_view.items()})


def render_f12():
    x0, y0, x1, y1 = camera_frame()
    scene = bpy.context.scene
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = round(x1 - x0), round(y1 - y0), 100
    s = scene.warptrace
    s.samples, s.use_adaptive_sampling, s.time_limit = VIEW_SAMPLES, False, 0.0
    r.image_settings.file_format, r.image_settings.color_mode, r.image_settings.color_depth = "PNG", "RGB", "8"
    r.filepath = os.path.join(OUT, "f12.png")
    r.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(r.filepath)
    w, h = image.size
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    np.save(os.path.join(OUT, "f12.npy"), pixels.reshape(h, w, 4)[..., :3].astype(np.float64))
    result("f12_render", dict(sys.modules["warptrace.engine.final_render"].last_render))


def left_wall_colour():
    """Mean display colour of a patch of the left wall, in the viewport (the frame's left tenth, middle)."""
    x0, y0, x1, y1 = camera_frame()
    pixels = region_pixels(name="edit")
    xs = slice(int(x0 + 0.04 * (x1 - x0)), int(x0 + 0.12 * (x1 - x0)))
    ys = slice(int(y0 + 0.35 * (y1 - y0)), int(y0 + 0.65 * (y1 - y0)))
    return pixels[ys, xs].reshape(-1, 3).mean(axis=0)


def denoise_steps():
    """Viewport Denoise at 4 samples against the same 4 samples without it: the patch of left_wall_colour's."""
    def patch_pixels(name):
        x0, y0, x1, y1 = camera_frame()
        pixels = region_pixels(name=name)
        xs = slice(int(x0 + 0.04 * (x1 - x0)), int(x0 + 0.12 * (x1 - x0)))
        ys = slice(int(y0 + 0.35 * (y1 - y0)), int(y0 + 0.65 * (y1 - y0)))
        return pixels[ys, xs]

    def switch(denoise):
        def step():
            s = bpy.context.scene.warptrace
            s.samples, s.use_preview_denoising = 4, denoise
            bpy.context.scene.update_tag()  # as an edit in the UI tags it, so that the viewport sees the change
            state["restarts_at_switch"] = viewport_module().last_view["restarts"]
            viewport_area().tag_redraw()  # a finished viewport redraws (and sees the settings) when asked
        return step

    def refined():
        view = viewport_module().last_view
        viewport_area().tag_redraw()
        return view["restarts"] > state["restarts_at_switch"] and view.get("done", False)

    def capture(name):
        def step():
            patch = patch_pixels(name)
            # The pixel-to-pixel spread: noise, without the wall's smooth change of brightness across the patch.
            noise = np.diff(patch, axis=1).reshape(-1, 3).std(axis=0) / np.sqrt(2.0)
            result(name, {"mean": patch.reshape(-1, 3).mean(axis=0).tolist(), "noise": noise.tolist(),
                          "denoised": viewport_module().last_view.get("denoised", 0)})
        return step

    return [switch(False), wait_until(refined, 120, "4 samples"), capture("noisy4"),
            switch(True), wait_until(refined, 120, "4 denoised samples"), capture("denoised4"),
            lambda: setattr(bpy.context.scene.warptrace, "use_preview_denoising", False)]


def edit_material():
    before = left_wall_colour()
    material = bpy.data.materials["Red"]
    material.node_tree.nodes["Diffuse BSDF"].inputs["Color"].default_value = (0.05, 0.1, 0.7, 1.0)
    state["edit"] = {"at": time.perf_counter(), "before": before.tolist(),
                     "restarts": viewport_module().last_view["restarts"]}


def see_the_edit():
    edit = state["edit"]
    colour = left_wall_colour()
    elapsed = time.perf_counter() - edit["at"]
    if colour[2] > colour[0] or elapsed > 10:
        view = viewport_module().last_view
        restarted = view["restarts"] > edit["restarts"]
        result("edit", {"seen_after": elapsed, "before": edit["before"], "after": colour.tolist(),
                        "restart_after": view["restarted_at"] - edit["at"] if restarted else None,
                        "reused_geometry": view["reused_geometry"]})
        return None
    return 0.02


def select_left_wall():
    ob = bpy.data.objects["LeftWall"]
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    for area in window().screen.areas:
        area.tag_redraw()


def show_material_tab():
    """The Properties editor on the Material tab (offered once it has redrawn with an active object)."""
    space = next(a for a in window().screen.areas if a.type == "PROPERTIES").spaces.active
    try:
        space.context = "MATERIAL"
    except TypeError:
        return 0.1
    bpy.data.materials["Red"].preview_ensure()
    state["thumb_from"] = time.perf_counter()


def thumbnail_rendered():
    material = bpy.data.materials["Red"]
    module = viewport_module("preview")
    previews = module.previews if module else {"renders": 0}
    icon = np.array(material.preview.icon_pixels_float[:], np.float64).reshape(-1, 4)
    image = np.array(material.preview.image_pixels_float[:], np.float64).reshape(-1, 4)
    elapsed = time.perf_counter() - state["thumb_from"]
    done = previews["renders"] > 0 and (icon[:, :3].max(initial=0) > 0.02 or image[:, :3].max(initial=0) > 0.02)
    if done or elapsed > 120:
        for area in window().screen.areas:
            area.tag_redraw()
        result("thumbnail", {"renders": previews["renders"], "size": previews.get("size"),
                             "preview_samples": module.PREVIEW_SETTINGS["samples"] if module else None,
                             "icon_size": list(material.preview.icon_size),
                             "image_size": list(material.preview.image_size),
                             "icon_mean": icon[:, :3].mean(axis=0).tolist() if len(icon) else None,
                             "image_mean": image[:, :3].mean(axis=0).tolist() if len(image) else None,
                             "seconds": elapsed})
        return None
    for area in window().screen.areas:
        if area.type == "PROPERTIES":
            area.tag_redraw()
    return 0.2


def material_preview():
    viewport_area().spaces.active.shading.type = "MATERIAL"
    state["eevee_from"] = time.perf_counter()
    state["draws_before"] = viewport_module().last_view["draws"]


def material_preview_drawn():
    pixels = region_pixels(name="material_preview")
    x0, y0, x1, y1 = camera_frame()
    def patch(fx0, fx1):
        xs = slice(int(x0 + fx0 * (x1 - x0)), int(x0 + fx1 * (x1 - x0)))
        ys = slice(int(y0 + 0.35 * (y1 - y0)), int(y0 + 0.65 * (y1 - y0)))
        return pixels[ys, xs].reshape(-1, 3).mean(axis=0)
    left, right = patch(0.04, 0.12), patch(0.88, 0.96)
    elapsed = time.perf_counter() - state["eevee_from"]
    # EEVEE compiles the materials' shaders in the background, drawing them grey meanwhile: wait for colour.
    coloured = left[2] - left[0] > 0.05 and right[1] - right[0] > 0.05
    if coloured or elapsed > 120:
        result("material_preview", {"left_wall": left.tolist(), "right_wall": right.tolist(), "seconds": elapsed,
                                    "warptrace_draws": viewport_module().last_view["draws"] - state["draws_before"]})
        return None
    return 0.5


run_steps(make_region_steps() + [setup, loading, wait_until(viewport_done, 240, "the viewport's samples"),
          capture_viewport, render_f12] + denoise_steps() + [edit_material, see_the_edit, select_left_wall,
          show_material_tab, thumbnail_rendered, material_preview, material_preview_drawn])
'''


@pytest.fixture(scope="module")
def viewport_run(tmp_path_factory):
    """One run of the scenario above: (results, the console's text, the folder of its images)."""
    blender = os.environ.get("BLENDER") or shutil.which("blender")
    if not blender:
        missing_cli_piece("no 'blender' binary on PATH (apt-get install blender, or set BLENDER)")
    if not shutil.which("xvfb-run"):
        missing_cli_piece("no xvfb-run for Blender's window (apt-get install xvfb)")
    pythonpath = os.environ.get("WARPTRACE_BLENDER_PYTHONPATH", os.path.join(ROOT, ".blender-py"))
    if not os.path.isdir(os.path.join(pythonpath, "warp")):
        missing_cli_piece(f"no numpy and warp-lang for Blender's Python in {pythonpath} "
                          "(run 'make .blender-py/ready')")
    tmp = tmp_path_factory.mktemp("viewport")
    out = str(tmp / "out")
    # An empty kernel cache and no portable kernels (kernels/portable.py): the viewport compiles its kernels
    # (seconds) while the test watches the UI.
    env = dict(addon_environment(ROOT, str(tmp), pythonpath), WARP_CACHE_PATH=str(tmp / "kernels"),
               WARPTRACE_PORTABLE_KERNELS="")
    results, log = run_scenario(blender, env, CORNELL_BLEND, VIEWPORT_SCENARIO % {"samples": VIEW_SAMPLES}, out,
                                timeout=900)
    assert "error" not in results and "finished" in results, log[-6000:]
    assert "Traceback" not in log, log[-6000:]
    return results, log, out


def test_viewport_says_it_is_loading_kernels_and_blender_stays_responsive(viewport_run):
    results, _, _ = viewport_run
    loading = results["loading"]
    assert any(s.startswith("Loading kernels") for s in loading["stages"]), loading
    # With an empty kernel cache the compile takes 8 to 12 s here; less, and nothing was compiled.
    assert loading["seconds"] > 4.0, f"the kernels were not compiled: {loading}"
    # The scenario's timer asks to run every 50 ms; a redraw may take a frame's update of the viewport besides
    # (about 0.1 s, docs/benchmark-history.md): half a second would be a UI that froze for the compile.
    assert loading["longest_later_gap"] < 0.5, loading
    # Before that, the first view_update imports Warp and the kernels' Python (0.6 s on this VM, up to 1.1 s
    # under load) and exports the scene, on Blender's main thread; a compile there would take seconds more.
    assert loading["first_gap"] < 2.0, loading


def display_noise(image: np.ndarray) -> np.ndarray:
    """(3,) standard deviation of one pixel's display value, from the differences of horizontal neighbours
    (each pixel has its own samples, so they are independent; the image's own edges only make it larger)."""
    return np.sqrt(np.mean(np.diff(image, axis=1) ** 2, axis=(0, 1)) / 2.0)


def grid_means(image: np.ndarray, grid: int = 3) -> np.ndarray:
    """(grid, grid, 3) mean of each cell of a grid over the image."""
    ys = np.linspace(0, image.shape[0], grid + 1).astype(int)
    xs = np.linspace(0, image.shape[1], grid + 1).astype(int)
    return np.array([[image[ys[i]:ys[i + 1], xs[j]:xs[j + 1]].reshape(-1, 3).mean(axis=0) for j in range(grid)]
                     for i in range(grid)])


def test_rendered_viewport_shows_the_cornell_box_as_f12_renders_it(viewport_run):
    results, _, out = viewport_run
    view = results["view"]
    assert view["done"] and view["samples"] == VIEW_SAMPLES and view["frame"] == view["region"] == [480, 270], view
    viewport = np.load(os.path.join(out, "viewport.npy"))
    f12 = np.load(os.path.join(out, "f12.npy"))
    assert results["f12_render"]["samples"] == VIEW_SAMPLES
    # The camera's frame in the region, less a margin of 3 pixels (the frame's edge falls inside a pixel).
    x0, y0, x1, y1 = results["frame"]
    margin = 3
    crop = viewport[int(np.ceil(y0)) + margin:int(y1) - margin, int(np.ceil(x0)) + margin:int(x1) - margin]
    f12 = f12[margin:-margin, margin:-margin]
    assert abs(crop.shape[0] - f12.shape[0]) <= 2 and abs(crop.shape[1] - f12.shape[1]) <= 2, (crop.shape, f12.shape)
    ours, ref = grid_means(crop), grid_means(f12)
    cells = crop.shape[0] * crop.shape[1] / 9
    se = np.sqrt(display_noise(crop) ** 2 + display_noise(f12) ** 2) / np.sqrt(cells)
    # Allowances besides the noise: one 8-bit code value (the viewport's colour transform runs on the GPU,
    # the saved PNG's on the CPU, each rounding to 8 bits), and what a registration error of one pixel
    # between the two grids changes a cell's mean by (the F12 image shifted by a pixel each way).
    shifted = [grid_means(np.roll(f12, s, axis=a)[1:-1, 1:-1]) for a in (0, 1) for s in (-1, 1)]
    registration = np.max([np.abs(s - grid_means(f12[1:-1, 1:-1])) for s in shifted], axis=0)
    tolerance = z_critical(ours.size) * se + 1.0 / 255.0 + registration
    assert np.all(np.abs(ours - ref) <= tolerance), (
        f"viewport cells {ours.round(4).tolist()} against F12 {ref.round(4).tolist()}, tolerance "
        f"{tolerance.round(4).tolist()}")
    band = int(0.08 * crop.shape[1])  # the walls fill the frame's left and right twelfths
    left, right = crop[:, :band].reshape(-1, 3).mean(axis=0), crop[:, -band:].reshape(-1, 3).mean(axis=0)
    assert left[0] > 2 * left[1] and right[1] > right[0], f"the walls are not red and green: {left}, {right}"


def test_a_material_edit_reaches_the_viewport_within_a_second(viewport_run):
    results, _, _ = viewport_run
    edit = results["edit"]
    before, after = np.array(edit["before"]), np.array(edit["after"])
    assert before[0] > before[2] and after[2] > after[0], edit  # red before, blue after
    assert edit["seen_after"] < 1.0, edit
    assert edit["reused_geometry"], "a material edit rebuilt the BVHs"


def test_material_preview_is_drawn_in_colour(viewport_run):
    results, _, _ = viewport_run
    mp = results["material_preview"]
    left, right = np.array(mp["left_wall"]), np.array(mp["right_wall"])
    # EEVEE draws it (Material Preview is EEVEE's, as with Cycles), not warptrace's view_draw ...
    assert mp["warptrace_draws"] == 0, mp
    # ... with the walls lit by its studio light: the left wall is now blue (the edit above), the right one
    # green.
    assert left.max() > 0.05 and left[2] > left[0], mp
    assert right.max() > 0.05 and right[1] > right[0] and right[1] > right[2], mp


def test_the_material_tab_thumbnail_is_rendered_by_warptrace(viewport_run):
    results, log, _ = viewport_run
    thumb = results["thumbnail"]
    assert thumb["renders"] > 0, f"warptrace rendered no thumbnail: {thumb}"
    means = [np.array(m) for m in (thumb["icon_mean"], thumb["image_mean"]) if m]
    drawn = [m for m in means if m.max() > 0.02]
    assert drawn, f"the thumbnails are black: {thumb}"
    assert all(m[2] > m[0] for m in drawn), f"the blue material's thumbnail is not blue: {thumb}"
    # Quietly: Blender prints what an engine reports; a thumbnail's render would report its samples, and the
    # preview scene's floor (material 'FloorHidden', a Checker Texture) the nodes warptrace stands in.
    reports = [line for line in log.splitlines() if "Warp Trace:" in line]
    preview_samples = f"Warp Trace: {thumb['preview_samples']} samples"
    assert not any(preview_samples in line or "FloorHidden" in line for line in reports), reports


def test_viewport_denoise_removes_the_noise(viewport_run):
    """Viewport Denoise (OpenImageDenoise, from pyoidn in Debian's Blender 3.4) on 4 samples: the left wall's
    patch keeps its colour (to 5 %, the display's rounding and the denoiser's small bias) and loses most of its
    noise (the spread from pixel to pixel, at most half of the noisy image's)."""
    results, log, _ = viewport_run
    noisy, denoised = results["noisy4"], results["denoised4"]
    print(f"MEASURED viewport denoise, 4 samples: noise {noisy['noise']} -> {denoised['noise']}")
    assert denoised["denoised"] > noisy["denoised"], "the viewport never denoised"
    assert np.allclose(denoised["mean"], noisy["mean"], rtol=0.05, atol=0.01), (noisy, denoised)
    assert max(denoised["noise"]) < 0.5 * max(noisy["noise"]), (noisy, denoised)

