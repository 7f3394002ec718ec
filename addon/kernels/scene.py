"""The numpy scene: the one interface between the Blender side (``engine``) and the renderer (``kernels``).

The exporter fills a :class:`Scene` once from the depsgraph; the kernels render it without Blender. It can be
saved to and loaded from ``.npz`` so that a scene exported here renders on a machine without Blender (a GPU box).

Conventions
-----------
- Positions are float32 and *relative to* ``origin`` (float64, world space): the exporter subtracts the camera
  position in float64 before the cast, so that a scene far from the world origin keeps its precision where the
  camera looks (the usual cure for far-from-origin acne, ../shared/docs/accuracy.md).
- The camera looks along its local -Z with +Y up (Blender's convention). Its view plane at distance 1 spans
  ``[-tan_half_x, tan_half_x] + shift_x`` by ``[-tan_half_y, tan_half_y] + shift_y``, as Cycles computes it from
  lens, sensor fit and shift.
- Images are ``(height, width, channels)`` with row 0 at the *bottom*, as Blender's render result stores them.
- Radiance is scene-linear RGB. ``material_emission`` is the emitted radiance (Cycles' emission strength is the
  radiance itself); ``material_albedo`` is the Lambertian reflectance in [0, 1].
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

# Blender's default surface when an object has no material (Cycles uses the same grey).
DEFAULT_ALBEDO = (0.8, 0.8, 0.8)


@dataclass
class Camera:
    """A pinhole (perspective) camera, already converted to Cycles' view-plane conventions."""

    to_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    """(4, 4) float64: camera-to-world rotation and translation, no scale, translation relative to ``origin``."""
    tan_half_x: float = 0.5
    tan_half_y: float = 0.5
    shift_x: float = 0.0
    """View-plane offset at distance 1 (Cycles' shift times the fitted extent)."""
    shift_y: float = 0.0
    clip_start: float = 1e-3
    """Distance of the near clipping *plane* along the view axis (Cycles clips by planes, not spheres)."""
    clip_end: float = 1e6


@dataclass
class Scene:
    """Everything a render needs, as plain arrays. See the module docstring for the conventions."""

    width: int
    height: int
    camera: Camera
    vertices: np.ndarray
    """(V, 3) float32, relative to ``origin``."""
    triangles: np.ndarray
    """(T, 3) int32 indices into ``vertices``."""
    triangle_material: np.ndarray
    """(T,) int32 indices into the material arrays."""
    material_albedo: np.ndarray
    """(M, 3) float32 Lambertian albedo."""
    material_emission: np.ndarray
    """(M, 3) float32 emitted radiance (two-sided, as mesh emission in Cycles)."""
    world_radiance: np.ndarray = field(default_factory=lambda: np.zeros(3, np.float32))
    """(3,) float32 radiance of the uniform background."""
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) float64 world position that ``vertices`` and the camera translation are relative to."""
    triangle_object: np.ndarray | None = None
    """(T,) int32 index into ``object_names``, for messages that name the object at fault."""
    object_names: list[str] = field(default_factory=list)
    material_names: list[str] = field(default_factory=list)

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, np.float32).reshape(-1, 3)
        self.triangles = np.ascontiguousarray(self.triangles, np.int32).reshape(-1, 3)
        self.triangle_material = np.ascontiguousarray(self.triangle_material, np.int32).reshape(-1)
        self.material_albedo = np.ascontiguousarray(self.material_albedo, np.float32).reshape(-1, 3)
        self.material_emission = np.ascontiguousarray(self.material_emission, np.float32).reshape(-1, 3)
        self.world_radiance = np.asarray(self.world_radiance, np.float32).reshape(3)
        self.origin = np.asarray(self.origin, np.float64).reshape(3)
        if self.triangle_object is None:
            self.triangle_object = np.zeros(len(self.triangles), np.int32)
        self.triangle_object = np.ascontiguousarray(self.triangle_object, np.int32).reshape(-1)
        self.camera.to_world = np.asarray(self.camera.to_world, np.float64).reshape(4, 4)

    @property
    def num_triangles(self) -> int:
        return len(self.triangles)

    def save_npz(self, path) -> None:
        """Write the scene to ``path`` (``.npz``), loadable by :meth:`load_npz` without Blender."""
        cam = dataclasses.asdict(self.camera)
        arrays = {f"camera_{k}": np.asarray(v) for k, v in cam.items()}
        for f in dataclasses.fields(self):
            if f.name == "camera":
                continue
            arrays[f.name] = np.asarray(getattr(self, f.name))
        np.savez_compressed(path, **arrays)

    @classmethod
    def load_npz(cls, path) -> "Scene":
        with np.load(path, allow_pickle=False) as data:
            cam_fields = {f.name for f in dataclasses.fields(Camera)}
            cam = Camera(**{k: _scalar(data[f"camera_{k}"]) for k in cam_fields})
            kwargs = {f.name: data[f.name] for f in dataclasses.fields(cls) if f.name != "camera"}
        for k in ("width", "height"):
            kwargs[k] = int(kwargs[k])
        for k in ("object_names", "material_names"):
            kwargs[k] = [str(s) for s in kwargs[k]]
        return cls(camera=cam, **kwargs)


def _scalar(a: np.ndarray):
    return float(a) if a.ndim == 0 else a
