"""F12 in the bpy module: the Cornell box against Cycles, the furnace through the exporter, stopping early,
and messages for odd scenes."""

from __future__ import annotations

import pytest

pytest.importorskip("bpy")  # and OpenEXR, which comes with it in the environments that have bpy

import os

import numpy as np

from addon.engine.properties import effective_bounces
from support.blender import open_blend, render_to_exr
from support.exr import read_exr
from support.stats import assert_agrees
from tests.conftest import CORNELL_BLEND, CORNELL_REF

pytestmark = pytest.mark.usefixtures("bpy_addon")


def cycles_reference() -> np.ndarray:
    ch = read_exr(CORNELL_REF)
    return np.stack([ch[c] for c in "RGB"], axis=-1)


VIDEO_BLEND = os.path.join(os.path.dirname(CORNELL_BLEND), "hard", "video_output.blend")
"""The Cornell box as Blender 3.4 saved it for video output (FFmpeg): renders and saves stills the same."""


@pytest.mark.parametrize("blend", [CORNELL_BLEND, VIDEO_BLEND], ids=["cornell_box", "saved_for_video"])
def test_cornell_box_matches_cycles(bpy_addon, tmp_path, blend):
    bpy = bpy_addon
    ref = cycles_reference()
    # The reference is 64 px wide: render the 256 px scene at 25%.
    scene = open_blend(bpy, blend, percentage=25, samples=128, seed=7)
    assert effective_bounces(scene.warptrace) == 7, "the reference was rendered with Cycles' Max Bounces 7"
    if blend == VIDEO_BLEND:
        assert scene.render.image_settings.file_format == "FFMPEG"
    image = render_to_exr(bpy, str(tmp_path / "cornell.exr"))
    assert image.shape[:2] == ref.shape[:2]
    assert np.all(np.isfinite(image)), "NaN or Inf in the image"
    assert np.all(image[..., 3] == 1.0), "alpha must be 1"
    assert_agrees(image[..., :3], ref, grid=4, what="Cornell box vs Cycles")


def test_furnace_through_blender(bpy_addon, tmp_path):
    """The exporter's path: a closed UV sphere with a Principled material (albedo 0.5, emission 1)."""
    bpy = bpy_addon
    from blend_scenes import builders

    scene = builders.empty_scene(16, 16)
    mat = builders.material("Furnace", "principled", (0.5, 0.5, 0.5), strength=1.0, emission=(1.0, 1.0, 1.0))
    builders.uv_sphere_object("Sphere", 2.0, mat, inward=True)
    builders.camera((0.0, 0.0, 0.0), (90.0, 0.0, 0.0))
    scene.warptrace.samples = 64
    scene.warptrace.max_bounces = scene.warptrace.diffuse_bounces = 63
    image = render_to_exr(bpy, str(tmp_path / "furnace.exr"))
    # Le / (1 - ρ) = 2 (64 reflections: 1 - 2^-65 of it); the 1% of the foundation issue is far above the noise
    # of 16² x 64 samples.
    assert abs(image[..., :3].mean() / 2.0 - 1.0) < 0.01, image[..., :3].mean()
    scene.warptrace.max_bounces = 1  # Cycles' 1: direct light and one bounce, Le (1 + ρ + ρ²) = 1.75
    image = render_to_exr(bpy, str(tmp_path / "furnace2.exr"))
    assert abs(image[..., :3].mean() / 1.75 - 1.0) < 0.01, image[..., :3].mean()


def test_time_limit_keeps_a_partial_image(bpy_addon, tmp_path):
    bpy = bpy_addon
    scene = open_blend(bpy, CORNELL_BLEND, percentage=25, samples=1 << 20)
    scene.warptrace.time_limit = 1.0
    image = render_to_exr(bpy, str(tmp_path / "partial.exr"))
    assert np.all(np.isfinite(image)) and image[..., :3].mean() > 0.05


