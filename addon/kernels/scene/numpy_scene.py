"""The numpy scene: the one interface between the Blender side (``engine``) and the renderer (``kernels``).

The exporter fills a :class:`Scene` once from the depsgraph; the kernels render it without Blender. It can be
saved to and loaded from ``.npz`` so that a scene exported here renders on a machine without Blender (a GPU box).

Conventions
-----------
- Positions are float32 and *relative to* ``origin`` (float64, world space): the exporter subtracts the camera
  position in float64 before the cast, so that a scene far from the world origin keeps its precision where the
  camera looks (the usual cure for far-from-origin acne, ../shared/docs/accuracy.md).
- The camera looks along its local -Z with +Y up (Blender's convention). Its view plane (at distance 1 for a
  perspective camera, the plane itself for an orthographic one) spans ``[-half_x, half_x] + shift_x`` by
  ``[-half_y, half_y] + shift_y``, as Cycles computes it from lens or ortho scale, sensor fit and shift.
- Images are ``(height, width, channels)`` with row 0 at the *bottom*, as Blender's render result stores them.
- Radiance is scene-linear RGB. ``material_emission`` is the emitted radiance (Cycles' emission strength is the
  radiance itself); ``material_albedo`` is the Lambertian reflectance in [0, 1].
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .normals import legacy_corners_as_vertices

# Blender's default surface when an object has no material (Cycles uses the same grey).
DEFAULT_ALBEDO = (0.8, 0.8, 0.8)


@dataclass
class Camera:
    """A perspective or orthographic camera, already converted to Cycles' view-plane conventions."""

    to_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    """(4, 4) float64: camera-to-world rotation and translation, no scale, translation relative to ``origin``."""
    projection: str = "PERSP"
    """'PERSP' or 'ORTHO'."""
    half_x: float = 0.5
    """Half width of the view plane: at distance 1 for PERSP (a tangent), in scene units for ORTHO."""
    half_y: float = 0.5
    shift_x: float = 0.0
    """View-plane offset in the same units (Cycles' shift times the fitted extent)."""
    shift_y: float = 0.0
    clip_start: float = 1e-3
    """Distance of the near clipping *plane* along the view axis (Cycles clips by planes, not spheres)."""
    clip_end: float = 1e6
    aperture_radius: float = 0.0
    """Thin-lens aperture radius in scene units (0: pinhole, no depth of field)."""
    focus_distance: float = 10.0
    """Distance of the plane in focus along the view axis."""


@dataclass
class Film:
    """How samples become pixels."""

    filter_type: str = "BOX"
    """'BOX' or 'BLACKMAN_HARRIS', sampled by filter importance sampling as Cycles does."""
    filter_width: float = 1.0
    """Filter width in pixels."""
    transparent: bool = False
    """Alpha is the coverage of camera rays; the world is hidden from camera rays (it still lights the scene)."""
    region_x: int = 0
    """Render region (Blender's render border): its lower-left pixel and size in the full frame; a width or
    height of 0 means the whole frame. The film covers the region only."""
    region_y: int = 0
    region_width: int = 0
    region_height: int = 0

    def region(self, width: int, height: int) -> tuple[int, int, int, int]:
        """(x, y, width, height) of the pixels to render in a ``width`` x ``height`` frame."""
        if self.region_width <= 0 or self.region_height <= 0:
            return 0, 0, width, height
        x = min(max(int(self.region_x), 0), width - 1)
        y = min(max(int(self.region_y), 0), height - 1)
        return x, y, min(int(self.region_width), width - x), min(int(self.region_height), height - y)


LIGHT_KINDS = {"POINT": 0, "SPOT": 1, "SUN": 2, "AREA_RECT": 3, "AREA_ELLIPSE": 4}
LIGHT_FLAGS = {"VISIBLE_CAMERA": 1, "HITTABLE": 2, "VISIBLE_DIFFUSE": 4}
"""Bits of ``Lights.flags``: seen by camera rays; hit by BSDF rays and combined by MIS; lights diffuse surfaces."""
OBJECT_VISIBILITY = {"CAMERA": 1, "DIFFUSE": 2, "SHADOW": 4, "HOLDOUT": 8}
"""Bits of ``Scene.object_visibility``: camera rays, diffuse (bounce) rays and shadow rays meet the object; the
object is a holdout (camera rays that meet it make the pixel transparent and black)."""
ALL_VISIBLE = 7
"""An object every kind of ray meets, not a holdout: Blender's defaults."""


