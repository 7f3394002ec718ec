"""The portable integrator (kernels/portable.py: the generic CPU target, shipped) against the native one
(-march=native, compiled here), per scene: seconds for the same samples, and how far apart the two images are.

    .venv/bin/python experiments/portable_speed.py .gpu/bench/*.npz [--size 256] [--spp 16] [--repeat 3]

Both builds come from the kernel cache (compiled first if missing, outside the timing); the runs alternate, so
that a change of the machine's load falls on both. Prints a table and one JSON line per scene.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def render(scene, spp: int, portable: bool) -> tuple[np.ndarray, float]:
    from addon.kernels import Renderer

    with Renderer(scene, device="cpu") as r:
        from addon.kernels.integrator.path import device_kernel, load_kernels

        load_kernels("cpu", r.features, r.options, portable=portable)
        r.kernel = device_kernel(r.features, "cpu", r.options, portable=portable)
        r.native_compile = None
        t = time.perf_counter()
        r.add_samples(spp)
        return r.film.rgba(), time.perf_counter() - t


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("npz", nargs="+")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    from addon.kernels import Scene

    print("| scene | native s | portable s | portable / native | image mean rel. difference |")
    print("| --- | --- | --- | --- | --- |")
    for path in args.npz:
        scene = Scene.load_npz(path)
        scale = args.size / max(scene.width, scene.height)
        scene.width, scene.height = max(1, round(scene.width * scale)), max(1, round(scene.height * scale))
        times = {False: [], True: []}
        images = {}
        for _ in range(args.repeat):
            for portable in (False, True):
                images[portable], s = render(scene, args.spp, portable)
                times[portable].append(s)
        native, port = float(np.median(times[False])), float(np.median(times[True]))
        a, b = images[False][..., :3], images[True][..., :3]
        diff = float(np.abs(a - b).mean() / max(np.abs(a).mean(), 1e-12))
        name = os.path.splitext(os.path.basename(path))[0]
        print(f"| {name} | {native:.3f} | {port:.3f} | {port / native:.2f}x | {diff:.2e} |")
        print(json.dumps({"scene": name, "native_s": times[False], "portable_s": times[True],
                          "mean_rel_difference": diff, "size": args.size, "spp": args.spp}))


if __name__ == "__main__":
    main()
