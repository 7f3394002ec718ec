"""Time to first pixel of a scene (.npz): from creating the renderer (sanitize, BVH, upload, kernel load or
compile) to the first sample on the film, in a fresh process.

    python benchmarks/first_pixel.py scene.npz --cache DIR [--device cpu] [--no-portable]

Run it twice with the same empty ``--cache`` directory: the first run is cold (the package's portable
integrator where it ships one for the scene's features, kernels/portable.py, else Warp compiles it; with
``--no-portable`` Warp compiles it), the second warm (this machine's native build comes from the cache: the
first run waits for its compile in the background before it ends). Prints one JSON line, with the build the
first sample ran ("native" or "portable").
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("npz")
    ap.add_argument("--cache", required=True)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--no-portable", action="store_true", help="never the package's portable kernels")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    import warp as wp

    wp.config.kernel_cache_dir = args.cache
    from addon.kernels import Renderer, RenderOptions, Scene

    scene = Scene.load_npz(args.npz)
    t1 = time.perf_counter()
    r = Renderer(scene, device=args.device, options=RenderOptions(portable_kernels=not args.no_portable))
    t2 = time.perf_counter()
    r.add_samples(1)
    t3 = time.perf_counter()
    build = r.kernel_build
    if r.native_compile is not None:
        r.native_compile.result()  # so that the next run with this cache is warm
    r.close()
    print(json.dumps({"import_and_load_s": t1 - t0, "renderer_s": t2 - t1, "first_sample_s": t3 - t2,
                      "first_pixel_s": t3 - t1, "kernel_build": build}))


if __name__ == "__main__":
    main()
