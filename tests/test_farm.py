"""A render farm's jobs: frames and sample subsets of one frame rendered apart and merged
(tools/merge_chunks.py), through the Open Job Description template (tools/farm/) run locally with
``openjd run`` and Debian's blender 3.4, and through the bpy module for the merge's failure handling."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("OpenEXR")

from support.exr import read_exr  # noqa: E402
from tests.conftest import CORNELL_BLEND, ROOT, missing_cli_piece  # noqa: E402

TEMPLATE = os.path.join(ROOT, "tools", "farm", "warptrace_render.template.yaml")
MERGE = os.path.join(ROOT, "tools", "merge_chunks.py")

FLOAT_ROUNDING = 1e-6
"""Relative bound between a merged frame and one machine's: each chunk's mean is rounded to float32 once,
the merge's weighted mean (float64) once more: two roundings of 6e-8 relative, with room."""


def rgba(path) -> np.ndarray:
    ch = read_exr(path)
    return np.stack([ch[c] for c in "RGBA"], axis=-1)


def differences(merged: np.ndarray, single: np.ndarray) -> tuple[float, float, float]:
    """Max absolute and relative difference, and relMSE (mean of (a - b)^2 / (b^2 + 1e-2), as the benchmark's)."""
    d = merged - single
    rel = np.abs(d) / np.maximum(np.abs(single), 1e-3)
    return float(np.abs(d).max()), float(rel.max()), float(np.mean(d * d / (single * single + 1e-2)))


def openjd(blender, tmp_path, frames: str, samples: int, chunks: int, blend: str) -> subprocess.CompletedProcess:
    """The template's Merge step and the Render steps it depends on, locally (``openjd run``)."""
    try:
        import openjd  # noqa: F401
    except ImportError:
        missing_cli_piece("no openjd-cli in this Python (pip install openjd-cli)")
    env = {k: v for k, v in blender.env.items() if k != "PYTHONPATH"}  # the template sets Blender's own
    cmd = [sys.executable, "-m", "openjd", "run", TEMPLATE, "--step", "Merge", "--run-dependencies",
           "-p", f"BlendFile={blend}", "-p", f"OutputDir={tmp_path / 'out'}", "-p", f"Frames={frames}",
           "-p", f"Samples={samples}", "-p", f"SampleChunks={chunks}", "-p", f"WarptraceRoot={ROOT}",
           "-p", f"BlenderExecutable={blender.path}", "-p", f"BlenderPythonPath={blender.pythonpath}",
           "-p", f"PythonExecutable={sys.executable}"]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)


def small_cornell(blender, tmp_path) -> str:
    """The Cornell box at 25 % (64 px), saved by the same Blender that renders it."""
    path = str(tmp_path / "cornell64.blend")
    expr = f"import bpy; bpy.context.scene.render.resolution_percentage = 25; " \
           f"bpy.ops.wm.save_as_mainfile(filepath={path!r})"
    subprocess.run([blender.path, "-b", CORNELL_BLEND, "--python-expr", expr], env=blender.env, check=True,
                   capture_output=True, timeout=300)
    return path


