"""Files saved by an older warptrace keep their look: on load, settings saved with an older meaning are
rewritten in today's (``properties.SETTINGS_VERSION``), and on save every scene is stamped with the version.

Version 0 (every file saved before the version was stored): Max Bounces N counted diffuse reflections, which is
Cycles' Max Bounces N - 1, and there was no Diffuse Bounces. Such a scene gets Max Bounces N - 1 and Diffuse
Bounces at its maximum, so the old single setting stays the only limit and the render is the same.

Which scenes are version 0: a setting Blender did not store reads its default, so an old scene is one without a
stored ``settings_version`` that holds some warptrace setting or renders with warptrace (an untouched old
default, Max Bounces 12, then still means 12 reflections). A scene with neither was never set up for warptrace
(a new file, or one made with Cycles): it keeps today's defaults, which are Cycles'. Scenes made in a session
are stamped when saved (``save_pre``), so a saved file is never taken for an old one. The file already open
when the add-on is enabled is updated too (:class:`OpenFile`); in background mode that happens before the first
render or save, so a scene that a script makes in between, set to render with warptrace, is taken for an old
one (a limit: Blender tells an add-on of no new scene).
"""

from __future__ import annotations

import bpy
from bpy.app.handlers import persistent

from .properties import MAX_BOUNCES, SETTINGS_VERSION, WarptraceRenderSettings
from .ui import ENGINE_ID


def stored_settings(settings) -> list[str]:
    """The names of the settings a scene's ``warptrace`` holds a value of (the others read their default)."""
    names = [p.identifier for p in WarptraceRenderSettings.bl_rna.properties if p.identifier != "rna_type"]
    return [n for n in names if settings.is_property_set(n)]


def saved_version(scene) -> int:
    """The meaning of a loaded scene's settings: the stored version, 0 for a scene an older warptrace saved
    (module docstring), the current one for a scene never set up for warptrace."""
    settings = scene.warptrace
    if settings.is_property_set("settings_version"):
        return settings.settings_version
    if stored_settings(settings) or scene.render.engine == ENGINE_ID:
        return 0
    return SETTINGS_VERSION


def from_version_0(scene) -> str | None:
    """Max Bounces N (diffuse reflections) becomes Cycles' N - 1 with Diffuse Bounces at its maximum: the same
    kernel bounce count, so the same image. Returns a message where that cannot be (N = 0 drew emitters only,
    which Cycles' Max Bounces cannot express: it becomes 0, direct light)."""
    settings = scene.warptrace
    old = settings.max_bounces
    settings.max_bounces = max(old - 1, 0)
    settings.diffuse_bounces = MAX_BOUNCES
    if old == 0:
        return (f"Warp Trace: scene '{scene.name}' was saved with Max Bounces 0 (emitters only), which Cycles' "
                "Max Bounces cannot express; it is now 0, direct light only")
    return None


def update_scene(scene) -> list[str]:
    """Bring one scene's settings to the current version; the messages of what could not keep its look."""
    messages = []
    version = saved_version(scene)
    if version < 1:
        message = from_version_0(scene)
        if message:
            messages.append(message)
    scene.warptrace.settings_version = SETTINGS_VERSION
    return messages


def local_scenes():
    return [scene for scene in bpy.data.scenes if scene.library is None]


class OpenFile:
    """Whether the scenes of the file that was open when the add-on was enabled still wait for their update.

    They predate this version (a file opened before the add-on was enabled, e.g. ``blender -b old.blend
    --addons warptrace``, or after installing a newer warptrace). Add-ons register with bpy.data closed to
    them, so the update runs as soon as it can: at once in the bpy module, from a timer in Blender's window,
    and in background mode (no timers there) before the first render or save, whichever comes first."""

    waiting = False


def update_open_file() -> None:
    OpenFile.waiting = False
    for scene in local_scenes():
        for message in update_scene(scene):
            print(message)


@persistent
def update_loaded_file(*_args) -> None:
    update_open_file()


@persistent
def update_before_render(*_args) -> None:
    if OpenFile.waiting and bpy.app.background:  # (in the window, render_pre may run in the render's thread)
        update_open_file()


@persistent
def stamp_before_save(*_args) -> None:
    if OpenFile.waiting:
        update_open_file()
    for scene in local_scenes():
        if not scene.warptrace.is_property_set("settings_version") \
                or scene.warptrace.settings_version != SETTINGS_VERSION:
            scene.warptrace.settings_version = SETTINGS_VERSION


def update_from_timer():
    if OpenFile.waiting:
        update_open_file()
    return None  # once


HANDLERS = ((bpy.app.handlers.load_post, update_loaded_file), (bpy.app.handlers.save_pre, stamp_before_save),
            (bpy.app.handlers.render_pre, update_before_render))


def register():
    for handlers, handler in HANDLERS:
        if handler not in handlers:
            handlers.append(handler)
    OpenFile.waiting = True
    if isinstance(bpy.data, bpy.types.BlendData):
        update_open_file()
    else:
        bpy.app.timers.register(update_from_timer, first_interval=0.0)


def unregister():
    OpenFile.waiting = False
    if bpy.app.timers.is_registered(update_from_timer):
        bpy.app.timers.unregister(update_from_timer)
    for handlers, handler in HANDLERS:
        while handler in handlers:
            handlers.remove(handler)
