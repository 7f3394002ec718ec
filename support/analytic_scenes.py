"""Scenes with exact answers, and synthetic ones for measurements (:func:`rock_library`), built as numpy
:class:`Scene` objects (no Blender needed)."""

from __future__ import annotations

import numpy as np

from addon.kernels import Camera, Scene
from addon.kernels.scene import LIGHT_KINDS, Instances, Lights


def uv_sphere(radius: float = 1.0, rings: int = 16, segments: int = 32, inward: bool = False):
    """A closed UV sphere: (vertices, triangles); poles are shared vertices, so it has no cracks."""
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    verts = np.vstack([[0, 0, 1], ring, [0, 0, -1]]) * radius
    tris = []
    j = np.arange(segments)
    jn = (j + 1) % segments
    tris.append(np.stack([np.zeros(segments, int), 1 + j, 1 + jn], 1))
    for r in range(rings - 3 + 1):
        a = 1 + r * segments + j
        b = 1 + r * segments + jn
        c = 1 + (r + 1) * segments + j
        d = 1 + (r + 1) * segments + jn
        tris += [np.stack([a, c, d], 1), np.stack([a, d, b], 1)]
    south = len(verts) - 1
    last = 1 + (rings - 2) * segments
    tris.append(np.stack([last + j, np.full(segments, south), last + jn], 1))
    tris = np.vstack(tris)
    if inward:
        tris = tris[:, ::-1]
    return verts.astype(np.float32), tris.astype(np.int32)


def look_at_camera(position, target, up=(0, 0, 1), fov_deg: float = 60.0, aspect: float = 1.0) -> Camera:
    """A perspective camera at ``position`` looking at ``target`` (horizontal fov, aspect = width / height)."""
    pos, tgt, up = (np.asarray(v, np.float64) for v in (position, target, up))
    back = pos - tgt
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, true_up, back, pos
    th = np.tan(np.radians(fov_deg) / 2)
    return Camera(to_world=m, half_x=th, half_y=th / aspect, clip_start=1e-4, clip_end=1e6)


def furnace(albedo: float = 0.5, emission: float = 1.0, size: int = 8) -> Scene:
    """The camera inside a closed sphere of uniform albedo and emission: L = Le / (1 - ρ), or
    Le (1 - ρ^(N+1)) / (1 - ρ) after N bounces."""
    v, t = uv_sphere(1.0, 12, 24, inward=True)
    return Scene(
        width=size, height=size,
        camera=look_at_camera((0, 0, 0), (1, 0, 0), fov_deg=90),
        vertices=v, triangles=t, triangle_material=np.zeros(len(t), np.int32),
        material_albedo=[[albedo] * 3], material_emission=[[emission] * 3],
    )


def lambert_irradiance(points: np.ndarray, normal: np.ndarray, triangles: np.ndarray, radiance: float) -> np.ndarray:
    """Exact irradiance at ``points`` (P, 3) with unit ``normal`` from uniformly emitting triangles (T, 3, 3),
    each seen from its emitting side and wholly above the points' horizon: Lambert's contour integral
    E = L/2 Σ_edges θ_e (n · γ_e) (Arvo, "Analytic methods for simulated light transport", 1995, eq. 3.6)."""
    e = np.zeros(len(points))
    for tri in triangles:
        r = tri[None, :, :] - points[:, None, :]  # (P, 3, 3) vertex directions
        r /= np.linalg.norm(r, axis=-1, keepdims=True)
        total = np.zeros(len(points))
        for i in range(3):
            a, b = r[:, i], r[:, (i + 1) % 3]
            theta = np.arccos(np.clip((a * b).sum(-1), -1, 1))
            g = np.cross(a, b)
            g /= np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-300)
            total += theta * (g @ normal)
        e += np.abs(total)
    return 0.5 * radiance * e


PIXEL_POINTS = 8
"""Exact images average their integrand over PIXEL_POINTS x PIXEL_POINTS points per pixel."""


def plane_hits(cam: Camera, size: int) -> np.ndarray:
    """(size k, size k, 3) points where a size x size image's sub-pixel rays (k = PIXEL_POINTS per axis) meet
    the plane z = 0, row 0 at the bottom, as the film stores it."""
    k = PIXEL_POINTS
    off = (np.arange(k) + 0.5) / k
    px = (np.arange(size)[:, None] + off[None, :]).reshape(-1)
    sx = (2 * px / size - 1) * cam.half_x
    sy = (2 * px / size - 1) * cam.half_y
    m = cam.to_world
    gy, gx = np.meshgrid(sy, sx, indexing="ij")
    d = gx[..., None] * m[:3, 0] + gy[..., None] * m[:3, 1] - m[:3, 2]
    t = -m[2, 3] / d[..., 2]
    return m[:3, 3] + t[..., None] * d