def _zeros(*shape, dtype=np.float32):
    return lambda: np.zeros(shape, dtype)


@dataclass
class Lights:
    """Blender's light objects in Cycles' conventions (see lights/light_objects.py): K lights, one row each.
    Positions are relative to the scene's ``origin``, like the vertices."""

    kind: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(K,) LIGHT_KINDS value."""
    flags: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(K,) LIGHT_FLAGS bits."""
    soft_falloff: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    position: np.ndarray = field(default_factory=_zeros(0, 3))
    direction: np.ndarray = field(default_factory=_zeros(0, 3))
    """(K, 3) unit direction the light travels (spot axis, area normal, sun rays)."""
    axis_u: np.ndarray = field(default_factory=_zeros(0, 3))
    axis_v: np.ndarray = field(default_factory=_zeros(0, 3))
    spot_rows: np.ndarray = field(default_factory=_zeros(0, 3, 3))
    """(K, 3, 3) world-to-light rotation and scale (rows), for the spot's elliptic cone."""
    radiance: np.ndarray = field(default_factory=_zeros(0, 3))
    """(K, 3) radiance; intensity for r = 0 point and spot lights; irradiance for a sun of angle 0."""
    radius: np.ndarray = field(default_factory=_zeros(0))
    cos_half: np.ndarray = field(default_factory=_zeros(0))
    one_minus_cos_half: np.ndarray = field(default_factory=_zeros(0))
    spot_smooth: np.ndarray = field(default_factory=_zeros(0))
    area: np.ndarray = field(default_factory=_zeros(0))
    names: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.kind)


