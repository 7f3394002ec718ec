"""The Blender side of warptrace: everything that imports bpy (engine, export, properties, UI)."""

from . import properties, render_engine, ui

_MODULES = (properties, ui, render_engine)


def register():
    for module in _MODULES:
        module.register()


def unregister():
    for module in reversed(_MODULES):
        module.unregister()
