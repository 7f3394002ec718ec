"""Build warptrace's install zips into dist/: a Blender 4.2+ extension per platform and the legacy add-on.

    python tools/build_extension.py                    # every platform's extension zip and the legacy zip
    python tools/build_extension.py --platform linux-x64 --out DIR --wheels DIR
    python tools/build_extension.py --legacy-only      # no download

An extension zip holds the add-on's files at its root (``__init__.py``, ``blender_manifest.toml``, ``engine/``,
``kernels/``) and warp-lang's wheel for its platform in ``wheels/``; its manifest is addon/blender_manifest.toml
with ``platforms`` and ``wheels`` filled in for that platform, as Blender's manual asks of an extension with
compiled wheels ("Python Wheels", and what ``blender --command extension build --split-platforms`` makes:
one zip per platform, named ``<id>-<version>-<platform>.zip``). Blender installs it as the module of the
extension id, ``warptrace``. numpy is not bundled: it ships with Blender.

The legacy zip (Blender 3.4 to 4.1, Preferences > Add-ons > Install) holds the same files under a top folder
``warptrace/``, which is the module name Blender gives the add-on, without the manifest (so that 4.2+ also
takes it as a legacy add-on rather than an extension lacking its wheel).

Wheels are downloaded once with ``pip download --only-binary=:all: --platform TAG --no-deps`` into the wheel
folder (dist/wheels/, outside git) and reused from there.
"""

from __future__ import annotations

import argparse
import fnmatch
import os
import re
import subprocess
import sys
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(ROOT, "addon")
MANIFEST = "blender_manifest.toml"
MODULE = "warptrace"
"""The add-on's module name in Blender: the extension id, and the legacy zip's top folder."""

PLATFORMS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "macos-arm64": "macosx_11_0_arm64",
}
"""Blender's platform names (the manifest's ``platforms``) and the wheel platform tag pip is asked for: the
ones warp-lang 1.19.0 publishes (its macOS wheel is arm64 only)."""

WHEEL_PLATFORM_PATTERNS = {
    "linux-x64": ("manylinux*_x86_64", "musllinux*_x86_64", "linux_x86_64"),
    "windows-x64": ("win_amd64",),
    "macos-arm64": ("macosx_*_arm64", "macosx_*_universal2"),
}
"""The wheel platform tags that run on each Blender platform (PEP 425 names; universal2 holds arm64 too)."""

PORTABLE_TARGETS = {
    "linux-x64": "-Linux-x86_64-",
    "windows-x64": "-Windows-",
    "macos-arm64": "-Darwin-arm64-",
}
"""What names the shipped portable kernels' folders (kernels/portable/<Warp's CPU cache key>/, built by
tools/build_portable_kernels.py on a machine of the platform) that run on each Blender platform."""

SKIPPED = ("__pycache__", "*.pyc", "*.pyo", ".*", "built")


class BuildError(RuntimeError):
    """A zip could not be built (a wheel that pip could not download, a manifest that is not as expected)."""


def warp_requirement() -> str:
    """The warp-lang pin of requirements.txt (``warp-lang==X.Y.Z``): the version the tests run with."""
    with open(os.path.join(ROOT, "requirements.txt"), encoding="utf-8") as f:
        for line in f:
            if re.match(r"\s*warp-lang==", line):
                return line.split("#")[0].strip()
    raise BuildError("requirements.txt pins no warp-lang==VERSION")


def manifest_field(text: str, key: str) -> str:
    """A top-level string field (``id``, ``version``) of a manifest's text."""
    match = re.search(rf'^{key}\s*=\s*"([^"]*)"', text, re.M)
    if match is None:
        raise BuildError(f"{MANIFEST} has no {key} = \"...\"")
    return match.group(1)


def wheel_platform_tag(wheel_name: str) -> str:
    """The platform tag of a wheel file name (``name-version[-build]-python-abi-platform.whl``)."""
    return wheel_name[:-len(".whl")].split("-")[-1]


def wheel_fits(wheel_name: str, platform: str) -> bool:
    """Whether the wheel ``wheel_name`` runs on Blender's ``platform`` (every tag of a compressed tag set
    ``a.b`` is tried)."""
    return any(fnmatch.fnmatchcase(tag, pattern) for tag in wheel_platform_tag(wheel_name).split(".")
               for pattern in WHEEL_PLATFORM_PATTERNS[platform])


def fetch_wheel(requirement: str, platform: str, wheel_dir: str) -> str:
    """The path of ``requirement``'s wheel for ``platform`` in ``wheel_dir``, downloaded by pip where it is not
    there yet. Raises BuildError with pip's output where pip fails (no network, no such wheel)."""
    name, version = requirement.split("==")
    prefix = f"{name.replace('-', '_')}-{version}-"

    def present() -> str | None:
        found = sorted(f for f in os.listdir(wheel_dir) if f.startswith(prefix) and f.endswith(".whl")
                       and wheel_fits(f, platform))
        return os.path.join(wheel_dir, found[0]) if found else None

    os.makedirs(wheel_dir, exist_ok=True)
    wheel = present()
    if wheel is None:
        cmd = [sys.executable, "-m", "pip", "download", requirement, "--only-binary=:all:", "--no-deps",
               "--platform", PLATFORMS[platform], "--python-version", "3.11", "--disable-pip-version-check",
               "-q", "-d", wheel_dir]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wheel = present()
        if proc.returncode != 0 or wheel is None:
            raise BuildError(f"could not download {requirement} for {platform} ({' '.join(cmd)}):\n"
                             f"{proc.stdout}{proc.stderr}")
    return wheel


