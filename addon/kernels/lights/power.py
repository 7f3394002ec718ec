"""The power of every emitter, and the distribution by power that next-event estimation draws a light from.

One distribution covers every emitter of the scene, emissive triangles and Blender's light objects alike
(:func:`build_light_selection`, on the host); a light object's power and a triangle's are counted in the same
units, so that either is picked in proportion to the light it gives. Where lights are split (choice.py), the
light objects are sampled at every vertex and the distribution covers the triangles alone; where the light
tree picks (tree.py), it weighs each entry by its power times its irradiance per unit power
(:func:`irradiance_per_power`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..geometry.bounds import point_bounds
from ..scene import LIGHT_FLAGS, LIGHT_KINDS, Scene
from ..scene.validate import triangle_areas

SELECTION_WEIGHTS = np.full(3, 1.0 / 3.0)
"""What "power" means for choosing among coloured lights: the mean of R, G and B (not luminance, which would
pick a blue light far less often than a green one of the same power and leave the blue channel the noisiest;
relMSE averages the channels). docs/decisions.md gives the measurement."""


@dataclass
class LightSelection:
    """The distribution next-event estimation draws a light from: entries [0, T_e) are the emissive
    triangles ``triangles``, entries [T_e, T_e + K) the light objects in order."""

    triangles: np.ndarray
    """(T_e,) int32 indices of the emissive triangles."""
    cdf: np.ndarray
    """(T_e + K,) float32 inclusive cumulative probabilities, ending at exactly 1 (a placeholder [1] if empty)."""
    triangle_pmf: np.ndarray
    """(T,) float32 probability of picking each triangle of the scene (0 for non-emitters)."""
    object_pmf: np.ndarray
    """(K,) float32 probability of picking each light object."""
    total_power: float

    split_objects: bool = False
    """Every light object is sampled at every vertex; ``cdf`` covers only the emissive triangles."""

    @property
    def count(self) -> int:
        """Entries of ``cdf`` (0: nothing to pick from)."""
        if self.total_power <= 0:
            return 0
        return len(self.triangles) + (0 if self.split_objects else len(self.object_pmf))


def triangle_powers(emission: np.ndarray, areas: np.ndarray) -> np.ndarray:
    """Power of a two-sided Lambertian emitter: 2 π A L (L: the mean of its channels, SELECTION_WEIGHTS)."""
    return 2 * np.pi * areas.astype(np.float64) * np.maximum(emission.astype(np.float64) @ SELECTION_WEIGHTS, 0.0)


def build_light_selection(emission: np.ndarray, areas: np.ndarray,
                          object_power: np.ndarray | None = None, split_objects: bool = False) -> LightSelection:
    """``emission`` and ``areas`` per triangle; ``object_power`` per light object (0: never picked).

    With ``split_objects`` every light object of power > 0 is sampled at every vertex (its "pmf" is 1, the
    factor its MIS pdf carries) and the distribution covers the emissive triangles alone."""
    tri_power = triangle_powers(emission, areas)
    emitters = np.flatnonzero(tri_power > 0).astype(np.int32)
    objects = np.zeros(0) if object_power is None else np.maximum(np.asarray(object_power, np.float64), 0)
    split_pmf = (objects > 0).astype(np.float32)
    power = tri_power[emitters] if split_objects else np.concatenate([tri_power[emitters], objects])
    total = power.sum()
    tri_pmf = np.zeros(len(areas), np.float32)
    if total <= 0:
        return LightSelection(emitters, np.ones(1, np.float32), tri_pmf,
                              split_pmf if split_objects else np.zeros(len(objects), np.float32), 0.0,
                              split_objects)
    cdf = np.cumsum(power) / total
    cdf[-1] = 1.0
    tri_pmf[emitters] = (tri_power[emitters] / total).astype(np.float32)
    object_pmf = split_pmf if split_objects else (objects / total).astype(np.float32)
    return LightSelection(emitters, cdf.astype(np.float32), tri_pmf, object_pmf, float(total), split_objects)


def scene_radius(scene: Scene) -> float:
    """Radius of a sphere around everything: what a sun's irradiance falls on, for its power."""
    boxes = [point_bounds(p) for p in (scene.vertices.reshape(-1, 3), scene.lights.position.reshape(-1, 3)) if len(p)]
    if not boxes:
        return 1e-3
    lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    return max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)


def sun_area(scene: Scene) -> float:
    """π R² of the sphere around the scene: the area a sun's irradiance is counted over as power (1 without a
    sun, where nothing uses it; the scene radius costs a pass over every vertex)."""
    if not np.any(scene.lights.kind == LIGHT_KINDS["SUN"]):
        return 1.0
    return float(np.pi * scene_radius(scene) ** 2)


