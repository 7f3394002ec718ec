"""Meshes: every visible object with geometry, modifiers applied, in world space, a material per triangle.

Objects come from ``depsgraph.object_instances``, so collection, geometry-nodes and particle instances are
included. Each distinct evaluated geometry is read once (``foreach_get`` into numpy, never a Python loop per
vertex or triangle) and transformed per instance; the world transform is applied in float64 relative to the
scene's ``origin`` and only then cast to float32.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from ...kernels.scene import ALL_VISIBLE, OBJECT_VISIBILITY, Instances, split_corner_normals
from .. import compat
from ..errors import ErrorLog
from .materials import MaterialParams, export_material
from .textures import needed_layers

GEOMETRY_TYPES = frozenset({"MESH", "CURVE", "SURFACE", "FONT", "META"})
"""Object types whose evaluated geometry is a mesh that warptrace draws."""
CONVERTED_TYPES = frozenset({"CURVE", "SURFACE", "FONT", "META"})
"""Those whose data is not a mesh: Blender (3.0+ for curves and text, later for surfaces and metaballs) hands
their evaluated mesh to render engines as an instance of its own, parented to the object, and the object itself
too; Cycles draws the instance. Such an object is converted here (``to_mesh``) only where no such instance came,
so that it is drawn once."""
UNDRAWN_TYPES = {"CURVES": "hair curves", "VOLUME": "volume"}
"""Geometry warptrace does not draw yet, each reported by name (Cycles draws hair as curves, volumes as
media). Point clouds are drawn as spheres (:func:`add_points`)."""


@dataclass
class LocalMesh:
    """One evaluated geometry in object space."""

    vertices: np.ndarray  # (V, 3) float32
    triangles: np.ndarray  # (T, 3) int32
    slots: np.ndarray  # (T,) int32 material slot of each triangle
    normals: np.ndarray | None = None  # (V, 3) float32 shading normal per vertex, None when all faces are flat
    uvs: dict = field(default_factory=dict)  # UV map name -> (T, 3, 2) float32 per triangle corner (textures.py)
    colours: dict = field(default_factory=dict)  # colour attribute name -> (T, 3, 4) float32


@dataclass
class MeshExport:
    """All triangles of the scene, world space relative to ``origin``, ready for the numpy Scene."""

    vertices: list = field(default_factory=list)
    triangles: list = field(default_factory=list)
    triangle_material: list = field(default_factory=list)
    triangle_object: list = field(default_factory=list)
    vertex_normals: list = field(default_factory=list)  # per object: (V, 3) world-space, or None (flat)
    corner_uvs: list = field(default_factory=list)  # per object: (triangles, {UV map: (T, 3, 2)})
    corner_colours: list = field(default_factory=list)  # per object: (triangles, {attribute: (T, 3, 4)})
    point_centres: list = field(default_factory=list)  # per point cloud: (P, 3) float32, relative to origin
    point_radius: list = field(default_factory=list)
    point_material: list = field(default_factory=list)
    point_object: list = field(default_factory=list)
    instance_corner_uvs: list = field(default_factory=list)  # the same per unique instanced mesh
    instance_corner_colours: list = field(default_factory=list)
    object_names: list[str] = field(default_factory=list)
    object_visibility: list[int] = field(default_factory=list)  # per object of object_names: its flags
    materials: list[MaterialParams] = field(default_factory=list)
    material_names: list[str] = field(default_factory=list)
    _material_index: dict = field(default_factory=dict)
    _vertex_count: int = 0

    def material_index(self, material, log: ErrorLog) -> int:
        key = material.name_full if material is not None else None
        if key not in self._material_index:
            self._material_index[key] = len(self.materials)
            self.materials.append(export_material(material, log))
            self.material_names.append(key or "(no material)")
        return self._material_index[key]

    def add_object(self, name: str, visibility: int) -> int:
        """A new object of ``object_names`` with its visibility flags: its index."""
        self.object_names.append(name)
        self.object_visibility.append(visibility)
        return len(self.object_names) - 1

    def add(self, name: str, local: LocalMesh, matrix: np.ndarray, origin: np.ndarray, slot_materials: np.ndarray,
            visibility: int = ALL_VISIBLE):
        with np.errstate(invalid="ignore", over="ignore"):  # NaN/Inf vertices: dropped, with a warning, later
            world = local.vertices.astype(np.float64) @ matrix[:3, :3].T + (matrix[:3, 3] - origin)
        self.vertices.append(world.astype(np.float32))
        if local.normals is not None and np.array_equal(matrix[:3, :3], np.eye(3)):
            self.vertex_normals.append(local.normals)  # no rotation or scale: the normals as they are
        elif local.normals is not None:
            # Normals transform by the inverse transpose, and are renormalized (non-uniform scale). Directions
            # need no float64: float32 keeps them to 1e-7, and halves the time on million-triangle meshes.
            inv_t = np.linalg.inv(matrix[:3, :3]).T.astype(np.float32)
            n = local.normals @ inv_t.T
            length = np.sqrt(np.einsum("ij,ij->i", n, n))
            n /= np.maximum(length, 1e-30)[:, None]
            self.vertex_normals.append(n)
        else:
            self.vertex_normals.append(None)
        slots = np.clip(local.slots, 0, len(slot_materials) - 1)
        triangle_material = slot_materials[slots]
        drawn = np.array([self.materials[m].visible for m in slot_materials])[slots]
        triangles = local.triangles if drawn.all() else local.triangles[drawn]  # wholly transparent: not drawn
        self.corner_uvs.append((len(triangles), {k: v if drawn.all() else v[drawn] for k, v in local.uvs.items()}))
        self.corner_colours.append((len(triangles), {k: v if drawn.all() else v[drawn]
                                                     for k, v in local.colours.items()}))
        self.triangles.append(triangles + self._vertex_count)
        self._vertex_count += len(local.vertices)
        self.triangle_material.append(triangle_material if drawn.all() else triangle_material[drawn])
        self.triangle_object.append(np.full(len(triangles), self.add_object(name, visibility), np.int32))

    def arrays(self):
        def cat(parts, shape, dtype):
            return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(shape, dtype)

        vertices = cat(self.vertices, (0, 3), np.float32)
        triangles = cat(self.triangles, (0, 3), np.int32)
        normals = None
        if any(n is not None for n in self.vertex_normals):
            normals = np.concatenate([flat_vertex_normals(len(v)) if n is None else n
                                      for n, v in zip(self.vertex_normals, self.vertices)])
        return (vertices, triangles, cat(self.triangle_material, (0,), np.int32),
                cat(self.triangle_object, (0,), np.int32), normals)


@contextmanager
def evaluated_mesh(ob):
    """The object's evaluated geometry as a temporary mesh, always released (``to_mesh_clear``)."""
    mesh = ob.to_mesh()
    try:
        yield mesh
    finally:
        ob.to_mesh_clear()


