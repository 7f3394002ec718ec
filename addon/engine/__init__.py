"""The Blender side of warptrace: everything that imports bpy (engine, export, properties, UI, versioning)."""

from . import properties, render_engine, ui, versioning, warmup

_MODULES = (properties, versioning, ui, render_engine, warmup)


def register():
    for module in _MODULES:
        module.register()


def unregister():
    for module in reversed(_MODULES):
        module.unregister()
