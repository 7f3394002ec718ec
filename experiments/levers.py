"""Each speed lever of warptrace measured on and off, on the benchmark scenes, in one run: the numbers behind
keeping it (docs/decisions.md cites them).

    .venv/bin/python experiments/levers.py [--scenes cornell sun_room many_lights] [--spp 128] [--json out.json]

For each scene (exported from blend_scenes/bench/*.blend through bpy) and each lever (support/levers.py: the
option each one turns off), two renders that differ only in that lever, three seeds each, at the scene's own
bounces: relMSE against the cached Cycles reference of benchmarks/bench.py (support.metrics.read_reference:
benchmarks/results/ref_<scene>_<spp>.exr, less its own noise), milliseconds per sample (all pixels, CPU, after
the kernel is loaded) and efficiency 1 / (relMSE x seconds). Also the raw rate of Warp's ``mesh_query_ray`` on
this CPU for random rays in each scene (one thread), the bound the integrator works within.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import warp as wp  # noqa: E402

from addon.kernels import Renderer, RenderOptions, render_progressive  # noqa: E402
from addon.kernels.integrator.features import features_of  # noqa: E402
from addon.kernels.options import DEFAULT_OPTIONS  # noqa: E402
from addon.kernels.runtime import init_warp  # noqa: E402
from support.levers import lever_options, split_tree_applies  # noqa: E402
from support.metrics import read_reference, rel_mse  # noqa: E402

RESULTS = os.path.join(ROOT, "benchmarks", "results")


def export(name: str):
    """The bench scene ``name`` as a numpy Scene, and its bounce count as the kernel counts it."""
    import bpy

    import addon
    from addon.engine.errors import ErrorLog
    from addon.engine.export import export_scene
    from addon.engine.properties import kernel_bounces

    if not hasattr(bpy.types.Scene, "warptrace"):
        addon.register()
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_scenes", "bench", f"{name}.blend"))
    return export_scene(bpy.context.evaluated_depsgraph_get(), ErrorLog()), kernel_bounces(bpy.context.scene.warptrace)


def measure(scene, bounces: int, ref: tuple[np.ndarray, np.ndarray], spp: int, pattern: str, budget: float | None,
            adaptive: bool, seeds: int = 3, options: RenderOptions = DEFAULT_OPTIONS) -> dict:
    """relMSE against ``ref`` (the image and its variance: metrics.read_reference), seconds after the first
    pass and efficiency, averaged over ``seeds`` renders on the CPU (``spp`` samples, or ``budget`` seconds of
    progressive rendering)."""
    errs, secs, samples = [], [], []
    for seed in range(seeds):
        with Renderer(scene, device="cpu", max_bounces=bounces, seed=seed, pattern=pattern, options=options) as r:
            r.add_samples(1)  # kernel loaded, first pass done
            t = time.perf_counter()
            if budget:
                render_progressive(r, 1 << 24, time_limit=budget, noise_threshold=0.01 if adaptive else 0.0)
            else:
                r.add_samples(spp - 1)
            secs.append(time.perf_counter() - t)
            img = r.film.mean()[::-1, :, :3]
            samples.append(r.film.pixel_samples().mean())
        errs.append(rel_mse(img, *ref))
    e, t = float(np.mean(errs)), float(np.mean(secs))
    return {"rel_mse": e, "seconds": t, "ms_per_sample": 1e3 * t / max(np.mean(samples) - 1, 1),
            "efficiency": 1.0 / (e * t), "mean_spp": float(np.mean(samples))}


@wp.kernel
def _random_rays(mesh: wp.uint64, lo: wp.vec3, hi: wp.vec3, n: int, hits: wp.array(dtype=int)):
    tid = wp.tid()
    rng = wp.rand_init(1234, tid)
    c = int(0)
    for _ in range(n):
        u = wp.vec3(wp.randf(rng), wp.randf(rng), wp.randf(rng))
        o = wp.vec3(lo[0] + (hi[0] - lo[0]) * (0.25 + 0.5 * u[0]), lo[1] + (hi[1] - lo[1]) * (0.25 + 0.5 * u[1]),
                    lo[2] + (hi[2] - lo[2]) * (0.25 + 0.5 * u[2]))
        q = wp.mesh_query_ray(mesh, o, wp.sample_unit_sphere_surface(rng), 1.0e30)
        if q.result:
            c += 1
    hits[tid] = c


def raw_ray_rate(scene) -> float:
    """Closest-hit queries per second of Warp's mesh_query_ray on one CPU thread, random rays from the middle
    half of the scene's bounds."""
    v = scene.vertices
    mesh = wp.Mesh(points=wp.array(v, dtype=wp.vec3, device="cpu"),
                   indices=wp.array(scene.triangles.reshape(-1).astype(np.int32), dtype=wp.int32, device="cpu"))
    lo, hi = wp.vec3(*v.min(axis=0)), wp.vec3(*v.max(axis=0))
    hits = wp.zeros(4096, dtype=int, device="cpu")
    wp.launch(_random_rays, 4096, inputs=[mesh.id, lo, hi, 1, hits], device="cpu")
    t = time.perf_counter()
    wp.launch(_random_rays, 4096, inputs=[mesh.id, lo, hi, 16, hits], device="cpu")
    wp.synchronize_device("cpu")
    return 4096 * 16 / (time.perf_counter() - t)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", nargs="*", default=["cornell", "sun_room", "many_lights", "instanced"])
    ap.add_argument("--levers", nargs="*", help="measure only these (default: every lever that applies)")
    ap.add_argument("--spp", type=int, default=128)
    ap.add_argument("--json", default=os.path.join(RESULTS, "levers.json"))
    args = ap.parse_args(argv)
    init_warp()
    rows = []
    for name in args.scenes:
        scene, bounces = export(name)
        ref = read_reference(name)
        if not len(scene.instances):  # the raw rate is of the world mesh alone
            rate = raw_ray_rate(scene)
            print(f"[levers] {name}: Warp mesh_query_ray alone {rate / 1e6:.2f} M rays/s on one CPU thread",
                  flush=True)
            rows.append({"scene": name, "lever": "raw_rays_per_s_1_thread", "value": rate})
        base = features_of(scene)
        for name_, applies in (("sobol", True), ("split", base.split_lights),
                               ("split_tree", split_tree_applies(scene)), ("tree", base.tree_lights),
                               ("adaptive", True), ("leaf", True), ("wide", True)):
            if not applies or (args.levers and name_ not in args.levers):
                continue
            out = {}
            for on in (True, False):
                pattern = "RANDOM" if name_ == "sobol" and not on else "SOBOL_BURLEY"
                budget = 2.0 if name_ == "adaptive" else None
                out["on" if on else "off"] = measure(scene, bounces, ref, args.spp, pattern, budget,
                                                     adaptive=(name_ != "adaptive" or on),
                                                     options=lever_options(name_, on))
            gain = out["on"]["efficiency"] / out["off"]["efficiency"]
            rows.append({"scene": name, "lever": name_, **{f"{k}_{m}": v for k, d in out.items() for m, v in d.items()},
                         "efficiency_gain": gain})
            print(f"[levers] {name} {name_}: relMSE {out['off']['rel_mse']:.4g} -> {out['on']['rel_mse']:.4g}, "
                  f"ms/sample {out['off']['ms_per_sample']:.2f} -> {out['on']['ms_per_sample']:.2f}, "
                  f"efficiency x{gain:.2f}", flush=True)
    with open(args.json, "w") as f:
        json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