def addon_files(platform: str | None = None) -> list[tuple[str, str]]:
    """(absolute path, path relative to addon/ with '/') of every file of the add-on, less caches and hidden
    files, in a stable order; with ``platform``, only the portable kernels that run there."""
    files = []
    for folder, dirs, names in os.walk(ADDON):
        dirs[:] = sorted(d for d in dirs if not any(fnmatch.fnmatch(d, p) for p in SKIPPED))
        for name in sorted(names):
            if not any(fnmatch.fnmatch(name, p) for p in SKIPPED):
                path = os.path.join(folder, name)
                rel = os.path.relpath(path, ADDON).replace(os.sep, "/")
                if platform is None or not rel.startswith("kernels/portable/") or \
                        PORTABLE_TARGETS[platform] in rel.split("/")[2]:
                    files.append((path, rel))
    return files


def platform_manifest(source: str, platform: str, wheel_name: str) -> str:
    """The source manifest with ``platforms`` and ``wheels`` for one platform, set among the top-level keys
    (before the first table, as TOML requires)."""
    if re.search(r"^(platforms|wheels)\s*=", source, re.M):
        raise BuildError(f"addon/{MANIFEST} must not set platforms or wheels: this tool fills them in")
    lines = (f'platforms = ["{platform}"]\n'
             f'wheels = ["./wheels/{wheel_name}"]\n')
    table = re.search(r"^\[", source, re.M)
    at = table.start() if table else len(source)
    head = source[:at].rstrip("\n") + "\n"
    return head + lines + ("\n" + source[at:] if table else "")


def _write(zf: zipfile.ZipFile, arcname: str, path: str | None = None, data: str | None = None) -> None:
    """One entry; wheels stored as they are (already compressed), everything else deflated."""
    compress = zipfile.ZIP_STORED if arcname.endswith(".whl") else zipfile.ZIP_DEFLATED
    if data is not None:
        zf.writestr(zipfile.ZipInfo(arcname, date_time=(2024, 1, 1, 0, 0, 0)), data, compress_type=compress)
    else:
        zf.write(path, arcname, compress_type=compress)


def build_extension(platform: str, out_dir: str, wheel_dir: str) -> str:
    """The extension zip for Blender's ``platform``: the path written."""
    with open(os.path.join(ADDON, MANIFEST), encoding="utf-8") as f:
        source = f.read()
    wheel = fetch_wheel(warp_requirement(), platform, wheel_dir)
    wheel_name = os.path.basename(wheel)
    name = f"{manifest_field(source, 'id')}-{manifest_field(source, 'version')}-{platform.replace('-', '_')}.zip"
    path = os.path.join(out_dir, name)
    os.makedirs(out_dir, exist_ok=True)
    with zipfile.ZipFile(path + ".part", "w") as zf:
        for file, rel in addon_files(platform):
            if rel == MANIFEST:
                _write(zf, rel, data=platform_manifest(source, platform, wheel_name))
            else:
                _write(zf, rel, file)
        _write(zf, f"wheels/{wheel_name}", wheel)
    os.replace(path + ".part", path)
    return path


def build_legacy(out_dir: str) -> str:
    """The legacy add-on zip (Blender 3.4 to 4.1): the add-on under ``warptrace/``, without the manifest."""
    with open(os.path.join(ADDON, MANIFEST), encoding="utf-8") as f:
        version = manifest_field(f.read(), "version")
    path = os.path.join(out_dir, f"{MODULE}-{version}-legacy.zip")
    os.makedirs(out_dir, exist_ok=True)
    with zipfile.ZipFile(path + ".part", "w") as zf:
        for file, rel in addon_files():
            if rel != MANIFEST:
                _write(zf, f"{MODULE}/{rel}", file)
    os.replace(path + ".part", path)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--out", default=os.path.join(ROOT, "dist"), help="folder for the zips (dist/)")
    parser.add_argument("--wheels", default=os.path.join(ROOT, "dist", "wheels"),
                        help="folder the wheels are downloaded to and reused from (dist/wheels/)")
    parser.add_argument("--platform", action="append", choices=sorted(PLATFORMS),
                        help="build this platform's extension (repeatable; default: all)")
    parser.add_argument("--legacy-only", action="store_true", help="only the legacy add-on zip")
    args = parser.parse_args(argv)
    try:
        print(build_legacy(args.out))
        if not args.legacy_only:
            for platform in args.platform or list(PLATFORMS):
                print(build_extension(platform, args.out, args.wheels))
    except BuildError as e:
        print(f"build_extension: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
