#!/usr/bin/env bash
# Wheels for the GPU machine of the device tool: warp-lang, Mitsuba 3 and Dr.Jit for its Python 3.12, tarred
# and split into four parts under .device/p1..p4 (ignored), since one call carries at most 64 MiB. Prints the
# four calls, which must follow each other closely (the machine is given back after 30 s idle).
set -euo pipefail
root=$(git rev-parse --show-toplevel)
cd "$root"
grep -qx '/.device/' .git/info/exclude 2>/dev/null || echo '/.device/' >> .git/info/exclude
tmp=$(mktemp -d)
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 -d "$tmp/w" warp-lang==1.19.0 mitsuba==3.9.1 drjit==1.5.0
tar cf "$tmp/wheels.tar" -C "$tmp/w" .
sum=$(sha256sum "$tmp/wheels.tar" | cut -d' ' -f1)
split -b 55000000 -d "$tmp/wheels.tar" "$tmp/part."
for i in 1 2 3 4; do rm -rf ".device/p$i"; mkdir -p ".device/p$i"; mv "$tmp/part.0$((i - 1))" ".device/p$i/"; done
rm -rf "$tmp"
cat <<MSG
  1. run(carry=[".device/p1"], command="mkdir -p /tmp/parts && cp .device/p1/part.* /tmp/parts/")
  2. run(carry=[".device/p2"], command="cp .device/p2/part.* /tmp/parts/")
  3. run(carry=[".device/p3"], command="cp .device/p3/part.* /tmp/parts/")
  4. run(carry=[".device/p4", ".gpu"], command="cp .device/p4/part.* /tmp/parts/ && cat /tmp/parts/part.* > /tmp/w.tar && echo '$sum  /tmp/w.tar' | sha256sum -c --quiet && mkdir -p /tmp/w && tar xf /tmp/w.tar -C /tmp/w && python3 -m pip install -q --no-index --no-deps --target /tmp/site /tmp/w/*.whl && bash benchmarks/device_run.sh tests")
  5. run(carry=[".gpu"], command="bash benchmarks/device_run.sh bench")
MSG
