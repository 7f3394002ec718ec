#!/usr/bin/env bash
# Wheels for the GPU machine of the device tool: warp-lang, Mitsuba 3 and Dr.Jit for its Python 3.12 (or, with
# WARP_ONLY=1, warp-lang alone, unpacked and xz-compressed: two calls instead of four), tarred and split into
# parts under .device/p1..pN (ignored), since one call carries at most 64 MiB. Prints the calls, which must follow each other closely
# (the machine is given back after 30 s idle).
# With MITSUBA=1: only .device/mitsuba/mits.tar.xz, Mitsuba 3.9.1 and Dr.Jit 1.5.0 unpacked with the cuda_ad_rgb
# variant alone (33 MB in one part), which `tools/device_run.sh goal2` unpacks into /tmp/site beside warp-lang;
# it prints the tar's sha256 for MITSUBA_SHA256.
set -euo pipefail
root=$(git rev-parse --show-toplevel)
cd "$root"
grep -qx '/.device/' .git/info/exclude 2>/dev/null || echo '/.device/' >> .git/info/exclude
tmp=$(mktemp -d)
# The wheels for the GPU machine's Python 3.12, into $tmp/w; unpack WHEEL... into $tmp/x (a py3-none wheel
# unpacked is installed).
download() {
  python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 -d "$tmp/w" "$@"
}
unpack() {
  mkdir -p "$tmp/x"
  for w in "$@"; do python3 -c "import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])" "$w" "$tmp/x"; done
}
if [ "${MITSUBA:-0}" = 1 ]; then
  download mitsuba==3.9.1 drjit==1.5.0
  unpack "$tmp"/w/*.whl
  # The GPU runs cuda_ad_rgb only: the other variants' modules, the headers and CMake files stay behind.
  (cd "$tmp/x/mitsuba" && rm -rf llvm_ad_*.so cuda_ad_mono*.so cuda_ad_spectral*.so scalar_mono*.so \
    scalar_spectral*.so include cmake)
  mkdir -p .device/mitsuba
  tar cf - -C "$tmp/x" . | xz -T0 -9 > .device/mitsuba/mits.tar.xz
  rm -rf "$tmp"
  echo "MITSUBA_SHA256=$(sha256sum .device/mitsuba/mits.tar.xz | cut -d' ' -f1)"
  exit 0
fi
wheels="warp-lang==1.19.0 mitsuba==3.9.1 drjit==1.5.0"
[ "${WARP_ONLY:-0}" = 1 ] && wheels="warp-lang==1.19.0"
# shellcheck disable=SC2086
download $wheels
if [ "${WARP_ONLY:-0}" = 1 ]; then
  # warp-lang alone: its files unpacked (the wheel is py3-none, so unpacking is installing), less its examples
  # and tests, as an xz tar: 102 MB in two parts instead of 149 MB in three. Extracted with Python's tarfile
  # into /tmp/site (the GPU machine may lack the xz tool).
  unpack "$tmp"/w/warp_lang-*.whl
  rm -rf "$tmp/x/warp/examples" "$tmp/x/warp/tests"
  tar cf - -C "$tmp/x" . | xz -T0 -6 > "$tmp/wheels.tar"
  install="python3 -c \\\"import tarfile; tarfile.open('/tmp/w.tar', 'r:xz').extractall('/tmp/site')\\\""
else
  tar cf "$tmp/wheels.tar" -C "$tmp/w" .
  install="mkdir -p /tmp/w && tar xf /tmp/w.tar -C /tmp/w && python3 -m pip install -q --no-index --no-deps --target /tmp/site /tmp/w/*.whl"
fi
sum=$(sha256sum "$tmp/wheels.tar" | cut -d' ' -f1)
split -b 55000000 -d "$tmp/wheels.tar" "$tmp/part."
rm -rf .device/p*
n=0
for part in "$tmp"/part.*; do n=$((n + 1)); mkdir -p ".device/p$n"; mv "$part" ".device/p$n/"; done
rm -rf "$tmp"
echo "  1. run(carry=[\".device/p1\"], command=\"mkdir -p /tmp/parts && cp .device/p1/part.* /tmp/parts/\")"
for ((i = 2; i < n; i++)); do
  echo "  $i. run(carry=[\".device/p$i\"], command=\"cp .device/p$i/part.* /tmp/parts/\")"
done
echo "  $n. run(carry=[\".device/p$n\", \".gpu\"], command=\"cp .device/p$n/part.* /tmp/parts/ && cat /tmp/parts/part.* > /tmp/w.tar && echo '$sum  /tmp/w.tar' | sha256sum -c --quiet && $install && bash tools/device_run.sh tests\")"
echo "  $((n + 1)). run(carry=[\".device/mitsuba\", \".gpu\", \".gpu-big\"], command=\"MITSUBA_SHA256=... bash tools/device_run.sh goal2\") (MITSUBA=1 makes the tar and prints its sha256), or any other mode of tools/device_run.sh"
