"""Cycles' own path guiding (Intel's Open Path Guiding Library, CPU) on and off, at equal samples, per bench
scene: what a state-of-the-art guide gains where the bench's light arrives indirectly (docs/decisions.md,
"Path guiding measured, not adopted").

    .venv/bin/python experiments/cycles_guiding.py sun_room [cornell ...] [--spp 256] [--seeds 2]

Each render is Cycles through bpy at the bench's settings (tools' configure_cycles: the scene's bounces, a
1-pixel box filter, no adaptive sampling, no denoising), with ``use_guiding`` and Cycles' defaults for the rest
(128 training samples, surface guiding probability 0.5), against the bench's cached Cycles reference. Runs
alternate off and on, so that a change of the machine's load falls on both. One JSON line per scene.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import bpy  # noqa: E402

import addon  # noqa: E402
from addon.engine.properties import effective_bounces  # noqa: E402
from support.cycles import configure_cycles  # noqa: E402
from support.exr import read_rgb  # noqa: E402
from support.metrics import read_reference, rel_mse  # noqa: E402


def render(name: str, spp: int, seed: int, guiding: bool, path: str) -> tuple[np.ndarray, float]:
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_scenes", "bench", f"{name}.blend"))
    scene = bpy.context.scene
    bounces = effective_bounces(scene.warptrace)
    configure_cycles(scene, spp, bounces, seed, "BOX", 1.0)
    scene.cycles.use_guiding = guiding
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = path
    scene.render.use_file_extension = False
    t = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    return read_rgb(path), time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--seeds", type=int, default=2)
    args = ap.parse_args()
    addon.register()
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenes:
            ref, ref_var = read_reference(name)
            runs = {False: [], True: []}
            for seed in range(args.seeds):
                for guiding in (False, True):
                    image, seconds = render(name, args.spp, seed, guiding, os.path.join(tmp, "image.exr"))
                    runs[guiding].append((rel_mse(image, ref, ref_var), seconds))
            out = {"scene": name, "spp": args.spp, "seeds": args.seeds}
            for guiding, rows in runs.items():
                e, s = float(np.mean([r[0] for r in rows])), float(np.mean([r[1] for r in rows]))
                out["guided" if guiding else "unguided"] = {"rel_mse": e, "seconds": s, "efficiency": 1 / (e * s)}
            print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
