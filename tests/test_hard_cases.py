"""The hard cases (blend_scenes/hard/), rendered through Blender, each with a number: no leak, no acne, no
NaN, the same image at any scale or distance from the origin, broken input dropped with a message."""

from __future__ import annotations

import pytest

pytest.importorskip("bpy")

import numpy as np  # noqa: E402

from blend_scenes.hard import build_hard_scenes as hard  # noqa: E402
from support.blender import render_to_exr  # noqa: E402
from support.stats import assert_agrees  # noqa: E402

pytestmark = pytest.mark.usefixtures("bpy_addon")


def render(bpy, tmp_path, name, samples=32, bounces=7, seed=0):
    """Rendered with ``bounces`` as Cycles' Max Bounces (Total and Diffuse)."""
    s = bpy.context.scene.warptrace
    s.samples, s.max_bounces, s.diffuse_bounces, s.seed, s.device = samples, bounces, bounces, seed, "AUTO"
    return render_to_exr(bpy, str(tmp_path / f"{name}.exr"))


@pytest.fixture(scope="module")
def cornell_baseline(bpy_addon, tmp_path_factory):
    hard.cornell_transformed()
    bpy_addon.context.scene.render.resolution_percentage = 25
    return render(bpy_addon, tmp_path_factory.mktemp("base"), "base", samples=128, seed=1)


@pytest.mark.parametrize("offset, scale", [(1e5, 1.0), (1e6, 1.0), (0.0, 1e-4), (0.0, 1e4)])
def test_cornell_box_far_away_and_at_any_scale(bpy_addon, tmp_path, cornell_baseline, offset, scale):
    bpy = bpy_addon
    hard.cornell_transformed(offset=offset, scale=scale)
    bpy.context.scene.render.resolution_percentage = 25
    image = render(bpy, tmp_path, "moved", samples=128, seed=2)
    assert np.all(np.isfinite(image))
    # Acne darkens and leaks brighten regions: both show as a difference beyond the noise of the two renders.
    z = assert_agrees(image[..., :3], cornell_baseline[..., :3], grid=4, what=f"offset {offset:g}, scale {scale:g}")
    rel = image[..., :3].mean() / cornell_baseline[..., :3].mean() - 1
    # With the baseline's own seed: the camera-relative export makes a moved scene the very same floats.
    same_seed = render(bpy, tmp_path, "moved_seed1", samples=128, seed=1)[..., :3]
    identical = np.mean(same_seed == cornell_baseline[..., :3])
    print(f"\nMEASURED cornell offset {offset:g} scale {scale:g}: image mean {rel * 100:+.2f} % vs at the origin "
          f"(other seed), largest region |z| {max(abs(v).max() for v in z.values()):.2f}; same seed: "
          f"{identical * 100:.1f} % of values bit-identical")
    if scale == 1.0:
        assert identical == 1.0, "moving the scene changed the floats the renderer sees"


@pytest.mark.parametrize("variant", ["closed_box", "closed_box_separate_faces", "closed_box_thin_walls"])
def test_no_light_escapes_a_closed_box(bpy_addon, tmp_path, variant):
    hard.SCENES[variant]()
    image = render(bpy_addon, tmp_path, variant, samples=64)
    lit = np.count_nonzero(image[..., :3])
    print(f"\nMEASURED {variant}: {lit} lit values of {image[..., :3].size}, max {image[..., :3].max()}")
    assert lit == 0, f"{variant}: {lit} channel values lit by light that leaked (max {image[..., :3].max()})"


def test_coplanar_faces_do_not_shadow_each_other(bpy_addon, tmp_path):
    hard.coplanar_faces()
    image = render(bpy_addon, tmp_path, "coplanar", samples=16)[..., :3]
    print(f"\nMEASURED coplanar faces: pixels in [{image.min():.7f}, {image.max():.7f}] (0.25 and 0.75 exact)")
    # float32 radiance: 0.25 computed as albedo x world, to a few ulps.
    assert image.min() >= 0.25 * (1 - 1e-6), f"acne: darkest pixel {image.min()}"
    assert image.max() <= 0.75 * (1 + 1e-6)


def test_grazing_camera_rays_see_no_acne(bpy_addon, tmp_path):
    hard.grazing_plane()
    image = render(bpy_addon, tmp_path, "grazing", samples=16)[..., :3]
    print(f"\nMEASURED grazing plane: darkest pixel {image.min():.7f} (exact 0.5)")
    assert image.min() >= 0.5 * (1 - 1e-6), f"acne: darkest pixel {image.min()}"
    assert image.max() <= 1.0 + 1e-6
    # The lower half of the frame is plane, the upper part sky: both are there.
    assert np.isclose(image[-1].mean(), 0.5) and np.isclose(image[0].mean(), 1.0)


def test_camera_inside_an_object_sees_no_leak(bpy_addon, tmp_path):
    hard.camera_inside_object()
    image = render(bpy_addon, tmp_path, "inside", samples=32)
    print(f"\nMEASURED camera inside an object: max {image[..., :3].max()}")
    assert np.count_nonzero(image[..., :3]) == 0, image[..., :3].max()


def test_broken_geometry_is_dropped_with_a_message(bpy_addon, tmp_path, capfd):
    hard.broken_geometry()
    image = render(bpy_addon, tmp_path, "broken", samples=8)
    text = "".join(capfd.readouterr())
    assert np.all(np.isfinite(image))
    assert "NaN or infinite vertices were dropped" in text and "Broken" in text, text
    assert "degenerate (zero-area) triangles were dropped" in text, text


def test_albedo_out_of_range_is_clamped_with_a_message(bpy_addon, tmp_path, capfd):
    bpy = bpy_addon
    hard.albedo_out_of_range()
    image = render(bpy, tmp_path, "albedo", samples=8)[..., :3]
    text = "".join(capfd.readouterr())
    # Blender itself clamps a negative colour socket to 0; the value above 1 is ours to clamp.
    assert "clamped" in text and "TooBright" in text, text
    h, w = image.shape[:2]
    left, right = image[h // 2, w // 4], image[h // 2, 3 * w // 4]
    # A convex object under a uniform world: L = ρ Lw exactly, with ρ clamped to 1 and 0.
    assert np.allclose(left, 1.0) and np.allclose(right, 0.0), (left, right)
