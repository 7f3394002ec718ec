"""How fast the Rendered viewport refines, in Blender's real window: Debian's blender 3.4 under Xvfb on this
machine, the Cornell box seen through its camera in a 480 x 270 region (support/viewport_gui.py).

Prints, and writes as JSON: updates a second and samples a second while the image refines (and the split of an
update's period between sampling and the rest: Blender drawing), the time one sample of the whole 480 x 270
frame takes (the renderer alone, at the same view, in the same Blender), updates a second while the view
moves, and how soon the image restarts after the view moves and after a material's colour changes (with the
meshes and BVHs kept). ``--screenshots DIR`` also saves the region early (``--early`` seconds after a restart)
and refined (after the first measurement).

    python benchmarks/viewport_rate.py [--seconds 10] [--json benchmarks/results/viewport_rate.json]
        [--screenshots docs/images]

Needs Debian's blender (or BLENDER), xvfb-run and .blender-py (``make .blender-py/ready``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from support.viewport_gui import addon_environment, run_scenario, write_png  # noqa: E402

CORNELL_BLEND = os.path.join(ROOT, "blend_scenes", "cornell_box.blend")

SCENARIO = r'''
SECONDS = %(seconds)f
SHOTS = %(shots)r
EARLY = %(early)f
SHOT_MARGIN = 40
import math
from mathutils import Euler


def view():
    return viewport_module().last_view


def setup():
    scene = bpy.context.scene
    scene.render.engine = "WARPTRACE"
    scene.warptrace.samples = 1 << 20  # never done while measuring
    space = viewport_area().spaces.active
    space.overlay.show_overlays = False
    space.show_gizmo = False
    space.shading.type = "RENDERED"
    space.region_3d.view_perspective = "CAMERA"


def first_full_frame():
    vm = viewport_module()
    return vm is not None and vm.last_view.get("divider") == 1 and vm.last_view.get("samples", 0) >= 1


state = {}


def restart_for_shots():
    space = viewport_area().spaces.active
    space.region_3d.view_camera_zoom += 1.0  # a new view: the image starts again
    state["shot_from"] = time.perf_counter()


def early_shot():
    if time.perf_counter() - state["shot_from"] < EARLY:
        return 0.05
    if SHOTS:
        save_shot("viewport_early")


def save_shot(name):
    """The region's pixels about the camera's frame (SHOT_MARGIN pixels more each side: the region's sides are
    the world's black) for the outer process to write as PNG (support.viewport_gui.write_png)."""
    x0, _, x1, _ = camera_frame()
    pixels = region_pixels()
    np.save(os.path.join(SHOTS, name + ".npy"), pixels[:, max(0, int(x0) - SHOT_MARGIN):int(x1) + SHOT_MARGIN])
    result(name + "_samples", view()["samples"])


def fill_region_with_the_frame():
    """The camera's frame as wide as the region and as tall (the render's size set to the region's, then View >
    Cameras > Frame Camera Bounds): every pixel then sees the inside of the box, the costliest view."""
    area = viewport_area()
    region = window_region(area)
    r = bpy.context.scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = region.width, region.height, 100
    with bpy.context.temp_override(window=window(), area=area, region=region):
        bpy.ops.view3d.view_center_camera()


def measure_steps(label):
    """Steps that measure the refinement at the current view for SECONDS: updates and samples a second."""
    def start():
        v = view()
        state[label] = (time.perf_counter(), v["updates_total"], v["samples"], v["sampling_seconds_total"])

    def measure():
        t0, u0, s0, c0 = state[label]
        elapsed = time.perf_counter() - t0
        if elapsed < SECONDS:
            return 0.1
        v = view()
        updates = v["updates_total"] - u0
        result(label, {"seconds": elapsed, "updates_per_second": updates / elapsed,
                       "samples_per_second": (v["samples"] - s0) / elapsed,
                       "sampling_seconds_per_update": (v["sampling_seconds_total"] - c0) / max(updates, 1),
                       "period_seconds": elapsed / max(updates, 1), "row_sets": v["row_sets"],
                       "frame": v["frame"], "region": v["region"], "device": v["device"]})
    return [wait_until(first_full_frame, 30, "a full frame"), start, measure, one_sample_steps(label)]


def one_sample_steps(label):
    """The renderer alone: one sample of the region's whole frame, at the region's view (the viewport's own
    updates wait meanwhile: this blocks Blender's main thread)."""
    def step():
        from warptrace.kernels.render.renderer import Renderer
        from warptrace.engine.errors import ErrorLog
        from warptrace.engine.export import export_scene
        from warptrace.engine.export.camera import region_camera
        from warptrace.engine.properties import kernel_bounces
        import dataclasses
        area = viewport_area()
        region = window_region(area)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        log = ErrorLog()
        scene = export_scene(depsgraph, log, camera=region_camera(area.spaces.active.region_3d, depsgraph, log))
        scene.width, scene.height = region.width, region.height
        scene.film = dataclasses.replace(scene.film, region_width=0, region_height=0)
        settings = bpy.context.scene.warptrace
        times = []
        with Renderer(scene, "cpu", max_bounces=kernel_bounces(settings), seed=settings.seed,
                      pattern=settings.sampling_pattern) as r:
            r.add_samples(1)
            for _ in range(10):
                t = time.perf_counter()
                r.add_samples(1)
                times.append(time.perf_counter() - t)
        result(label + "_one_sample", {"size": [region.width, region.height],
                                       "seconds_median": float(np.median(times)), "seconds_min": min(times),
                                       "seconds_max": max(times)})
    return step


def refined_shot():
    if SHOTS:
        save_shot("viewport_refined")


def start_navigation():
    rv3d = viewport_area().spaces.active.region_3d
    rv3d.view_perspective = "PERSP"
    state["nav"] = {"t0": time.perf_counter(), "u0": view()["updates_total"], "r0": view()["restarts"],
                    "latencies": [], "moved_at": None, "restarts_seen": view()["restarts"]}


def navigate():
    nav = state["nav"]
    v = view()
    if nav["moved_at"] is not None and v["restarts"] > nav["restarts_seen"]:
        nav["latencies"].append(v["restarted_at"] - nav["moved_at"])
        nav["moved_at"] = None
    nav["restarts_seen"] = v["restarts"]
    elapsed = time.perf_counter() - nav["t0"]
    if elapsed >= SECONDS / 2:
        lat = sorted(nav["latencies"])
        result("navigate", {"seconds": elapsed, "updates_per_second": (v["updates_total"] - nav["u0"]) / elapsed,
                            "restarts": v["restarts"] - nav["r0"],
                            "restart_latency_median": lat[len(lat) // 2] if lat else None,
                            "restart_latency_max": lat[-1] if lat else None})
        return None
    if nav["moved_at"] is None:
        rv3d = viewport_area().spaces.active.region_3d
        rv3d.view_rotation = (Euler((0.0, 0.0, 0.02), "XYZ").to_quaternion() @ rv3d.view_rotation)
        nav["moved_at"] = time.perf_counter()
    return 0.1


def edit_material():
    material = bpy.data.objects["LeftWall"].active_material
    node = next(n for n in material.node_tree.nodes if n.type in {"BSDF_PRINCIPLED", "BSDF_DIFFUSE"})
    colour = node.inputs["Base Color" if node.type == "BSDF_PRINCIPLED" else "Color"]
    colour.default_value = (0.1, 0.2, 0.8, 1.0)
    state["edit"] = {"at": time.perf_counter(), "restarts": view()["restarts"]}


def material_restart():
    edit = state["edit"]
    v = view()
    if v["restarts"] == edit["restarts"]:
        if time.perf_counter() - edit["at"] > 10:
            raise TimeoutError("no restart 10 s after a material edit")
        return 0.01
    result("material_edit", {"restart_latency": v["restarted_at"] - edit["at"],
                             "reused_geometry": v["reused_geometry"]})


run_steps(make_region_steps() + [setup, wait_until(first_full_frame, 180, "the first full frame"),
          restart_for_shots, early_shot] + measure_steps("camera_view") + [refined_shot, fill_region_with_the_frame]
          + measure_steps("frame_fills_region") + [start_navigation, navigate, edit_material, material_restart])
'''


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="how long to measure the refinement")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--screenshots", help="save the region early and refined here (PNG)")
    ap.add_argument("--early", type=float, default=0.5, help="seconds after a restart of the early screenshot")
    args = ap.parse_args(argv)
    blender = os.environ.get("BLENDER") or shutil.which("blender")
    if not blender:
        sys.exit("viewport_rate: no blender on PATH (apt-get install blender, or set BLENDER)")
    pythonpath = os.environ.get("WARPTRACE_BLENDER_PYTHONPATH", os.path.join(ROOT, ".blender-py"))
    shots = os.path.abspath(args.screenshots) if args.screenshots else None
    if shots:
        os.makedirs(shots, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        env = addon_environment(ROOT, tmp, pythonpath)
        scenario = SCENARIO % {"seconds": args.seconds, "shots": os.path.join(tmp, "out") if shots else None,
                               "early": args.early}
        results, log = run_scenario(blender, env, CORNELL_BLEND, scenario, os.path.join(tmp, "out"), timeout=600)
        for name in ("viewport_early", "viewport_refined") if shots else ():
            path = os.path.join(tmp, "out", name + ".npy")
            if os.path.exists(path):
                pixels = np.load(path)
                size = write_png(os.path.join(shots, name + ".png"), pixels)
                print(f"wrote {name}.png ({pixels.shape[1]} x {pixels.shape[0]}, {size} bytes, "
                      f"{results.get(name + '_samples')} samples)")
    if "error" in results or "finished" not in results:
        sys.exit(f"viewport_rate failed: {results.get('error')}\n{log[-4000:]}")
    navigate, edit = results["navigate"], results["material_edit"]
    print(f"region {results['region'][0]} x {results['region'][1]}, {results['camera_view']['device']}")
    for label, what in (("camera_view", "through the camera, as the file opens (the box fills half the region)"),
                        ("frame_fills_region", "the camera's frame filling the region (every pixel in the box)")):
        one, refine = results[label + "_one_sample"], results[label]
        print(f"{what}:")
        print(f"  one sample of the whole frame (renderer alone): {one['seconds_median']:.3f} s "
              f"(min {one['seconds_min']:.3f}, max {one['seconds_max']:.3f})")
        print(f"  refining: {refine['updates_per_second']:.1f} updates/s, {refine['samples_per_second']:.2f} "
              f"samples/s of the whole frame; an update {refine['period_seconds'] * 1e3:.0f} ms, of it sampling "
              f"{refine['sampling_seconds_per_update'] * 1e3:.0f} ms ({refine['row_sets']} row sets a sample)")
    print(f"navigating: {navigate['updates_per_second']:.1f} updates/s, restart "
          f"{(navigate['restart_latency_median'] or 0) * 1e3:.0f} ms after a move (median; max "
          f"{(navigate['restart_latency_max'] or 0) * 1e3:.0f} ms)")
    print(f"material edit: restart after {edit['restart_latency'] * 1e3:.0f} ms, meshes and BVHs kept: "
          f"{edit['reused_geometry']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
