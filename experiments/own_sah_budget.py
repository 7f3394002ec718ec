"""What our own SAH trees cost a scene of many mid-sized unique meshes, and what the budget on them saves:
set-up (Renderer and its first pass) and speed, with the default budget (``BvhOptions.own_sah_budget``), with
no budget (every mesh in range gets our tree) and with none of our trees (Warp's SAH for all), on
support.analytic_scenes.rock_library, the CPU.

    .venv/bin/python experiments/own_sah_budget.py [--unique 50] [--copies 20] [--samples 32] [--repeat 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from addon.kernels import Renderer  # noqa: E402
from addon.kernels.options import DEFAULT_OPTIONS  # noqa: E402
from support.analytic_scenes import rock_library  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--unique", type=int, default=50)
    ap.add_argument("--copies", type=int, default=20)
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    scene = rock_library(args.unique, args.copies)
    cpu = DEFAULT_OPTIONS.cpu_bvh
    variants = {
        f"budget {cpu.own_sah_budget:,}": DEFAULT_OPTIONS,
        "no budget": dataclasses.replace(DEFAULT_OPTIONS, cpu_bvh=dataclasses.replace(cpu, own_sah_budget=0)),
        "Warp's SAH only": dataclasses.replace(
            DEFAULT_OPTIONS, cpu_bvh=dataclasses.replace(cpu, own_sah_triangles=(0, 0))),
    }
    print(f"{args.unique} unique meshes of {len(scene.instances.triangles) // args.unique:,} triangles, "
          f"{args.copies} copies each, {scene.width}², {args.samples} spp, CPU")
    for _ in range(args.repeat):  # the variants alternate, so that a slow spell of the machine hits them alike
        for name, options in variants.items():
            t = time.perf_counter()
            with Renderer(scene, device="cpu", options=options) as r:
                r.add_samples(1)
                setup = time.perf_counter() - t
                t = time.perf_counter()
                r.add_samples(args.samples)
                rate = scene.width * scene.height * args.samples / (time.perf_counter() - t) / 1e6
            print(f"  {name:<18} set-up {setup:5.2f} s   {rate:.3f} M samples/s", flush=True)


if __name__ == "__main__":
    main()
