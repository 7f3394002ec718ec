"""Instancing: a scene drawn through instances renders as the same scene flattened into one mesh."""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from addon.kernels import Renderer, Scene, render_progressive
from addon.kernels.geometry.device_geometry import Geometry, InstanceSet
from addon.kernels.geometry.traversal import closest_hit, occluded
from addon.kernels.integrator.features import features_of
from addon.kernels.options import DEFAULT_OPTIONS
from addon.kernels.render.device_scene import upload_scene
from addon.kernels.runtime import init_warp
from addon.kernels.scene import Instances, sanitize_scene
from support.analytic_scenes import look_at_camera, rock_library, uv_sphere
from support.levers import with_bvh_layout
from support.stats import assert_agrees


def spheres_scene(instanced: bool) -> Scene:
    """A floor and a light quad (flattened), and nine spheres: three meshes (one smooth), three instances
    each, with per-instance materials, rotation and non-uniform scale."""
    floor_v = np.array([[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]], np.float32)
    lamp_v = np.array([[-1, -1, 4], [1, -1, 4], [1, 1, 4], [-1, 1, 4]], np.float32)
    base_v = np.vstack([floor_v, lamp_v])
    base_t = np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]], np.int32)
    base_m = np.array([0, 0, 1, 1], np.int32)
    meshes = [uv_sphere(0.5, 8, 12), uv_sphere(0.6, 6, 6), uv_sphere(0.4, 12, 16)]
    normals = [None, None, None]
    v2, t2 = meshes[2]
    n2 = v2 / np.linalg.norm(v2, axis=1, keepdims=True)
    normals[2] = n2.astype(np.float32)  # smooth; the others flat (zero vertex normals)
    transforms, mesh_of, tables = [], [], []
    for k in range(9):
        m = np.eye(4)
        a = 0.7 * k
        rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        m[:3, :3] = rot @ np.diag([1.0, 1.0 + 0.2 * (k % 3), 1.0])
        m[:3, 3] = [-3 + 3 * (k % 3), -3 + 3 * (k // 3), 0.7]
        transforms.append(m)
        mesh_of.append(k % 3)
        tables.append([2 + (k % 2)])
    cam = look_at_camera((0, -9, 6), (0, 0, 0.5), fov_deg=50)
    albedo = [[0.7, 0.7, 0.7], [0, 0, 0], [0.8, 0.3, 0.2], [0.2, 0.5, 0.8]]
    emission = [[0, 0, 0], [20, 20, 20], [0, 0, 0], [0, 0, 0]]
    if instanced:
        vs = np.cumsum([0] + [len(v) for v, _ in meshes])
        ts = np.cumsum([0] + [len(t) for _, t in meshes])
        inst = Instances(
            vertices=np.vstack([v for v, _ in meshes]), triangles=np.vstack([t for _, t in meshes]),
            triangle_slot=np.zeros(ts[-1], np.int32),
            vertex_normals=np.vstack([normals[i] if normals[i] is not None else np.zeros_like(meshes[i][0])
                                      for i in range(3)]),
            mesh_vertex_start=vs, mesh_triangle_start=ts, instance_mesh=np.array(mesh_of, np.int32),
            instance_transform=np.array(transforms), instance_material_start=np.arange(9, dtype=np.int32),
            instance_materials=np.array([t[0] for t in tables], np.int32), instance_object=np.zeros(9, np.int32))
        return Scene(width=48, height=32, camera=cam, vertices=base_v, triangles=base_t, triangle_material=base_m,
                     material_albedo=albedo, material_emission=emission, instances=inst)  # flat world
    verts, tris, mats, vn = [base_v], [base_t], [base_m], [np.zeros_like(base_v)]
    offset = len(base_v)
    for k in range(9):
        v, t = meshes[mesh_of[k]]
        m = transforms[k]
        verts.append((v @ m[:3, :3].T + m[:3, 3]).astype(np.float32))
        tris.append(t + offset)
        offset += len(v)
        mats.append(np.full(len(t), tables[k][0], np.int32))
        n = normals[mesh_of[k]]
        if n is None:
            n = np.zeros_like(v)
        else:
            n = n @ np.linalg.inv(m[:3, :3])  # the inverse transpose, row by row
            n = n / np.linalg.norm(n, axis=1, keepdims=True)
        vn.append(n)
    return Scene(width=48, height=32, camera=cam, vertices=np.vstack(verts), triangles=np.vstack(tris),
                 triangle_material=np.concatenate(mats), material_albedo=albedo, material_emission=emission,
                 vertex_normals=np.vstack(vn).astype(np.float32))


def test_instances_render_as_the_flattened_scene(device):
    images = []
    for instanced, seed in ((True, 1), (False, 2)):
        with Renderer(spheres_scene(instanced), device=device, max_bounces=4, seed=seed) as r:
            assert r.features.instances == instanced
            render_progressive(r, samples=128)
            images.append(r.film.mean()[::-1])
    assert np.all(np.isfinite(images[0]))
    z = assert_agrees(images[0], images[1], grid=4, what="instanced vs flattened")
    print(f"\nMEASURED instances vs flattened on {device}: image mean "
          f"{(images[0].mean() / images[1].mean() - 1) * 100:+.2f} %, largest region |z| "
          f"{max(np.abs(v).max() for v in z.values()):.2f}")


@wp.kernel
def scene_hits(geo: Geometry, inst: InstanceSet, origins: wp.array(dtype=wp.vec3), dirs: wp.array(dtype=wp.vec3),
               instanced: bool, wide: bool, ts: wp.array(dtype=float), shadow: wp.array(dtype=wp.vec2i)):
    i = wp.tid()
    h = closest_hit(geo, inst, origins[i], dirs[i], 1.0e30, instanced, wide, False)
    ts[i] = wp.where(h.found, h.t, -1.0)
    if h.found:
        # something before a limit just past the hit, nothing before one just short of it
        past = occluded(geo, inst, origins[i], dirs[i], h.t * 1.001, instanced, wide, False)
        short = occluded(geo, inst, origins[i], dirs[i], h.t * 0.999, instanced, wide, False)
        shadow[i] = wp.vec2i(wp.where(past, 1, 0), wp.where(short, 1, 0))


def test_instance_traversal_finds_the_flattened_hits(device):
    """Ray by ray, the instanced scene's closest hits and shadow rays (through the top-level tree, binary and
    wide) are the flattened scene's: the same distances, to float32 rounding of the transforms."""
    init_warp()
    rng = np.random.default_rng(4)
    n = 4000
    origins = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(2.0, 5.0, n)])
    targets = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(0.0, 1.4, n)])
    dirs = targets - origins
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    o = wp.array(origins.astype(np.float32), dtype=wp.vec3, device=device)
    d = wp.array(dirs.astype(np.float32), dtype=wp.vec3, device=device)
    results = {}
    for instanced in (False, True):
        scene, _ = sanitize_scene(spheres_scene(instanced))
        for wide in (False, True):
            options = with_bvh_layout(DEFAULT_OPTIONS, wide)
            ds = upload_scene(scene, device, features_of(scene, device=device, options=options), options)
            ts = wp.zeros(n, dtype=float, device=device)
            shadow = wp.zeros(n, dtype=wp.vec2i, device=device)
            wp.launch(scene_hits, n, [ds.geometry, ds.instances, o, d, instanced, wide, ts, shadow], device=device)
            results[instanced, wide] = ts.numpy(), shadow.numpy()
    flat_t = results[False, False][0]
    hit = flat_t > 0
    assert hit.mean() > 0.9
    for (instanced, wide), (t, shadow) in results.items():
        what = f"{'instanced' if instanced else 'flattened'}, {'wide' if wide else 'binary'} BVH"
        assert np.array_equal(t > 0, hit), f"{what}: {np.sum((t > 0) != hit)} rays hit differently"
        rel = np.abs(t[hit] - flat_t[hit]) / flat_t[hit]
        assert rel.max() < 1e-4, f"{what}: t differs by {rel.max():.2e}"
        assert np.all(shadow[hit, 0] == 1) and np.all(shadow[hit, 1] == 0), f"{what}: shadow rays wrong"
    print(f"\nMEASURED instance traversal on {device}: {hit.sum()} hits of {n} rays the same through both top-level "
          "trees as flattened")


