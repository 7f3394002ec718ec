"""Fidelity: each feature's scene (blend_scenes/fidelity/) renders as Cycles renders it, within the noise of
both renders, over the image and over regions (the Cycles references are blend_scenes/refs/fidelity_*.exr)."""

from __future__ import annotations

import os

import pytest

pytest.importorskip("bpy")

import numpy as np  # noqa: E402

from blend_scenes.fidelity.build_fidelity_scenes import SCENES  # noqa: E402
from support.blender import render_to_exr  # noqa: E402
from support.exr import read_exr  # noqa: E402
from support.stats import assert_agrees  # noqa: E402
from tests.conftest import ROOT  # noqa: E402

pytestmark = pytest.mark.usefixtures("bpy_addon")

SAMPLES = 256


def reference(name: str) -> np.ndarray:
    ch = read_exr(os.path.join(ROOT, "blend_scenes", "refs", f"fidelity_{name}.exr"))
    return np.stack([ch[c] for c in "RGBA"], axis=-1)


def test_scene_files_hold_their_settings(bpy_addon):
    """The builders' render settings reach scene.warptrace in the saved files (a custom-property dict does not
    under Blender 5.x: blend_scenes/builders.warptrace_settings). The bounces as Cycles counts them: the files
    were saved with the older count, which the versioning brings to Cycles' on load."""
    from addon.engine.properties import effective_bounces

    bpy = bpy_addon
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_scenes", "fidelity", "film_wide_filter.blend"))
    settings = bpy.context.scene.warptrace
    assert (settings.pixel_filter_type, settings.filter_width, effective_bounces(settings)) == \
        ("BLACKMAN_HARRIS", 3.0, 7)
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_scenes", "fidelity", "lights_area.blend"))
    assert effective_bounces(bpy.context.scene.warptrace) == 5


@pytest.mark.parametrize("name", sorted(SCENES))
def test_matches_cycles(bpy_addon, tmp_path, name):
    bpy = bpy_addon
    ref = reference(name)
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_scenes", "fidelity", f"{name}.blend"))
    scene = bpy.context.scene
    scene.render.resolution_percentage = 100 * ref.shape[1] // scene.render.resolution_x
    scene.warptrace.samples = SAMPLES
    scene.warptrace.seed = 3
    image = render_to_exr(bpy, str(tmp_path / f"{name}.exr"))
    assert image.shape == ref.shape
    assert np.all(np.isfinite(image))
    channels = 4 if scene.render.film_transparent else 3
    z = assert_agrees(image[..., :channels], ref[..., :channels], grid=4, what=f"{name} vs Cycles")
    rel = image[..., :3].mean(axis=(0, 1)) / ref[..., :3].mean(axis=(0, 1)) - 1
    print(f"\nMEASURED fidelity {name}: image mean {np.round(rel * 100, 2).tolist()} % vs Cycles, "
          f"largest region |z| {max(np.abs(v).max() for v in z.values()):.2f}")