def light_object_powers(scene: Scene, sun_area: float) -> np.ndarray:
    """Power of each light object, the weight next-event estimation picks it with (0 if it lights no diffuse
    surface). Spot lights count the cone's share of the sphere; suns their irradiance over ``sun_area`` (see
    the function of that name)."""
    L = scene.lights
    if len(L) == 0:
        return np.zeros(0)
    lum = np.maximum(L.radiance.astype(np.float64) @ SELECTION_WEIGHTS, 0.0)
    r = L.radius.astype(np.float64)
    kind = L.kind
    power = np.zeros(len(L))
    point_like = (kind == LIGHT_KINDS["POINT"]) | (kind == LIGHT_KINDS["SPOT"])
    power = np.where(point_like & (r > 0), lum * 4 * np.pi**2 * r**2, power)
    power = np.where(point_like & (r <= 0), lum * 4 * np.pi, power)
    cone = np.clip((1.0 - L.cos_half.astype(np.float64)) / 2.0, 1e-3, 1.0)
    power = np.where(kind == LIGHT_KINDS["SPOT"], power * cone, power)
    omc = L.one_minus_cos_half.astype(np.float64)
    irradiance = np.where(omc > 0, lum * np.pi * omc * (2 - omc), lum)
    power = np.where(kind == LIGHT_KINDS["SUN"], irradiance * sun_area, power)
    area = (kind == LIGHT_KINDS["AREA_RECT"]) | (kind == LIGHT_KINDS["AREA_ELLIPSE"])
    power = np.where(area, lum * np.pi * L.area.astype(np.float64), power)
    return np.where((L.flags & LIGHT_FLAGS["VISIBLE_DIFFUSE"]) != 0, power, 0.0)


def irradiance_per_power(selection: LightSelection, scene: Scene, sun_area: float) -> np.ndarray:
    """Per entry of the light distribution, (E,) float64: the irradiance it gives per unit of its power, at
    unit distance (a sun: at any), in the units its power was counted in (lights.triangle_powers,
    light_object_powers), so that the light tree weighs a triangle and a point light of the same effect alike."""
    tri_scale = np.full(len(selection.triangles), 0.5 / np.pi)  # power 2 π A L, irradiance about A L / d²
    L = scene.lights
    if selection.split_objects or len(L) == 0:
        return tri_scale
    kind = L.kind
    area = (kind == LIGHT_KINDS["AREA_RECT"]) | (kind == LIGHT_KINDS["AREA_ELLIPSE"])
    # Power π A L for area lights, 4 π I for point and spot lights, E sun_area for suns.
    scale = np.where(kind == LIGHT_KINDS["SUN"], 1.0 / sun_area, np.where(area, 1.0 / np.pi, 0.25 / np.pi))
    return np.concatenate([tri_scale, scale])


@dataclass
class SceneLights:
    """What the host works out once per render about a scene's emitters: the distribution by power, the area
    of each triangle (where it emits; 0 elsewhere) and the area a sun's irradiance is counted over."""

    selection: LightSelection
    areas: np.ndarray
    """(T,) float32 area of each emissive triangle (0 for the others)."""
    sun_area: float


def scene_lights(scene: Scene, split_objects: bool) -> SceneLights:
    """The emitters of a sanitized ``scene`` by power (light objects split out if ``split_objects``)."""
    tris = np.ascontiguousarray(scene.triangles, np.int32)
    # Only the triangles of emitting materials are looked at (a million-triangle scene lit by lamps has none):
    # their areas (their power, and the pdf of a point on them; 0 elsewhere) and the distribution over them.
    emitting = np.any(scene.material_emission > 0, axis=1)
    candidates = (np.flatnonzero(emitting[scene.triangle_material]).astype(np.int32) if len(tris) and emitting.any()
                  else np.zeros(0, np.int32))
    candidate_areas = (triangle_areas(scene.vertices, tris[candidates]).astype(np.float32) if len(candidates)
                       else np.zeros(0, np.float32))
    sun_disc = sun_area(scene)
    among = build_light_selection(scene.material_emission[scene.triangle_material[candidates]], candidate_areas,
                                  light_object_powers(scene, sun_disc), split_objects)
    areas = np.zeros(len(tris), np.float32)
    areas[candidates] = candidate_areas
    triangle_pmf = np.zeros(len(tris), np.float32)
    triangle_pmf[candidates] = among.triangle_pmf
    selection = dataclasses.replace(among, triangles=candidates[among.triangles], triangle_pmf=triangle_pmf)
    return SceneLights(selection, areas, sun_disc)
