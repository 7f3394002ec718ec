"""Every difference between the Blender versions warptrace supports (3.4, 5.0, 5.3) lives here, nowhere else.

Facts from ../shared/docs/blender.md, checked against each version's API.
"""

from __future__ import annotations

import bpy
import numpy as np

VERSION = bpy.app.version

# Material and world panels are EEVEE's (not BLENDER_RENDER's), by the same names in 3.4 and 4.2+.
_MATERIAL_WORLD_PANELS = ("EEVEE_MATERIAL_PT_context_material", "EEVEE_MATERIAL_PT_surface", "EEVEE_WORLD_PT_surface")
# Panels of BLENDER_RENDER that make no sense for a path tracer, and the light panels warptrace draws itself
# (ui.WarptraceLightPanel): Blender's BLENDER_RENDER Light panel has only the type in 3.4 and 5.x (EEVEE's,
# which 3.4 fills with EEVEE's factors, has the rest), 3.4's Area Shape repeats it, and the Beam Shape (Spot
# Shape in 3.4) sits under EEVEE's Light panel; 3.4's Falloff Curve is a setting Cycles does not use either.
EXCLUDED_PANELS = frozenset({"VIEWLAYER_PT_filter", "VIEWLAYER_PT_layer_passes", "DATA_PT_light", "DATA_PT_area",
                             "DATA_PT_spot", "DATA_PT_falloff_curve"})


def extra_panel_names() -> tuple[str, ...]:
    """Material and world panels to show for our engine besides those marked BLENDER_RENDER."""
    return _MATERIAL_WORLD_PANELS


def principled_emission_color(node):
    """The Principled BSDF's emission colour socket: 'Emission Color' since 4.0, 'Emission' before."""
    return node.inputs.get("Emission Color") or node.inputs.get("Emission")


def set_still_output(image_settings, file_format: str, color_depth: str, color_mode: str = "RGBA") -> None:
    """Save renders as still images in ``file_format`` (e.g. 'OPEN_EXR', '32', with alpha), also from a file
    saved for video output: since 5.0 such a file's ``media_type`` is 'VIDEO' and its formats are the video
    ones until it is set back to 'IMAGE'; 3.4 lists every format under ``file_format``. (A video's colour mode
    is RGB: it is set too.) 'OPEN_EXR_MULTILAYER' (every pass in one file) is the only format of the media type
    'MULTI_LAYER_IMAGE' since 5.0."""
    if file_format == "OPEN_EXR_MULTILAYER" and hasattr(image_settings, "media_type"):
        image_settings.media_type = "MULTI_LAYER_IMAGE"
    elif getattr(image_settings, "media_type", "IMAGE") not in {"IMAGE", file_format}:
        image_settings.media_type = "IMAGE"
    if image_settings.file_format != file_format:
        image_settings.file_format = file_format
    image_settings.color_depth = color_depth
    image_settings.color_mode = color_mode


def uses_nodes(idblock) -> bool:
    """Whether a material or world is defined by its node tree. ``use_nodes`` is deprecated in 5.0 (node
    trees are always used there) but still readable; 3.4 needs it."""
    if getattr(idblock, "node_tree", None) is None:
        return False
    if VERSION >= (5, 0, 0):
        return True
    return bool(getattr(idblock, "use_nodes", False))


def output_node(node_tree):
    """The active output node that Cycles would use (targets 'CYCLES' or 'ALL')."""
    try:
        return node_tree.get_output_node("CYCLES")
    except (AttributeError, TypeError):  # world trees before they had it; keep the first active output
        for node in node_tree.nodes:
            if node.type in {"OUTPUT_MATERIAL", "OUTPUT_WORLD"} and node.is_active_output:
                return node
    return None


