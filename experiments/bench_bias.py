"""Is any bias left between warptrace and Cycles on the bench scenes, or is all of the bench's error noise?

    .venv/bin/python experiments/bench_bias.py [--scenes cornell sun_room million instanced many_lights] \
        [--spp 1024] [--seeds 2]

For each scene of blend_scenes/bench/ (exported through bpy as experiments/levers.py does, at its 96 x 96 with
the 1-px box filter, and its bounces), ``--seeds`` warptrace renders of ``--spp`` samples on the CPU, each
against the cached Cycles reference of benchmarks/bench.py (support.metrics: relMSE less the reference's own
noise). The renders' own noise share is estimated from their spread: per pixel and channel the seeds' sample
variance s², weighted as relMSE weighs (1 / (r² + 0.01)) and averaged. An unbiased render's relMSE is, in
expectation, that share; a bias b adds the mean of b² / (r² + 0.01). So the excess, relMSE less the noise
share, estimates the bias's part, and its ratio to the noise share says how much of the bench's error at these
samples a bias could be. The excess's standard error is taken from the seeds' spread of relMSE.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from addon.kernels import Renderer  # noqa: E402
from experiments.levers import export  # noqa: E402
from support.metrics import read_reference, reference_share, rel_mse  # noqa: E402

SCENES = ["cornell", "sun_room", "million", "instanced", "many_lights"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", nargs="*", default=SCENES)
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--json", help="append one line per scene to this file")
    args = ap.parse_args()
    for name in args.scenes:
        scene, bounces = export(name)
        ref, ref_var = read_reference(name)
        images = []
        for seed in range(args.seeds):
            with Renderer(scene, device="cpu", max_bounces=bounces, seed=seed) as r:
                r.add_samples(args.spp)
                images.append(r.film.mean()[::-1, :, :3].astype(np.float64))
        errors = np.array([rel_mse(img, ref, ref_var) for img in images])
        # One render's variance under relMSE's weights, as the reference's own share is taken.
        noise = reference_share(ref, np.var(np.stack(images), axis=0, ddof=1))
        excess = float(errors.mean() - noise)
        excess_se = float(errors.std(ddof=1) / np.sqrt(len(errors))) if len(errors) > 1 else float("nan")
        row = {"scene": name, "spp": args.spp, "seeds": args.seeds, "bounces": bounces,
               "rel_mse": errors.tolist(), "noise_share": noise, "excess": excess, "excess_se": excess_se,
               "excess_over_noise": excess / noise}
        print(f"{name:12s} {args.spp} spp x {args.seeds}: relMSE {errors.mean():.3g} (seeds {np.round(errors, 8)}), "
              f"noise share {noise:.3g}, excess {excess:.2g} ± {excess_se:.2g} = {100 * excess / noise:+.1f} % of "
              f"the noise", flush=True)
        if args.json:
            with open(args.json, "a") as f:
                f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
