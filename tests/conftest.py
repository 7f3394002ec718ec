"""Shared fixtures: the Warp devices to run on, and the add-on registered in the bpy module."""

from __future__ import annotations

import os
import shutil
import sys
from dataclasses import dataclass

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

CORNELL_BLEND = os.path.join(ROOT, "blend_scenes", "cornell_box.blend")
CORNELL_REF = os.path.join(ROOT, "blend_scenes", "refs", "cornell_box_cycles.exr")


def warp_devices() -> list[str]:
    """The CPU always; every CUDA device Warp sees where there is one (the GPU box of the device tool)."""
    from addon.kernels.render.devices import cuda_devices

    return ["cpu"] + cuda_devices()


def pytest_generate_tests(metafunc):
    if "device" in metafunc.fixturenames:
        metafunc.parametrize("device", warp_devices())


@pytest.fixture(scope="session")
def bpy_addon():
    """The bpy module with warptrace registered (once per session; tests that unregister re-register)."""
    bpy = pytest.importorskip("bpy")
    import addon

    if not hasattr(bpy.types.Scene, "warptrace"):
        addon.register()
    yield bpy


def missing_cli_piece(reason: str):
    """Skip a test of the real blender binary for a missing piece, with the reason; in CI
    (WARPTRACE_REQUIRE_CLI=1, where .ci/run installs every piece) fail instead."""
    if os.environ.get("WARPTRACE_REQUIRE_CLI") == "1":
        pytest.fail(reason)
    print(f"\nskipped: {reason}")
    pytest.skip(reason)


@dataclass
class BlenderBinary:
    path: str
    pythonpath: str
    """Where Blender's own Python finds numpy and warp-lang (.blender-py)."""
    env: dict
    """The environment to run it in: warptrace as a user add-on (BLENDER_USER_SCRIPTS), PYTHONPATH set."""


@pytest.fixture
def blender_binary(tmp_path) -> BlenderBinary:
    """A real Blender (Debian's 3.4.1) with warptrace installed as a user add-on in ``tmp_path``.

    Blender's own Python has no numpy or Warp; they come from a folder on PYTHONPATH (``make
    .blender-py/ready`` installs them there, or set WARPTRACE_BLENDER_PYTHONPATH)."""
    blender = os.environ.get("BLENDER") or shutil.which("blender")
    if not blender:
        missing_cli_piece("no 'blender' binary on PATH (apt-get install blender, or set BLENDER)")
    pythonpath = os.environ.get("WARPTRACE_BLENDER_PYTHONPATH", os.path.join(ROOT, ".blender-py"))
    if not os.path.isdir(os.path.join(pythonpath, "warp")):
        missing_cli_piece(f"no numpy and warp-lang for Blender's Python in {pythonpath} "
                          "(run 'make .blender-py/ready')")
    scripts = tmp_path / "scripts"
    (scripts / "addons").mkdir(parents=True)
    os.symlink(os.path.join(ROOT, "addon"), scripts / "addons" / "warptrace")
    env = dict(os.environ, BLENDER_USER_SCRIPTS=str(scripts), PYTHONPATH=pythonpath, PYTHONUNBUFFERED="1")
    return BlenderBinary(blender, pythonpath, env)


def run_in_window(blender: "BlenderBinary", script: str, folder) -> str:
    """Debian's Blender with its window (under Xvfb, 1280 x 800) running ``script`` (written to ``folder``), as
    the GUI tests run it; the console's text. Skipped (failed in CI) without xvfb-run."""
    import subprocess

    xvfb = shutil.which("xvfb-run")
    if not xvfb:
        missing_cli_piece("no xvfb-run for Blender's window (apt-get install xvfb)")
    path = os.path.join(str(folder), "draw.py")
    with open(path, "w") as f:
        f.write(script)
    proc = subprocess.run([xvfb, "-a", "-s", "-screen 0 1280x800x24", blender.path, "--factory-startup",
                           "--python-use-system-env", "--python", path], env=blender.env,
                          capture_output=True, text=True, timeout=180)
    return proc.stdout + proc.stderr

