"""Cycles' conventions (issue 21, item 4): Max Bounces and Diffuse Bounces mean what they mean in Cycles (checked
against the closed furnace's exact answer and against Cycles itself, and on the Cornell box at both renderers'
defaults), an older file keeps its look (addon/engine/versioning.py), and the panels are Cycles' (order,
labels, sub-panels), with EEVEE's light panels hidden."""

from __future__ import annotations

import os

import pytest

pytest.importorskip("bpy")

import numpy as np  # noqa: E402

from support.blender import render_to_exr  # noqa: E402
from support.stats import assert_agrees, z_critical  # noqa: E402
from tests.conftest import CORNELL_BLEND, ROOT, run_in_window  # noqa: E402

pytestmark = pytest.mark.usefixtures("bpy_addon")

ALBEDO, EMISSION = 0.8, 1.0
"""The furnace's: a high albedo, so that one bounce more or fewer changes the answer by ρ^(B+2) Le, 0.26 at B = 4."""

BOUNCE_CASES = [(0, 0), (1, 1), (3, 3), (12, 2), (2, 12)]
"""(Total, Diffuse): Cycles' B = 0, 1, 3 with both limits at B, and each limit the smaller one once."""

FURNACE_TESTS = 3 * len(BOUNCE_CASES) + 1
"""z-tests in this file's furnace family: warptrace and Cycles against the answer and against each other for each
case, and the version-0 file."""


def furnace_answer(bounces: int) -> float:
    """A closed furnace's radiance with Cycles' Max Bounces B: the camera's hit emits Le and B + 1 reflections
    follow (B = 0 is direct light), Le (1 - ρ^(B+2)) / (1 - ρ) (../shared/docs/accuracy.md with N = B + 1)."""
    return EMISSION * (1.0 - ALBEDO ** (bounces + 2)) / (1.0 - ALBEDO)


def furnace(bpy):
    """The camera inside a closed sphere of albedo ρ that emits Le everywhere; a 1-pixel box filter in both
    renderers, so that each pixel is an independent estimate of the same value."""
    from blend_scenes import builders

    scene = builders.empty_scene(16, 16)
    mat = builders.material("Furnace", "principled", (ALBEDO,) * 3, strength=EMISSION, emission=(1.0, 1.0, 1.0))
    builders.uv_sphere_object("Sphere", 2.0, mat, inward=True)
    builders.camera((0.0, 0.0, 0.0), (90.0, 0.0, 0.0))
    scene.warptrace.pixel_filter_type, scene.warptrace.filter_width = "BOX", 1.0
    scene.warptrace.use_adaptive_sampling = False
    return scene


def mean_and_error(image: np.ndarray) -> tuple[float, float]:
    """The furnace image's mean and its standard error from the spread of its pixels (every pixel estimates the
    same value independently; Cycles' blue-noise patterns anti-correlate pixels, which only widens the bound)."""
    grey = image[..., :3].mean(axis=2).ravel().astype(np.float64)
    return float(grey.mean()), float(grey.std(ddof=1) / np.sqrt(grey.size))


def test_bounce_settings_are_cycles(bpy_addon):
    """Names, defaults and limits of Max Bounces and Diffuse Bounces are Cycles' own (read from Cycles' RNA)."""
    bpy = bpy_addon
    ours = bpy.types.Scene.bl_rna.properties["warptrace"].fixed_type.properties
    cycles = bpy.types.Scene.bl_rna.properties["cycles"].fixed_type.properties
    for name in ("max_bounces", "diffuse_bounces"):
        a, b = ours[name], cycles[name]
        assert (a.name, a.default, a.hard_min, a.hard_max) == (b.name, b.default, b.hard_min, b.hard_max), name


