"""Material, light and world thumbnails: Blender renders them with the scene's engine (``bl_use_preview``),
calling ``render`` with ``is_preview`` set on its own preview scene. warptrace renders them as it renders F12,
but small and fast, and quietly.

The preview scene is Blender's (its preview .blend, with the material on a sphere or the light or world in
it); its warptrace settings are the defaults, since that file has none. A thumbnail takes
:data:`PREVIEW_SETTINGS` instead: few samples, few bounces, no adaptive sampling, denoising or sample subset.
It reports errors only: a thumbnail is rendered again at every edit of its material, and the warnings a
material's nodes raise (a stood-in node, say) would fill the Info editor each time; F12 reports them.
"""

from __future__ import annotations

PREVIEW_SETTINGS = {
    "samples": 16, "time_limit": 0.0, "use_adaptive_sampling": False, "use_sample_subset": False,
    "max_bounces": 2, "diffuse_bounces": 2, "use_denoising": False,
}
"""What a thumbnail renders with, in place of the preview scene's settings: the material tab's 32 x 32 icon
takes 0.03 to 0.06 s on the 2-core VM (tests/test_gui.py's console); two bounces light the preview's sphere
and floor."""

previews: dict = {"renders": 0}
"""Thumbnails warptrace rendered in this Blender session ("renders") and the size of the last ("size"): for
scripts and tests, which cannot see which engine drew a thumbnail."""


def adapt(engine, settings):
    """(engine, settings) a render goes on with: for a thumbnail (``engine.is_preview``), the engine reporting
    errors only and the settings with :data:`PREVIEW_SETTINGS`; otherwise both as they are."""
    if not engine.is_preview:
        return engine, settings
    previews["renders"] += 1
    previews["size"] = (engine.resolution_x, engine.resolution_y)
    return QuietEngine(engine), PreviewSettings(settings)


class PreviewSettings:
    """The preview scene's ``scene.warptrace`` seen through :data:`PREVIEW_SETTINGS`."""

    def __init__(self, settings):
        self._settings = settings

    def __getattr__(self, name):
        if name in PREVIEW_SETTINGS:
            return PREVIEW_SETTINGS[name]
        return getattr(self._settings, name)


class QuietEngine:
    """The RenderEngine, but ``report`` passes on errors only (see the module's docstring)."""

    def __init__(self, engine):
        self._engine = engine

    def __getattr__(self, name):
        return getattr(self._engine, name)

    def report(self, kind, message):
        if "ERROR" in kind:
            self._engine.report(kind, message)