SUN_DIRECTIONS = np.array([[0.3, 0.2, -1.0], [-0.5, 0.4, -0.8]]) / np.linalg.norm([[0.3, 0.2, -1.0],
                                                                                   [-0.5, 0.4, -0.8]], axis=1)[:, None]
SUN_HALF_ANGLES = np.array([0.0, 0.1])


def lit_plane(lights: Lights, albedo: float, size: int) -> Scene:
    """The 40 m plane z = 0 of the light-object scenes, seen at an angle from (0, -7, 2), under ``lights``."""
    return Scene(width=size, height=size, camera=look_at_camera((0, -7, 2.0), (0, -3, 0), fov_deg=25),
                 vertices=np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]], np.float32),
                 triangles=np.array([[0, 1, 2], [0, 2, 3]], np.int32), triangle_material=np.zeros(2, np.int32),
                 material_albedo=[[albedo] * 3], material_emission=[[0, 0, 0]], lights=lights)


def plane_under_point_lights(count: int, albedo: float = 0.5, size: int = 24,
                             suns: int = 0) -> tuple[Scene, np.ndarray]:
    """The plane of ``plane_under_light`` under ``count`` point lights of radius 0 at heights 0.6 to 1.5 and
    different colours, and up to two suns (``SUN_DIRECTIONS``: one of angle 0, one of half-angle 0.1 rad, whose
    disk is wholly above the horizon); exact image ρ/π (Σ I cos θ / d² + Σ E cos θ_sun), a sun's irradiance
    E = π L sin² α (Lambert's formula for a spherical cap above the horizon; L for a sun of angle 0),
    direct light only."""
    rng = np.random.default_rng(count)
    pos = np.c_[rng.uniform(-2, 2, count), rng.uniform(-4, 0, count), rng.uniform(0.6, 1.5, count)]
    intensity = rng.uniform(0.2, 2.0, (count, 3))
    kind = np.zeros(count, np.int32)
    direction = np.tile([0, 0, -1.0], (count, 1))
    omc = np.zeros(count)
    if suns:
        pos = np.r_[pos, np.zeros((suns, 3))]
        sun_radiance = np.array([[0.4, 0.3, 0.2], [30.0, 40.0, 50.0]])[:suns]
        intensity = np.r_[intensity, sun_radiance]
        kind = np.r_[kind, np.full(suns, 2, np.int32)]
        direction = np.r_[direction, SUN_DIRECTIONS[:suns]]
        omc = np.r_[omc, 1.0 - np.cos(SUN_HALF_ANGLES[:suns])]
    total = count
    count = len(kind)
    lights = Lights(kind=kind, flags=np.full(count, 7, np.int32),
                    soft_falloff=np.zeros(count, np.int32), position=pos.astype(np.float32),
                    direction=direction.astype(np.float32),
                    axis_u=np.zeros((count, 3), np.float32), axis_v=np.zeros((count, 3), np.float32),
                    spot_rows=np.tile(np.eye(3), (count, 1, 1)).astype(np.float32),
                    radiance=intensity.astype(np.float32), radius=np.zeros(count, np.float32),
                    cos_half=(1.0 - omc).astype(np.float32), one_minus_cos_half=omc.astype(np.float32),
                    spot_smooth=np.zeros(count, np.float32), area=np.zeros(count, np.float32),
                    names=[f"Point.{i}" for i in range(total)] + [f"Sun.{i}" for i in range(count - total)])
    scene = lit_plane(lights, albedo, size)
    cam = scene.camera
    hit = plane_hits(cam, size).reshape(-1, 3).astype(np.float64)
    e = np.zeros((len(hit), 3))
    for i in range(total):
        to = pos[i] - hit
        d2 = np.sum(to * to, axis=1)
        e += (intensity[i] * (to[:, 2] / np.sqrt(d2) / d2)[:, None])
    for j in range(count - total):
        a = SUN_HALF_ANGLES[j]
        e += intensity[total + j] * (np.pi * np.sin(a) ** 2 if a > 0 else 1.0) * -SUN_DIRECTIONS[j, 2]
    k = PIXEL_POINTS
    return scene, (albedo / np.pi) * e.reshape(size, k, size, k, 3).mean(axis=(1, 3))