def test_odd_scene_reports_and_renders(bpy_addon, tmp_path, capfd):
    """An unsupported shader and a textured socket: warnings, never a crash."""
    bpy = bpy_addon
    from blend_scenes import builders

    scene = builders.empty_scene(8, 8)
    builders.camera((0.0, -3.0, 0.0), (90.0, 0.0, 0.0))
    mat = builders.material("Glassy", "diffuse", (0.5, 0.5, 0.5))
    tree = mat.node_tree
    glass = tree.nodes.new("ShaderNodeBsdfGlass")
    tree.links.new(glass.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    builders.uv_sphere_object("Ball", 1.0, mat)
    tex_mat = builders.material("Textured", "diffuse", (0.2, 0.3, 0.4))
    noise = tex_mat.node_tree.nodes.new("ShaderNodeTexNoise")
    tex_mat.node_tree.links.new(noise.outputs["Color"], tex_mat.node_tree.nodes["Diffuse BSDF"].inputs["Color"])
    builders.mesh_object("Floor", [(-5, -5, -1), (5, -5, -1), (5, 5, -1), (-5, 5, -1)], [(0, 1, 2, 3)], tex_mat)
    light = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    scene.collection.objects.link(light)
    builders.set_world_colour(scene.world, (1.0, 1.0, 1.0), 1.0)
    image = render_to_exr(bpy, str(tmp_path / "odd.exr"))
    out = capfd.readouterr()
    text = out.out + out.err
    assert np.all(np.isfinite(image))
    assert "Glassy" in text and "Glass BSDF" in text and "diffuse" in text, text
    assert "Textured" in text and "Noise Texture" in text, text


def test_empty_scene_renders_the_world(bpy_addon, tmp_path):
    bpy = bpy_addon
    from blend_scenes import builders

    scene = builders.empty_scene(4, 4)
    builders.camera((0.0, 0.0, 0.0), (90.0, 0.0, 0.0))
    builders.set_world_colour(scene.world, (0.2, 0.4, 0.6), 2.0)
    image = render_to_exr(bpy, str(tmp_path / "empty.exr"))
    assert np.allclose(image[..., :3], [0.4, 0.8, 1.2], rtol=1e-6)
    assert os.path.getsize(tmp_path / "empty.exr") > 0


@pytest.mark.parametrize("size", [(1, 1), pytest.param((7680, 4320), marks=pytest.mark.slow)])
def test_extreme_resolutions(bpy_addon, tmp_path, size):
    """1 x 1 and 8K through Blender: the render result has the size and exactly the world's colour."""
    bpy = bpy_addon
    from blend_scenes import builders

    # Blender's resolution is at least 4 pixels; 1 x 1 is 4 x 4 at 25 %.
    scene = builders.empty_scene(max(size[0], 4), max(size[1], 4))
    if size == (1, 1):
        scene.render.resolution_percentage = 25
    builders.camera((0.0, 0.0, 0.0), (90.0, 0.0, 0.0))
    builders.set_world_colour(scene.world, (0.25, 0.5, 1.0), 1.0)
    scene.warptrace.samples = 1
    scene.render.image_settings.color_depth = "16"
    image = render_to_exr(bpy, str(tmp_path / "size.exr"))
    assert image.shape == (size[1], size[0], 4)
    assert np.all(image == np.array([0.25, 0.5, 1.0, 1.0]))


def test_cuda_asked_for_without_a_gpu_renders_on_the_cpu(bpy_addon, tmp_path, capfd):
    bpy = bpy_addon
    from addon.kernels.render.devices import cuda_devices
    from blend_scenes import builders

    if cuda_devices():
        pytest.skip("this machine has a GPU")
    scene = builders.empty_scene(4, 4)
    builders.camera((0.0, 0.0, 0.0), (90.0, 0.0, 0.0))
    builders.set_world_colour(scene.world, (0.5, 0.5, 0.5), 1.0)
    scene.warptrace.device = "CUDA"
    scene.warptrace.samples = 2
    image = render_to_exr(bpy, str(tmp_path / "nogpu.exr"))
    text = "".join(capfd.readouterr())
    assert "no CUDA device is available: rendering on the CPU" in text, text
    assert np.allclose(image[..., :3], 0.5)


def test_sampling_settings_reach_the_renderer(bpy_addon, tmp_path):
    """Render Properties › Sampling as a user sets it: with a loose noise threshold every pixel stops early and
    the render says so; the pattern changes the samples, and each pattern is deterministic for its seed."""
    bpy = bpy_addon
    from addon.engine.final_render import last_render

    scene = open_blend(bpy, CORNELL_BLEND, percentage=25, samples=256, seed=1)
    settings = scene.warptrace
    settings.use_adaptive_sampling = True
    # At 32 samples a Cornell box pixel's relative standard error is about 0.1 (experiments/levers.py's
    # relMSE x spp of 0.36 per sample): a threshold of 0.3 stops them all at the minimum, far from 256.
    settings.noise_threshold = 0.3
    render_to_exr(bpy, str(tmp_path / "adaptive.exr"))
    assert last_render["stopped_by"] == "noise_threshold", last_render
    assert last_render["mean_pixel_samples"] < 64, last_render

    settings.use_adaptive_sampling = False
    settings.samples = 8
    images = {}
    for pattern in ("SOBOL_BURLEY", "RANDOM", "SOBOL_BURLEY"):
        settings.sampling_pattern = pattern
        images.setdefault(pattern, []).append(render_to_exr(bpy, str(tmp_path / f"{pattern}.exr")))
        assert last_render["mean_pixel_samples"] == 8
    assert np.array_equal(images["SOBOL_BURLEY"][0], images["SOBOL_BURLEY"][1])
    assert not np.array_equal(images["SOBOL_BURLEY"][0], images["RANDOM"][0])


def test_stats_line_says_remaining_time_memory_and_warnings(bpy_addon):
    """The render window's header while sampling: Cycles' Remaining estimate (elapsed x the part left over the
    part done), the count of warnings waiting in the Info editor, and the memory the render holds (what
    update_memory_stats receives: the scene's arrays, BVHs and the film)."""
    from addon.engine.final_render import clock, stats_line
    from addon.kernels import Renderer
    from addon.kernels.render.progressive import Progress
    from support.analytic_scenes import furnace

    line = stats_line(Progress(samples_done=32, samples_total=128, elapsed=21.4, time_limit=0.0), 128, "CPU", 2)
    assert line == "Warp Trace | Remaining:01:04.20 | Sample 32/128 | CPU | 2 warnings (see the Info editor)", line
    assert "Remaining" not in stats_line(Progress(128, 128, 30.0, 0.0), 128, "CPU")
    assert clock(3725.5) == "1:02:05.50"
    with Renderer(furnace(0.5, 1.0, size=64)) as r:
        film = 64 * 64 * (32 + 24 + 4 + 8)  # sums (vec4d), squares (vec3d), counts, rays
        held = r.device_bytes()
    assert film < held < film + 2**20, held


SCRIPT_PRELUDE = r"""
import os, sys, threading, time, signal
# Ctrl+C as a terminal delivers it: a job that a shell starts in the background inherits SIGINT ignored, and
# Python then keeps it so, which would hide what the stop tests below look for.
signal.signal(signal.SIGINT, signal.default_int_handler)
sys.path.insert(0, ROOT)
import bpy
import addon
addon.register()
bpy.ops.wm.open_mainfile(filepath=CORNELL)
scene = bpy.context.scene
scene.render.engine = "WARPTRACE"
scene.render.resolution_percentage = 25
"""
"""A script's start: the add-on, the Cornell box at 25 %, rendered by warptrace (ROOT and CORNELL replaced)."""

INTERRUPTED = SCRIPT_PRELUDE + r"""
scene.warptrace.samples = 1 << 20
scene.warptrace.use_adaptive_sampling = False
scene.render.filepath = OUT
scene.render.image_settings.file_format = "PNG"
if DELAY == -1:
    scene.warptrace.samples = 2
elif DELAY == "import":  # Ctrl+C while the engine imports its renderer (a first render on a clean install)
    class InterruptTheImport:
        def find_spec(self, name, path=None, target=None):
            if name == "addon.engine.final_render":
                os.kill(os.getpid(), signal.SIGINT)
    sys.meta_path.insert(0, InterruptTheImport())
else:  # Ctrl+C from the terminal, DELAY seconds after Blender hands the render to the engine
    bpy.app.handlers.render_pre.append(
        lambda *args: threading.Timer(DELAY, lambda: os.kill(os.getpid(), signal.SIGINT)).start())
bpy.ops.render.render(write_still=True)
print("RENDER RETURNED")
"""


def test_ctrl_c_in_the_bpy_module_cancels_and_keeps_the_image(bpy_addon, tmp_path):
    """SIGINT while bpy.ops.render.render samples (a script run in a terminal, Ctrl+C) ends the render as Esc
    does: the call returns, the partial image is written and the report says cancelled, with no
    KeyboardInterrupt traceback; so does one while the engine imports its renderer (without
    interrupt.interrupt_stops, in place before that import, it fails: the interrupt breaks off the pass or the
    import instead)."""
    import subprocess
    import sys

    from tests.conftest import CORNELL_BLEND, ROOT

    def run(delay, out):
        script = (INTERRUPTED.replace("ROOT", repr(ROOT)).replace("CORNELL", repr(CORNELL_BLEND))
                  .replace("OUT", repr(str(out))).replace("DELAY", repr(delay)))
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
        log = proc.stdout + proc.stderr
        assert proc.returncode == 0 and "RENDER RETURNED" in proc.stdout, log
        assert "KeyboardInterrupt" not in log and "Traceback" not in log, log
        return log

    run(-1, tmp_path / "warm.png")  # compiles the kernels if they are not cached yet
    log = run(2.0, tmp_path / "partial.png")
    assert "(cancelled)" in log and (tmp_path / "partial.png").exists(), log
    # Before the renderer is imported (without the handler in place first, a KeyboardInterrupt traceback).
    log = run("import", tmp_path / "early.png")
    assert "cancelled before the first sample" in log, log


CANCEL_WHILE_COMPILING = SCRIPT_PRELUDE + r"""
from addon.engine import final_render  # imported ahead, so that the stop lands in the compile (a clean clone's
# first imports take over a second; a stop in them: test_ctrl_c_in_the_bpy_module_cancels_and_keeps_the_image)
scene.warptrace.samples = 2
signalled = []
def interrupt():
    signalled.append(time.perf_counter())
    os.kill(os.getpid(), signal.SIGINT)
handler = lambda *args: threading.Timer(1.0, interrupt).start()
bpy.app.handlers.render_pre.append(handler)
bpy.ops.render.render()
print(f"CANCEL TOOK {time.perf_counter() - signalled[0]:.3f}")
bpy.app.handlers.render_pre.remove(handler)
bpy.ops.render.render()  # the kernels the first render left compiling
print("SECOND RENDER RETURNED")
"""


def test_esc_while_the_kernels_compile_acts_at_once(bpy_addon, tmp_path):
    """A stop 1 s into a first render with an empty kernel cache (Warp compiles for about 9 s on this VM) ends
    the render within half a second, and the next render in the same session renders."""
    import re
    import subprocess
    import sys

    from tests.conftest import CORNELL_BLEND, ROOT

    script = CANCEL_WHILE_COMPILING.replace("ROOT", repr(ROOT)).replace("CORNELL", repr(CORNELL_BLEND))
    # No portable kernels shipped (kernels/portable.py): the render compiles, as on a first start without them.
    env = dict(os.environ, WARP_CACHE_PATH=str(tmp_path / "cold_kernel_cache"), WARPTRACE_PORTABLE_KERNELS="")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "SECOND RENDER RETURNED" in proc.stdout, log
    assert "cancelled before the first sample" in log, log
    took = float(re.search(r"CANCEL TOOK ([0-9.]+)", proc.stdout).group(1))
    assert took <= 0.5, log
    assert re.search(r"Warp Trace: 2 samples", log), log


COMPILED_AHEAD = SCRIPT_PRELUDE + r"""
from addon.engine import final_render, warmup
scene.warptrace.samples = 2
if AHEAD:
    warmup.compile_ahead(bpy.context.evaluated_depsgraph_get()).join()
start = time.perf_counter()
bpy.ops.render.render()
print(f"RENDER TOOK {time.perf_counter() - start:.3f}")
"""


def test_kernels_compiled_ahead_make_the_first_render_quick(bpy_addon, tmp_path):
    """warmup.compile_ahead (what loading a file in Blender's window starts) leaves the kernels compiled: with an
    empty kernel cache, a first render takes the compile's seconds without it, and well under one second after
    it (export, BVH and 2 samples of a 64 px Cornell box)."""
    import re
    import subprocess
    import sys

    from tests.conftest import CORNELL_BLEND, ROOT

    took = {}
    for ahead in (False, True):
        script = (COMPILED_AHEAD.replace("ROOT", repr(ROOT)).replace("CORNELL", repr(CORNELL_BLEND))
                  .replace("AHEAD", repr(ahead)))
        env = dict(os.environ, WARP_CACHE_PATH=str(tmp_path / f"cache_{ahead}"), WARPTRACE_PORTABLE_KERNELS="")
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
        log = proc.stdout + proc.stderr
        assert proc.returncode == 0 and "Traceback" not in log, log
        took[ahead] = float(re.search(r"RENDER TOOK ([0-9.]+)", proc.stdout).group(1))
    # Cold, the render compiles (about 7 s on the 2-core VM); compiled ahead, it does not (about 0.1 s).
    print("first render, cold and compiled ahead:", took)
    assert took[True] < 1.0 and took[False] > 3 * took[True], took


EDITED_RERENDER = SCRIPT_PRELUDE + r"""
import glob
scene.warptrace.samples = 2
cache = os.environ["WARP_CACHE_PATH"]
bpy.ops.render.render()
before = set(glob.glob(os.path.join(cache, "*", "wp_*")))
# The edits of a look-development session, none of which changes what the kernels model: a colour, the
# light's strength and place, a block and the camera moved, more samples.
bpy.data.materials["Blocks"].node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.2, 0.5, 0.9, 1)
bpy.data.materials["Light"].node_tree.nodes["Emission"].inputs["Strength"].default_value *= 2.0
scene.objects["Light"].location.z -= 0.01
scene.objects["TallBlock"].location.x += 0.05
scene.camera.location.y += 0.1
scene.warptrace.samples = 3
start = time.perf_counter()
bpy.ops.render.render()
print(f"SECOND RENDER TOOK {time.perf_counter() - start:.3f}")
after = set(glob.glob(os.path.join(cache, "*", "wp_*")))
print(f"MODULES BEFORE {len(before)} COMPILED AFTER THE EDIT {len(after - before)}")
"""


def test_a_render_after_an_edit_that_keeps_the_features_compiles_nothing(bpy_addon, tmp_path):
    """The issue-22 rule for a second render: edits that keep the scene's feature set (a material colour, a light's
    strength and place, objects and the camera moved, the sample count) compile no kernel. In a process of its
    own with an empty kernel cache and no shipped kernels, so that every module a render needs is compiled by the
    first render and any compile of the second shows as a new module folder."""
    import re
    import subprocess
    import sys

    from tests.conftest import CORNELL_BLEND, ROOT

    script = EDITED_RERENDER.replace("ROOT", repr(ROOT)).replace("CORNELL", repr(CORNELL_BLEND))
    env = dict(os.environ, WARP_CACHE_PATH=str(tmp_path / "cache"), WARPTRACE_PORTABLE_KERNELS="")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "Traceback" not in log, log
    found = re.search(r"MODULES BEFORE (\d+) COMPILED AFTER THE EDIT (\d+)", proc.stdout)
    assert found, log
    print("\nMEASURED " + found.group(0) + "; " + re.search(r"SECOND RENDER TOOK [0-9.]+", proc.stdout).group(0))
    assert int(found.group(1)) > 0, "the first render compiled nothing into the cache: the count would prove nothing"
    assert int(found.group(2)) == 0, log


CANCEL_WHILE_SAMPLING_LARGE = SCRIPT_PRELUDE + r"""
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 2560, 1440, 100
scene.warptrace.samples = 64
scene.warptrace.use_adaptive_sampling = False
signalled = []
def interrupt():
    signalled.append(time.perf_counter())
    os.kill(os.getpid(), signal.SIGINT)
from addon.engine import final_render
sampling = final_render.render_progressive
def interrupt_while_sampling(*args, **kwargs):  # the signal DELAY s into sampling, whatever the set-up took
    threading.Timer(DELAY, interrupt).start()
    return sampling(*args, **kwargs)
if DELAY == -1:  # a small render that compiles the kernels, if the cache is cold
    scene.render.resolution_percentage, scene.warptrace.samples = 5, 1
else:
    final_render.render_progressive = interrupt_while_sampling
bpy.ops.render.render()
if signalled:
    print(f"CANCEL TOOK {time.perf_counter() - signalled[0]:.3f}")
"""


def test_esc_while_a_large_frame_samples_acts_at_once(bpy_addon, tmp_path):
    """A stop while the CPU samples a 2560 x 1440 frame, whose every sample takes seconds on 2 cores, ends the
    render within half a second: a pass is cut into slices (options.cpu_slice_pixels) and the slices not yet
    started are left out."""
    import re
    import subprocess
    import sys

    from tests.conftest import CORNELL_BLEND, ROOT

    # The first compiles the kernels (if the cache is cold); then a stop while sampling, timed. Of the time, the
    # slices left to finish are a few hundredths of a second; the rest is writing the 2560 x 1440 image back
    # and Blender's own end of the render (0.24-0.44 s on this VM), which a busy machine stretches: a second
    # stop is timed where the first took longer than half a second, and the faster one counts.
    took = []
    for delay in (-1, 1.5, 1.5):
        script = (CANCEL_WHILE_SAMPLING_LARGE.replace("ROOT", repr(ROOT)).replace("CORNELL", repr(CORNELL_BLEND))
                  .replace("DELAY", repr(delay)))
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
        log = proc.stdout + proc.stderr
        assert proc.returncode == 0 and "Traceback" not in log, log
        if delay != -1:
            assert "(cancelled)" in log, log  # stopped while sampling, with samples kept
            took.append(float(re.search(r"CANCEL TOOK ([0-9.]+)", proc.stdout).group(1)))
            if took[-1] <= 0.5:
                break
    assert min(took) <= 0.5, (took, log)
