"""Persistent Data (Render Properties > Performance > Final Render): Blender keeps the engine between renders,
and warptrace keeps the BVHs with it while the geometry stays the same; the images are those of renders
without it."""

from __future__ import annotations

import pytest

pytest.importorskip("bpy")

import numpy as np

from support.blender import open_blend, render_to_exr
from tests.conftest import CORNELL_BLEND

pytestmark = pytest.mark.usefixtures("bpy_addon")


def render(bpy, path, persistent: bool):
    from addon.engine.final_render import last_render

    if bpy.context.scene.render.use_persistent_data != persistent:  # setting it (even unchanged) frees the data
        bpy.context.scene.render.use_persistent_data = persistent
    image = render_to_exr(bpy, str(path))
    return image, last_render["reused_geometry"]


def test_persistent_data_keeps_the_bvh_and_the_image(bpy_addon, tmp_path):
    bpy = bpy_addon
    open_blend(bpy, CORNELL_BLEND, percentage=12, samples=8, seed=3)
    bpy.context.scene.warptrace.device = "CPU"  # the same device every time, so the same image
    first, reused_first = render(bpy, tmp_path / "a.exr", True)
    second, reused_second = render(bpy, tmp_path / "b.exr", True)
    assert (reused_first, reused_second) == (False, True)
    assert np.array_equal(first, second)

    # A material change keeps the geometry; the image is that of a render without Persistent Data.
    material = next(m for m in bpy.data.materials if m.users and m.node_tree is not None
                    and any(n.type == "BSDF_DIFFUSE" or n.type == "BSDF_PRINCIPLED" for n in m.node_tree.nodes))
    node = next(n for n in material.node_tree.nodes if n.type in {"BSDF_DIFFUSE", "BSDF_PRINCIPLED"})
    node.inputs["Color" if node.type == "BSDF_DIFFUSE" else "Base Color"].default_value = (0.1, 0.9, 0.1, 1.0)
    kept, reused = render(bpy, tmp_path / "c.exr", True)
    fresh, reused_fresh = render(bpy, tmp_path / "d.exr", False)
    assert reused and not reused_fresh
    assert not np.array_equal(kept, first)
    assert np.array_equal(kept, fresh)

    # Moved geometry is built again, and renders as a fresh render does.
    render(bpy, tmp_path / "e.exr", True)  # fill the cache with the current geometry
    ob = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    ob.location.z += 0.05
    moved, reused_moved = render(bpy, tmp_path / "f.exr", True)
    moved_fresh, _ = render(bpy, tmp_path / "g.exr", False)
    assert not reused_moved
    assert np.array_equal(moved, moved_fresh)
    assert not np.array_equal(moved, fresh)
