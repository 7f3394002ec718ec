"""Make a :class:`Scene` safe to render, and say what was wrong with it.

A path tracer fed a NaN vertex, a zero-area triangle or an albedo of 3 does not fail loudly: it leaks light,
shows black speckles or fills the film with NaN. So bad input is repaired here, once, before upload, and each
repair becomes one message that names the object or material at fault (the engine reports them through
``RenderEngine.report``). Rendering never sees the bad data.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from ..portable import portable_kernel
from ..runtime import init_warp, launch_in_slices
from .numpy_scene import FACTOR_SOURCES, LIGHT_KINDS, Instances, Lights, Points, Scene, Textures

ABSURD_RADIANCE = 1e12
"""Emitted radiance past which a material or light is warned about (rendered as set): brighter than the sun's
disk in any unit a scene uses (the brightest of our own test lights, a 2 mm bulb, has 1e6), and within a few
bounces of the 3.4e38 where float32 samples overflow and are counted as black. Cycles renders it silently."""

MISSING_VERTEX, NON_FINITE, USABLE, UNSURE = 0, 1, 2, 3
"""What :func:`classify_triangles` says of a triangle: an index out of range; a NaN or infinite vertex; usable
(a normal float32 can compute, decided in float32 alone); or to be decided by :func:`usable_in_part`."""


@portable_kernel
def classify_kernel(vertices: wp.array(dtype=wp.vec3), triangles: wp.array(dtype=wp.int32),
                    first: int, out: wp.array(dtype=wp.int32)):
    i = first + wp.tid()
    n = vertices.shape[0]
    a = triangles[3 * i]
    b = triangles[3 * i + 1]
    c = triangles[3 * i + 2]
    if a < 0 or a >= n or b < 0 or b >= n or c < 0 or c >= n:
        out[i] = MISSING_VERTEX
        return
    p0 = vertices[a]
    p1 = vertices[b]
    p2 = vertices[c]
    if not (wp.isfinite(p0) and wp.isfinite(p1) and wp.isfinite(p2)):
        out[i] = NON_FINITE
        return
    e1 = p1 - p0
    e2 = p2 - p0
    cross = wp.cross(e1, e2)
    c2 = wp.dot(cross, cross)
    s2 = wp.dot(e1, e1) * wp.dot(e2, e2)
    # |e1 x e2| > 1e-5 |e1| |e2|, squared: usable_in_part's float32 shortcut. Squares that neither overflow
    # nor underflow also keep |e1 x e2| within float32's normal range; anything else is left to numpy.
    kind = UNSURE
    if c2 > 1.0e-10 * s2 and c2 > 0.0 and c2 < 3.0e38 and s2 < 3.0e38:
        kind = USABLE
    out[i] = kind


def classify_triangles(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(T,) int32 per triangle :data:`MISSING_VERTEX`, :data:`NON_FINITE`, :data:`USABLE` or :data:`UNSURE`:
    one Warp kernel on the CPU, in a slice per core for large meshes (several times faster than the same checks in
    numpy: docs/decisions.md)."""
    init_warp()
    out = np.empty(len(triangles), np.int32)
    if not len(triangles):
        return out
    v = wp.array(np.ascontiguousarray(vertices, np.float32).reshape(-1, 3), dtype=wp.vec3, device="cpu", copy=False)
    t = wp.array(np.ascontiguousarray(triangles, np.int32).reshape(-1), dtype=wp.int32, device="cpu", copy=False)
    kind = wp.array(out, dtype=wp.int32, device="cpu", copy=False)
    launch_in_slices(lambda first, count: wp.launch(classify_kernel, count, [v, t, first, kind], device="cpu"),
                     len(triangles), "cpu")
    return out


