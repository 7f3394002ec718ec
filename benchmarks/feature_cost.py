"""What per-hit textures and environment sampling cost and give, on exported scenes (``.npz``), side by side in
one run:

    python benchmarks/feature_cost.py SCENE.npz [more.npz] [--device cpu] [--size 64] [--samples 256]
        [--repeat 3] [--json out.json]

For a scene whose materials read textures: the speed (M samples/s) as it is, and with every material folded
to its mean (the constants warptrace rendered before textures were read per hit: no texture code in the
kernel), so the difference is the textures' cost per sample. For a scene with an environment image: the
error per second of next-event estimation sampling the image by luminance against cosine sampling alone, as
relMSE against a long render of the same scene (4x the samples, sampled by luminance: both are unbiased), times
the seconds (lower is better; the ratio of the two is the efficiency gain). Runs alternate ``--repeat`` times;
medians are given.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from addon.kernels import Scene  # noqa: E402
from addon.kernels.options import DEFAULT_OPTIONS  # noqa: E402
from addon.kernels.runtime import init_warp  # noqa: E402
from addon.kernels.scene import Textures  # noqa: E402
from support.metrics import rel_mse  # noqa: E402
from support.npz import resized  # noqa: E402
from support.timing import bench  # noqa: E402


def without_environment_sampling():
    return dataclasses.replace(DEFAULT_OPTIONS, lights=dataclasses.replace(DEFAULT_OPTIONS.lights,
                                                                           sample_environment=False))


def texture_cost(scene: Scene, device: str, samples: int, repeat: int, bounces: int) -> dict:
    folded = dataclasses.replace(scene, textures=Textures())
    speeds = {"textures": [], "constants": []}
    for _ in range(repeat):
        for name, s in (("textures", scene), ("constants", folded)):
            r, _ = bench(s, device, samples, bounces)
            speeds[name].append(r["msamples_per_s"])
    t, c = (float(np.median(speeds[k])) for k in ("textures", "constants"))
    return {"textures_msamples_per_s": t, "constants_msamples_per_s": c, "slowdown": round(c / t, 3),
            "ns_per_sample_extra": round((1 / t - 1 / c) * 1e3, 2)}


def environment_gain(scene: Scene, device: str, samples: int, repeat: int, bounces: int) -> dict:
    _, reference = bench(scene, device, 4 * samples, bounces, seed=99)
    ref_var = None
    out = {"sampled": [], "cosine": []}
    for k in range(repeat):
        for name, options in (("sampled", DEFAULT_OPTIONS), ("cosine", without_environment_sampling())):
            r, image = bench(scene, device, samples, bounces, seed=k + 1, options=options)
            err = rel_mse(image, reference, ref_var)
            out[name].append((err * r["render_s"], err, r["msamples_per_s"]))
    med = {k: np.median(np.array(v), axis=0) for k, v in out.items()}
    return {"sampled_relmse_x_s": float(med["sampled"][0]), "cosine_relmse_x_s": float(med["cosine"][0]),
            "sampled_relmse": float(med["sampled"][1]), "cosine_relmse": float(med["cosine"][1]),
            "sampled_msamples_per_s": float(med["sampled"][2]), "cosine_msamples_per_s": float(med["cosine"][2]),
            "efficiency_gain": round(float(med["cosine"][0] / med["sampled"][0]), 2)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("npz", nargs="+")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--bounces", type=int, default=6)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    init_warp()
    results = []
    for path in args.npz:
        scene = resized(Scene.load_npz(path), args.size)
        name = os.path.basename(path)
        if scene.textures.varying:
            r = texture_cost(scene, args.device, args.samples, args.repeat, args.bounces)
            print(f"{name} on {args.device}, {scene.width}x{scene.height}: textures {r['textures_msamples_per_s']:.3f} "
                  f"M samples/s, folded to constants {r['constants_msamples_per_s']:.3f}: {r['slowdown']:.3f}x the "
                  f"time, {r['ns_per_sample_extra']:.1f} ns more a sample", flush=True)
            results.append({"scene": name, "kind": "textures", **r})
        if scene.environment.present:
            r = environment_gain(scene, args.device, args.samples, args.repeat, args.bounces)
            print(f"{name} on {args.device}, {scene.width}x{scene.height}, {args.samples} spp: relMSE x s sampled by "
                  f"luminance {r['sampled_relmse_x_s']:.3g}, cosine only {r['cosine_relmse_x_s']:.3g}: "
                  f"{r['efficiency_gain']:.1f}x the efficiency (relMSE {r['sampled_relmse']:.3g} vs "
                  f"{r['cosine_relmse']:.3g}; {r['sampled_msamples_per_s']:.3f} vs {r['cosine_msamples_per_s']:.3f} "
                  "M samples/s)", flush=True)
            results.append({"scene": name, "kind": "environment", **r})
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"device": args.device, "size": args.size, "samples": args.samples, "results": results}, f,
                      indent=1)


if __name__ == "__main__":
    main()