def read_local_mesh(ob, layers=None, log: ErrorLog | None = None) -> LocalMesh | None:
    """Vertices, triangles, material slots and shading normals of an evaluated object, by ``foreach_get``;
    with ``layers`` (called only where the object has triangles: the UV map and colour attribute names its
    materials read), those too, from the same evaluated mesh."""
    with evaluated_mesh(ob) as me:
        arrays = compat.mesh_arrays(me) if me is not None else None
        if arrays is None:
            return None
        local = local_mesh(*arrays)
        if layers is not None:
            add_corner_layers(ob, me, local, *layers(), log)
    return local


def local_mesh(vertices, triangles, slots, normals) -> LocalMesh:
    """compat.mesh_arrays' arrays as a LocalMesh, corner normals split into per-vertex ones."""
    if normals is None:
        return LocalMesh(vertices, triangles, slots)
    if normals[0] == "vertex":
        return LocalMesh(vertices, triangles, slots, normals[1])
    vertices, triangles, per_vertex = split_corner_normals(vertices, triangles, normals[1], normals[2])
    return LocalMesh(vertices, triangles, slots, per_vertex)


def flat_vertex_normals(count: int) -> np.ndarray:
    """The normals of a flat object's vertices in a scene with smooth ones: zero, which the kernels read as
    "shade with the triangle's own normal" (so flat faces cost no normals of their own)."""
    return np.zeros((count, 3), np.float32)