def cross_length(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a x b| row by row, written out per component (several times faster than np.cross on (N, 3) arrays)."""
    ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
    bx, by, bz = b[:, 0], b[:, 1], b[:, 2]
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return np.sqrt(cx * cx + cy * cy + cz * cz)


def triangle_areas(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Areas of the triangles, computed in float64 so that tiny triangles far from the origin are not lost."""
    v = vertices.astype(np.float64)
    p0, p1, p2 = v[triangles[:, 0]], v[triangles[:, 1]], v[triangles[:, 2]]
    return 0.5 * cross_length(p1 - p0, p2 - p0)


def usable_triangles(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Whether each triangle (of finite ``vertices``) has a normal the kernels can use (:func:`usable_in_part`),
    decided by :func:`classify_triangles`, and by numpy for the few it leaves unsure."""
    return _usable(np.asarray(vertices, np.float32), triangles, classify_triangles(vertices, triangles))


def _usable(vertices: np.ndarray, triangles: np.ndarray, kind: np.ndarray) -> np.ndarray:
    ok = kind == USABLE
    unsure = np.flatnonzero(kind == UNSURE)
    if len(unsure):
        ok[unsure] = usable_in_part(triangles[unsure], vertices)
    return ok


def usable_in_part(triangles: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Whether each triangle (of finite ``vertices``) has a normal the kernels can use: a nonzero area in
    float64, which repeated or collinear vertices lack even where float32 rounding gives them one, that float32
    can hold; and a nonzero, finite float32 cross product, since the kernels compute normals in float32.

    The float64 area is computed only where float32 alone cannot decide. Each float32 edge component is off by
    at most 2^-24 of itself, so the float32 cross product is off by at most about 3 * 2^-23 |e1| |e2|; where it
    exceeds 1e-5 |e1| |e2|, the exact area is positive as well (most triangles, and the float64 pass over a
    million of them took longer than the rest of the checks together).
    """
    v = vertices
    p0 = v[triangles[:, 0]]
    e1, e2 = v[triangles[:, 1]] - p0, v[triangles[:, 2]] - p0
    with np.errstate(invalid="ignore", over="ignore"):
        cross32 = cross_length(e1, e2)
        ok = np.isfinite(cross32) & (np.float32(0.5) * cross32 > 0)
        scale = np.sqrt(np.einsum("ij,ij->i", e1, e1) * np.einsum("ij,ij->i", e2, e2))
        unsure = np.flatnonzero(ok & ~(cross32 > np.float32(1e-5) * scale))
        if len(unsure):
            area = triangle_areas(v, triangles[unsure])
            ok[unsure] = (area > 0.0) & (area.astype(np.float32) > 0)
    return ok


def _names(names: list[str], indices: np.ndarray, kind: str) -> str:
    picked = [names[i] if i < len(names) else f"{kind} #{i}" for i in np.unique(indices)[:5]]
    more = len(np.unique(indices)) - len(picked)
    return ", ".join(picked) + (f" and {more} more" if more > 0 else "")


def sanitize_scene(scene: Scene) -> tuple[Scene, list[str]]:
    """Return a version of ``scene`` that renders without NaN, leaks or crashes (sharing the arrays that need
    no repair), and the warnings explaining why.

    - Triangles with a NaN or infinite vertex, or of zero area (repeated or collinear vertices), are dropped.
    - A triangle material index out of range is an exporter bug, not user input: it raises ValueError.
    - Albedo is clamped to [0, 1] (energy conservation), emission and world radiance to >= 0; NaNs become 0.
    """
    warnings: list[str] = []
    v, tri = scene.vertices, scene.triangles
    keep = np.ones(len(tri), bool)

    if len(tri):
        kind = classify_triangles(v, tri)
        in_range, finite_tri = kind != MISSING_VERTEX, kind > NON_FINITE
        if not in_range.all():
            warnings.append(f"{np.count_nonzero(~in_range)} triangles index missing vertices and were dropped")
        keep &= in_range
        bad = keep & ~finite_tri
        if bad.any():
            warnings.append(
                f"{np.count_nonzero(bad)} triangles with NaN or infinite vertices were dropped "
                f"(objects: {_names(scene.object_names, scene.triangle_object[bad], 'object')})")
        keep &= finite_tri
        # Repeated vertices, collinear ones, or too small for float32: no normal, so dropped rather than
        # shaded with garbage.
        degenerate = keep & ~_usable(v, tri, kind)
        if degenerate.any():
            warnings.append(
                f"{np.count_nonzero(degenerate)} degenerate (zero-area) triangles were dropped "
                f"(objects: {_names(scene.object_names, scene.triangle_object[degenerate], 'object')})")
        keep &= ~degenerate

    n_mat = len(scene.material_albedo)
    mat = scene.triangle_material
    if len(tri) and (n_mat == 0 or np.any((mat < 0) | (mat >= n_mat))):
        raise ValueError("triangle_material indexes a material that does not exist")

    albedo = np.nan_to_num(scene.material_albedo, nan=0.0, posinf=1.0, neginf=0.0)
    clamped = np.any((albedo < 0) | (albedo > 1), axis=1) | np.any(~np.isfinite(scene.material_albedo), axis=1)
    if clamped.any():
        warnings.append(
            "albedo outside [0, 1] was clamped (materials: "
            f"{_names(scene.material_names, np.flatnonzero(clamped), 'material')})")
    albedo = np.clip(albedo, 0.0, 1.0)

    emission = np.nan_to_num(scene.material_emission, nan=0.0, posinf=0.0, neginf=0.0)
    bad_emission = np.any(emission < 0, axis=1) | np.any(~np.isfinite(scene.material_emission), axis=1)
    if bad_emission.any():
        warnings.append(
            "negative, NaN or infinite emission was set to 0 (materials: "
            f"{_names(scene.material_names, np.flatnonzero(bad_emission), 'material')})")
    emission = np.maximum(emission, 0.0)
    absurd = np.any(emission > ABSURD_RADIANCE, axis=1) & ~bad_emission
    if absurd.any():
        warnings.append(
            f"emission above {ABSURD_RADIANCE:g}, far beyond any real light, is rendered as set, but its light "
            "may overflow float32 (samples past 3.4e38 count as black) (materials: "
            f"{_names(scene.material_names, np.flatnonzero(absurd), 'material')})")

    world = scene.world_radiance
    if not np.all(np.isfinite(world)) or np.any(world < 0):
        warnings.append("the world colour was negative, NaN or infinite and was set to black")
        world = np.maximum(np.nan_to_num(world, nan=0.0, posinf=0.0, neginf=0.0), 0.0)

    environment = scene.environment
    if environment.present:
        px = environment.pixels
        bad_env = ~np.isfinite(px) | (px < 0)
        if bad_env.any():
            warnings.append(f"{np.count_nonzero(bad_env.any(axis=-1))} texels of the environment "
                            f"'{environment.name}' were negative, NaN or infinite and were set to 0")
            environment = dataclasses.replace(environment, pixels=np.where(bad_env, 0.0, px).astype(np.float32))

    points, point_warnings = sanitize_points(scene.points, scene.object_names, len(scene.material_albedo))
    warnings += point_warnings

    if scene.width < 1 or scene.height < 1:
        raise ValueError(f"image size {scene.width} x {scene.height} has no pixels")

    # Nothing dropped (the usual case): the arrays are kept as they are, not copied.
    all_kept = bool(keep.all())

    def kept(a):
        return a if all_kept else a[keep]

    if scene.vertex_normals is not None and len(scene.vertex_normals) != len(v):
        raise ValueError("vertex_normals must have one normal per vertex")
    normals = finite_normals(scene.vertex_normals)

    lights, light_warnings = sanitize_lights(scene.lights)
    warnings += light_warnings
    instances, instance_warnings, kept_instance_triangles = sanitize_instances(
        scene.instances, scene.object_names, len(scene.material_albedo))
    warnings += instance_warnings
    textures, texture_warnings = sanitize_textures(scene.textures, len(tri), None if all_kept else keep,
                                                   len(scene.instances.triangles), kept_instance_triangles,
                                                   len(scene.material_albedo))
    warnings += texture_warnings

    cleaned = dataclasses.replace(
        scene,
        lights=lights,
        instances=instances,
        textures=textures,
        environment=environment,
        points=points,
        vertex_normals=normals,
        triangles=kept(tri),
        triangle_material=kept(mat),
        triangle_object=kept(scene.triangle_object),
        material_albedo=albedo.astype(np.float32),
        material_emission=emission.astype(np.float32),
        world_radiance=world.astype(np.float32),
    )
    return cleaned, warnings


def finite_normals(normals: np.ndarray | None) -> np.ndarray | None:
    """Vertex normals with each one that has a NaN or infinite component set to 0 (a zero normal shades with
    the triangle's own normal), copied only where there is one."""
    if normals is None or np.isfinite(normals).all():
        return normals
    return np.where(np.all(np.isfinite(normals), axis=1, keepdims=True), normals, 0).astype(np.float32)


def sanitize_lights(lights: Lights) -> tuple[Lights, list[str]]:
    """Drop lights that cannot light anything: non-finite placement, zero area, no emission."""
    warnings: list[str] = []
    if len(lights) == 0:
        return lights, warnings
    finite = np.all(np.isfinite(lights.position), axis=1) & np.all(np.isfinite(lights.direction), axis=1) \
        & np.all(np.isfinite(lights.radiance), axis=1)
    area_kind = (lights.kind == LIGHT_KINDS["AREA_RECT"]) | (lights.kind == LIGHT_KINDS["AREA_ELLIPSE"])
    flat = area_kind & ~(lights.area > 0)
    radiance = np.maximum(np.nan_to_num(lights.radiance, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
    dark = ~np.any(radiance > 0, axis=1)
    for mask, why in ((~finite, "NaN or infinite placement or strength"), (flat & finite, "zero area")):
        if mask.any():
            names = ", ".join(lights.names[i] for i in np.flatnonzero(mask)[:5])
            warnings.append(f"{np.count_nonzero(mask)} light(s) with {why} skipped ({names})")
    absurd = finite & np.any(radiance > ABSURD_RADIANCE, axis=1)
    if absurd.any():
        names = ", ".join(lights.names[i] for i in np.flatnonzero(absurd)[:5])
        warnings.append(f"{np.count_nonzero(absurd)} light(s) brighter than a radiance of {ABSURD_RADIANCE:g}, far "
                        f"beyond any real light, rendered as set, but their light may overflow float32 ({names})")
    keep = finite & ~flat & ~dark  # black lights are dropped silently: they cost nothing, as they should
    out = dataclasses.replace(lights, radiance=radiance.astype(np.float32), names=list(lights.names))
    for f in dataclasses.fields(Lights):
        value = getattr(out, f.name)
        setattr(out, f.name, [value[i] for i in np.flatnonzero(keep)] if f.name == "names" else value[keep])
    return out, warnings


def sanitize_instances(inst: Instances, object_names: list[str],
                       num_materials: int) -> tuple[Instances, list[str], np.ndarray | None]:
    """The instanced meshes' bad triangles dropped (as for the world mesh), and instances whose transform is
    not finite or not invertible; with which of the triangles were kept (None: all)."""
    warnings: list[str] = []
    if len(inst) == 0:
        return inst, warnings, None
    keep_tri = np.ones(len(inst.triangles), bool)
    mesh_of_tri = np.repeat(np.arange(inst.num_meshes), np.diff(inst.mesh_triangle_start))
    global_tri = inst.triangles + inst.mesh_vertex_start[:-1][mesh_of_tri, None]
    kind = classify_triangles(inst.vertices, global_tri)
    keep_tri &= kind > NON_FINITE  # (an index out of range, also dropped, is an exporter bug)
    keep_tri &= _usable(inst.vertices, global_tri, kind)
    if not keep_tri.all():
        warnings.append(f"{np.count_nonzero(~keep_tri)} degenerate or non-finite triangles of instanced meshes "
                        "were dropped")
    counts = np.bincount(mesh_of_tri[keep_tri], minlength=inst.num_meshes)
    det = np.linalg.det(inst.instance_transform[:, :3, :3]) if len(inst) else np.zeros(0)
    keep_inst = np.all(np.isfinite(inst.instance_transform.reshape(len(inst), -1)), axis=1) & (np.abs(det) > 0)
    if not keep_inst.all():
        names = ", ".join(sorted({object_names[i] for i in inst.instance_object[~keep_inst][:5]}))
        warnings.append(f"{np.count_nonzero(~keep_inst)} instances with a non-finite or flat transform were "
                        f"dropped ({names})")
    if inst.vertex_normals is not None and len(inst.vertex_normals) != len(inst.vertices):
        raise ValueError("instances.vertex_normals must have one normal per vertex")
    table_ok = np.all((inst.instance_materials >= 0) & (inst.instance_materials < num_materials))
    if not table_ok:
        raise ValueError("instance_materials indexes a material that does not exist")
    out = dataclasses.replace(
        inst,
        triangles=inst.triangles[keep_tri],
        triangle_slot=inst.triangle_slot[keep_tri],
        vertex_normals=finite_normals(inst.vertex_normals),
        mesh_triangle_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        instance_mesh=inst.instance_mesh[keep_inst],
        instance_transform=inst.instance_transform[keep_inst],
        instance_material_start=inst.instance_material_start[keep_inst],
        instance_object=inst.instance_object[keep_inst],
    )
    return out, warnings, None if keep_tri.all() else keep_tri


def sanitize_textures(tex: Textures, num_triangles: int, keep: np.ndarray | None, num_instance_triangles: int,
                      keep_instanced: np.ndarray | None, num_materials: int) -> tuple[Textures, list[str]]:
    """The per-corner arrays of the triangles that were kept, and NaN or infinite texels set to 0 (with a
    warning naming the images). Indices out of range (a factor's image, UV map or attribute; a term range) are
    an exporter bug: ValueError."""
    warnings: list[str] = []
    if not tex.varying:
        return tex, warnings
    for name, corners, count in (("corner_uv", tex.corner_uv, num_triangles),
                                 ("corner_colour", tex.corner_colour, num_triangles),
                                 ("instance_corner_uv", tex.instance_corner_uv, num_instance_triangles),
                                 ("instance_corner_colour", tex.instance_corner_colour, num_instance_triangles)):
        if len(corners) and corners.shape[1] != count:
            raise ValueError(f"textures.{name} must have one row per triangle ({corners.shape[1]} for {count})")
    n_images, n_factors = len(tex.image_width), len(tex.factor_source)
    image_factor = tex.factor_source == FACTOR_SOURCES["IMAGE"]
    n_uv = max(len(tex.corner_uv), len(tex.instance_corner_uv))
    n_colour = max(len(tex.corner_colour), len(tex.instance_corner_colour))
    checks = {
        "a factor's image": np.any(image_factor & ((tex.factor_index < 0) | (tex.factor_index >= n_images))),
        "a factor's UV map": np.any(image_factor & ((tex.factor_uv < 0) | (tex.factor_uv >= n_uv))),
        "a factor's colour attribute": np.any(~image_factor
                                              & ((tex.factor_index < 0) | (tex.factor_index >= n_colour))),
        "a term's factors": np.any(tex.term_factor_start < 0) or np.any(tex.term_factor_start > n_factors)
        or len(tex.term_factor_start) != len(tex.term_weight) + 1,
        "the materials' terms": len(tex.material_albedo_terms) != num_materials
        or len(tex.material_emission_terms) != num_materials
        or np.any(tex.material_albedo_terms > len(tex.term_weight))
        or np.any(tex.material_emission_terms > len(tex.term_weight)),
    }
    bad = [what for what, failed in checks.items() if failed]
    if bad:
        raise ValueError(f"textures: {', '.join(bad)} index something that does not exist")
    out = tex
    finite = np.isfinite(tex.pixels)
    if not finite.all():
        rows = ~finite.all(axis=1)
        image_of_row = np.searchsorted(tex.image_start, np.flatnonzero(rows), side="right") - 1
        names = ", ".join(tex.image_names[i] for i in np.unique(image_of_row)[:5])
        warnings.append(f"{np.count_nonzero(rows)} texels with NaN or infinite values were set to 0 (images: {names})")
        out = dataclasses.replace(out, pixels=np.where(finite, tex.pixels, 0.0).astype(np.float32))
    if keep is not None:
        out = dataclasses.replace(out, corner_uv=out.corner_uv[:, keep], corner_colour=out.corner_colour[:, keep])
    if keep_instanced is not None:
        out = dataclasses.replace(out, instance_corner_uv=out.instance_corner_uv[:, keep_instanced],
                                  instance_corner_colour=out.instance_corner_colour[:, keep_instanced])
    return out, warnings


def sanitize_points(points: Points, object_names: list[str], num_materials: int) -> tuple[Points, list[str]]:
    """Spheres with a NaN or infinite centre or radius, or a radius of 0 or less, dropped with a warning (a
    sphere of radius 0 is nothing to hit); a material index out of range is an exporter bug (ValueError)."""
    warnings: list[str] = []
    if len(points) == 0:
        return points, warnings
    if np.any((points.material < 0) | (points.material >= num_materials)):
        raise ValueError("points.material indexes a material that does not exist")
    finite = np.all(np.isfinite(points.centres), axis=1) & np.isfinite(points.radius)
    keep = finite & (np.where(finite, points.radius, 0.0) > 0.0)
    if keep.all():
        return points, warnings
    for what, mask in (("a NaN or infinite position or radius", ~finite), ("a radius of 0 or less", finite & ~keep)):
        if mask.any():
            warnings.append(f"{np.count_nonzero(mask)} points with {what} were dropped "
                            f"(objects: {_names(object_names, points.object[mask], 'object')})")
    return Points(points.centres[keep], points.radius[keep], points.material[keep], points.object[keep]), warnings