@pytest.mark.parametrize("total, diffuse", BOUNCE_CASES)
def test_furnace_bounces_as_cycles(bpy_addon, tmp_path, total, diffuse):
    """warptrace with Max Bounces (Total, Diffuse) renders the furnace's answer for min(Total, Diffuse)
    bounces, and so does Cycles with the same two settings."""
    from addon.engine.properties import kernel_bounces
    from support.cycles import configure_cycles

    bpy = bpy_addon
    scene = furnace(bpy)
    settings = scene.warptrace
    settings.samples, settings.max_bounces, settings.diffuse_bounces = 64, total, diffuse
    assert kernel_bounces(settings) == min(total, diffuse) + 1
    ours = mean_and_error(render_to_exr(bpy, str(tmp_path / "warptrace.exr")))
    configure_cycles(scene, samples=64, bounces=total, seed=1, pixel_filter="BOX", filter_width=1.0)
    scene.cycles.diffuse_bounces = diffuse
    theirs = mean_and_error(render_to_exr(bpy, str(tmp_path / "cycles.exr"), engine="CYCLES"))
    expected = furnace_answer(min(total, diffuse))
    # Each estimate within the Bonferroni-corrected bound of its own standard error (family: FURNACE_TESTS).
    crit = z_critical(FURNACE_TESTS)
    z_ours = (ours[0] - expected) / ours[1]
    z_cycles = (theirs[0] - expected) / theirs[1]
    z_pair = (ours[0] - theirs[0]) / np.hypot(ours[1], theirs[1])
    print(f"\nMEASURED furnace Total {total} Diffuse {diffuse}: answer {expected:.4f}, warptrace "
          f"{ours[0]:.4f} ± {ours[1]:.4f} (z {z_ours:+.2f}), Cycles {theirs[0]:.4f} ± {theirs[1]:.4f} "
          f"(z {z_cycles:+.2f}), warptrace - Cycles z {z_pair:+.2f}")
    assert abs(z_cycles) < crit, f"Cycles' furnace is not the answer for {min(total, diffuse)} bounces"
    assert abs(z_ours) < crit, f"warptrace's furnace is not the answer for {min(total, diffuse)} bounces"
    assert abs(z_pair) < crit, "warptrace and Cycles differ"


def test_cornell_box_at_defaults_as_cycles_at_defaults(bpy_addon, tmp_path):
    """A Cycles-made scene renders as Cycles' defaults render it: the Cornell box with warptrace's Max Bounces
    at their defaults (12 and 4) against Cycles with its own (every bounce limit reset)."""
    from addon.engine.properties import kernel_bounces
    from support.cycles import configure_cycles

    bpy = bpy_addon
    bpy.ops.wm.open_mainfile(filepath=CORNELL_BLEND)
    scene = bpy.context.scene
    scene.render.resolution_percentage = 25
    settings = scene.warptrace
    for name in ("max_bounces", "diffuse_bounces"):
        settings.property_unset(name)
    assert kernel_bounces(settings) == 5
    settings.samples, settings.seed, settings.use_adaptive_sampling = 256, 11, False
    ours = render_to_exr(bpy, str(tmp_path / "warptrace.exr"))[..., :3]
    configure_cycles(scene, samples=256, bounces=0, seed=2, pixel_filter=settings.pixel_filter_type,
                     filter_width=settings.filter_width)
    for name in ("max_bounces", "diffuse_bounces", "glossy_bounces", "transmission_bounces",
                 "transparent_max_bounces", "volume_bounces"):
        scene.cycles.property_unset(name)
    assert (scene.cycles.max_bounces, scene.cycles.diffuse_bounces) == (12, 4)
    theirs = render_to_exr(bpy, str(tmp_path / "cycles.exr"), engine="CYCLES")[..., :3]
    z = assert_agrees(ours, theirs, grid=4, what="Cornell box at defaults vs Cycles at defaults")
    rel = ours.mean(axis=(0, 1)) / theirs.mean(axis=(0, 1)) - 1
    print(f"\nMEASURED Cornell box at defaults: image mean {np.round(rel * 100, 2).tolist()} % vs Cycles, "
          f"largest region |z| {max(np.abs(v).max() for v in z.values()):.2f}")


V0_FILE = os.path.join(ROOT, "blend_scenes", "hard", "settings_v0_furnace.blend")


