"""The figures of docs/accuracy.md's "Render passes and denoising": warptrace's passes of the Cornell box
against Cycles' own, pass by pass, the Noise pass against the real error, and the error before and after
Denoise (the setting and the compositor's Denoise node), against the Cycles reference.

    .venv/bin/python tools/passes_figures.py [--samples 16]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import bpy  # noqa: E402

import addon  # noqa: E402
from addon.engine import compat  # noqa: E402
from support.blender import open_blend, render_passes  # noqa: E402
from support.cycles import configure_cycles  # noqa: E402
from support.exr import read_rgb  # noqa: E402
from support.metrics import rel_mse  # noqa: E402

CORNELL = os.path.join(ROOT, "blend_scenes", "cornell_box.blend")
REFERENCE = os.path.join(ROOT, "blend_scenes", "refs", "cornell_box_cycles.exr")
RELATIVE = {"Depth", "Denoising Depth"}


def cornell(samples: int, pattern: str = "SOBOL_BURLEY"):
    scene = open_blend(bpy, CORNELL, percentage=25, samples=samples, seed=3)
    scene.warptrace.use_adaptive_sampling = False
    scene.warptrace.sampling_pattern = pattern
    layer = scene.view_layers[0]
    layer.use_pass_z = layer.use_pass_position = layer.use_pass_normal = layer.use_pass_emit = True
    layer.warptrace.denoising_store_passes = layer.warptrace.pass_noise = True
    return scene


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=16)
    args = ap.parse_args(argv)
    addon.register()
    ref = read_rgb(REFERENCE)
    out = tempfile.mkdtemp()
    print(f"bpy {bpy.app.version_string}, Cornell box 64 px, {args.samples} samples")

    scene = cornell(args.samples)
    ours = render_passes(bpy, os.path.join(out, "ours.exr"))
    configure_cycles(scene, args.samples, bounces=7, seed=3)
    scene.view_layers[0].cycles.denoising_store_passes = True
    theirs = render_passes(bpy, os.path.join(out, "cycles.exr"), engine="CYCLES")
    for name in ("Depth", "Position", "Normal", "Denoising Normal", "Denoising Depth", "Denoising Albedo"):
        t = theirs[name][..., :ours[name].shape[-1]]
        diff = np.abs(ours[name] - t).max(axis=-1)
        if name in RELATIVE:
            diff = diff / np.maximum(np.abs(t).max(axis=-1), 1e-3)
        print(f"{name:18s} vs Cycles: median {np.median(diff):.3g}, 90th percentile {np.percentile(diff, 90):.3g}"
              + (" (relative)" if name in RELATIVE else ""))
    print(f"{'Emission':18s} vs Cycles: image mean {ours['Emission'].mean() / theirs['Emission'].mean() - 1:+.2%}")

    for pattern in ("SOBOL_BURLEY", "RANDOM"):
        scene = cornell(args.samples, pattern)
        scene.warptrace.use_denoising = True
        passes = render_passes(bpy, os.path.join(out, f"denoised_{pattern}.exr"))
        noisy, denoised = passes["Noisy Image"][..., :3], passes["Combined"][..., :3]
        ratio = np.sum((noisy - ref) ** 2) / np.sum(passes["Noise"] ** 2)
        print(f"{pattern}: relative MSE {rel_mse(noisy, ref):.5f}, Denoise setting {rel_mse(denoised, ref):.5f}; "
              f"squared error / squared Noise pass {ratio:.3f}")
        scene.warptrace.use_denoising = False
        tree, result = compat.new_compositor(scene)
        layers = tree.nodes.new("CompositorNodeRLayers")
        node = tree.nodes.new("CompositorNodeDenoise")
        tree.links.new(layers.outputs["Image"], node.inputs["Image"])
        tree.links.new(layers.outputs["Denoising Albedo"], node.inputs["Albedo"])
        tree.links.new(layers.outputs["Denoising Normal"], node.inputs["Normal"])
        tree.links.new(node.outputs[0], result)
        path = os.path.join(out, f"composited_{pattern}.exr")
        compat.set_still_output(scene.render.image_settings, "OPEN_EXR", "32")
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        print(f"{pattern}: compositor Denoise node {rel_mse(read_rgb(path), ref):.5f}")


if __name__ == "__main__":
    main()