@dataclass
class Instances:
    """Meshes drawn many times (collection, geometry-nodes and particle instances): each unique mesh once, in
    object space, and each instance a transform, so that 10,000 copies of a mesh cost its triangles once.
    The rest of the scene's geometry is flattened into ``Scene.vertices``/``triangles``."""

    vertices: np.ndarray = field(default_factory=_zeros(0, 3))
    """(V, 3) float32 object-space vertices of every unique mesh, one after the other."""
    triangles: np.ndarray = field(default_factory=_zeros(0, 3, dtype=np.int32))
    """(T, 3) int32 indices local to their mesh's vertices."""
    triangle_slot: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(T,) material slot of each triangle (resolved per instance through ``instance_materials``)."""
    vertex_normals: np.ndarray | None = None
    """(V, 3) object-space shading normal of each vertex (as ``Scene.vertex_normals``), or None: all flat."""
    mesh_vertex_start: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))
    """(M + 1,) where each unique mesh's vertices start (and the end)."""
    mesh_triangle_start: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))
    instance_mesh: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(N,) unique mesh of each instance."""
    instance_transform: np.ndarray = field(default_factory=_zeros(0, 4, 4, dtype=np.float64))
    """(N, 4, 4) float64 object-to-world matrices, translation relative to the scene's ``origin``."""
    instance_material_start: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(N,) where each instance's slot-to-material table starts in ``instance_materials``."""
    instance_materials: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    instance_object: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(N,) index into ``Scene.object_names``."""

    def __len__(self) -> int:
        return len(self.instance_mesh)

    @property
    def num_meshes(self) -> int:
        return len(self.mesh_vertex_start) - 1


TEXTURE_CHANNELS = {"COLOR": 0, "ALPHA": 1, "LUMINANCE": 2}
"""What a factor reads of its source's RGBA: the colour, the alpha (as grey), the colour's luminance (as grey:
a colour socket read as a value)."""
FACTOR_SOURCES = {"IMAGE": 0, "ATTRIBUTE": 1}
IMAGE_INTERPOLATION = {"Closest": 0, "Linear": 1}
IMAGE_EXTENSION = {"REPEAT": 0, "EXTEND": 1, "CLIP": 2, "MIRROR": 3}


@dataclass
class Textures:
    """What materials read per hit: images, the triangles' UV maps and colour attributes per corner, and the
    albedo and emission of each material that varies over its surface, as a sum of terms, each a constant
    colour times a product of factors (an image or a colour attribute looked up at the hit). The node graph's
    linear parts (Mix by a texture, Multiply, Mix Shader, Strength) become such sums at export.

    A material whose term range is empty is constant: ``Scene.material_albedo`` (or ``material_emission``).
    Those hold every material's mean over its surface too (each texture's mean colour), by which lights are
    chosen. Images are scene-linear RGBA (sRGB decoded at export), row 0 at the bottom, as Blender stores them.
    Corners are in triangle order, (b0, b1, 1 - b0 - b1) weighting corners 0, 1, 2 as for the normals."""

    pixels: np.ndarray = field(default_factory=_zeros(0, 4))
    """(P, 4) float32: every image's RGBA, one after the other, row by row from the bottom."""
    image_start: np.ndarray = field(default_factory=_zeros(0, dtype=np.int64))
    image_width: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    image_height: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    image_interpolation: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(I,) IMAGE_INTERPOLATION value."""
    image_extension: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(I,) IMAGE_EXTENSION value: what lies outside [0, 1]²."""
    image_names: list[str] = field(default_factory=list)
    corner_uv: np.ndarray = field(default_factory=_zeros(0, 0, 3, 2))
    """(L, T, 3, 2) float32: UV map l of each of the world mesh's T triangles, per corner."""
    corner_colour: np.ndarray = field(default_factory=_zeros(0, 0, 3, 4))
    """(C, T, 3, 4) float32: colour attribute c per corner, scene-linear RGBA."""
    instance_corner_uv: np.ndarray = field(default_factory=_zeros(0, 0, 3, 2))
    """(L, Ti, 3, 2): the same for the triangles of the instanced meshes (Instances.triangles)."""
    instance_corner_colour: np.ndarray = field(default_factory=_zeros(0, 0, 3, 4))
    uv_names: list[str] = field(default_factory=list)
    """The name of each UV map l (for messages)."""
    colour_names: list[str] = field(default_factory=list)
    term_weight: np.ndarray = field(default_factory=_zeros(0, 3))
    """(N, 3) float32 constant colour of each term (may be negative: a Mix is A + f (B - A))."""
    term_factor_start: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int32))
    """(N + 1,) where each term's factors start (and the end)."""
    factor_source: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(F,) FACTOR_SOURCES value."""
    factor_index: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(F,) the image, or the colour attribute (index into corner_colour's first axis)."""
    factor_uv: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(F,) an image's UV map (index into corner_uv's first axis)."""
    factor_mapping: np.ndarray = field(default_factory=_zeros(0, 2, 3))
    """(F, 2, 3) float32 affine map of (u, v, 1) to the image's coordinates (a Mapping node, else identity)."""
    factor_channel: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(F,) TEXTURE_CHANNELS value."""
    factor_clamp: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(F,) 1: clamped to [0, 1] (a mix factor), 0: as it is."""
    material_albedo_terms: np.ndarray = field(default_factory=_zeros(0, 2, dtype=np.int32))
    """(M, 2) first and end term of each material's albedo (equal: constant)."""
    material_emission_terms: np.ndarray = field(default_factory=_zeros(0, 2, dtype=np.int32))
    luminance: np.ndarray = field(default_factory=lambda: np.array([0.2126729, 0.7151522, 0.0721750], np.float32))
    """(3,) weights of a colour's luminance (the scene-linear space's Y row; Rec. 709 unless the exporter says)."""

    @property
    def varying(self) -> bool:
        """Whether any material reads a texture or attribute (else the kernels carry no texture code)."""
        return bool(np.any(np.diff(self.material_albedo_terms, axis=1))
                    or np.any(np.diff(self.material_emission_terms, axis=1)))


@dataclass
class Environment:
    """An equirectangular image around the scene (Blender's Environment Texture in the world): the radiance
    that rays leaving the scene see in each direction is ``Scene.world_radiance`` plus the image's pixel there.
    Direction d (world space) reads the image at (u, v) = (1/2 - atan2(y, x) / 2π, 1 - acos(z) / π) of
    ``to_image`` d, Cycles' equirectangular mapping; u wraps, row 0 is the bottom (v = 0, the nadir)."""

    pixels: np.ndarray = field(default_factory=_zeros(0, 0, 4))
    """(H, W, 4) float32 scene-linear radiance (the world's Strength and colour factors multiplied in); empty:
    no environment."""
    interpolation: int = 1
    """IMAGE_INTERPOLATION value."""
    to_image: np.ndarray = field(default_factory=lambda: np.eye(3))
    """(3, 3) float64 rotation from world directions to the image's (the inverse of a Mapping node's)."""
    visible_camera: bool = True
    """Camera rays see it (the world's Ray Visibility > Camera); it lights the scene either way."""
    name: str = ""

    @property
    def present(self) -> bool:
        return self.pixels.size > 0