def slot_materials(ob, export: MeshExport, log: ErrorLog) -> np.ndarray:
    """Global material index of each of the object's material slots (at least one: the default)."""
    mats = [slot.material for slot in ob.material_slots] or [None]
    return np.array([export.material_index(m, log) for m in mats], np.int32)


INSTANCE_MIN_USES = 2
"""A mesh drawn at least this often is kept once and instanced; one drawn once is flattened into the
world-space mesh (one BVH traversal is cheaper than a top level and a bottom level)."""


def build_instances(meshes: list[LocalMesh], uses: list[tuple[int, np.ndarray, np.ndarray, int]],
                    origin: np.ndarray) -> Instances:
    """``uses``: (mesh index, object-to-world matrix, slot-to-material table, object index) per instance."""
    if not uses:
        return Instances()
    starts_v = np.cumsum([0] + [len(m.vertices) for m in meshes])
    starts_t = np.cumsum([0] + [len(m.triangles) for m in meshes])
    normals = None
    if any(m.normals is not None for m in meshes):
        normals = np.concatenate([flat_vertex_normals(len(m.vertices)) if m.normals is None else m.normals
                                  for m in meshes])
    # Every table covers every slot its mesh uses (a slot past the object's last one takes that last one, as
    # the flattened path clips it).
    need = [int(m.slots.max()) + 1 if len(m.slots) else 1 for m in meshes]
    tables = [np.concatenate([u[2], np.repeat(u[2][-1:], max(0, need[u[0]] - len(u[2])))]) for u in uses]
    table_start = np.cumsum([0] + [len(t) for t in tables])[:-1]
    transforms = np.stack([u[1] for u in uses]).astype(np.float64)
    transforms[:, :3, 3] -= origin
    return Instances(
        vertices=np.concatenate([m.vertices for m in meshes]).astype(np.float32),
        triangles=np.concatenate([m.triangles for m in meshes]).astype(np.int32),
        triangle_slot=np.concatenate([m.slots for m in meshes]).astype(np.int32),
        vertex_normals=normals,
        mesh_vertex_start=starts_v.astype(np.int64),
        mesh_triangle_start=starts_t.astype(np.int64),
        instance_mesh=np.array([u[0] for u in uses], np.int32),
        instance_transform=transforms,
        instance_material_start=table_start.astype(np.int32),
        instance_materials=np.concatenate(tables).astype(np.int32),
        instance_object=np.array([u[3] for u in uses], np.int32),
    )