def test_npz_round_trip_and_files_with_corner_normals(tmp_path):
    """save_npz / load_npz keep the scene (the instanced spheres render the same after the trip), and a file
    from before per-vertex normals (``corner_normals``, three per triangle) still loads smooth: each corner
    becomes a vertex, and it renders as the per-vertex scene does, to float32 rounding."""
    scene = spheres_scene(True)
    path = tmp_path / "spheres.npz"
    scene.save_npz(path)
    inst = scene.instances
    mesh = np.repeat(np.arange(inst.num_meshes), np.diff(inst.mesh_triangle_start))
    corners = inst.vertex_normals[inst.triangles + inst.mesh_vertex_start[:-1][mesh, None]]
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k != "instances_vertex_normals"}
    legacy = tmp_path / "legacy.npz"
    np.savez(legacy, instances_corner_normals=corners, **arrays)
    images = []
    for s in (scene, Scene.load_npz(path), Scene.load_npz(legacy)):
        with Renderer(s, device="cpu", max_bounces=2, seed=3) as r:
            r.add_samples(4)
            images.append(r.film.mean())
    np.testing.assert_array_equal(images[1], images[0])
    np.testing.assert_allclose(images[2], images[0], rtol=1e-4, atol=1e-6)
    assert not np.allclose(images[0], 0)