def mesh_arrays(mesh):
    """(vertices (V, 3) float32, triangles (T, 3) int32, material slot per triangle (T,) int32, shading normals
    (:func:`mesh_normals`)) of an evaluated mesh, or None when it has no triangles; ``foreach_get`` into numpy only.

    Where Blender has them (3.6+), the generic attributes (``position``, the face attribute ``material_index``,
    the corner attribute ``.corner_vert``) and ``loop_triangle_polygons`` are read: they are copied as whole
    arrays, while ``loop_triangles`` properties go through RNA item by item (far slower: docs/decisions.md).
    So at most one such property is read, the corners of each triangle, and the vertex of each corner comes
    from ``.corner_vert``. Where every face is a triangle, not even that: loop triangle i is then face i with
    corners 3i, 3i + 1, 3i + 2 (Blender keeps a face's corners contiguous, in face order, and a triangle face as
    it is), so the triangles are ``.corner_vert`` itself.
    """
    mesh.calc_loop_triangles()
    tris = mesh.loop_triangles
    n_t = len(tris)
    if n_t == 0:
        return None
    position = mesh.attributes.get("position")
    verts = np.empty(len(mesh.vertices) * 3, np.float32)
    if position is not None and position.data_type == "FLOAT_VECTOR":
        position.data.foreach_get("vector", verts)
    else:
        mesh.vertices.foreach_get("co", verts)
    corner_vert = mesh.attributes.get(".corner_vert")
    n_corners = len(mesh.loops)
    corners = None  # the corner (loop) of each triangle corner, where read
    identity = False  # triangle i's corners are 3i, 3i + 1, 3i + 2
    if corner_vert is not None and corner_vert.domain == "CORNER" and corner_vert.data_type == "INT":
        vertex_of_corner = np.empty(n_corners, np.int32)
        corner_vert.data.foreach_get("value", vertex_of_corner)
        identity = n_t == len(mesh.polygons) and n_corners == 3 * n_t  # every face a triangle
        if identity:
            idx = vertex_of_corner
        else:
            corners = triangle_corners(tris)
            idx = vertex_of_corner[corners]
    else:
        idx = np.empty(n_t * 3, np.int32)
        tris.foreach_get("vertices", idx)
    slots = np.zeros(n_t, np.int32)
    tri_polygons = getattr(mesh, "loop_triangle_polygons", None)
    if tri_polygons is not None:
        material = mesh.attributes.get("material_index")
        if material is not None and material.domain == "FACE":
            per_face = np.empty(len(mesh.polygons), np.int32)
            material.data.foreach_get("value", per_face)
            polygon = np.empty(n_t, np.int32)
            tri_polygons.foreach_get("value", polygon)
            slots = per_face[polygon]
    else:
        tris.foreach_get("material_index", slots)
    return verts.reshape(-1, 3), idx.reshape(-1, 3), slots, mesh_normals(mesh, tris, idx, corners, identity)


def triangle_corners(tris) -> np.ndarray:
    """(T * 3,) int32 the corner (loop) of each corner of the loop triangles ``tris`` (an RNA read per item)."""
    corners = np.empty(len(tris) * 3, np.int32)
    tris.foreach_get("loops", corners)
    return corners


def corner_layers(mesh, uv_names, colour_names):
    """UV maps and colour attributes of an evaluated mesh at its loop triangles' corners: ({name: (T, 3, 2)
    float32}, {name: (T, 3, 4) float32 scene-linear RGBA}, [names it lacks]). The name '' is the mesh's active
    render UV map or colour attribute. ``calc_loop_triangles`` must have run (mesh_arrays runs it).

    UV maps are read from ``uv_layers[name].uv`` (3.5+; ``.data`` before); colour attributes from
    ``color_attributes`` (3.2+), whose ``color`` is scene-linear for byte and float colours alike, per point
    or per corner."""
    tris = mesh.loop_triangles
    n_t = len(tris)
    corners = triangle_corners(tris)
    missing = []
    uvs = {}
    for name in uv_names:
        layer = next((lay for lay in mesh.uv_layers if lay.active_render), None) if name == "" \
            else mesh.uv_layers.get(name)
        if layer is None:
            missing.append(f"UV map '{name}'" if name else "a UV map")
            continue
        values = np.empty(len(mesh.loops) * 2, np.float32)
        (layer.uv if hasattr(layer, "uv") else layer.data).foreach_get("vector" if hasattr(layer, "uv") else "uv",
                                                                        values)
        uvs[name] = values.reshape(-1, 2)[corners].reshape(n_t, 3, 2)
    colours = {}
    attributes = getattr(mesh, "color_attributes", None)
    for name in colour_names:
        attr = None
        if attributes is not None:
            if name == "":
                index = getattr(attributes, "render_color_index", -1)
                attr = attributes[index] if 0 <= index < len(attributes) else None
            else:
                attr = attributes.get(name)
        if attr is None or attr.domain not in {"POINT", "CORNER"}:
            missing.append(f"colour attribute '{name}'" if name else "a colour attribute")
            continue
        values = np.empty(len(attr.data) * 4, np.float32)
        attr.data.foreach_get("color", values)
        values = values.reshape(-1, 4)
        if attr.domain == "CORNER":
            colours[name] = values[corners].reshape(n_t, 3, 4)
        else:
            vertex_of_corner = np.empty(n_t * 3, np.int32)
            tris.foreach_get("vertices", vertex_of_corner)
            colours[name] = values[vertex_of_corner].reshape(n_t, 3, 4)
    return uvs, colours, missing