def export_meshes(depsgraph, origin: np.ndarray, log: ErrorLog) -> tuple[MeshExport, Instances]:
    """The scene's geometry: meshes drawn once flattened into world space, meshes drawn often (and that do
    not emit, so that next-event estimation sees every emitter) as instances. Every object is drawn once:
    curves, text, surfaces and metaballs by their evaluated mesh (CONVERTED_TYPES)."""
    export = MeshExport()
    cache: dict = {}
    uses: dict = {}
    converted: list = []  # (object, matrix): non-mesh objects, drawn unless an evaluated mesh of theirs came
    meshed_parents: set = set()
    undrawn: dict = {}
    for inst in depsgraph.object_instances:
        ob = inst.object
        if not inst.show_self:
            continue
        if ob.type in UNDRAWN_TYPES:
            undrawn.setdefault((UNDRAWN_TYPES[ob.type], ob.original.name), None)
            continue
        if ob.type == "POINTCLOUD":
            add_points(export, ob, np.array(inst.matrix_world, np.float64), origin, log)
            continue
        if ob.type not in GEOMETRY_TYPES:
            continue
        # The instance's matrix is a reference that Blender reuses: copy it now.
        matrix = np.array(inst.matrix_world, np.float64)
        if ob.type in CONVERTED_TYPES and not inst.is_instance:
            converted.append((ob, matrix))
            continue
        parent = inst.parent if inst.is_instance else None
        geometry_of_parent = parent is not None and parent.type in CONVERTED_TYPES
        if geometry_of_parent:
            meshed_parents.add(parent.original.name_full)
        name = ob.name if not inst.is_instance or geometry_of_parent else f"{ob.name} (instance)"
        add_use(export, cache, uses, ob, matrix, name, log)
    for ob, matrix in converted:
        if ob.original.name_full not in meshed_parents:
            add_use(export, cache, uses, ob, matrix, ob.name, log)
    for kind, name in undrawn:
        log.warn(f"'{name}' ({kind}) is not drawn: warptrace renders meshes, and curves, text, surfaces and "
                 "metaballs as their meshes")

    meshes: list[LocalMesh] = []
    instance_uses = []
    for key, drawn in uses.items():
        local = cache[key]
        # Emitters are flattened, so that next-event estimation sees them; so are meshes with a surface that is
        # not drawn (its triangles are left out, which a shared mesh cannot do per instance).
        flatten = any(max(export.materials[m].emission) > 0 or not export.materials[m].visible
                      for _, table, _, _ in drawn for m in table)
        if len(drawn) >= INSTANCE_MIN_USES and not flatten:
            mesh_index = len(meshes)
            meshes.append(local)
            for matrix, table, name, visibility in drawn:
                instance_uses.append((mesh_index, matrix, table, export.add_object(name, visibility)))
        else:
            for matrix, table, name, visibility in drawn:
                export.add(name, local, matrix, origin, table, visibility)
    export.instance_corner_uvs = [(len(m.triangles), m.uvs) for m in meshes]
    export.instance_corner_colours = [(len(m.triangles), m.colours) for m in meshes]
    return export, build_instances(meshes, instance_uses, origin)


def object_visibility(ob, table: np.ndarray, export: MeshExport, log: ErrorLog) -> int:
    """The OBJECT_VISIBILITY flags of ``ob``: Blender's Object > Visibility > Ray Visibility (Camera, Diffuse,
    Shadow; every other kind of ray is diffuse in warptrace or absent) and Holdout, as Cycles reads them."""
    flags = sum(bit for bit, on in ((OBJECT_VISIBILITY["CAMERA"], ob.visible_camera),
                                    (OBJECT_VISIBILITY["DIFFUSE"], ob.visible_diffuse),
                                    (OBJECT_VISIBILITY["SHADOW"], ob.visible_shadow),
                                    (OBJECT_VISIBILITY["HOLDOUT"], ob.is_holdout)) if on)
    if not ob.visible_diffuse and any(max(export.materials[m].emission) > 0 for m in table):
        log.warn(f"object '{ob.name}' emits with Diffuse ray visibility off: diffuse rays pass through it, but "
                 "light sampling still lights surfaces with it (Cycles' does not)")
    return flags


def add_use(export: MeshExport, cache: dict, uses: dict, ob, matrix: np.ndarray, name: str, log: ErrorLog) -> None:
    """One drawing of object ``ob`` (its evaluated geometry read once per distinct mesh, into ``cache``)."""
    key = (ob.name_full, ob.data.as_pointer() if ob.data is not None else 0)
    if key not in cache:
        try:
            cache[key] = read_local_mesh(
                ob, lambda: needed_layers(export.materials, slot_materials(ob, export, log)), log)
        except RuntimeError as e:  # to_mesh refuses some objects; one bad object never aborts a render
            log.warn(f"object '{ob.name}' could not be converted to a mesh ({e}); skipped")
            cache[key] = None
    if cache[key] is not None:
        table = slot_materials(ob, export, log)
        read_corner_layers(ob, cache[key], *needed_layers(export.materials, table), log)
        uses.setdefault(key, []).append((matrix, table, name, object_visibility(ob, table, export, log)))