def test_own_sah_trees_stay_within_their_budget():
    """build.own_sah_choice: meshes in the options' size range take our own SAH tree by priority (the most
    instanced first) while their triangles in all stay within the budget; 0 is no limit."""
    from addon.kernels.geometry.build import own_sah_choice
    from addon.kernels.options import CPU_BVH

    counts = [500, 12_000, 12_000, 12_000, 30_000, 8_000]  # 500 and 30,000 are outside (1,000, 20,000]
    priority = [np.inf, 1, 5, 3, 9, 2]
    budgeted = dataclasses.replace(CPU_BVH, own_sah_budget=25_000)
    # by priority: 30,000 (out of range), 12,000 (5) taken, 12,000 (3) taken, 8,000 (2) over the budget, 12,000 (1)
    assert own_sah_choice(counts, priority, budgeted) == [False, False, True, True, False, False]
    unlimited = dataclasses.replace(CPU_BVH, own_sah_budget=0)
    assert own_sah_choice(counts, priority, unlimited) == [False, True, True, True, False, True]


def test_a_scene_renders_the_same_whichever_meshes_get_our_own_trees():
    """A rock library (support.analytic_scenes: four unique 3,120-triangle meshes, three copies each) rendered
    with our own SAH trees for all of them, for the two the budget allows, and for none: the same image to the
    bit (a tree changes which boxes a ray visits, never which triangle it hits nearest)."""
    scene = rock_library(4, 3, 40, 40, size=32)
    cpu = DEFAULT_OPTIONS.cpu_bvh
    sums = {}
    for name, change in {"all": dict(own_sah_budget=0), "two": dict(own_sah_budget=7_000),
                         "none": dict(own_sah_triangles=(0, 0))}.items():
        options = dataclasses.replace(DEFAULT_OPTIONS, cpu_bvh=dataclasses.replace(cpu, **change))
        with Renderer(scene, device="cpu", options=options) as r:
            r.add_samples(4)
            sums[name] = r.film.sum.numpy().copy()
    assert sums["all"].mean() > 0
    assert np.array_equal(sums["all"], sums["two"]) and np.array_equal(sums["all"], sums["none"])