def test_file_of_version_0_keeps_its_look(bpy_addon, tmp_path):
    """The furnace as warptrace saved it with Max Bounces 3 when that meant three reflections
    (blend_scenes/hard/build_settings_v0.py): on load it is Cycles' 2 with Diffuse at its maximum, the kernel
    makes the same 3 reflections, and the image is the old answer, Le (1 - ρ^4) / (1 - ρ). Saved again and
    loaded, it is not converted twice."""
    from addon.engine.properties import MAX_BOUNCES, SETTINGS_VERSION, kernel_bounces
    from blend_scenes.hard.build_settings_v0 import ALBEDO as V0_ALBEDO, EMISSION as V0_EMISSION, OLD_MAX_BOUNCES

    bpy = bpy_addon
    bpy.ops.wm.open_mainfile(filepath=V0_FILE)
    settings = bpy.context.scene.warptrace
    assert (settings.max_bounces, settings.diffuse_bounces, settings.settings_version) == \
        (OLD_MAX_BOUNCES - 1, MAX_BOUNCES, SETTINGS_VERSION)
    assert kernel_bounces(settings) == OLD_MAX_BOUNCES
    settings.use_adaptive_sampling = False
    settings.pixel_filter_type, settings.filter_width = "BOX", 1.0
    mean, error = mean_and_error(render_to_exr(bpy, str(tmp_path / "v0.exr")))
    expected = V0_EMISSION * (1.0 - V0_ALBEDO ** (OLD_MAX_BOUNCES + 1)) / (1.0 - V0_ALBEDO)
    print(f"\nMEASURED version-0 furnace: {mean:.4f} ± {error:.4f}, the old answer {expected:.4f}")
    # Bonferroni-corrected bound of the image's own standard error (family: FURNACE_TESTS).
    assert abs(mean - expected) < z_critical(FURNACE_TESTS) * error

    resaved = str(tmp_path / "resaved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=resaved)
    bpy.ops.wm.open_mainfile(filepath=resaved)
    assert kernel_bounces(bpy.context.scene.warptrace) == OLD_MAX_BOUNCES, "a saved file was converted again"


def test_new_and_cycles_made_files_keep_cycles_defaults(bpy_addon, tmp_path):
    """Only files an older warptrace saved are converted: a new scene that renders with warptrace, saved and
    loaded, and a file made for Cycles (no warptrace setting stored) both keep the defaults, 12 and 4."""
    from blend_scenes import builders

    bpy = bpy_addon
    builders.empty_scene(4, 4)
    bpy.data.scenes.new("Made in the session")
    for scene in bpy.data.scenes:
        scene.render.engine = "WARPTRACE"
    path = str(tmp_path / "new.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    builders.empty_scene(4, 4)
    bpy.context.scene.render.engine = "CYCLES"
    cycles_path = str(tmp_path / "cycles_made.blend")
    bpy.ops.wm.save_as_mainfile(filepath=cycles_path)
    for file, scenes in ((path, 2), (cycles_path, 1)):
        bpy.ops.wm.open_mainfile(filepath=file)
        assert len(bpy.data.scenes) == scenes
        for scene in bpy.data.scenes:
            assert (scene.warptrace.max_bounces, scene.warptrace.diffuse_bounces) == (12, 4), (file, scene.name)


def cycles_counterpart(name: str) -> str:
    """The Cycles panel a warptrace panel stands for: RENDER_PT_warptrace_<x> is CYCLES_RENDER_PT_<x>,
    DATA_PT_warptrace_light[_<x>] is CYCLES_LIGHT_PT_light (CYCLES_LIGHT_PT_<x>)."""
    if name == "DATA_PT_warptrace_light":
        return "CYCLES_LIGHT_PT_light"
    return name.replace("RENDER_PT_warptrace_", "CYCLES_RENDER_PT_").replace("DATA_PT_warptrace_light_",
                                                                           "CYCLES_LIGHT_PT_")


def test_panels_are_cycles_panels(bpy_addon):
    """Each of warptrace's panels stands for one of Cycles' (registered by Cycles in this Blender): the same
    label, the parent that Cycles' counterpart has, closed by default where Cycles' is, and in Cycles' order."""
    import sys

    from addon.engine.ui import PANELS

    bpy = bpy_addon
    cycles_classes = [c.__name__ for c in sys.modules["cycles.ui"].classes]
    for panel in PANELS:
        theirs = getattr(bpy.types, cycles_counterpart(panel.__name__), None)
        assert theirs is not None, f"{panel.__name__}: Cycles has no {cycles_counterpart(panel.__name__)}"
        assert panel.bl_label == theirs.bl_label, panel.__name__
        assert panel.bl_context == getattr(theirs, "bl_context", None), panel.__name__
        parent = getattr(panel, "bl_parent_id", "")
        assert (cycles_counterpart(parent) if parent else "") == getattr(theirs, "bl_parent_id", ""), panel.__name__
        closed = "DEFAULT_CLOSED" in getattr(panel, "bl_options", set())
        assert closed == ("DEFAULT_CLOSED" in getattr(theirs, "bl_options", set())), panel.__name__
    order = [cycles_classes.index(cycles_counterpart(p.__name__)) for p in PANELS]
    assert order == sorted(order), "warptrace registers its panels in another order than Cycles"


def test_one_light_panel_and_no_eevee_one(bpy_addon):
    """For a light, warptrace shows its own Light panel (and Cycles' Settings and Beam Shape) and none of
    Blender's: not EEVEE's (3.4's has EEVEE's Diffuse, Specular and Volume factors, which do nothing here) and
    not the BLENDER_RENDER one that repeats the type (nor its node-editor copy)."""
    bpy = bpy_addon
    shown = [p for p in bpy.types.Panel.__subclasses__()
             if "WARPTRACE" in getattr(p, "COMPAT_ENGINES", ()) and getattr(p, "bl_context", "") == "data"]
    light_panels = [p.__name__ for p in shown if p.bl_label == "Light"]
    assert light_panels == ["DATA_PT_warptrace_light"], light_panels
    eevee = [p.__name__ for p in shown if "EEVEE" in p.__name__]
    assert not eevee, eevee


DRAW_LIGHT_TAB = r"""
import bpy, addon_utils
addon_utils.enable("warptrace", default_set=True)
scene = bpy.context.scene
scene.render.engine = "WARPTRACE"
light = bpy.data.objects["Light"]
bpy.context.view_layer.objects.active = light
for area in bpy.context.screen.areas:
    if area.type == "PROPERTIES":
        area.spaces.active.context = "DATA"
TYPES = ["POINT", "SPOT", "SUN", "AREA"]
state = {"ticks": 0}
def tick():
    i = state["ticks"] // 2
    if i < len(TYPES):
        light.data.type = TYPES[i]
        if state["ticks"] % 2 == 1:
            area = next(a for a in bpy.context.screen.areas if a.type == "PROPERTIES")
            region = next(r for r in area.regions if r.type == "WINDOW")
            with bpy.context.temp_override(area=area, region=region, space_data=area.spaces.active):
                shown = sorted(p.__name__ for p in bpy.types.Panel.__subclasses__()
                               if getattr(p, "bl_context", "") == "data" and getattr(p, "bl_space_type", "") ==
                               "PROPERTIES" and not getattr(p, "bl_parent_id", "")
                               and getattr(p, "COMPAT_ENGINES", None) is not None and p.poll(bpy.context))
            print("SHOWN", TYPES[i], ",".join(shown), flush=True)
        state["ticks"] += 1
        for area in bpy.context.screen.areas:
            area.tag_redraw()
        bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=1)
        return 0.3
    print("WINDOW DRAWN", flush=True)
    bpy.ops.wm.quit_blender()
bpy.app.timers.register(tick, first_interval=1.0)
"""


def test_light_tab_draws_in_blender_34(blender_binary, tmp_path):
    """Blender 3.4's window, the default scene's light as each type of light: the Object Data tab draws
    warptrace's light panels without a Python error or a missing property, and the top-level panels shown are
    Blender's generic ones and warptrace's, never EEVEE's Light panel with its factors (nor a second Light)."""
    log = run_in_window(blender_binary, DRAW_LIGHT_TAB, tmp_path)
    assert "WINDOW DRAWN" in log, log
    assert "Traceback" not in log and "Error: Python" not in log and "property not found" not in log, log
    shown = {line.split()[1]: line.split()[2].split(",") for line in log.splitlines() if line.startswith("SHOWN ")}
    assert sorted(shown) == ["AREA", "POINT", "SPOT", "SUN"], log
    for kind, panels in shown.items():
        assert "DATA_PT_warptrace_light" in panels, (kind, panels)
        assert not [p for p in panels if "EEVEE" in p or p in {"DATA_PT_light", "DATA_PT_area"}], (kind, panels)