def read_corner_layers(ob, local: LocalMesh, uv_names: set, colour_names: set, log: ErrorLog) -> None:
    """Add to a cached ``local`` the UV maps and colour attributes that another object's materials read and it
    does not hold yet (the mesh read again: only a mesh shared by objects whose materials read other layers)."""
    if uv_names - local.uvs.keys() or colour_names - local.colours.keys():
        with evaluated_mesh(ob) as me:
            me.calc_loop_triangles()
            add_corner_layers(ob, me, local, uv_names, colour_names, log)


def add_corner_layers(ob, me, local: LocalMesh, uv_names: set, colour_names: set, log: ErrorLog) -> None:
    """Add to ``local`` the layers of evaluated mesh ``me`` (its loop triangles made) that it lacks; a layer
    the mesh does not have is zero, as Cycles reads a missing attribute, with a warning."""
    uv_names, colour_names = uv_names - local.uvs.keys(), colour_names - local.colours.keys()
    if not uv_names and not colour_names:
        return
    uvs, colours, missing = compat.corner_layers(me, sorted(uv_names), sorted(colour_names))
    n = len(local.triangles)
    if any(len(v) != n for v in (*uvs.values(), *colours.values())):
        log.warn(f"object '{ob.name}': its UV maps or colour attributes do not match its triangles; not read")
        uvs, colours = {}, {}
    local.uvs.update({k: uvs.get(k, np.zeros((n, 3, 2), np.float32)) for k in uv_names})
    local.colours.update({k: colours.get(k, np.zeros((n, 3, 4), np.float32)) for k in colour_names})
    if missing:
        log.warn(f"object '{ob.name}' lacks {' and '.join(missing)}, which its materials read: zero there, as in "
                 "Cycles")


def add_points(export: MeshExport, ob, matrix: np.ndarray, origin: np.ndarray, log: ErrorLog) -> None:
    """A point cloud's points as spheres in world space: centres transformed (float64, relative to
    ``origin``), radii scaled by the transform's mean scale (the cube root of its determinant; an unequal
    scale, which would make ellipsoids, is warned). Every point has the first material slot's material, as
    Cycles draws them (its point cloud sync gives every point shader 0, whatever ``material_index`` says)."""
    arrays = compat.pointcloud_arrays(ob.data) if ob.data is not None else None
    if arrays is None:
        return
    centres, radius, slots = arrays
    linear = matrix[:3, :3]
    scales = np.linalg.norm(linear, axis=0)
    if not np.allclose(scales, scales[0], rtol=1e-4):
        log.warn(f"point cloud '{ob.name}' is scaled unequally: drawn as spheres of its mean scale")
    with np.errstate(invalid="ignore", over="ignore"):  # NaN points: dropped, with a warning, later
        world = centres.astype(np.float64) @ linear.T + (matrix[:3, 3] - origin)
    table = slot_materials(ob, export, log)
    if np.any(slots != 0):
        log.warn(f"point cloud '{ob.name}': every point is drawn with its first material, as Cycles draws "
                 "them (its material_index is not read)")
    materials = np.full(len(radius), table[0], np.int32)
    if max(export.materials[table[0]].emission) > 0:
        log.warn(f"point cloud '{ob.name}' emits: its light is found by rays that meet it (next-event estimation "
                 "does not sample points), so it is noisier than an emissive mesh")
    export.point_centres.append(world.astype(np.float32))
    export.point_radius.append((radius * abs(np.linalg.det(linear)) ** (1.0 / 3.0)).astype(np.float32))
    export.point_material.append(materials.astype(np.int32))
    index = export.add_object(ob.name, object_visibility(ob, table, export, log))
    export.point_object.append(np.full(len(radius), index, np.int32))
