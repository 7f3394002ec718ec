"""A warptrace :class:`Scene` as a Mitsuba 3 scene, so that Mitsuba renders the same image (speed vs. error).

    .venv/bin/python benchmarks/mitsuba_scene.py .gpu/cornell_box.npz --spp 1024 --size 64 --bounces 8

``to_mitsuba_dict`` builds the dictionary for ``mi.load_dict`` (it holds ``mi.Mesh`` objects, so it belongs to
the Mitsuba variant it was built in); ``render_mitsuba`` loads and renders it and returns the image in
warptrace's film layout, (H, W, 3) float64 with row 0 at the *bottom*, and the seconds of the render call.
Tested with mitsuba 3.9.1 (``pip install mitsuba==3.9.1``). ``llvm_ad_rgb`` needs a shared libLLVM that works
(Debian 12: ``apt-get install libllvm19``); ``DRJIT_LIBLLVM_PATH`` is set to it here when unset.

What maps to what (warptrace's conventions are in addon/kernels/scene/numpy_scene.py and lights/light_objects.py):
- Camera: ``perspective`` (``thinlens`` with depth of field, ``orthographic``), ``fov_axis`` x and
  fov = 2 atan(half_x). Mitsuba's camera looks along its local +Z with +X to the *left* of the image, so its
  to_world is warptrace's with the X and Z axes negated (a 180° turn about Y: not mirrored). Clipping is by
  planes in both. Shift and non-square pixels raise NotImplementedError.
- Film: ``hdrfilm`` with a ``box`` filter (Mitsuba's is one pixel wide, as warptrace's box of width 1; other
  widths warn and become 1 px). Mitsuba has no Blackman-Harris filter: that one becomes a ``gaussian`` of the
  same standard deviation (a warning says so), which gives the same image mean but not the same per-pixel
  blur; set ``scene.film.filter_type = 'BOX'`` (width 1) on both sides to compare pixels. Mitsuba splats
  samples through its filter where warptrace importance-samples it: same expectation, different noise. A
  render region becomes the film's crop window. Transparent film raises NotImplementedError.
- Materials: one Mitsuba ``mesh`` per material, ``twosided`` ``diffuse`` (warptrace's Lambertian is
  two-sided), with the scene's vertex normals where it has them (a material's flat triangles, whose vertex
  normals are zero, become a flat mesh of their own).
- Mesh emission: warptrace's is *two-sided*; Mitsuba's ``area`` emitter is one-sided (it emits on the side
  of the face normal). By default (in JIT variants) a small Python emitter here emits the same radiance from
  both sides, which matches warptrace exactly. ``emission_side='camera'`` uses Mitsuba's ``area`` instead,
  each emissive triangle turned to face the camera's side of its plane (the Cornell box's ceiling light is
  stored facing up, into the void; turned down it matches), losing the other side's light;
  ``emission_side='stored'`` keeps the exported winding.
- Light objects: point of radius 0 -> ``point`` (intensity = the radiance field); sphere (radius > 0, no soft
  falloff) -> ``sphere`` with an ``area`` emitter of the same radiance; sun of angle 0 -> ``directional``
  (irradiance); area rectangle -> ``rectangle`` and area ellipse -> ``disk``, both scaled by axis_u/axis_v,
  emitting one-sided along ``direction``. In warptrace lights never block rays and reflect nothing: the light
  shapes' surface here is Mitsuba's ``null`` BSDF, which lets the paths that hit them (the camera's too, seeing
  a light from behind) go on unchanged. Two differences remain: each crossing counts as a path segment of
  ``max_depth``, and Mitsuba's shadow rays stop at light shapes, which loses the light of delta emitters
  (points, suns) behind them; for other emitters the path that crosses the shape carries that light in full (a
  null crossing is a delta event, so the next emitter hit has MIS weight 1). Soft-falloff points (Cycles 4.1+: a
  disk facing the shading point) become one Python emitter that samples warptrace's disk
  (``soft_falloff='disk'``, JIT variants only): exact, non-blocking and camera-invisible;
  ``soft_falloff='point'`` approximates them by point lights of intensity radiance x πr² (within (3/4)(r/d)² at
  distance d, wrong where a light grazes a surface). Spots, suns with an angle, lights hidden from diffuse rays,
  and lights whose camera visibility Mitsuba would get wrong while they may be in view (hidden spheres and area
  lights, visible soft-falloff disks) raise NotImplementedError.
- World: a ``constant`` emitter of ``world_radiance`` (omitted when black).
- Instances: one ``shapegroup`` per (mesh, material table), holding one mesh per material (and per flat or
  smooth part), and an ``instance`` per transform: the unique triangles are stored once, never flattened.
  Emissive instanced materials raise NotImplementedError (Mitsuba cannot instance emitters). Dr.Jit's
  symbolic calls (its default) trace every instance's surface interaction, and inside each one a call over
  every shape of the scene, instances included (ShapeGroup::compute_surface_interaction dispatches on a
  shape pointer gathered from the group): tracing grows as the number of instances squared, at every render
  call, since the traced program is not kept between calls. ``calls='evaluated'`` turns symbolic calls and
  loops off, so that each call runs only the instances its rays hit, one kernel each (cost linear in them);
  ``calls='auto'`` (the default) does so from EVALUATED_CALLS_MIN_INSTANCES instances on.
- Bounces: warptrace's max_bounces N counts reflections; Mitsuba's ``path`` ``max_depth`` counts path
  segments from the camera, so it is N + 1 (Cycles' bounces + 2). ``rr_depth`` 5, emitters visible.
- Sampler ``independent`` with ``sample_count`` = spp (Mitsuba splits large renders into passes itself).

The scene goes through warptrace's own ``sanitize_scene`` first, so both renderers see the same repaired data.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
import warnings

import numpy as np

_LLVM = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
if "DRJIT_LIBLLVM_PATH" not in os.environ and os.path.exists(_LLVM):
    os.environ["DRJIT_LIBLLVM_PATH"] = _LLVM

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from addon.kernels.film.pixel_filter import blackman_harris  # noqa: E402
from addon.kernels.scene import LIGHT_FLAGS, LIGHT_KINDS, Scene, sanitize_scene  # noqa: E402

VISIBLE_CAMERA, VISIBLE_DIFFUSE = LIGHT_FLAGS["VISIBLE_CAMERA"], LIGHT_FLAGS["VISIBLE_DIFFUSE"]

# Mitsuba's camera: +Z forward, +X to the image's left, +Y up; warptrace's: -Z forward, +X right, +Y up.
_FLIP_XZ = np.diag([-1.0, 1.0, -1.0, 1.0])


def _use_variant(variant: str) -> None:
    if mi.variant() != variant:
        mi.set_variant(variant)


_PLUGINS: dict[str, tuple] = {}


def _emitter_classes():
    """warptrace's two emitters that Mitsuba lacks, as Python plugins of the active variant (Dr.Jit traces them
    into the same kernels as the built-in ones): a two-sided area emitter for mesh emission, and the
    soft-falloff point lights (disks facing the shading point) of a scene, all in one emitter."""
    variant = mi.variant()
    if variant in _PLUGINS:
        return _PLUGINS[variant]
    pointer = getattr(mi, "EmitterPtr", lambda emitter: emitter)  # scalar variants take the object itself

    class TwoSidedArea(mi.Emitter):
        """Constant radiance from both sides of its shape (Mitsuba's ``area`` is one-sided). Shape sampling
        and its pdf already use |cos| at the light, so only the side tests of ``area`` are left out."""

        def __init__(self, radiance):
            super().__init__(mi.Properties())
            self.radiance = mi.Color3f(*(float(c) for c in radiance))
            self.m_flags = int(mi.EmitterFlags.Surface)

        def sample_direction(self, it, sample, active=True):
            ds = self.get_shape().sample_direction(it, sample, active)
            ok = active & (ds.pdf > 0) & (dr.dot(ds.d, ds.n) != 0)
            ds.emitter = pointer(self)
            # Divide only where valid: scalar variants raise on 1 / 0.
            weight = dr.select(ok, dr.rcp(dr.select(ok, ds.pdf, 1.0)), 0.0)
            ds.pdf = dr.select(ok, ds.pdf, 0.0)
            return ds, self.radiance * weight

        def pdf_direction(self, it, ds, active=True):
            return self.get_shape().pdf_direction(it, ds, active)

        def eval_direction(self, it, ds, active=True):
            return dr.select(active, self.radiance, 0.0)

        def eval(self, si, active=True):
            return dr.select(active, self.radiance, 0.0)

        def sample_position(self, time, sample, active=True):
            ps = self.get_shape().sample_position(time, sample, active)
            ok = ps.pdf > 0
            return ps, dr.select(ok, dr.rcp(dr.select(ok, ps.pdf, 1.0)), 0.0)

        def pdf_position(self, ps, active=True):
            return self.get_shape().pdf_position(ps, active)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            raise NotImplementedError("light tracing from warptrace's two-sided area emitter")

        def bbox(self):
            return self.get_shape().bbox()

        def traverse(self, callback):
            pass

        def to_string(self):
            return f"TwoSidedArea[radiance={self.radiance}]"

    class FacingDisks(mi.Emitter):
        """Soft-falloff point lights (Cycles 4.1+): each a disk of radius r and radiance L centred on the light
        and facing the shading point, sampled uniformly by area as warptrace's ``sample_light`` does. They are
        reached by next-event estimation only (a delta sample, full weight): warptrace combines that with BSDF
        rays hitting the disk, which has the same expectation. One emitter holds them all and picks one by
        power (radiance x r²), the rest of the sample reused for the disk."""

        def __init__(self, position, radius, radiance):
            super().__init__(mi.Properties())
            position, radiance = np.asarray(position, np.float64), np.asarray(radiance, np.float64)
            radius = np.asarray(radius, np.float64)
            self.position = mi.Point3f(*(mi.Float(position[:, k]) for k in range(3)))
            self.radius = mi.Float(radius)
            self.radiance = mi.Color3f(*(mi.Float(radiance[:, k]) for k in range(3)))
            self.choice = mi.DiscreteDistribution(mi.Float(np.maximum(radiance.sum(1), 1e-30) * radius**2))
            lo, hi = (position - radius[:, None]).min(0), (position + radius[:, None]).max(0)
            self.box = mi.ScalarBoundingBox3f(lo.tolist(), hi.tolist())
            self.m_flags = int(mi.EmitterFlags.DeltaPosition)

        def sample_direction(self, it, sample, active=True):
            index, u, pmf = self.choice.sample_reuse_pmf(sample.x, active)
            c = dr.gather(mi.Point3f, self.position, index, active)
            r = dr.gather(mi.Float, self.radius, index, active)
            radiance = dr.gather(mi.Color3f, self.radiance, index, active)
            n = dr.normalize(it.p - c)
            disk = mi.warp.square_to_uniform_disk_concentric(mi.Point2f(u, sample.y))
            q = c + mi.Frame3f(n).to_world(mi.Vector3f(disk.x, disk.y, 0.0)) * r
            to_light = q - it.p
            dist = dr.norm(to_light)
            d = to_light / dist
            cos_light = -dr.dot(n, d)
            # warptrace's density of this point (lights/light_objects.disk_pdf), in Dr.Jit's types: a Mitsuba
            # plugin runs in them, so it cannot call the Warp function.
            pdf = dr.square(dist) / (dr.pi * dr.square(r) * cos_light) * pmf
            ok = active & (dist > 0) & (cos_light > 0) & (r > 0)
            ds = dr.zeros(mi.DirectionSample3f)
            ds.p, ds.n, ds.d, ds.dist, ds.time = q, n, d, dist, it.time
            ds.pdf = dr.select(ok, pdf, 0.0)
            ds.delta = mi.Bool(True)
            ds.emitter = pointer(self)
            return ds, dr.select(ok, radiance / pdf, 0.0)

        def pdf_direction(self, it, ds, active=True):
            return mi.Float(0.0)

        def eval_direction(self, it, ds, active=True):
            return mi.Color3f(0.0)

        def eval(self, si, active=True):
            return mi.Color3f(0.0)

        def sample_position(self, time, sample, active=True):
            raise NotImplementedError("position sampling of warptrace's facing disks")

        def pdf_position(self, ps, active=True):
            return mi.Float(0.0)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            raise NotImplementedError("light tracing from warptrace's facing disks")

        def bbox(self):
            return self.box

        def traverse(self, callback):
            pass

        def to_string(self):
            return f"FacingDisks[{dr.width(self.radius)} lights]"

    _PLUGINS[variant] = (TwoSidedArea, FacingDisks)
    return _PLUGINS[variant]


def _rgb(value) -> dict:
    return {"type": "rgb", "value": [float(c) for c in np.asarray(value, np.float64).reshape(3)]}


def _pass_through() -> dict:
    """The surface of a light shape: warptrace's lights neither reflect nor block (module docstring)."""
    return {"type": "null"}


def _transform(m: np.ndarray):
    return mi.ScalarTransform4f(np.asarray(m, np.float64).tolist())


def blackman_harris_stddev(width: float) -> float:
    """Standard deviation in pixels of warptrace's (Cycles') Blackman-Harris filter of ``width``, whose window
    spans 2 x width (addon/kernels/film/pixel_filter.py)."""
    span = 2.0 * max(float(width), 1e-3)
    x = np.linspace(-0.5 * span, 0.5 * span, 4097)
    f = blackman_harris(x, span)
    return float(np.sqrt(np.trapezoid(x * x * f, x) / np.trapezoid(f, x)))


def _rfilter(film) -> dict:
    if film.filter_type == "BOX":
        if abs(float(film.filter_width) - 1.0) > 1e-6:
            warnings.warn(f"Mitsuba's box filter is one pixel wide: the scene's box of {film.filter_width} px "
                          "becomes 1 px (same image mean, less blur)", stacklevel=3)
        return {"type": "box"}
    if film.filter_type == "BLACKMAN_HARRIS":
        sd = blackman_harris_stddev(film.filter_width)
        warnings.warn(f"Mitsuba has no Blackman-Harris filter: using a gaussian of the same standard deviation "
                      f"({sd:.4f} px); set scene.film.filter_type='BOX' to compare pixel by pixel", stacklevel=3)
        return {"type": "gaussian", "stddev": sd}
    raise NotImplementedError(f"pixel filter {film.filter_type!r} has no Mitsuba counterpart here")


def _sensor(scene: Scene, spp: int, seed: int) -> dict:
    cam, film = scene.camera, scene.film
    if cam.shift_x != 0.0 or cam.shift_y != 0.0:
        raise NotImplementedError(f"camera shift ({cam.shift_x}, {cam.shift_y}) is not mapped to Mitsuba")
    if film.transparent:
        raise NotImplementedError("transparent film: Mitsuba's hide_emitters would hide lights too, not only "
                                  "the world")
    aspect = scene.width / scene.height
    if abs(cam.half_y * aspect - cam.half_x) > 1e-5 * max(cam.half_x, 1e-12):
        raise NotImplementedError(f"the view plane's aspect (half_x {cam.half_x}, half_y {cam.half_y}) is not the "
                                  f"image's ({scene.width} x {scene.height}): non-square pixels are not mapped")
    m = np.asarray(cam.to_world, np.float64).copy()
    m[:3, :3] /= np.linalg.norm(m[:3, :3], axis=0)  # no scale, as warptrace's camera uses it
    m = m @ _FLIP_XZ
    x, y, w, h = film.region(scene.width, scene.height)
    hdr = {"type": "hdrfilm", "width": int(scene.width), "height": int(scene.height), "pixel_format": "rgb",
           "component_format": "float32", "rfilter": _rfilter(film)}
    if (w, h) != (scene.width, scene.height):
        # warptrace counts rows from the bottom, Mitsuba from the top.
        hdr.update(crop_offset_x=int(x), crop_offset_y=int(scene.height - (y + h)), crop_width=int(w),
                   crop_height=int(h))
    near = max(float(cam.clip_start), 1e-6)
    sensor = {"film": hdr, "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
              "near_clip": near, "far_clip": max(float(cam.clip_end), 2.0 * near)}
    if cam.projection == "ORTHO":
        if cam.aperture_radius > 0:
            raise NotImplementedError("depth of field with an orthographic camera")
        # Mitsuba's orthographic camera spans [-1, 1] x [-1/aspect, 1/aspect] before to_world.
        sensor.update(type="orthographic", to_world=_transform(m @ np.diag([cam.half_x, cam.half_x, 1.0, 1.0])))
    elif cam.projection == "PERSP":
        sensor.update(type="perspective", fov_axis="x", fov=math.degrees(2.0 * math.atan(cam.half_x)),
                      to_world=_transform(m))
        if cam.aperture_radius > 0:
            sensor.update(type="thinlens", aperture_radius=float(cam.aperture_radius),
                          focus_distance=float(cam.focus_distance))
    else:
        raise NotImplementedError(f"camera projection {cam.projection!r}")
    return sensor


def _mesh(name: str, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray | None, bsdf, emitter=None):
    """An ``mi.Mesh`` from numpy arrays, with its BSDF and (optionally) area emitter attached."""
    props = mi.Properties()
    props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = emitter
    mesh = mi.Mesh(name, vertex_count=len(vertices), face_count=len(faces), has_vertex_normals=normals is not None,
                   has_vertex_texcoords=False, props=props)
    params = mi.traverse(mesh)
    # The buffers' own types: mi.Float and mi.UInt32 in JIT variants, dynamic arrays in scalar ones.
    params["vertex_positions"] = type(params["vertex_positions"])(np.ascontiguousarray(vertices, np.float32).ravel())
    params["faces"] = type(params["faces"])(np.ascontiguousarray(faces, np.uint32).ravel())
    if normals is not None:
        params["vertex_normals"] = type(params["vertex_normals"])(np.ascontiguousarray(normals, np.float32).ravel())
    params.update()
    return mesh


def _compact(vertices: np.ndarray, triangles: np.ndarray, vertex_normals: np.ndarray | None) -> list:
    """Vertices, faces and vertex normals (or None: flat) of a triangle subset, each part with only the vertices
    it uses: the triangles whose vertex normals are all zero (flat, as warptrace reads them) and the others."""
    smooth = (np.ones(len(triangles), bool) if vertex_normals is None
              else np.any(vertex_normals[triangles].reshape(len(triangles), -1) != 0, axis=1))
    parts = []
    for sel, with_normals in ((~smooth, False), (smooth, vertex_normals is not None)):
        if not sel.any():
            continue
        used, faces = np.unique(triangles[sel], return_inverse=True)
        parts.append((vertices[used], faces.reshape(-1, 3), vertex_normals[used] if with_normals else None))
    return parts


def _face_camera(vertices: np.ndarray, triangles: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """The triangles rewound so that their normals point to the side of their plane where ``eye`` is."""
    p = vertices.astype(np.float64)[triangles]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    away = np.einsum("ij,ij->i", n, eye[None, :] - p[:, 0]) < 0
    out = triangles.copy()
    out[away] = out[away][:, [0, 2, 1]]
    return out


class _Bsdfs:
    """One two-sided diffuse BSDF object per material, shared by every mesh that uses it."""

    def __init__(self, albedo: np.ndarray):
        self.albedo = albedo
        self.cache = {}

    def __getitem__(self, m: int):
        if m not in self.cache:
            self.cache[m] = mi.load_dict({"type": "twosided",
                                          "bsdf": {"type": "diffuse", "reflectance": _rgb(self.albedo[m])}})
        return self.cache[m]


def _surfaces(scene: Scene, bsdfs: _Bsdfs, emission_side: str) -> dict:
    out = {}
    eye = np.asarray(scene.camera.to_world, np.float64)[:3, 3]
    for m in np.unique(scene.triangle_material):
        sel = np.flatnonzero(scene.triangle_material == m)
        tris = scene.triangles[sel]
        emission = scene.material_emission[m]
        emits = bool(np.any(emission > 0))
        if emits and emission_side not in ("stored", "two-sided", "camera"):
            raise ValueError(f"emission_side must be 'two-sided', 'camera' or 'stored', not {emission_side!r}")
        if emits and emission_side == "camera":
            tris = _face_camera(scene.vertices, tris, eye)

        def emitter():  # one per mesh: a Mitsuba emitter belongs to one shape
            if not emits:
                return None
            if emission_side == "two-sided":
                return _emitter_classes()[0](emission)
            return mi.load_dict({"type": "area", "radiance": _rgb(emission)})

        name = scene.material_names[m] if m < len(scene.material_names) else f"material_{m}"
        for k, (v, f, n) in enumerate(_compact(scene.vertices, tris, scene.vertex_normals)):
            out[f"mesh_{m}_{k}"] = _mesh(f"{name}_{k}", v, f, n, bsdfs[int(m)], emitter())
    return out


def _instances(scene: Scene, bsdfs: _Bsdfs) -> dict:
    inst = scene.instances
    out = {}
    groups: dict[tuple, str] = {}
    for i in range(len(inst)):
        k = int(inst.instance_mesh[i])
        t0, t1 = int(inst.mesh_triangle_start[k]), int(inst.mesh_triangle_start[k + 1])
        v0, v1 = int(inst.mesh_vertex_start[k]), int(inst.mesh_vertex_start[k + 1])
        slots = inst.triangle_slot[t0:t1]
        start = int(inst.instance_material_start[i])
        materials = inst.instance_materials[start + slots] if len(slots) else np.zeros(0, np.int32)
        key = (k, materials.tobytes())
        if key not in groups:
            if np.any(scene.material_emission[np.unique(materials)] > 0):
                raise NotImplementedError(f"instance {i} (mesh {k}) has an emissive material: Mitsuba cannot "
                                          "instance emitters")
            group = {"type": "shapegroup"}
            tris = inst.triangles[t0:t1]
            for m in np.unique(materials):
                sel = np.flatnonzero(materials == m)
                normals = None if inst.vertex_normals is None else inst.vertex_normals[v0:v1]
                for j, (v, f, n) in enumerate(_compact(inst.vertices[v0:v1], tris[sel], normals)):
                    group[f"mesh_{m}_{j}"] = _mesh(f"instance_mesh_{k}_{m}_{j}", v, f, n, bsdfs[int(m)])
            groups[key] = f"shapegroup_{len(groups)}"
            out[groups[key]] = group
        out[f"instance_{i}"] = {"type": "instance", "shapegroup": {"type": "ref", "id": groups[key]},
                                "to_world": _transform(inst.instance_transform[i])}
    return out


def _may_be_seen(scene: Scene, center: np.ndarray, radius: float) -> bool:
    """Whether a ball of ``radius`` about ``center`` reaches into the camera's view (conservatively), so that
    whether camera rays see a light there matters."""
    cam = scene.camera
    m = np.asarray(cam.to_world, np.float64)
    axes = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0)
    x, y, z = axes.T @ (np.asarray(center, np.float64) - m[:3, 3])
    depth = -z
    if depth < cam.clip_start - radius or depth > cam.clip_end + radius:
        return False
    for coord, half in ((x, cam.half_x), (y, cam.half_y)):
        if cam.projection == "ORTHO":
            if abs(coord) - half > radius:
                return False
        elif (abs(coord) - half * depth) / math.hypot(1.0, half) > radius:
            return False
    return True


def _lights(scene: Scene, soft_falloff: str) -> dict:
    if soft_falloff not in ("disk", "point", "error"):
        raise ValueError(f"soft_falloff must be 'disk', 'point' or 'error', not {soft_falloff!r}")
    L = scene.lights
    out = {}
    disks = []
    for i in range(len(L)):
        kind, flags = int(L.kind[i]), int(L.flags[i])
        name = L.names[i] if i < len(L.names) else f"light {i}"
        radiance, pos, r = L.radiance[i].astype(np.float64), L.position[i].astype(np.float64), float(L.radius[i])
        if not flags & VISIBLE_DIFFUSE:
            raise NotImplementedError(f"light {name!r} is hidden from diffuse rays (Object > Visibility)")

        def hidden_check(what, extent):
            if not flags & VISIBLE_CAMERA and _may_be_seen(scene, pos, extent):
                raise NotImplementedError(f"light {name!r} ({what}) is hidden from the camera but in view: "
                                          "Mitsuba's hide_emitters hides all emitters at once")

        key = f"light_{i}"
        if kind == LIGHT_KINDS["POINT"]:
            if r <= 0:
                out[key] = {"type": "point", "position": pos.tolist(), "intensity": _rgb(radiance)}
            elif L.soft_falloff[i]:
                if soft_falloff == "error":
                    raise NotImplementedError(
                        f"light {name!r} is a soft-falloff point (a disk of radius {r} facing the shading point), "
                        "which Mitsuba lacks: pass soft_falloff='disk' (warptrace's disk as a Python emitter, "
                        "camera-invisible) or 'point' (a point light of intensity radiance x pi r^2)")
                if soft_falloff == "point":
                    out[key] = {"type": "point", "position": pos.tolist(),
                                "intensity": _rgb(radiance * math.pi * r * r)}
                else:
                    if flags & VISIBLE_CAMERA and _may_be_seen(scene, pos, r):
                        raise NotImplementedError(f"soft-falloff light {name!r} is visible to the camera and in "
                                                  "view: the disk emitter here is reached by light sampling only")
                    if mi.variant().startswith("scalar"):
                        raise NotImplementedError("soft_falloff='disk' needs a JIT variant (llvm_ad_rgb)")
                    disks.append((pos, r, radiance))
            else:
                hidden_check("a sphere", r)
                out[key] = {"type": "sphere", "center": pos.tolist(), "radius": r, "bsdf": _pass_through(),
                            "emitter": {"type": "area", "radiance": _rgb(radiance)}}
        elif kind == LIGHT_KINDS["SUN"]:
            if L.one_minus_cos_half[i] > 0:
                raise NotImplementedError(f"sun {name!r} has an angle (a cone of directions), which Mitsuba's "
                                          "directional emitter lacks")
            out[key] = {"type": "directional", "direction": L.direction[i].astype(np.float64).tolist(),
                        "irradiance": _rgb(radiance)}
        elif kind in (LIGHT_KINDS["AREA_RECT"], LIGHT_KINDS["AREA_ELLIPSE"]):
            u, v = L.axis_u[i].astype(np.float64), L.axis_v[i].astype(np.float64)
            hidden_check("an area light", float(np.linalg.norm(u) + np.linalg.norm(v)))
            n = L.direction[i].astype(np.float64)
            if np.dot(np.cross(u, v), n) < 0:
                u, v = v, u  # the same shape, with a right-handed frame around the emitting normal
            m = np.eye(4)
            m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = u, v, n / np.linalg.norm(n), pos
            shape = "rectangle" if kind == LIGHT_KINDS["AREA_RECT"] else "disk"
            out[key] = {"type": shape, "to_world": _transform(m), "bsdf": _pass_through(),
                        "emitter": {"type": "area", "radiance": _rgb(radiance)}}
        elif kind == LIGHT_KINDS["SPOT"]:
            raise NotImplementedError(f"spot light {name!r}: Mitsuba's spot falloff is not Cycles' smoothstep")
        else:
            raise NotImplementedError(f"light {name!r} of kind {kind}")
    if disks:
        pos, radius, radiance = (np.array(x) for x in zip(*disks))
        out["soft_falloff_lights"] = _emitter_classes()[1](pos, radius, radiance)
    return out


def to_mitsuba_dict(scene: Scene, spp: int, max_bounces: int, variant_hint: str = "llvm_ad_rgb", *, seed: int = 0,
                    emission_side: str = "auto", soft_falloff: str = "disk") -> dict:
    """The Mitsuba scene dictionary of ``scene`` (see the module docstring for the mapping and its limits).

    ``variant_hint`` is made the active Mitsuba variant (the meshes and emitters are built in it).
    ``emission_side``: 'two-sided' (warptrace's mesh emission, by a Python emitter), or Mitsuba's one-sided
    ``area`` with emissive triangles turned towards the camera ('camera') or kept as stored ('stored'); 'auto'
    is 'two-sided' in JIT variants and 'camera' in scalar ones, where Python plugins run once per sample
    (the Cornell box at 64², 1024 spp: 215 s instead of a few).
    ``soft_falloff``: 'disk' (warptrace's facing disk, by a Python emitter), 'point' (a point light of
    intensity radiance x πr²) or 'error'.
    """
    _use_variant(variant_hint)
    if emission_side == "auto":
        emission_side = "camera" if mi.variant().startswith("scalar") else "two-sided"
    scene, notes = sanitize_scene(scene)
    for note in notes:
        warnings.warn(f"warptrace's sanitize_scene: {note}", stacklevel=2)
    d = {"type": "scene",
         "integrator": {"type": "path", "max_depth": int(max_bounces) + 1, "rr_depth": 5, "hide_emitters": False},
         "sensor": _sensor(scene, int(spp), seed)}
    bsdfs = _Bsdfs(scene.material_albedo)
    if len(scene.triangles):
        d.update(_surfaces(scene, bsdfs, emission_side))
    if len(scene.instances):
        d.update(_instances(scene, bsdfs))
    d.update(_lights(scene, soft_falloff))
    if np.any(scene.world_radiance > 0):
        d["world"] = {"type": "constant", "radiance": _rgb(scene.world_radiance)}
    return d


def _evaluated(image):
    dr.eval(image)
    dr.sync_thread()
    return image


EVALUATED_CALLS_MIN_INSTANCES = 50
"""From this many instances on, ``calls='auto'`` renders with Dr.Jit's evaluated calls and loops: symbolic
tracing grows as the instances squared, evaluated calls as the instances (module docstring); the two cost
about the same at this count on the bench's instanced scene (llvm_ad_rgb)."""


def call_mode(scene: Scene, calls: str = "auto") -> str:
    """'symbolic' or 'evaluated': how Dr.Jit runs Mitsuba's virtual calls and loops for ``scene`` (see
    EVALUATED_CALLS_MIN_INSTANCES for 'auto')."""
    if calls not in ("auto", "symbolic", "evaluated"):
        raise ValueError(f"calls must be 'auto', 'symbolic' or 'evaluated', not {calls!r}")
    if calls == "auto":
        return "evaluated" if len(scene.instances) >= EVALUATED_CALLS_MIN_INSTANCES else "symbolic"
    return calls


@contextlib.contextmanager
def _jit_calls(mode: str):
    """Dr.Jit's symbolic calls and loops off within the block for 'evaluated' (a call inside a symbolic loop
    would be recorded symbolically anyway), left as they are for 'symbolic'."""
    with contextlib.ExitStack() as stack:
        if mode == "evaluated":
            for flag in (dr.JitFlag.SymbolicCalls, dr.JitFlag.SymbolicLoops):
                stack.enter_context(dr.scoped_set_flag(flag, False))
        yield


def render_mitsuba(scene: Scene, spp: int, max_bounces: int, variant: str = "llvm_ad_rgb", seed: int = 0, *,
                   warmup: bool = False, calls: str = "auto", **options) -> tuple[np.ndarray, float, float]:
    """Render ``scene`` with Mitsuba: the (H, W, 3) float64 image, row 0 at the bottom as warptrace's film, the
    seconds of the render call (``mi.render`` until its image is evaluated) and those of ``mi.load_dict``, which
    builds the BVH (as warptrace's and Cycles' render calls do); the conversion to a dict is not timed. The
    first render of a scene in a process includes Dr.Jit's kernel compilation (cached on disk across runs);
    ``warmup`` renders once untimed (other seed) first, so that the time is the steady state. ``calls``:
    Dr.Jit's call mode, 'auto', 'symbolic' or 'evaluated' (:func:`call_mode`). ``options`` go to
    :func:`to_mitsuba_dict` (emission_side, soft_falloff)."""
    mode = call_mode(scene, calls)
    description = to_mitsuba_dict(scene, spp, max_bounces, variant, seed=seed, **options)
    return render_description(description, spp, seed, warmup=warmup, mode=mode)


def render_description(description: dict, spp: int, seed: int = 0, *, warmup: bool = False,
                       mode: str = "symbolic") -> tuple[np.ndarray, float, float]:
    """:func:`render_mitsuba` of a dictionary from :func:`to_mitsuba_dict`, in Dr.Jit's call ``mode``
    ('symbolic' or 'evaluated')."""
    t0 = time.perf_counter()
    mi_scene = mi.load_dict(description)
    load_seconds = time.perf_counter() - t0
    with _jit_calls(mode):
        if warmup:
            _evaluated(mi.render(mi_scene, spp=int(spp), seed=int(seed) + 1))
        t0 = time.perf_counter()
        image = _evaluated(mi.render(mi_scene, spp=int(spp), seed=int(seed)))
        seconds = time.perf_counter() - t0
    return np.array(image, dtype=np.float64)[::-1, :, :3].copy(), seconds, load_seconds


def instancing(description: dict) -> dict:
    """How a dictionary from :func:`to_mitsuba_dict` draws instances: the number of ``instance`` and
    ``shapegroup`` plugins, the triangles stored in the groups (each unique mesh once per material table, not
    once per instance) and the number of meshes (one per material and flat or smooth part) in each group."""
    groups = [v for v in description.values() if isinstance(v, dict) and v.get("type") == "shapegroup"]
    meshes = [[m for m in g.values() if isinstance(m, mi.Mesh)] for g in groups]
    return {"instances": sum(1 for v in description.values() if isinstance(v, dict) and v.get("type") == "instance"),
            "shapegroups": len(groups), "shapegroup_triangles": sum(m.face_count() for ms in meshes for m in ms),
            "meshes_per_shapegroup": [len(ms) for ms in meshes]}


VARIANT_UNAVAILABLE = 3
"""The command line's exit status when the Mitsuba variant asked for does not load here (no libLLVM for
llvm_ad_rgb, no GPU for cuda_ad_rgb): nothing to compare, as opposed to a failure."""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("npz")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--bounces", type=int, default=8, help="the renderer's max_bounces N: diffuse reflections, "
                    "Cycles' Max Bounces + 1 (Mitsuba max_depth = N + 1)")
    ap.add_argument("--size", type=int, help="image width (default: the scene's; height keeps the aspect)")
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--box", action="store_true", help="box filter of width 1 instead of the scene's")
    ap.add_argument("--soft-falloff", default="disk", choices=["disk", "point", "error"])
    ap.add_argument("--emission-side", default="auto", choices=["auto", "two-sided", "camera", "stored"])
    ap.add_argument("--warmup", action="store_true", help="render once untimed first (kernel compilation)")
    ap.add_argument("--calls", default="auto", choices=["auto", "symbolic", "evaluated"],
                    help="Dr.Jit's virtual calls and loops (auto: evaluated from EVALUATED_CALLS_MIN_INSTANCES "
                         "instances on)")
    ap.add_argument("--out", help="save the image (row 0 at the bottom) to this .npy")
    ap.add_argument("--json", help="write the seconds, the call mode and how instances were drawn (instancing()) "
                    "to this file")
    args = ap.parse_args(argv)
    try:
        _use_variant(args.variant)
    except Exception as e:  # noqa: BLE001 - Dr.Jit raises ImportError or RuntimeError for a missing backend
        print(f"Mitsuba's {args.variant} variant does not load here: {type(e).__name__}: {e}", file=sys.stderr)
        sys.exit(VARIANT_UNAVAILABLE)
    scene = Scene.load_npz(args.npz)
    if args.size:
        scene.width, scene.height = args.size, max(1, round(args.size * scene.height / scene.width))
    if args.box:
        scene.film.filter_type, scene.film.filter_width = "BOX", 1.0
    mode = call_mode(scene, args.calls)
    description = to_mitsuba_dict(scene, args.spp, args.bounces, args.variant, seed=args.seed,
                                  soft_falloff=args.soft_falloff, emission_side=args.emission_side)
    drawn = instancing(description)
    image, seconds, load_seconds = render_description(description, args.spp, args.seed, warmup=args.warmup,
                                                      mode=mode)
    h, w = image.shape[:2]
    print(f"{os.path.basename(args.npz)} with Mitsuba {mi.__version__} {args.variant} ({mode} calls): {w}x{h}, "
          f"{args.spp} spp, {args.bounces} bounces (max_depth {args.bounces + 1}): render {seconds:.3f} s = "
          f"{w * h * args.spp / seconds / 1e6:.2f} M samples/s; mean {np.round(image.mean(axis=(0, 1)), 5).tolist()}; "
          f"{drawn['instances']} instances of {drawn['shapegroups']} shape groups", flush=True)
    if args.out:
        np.save(args.out, image)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"variant": args.variant, "calls": mode, "spp": args.spp, "seconds": seconds,
                       "load_seconds": load_seconds, **drawn}, f, indent=1)


if __name__ == "__main__":
    main()