@dataclass
class Points:
    """Point clouds drawn as spheres, as Cycles draws them: P spheres in world space (relative to the scene's
    ``origin``), each with its radius and material."""

    centres: np.ndarray = field(default_factory=_zeros(0, 3))
    """(P, 3) float32."""
    radius: np.ndarray = field(default_factory=_zeros(0))
    material: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(P,) int32 index into the material arrays."""
    object: np.ndarray = field(default_factory=_zeros(0, dtype=np.int32))
    """(P,) int32 index into ``Scene.object_names``."""

    def __len__(self) -> int:
        return len(self.radius)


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
    film: Film = field(default_factory=Film)
    lights: Lights = field(default_factory=Lights)
    instances: Instances = field(default_factory=Instances)
    textures: Textures = field(default_factory=Textures)
    environment: Environment = field(default_factory=Environment)
    points: Points = field(default_factory=Points)
    """Point clouds, as spheres."""
    """The world's environment image, if it has one (its constant part is ``world_radiance``)."""
    """Images and per-corner data for materials that vary over their surface; empty when none does."""
    vertex_normals: np.ndarray | None = None
    """(V, 3) float32 shading normal of each vertex, interpolated over each triangle (smooth shading), or None:
    all faces flat. A zero normal shades with the triangle's own normal: the vertices of flat objects in a scene
    with smooth ones. Sharp edges and custom normals are split vertices (a vertex per distinct corner normal)."""
    world_radiance: np.ndarray = field(default_factory=lambda: np.zeros(3, np.float32))
    """(3,) float32 radiance of the uniform background."""
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) float64 world position that ``vertices`` and the camera translation are relative to."""
    triangle_object: np.ndarray | None = None
    """(T,) int32 index into ``object_names``, for messages that name the object at fault."""
    object_names: list[str] = field(default_factory=list)
    object_visibility: np.ndarray | None = None
    """(O,) int32 OBJECT_VISIBILITY flags of each object of ``object_names`` (Blender's Ray Visibility and
    Holdout), or None: every object seen by every ray, none a holdout."""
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
        if self.vertex_normals is not None:
            self.vertex_normals = np.ascontiguousarray(self.vertex_normals, np.float32).reshape(-1, 3)

    @property
    def num_triangles(self) -> int:
        return len(self.triangles)

    def save_npz(self, path) -> None:
        """Write the scene to ``path`` (``.npz``), loadable by :meth:`load_npz` without Blender."""
        arrays = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in _NESTED:
                arrays.update({f"{f.name}_{k}": np.asarray(v) for k, v in dataclasses.asdict(value).items()
                               if v is not None})
            elif value is not None:
                arrays[f.name] = np.asarray(value)
        np.savez_compressed(path, **arrays)

    @classmethod
    def load_npz(cls, path) -> "Scene":
        with np.load(path, allow_pickle=False) as data:
            kwargs = {}
            for name, kind in _NESTED.items():
                kwargs[name] = kind(**{f.name: _scalar(data[f"{name}_{f.name}"])
                                       for f in dataclasses.fields(kind) if f"{name}_{f.name}" in data})
            for f in dataclasses.fields(cls):
                if f.name not in _NESTED and f.name in data:
                    kwargs[f.name] = data[f.name]
            legacy = {k: data[k] for k in ("corner_normals", "instances_corner_normals") if k in data}
        for k in ("width", "height"):
            kwargs[k] = int(kwargs[k])
        for k in ("object_names", "material_names"):
            kwargs[k] = [str(s) for s in kwargs.get(k, [])]
        kwargs["lights"].names = [str(s) for s in kwargs["lights"].names]
        for k in ("image_names", "uv_names", "colour_names"):
            setattr(kwargs["textures"], k, [str(s) for s in getattr(kwargs["textures"], k)])
        scene = cls(**kwargs)
        if "corner_normals" in legacy:
            scene.vertices, scene.triangles, scene.vertex_normals, _ = legacy_corners_as_vertices(
                scene.vertices, scene.triangles, legacy["corner_normals"])
        if "instances_corner_normals" in legacy:
            inst = scene.instances
            split = legacy_corners_as_vertices(inst.vertices, inst.triangles, legacy["instances_corner_normals"],
                                               inst.mesh_vertex_start, inst.mesh_triangle_start)
            inst.vertices, inst.triangles, inst.vertex_normals, inst.mesh_vertex_start = split
        return scene


_NESTED = {"camera": Camera, "film": Film, "lights": Lights, "instances": Instances, "textures": Textures,
           "environment": Environment, "points": Points}


def _scalar(a: np.ndarray):
    if a.ndim:
        return a
    return a.item()