def _all_faces_flat(mesh) -> bool:
    """Before Blender 4.1 (no ``normals_domain``): no custom normals and no smooth face."""
    if mesh.has_custom_normals:
        return False
    smooth = np.empty(len(mesh.polygons), bool)
    mesh.polygons.foreach_get("use_smooth", smooth)
    return not smooth.any()


def mesh_normals(mesh, tris, vertices, corners=None, identity=False):
    """Blender's shading normals of an evaluated mesh, as Blender computes them (smooth shading, sharp edges,
    custom split normals): None when every face is flat; ("vertex", (V, 3)) when they are the vertex normals;
    ("corner", (T, 3, 3) at the corners of the loop triangles ``tris``, (V, 3) vertex normals) otherwise.
    ``vertices`` are the triangles' T * 3 vertices, ``corners`` their corners where already read, or 3i, 3i + 1,
    3i + 2 where ``identity`` (else read here, only if needed).

    Blender 4.1+ has ``corner_normals``, and says in ``normals_domain`` where the normals vary: per face (all
    flat), per vertex (smooth, no sharp edge, no custom normal: 0.66M vertex normals read instead of 3.9M
    corners) or per corner. Before 4.1, ``calc_normals_split`` fills ``loops[].normal`` and ``vertices[].normal``
    holds the vertex normals."""
    domain = getattr(mesh, "normals_domain", None)
    if domain == "FACE":
        return None
    vertex_normals = np.empty(len(mesh.vertices) * 3, np.float32)
    if VERSION >= (4, 1, 0):
        mesh.vertex_normals.foreach_get("vector", vertex_normals)
    else:
        mesh.vertices.foreach_get("normal", vertex_normals)
    vertex_normals = vertex_normals.reshape(-1, 3)
    if domain == "POINT":
        return "vertex", vertex_normals
    if domain is None and _all_faces_flat(mesh):
        return None
    n_loops = len(mesh.loops)
    normals = np.empty(n_loops * 3, np.float32)
    if VERSION >= (4, 1, 0):
        mesh.corner_normals.foreach_get("vector", normals)
    else:
        mesh.calc_normals_split()
        mesh.loops.foreach_get("normal", normals)
    if identity:
        return "corner", normals.reshape(-1, 3, 3), vertex_normals
    if corners is None:
        corners = triangle_corners(tris)
    return "corner", normals.reshape(-1, 3)[corners].reshape(-1, 3, 3), vertex_normals


def write_pass(render_pass, pixels) -> None:
    """Copy (H, W, C) float32 pixels into a render pass. Blender 3.4's ``rect.foreach_set`` takes one item
    per pixel (an (N, C) array); 4.x and later take the flat array."""
    channels = pixels.shape[-1]
    if VERSION >= (4, 0, 0):
        render_pass.rect.foreach_set(pixels.reshape(-1))
    else:
        render_pass.rect.foreach_set(pixels.reshape(-1, channels))


def image_shader():
    """The builtin shader that draws a texture on a 2D rectangle (attributes ``pos``, ``texCoord``; sampler
    ``image``), as gpu_extras' draw_texture_2d of each version uses: '2D_IMAGE' before 4.0, 'IMAGE' since (4.0
    dropped the 2D_ names). Drawing only: ``gpu`` is imported here, not at start-up (background mode lacks it)."""
    import gpu

    return gpu.shader.from_builtin("IMAGE" if VERSION >= (4, 0, 0) else "2D_IMAGE")


# Principled BSDF layers warptrace does not model (export/shader_graph.py stands them in): (what to call it,
# socket names 4.0+ then 3.x, value at which the layer is absent).
PRINCIPLED_UNMODELLED = (
    ("metallic", ("Metallic",), 0.0),
    ("specular", ("Specular IOR Level", "Specular"), 0.0),
    ("transmission", ("Transmission Weight", "Transmission"), 0.0),
    ("coat", ("Coat Weight", "Clearcoat"), 0.0),
    ("sheen", ("Sheen Weight", "Sheen"), 0.0),
    ("subsurface", ("Subsurface Weight", "Subsurface"), 0.0),
    ("alpha", ("Alpha",), 1.0),
)


