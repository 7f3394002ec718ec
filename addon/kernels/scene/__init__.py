"""The numpy scene: the one interface between the Blender side (``addon/engine``) and the renderer.

Owns the :class:`Scene` dataclass (with its camera, film, lights and instances) and its conventions, its ``.npz``
form (so that a scene exported here renders on a machine without Blender), the per-vertex shading normals the
exporter makes from Blender's corners, and :func:`sanitize_scene`, which repairs bad input once, with a message
per repair, before anything is uploaded. Nothing here knows about BVHs, lights' sampling or devices.
"""

from .normals import split_corner_normals
from .numpy_scene import (
    ALL_VISIBLE,
    DEFAULT_ALBEDO,
    FACTOR_SOURCES,
    IMAGE_EXTENSION,
    IMAGE_INTERPOLATION,
    LIGHT_FLAGS,
    LIGHT_KINDS,
    OBJECT_VISIBILITY,
    TEXTURE_CHANNELS,
    Camera,
    Environment,
    Film,
    Instances,
    Lights,
    Points,
    Scene,
    Textures,
)
from .validate import sanitize_scene

__all__ = ["ALL_VISIBLE", "DEFAULT_ALBEDO", "FACTOR_SOURCES", "IMAGE_EXTENSION", "IMAGE_INTERPOLATION",
           "LIGHT_FLAGS", "LIGHT_KINDS", "OBJECT_VISIBILITY", "TEXTURE_CHANNELS", "Camera", "Environment", "Film",
           "Instances", "Lights", "Points", "Scene", "Textures", "sanitize_scene", "split_corner_normals"]
