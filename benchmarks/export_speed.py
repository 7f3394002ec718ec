"""How long the export of the evaluated scene to the numpy Scene takes, as triangle counts grow.

    .venv/bin/python benchmarks/export_speed.py [--max-triangles 4000000]

Each scene is one subdivided grid (plus a camera); the time is that of ``export_scene`` alone (depsgraph
already evaluated), best of three, and, separately, the BVH build and upload of ``Renderer`` on the CPU.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import bpy  # noqa: E402

from addon.engine.errors import ErrorLog  # noqa: E402
from addon.engine.export import export_scene  # noqa: E402
from addon.kernels import Renderer  # noqa: E402
from blend_scenes import builders  # noqa: E402


def grid_scene(triangles: int) -> None:
    builders.empty_scene(64, 64)
    n = max(1, int(math.sqrt(triangles / 2)))
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=n + 1, y_subdivisions=n + 1, size=10.0)
    builders.camera((0.0, 0.0, 10.0), (0.0, 0.0, 0.0))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--max-triangles", type=int, default=4_000_000)
    args = ap.parse_args(argv)
    count = 1000
    while count <= args.max_triangles:
        grid_scene(count)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        best = math.inf
        for _ in range(3):
            t = time.perf_counter()
            scene = export_scene(depsgraph, ErrorLog())
            best = min(best, time.perf_counter() - t)
        t = time.perf_counter()
        Renderer(scene, device="cpu").close()
        setup = time.perf_counter() - t
        print(f"{scene.num_triangles:>9} triangles: export {best * 1e3:8.1f} ms, "
              f"sanitize + BVH + upload (CPU) {setup * 1e3:8.1f} ms", flush=True)
        count *= 4


if __name__ == "__main__":
    main()