def light_soft_falloff(light) -> bool:
    """Whether a point or spot light of radius r is a disk facing the shading point (Blender 3.x, and 4.1+
    with Soft Falloff, its default) rather than a sphere (4.0, or Soft Falloff off)."""
    if VERSION < (4, 0, 0):
        return True
    if VERSION < (4, 1, 0):
        return False
    return bool(getattr(light, "use_soft_falloff", True))


def unnormalized_point_divisor() -> float:
    """Intensity of a radius-0 point light with Normalize off is S / this (4.5+: π; before: 4π)."""
    import math

    return math.pi if VERSION >= (4, 5, 0) else 4 * math.pi


def area_light_divisor(area: float) -> float:
    """Area light radiance is S / this: π A since 4.0 (Lambertian power), 4 A in Blender 3.x."""
    import math

    return math.pi * area if VERSION >= (4, 0, 0) else 4.0 * area


def world_visible_to_camera(world) -> bool:
    """The world's Ray Visibility > Camera, which Blender keeps in ``world.cycles_visibility`` (3.4 to 5.3);
    where it is not there, visible."""
    camera = getattr(getattr(world, "cycles_visibility", None), "camera", True)
    return camera if isinstance(camera, bool) else True


DEFAULT_POINT_RADIUS = 0.01
"""The radius a point cloud's points have without a ``radius`` attribute (Blender's and Cycles' default)."""


def pointcloud_arrays(pointcloud):
    """(positions (P, 3) float32, radii (P,) float32, material slot (P,) int32) of an evaluated point cloud,
    by ``foreach_get`` on its generic attributes (Blender 3.0+), or None without points."""
    attributes = pointcloud.attributes
    position = attributes.get("position")
    n = len(position.data) if position is not None else 0
    if n == 0:
        return None
    centres = np.empty(n * 3, np.float32)
    position.data.foreach_get("vector", centres)
    radius = np.full(n, DEFAULT_POINT_RADIUS, np.float32)
    r = attributes.get("radius")
    if r is not None and r.data_type == "FLOAT" and r.domain == "POINT":
        r.data.foreach_get("value", radius)
    slots = np.zeros(n, np.int32)
    m = attributes.get("material_index")
    if m is not None and m.data_type == "INT" and m.domain == "POINT":
        m.data.foreach_get("value", slots)
    return centres.reshape(n, 3), radius, slots


def kernel_cache_dir() -> str | None:
    """The folder of Blender's user files where Warp keeps warptrace's compiled kernels (created), or None where
    Blender gives none (Warp then uses its own default).

    An extension (4.2+; its package is ``bl_ext.<repository>.warptrace``) gets its own user folder from
    ``bpy.utils.extension_path_user``, which Blender documents as the place for an extension's files (kept
    across upgrades, unlike the extension's own folder). A legacy add-on (3.4 to 4.1, or installed as one in
    4.2+) and the bpy module have no such folder: there it is ``warptrace/kernel_cache`` in Blender's user
    'DATAFILES' folder (``bpy.utils.user_resource``, in every version; Blender has no user cache resource)."""
    package = __package__.rpartition(".")[0]  # the add-on's root package (this module is in its engine/)
    if package.startswith("bl_ext.") and hasattr(bpy.utils, "extension_path_user"):
        path = bpy.utils.extension_path_user(package, path="kernel_cache", create=True)
    else:
        path = bpy.utils.user_resource("DATAFILES", path="warptrace/kernel_cache", create=True)
    return path or None


def new_compositor(scene):
    """A new, empty compositor node tree for ``scene`` and the input socket its result goes to. Since 5.0 the
    compositor is a node group (``scene.compositing_node_group``) whose Group Output's Image is the result;
    before, the scene's own tree (``use_nodes``) with a Composite node."""
    if VERSION >= (5, 0, 0):
        tree = bpy.data.node_groups.new("Compositing", "CompositorNodeTree")
        tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        scene.compositing_node_group = tree
        output = tree.nodes.new("NodeGroupOutput")
    else:
        scene.use_nodes = True
        tree = scene.node_tree
        tree.nodes.clear()
        output = tree.nodes.new("CompositorNodeComposite")
    return tree, output.inputs[0]
