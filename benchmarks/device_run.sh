#!/usr/bin/env bash
# What one call of the device tool runs on the GPU machine (after warp-lang is installed into /tmp/site, see
# ../shared/tools/device-warp.sh): the kernel tests on cuda:0 (the CPU ones run here), then benchmarks.
# Needs .gpu/cornell_box.npz (benchmarks/render_blend.py ... --npz) and, if the machine lacks pytest,
# .gpu/wheels/ with its wheels. If .gpu/old/ holds an older checkout's addon/ and benchmarks/, it is timed
# too, alternating with this one, for a same-machine comparison. Results go to $OUT.
set -uo pipefail
export PYTHONPATH=/tmp/site PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
python3 -c 'import pytest' 2>/dev/null || python3 -m pip install -q --no-index --target /tmp/site .gpu/wheels/*.whl
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
python3 -m pytest -q -s -p no:cacheprovider tests -k "cuda" 2>&1 | tee "$OUT/pytest.log" | grep -E "MEASURED.*cuda|passed|failed|Error" | tail -n 40
for spec in "1024 1024"; do
  set -- $spec
  for rep in 1; do
    if [ -d .gpu/old ]; then
      (cd .gpu/old && python3 benchmarks/render_npz.py ../cornell_box_old.npz --device cuda:0 --samples "$1" --size "$2" | sed 's/^/OLD /')
    fi
    python3 benchmarks/render_npz.py .gpu/cornell_box.npz --device cuda:0 --samples "$1" --size "$2" \
      --json "$OUT/bench.jsonl" | sed 's/^/NEW /'
  done
done
python3 benchmarks/render_npz.py .gpu/lights_many.npz --device cuda:0 --samples 256 --size 1024 --json "$OUT/bench.jsonl"
