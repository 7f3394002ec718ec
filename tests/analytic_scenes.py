"""Scenes with exact answers, built as numpy :class:`Scene` objects (no Blender needed)."""

from __future__ import annotations

import numpy as np

from addon.kernels import Camera, Scene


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
    return Camera(to_world=m, tan_half_x=th, tan_half_y=th / aspect, clip_start=1e-4, clip_end=1e6)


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
