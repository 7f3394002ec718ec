"""Render an exported numpy scene (``.npz``) with the kernels alone, no Blender: time it and report speed.

Export one here with ``tools/render_blend.py SCENE.blend OUT --npz scene.npz``; this script then runs
wherever Warp does (the GPU machine of the device tool included):

    python tools/render_npz.py scene.npz --device cuda:0 --samples 1024 --size 1024 --bounces 8

It prints one line per device: upload and BVH seconds, the first pass (kernel load or compile), and the
seconds and samples per second (pixels x samples / s) of the timed render, after a warm-up pass.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from addon.kernels import RenderOptions, Scene  # noqa: E402
from addon.kernels.options import DEFAULT_CUDA_LAUNCH, DEFAULT_OPTIONS, CudaLaunch  # noqa: E402
from addon.kernels.render.devices import cuda_devices  # noqa: E402
from addon.kernels.runtime import init_warp  # noqa: E402
from support.levers import with_bvh_layout  # noqa: E402
from support.metrics import read_reference, rel_mse  # noqa: E402
from support.npz import resized, with_box_filter  # noqa: E402
from support.timing import bench  # noqa: E402


def run_options(leaf: int | None, builder: str | None, width: str | None, launch: CudaLaunch) -> RenderOptions:
    """The default options with one run's BVH leaf size (every mesh), Warp builder (every mesh, our own SAH
    builder off), BVH layout ("binary" or "wide", on every device) and CUDA launch, where given."""
    def bvh(o):
        if leaf is not None:
            o = dataclasses.replace(o, small_mesh_leaf_size=leaf, large_mesh_leaf_size=leaf)
        if builder is not None:
            o = dataclasses.replace(o, small_mesh_builder=builder, large_mesh_builder=builder, own_sah_triangles=(0, 0))
        return o

    options = DEFAULT_OPTIONS if width is None else with_bvh_layout(DEFAULT_OPTIONS, width == "wide")
    return dataclasses.replace(options, cpu_bvh=bvh(options.cpu_bvh), cuda_bvh=bvh(options.cuda_bvh),
                               cuda_launch=launch)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("npz")
    ap.add_argument("--device", action="append", help="Warp device(s); default: cpu and every CUDA device")
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--size", type=int, help="image width (default: the scene's)")
    ap.add_argument("--bounces", type=int, default=8,
                    help="the renderer's max_bounces: diffuse reflections, Cycles' Max Bounces + 1")
    ap.add_argument("--json", help="append the results to this JSON-lines file")
    ap.add_argument("--pattern", nargs="*", default=["SOBOL_BURLEY"], choices=["SOBOL_BURLEY", "RANDOM"],
                    help="sampling patterns to compare")
    ap.add_argument("--leaf-size", type=int, nargs="*",
                    help="BVH leaf sizes to compare, for meshes of every size (default: the device's "
                         "options.BvhOptions)")
    ap.add_argument("--builder", nargs="*", default=[None],
                    help="Warp BVH builders to compare for the meshes of every size: sah, median, lbvh, cubql "
                         "(default: the device's options.BvhOptions; any builder given also turns our own SAH "
                         "builder off)")
    ap.add_argument("--bvh", nargs="*", choices=["binary", "wide"], default=[None],
                    help="mesh BVH layouts to compare: binary (BVH2) or wide (BVH4) (default: the device's "
                         "options.BvhOptions)")
    ap.add_argument("--launch", nargs="*", default=[str(DEFAULT_CUDA_LAUNCH)],
                    help="CUDA launches to compare: THREADS or THREADSxMIN_BLOCKS (options.CudaLaunch)")
    ap.add_argument("--noise-threshold", type=float, default=0.0,
                    help="adaptive sampling: stop pixels below this relative noise (0: off)")
    ap.add_argument("--reference", help="also print relMSE against bench.py's cached reference of this scene "
                    "(support.metrics.read_reference; renders at its 96 x 96 with a 1-px box filter)")
    args = ap.parse_args(argv)
    init_warp()
    scene = resized(Scene.load_npz(args.npz), args.size)
    reference = None
    if args.reference:
        reference = read_reference(args.reference)
        scene = with_box_filter(dataclasses.replace(scene, width=reference[0].shape[1],
                                                    height=reference[0].shape[0]))
    runs = [(d, leaf, b, w, p, CudaLaunch.parse(c)) for d in args.device or ["cpu"] + cuda_devices()
            for leaf in args.leaf_size or [None] for b in args.builder for w in args.bvh for p in args.pattern
            for c in args.launch]
    for device, leaf, builder, width, pattern, launch in runs:
        options = run_options(leaf, builder, width, launch)
        r, image = bench(scene, device, args.samples, args.bounces, pattern=pattern, options=options,
                         noise_threshold=args.noise_threshold)
        if reference is not None:
            r["rel_mse"] = rel_mse(image[::-1], *reference)
        bvh = options.bvh_for(device)
        r["leaf_size"] = bvh.leaf_size(scene.num_triangles) or 4
        r["builder"] = ("own sah" if bvh.uses_own_sah(scene.num_triangles)
                        else bvh.builder(scene.num_triangles) or "default")
        r["bvh"] = "wide" if bvh.wide else "binary"
        print(f"{os.path.basename(args.npz)} on {r['device_name']} (leaf {r['leaf_size']}, {r['builder']}, "
              f"{r['bvh']}, {pattern}, "
              f"launch {launch}): "
              f"{r['width']}x{r['height']}, "
              f"{r['triangles']} triangles, {r['samples']} spp, {r['bounces']} bounces: setup {r['setup_s']:.3f} s, "
              f"first pass {r['first_pass_s']:.3f} s, render {r['render_s']:.3f} s = {r['msamples_per_s']:.2f} "
              f"M samples/s, {r['grays_per_s']:.3f} G rays/s ({r['rays_per_sample']:.2f} rays/sample); mean "
              f"{np.round(r['image_mean'], 4).tolist()}"
              + (f"; threshold {args.noise_threshold:g}: {r['mean_pixel_samples']:.0f} samples per pixel on average, "
                 f"stopped by {r['stopped_by']}" if args.noise_threshold > 0 else "")
              + (f"; relMSE {r['rel_mse']:.3g}" if "rel_mse" in r else ""), flush=True)
        if args.json:
            with open(args.json, "a") as f:
                f.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    main()