def plane_under_light(light: str = "sphere", albedo: float = 0.5, size: int = 24) -> tuple[Scene, np.ndarray]:
    """A large diffuse plane z = 0 lit by an emitter above it, seen at an angle by a camera that does not see
    the emitter; direct light only (max bounces 1). Returns the scene and each pixel's exact value
    ρ/π · E averaged over the pixel (8 x 8 points per pixel, the image is smooth at that scale).

    light: 'sphere' (a tessellated sphere, radius 0.25 at height 1, radiance 40: the sphere light of the
    accuracy tests, P/(4πd²)cos θ away from it) or 'tiny' (a 2 mm square of radiance 1e6 at height 1)."""
    plane_v = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]], np.float32)
    plane_t = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    if light == "sphere":
        lv, lt = uv_sphere(0.25, 12, 24)
        lv = lv + np.array([0, 0, 1.0], np.float32)
        le = 40.0
    else:
        h = 1e-3
        lv = np.array([[-h, -h, 1], [h, -h, 1], [h, h, 1], [-h, h, 1]], np.float32)
        lt = np.array([[0, 2, 1], [0, 3, 2]], np.int32)  # facing down
        le = 1e6
    verts = np.vstack([plane_v, lv])
    tris = np.vstack([plane_t, lt + len(plane_v)])
    cam = look_at_camera((0, -7, 2.0), (0, -3, 0), fov_deg=25)
    scene = Scene(width=size, height=size, camera=cam, vertices=verts, triangles=tris,
                  triangle_material=np.r_[np.zeros(2), np.ones(len(lt))].astype(np.int32),
                  material_albedo=[[albedo] * 3, [0, 0, 0]], material_emission=[[0, 0, 0], [le] * 3])
    hit = plane_hits(cam, size)
    # Triangles of the emitter facing the point by their winding (the tiny square's faces down; for the convex
    # sphere those are exactly the visible ones).
    light_tris = lv[lt].astype(np.float64)
    centre = light_tris.mean(axis=1)
    n_tri = np.cross(light_tris[:, 1] - light_tris[:, 0], light_tris[:, 2] - light_tris[:, 0])
    pts = hit.reshape(-1, 3)
    e = np.zeros(len(pts))
    for j in range(len(light_tris)):
        facing = ((pts - centre[j]) @ n_tri[j]) > 0
        if facing.any():
            e[facing] += lambert_irradiance(pts[facing], np.array([0, 0, 1.0]), light_tris[j:j + 1], le)
    expected = (albedo / np.pi) * e.reshape(size, PIXEL_POINTS, size, PIXEL_POINTS).mean(axis=(1, 3))
    return scene, expected


def rect_lights(centres, axes_u, axes_v, radiance, flags: int = 6) -> Lights:
    """Rectangle area lights (Lights rows) with centres, half-extent vectors u and v and radiance, each
    emitting towards u x v (flags: hit by BSDF rays and lighting diffuse surfaces, not seen by the camera)."""
    c, u, v = (np.asarray(a, np.float64).reshape(-1, 3) for a in (centres, axes_u, axes_v))
    n = len(c)
    normal = np.cross(u, v)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return Lights(kind=np.full(n, LIGHT_KINDS["AREA_RECT"], np.int32), flags=np.full(n, flags, np.int32),
                  soft_falloff=np.zeros(n, np.int32), position=c.astype(np.float32),
                  direction=normal.astype(np.float32), axis_u=u.astype(np.float32), axis_v=v.astype(np.float32),
                  spot_rows=np.tile(np.eye(3), (n, 1, 1)).astype(np.float32),
                  radiance=np.asarray(radiance, np.float32).reshape(n, 3), radius=np.zeros(n, np.float32),
                  cos_half=np.ones(n, np.float32), one_minus_cos_half=np.zeros(n, np.float32),
                  spot_smooth=np.zeros(n, np.float32),
                  area=(4 * np.linalg.norm(np.cross(u, v), axis=1)).astype(np.float32),
                  names=[f"Area.{i}" for i in range(n)])


def rect_corners(centre, u, v) -> np.ndarray:
    """The rectangle's two triangles (2, 3, 3), for Lambert's formula."""
    c, u, v = (np.asarray(a, np.float64) for a in (centre, u, v))
    q = [c - u - v, c + u - v, c + u + v, c - u + v]
    return np.array([[q[0], q[1], q[2]], [q[0], q[2], q[3]]])


