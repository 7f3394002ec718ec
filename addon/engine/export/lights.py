"""Lights: Blender's point, spot, sun and area lights in Cycles' conventions (Cycles' blender/light.cpp and
scene/light.cpp; the kernels' side is addon/kernels/lights/light_objects.py).

Strength S = colour x energy x 2^exposure (x blackbody colour where enabled, x the light's Emission node).
With Normalize on (the default):
- point and spot of radius r > 0: radiance S / (4π² r²), a sphere, or with Soft Falloff (4.1+ default) a
  disk of radius r facing the shading point; at r = 0, intensity S / (4π);
- spot: the point light times smoothstep((cos - cos(size/2)) / ((1 - cos(size/2)) blend));
- sun of angle θ: radiance S / (π sin²(θ/2)) inside the cone, irradiance S; θ = 0 is a delta light;
- area: radiance S / (π A) towards local -Z, A from size, size_y, shape and object scale (Blender 3.4:
  S / (4 A)).
Without Normalize the radiance is S / π.
"""

from __future__ import annotations

import math

import numpy as np

from ...kernels.scene import LIGHT_FLAGS, LIGHT_KINDS, Lights
from .. import compat
from ..errors import ErrorLog
from .shader_graph import Notes, ShaderGraph

VISIBLE_CAMERA, HITTABLE, VISIBLE_DIFFUSE = (LIGHT_FLAGS[k] for k in ("VISIBLE_CAMERA", "HITTABLE", "VISIBLE_DIFFUSE"))


def light_strength(light, log: ErrorLog) -> np.ndarray:
    """S: what Cycles' light sync hands to the light, before any geometric factor: colour x power x 2^exposure
    (x the blackbody colour of its temperature where enabled), times the emission of its node graph where it
    has one (read as a material's, shader_graph.py: an Emission shader's Color x Strength, folded through value
    nodes such as Blackbody). A graph that emits nothing gives no light, as in Cycles."""
    s = np.array(light.color[:3], np.float64) * float(light.energy)
    s *= 2.0 ** float(getattr(light, "exposure", 0.0))
    if getattr(light, "use_temperature", False):
        s *= np.array(light.temperature_color[:3], np.float64)
    if compat.uses_nodes(light):
        output = compat.output_node(light.node_tree)
        notes = Notes()
        closure = ShaderGraph(notes).closure(output.inputs["Surface"]) if output is not None else None
        if closure is None or not np.any(closure.emission.mean() > 0):
            notes.add("problems", "its shader emits nothing: no light, as in Cycles")
            s = np.zeros(3)
        else:
            if np.any(closure.albedo.mean() > 0):
                notes.add("problems", "a surface shader in a light emits nothing (only its Emission counts)")
            s *= closure.emission.mean()
        if notes.summary():
            log.warn(f"light '{light.name}': {notes.summary()}")
    return s


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def export_light(ob, matrix: np.ndarray, origin: np.ndarray, log: ErrorLog) -> dict | None:
    """One light instance as a row of :class:`Lights` (None: it emits nothing warptrace can render)."""
    light = ob.data
    cycles = getattr(light, "cycles", None)
    if cycles is not None and getattr(cycles, "is_portal", False):
        return None  # portals only guide world sampling; they emit nothing
    use_mis = bool(getattr(cycles, "use_multiple_importance_sampling", True)) if cycles is not None else True
    normalize = bool(getattr(light, "normalize", True))
    s = light_strength(light, log)
    m = matrix[:3, :3]
    row = {
        "position": matrix[:3, 3] - origin, "direction": _unit(-m[:, 2]), "axis_u": np.zeros(3),
        "axis_v": np.zeros(3), "spot_rows": np.eye(3), "radius": 0.0, "cos_half": 1.0, "one_minus_cos_half": 0.0,
        "spot_smooth": 0.0, "area": 0.0, "soft_falloff": 0,
    }
    flags = (VISIBLE_CAMERA if getattr(ob, "visible_camera", True) else 0) \
        | (VISIBLE_DIFFUSE if getattr(ob, "visible_diffuse", True) else 0)
    if light.type in {"POINT", "SPOT"}:
        r = max(float(light.shadow_soft_size), 0.0)
        row["radius"] = r
        row["soft_falloff"] = int(compat.light_soft_falloff(light))
        if r > 0:
            row["radiance"] = s / (4 * math.pi**2 * r * r) if normalize else s / math.pi
            flags |= HITTABLE if use_mis else 0
        else:
            row["radiance"] = s / (4 * math.pi) if normalize else s / compat.unnormalized_point_divisor()
        if light.type == "SPOT":
            row["kind"] = LIGHT_KINDS["SPOT"]
            cos_half = math.cos(0.5 * float(light.spot_size))
            row["cos_half"] = cos_half
            blend = float(light.spot_blend)
            row["spot_smooth"] = 1.0 / ((1.0 - cos_half) * blend) if blend > 0 and cos_half < 1 else 1e30
            row["spot_rows"] = np.linalg.inv(m)
        else:
            row["kind"] = LIGHT_KINDS["POINT"]
    elif light.type == "SUN":
        row["kind"] = LIGHT_KINDS["SUN"]
        half = 0.5 * float(light.angle)
        row["cos_half"] = math.cos(half)
        row["one_minus_cos_half"] = 2.0 * math.sin(0.5 * half) ** 2
        if half > 0:
            row["radiance"] = s / (math.pi * math.sin(half) ** 2) if normalize else s
            flags |= HITTABLE if use_mis else 0
        else:
            row["radiance"] = s
    elif light.type == "AREA":
        size_u = float(light.size)
        size_v = float(light.size_y) if light.shape in {"RECTANGLE", "ELLIPSE"} else size_u
        u, v = m[:, 0] * (0.5 * size_u), m[:, 1] * (0.5 * size_v)
        area = 4.0 * np.linalg.norm(u) * np.linalg.norm(v)
        round_shape = light.shape in {"DISK", "ELLIPSE"}
        if round_shape:
            area *= math.pi / 4
        row.update(kind=LIGHT_KINDS["AREA_ELLIPSE" if round_shape else "AREA_RECT"], axis_u=u, axis_v=v, area=area)
        row["radiance"] = s / compat.area_light_divisor(area) if normalize else s / math.pi
        if area > 0:
            flags |= HITTABLE if use_mis else 0
        if getattr(light, "spread", math.pi) < math.pi - 1e-4:
            log.warn(f"light '{light.name}': area light spread below 180 degrees is not modelled; ignored")
    else:
        log.warn(f"light '{light.name}': type {light.type} is not supported; skipped")
        return None
    row["flags"] = flags
    row["name"] = ob.name
    return row


def export_lights(depsgraph, origin: np.ndarray, log: ErrorLog) -> Lights:
    rows = []
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type != "LIGHT" or not inst.show_self:
            continue
        row = export_light(ob, np.array(inst.matrix_world, np.float64), origin, log)
        if row is not None:
            rows.append(row)
    if not rows:
        return Lights()

    def col(key, dtype=np.float32):
        return np.array([r[key] for r in rows], dtype)

    return Lights(kind=col("kind", np.int32), flags=col("flags", np.int32), soft_falloff=col("soft_falloff", np.int32),
                  position=col("position"), direction=col("direction"), axis_u=col("axis_u"), axis_v=col("axis_v"),
                  spot_rows=col("spot_rows"), radiance=col("radiance"), radius=col("radius"),
                  cos_half=col("cos_half"), one_minus_cos_half=col("one_minus_cos_half"),
                  spot_smooth=col("spot_smooth"), area=col("area"), names=[r["name"] for r in rows])
