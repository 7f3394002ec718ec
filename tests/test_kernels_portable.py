"""The portable CPU kernels (kernels/portable.py): shipped in the package, a render with a cold kernel cache
starts with them at once, compiles the native build meanwhile and switches to it; both builds render the same
bits."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

from addon.kernels import Renderer, RenderOptions
from addon.kernels.integrator.compile_process import STALE_SECONDS, claim, marker_age
from addon.kernels.integrator.path import device_kernel
from addon.kernels.portable import SETUP_KERNELS, ship_module
from support.analytic_scenes import plane_under_point_lights
from tests.conftest import ROOT

SAMPLES = 4

# In a fresh process with an empty kernel cache and only the shipped folder TMP/shipped: the render's first
# passes, the compile in the background waited for, then further passes.
COLD_START = """
import json, os, sys
sys.path.insert(0, {root!r})
import numpy as np
import warp as wp
from addon.kernels.runtime import init_warp
from addon.kernels.portable import is_compiled
from addon.kernels import Renderer
from addon.kernels.integrator.compile_process import STALE_SECONDS, claim, marker_age
from addon.kernels.integrator.path import device_kernel
from support.analytic_scenes import plane_under_point_lights
init_warp(kernel_cache_dir={cache!r}, portable_root={shipped!r})
seeded = sorted(os.listdir(wp.config.kernel_cache_dir))
r = Renderer(plane_under_point_lights(2)[0], device="cpu")
out = {{"seeded": seeded, "first_build": r.kernel_build,
       "native_compiled_at_start": is_compiled(device_kernel(r.features, "cpu").module)}}
r.add_samples({samples})
r.native_compile.result()
r.add_samples({samples})
out["last_build"] = r.kernel_build
out["markers_left"] = [n for n in os.listdir(wp.config.kernel_cache_dir) if n.endswith(".compiling")]
np.save({image!r}, r.film.rgba())
print(json.dumps(out))
"""


def native_image(samples: int) -> np.ndarray:
    with Renderer(plane_under_point_lights(2)[0], device="cpu", options=RenderOptions(portable_kernels=False)) as r:
        assert r.kernel_build == "native"
        r.add_samples(samples)
        return r.film.rgba()


def test_a_cold_start_renders_with_the_shipped_kernels_then_the_native_ones_the_same_bits(tmp_path):
    shipped = str(tmp_path / "shipped")
    with Renderer(plane_under_point_lights(2)[0], device="cpu") as r:  # its feature set
        features = r.features
    folders = [os.path.basename(ship_module(m, shipped))
               for m in [k.module for k in SETUP_KERNELS] + [device_kernel(features, "cpu", portable=True).module]]
    script = COLD_START.format(root=ROOT, cache=str(tmp_path / "cache"),
                               shipped=shipped, samples=SAMPLES, image=str(tmp_path / "image.npy"))
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    # Every shipped module went into the empty cache; the first passes ran the portable integrator, before the
    # native one was compiled (its compile takes seconds, the render's set-up milliseconds).
    assert out["seeded"] == sorted(folders)
    assert out["first_build"] == "portable" and not out["native_compiled_at_start"]
    assert out["last_build"] == "native" and out["markers_left"] == []
    # The two builds compute the same floats (as on every bench scene: experiments/portable_speed.py), so an
    # image whose samples came from both equals the native build's to the bit: a render stays deterministic.
    assert np.array_equal(np.load(tmp_path / "image.npy"), native_image(2 * SAMPLES))


DAMAGED = """
import json, sys
sys.path.insert(0, {root!r})
from addon.kernels.runtime import init_warp
from addon.kernels import Renderer
from support.analytic_scenes import plane_under_point_lights
init_warp(kernel_cache_dir={cache!r}, portable_root={shipped!r})
with Renderer(plane_under_point_lights(2)[0], device="cpu") as r:
    r.add_samples(2)
    print(json.dumps({{"build": r.kernel_build, "mean": float(r.film.rgba()[..., :3].mean())}}))
"""


def test_a_shipped_integrator_that_cannot_load_falls_back_to_compiling_the_native_one(tmp_path):
    shipped = str(tmp_path / "shipped")
    with Renderer(plane_under_point_lights(2)[0], device="cpu") as r:
        features = r.features
    for module in [k.module for k in SETUP_KERNELS]:
        ship_module(module, shipped)
    folder = ship_module(device_kernel(features, "cpu", portable=True).module, shipped)
    for name in os.listdir(folder):
        if name.endswith(".o"):  # a damaged object: what a truncated download would leave
            with open(os.path.join(folder, name), "wb") as f:
                f.write(b"not an object file")
    script = DAMAGED.format(root=ROOT, cache=str(tmp_path / "cache"), shipped=shipped)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["build"] == "native" and out["mean"] > 0


def test_one_process_at_a_time_compiles_a_kernel(tmp_path):
    # compile_process.claim: the first to make the marker compiles; a second process waits for it; a marker
    # older than STALE_SECONDS (its process died) is taken over.
    marker = str(tmp_path / "wp_kernel.compiling")
    assert claim(marker) and os.path.exists(marker)
    assert not claim(marker)
    old = time.time() - STALE_SECONDS - 1
    os.utime(marker, (old, old))
    assert claim(marker)
    os.remove(marker)
    assert marker_age(marker) == float("inf")


def test_without_portable_kernels_the_render_waits_for_the_native_build():
    with Renderer(plane_under_point_lights(2)[0], device="cpu", options=RenderOptions(portable_kernels=False)) as r:
        assert r.kernel_build == "native" and r.native_compile is None


def test_the_inlining_threshold_changes_speed_not_bits():
    """The CPU integrator's LLVM inlining threshold (RenderOptions.cpu_inline_threshold, 20000) against LLVM's
    own (0): a build of its own (the kernel's name and module differ), and the same image bit for bit, since
    inlining reorders no floating-point operation."""
    scene = plane_under_point_lights(2)[0]
    images, modules = [], []
    for threshold in (RenderOptions().cpu_inline_threshold, 0):
        options = RenderOptions(portable_kernels=False, cpu_inline_threshold=threshold)
        with Renderer(scene, device="cpu", options=options) as r:
            r.add_samples(SAMPLES)
            images.append(r.film.rgba())
            modules.append(r.kernel.module)
    assert modules[0] is not modules[1]
    assert modules[0].options["cpu_compiler_flags"] == "-march=native -mllvm -inline-threshold=20000"
    assert modules[1].options["cpu_compiler_flags"] == "-march=native"
    assert np.array_equal(images[0], images[1])
