"""Object visibility through Blender: the Cornell box with one block the camera does not see, the other
casting no shadow, and a wall as a holdout, against Cycles rendering the same file."""

from __future__ import annotations

import pytest

pytest.importorskip("bpy")

import numpy as np

from support.blender import open_blend, render_to_exr
from support.cycles import configure_cycles
from support.stats import assert_agrees
from tests.conftest import CORNELL_BLEND

pytestmark = pytest.mark.usefixtures("bpy_addon")


def test_visibility_flags_render_as_in_cycles(bpy_addon, tmp_path, capfd):
    bpy = bpy_addon
    scene = open_blend(bpy, CORNELL_BLEND, percentage=25, samples=256, seed=5)
    scene.warptrace.use_adaptive_sampling = False
    objects = bpy.data.objects
    objects["TallBlock"].visible_camera = False  # still shadows and reflects
    objects["ShortBlock"].visible_shadow = False  # still seen
    objects["LeftWall"].is_holdout = True
    ours = render_to_exr(bpy, str(tmp_path / "ours.exr"))
    configure_cycles(scene, 256, bounces=scene.warptrace.max_bounces, seed=5)
    scene.cycles.diffuse_bounces = scene.warptrace.diffuse_bounces
    theirs = render_to_exr(bpy, str(tmp_path / "cycles.exr"), engine="CYCLES")
    # The holdout: transparent and black where the camera sees the wall (a fifth of the frame), in the same
    # pixels as Cycles' but for a few edge pixels (partly covered: 2 % of the frame at most).
    hole, theirs_hole = ours[..., 3] < 0.5, theirs[..., 3] < 0.5
    assert 0.1 < theirs_hole.mean() < 0.4
    assert np.all(ours[ours[..., 3] == 0.0][..., :3] == 0.0)
    assert np.mean(hole != theirs_hole) < 0.02 and abs(ours[..., 3].mean() - theirs[..., 3].mean()) < 0.01
    # Colour, premultiplied, region by region within the two renders' noise.
    assert_agrees(ours[..., :3], theirs[..., :3], grid=4, what="visibility flags vs Cycles")
    # Without the flags the tall block is seen and the short one shadows: the image must differ, or the test
    # would pass whether or not the flags were read.
    objects["TallBlock"].visible_camera = objects["ShortBlock"].visible_shadow = True
    objects["LeftWall"].is_holdout = False
    plain = render_to_exr(bpy, str(tmp_path / "plain.exr"))
    assert np.abs(plain[..., :3] - ours[..., :3]).mean() > 5 * np.abs(ours[..., :3] - theirs[..., :3]).mean()
