"""Compile the portable CPU kernels the package ships (addon/kernels/portable.py): the set-up kernels, and the
integrator for the feature set of every scene given, as its final render needs it and as the viewport (and a
render without data passes) does, into addon/kernels/portable/<key>/, which is emptied first.

    .venv/bin/python tools/build_portable_kernels.py [--root DIR] [BLEND ...]

Without BLENDs: the bench scenes, the fidelity scenes and the Cornell box of blend_scenes/. Runs in the bpy
environment (the scenes are exported to learn their feature sets); the compile is Warp's own, for the generic
target of this machine's architecture and OS (so a Linux x86-64 build ships Linux x86-64 kernels).
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import os
import shutil
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import bpy  # noqa: E402

import addon  # noqa: E402
from blend_scenes import scenes_to_render  # noqa: E402


def scene_features(path: str) -> set:
    """The integrator feature sets (CPU) that rendering the .blend at ``path`` needs: its final render's, and
    the same without data passes (the viewport's, and a render that asks for none)."""
    from addon.engine.errors import ErrorLog
    from addon.engine.export import export_scene
    from addon.engine.passes import needs_data_passes
    from addon.kernels.integrator.features import features_of

    bpy.ops.wm.open_mainfile(filepath=path)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    scene = export_scene(depsgraph, ErrorLog())
    data_passes = needs_data_passes(depsgraph.scene_eval, depsgraph.view_layer)
    features = features_of(scene, depsgraph.scene_eval.warptrace.sampling_pattern, "cpu", data_passes=data_passes)
    return {features, dataclasses.replace(features, data_passes=False)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("blends", nargs="*")
    ap.add_argument("--root", help="the folder to build into (default: the package's, addon/kernels/portable)")
    args = ap.parse_args(argv)
    if not hasattr(bpy.types.Scene, "warptrace"):
        addon.register()
    from addon.kernels import portable
    from addon.kernels.geometry import sah, warp_bvh  # noqa: F401  (the set-up kernels, defined on import)
    from addon.kernels.integrator.path import device_kernel
    from addon.kernels.runtime import init_warp
    from addon.kernels.scene import validate  # noqa: F401

    # A kernel cache of its own, not seeded with an earlier build, so that every module is compiled here.
    cache = tempfile.mkdtemp(prefix="warptrace-portable-")
    init_warp(kernel_cache_dir=cache, portable_root="")
    root = args.root or portable.SHIPPED_ROOT
    feature_sets: set = set()
    from addon.engine.errors import ExportError

    for path in args.blends or scenes_to_render():
        try:
            feature_sets |= scene_features(os.path.abspath(path))
        except ExportError as e:  # a library of node groups, not a scene to render
            print(f"build_portable_kernels: {os.path.basename(path)} skipped: {e}")
    shutil.rmtree(portable.shipped_dir(root), ignore_errors=True)
    t = time.perf_counter()
    modules = [k.module for k in portable.SETUP_KERNELS]
    modules += [device_kernel(f, "cpu", portable=True).module for f in sorted(feature_sets, key=repr)]
    for module in modules:
        portable.ship_module(module, root)
    size = sum(os.path.getsize(p) for p in glob.glob(os.path.join(portable.shipped_dir(root), "*", "*")))
    print(f"build_portable_kernels: {len(modules)} modules ({len(feature_sets)} integrators) in "
          f"{time.perf_counter() - t:.0f} s, {size / 1e6:.1f} MB, {portable.shipped_dir(root)}")
    shutil.rmtree(cache, ignore_errors=True)


if __name__ == "__main__":
    main()