def single_machine(blender, tmp_path, blend: str, samples: int) -> np.ndarray:
    """Frame 1 rendered whole on one machine, adaptive sampling off as in the template's subsets."""
    expr = ("import bpy; s = bpy.context.scene.warptrace; "
            f"s.samples = {samples}; s.use_adaptive_sampling = False")
    out = tmp_path / "single_####"
    proc = subprocess.run([blender.path, "-b", blend, "--addons", "warptrace", "--python-expr", expr,
                           "-E", "WARPTRACE", "-o", str(out), "-F", "OPEN_EXR", "-x", "1", "-f", "1"],
                          env=blender.env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return rgba(tmp_path / "single_0001.exr")


def test_openjd_job_splits_a_frame_into_sample_chunks_and_merges_them(tmp_path, blender_binary):
    blend = small_cornell(blender_binary, tmp_path)
    proc = openjd(blender_binary, tmp_path, frames="1", samples=48, chunks=3, blend=blend)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["frame_0001.exr"] + [f"frame_0001_chunk_{k}.exr"
                                                                          for k in (1, 2, 3)]
    assert "3 chunks, 48 of 48 samples" in log, log
    merged = rgba(out / "frame_0001.exr")
    single = single_machine(blender_binary, tmp_path, blend, 48)
    chunk = rgba(out / "frame_0001_chunk_2.exr")
    assert np.abs(chunk - single)[..., :3].max() > 1e-3, "a chunk alone is not the whole frame"
    abs_diff, rel_diff, rel_mse = differences(merged, single)
    print(f"\nMEASURED farm merge (3 chunks of 16 samples, Cornell box 64 px, blender 3.4) vs one machine: max abs "
          f"{abs_diff:.2e}, max relative {rel_diff:.2e}, relMSE {rel_mse:.2e}")
    assert rel_diff < FLOAT_ROUNDING


def test_openjd_job_renders_a_frame_range(tmp_path, blender_binary):
    blend = small_cornell(blender_binary, tmp_path)
    proc = openjd(blender_binary, tmp_path, frames="1-2", samples=8, chunks=1, blend=blend)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for frame in (1, 2):
        image = rgba(tmp_path / "out" / f"frame_{frame:04d}.exr")
        assert np.all(np.isfinite(image)) and image[..., :3].mean() > 0.05


# -- the merge's failure handling, chunks rendered through the bpy module -----------------------------------------


def render_chunk(bpy, path, first: int, length: int, samples: int = 24, seed: int = 5, time_limit: float = 0.0):
    from support.blender import open_blend, render_to_exr

    scene = open_blend(bpy, CORNELL_BLEND, percentage=10, samples=samples, seed=seed)
    settings = scene.warptrace
    settings.use_adaptive_sampling = False
    settings.use_sample_subset = True
    settings.sample_offset, settings.sample_subset_length = first, length
    settings.time_limit = time_limit
    return render_to_exr(bpy, str(path))


def merge(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, MERGE, *map(str, args)], capture_output=True, text=True, timeout=120)


def test_merge_says_which_samples_are_missing_and_refuses_chunks_of_other_renders(bpy_addon, tmp_path):
    bpy = bpy_addon
    render_chunk(bpy, tmp_path / "a.exr", 0, 8)
    render_chunk(bpy, tmp_path / "c.exr", 16, 8)
    partial = merge(tmp_path / "partial.exr", tmp_path / "a.exr", tmp_path / "c.exr")
    assert partial.returncode == 3 and "samples 8-15 are missing" in partial.stderr, partial.stderr
    assert np.all(np.isfinite(rgba(tmp_path / "partial.exr"))), "what is there is merged all the same"

    render_chunk(bpy, tmp_path / "b.exr", 8, 8)
    done = merge(tmp_path / "merged.exr", tmp_path / "[abc].exr")
    assert done.returncode == 0, done.stderr
    whole = render_chunk(bpy, tmp_path / "whole.exr", 0, 24)
    assert differences(rgba(tmp_path / "merged.exr"), whole)[1] < FLOAT_ROUNDING

    render_chunk(bpy, tmp_path / "other_seed.exr", 8, 8, seed=6)
    refused = merge(tmp_path / "x.exr", tmp_path / "a.exr", tmp_path / "other_seed.exr")
    assert refused.returncode == 2 and "warptrace.seed" in refused.stderr, refused.stderr
    refused = merge(tmp_path / "x.exr", tmp_path / "a.exr", tmp_path / "whole.exr")
    assert refused.returncode == 2 and "overlap" in refused.stderr, refused.stderr


def test_a_chunk_that_stopped_early_leaves_its_remaining_samples_missing(bpy_addon, tmp_path):
    """A chunk cut short (here by a time limit that ends it before its first sample; a cancel alike) holds
    fewer samples than asked, here none: the merge counts those it holds, names the rest, and the other
    chunk's image is kept whole."""
    bpy = bpy_addon
    render_chunk(bpy, tmp_path / "a.exr", 0, 20, samples=40)
    render_chunk(bpy, tmp_path / "b.exr", 20, 20, samples=40, time_limit=1e-6)
    proc = merge(tmp_path / "m.exr", tmp_path / "a.exr", tmp_path / "b.exr")
    assert proc.returncode == 3 and "samples 20-39 are missing" in proc.stderr, proc.stdout + proc.stderr
    assert "2 chunks, 20 of 40 samples" in proc.stdout, proc.stdout
    assert np.array_equal(rgba(tmp_path / "m.exr"), rgba(tmp_path / "a.exr"))