def plane_under_rect_lights(albedo: float = 0.5, size: int = 24) -> tuple[Scene, np.ndarray]:
    """The plane of ``plane_under_light`` under three rectangle lights, sampled in solid angle or (the far,
    small one, below sampling/spherical_rectangle.MIN_RECT_SOLID_ANGLE) by area: a 1 x 0.6 m one low over the plane, a
    2 x 2 m one tilted 30° about x, and a 4 cm square 30 m up; exact image ρ/π Σ E, E by Lambert's formula."""
    t = np.radians(30.0)
    centres = [(-1.0, -3.0, 0.5), (1.5, -2.0, 1.5), (0.5, -3.5, 30.0)]
    axes_u = [(0.5, 0.0, 0.0), (1.0, 0.0, 0.0), (0.02, 0.0, 0.0)]
    axes_v = [(0.0, -0.3, 0.0), (0.0, -np.cos(t), -np.sin(t)), (0.0, -0.02, 0.0)]
    radiance = [(6.0, 4.0, 2.0), (1.0, 2.0, 3.0), (2.0e5, 2.0e5, 2.0e5)]
    lights = rect_lights(centres, axes_u, axes_v, radiance)
    assert np.all(lights.direction[:, 2] < 0), "every light faces the plane"
    scene = lit_plane(lights, albedo, size)
    cam = scene.camera
    pts = plane_hits(cam, size).reshape(-1, 3).astype(np.float64)
    e = np.zeros((len(pts), 3))
    for c, u, v, le in zip(centres, axes_u, axes_v, radiance):
        e += lambert_irradiance(pts, np.array([0, 0, 1.0]), rect_corners(c, u, v), 1.0)[:, None] * np.array(le)
    k = PIXEL_POINTS
    return scene, (albedo / np.pi) * e.reshape(size, k, size, k, 3).mean(axis=(1, 3))


def rock_library(unique: int = 50, copies: int = 20, rings: int = 70, segments: int = 72, size: int = 96,
                 seed: int = 0) -> Scene:
    """A scatter of ``unique`` different rocks (UV spheres of ``rings`` x ``segments``, about 10k triangles at
    the defaults, each displaced by its own random waves), each instanced ``copies`` times over a 60 m floor
    under a square lamp: a scene of many mid-sized unique meshes, whose trees' build time the set-up pays."""
    rng = np.random.default_rng(seed)
    floor = np.array([[-30, -30, 0], [30, -30, 0], [30, 30, 0], [-30, 30, 0]], np.float32)
    lamp = np.array([[-3, -3, 12], [3, -3, 12], [3, 3, 12], [-3, 3, 12]], np.float32)
    meshes = []
    for _ in range(unique):
        v, t = uv_sphere(1.0, rings, segments)
        waves = np.sin((v / np.linalg.norm(v, axis=1, keepdims=True)) @ rng.normal(size=(3, 4)) * 3).sum(axis=1)
        meshes.append(((v * (1 + 0.04 * waves)[:, None]).astype(np.float32), t.astype(np.int32)))
    count = unique * copies
    transforms = np.tile(np.eye(4), (count, 1, 1))
    transforms[:, :2, 3] = rng.uniform(-25, 25, (count, 2))
    transforms[:, 2, 3] = 0.8
    instances = Instances(
        vertices=np.vstack([v for v, _ in meshes]), triangles=np.vstack([t for _, t in meshes]),
        triangle_slot=np.zeros(sum(len(t) for _, t in meshes), np.int32),
        mesh_vertex_start=np.cumsum([0] + [len(v) for v, _ in meshes]),
        mesh_triangle_start=np.cumsum([0] + [len(t) for _, t in meshes]),
        instance_mesh=np.repeat(np.arange(unique), copies).astype(np.int32), instance_transform=transforms,
        instance_material_start=np.arange(count, dtype=np.int32), instance_materials=np.full(count, 2, np.int32),
        instance_object=np.zeros(count, np.int32))
    return Scene(width=size, height=size, camera=look_at_camera((0, -40, 25), (0, 0, 0), fov_deg=50),
                 vertices=np.vstack([floor, lamp]),
                 triangles=np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]], np.int32),
                 triangle_material=np.array([0, 0, 1, 1], np.int32),
                 material_albedo=[[0.7, 0.7, 0.7], [0, 0, 0], [0.6, 0.5, 0.4]],
                 material_emission=[[0, 0, 0], [50, 50, 50], [0, 0, 0]], instances=instances)
