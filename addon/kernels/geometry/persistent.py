"""The device geometry of the last render, kept for the next one (Blender's Persistent Data).

With Render Properties > Performance > Final Render > Persistent Data on, Blender keeps the render engine
between renders (an animation's frames, a re-render after a material or light change), and so the engine
keeps one of these.
A render whose sanitized geometry is the same, on the same device with the same BVH options, reuses the
triangle BVHs, vertices, normals and instances that the last render uploaded, and skips their build (most of
the time before the first sample of a large mesh: docs/decisions.md). Materials, lights, world, camera and
film are uploaded every time: they cost milliseconds. The geometry is recognised by a digest of its arrays,
not by Blender's update tags, so a change that Blender does not tag (a script editing a mesh) is seen too.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from ..options import BvhOptions
from ..scene import Instances, Scene


def geometry_key(scene: Scene, device: str, options: BvhOptions) -> bytes:
    """A digest of everything the geometry upload reads: the world mesh's vertices, triangles and normals, and
    every array of the instances (meshes, transforms, material tables), with the device and the options the
    trees are built with (BLAKE2b: about 1 GB/s)."""
    h = hashlib.blake2b(digest_size=20)
    h.update(f"{device}|{options!r}".encode())
    arrays = [scene.vertices, scene.triangles, scene.vertex_normals]
    arrays += [getattr(scene.instances, f.name) for f in dataclasses.fields(Instances)]
    for a in arrays:
        if a is None:
            h.update(b"none")
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        if a.size:
            h.update(memoryview(a.reshape(-1)).cast("B"))
    return h.digest()


class GeometryCache:
    """One render's uploaded geometry, found again by :func:`geometry_key`. Holds at most one scene's."""

    def __init__(self) -> None:
        self.key: bytes | None = None
        self.value = None

    def get(self, key: bytes):
        return self.value if key == self.key else None

    def put(self, key: bytes, value) -> None:
        self.key, self.value = key, value

    def clear(self) -> None:
        self.key = self.value = None
