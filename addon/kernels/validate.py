"""Make a :class:`Scene` safe to render, and say what was wrong with it.

A path tracer fed a NaN vertex, a zero-area triangle or an albedo of 3 does not fail loudly: it leaks light,
shows black speckles or fills the film with NaN. So bad input is repaired here, once, before upload, and each
repair becomes one message that names the object or material at fault (the engine reports them through
``RenderEngine.report``). Rendering never sees the bad data.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .device import cpu_threads
from .scene import LIGHT_KINDS, Instances, Lights, Scene

PARALLEL_TRIANGLES = 200_000
"""From this many triangles on, the per-triangle checks run in chunks on every core (numpy releases the GIL
in them): 0.12 s -> 0.06 s for the 1.6 M triangles of million on two cores."""


def per_triangle(check, triangles: np.ndarray, *args) -> np.ndarray:
    """``check(triangles, *args)``, a per-triangle array, computed in chunks on every core for a large mesh."""
    threads = cpu_threads()
    if len(triangles) < PARALLEL_TRIANGLES or threads < 2:
        return check(triangles, *args)
    with ThreadPoolExecutor(threads) as pool:
        return np.concatenate(list(pool.map(lambda part: check(part, *args), np.array_split(triangles, threads))))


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
    """:func:`usable_in_part` of every triangle, on every core for a large mesh."""
    return per_triangle(usable_in_part, triangles, np.asarray(vertices, np.float32))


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


def indexed_and_finite(triangles: np.ndarray, finite_vertex: np.ndarray) -> np.ndarray:
    """Per triangle: whether its three indices are vertices, and whether those vertices are finite."""
    in_range = np.all((triangles >= 0) & (triangles < len(finite_vertex)), axis=1)
    finite = np.all(finite_vertex[np.where(in_range[:, None], triangles, 0)], axis=1)
    return np.stack([in_range, finite], axis=1)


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
        finite_vertex = np.all(np.isfinite(v), axis=1)
        checks = per_triangle(indexed_and_finite, tri, finite_vertex)
        in_range, finite_tri = checks[:, 0], checks[:, 1]
        if not in_range.all():
            warnings.append(f"{np.count_nonzero(~in_range)} triangles index missing vertices and were dropped")
        keep &= in_range
        safe_tri = tri if in_range.all() else np.where(in_range[:, None], tri, 0)
        bad = keep & ~finite_tri
        if bad.any():
            warnings.append(
                f"{np.count_nonzero(bad)} triangles with NaN or infinite vertices were dropped "
                f"(objects: {_names(scene.object_names, scene.triangle_object[bad], 'object')})")
        keep &= finite_tri
        with np.errstate(over="ignore"):  # a float64 vertex beyond float32's range becomes inf: dropped below
            v_safe = np.where(finite_vertex[:, None], v, 0).astype(np.float32)
        # Repeated vertices, collinear ones, or too small for float32: no normal, so dropped rather than
        # shaded with garbage.
        degenerate = keep & ~usable_triangles(v_safe, safe_tri)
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

    world = scene.world_radiance
    if not np.all(np.isfinite(world)) or np.any(world < 0):
        warnings.append("the world colour was negative, NaN or infinite and was set to black")
        world = np.maximum(np.nan_to_num(world, nan=0.0, posinf=0.0, neginf=0.0), 0.0)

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
    instances, instance_warnings = sanitize_instances(scene.instances, scene.object_names, len(scene.material_albedo))
    warnings += instance_warnings

    cleaned = dataclasses.replace(
        scene,
        lights=lights,
        instances=instances,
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
    """Vertex normals with each non-finite component set to 0 (a zero normal shades with the triangle's own
    normal), copied only where one is not finite."""
    if normals is None or np.isfinite(normals).all():
        return normals
    return np.nan_to_num(normals, nan=0.0, posinf=0.0, neginf=0.0)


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
    keep = finite & ~flat & ~dark  # black lights are dropped silently: they cost nothing, as they should
    out = dataclasses.replace(lights, radiance=radiance.astype(np.float32), names=list(lights.names))
    for f in dataclasses.fields(Lights):
        value = getattr(out, f.name)
        setattr(out, f.name, [value[i] for i in np.flatnonzero(keep)] if f.name == "names" else value[keep])
    return out, warnings


def sanitize_instances(inst: Instances, object_names: list[str], num_materials: int) -> tuple[Instances, list[str]]:
    """The instanced meshes' bad triangles dropped (as for the world mesh), and instances whose transform is
    not finite or not invertible."""
    warnings: list[str] = []
    if len(inst) == 0:
        return inst, warnings
    keep_tri = np.ones(len(inst.triangles), bool)
    mesh_of_tri = np.repeat(np.arange(inst.num_meshes), np.diff(inst.mesh_triangle_start))
    global_tri = inst.triangles + inst.mesh_vertex_start[:-1][mesh_of_tri, None]
    finite_vertex = np.all(np.isfinite(inst.vertices), axis=1)
    keep_tri &= np.all(finite_vertex[global_tri], axis=1)
    keep_tri &= usable_triangles(np.where(finite_vertex[:, None], inst.vertices, 0), global_tri)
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
    return out, warnings
