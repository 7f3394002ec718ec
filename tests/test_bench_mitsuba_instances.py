"""The benchmark's Mitsuba 3 scene (benchmarks/mitsuba_scene.py, run as the command the bench's users run, since
tests import no benchmark module) draws instances through Mitsuba's own ``shapegroup`` and ``instance``
plugins, unflattened, and renders the image warptrace renders: per-instance materials, a mesh of two material
slots, rotation and non-uniform scale, smooth and flat meshes, in both of Dr.Jit's call modes (symbolic, and
the evaluated calls the bench uses from many instances on)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from addon.kernels import Renderer, Scene, render_progressive
from support.stats import paired_region_z, z_critical
from tests.conftest import ROOT
from tests.test_kernels_instances import spheres_scene

SAMPLES = 64
BOUNCES = 4
WIDTH, HEIGHT = 96, 64
"""96 x 64 rather than spheres_scene's 48 x 32: a region's paired z for a bias confined to k pixels cannot
exceed about sqrt(k) however many samples are taken (the bias enters its standard error too), so more pixels
per sphere, not more samples, is what lets a wrong material table or instance transform stand out."""
CONVERTER = os.path.join(ROOT, "benchmarks", "mitsuba_scene.py")
VARIANT_UNAVAILABLE = 3
"""mitsuba_scene.py's exit status when llvm_ad_rgb does not load (its VARIANT_UNAVAILABLE)."""


def two_slot_spheres() -> Scene:
    """tests/test_kernels_instances.spheres_scene (three meshes, nine instances, each with its own transform
    and material) with the second mesh's odd triangles in a second material slot: every instance's table is
    (its material, the other sphere material), so the mesh-1 instances are two-coloured. WIDTH x HEIGHT, its
    view plane of the image's aspect (square pixels, which the Mitsuba conversion needs)."""
    scene = dataclasses.replace(spheres_scene(True), width=WIDTH, height=HEIGHT)
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, half_y=scene.camera.half_x * HEIGHT
                                                                  / WIDTH))
    inst = scene.instances
    t0, t1 = int(inst.mesh_triangle_start[1]), int(inst.mesh_triangle_start[2])
    slot = inst.triangle_slot.copy()
    slot[t0:t1] = np.arange(t1 - t0) % 2
    first = inst.instance_materials[inst.instance_material_start]
    tables = np.column_stack([first, 5 - first]).astype(np.int32)  # materials 2 and 3, the other one second
    inst = dataclasses.replace(inst, triangle_slot=slot, instance_materials=tables.ravel(),
                               instance_material_start=(2 * np.arange(len(inst))).astype(np.int32))
    return dataclasses.replace(scene, instances=inst)


def mitsuba_render(npz, out_dir, calls: str, seed: int) -> tuple[np.ndarray, dict]:
    """The converter's image (row 0 at the bottom) and its --json record, or a skip where Mitsuba's
    llvm_ad_rgb variant does not load here."""
    image, info = out_dir / f"{calls}.npy", out_dir / f"{calls}.json"
    proc = subprocess.run([sys.executable, CONVERTER, str(npz), "--spp", str(SAMPLES), "--bounces", str(BOUNCES),
                           "--seed", str(seed), "--calls", calls, "--out", str(image), "--json", str(info)],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    if proc.returncode == VARIANT_UNAVAILABLE:
        pytest.skip(f"{proc.stderr.strip()} (Debian 12: apt-get install libllvm19)")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(image), json.loads(info.read_text())


def test_instances_are_mitsuba_instances_and_render_as_warptrace(tmp_path):
    pytest.importorskip("mitsuba", reason="Mitsuba 3 is not installed (pip install -r requirements-bench.txt)")
    scene = two_slot_spheres()
    npz = tmp_path / "spheres.npz"
    scene.save_npz(npz)
    inst = scene.instances
    with Renderer(scene, device="cpu", max_bounces=BOUNCES, seed=1) as r:
        render_progressive(r, samples=SAMPLES)
        ours = r.film.mean().astype(np.float64)
    assert np.all(np.isfinite(ours)) and ours.mean() > 0

    # Mesh k with its first material m fixes the whole table here: one shapegroup per such pair, each with
    # the mesh's triangles once (split by material: two meshes for the two-slot one), never one per instance.
    tables = {(int(inst.instance_mesh[i]), int(inst.instance_materials[inst.instance_material_start[i]]))
              for i in range(len(inst))}
    per_mesh = np.diff(inst.mesh_triangle_start)
    calls = ("symbolic", "evaluated")
    measured = {}
    for k, mode in enumerate(calls):
        theirs, info = mitsuba_render(npz, tmp_path, mode, seed=10 + k)
        assert info["calls"] == mode
        assert info["instances"] == len(inst)
        assert info["shapegroups"] == len(tables)
        assert info["shapegroup_triangles"] == sum(int(per_mesh[m]) for m, _ in tables)
        assert sorted(set(info["meshes_per_shapegroup"])) == [1, 2]
        assert theirs.shape == ours.shape and np.all(np.isfinite(theirs))
        # Paired test per region (support/stats.py): both images are unbiased estimates of the same pixels
        # with independent noise, so each region's mean difference over its own standard error is
        # asymptotically standard normal. Regions that see only black (no world light) differ by exactly 0.
        measured[mode] = (paired_region_z(theirs, ours, grid=4), info["seconds"], theirs.mean() / ours.mean() - 1)
    # Bonferroni over every region, channel and call mode at the family-wise 1e-3: a correct converter
    # fails once in a thousand runs.
    crit = z_critical(sum(len(z) for z, _, _ in measured.values()) * ours.shape[2])
    for mode, (z, seconds, rel) in measured.items():
        worst = max(np.abs(v).max() for v in z.values())
        print(f"\nMEASURED Mitsuba {mode} calls vs warptrace, instanced spheres: image mean {rel * 100:+.2f} %, "
              f"largest region |z| {worst:.2f} (bound {crit:.2f}), render {seconds:.2f} s")
        bad = {name: v.round(2) for name, v in z.items() if np.any(np.abs(v) > crit)}
        assert not bad, f"Mitsuba ({mode} calls) differs from warptrace beyond the noise: {bad}"
