"""Render passes and denoising through Blender (the bpy module): the passes Cycles' compositor setups use, with
Cycles' names and conventions (checked against Cycles' own passes of the same view), the noise pass against the
real error, and both ways of denoising (the Denoise setting, the compositor's Denoise node) against the
Cycles reference of the Cornell box."""

from __future__ import annotations

import pytest

pytest.importorskip("bpy")

import numpy as np

from addon.engine import compat
from support.blender import PASS_CHANNELS, open_blend, render_passes
from support.cycles import configure_cycles
from support.exr import read_exr
from support.metrics import rel_mse
from tests.conftest import CORNELL_BLEND, CORNELL_REF

pytestmark = pytest.mark.usefixtures("bpy_addon")

SAMPLES = 16


def reference() -> np.ndarray:
    ch = read_exr(CORNELL_REF)
    return np.stack([ch[c] for c in "RGB"], axis=-1)


def cornell(bpy, passes: bool = True):
    """The Cornell box at the reference's 64 px, 16 samples, every pixel sampled alike."""
    scene = open_blend(bpy, CORNELL_BLEND, percentage=25, samples=SAMPLES, seed=3)
    scene.warptrace.use_adaptive_sampling = False
    layer = scene.view_layers[0]
    if passes:
        layer.use_pass_z = layer.use_pass_position = layer.use_pass_normal = layer.use_pass_emit = True
        layer.warptrace.denoising_store_passes = True
        layer.warptrace.pass_debug_sample_count = layer.warptrace.pass_noise = True
    return scene


def test_passes_are_cycles_passes(bpy_addon, tmp_path):
    bpy = bpy_addon
    cornell(bpy)
    ours = render_passes(bpy, str(tmp_path / "ours.exr"))
    for name in PASS_CHANNELS:
        assert name in ours, f"no {name} pass (passes: {sorted(ours)})"
        assert np.all(np.isfinite(ours[name])), name
    assert np.all(ours["Debug Sample Count"] == SAMPLES)

    # Cycles' own passes of the same view. Per pixel they differ where the samples differ: Depth and Position
    # are one sample's (its point in the pixel differs from Cycles'), Normal and the denoising data are means of
    # 16 samples (pixels on an edge see a different mix). So the median pixel and the 90th percentile are
    # bounded, at about twice what a correct pass measures (measured on this scene, docs/accuracy.md); a wrong
    # convention (ray length for z depth, a missing camera origin, a flipped or world-space normal, albedo
    # without the light seen) moves the median pixel by far more.
    scene = bpy.context.scene
    configure_cycles(scene, SAMPLES, bounces=7, seed=3)
    scene.view_layers[0].cycles.denoising_store_passes = True
    theirs = render_passes(bpy, str(tmp_path / "cycles.exr"), engine="CYCLES")
    bounds = {  # pass: (relative?, median bound, 90th percentile bound)
        "Depth": (True, 0.01, 0.06), "Position": (False, 0.06, 0.2), "Normal": (False, 1e-3, 0.15),
        "Denoising Normal": (False, 1e-3, 0.15), "Denoising Depth": (True, 0.005, 0.02),
        "Denoising Albedo": (False, 1e-3, 0.05),
    }
    if bpy.app.version < (5, 3, 0):
        # Cycles before 5.3 left the denoising depth of rays that meet nothing at 0 (5.3 takes the far clip
        # plane, as warptrace does): there only the median pixel, which sees the box, compares.
        bounds["Denoising Depth"] = (True, 0.005, np.inf)
    for name, (relative, median_bound, p90_bound) in bounds.items():
        ref = theirs[name][..., :ours[name].shape[-1]]
        diff = np.abs(ours[name] - ref).max(axis=-1)
        if relative:
            diff = diff / np.maximum(np.abs(ref).max(axis=-1), 1e-3)
        median, p90 = np.median(diff), np.percentile(diff, 90)
        assert median <= median_bound and p90 <= p90_bound, f"{name} vs Cycles: median {median:.3g}, p90 {p90:.3g}"
    # The light seen directly (a few % of the pixels): the same mean to the noise of its edge pixels.
    assert abs(ours["Emission"].mean() / theirs["Emission"].mean() - 1.0) < 0.05


def test_noise_pass_is_the_size_of_the_error(bpy_addon, tmp_path):
    bpy = bpy_addon
    scene = cornell(bpy)
    # Independent samples: the noise pass is the standard error of a mean of independent samples (with
    # Sobol-Burley's stratified ones the real error is smaller than that, by about 3x on this scene).
    scene.warptrace.sampling_pattern = "RANDOM"
    ours = render_passes(bpy, str(tmp_path / "ours.exr"))
    error = ours["Combined"][..., :3] - reference()
    # The noise pass estimates each pixel's standard error from its own 16 samples: over the image's 12,288
    # pixel channels, the squared error and the squared noise estimate have the same expectation (the
    # reference's own variance, 32,768 samples a pixel, is negligible). The ratio of their sums varies by
    # some 10 % from seed to seed (the light's bright, noisy pixels dominate both): 0.7 to 1.4.
    ratio = float(np.sum(error**2) / np.sum(ours["Noise"] ** 2))
    assert 0.7 < ratio < 1.4, ratio


def test_denoise_setting_lowers_the_error_and_keeps_the_noisy_image(bpy_addon, tmp_path):
    bpy = bpy_addon
    ref = reference()
    scene = cornell(bpy, passes=False)
    noisy = render_passes(bpy, str(tmp_path / "noisy.exr"))["Combined"][..., :3]
    scene.warptrace.use_denoising = True
    out = render_passes(bpy, str(tmp_path / "denoised.exr"))
    assert np.array_equal(out["Noisy Image"][..., :3], noisy), "Noisy Image must be the image before denoising"
    before, after = rel_mse(noisy, ref), rel_mse(out["Combined"][..., :3], ref)
    # A 16-sample Cornell box: OIDN with albedo and normal removes most of the noise (measured: see
    # docs/accuracy.md); a denoiser that did nothing, or smeared the walls' colours, would not halve it.
    assert after < 0.5 * before, (before, after)


def test_compositor_denoise_node_gets_albedo_and_normal(bpy_addon, tmp_path):
    bpy = bpy_addon
    ref = reference()
    scene = cornell(bpy, passes=False)
    scene.view_layers[0].warptrace.denoising_store_passes = True
    noisy = render_passes(bpy, str(tmp_path / "noisy.exr"))["Combined"][..., :3]
    tree, result = compat.new_compositor(scene)
    layers = tree.nodes.new("CompositorNodeRLayers")
    assert {"Denoising Albedo", "Denoising Normal"} <= {o.name for o in layers.outputs}
    denoise = tree.nodes.new("CompositorNodeDenoise")
    tree.links.new(layers.outputs["Image"], denoise.inputs["Image"])
    tree.links.new(layers.outputs["Denoising Albedo"], denoise.inputs["Albedo"])
    tree.links.new(layers.outputs["Denoising Normal"], denoise.inputs["Normal"])
    tree.links.new(denoise.outputs[0], result)
    compat.set_still_output(scene.render.image_settings, "OPEN_EXR", "32")
    scene.render.filepath = str(tmp_path / "composited.exr")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    ch = read_exr(tmp_path / "composited.exr")
    composited = np.stack([ch[c] for c in "RGB"], axis=-1)
    before, after = rel_mse(noisy, ref), rel_mse(composited, ref)
    assert after < 0.5 * before, (before, after)
