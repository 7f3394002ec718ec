"""warptrace: a Blender render engine whose path tracer is written in NVIDIA Warp.

Nothing here imports bpy at module level, so ``addon.kernels`` stays importable without Blender; the
Blender side is loaded by ``register()``.
"""

bl_info = {
    "name": "Warp Trace",
    "author": "warptrace developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Properties > Render > Render Engine",
    "description": "Path tracer for diffuse and emissive scenes, written in NVIDIA Warp (CUDA or all CPU cores)",
    "category": "Render",
}


def register():
    from .engine import register as register_engine

    register_engine()


def unregister():
    from .engine import unregister as unregister_engine

    unregister_engine()
