"""Time to first pixel of every bench and fidelity scene (issue 22's goal 3: at most 3 s cold), each exported as
its render would export it and timed by benchmarks/first_pixel.py in fresh processes: cold (an empty kernel
cache, the package's portable kernels where it ships them: `make kernels`), warm, and cold with nothing shipped.

    .venv/bin/python benchmarks/first_pixel_scenes.py [BLEND ...] [--json out.json]

Prints a table (and writes the runs as JSON with ``--json``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks.bench import first_pixel_times  # noqa: E402  (imports bpy)
from blend_scenes import scenes_to_render  # noqa: E402


def main(argv=None) -> None:
    import bpy

    import addon
    from addon.engine.errors import ErrorLog, ExportError
    from addon.engine.export import export_scene

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("blends", nargs="*")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    if not hasattr(bpy.types.Scene, "warptrace"):
        addon.register()
    rows = []
    print("| scene | cold s (build) | warm s | cold, nothing shipped s |")
    print("| --- | --- | --- | --- |")
    for path in args.blends or scenes_to_render():
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path))
        try:
            exported = export_scene(bpy.context.evaluated_depsgraph_get(), ErrorLog())
        except ExportError:  # a library of node groups, not a scene
            continue
        times = first_pixel_times(exported)
        name = os.path.splitext(os.path.basename(path))[0]
        rows.append(dict(times, scene=name))
        print(f"| {name} | {times['cold']:.2f} ({times['cold_build']}) | {times['warm']:.2f} | "
              f"{times['cold_compile']:.1f} |", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
