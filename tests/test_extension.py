"""The install zips of tools/build_extension.py (`make extension`), installed as a user would install them.

- Each Blender 4.2+ extension zip (Linux x64, Windows x64, macOS arm64): its manifest as Blender's manual asks
  (read with tomllib), checked by Blender's own validator (the one `blender --command extension validate` runs,
  which the bpy module ships), and by a Blender 4.2+ binary where there is one.
- The Linux zip installed for real into the bpy module (Preferences > Get Extensions > Install from Disk's
  operator), rendering with the warp-lang of its bundled wheel; Warp's kernels then sit in the extension's
  user folder.
- The legacy zip installed into Debian's blender 3.4 (Install from Disk of the add-on preferences) as module
  ``warptrace``, rendering; Warp's kernels sit in Blender's user data files.

Wheels are downloaded once into dist/wheels/ (outside git): where pip cannot reach the package registry the
tests that need them skip, saying so.
"""

from __future__ import annotations

import ast
import functools
import glob
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from tests.conftest import ROOT


def _load_tool():
    """tools/build_extension.py as a module (tools/ is a folder of scripts, not a package)."""
    spec = importlib.util.spec_from_file_location("build_extension", os.path.join(ROOT, "tools", "build_extension.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


build_extension = _load_tool()
tomllib = pytest.importorskip("tomllib")  # Python 3.11+

WHEEL_CACHE = os.path.join(ROOT, "dist", "wheels")
PLATFORM_TAGS = {
    "linux-x64": (r"^(many|musl)?linux.*_x86_64$",),
    "windows-x64": (r"^win_amd64$",),
    "macos-arm64": (r"^macosx_\d+_\d+_(arm64|universal2)$",),
}
"""The wheel platform tags that run on each Blender platform, written out here apart from the tool's own."""


def addon_python_files() -> set[str]:
    """Every .py of addon/ (paths relative to it, '/'-separated), caches left out."""
    found = set()
    for path in glob.glob(os.path.join(ROOT, "addon", "**", "*.py"), recursive=True):
        rel = os.path.relpath(path, os.path.join(ROOT, "addon")).replace(os.sep, "/")
        if "__pycache__" not in rel:
            found.add(rel)
    return found


def engine_warp_requirement() -> str:
    """The warp-lang the engine asks for (render_engine.WARP_REQUIREMENT, read from its source: that module
    imports bpy)."""
    with open(os.path.join(ROOT, "addon", "engine", "render_engine.py"), encoding="utf-8") as f:
        return re.search(r'^WARP_REQUIREMENT = "([^"]+)"', f.read(), re.M).group(1)


def registry_unreachable() -> str | None:
    """Why pip cannot reach the package registry, or None where it can."""
    try:
        proc = subprocess.run([sys.executable, "-m", "pip", "index", "versions", "warp-lang",
                               "--disable-pip-version-check"], capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        return "pip index versions warp-lang timed out"
    if proc.returncode == 0:
        return None
    said = [x for x in (proc.stdout + proc.stderr).splitlines() if x.strip() and not x.startswith("WARNING")]
    return said[-1] if said else f"pip exited with status {proc.returncode}"


@pytest.fixture(scope="module")
def legacy_zip(tmp_path_factory) -> str:
    """The legacy add-on zip, built by the tool into a temporary folder."""
    return build_extension.build_legacy(str(tmp_path_factory.mktemp("dist")))


@pytest.fixture(scope="module")
def zips(tmp_path_factory) -> dict[str, str]:
    """{platform: extension zip}, built by the tool into a temporary folder."""
    out = str(tmp_path_factory.mktemp("dist"))
    built = {}
    for platform in build_extension.PLATFORMS:
        try:
            built[platform] = build_extension.build_extension(platform, out, WHEEL_CACHE)
        except build_extension.BuildError as e:
            reason = registry_unreachable()
            if reason is not None:
                pytest.skip(f"pip cannot reach the package registry to download warp-lang's wheels: {reason}")
            raise AssertionError(f"the registry answers, yet the build failed: {e}") from e
    return built


def bl_info_version() -> str:
    with open(os.path.join(ROOT, "addon", "__init__.py"), encoding="utf-8") as f:
        tree = ast.parse(f.read())
    info = next(ast.literal_eval(node.value) for node in tree.body if isinstance(node, ast.Assign)
                and any(getattr(t, "id", "") == "bl_info" for t in node.targets))
    return ".".join(str(v) for v in info["version"])


def test_addon_imports_are_relative():
    """The add-on is imported as ``warptrace`` (legacy) or ``bl_ext.<repo>.warptrace`` (extension), never as
    ``addon``: an absolute import of ``addon`` inside it would break both."""
    for rel in addon_python_files():
        with open(os.path.join(ROOT, "addon", rel), encoding="utf-8") as f:
            tree = ast.parse(f.read())
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else []
            assert not any(n == "addon" or n.startswith("addon.") for n in names), (rel, node.lineno)


@pytest.mark.parametrize("platform", sorted(build_extension.PLATFORMS))
def test_extension_zip_is_as_blender_asks(zips, platform):
    path = zips[platform]
    assert os.path.basename(path) == f"warptrace-{bl_info_version()}-{platform.replace('-', '_')}.zip"
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
        manifest = tomllib.loads(zf.read("blender_manifest.toml").decode("utf-8"))
    # Files at the zip's root, as Blender expects (it installs them as the module named by the id).
    assert "__init__.py" in names and "blender_manifest.toml" in names
    assert {n for n in names if n.endswith(".py")} == addon_python_files()
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)
    assert manifest["schema_version"] == "1.0.0"
    assert manifest["id"] == "warptrace" and manifest["type"] == "add-on"
    assert manifest["version"] == bl_info_version(), "the manifest and bl_info disagree on the version"
    assert manifest["blender_version_min"] == "4.2.0"
    assert manifest["platforms"] == [platform]
    # One wheel: warp-lang as the engine asks for it, built for this platform; numpy ships with Blender.
    wheel = manifest["wheels"]
    name, version = engine_warp_requirement().split("==")
    assert len(wheel) == 1 and wheel[0].startswith(f"./wheels/{name.replace('-', '_')}-{version}-"), wheel
    assert wheel[0][2:] in names, "the manifest lists a wheel the zip lacks"
    assert [n for n in names if n.endswith(".whl")] == [wheel[0][2:]]
    tag = wheel[0][:-len(".whl")].split("-")[-1]
    assert any(re.match(p, t) for t in tag.split(".") for p in PLATFORM_TAGS[platform]), (platform, tag)
    # The portable kernels (kernels/portable.py): only those that run on this platform, and on Linux x86-64 those
    # this machine built (make test builds them, as make extension does).
    portable = {n.split("/")[2] for n in names if n.startswith("kernels/portable/") and n.count("/") > 2}
    assert all(build_extension.PORTABLE_TARGETS[platform] in key for key in portable), (platform, portable)
    from addon.kernels.portable import shipped_dir

    if platform == "linux-x64" and sys.platform.startswith("linux") and os.path.isdir(shipped_dir()):
        assert os.path.basename(shipped_dir()) in portable
    # Permissions: a table of Blender's known kinds, each said in at most 64 characters, no final punctuation.
    permissions = manifest["permissions"]
    assert set(permissions) <= {"files", "network", "clipboard", "camera", "microphone"} and "files" in permissions
    for text in [*permissions.values(), manifest["tagline"]]:
        assert len(text) <= 64 and text[-1].isalnum(), text


def blender_validator() -> list[str] | None:
    """The command line of Blender's extension validator as the bpy module ships it
    (``scripts/addons_core/bl_pkg/cli/blender_ext.py``, the code behind ``blender --command extension``), with
    Blender's list of valid tags; None without the bpy module."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        return None
    base = list(spec.submodule_search_locations)[0]
    cli = glob.glob(os.path.join(base, "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py"))
    tags = glob.glob(os.path.join(base, "*", "scripts", "modules", "_bpy_internal", "extensions", "tags.py"))
    if not cli or not tags:
        return None
    return [sys.executable, cli[0], "validate", "--valid-tags", tags[0]]


@pytest.mark.parametrize("platform", sorted(build_extension.PLATFORMS))
def test_blender_validates_the_extension_zip(zips, platform):
    cmd = blender_validator()
    if cmd is None:
        pytest.skip("no bpy module, whose bl_pkg holds Blender's extension validator")
    proc = subprocess.run(cmd + [zips[platform]], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "Success" in proc.stdout, proc.stdout + proc.stderr


@functools.lru_cache(maxsize=1)
def blender_42() -> str | None:
    """A Blender 4.2+ binary (BLENDER or ``blender`` on PATH), or None."""
    blender = os.environ.get("BLENDER") or shutil.which("blender")
    if not blender:
        return None
    proc = subprocess.run([blender, "--version"], capture_output=True, text=True, timeout=120)
    match = re.search(r"Blender (\d+)\.(\d+)", proc.stdout)
    return blender if match and (int(match[1]), int(match[2])) >= (4, 2) else None


@pytest.mark.parametrize("platform", sorted(build_extension.PLATFORMS))
def test_blender_binary_validates_the_extension_zip(zips, platform):
    blender = blender_42()
    if blender is None:
        pytest.skip("no Blender 4.2+ binary (Debian's blender is 3.4, which knows no extensions)")
    proc = subprocess.run([blender, "--factory-startup", "--command", "extension", "validate", zips[platform]],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_legacy_zip_is_the_warptrace_module(legacy_zip):
    with zipfile.ZipFile(legacy_zip) as zf:
        names = zf.namelist()
    assert all(n.startswith("warptrace/") for n in names), "the zip's top folder is the module name"
    assert {n[len("warptrace/"):] for n in names if n.endswith(".py")} == addon_python_files()
    assert "warptrace/blender_manifest.toml" not in names, "a manifest would make 4.2+ take it for an extension"
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)


# Run inside Blender (the binary, or the bpy module in its own process): a sphere whose inside is an Emission
# shader seen from its centre, then the zip installed and enabled, then F12's operator writing an EXR.
RENDER_INSTALLED = r'''
import json, os, sys
import bpy

config = json.loads(os.environ["WARPTRACE_INSTALL_TEST"])
sys.path.insert(0, os.path.join(config["root"], "blend_scenes"))
import builders

scene = builders.empty_scene(16, 16)  # (reads factory settings: before the install, which it would undo)
glow = builders.material("Glow", "emission", tuple(config["emission"]), strength=1.0)
builders.uv_sphere_object("Sphere", 2.0, glow, inward=True)
builders.camera((0.0, 0.0, 0.0), (90.0, 0.0, 0.0))
if config["kind"] == "legacy":
    assert bpy.ops.preferences.addon_install(filepath=config["zip"]) == {"FINISHED"}
    assert bpy.ops.preferences.addon_enable(module="warptrace") == {"FINISHED"}
    module = "warptrace"
else:
    assert bpy.ops.extensions.package_install_files(
        filepath=config["zip"], repo="user_default", enable_on_install=True) == {"FINISHED"}
    module = "bl_ext.user_default.warptrace"
    # Blender's own Python has no warp-lang: the one the extension's wheel installed comes first, as it would.
    sys.path[:0] = [p for p in sys.path if os.path.join("extensions", ".local") in p]
scene.warptrace.samples = 2
scene.render.engine = "WARPTRACE"
scene.render.image_settings.file_format = "OPEN_EXR"
scene.render.image_settings.color_depth = "32"
scene.render.use_file_extension = False
scene.render.filepath = config["out"]
assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
import warp

print("RESULT " + json.dumps({
    "package_file": sys.modules[module].__file__, "warp_file": warp.__file__,
    "kernel_cache": warp.config.kernel_cache_dir,
    "compat_dir": sys.modules[module + ".engine.compat"].kernel_cache_dir(),
    "samples": sys.modules[module + ".engine.final_render"].last_render.get("samples")}))
'''

EMISSION = (0.2, 0.5, 0.8)
"""The sphere's emission: every camera ray hits it and an Emission shader reflects nothing, so each pixel is
exactly this colour (float rounding of the pixel filter's normalised weights only)."""


def run_installed(cmd: list[str], env: dict, kind: str, zip_path: str, tmp_path) -> tuple[dict, np.ndarray]:
    """Run RENDER_INSTALLED with ``cmd`` (which executes the file it is given last); its result and image."""
    from support.exr import read_exr

    script = tmp_path / "render_installed.py"
    script.write_text(RENDER_INSTALLED)
    out = tmp_path / "out.exr"
    env = dict(env, WARPTRACE_INSTALL_TEST=json.dumps(
        {"root": ROOT, "kind": kind, "zip": zip_path, "out": str(out), "emission": EMISSION}))
    env.pop("WARP_CACHE_PATH", None)  # the user's own cache folder would win over Blender's
    proc = subprocess.run(cmd + [f"exec(open({str(script)!r}).read())"], env=env, cwd=ROOT, capture_output=True,
                          text=True, timeout=900)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "Traceback" not in log, log
    line = next((x for x in proc.stdout.splitlines() if x.startswith("RESULT ")), None)
    assert line is not None and out.exists(), log
    ch = read_exr(out)
    return json.loads(line[len("RESULT "):]), np.stack([ch[c] for c in "RGBA"], axis=-1)


def check_render(result: dict, image: np.ndarray, user_folder) -> None:
    assert result["samples"] == 2
    assert image.shape == (16, 16, 4)
    # Exact up to float32 rounding of the film's weighted sums (a few ulps of 1).
    assert np.allclose(image[..., :3], EMISSION, rtol=0, atol=1e-5), image[..., :3].reshape(-1, 3)[:4]
    assert np.all(image[..., 3] == 1.0)
    # Warp's kernels went below the folder the engine chose, within the test's own user folder.
    cache, chosen = os.path.realpath(result["kernel_cache"]), os.path.realpath(result["compat_dir"])
    assert chosen.startswith(os.path.realpath(user_folder) + os.sep), result
    assert os.path.dirname(cache) == chosen, result  # Warp adds its version: <folder>/1.19.0
    assert glob.glob(os.path.join(cache, "wp_*")), f"no compiled module in {cache}"


def test_extension_installs_and_renders_in_bpy(zips, tmp_path):
    """Install from Disk of the Linux x64 zip into the bpy module, in a process of its own with its own user
    folders: the extension registers as ``bl_ext.user_default.warptrace``, renders with the wheel's warp-lang,
    and keeps Warp's kernels in its user folder (``bpy.utils.extension_path_user``)."""
    if importlib.util.find_spec("bpy") is None:
        pytest.skip("no bpy module")
    if not (sys.platform == "linux" and os.uname().machine == "x86_64"):
        pytest.skip("the Linux x64 zip installs on Linux x64 only")
    resources = tmp_path / "blender_user"
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(resources))
    result, image = run_installed([sys.executable, "-c"], env, "extension", zips["linux-x64"], tmp_path)
    extensions = resources / "extensions"
    assert result["package_file"] == str(extensions / "user_default" / "warptrace" / "__init__.py"), result
    assert result["warp_file"].startswith(str(extensions / ".local") + os.sep), result
    assert result["compat_dir"] == str(extensions / ".user" / "user_default" / "warptrace" / "kernel_cache")
    check_render(result, image, resources)


def test_legacy_zip_installs_and_renders_in_blender_34(legacy_zip, tmp_path, blender_binary):
    """Install from Disk of the legacy zip into Debian's blender 3.4 with its own user folders (the user's
    Blender set-up untouched): enabled as module ``warptrace``, it renders; Warp's kernels go to
    ``warptrace/kernel_cache`` in Blender's user data files."""
    user = tmp_path / "blender_user"
    env = dict(blender_binary.env, BLENDER_USER_SCRIPTS=str(user / "scripts"), BLENDER_USER_CONFIG=str(user / "config"),
               BLENDER_USER_DATAFILES=str(user / "datafiles"))
    cmd = [blender_binary.path, "-b", "--factory-startup", "--python-expr"]
    result, image = run_installed(cmd, env, "legacy", legacy_zip, tmp_path)
    assert result["package_file"] == str(user / "scripts" / "addons" / "warptrace" / "__init__.py"), result
    assert result["compat_dir"] == str(user / "datafiles" / "warptrace" / "kernel_cache"), result
    check_render(result, image, user)


INIT_WARP = r'''
import json, sys
sys.path.insert(0, sys.argv[1])
from addon.kernels.runtime import init_warp
import warp
init_warp(kernel_cache_dir=sys.argv[2])
print(json.dumps(warp.config.kernel_cache_dir))
'''


@pytest.mark.parametrize("user_choice", [False, True], ids=["folder_given", "WARP_CACHE_PATH_wins"])
def test_init_warp_places_the_kernel_cache(tmp_path, user_choice):
    """init_warp's folder becomes Warp's kernel cache (below it, Warp's version), unless the user set
    WARP_CACHE_PATH (a process of its own each: Warp starts once per process)."""
    env = dict(os.environ)
    env.pop("WARP_CACHE_PATH", None)
    if user_choice:
        env["WARP_CACHE_PATH"] = str(tmp_path / "user_choice")
    proc = subprocess.run([sys.executable, "-c", INIT_WARP, ROOT, str(tmp_path / "given")], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    cache = json.loads(proc.stdout.strip().splitlines()[-1])
    expected = tmp_path / ("user_choice" if user_choice else "given")
    assert os.path.dirname(os.path.realpath(cache)) == os.path.realpath(expected), cache
    assert os.path.isdir(cache)
