"""A file as warptrace saved it before its settings took Cycles' meaning (settings version 0,
addon/engine/versioning.py): a closed furnace with Max Bounces 3, which then meant three diffuse reflections.
``tests/test_blender_conventions.py`` loads it with today's add-on and checks that it renders as it did.

The file must be written by the old add-on itself, so this takes the checkout to register it from, e.g.
(33b1650 is the last commit before the version was stored):

    git worktree add /tmp/wt_v0 33b1650
    PYTHONPATH=.blender-py blender -b --factory-startup --python-use-system-env \\
        --python blend_scenes/hard/build_settings_v0.py -- /tmp/wt_v0
    git worktree remove /tmp/wt_v0

(Debian's blender 3.4, as for the other hard scenes: its files open in every supported Blender; .blender-py
holds the numpy the old add-on imports.)
"""

from __future__ import annotations

import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
import builders  # noqa: E402

PATH = os.path.join(HERE, "settings_v0_furnace.blend")
ALBEDO, EMISSION, OLD_MAX_BOUNCES = 0.8, 1.0, 3
"""The furnace's albedo and emission, and its Max Bounces in the old meaning: Le (1 - ρ^(N+1)) / (1 - ρ)."""


def build(old_checkout: str) -> None:
    sys.path.insert(0, os.path.abspath(old_checkout))
    import addon

    assert os.path.dirname(os.path.abspath(addon.__file__)) == os.path.join(os.path.abspath(old_checkout), "addon")
    addon.register()
    settings_type = bpy.types.Scene.bl_rna.properties["warptrace"].fixed_type
    assert "settings_version" not in settings_type.properties, f"{old_checkout} already stores a version"
    scene = builders.empty_scene(16, 16)
    mat = builders.material("Furnace", "principled", (ALBEDO,) * 3, strength=EMISSION, emission=(1.0, 1.0, 1.0))
    builders.uv_sphere_object("Sphere", 2.0, mat, inward=True)
    builders.camera((0.0, 0.0, 0.0), (90.0, 0.0, 0.0))
    scene.render.engine = "WARPTRACE"
    scene.warptrace.samples = 64
    scene.warptrace.max_bounces = OLD_MAX_BOUNCES
    bpy.ops.wm.save_as_mainfile(filepath=PATH, compress=True)
    print(f"wrote {PATH}", flush=True)


if __name__ == "__main__":
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    if len(args) != 1:
        sys.exit("give the old checkout to register warptrace from (see the docstring)")
    build(args[0])
