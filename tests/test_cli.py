"""The command line with a real Blender binary (Debian's 3.4.1):
``blender -b scene.blend --addons warptrace -E WARPTRACE -o OUT -f 1``.

The binary and its environment come from conftest's ``blender_binary``: skipped, with the reason, where there
is no ``blender``; CI installs it and sets WARPTRACE_REQUIRE_CLI=1, so there a missing piece fails instead.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess

import numpy as np
import pytest

pytest.importorskip("OpenEXR")

from support.exr import read_exr  # noqa: E402
from support.stats import assert_agrees
from tests.conftest import CORNELL_BLEND, CORNELL_REF

SETUP = ("import bpy; s = bpy.context.scene; s.render.resolution_percentage = 25; s.warptrace.samples = 128; "
         "s.warptrace.seed = 11; s.render.image_settings.file_format = 'OPEN_EXR'; "
         "s.render.image_settings.color_depth = '32'")


def blender_command(blender, tmp_path, setup: str, blend: str = CORNELL_BLEND) -> list[str]:
    """The README's command line for ``blend`` (the Cornell box), with ``setup`` run first."""
    return [blender.path, "-b", blend, "--addons", "warptrace", "--python-expr", setup,
            "-E", "WARPTRACE", "-o", str(tmp_path / "out_"), "-f", "1"]


def read_rgba(path) -> np.ndarray:
    ch = read_exr(path)
    return np.stack([ch[c] for c in "RGBA"], axis=-1)


def cycles_reference() -> np.ndarray:
    ch = read_exr(CORNELL_REF)
    return np.stack([ch[c] for c in "RGB"], axis=-1)


def test_blender_command_line_renders_the_cornell_box(tmp_path, blender_binary):
    cmd = blender_command(blender_binary, tmp_path, SETUP)
    proc = subprocess.run(cmd, env=blender_binary.env, capture_output=True, text=True, timeout=900)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    assert "engine not found" not in log.lower(), log
    assert "Traceback" not in log, log
    written = tmp_path / "out_0001.exr"
    assert written.exists(), log
    assert "Warp Trace: 128 samples" in log, log
    image = read_rgba(written)
    assert np.all(np.isfinite(image)) and np.all(image[..., 3] == 1.0)
    assert_agrees(image[..., :3], cycles_reference(), grid=4, what="Blender 3.4 command line vs Cycles")


def test_blender_command_line_renders_a_file_saved_for_video(tmp_path, blender_binary):
    """``-f 1`` of a file whose output is a video (FFmpeg, Matroska): Blender encodes the frame warptrace
    rendered."""
    video = os.path.join(os.path.dirname(CORNELL_BLEND), "hard", "video_output.blend")
    setup = "import bpy; s = bpy.context.scene; s.render.resolution_percentage = 25; s.warptrace.samples = 8"
    cmd = blender_command(blender_binary, tmp_path, setup, video)
    proc = subprocess.run(cmd, env=blender_binary.env, capture_output=True, text=True, timeout=900)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "Traceback" not in log, log
    assert "Warp Trace: 8 samples" in log, log
    movies = list(tmp_path.glob("out_*.mkv"))
    assert len(movies) == 1 and movies[0].stat().st_size > 1000, (list(tmp_path.iterdir()), log)


# F12's operator in a real Blender: on a break it writes no file, so the script saves what the Render Result
# then holds, i.e. the partial image the engine handed back.
CANCEL_SETUP = SETUP.replace("s.warptrace.samples = 128", "s.warptrace.samples = 1 << 20") + (
    "; s.render.engine = 'WARPTRACE'; bpy.ops.render.render(); "
    "bpy.data.images['Render Result'].save_render(filepath=PARTIAL)")


def test_break_during_a_command_line_render_keeps_the_partial_image(tmp_path, blender_binary):
    """Blender's break flag (what Esc sets in the UI; SIGINT sets it in background mode) stops the render
    part-way: the engine stops at its next pass and returns the partial image, with no error."""
    partial = tmp_path / "partial.exr"
    cmd = blender_command(blender_binary, tmp_path, f"PARTIAL = {str(partial)!r}; " + CANCEL_SETUP)
    cmd = cmd[:cmd.index("-E")]  # the script renders; no -f
    proc = subprocess.Popen(cmd, env=blender_binary.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            # Blender prints the engine's stats line; break once a few passes have reached the film.
            m = re.search(r"Sample (\d+)/", line)
            if m and int(m.group(1)) >= 8:
                proc.send_signal(signal.SIGINT)
                break
        lines += proc.communicate(timeout=120)[0].splitlines(keepends=True)
    finally:
        if proc.poll() is None:
            proc.kill()
    log = "".join(lines)
    assert "Traceback" not in log and "render failed" not in log, log
    assert "(cancelled)" in log, log
    assert partial.exists(), log
    image = read_rgba(partial)
    assert np.all(np.isfinite(image)) and np.all(image[..., 3] == 1.0)
    done = int(re.search(r"Warp Trace: (\d+) samples", log).group(1))
    assert 8 <= done < 1 << 20, log
    assert_agrees(image[..., :3], cycles_reference(), grid=4, what="partial image vs Cycles")


def test_denoise_in_a_blender_without_its_own_denoiser(tmp_path, blender_binary):
    """Debian's Blender 3.4 has no OpenImageDenoise of its own: Denoise takes pyoidn's (requirements-blender34.txt),
    and the 16-sample image's error against the reference falls, as with the bpy module's own OIDN."""
    from support.metrics import rel_mse

    setup = SETUP.replace("samples = 128", "samples = 16") + "; s.warptrace.use_adaptive_sampling = False"
    images = {}
    for denoise in (False, True):
        out = tmp_path / ("denoised" if denoise else "noisy")
        cmd = blender_command(blender_binary, out, setup + f"; s.warptrace.use_denoising = {denoise}")
        proc = subprocess.run(cmd, env=blender_binary.env, capture_output=True, text=True, timeout=900)
        log = proc.stdout + proc.stderr
        assert proc.returncode == 0 and "Traceback" not in log, log
        assert "OpenImageDenoise" not in log, log  # the warning of a missing denoiser
        images[denoise] = read_rgba(out / "out_0001.exr")[..., :3]
    ref = cycles_reference()
    before, after = rel_mse(images[False], ref), rel_mse(images[True], ref)
    # As test_blender_passes: OIDN with albedo and normal lowers this error by 8.5x (docs/accuracy.md).
    assert after < 0.5 * before, (before, after)
