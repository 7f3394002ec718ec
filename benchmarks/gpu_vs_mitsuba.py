"""Speed against error on one GPU: warptrace against Mitsuba 3 ``cuda_ad_rgb`` on the same card, same scene
(.npz), same triangles and camera, in one run.

    python benchmarks/gpu_vs_mitsuba.py scene.npz [more.npz] --size 512 --spp 16 64 256 --ref-spp 16384 \
        --json out.json

Both render with a box filter one pixel wide (the pixel integral is then the same in both renderers, so
neither's filter approximation biases the comparison). The reference is warptrace at ``--ref-spp`` samples
(with the same number of Mitsuba samples too when time allows: ``--mitsuba-ref``); relMSE = mean((x - r)² /
(r² + 0.01)); seconds are the render call after a warm-up render (kernels compiled, scene uploaded), so they
are the steady state of each renderer; setup and first-render seconds are reported beside them. Efficiency is
1 / (relMSE x seconds). Without Mitsuba (not installed, or no OptiX) only warptrace's rows are written.
Every bench scene converts, instanced.npz too (2,500 instances through Mitsuba's shapegroup and instance
plugins, rendered with Dr.Jit's evaluated calls: mitsuba_scene.call_mode; the rows say which, ``jit_calls``).
warptrace's rows vary by ``--patterns``, ``--launch`` and ``--light-choice`` (split or tree: the split_tree
lever of support/levers.py, on the GPU), with the mesh BVH layout of ``--bvh`` (default: the device's
options.BvhOptions).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from addon.kernels import Renderer, RenderOptions, Scene  # noqa: E402
from addon.kernels.options import DEFAULT_CUDA_LAUNCH, DEFAULT_OPTIONS, CudaLaunch  # noqa: E402
from addon.kernels.runtime import init_warp  # noqa: E402
from support.levers import lever_options, split_tree_applies, with_bvh_layout  # noqa: E402
from support.metrics import rel_mse  # noqa: E402
from support.npz import resized, with_box_filter  # noqa: E402


def prepared(path: str, size: int) -> Scene:
    return with_box_filter(resized(Scene.load_npz(path), size))


def warptrace_render(scene: Scene, spp: int, bounces: int, device: str, seed: int, pattern: str,
                     options: RenderOptions = DEFAULT_OPTIONS):
    import warp as wp

    t0 = time.perf_counter()
    r = Renderer(scene, device=device, max_bounces=bounces, seed=seed + 1000, pattern=pattern, options=options)
    r.add_samples(1)
    wp.synchronize_device(device)
    setup = time.perf_counter() - t0
    r.close()
    r = Renderer(scene, device=device, max_bounces=bounces, seed=seed, pattern=pattern, options=options)
    rays0 = r.film.num_rays()
    t0 = time.perf_counter()
    r.add_samples(spp)
    wp.synchronize_device(device)
    seconds = time.perf_counter() - t0
    rays = r.film.num_rays() - rays0
    img = r.film.mean()
    r.close()
    return img, seconds, setup, rays


def dump(rows: list, path: str | None) -> None:
    """Write the rows so far (a run cut short by a time limit keeps what it measured)."""
    if path:
        with open(path, "w") as f:
            json.dump(rows, f, indent=1)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("npz", nargs="+")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--spp", type=int, nargs="+", default=[16, 64, 256])
    ap.add_argument("--ref-spp", type=int, default=16384)
    ap.add_argument("--bounces", type=int, default=8,
                    help="the renderer's max_bounces: diffuse reflections, Cycles' Max Bounces + 1")
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--json")
    ap.add_argument("--launch", nargs="*", default=[str(DEFAULT_CUDA_LAUNCH)],
                    help="warptrace's CUDA launches to compare: THREADS or THREADSxMIN_BLOCKS (options.CudaLaunch)")
    ap.add_argument("--patterns", nargs="*", default=["SOBOL_BURLEY", "RANDOM"], help="warptrace's sampling patterns")
    ap.add_argument("--light-choice", nargs="*", choices=["split", "tree"], default=["split"],
                    help="with few light objects: split (every one sampled at each vertex, the default) or tree "
                         "(one picked by the light tree); the split_tree lever of support/levers.py, on this GPU")
    ap.add_argument("--bvh", choices=["binary", "wide"],
                    help="warptrace's mesh BVH layout (default: the device's options.BvhOptions)")
    args = ap.parse_args(argv)
    init_warp()
    base = DEFAULT_OPTIONS
    if args.bvh:
        base = with_bvh_layout(base, args.bvh == "wide")
    try:
        import mitsuba as mi

        from benchmarks.mitsuba_scene import call_mode, render_mitsuba

        mi.set_variant("cuda_ad_rgb")
        have_mitsuba = True
    except Exception as e:  # noqa: BLE001 - any failure to load Mitsuba's CUDA variant means "not compared"
        print(f"[gpu_vs_mitsuba] Mitsuba cuda_ad_rgb unavailable: {type(e).__name__}: {e}", flush=True)
        have_mitsuba = False
    rows = []
    for path in args.npz:
        name = os.path.splitext(os.path.basename(path))[0]
        scene = prepared(path, args.size)
        ref, ref_s, _, _ = warptrace_render(scene, args.ref_spp, args.bounces, args.device, 99, "SOBOL_BURLEY", base)
        print(f"[gpu_vs_mitsuba] {name}: reference {args.ref_spp} spp in {ref_s:.1f} s", flush=True)
        choices = [k for k in args.light_choice if k == "split" or split_tree_applies(scene)]
        layout = "wide" if base.bvh_for(args.device).wide else "binary"
        for spp in args.spp:
            for pattern, launch, choice in [(p, CudaLaunch.parse(c), k) for p in args.patterns for c in args.launch
                                            for k in choices]:
                options = dataclasses.replace(lever_options("split_tree", choice == "split", base), cuda_launch=launch)
                img, secs, setup, rays = warptrace_render(scene, spp, args.bounces, args.device, spp, pattern,
                                                          options)
                e = rel_mse(img, ref)
                rows.append({"scene": name, "renderer": f"warptrace {pattern}", "cuda_launch": str(launch),
                             "bvh": layout, "light_choice": choice, "spp": spp, "seconds": secs,
                             "first_render_s": setup, "rel_mse": e, "efficiency": 1 / (e * secs),
                             "msamples_per_s": scene.width * scene.height * spp / secs / 1e6,
                             "grays_per_s": rays / secs / 1e9})
                print(f"[gpu_vs_mitsuba] {rows[-1]}", flush=True)
                dump(rows, args.json)
            if have_mitsuba:
                try:
                    t0 = time.perf_counter()
                    img, secs, _ = render_mitsuba(scene, spp, args.bounces, "cuda_ad_rgb", seed=spp, warmup=True)
                    total = time.perf_counter() - t0
                    e = rel_mse(img, ref)
                    rows.append({"scene": name, "renderer": "mitsuba cuda_ad_rgb", "jit_calls": call_mode(scene),
                                 "spp": spp, "seconds": secs, "load_warmup_render_s": total, "rel_mse": e,
                                 "efficiency": 1 / (e * secs),
                                 "msamples_per_s": scene.width * scene.height * spp / secs / 1e6})
                    print(f"[gpu_vs_mitsuba] {rows[-1]}", flush=True)
                    dump(rows, args.json)
                except Exception as ex:  # noqa: BLE001 - record why, keep going with the other scenes
                    print(f"[gpu_vs_mitsuba] {name}: Mitsuba failed: {type(ex).__name__}: {ex}", flush=True)
                    rows.append({"scene": name, "renderer": "mitsuba cuda_ad_rgb", "spp": spp,
                                 "error": f"{type(ex).__name__}: {ex}"[:500]})
    dump(rows, args.json)


if __name__ == "__main__":
    main()
