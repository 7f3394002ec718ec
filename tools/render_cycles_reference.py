"""Render a Cycles reference of a .blend, with settings matched to warptrace (../shared/docs/accuracy.md), and
store it as a small EXR with the noise of its pixels, so that tests can judge a difference against the noise
of both renders.

    .venv/bin/python tools/render_cycles_reference.py blend_scenes/cornell_box.blend \
        blend_scenes/refs/cornell_box_cycles.exr --size 64 --samples 8192 --runs 4

It renders ``--runs`` independent images (different seeds) and writes channels R, G, B, A (their mean) and
var.R, var.G, var.B, var.A: each pixel's variance of that mean, estimated from the spread of the runs
(s² / runs).
Matched settings: CPU; the pixel filter warptrace uses (default: Blackman-Harris 1.5 px, Cycles' and
warptrace's default); no clamping, denoising or adaptive sampling; every kind of Cycles' Max Bounces set to the
bounces warptrace makes (the smaller of its Max Bounces and Diffuse Bounces, counted as Cycles counts them).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import bpy  # noqa: E402

import addon  # noqa: E402
from addon.engine import compat  # noqa: E402
from addon.engine.properties import effective_bounces  # noqa: E402
from support.cycles import configure_cycles, use_diffuse_stand_ins  # noqa: E402
from support.exr import read_exr, write_exr  # noqa: E402
from support.metrics import reference_variance  # noqa: E402


def render_cycles(blend: str, size: int, samples: int, bounces: int | None, seed: int, path: str,
                  stand_ins: bool = False) -> float:
    """One Cycles render of ``blend`` at ``size`` pixels wide to an EXR, with the scene's own warptrace settings
    (bounces unless given, pixel filter) matched, and with ``stand_ins`` the shaders warptrace draws as
    diffuse replaced by that diffuse (support.cycles.use_diffuse_stand_ins); returns the seconds of render()."""
    if not hasattr(bpy.types.Scene, "warptrace"):
        addon.register()
    bpy.ops.wm.open_mainfile(filepath=os.path.abspath(blend))
    scene = bpy.context.scene
    if stand_ins:
        print(f"{use_diffuse_stand_ins()} shaders replaced by warptrace's diffuse stand-ins", flush=True)
    ours = scene.warptrace
    configure_cycles(scene, samples, effective_bounces(ours) if bounces is None else bounces, seed,
                     ours.pixel_filter_type, ours.filter_width)
    scene.render.resolution_percentage = 100
    aspect = scene.render.resolution_y / scene.render.resolution_x
    scene.render.resolution_x = size
    scene.render.resolution_y = max(1, round(size * aspect))
    compat.set_still_output(scene.render.image_settings, "OPEN_EXR", "32")
    scene.render.filepath = path
    t = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    return time.perf_counter() - t


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("blend")
    ap.add_argument("out")
    ap.add_argument("--size", type=int, default=64, help="image width in pixels (height keeps the aspect)")
    ap.add_argument("--samples", type=int, default=4096)
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--bounces", type=int, help="Cycles' Max Bounces, of every kind (default: the bounces the "
                    "scene's warptrace settings make)")
    ap.add_argument("--diffuse-stand-ins", action="store_true",
                    help="render the shaders warptrace stands in by a diffuse as that diffuse")
    args = ap.parse_args(argv)
    images = []
    with tempfile.TemporaryDirectory() as tmp:
        for run in range(args.runs):
            path = os.path.join(tmp, f"run{run}.exr")
            secs = render_cycles(args.blend, args.size, args.samples, args.bounces, seed=run, path=path,
                                 stand_ins=args.diffuse_stand_ins)
            ch = read_exr(path)
            images.append(np.stack([ch[c] for c in "RGBA"], axis=-1))
            print(f"run {run + 1}/{args.runs}: {args.samples} samples in {secs:.1f} s", flush=True)
    mean, var_of_mean = reference_variance(np.stack(images))
    channels = {c: mean[..., i] for i, c in enumerate("RGBA")}
    channels.update({f"var.{c}": var_of_mean[..., i] for i, c in enumerate("RGBA")})
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_exr(args.out, channels)
    print(f"wrote {args.out}: mean RGBA {mean.mean(axis=(0, 1)).round(5)}, "
          f"{args.runs} x {args.samples} samples at {mean.shape[1]}x{mean.shape[0]}")


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else None)
