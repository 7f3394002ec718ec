#!/usr/bin/env bash
# What the device tool runs on the GPU machine, one mode a call (each under the 10-minute limit), after warp-lang
# is installed into /tmp/site (tools/device_wheels.sh prints the calls that carry and install it):
#   tools/device_run.sh tests     the kernel tests on cuda:0, one pytest process per file (TESTS: the files;
#                                 TEST_LIMIT: seconds in all), failures reported as each file ends, so that a crash
#                                 in one loses neither the others nor the failures before it
#   tools/device_run.sh ab        an older checkout (OLD, default .gpu/old: its addon/) against this one on the same
#                                 card: every scene (SCENES) the same to the bit?, and the speed of each
#                                 (tools/ab_checkouts.py, 1024 wide, 256 spp, 3 runs a side)
#   tools/device_run.sh widths    the renderer through binary and wide BVHs, per scene (tools/render_npz.py)
#   tools/device_run.sh compare   growth with triangle count to 1e7 at 1024² (benchmarks/scaling.py), and speed
#                                 against error against Mitsuba 3 cuda_ad_rgb (benchmarks/gpu_vs_mitsuba.py)
#   tools/device_run.sh goal2     speed against error against Mitsuba 3 cuda_ad_rgb on every scene (SCENES), with
#                                 the rays per second of each (benchmarks/gpu_vs_mitsuba.py, 512², 16/64/256 spp,
#                                 4,096-spp references); Mitsuba and Dr.Jit first unpacked into /tmp/site from
#                                 .device/mitsuba/mits.tar.xz where it was carried (MITSUBA_SHA256 checks it)
#   tools/device_run.sh builders  the renderer through the trees of each Warp builder (BUILDERS, default lbvh
#                                 cubql: CUDA's default and the CPU's choice for large meshes), per scene
#   tools/device_run.sh launch    speed per CUDA launch (LAUNCHES; options.CudaLaunch), every scene
#   tools/device_run.sh traversal our BVH2 and BVH4 traversals against Warp's mesh_query_ray on diffuse rays, per Warp
#                                 builder and leaf size (experiments/traversal_vs_warp.py)
# Needs .gpu/ (ignored): bench/*.npz (tools/render_blend.py blend_scenes/bench/NAME.blend out --npz ...), the large
# million.npz in .gpu-big/ (carried in a call of its own when the others do not leave room), and for ab an older
# checkout's addon/ in .gpu/old (git archive COMMIT addon | tar -x -C .gpu/old). Results go to $OUT.
set -uo pipefail
export PYTHONPATH=/tmp/site PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
SCENES=${SCENES:-$(ls .gpu/bench/*.npz .gpu-big/*.npz 2>/dev/null)}
case "${1:-tests}" in
tests)
  # shellcheck disable=SC2086
  timeout "${TEST_LIMIT:-480}" bash -c 'for f in "$@"; do python3 -m pytest -q -s -p no:cacheprovider -rf \
    --tb=short "$f" -k cuda; done' _ ${TESTS:-tests/test_kernels_*.py tests/test_sampling_chi2.py \
    tests/test_light_tree.py tests/test_qmc.py} 2>&1 | tee "$OUT/pytest.log" \
    | grep -E "MEASURED.*cuda|passed|failed|Error|FAILED" | tail -n 80
  ;;
ab)
  # shellcheck disable=SC2086
  python3 tools/ab_checkouts.py "${OLD:-.gpu/old}" $SCENES --device cuda:0 --size "${SIZE:-1024}" \
    --samples "${SPP:-256}" --repeat "${REPEAT:-3}" --patterns ${PATTERNS:-SOBOL_BURLEY RANDOM} --json "$OUT/ab.json" 2>&1 \
    | tee "$OUT/ab.log" | tail -n 40
  ;;
widths)
  for s in $SCENES; do
    timeout "${RENDER_LIMIT:-120}" python3 tools/render_npz.py "$s" --device cuda:0 --samples 256 --size 1024 \
      --bvh binary wide --json "$OUT/widths.jsonl" 2>&1 | grep -E "samples/s|Error"
  done
  ;;
compare)
  python3 benchmarks/scaling.py --device cuda:0 --size 1024 --max-triangles 10000000 --json "$OUT/scaling_cuda.json"
  # shellcheck disable=SC2086
  timeout 300 python3 benchmarks/gpu_vs_mitsuba.py $SCENES --size 512 --spp 16 64 256 --ref-spp 4096 \
    --json "$OUT/gpu_vs_mitsuba.json"
  ;;
goal2)
  if [ -f .device/mitsuba/mits.tar.xz ]; then
    echo "${MITSUBA_SHA256:?}  .device/mitsuba/mits.tar.xz" | sha256sum -c --quiet && python3 -c \
      "import tarfile; tarfile.open('.device/mitsuba/mits.tar.xz', 'r:xz').extractall('/tmp/site')"
  fi
  # shellcheck disable=SC2086
  timeout "${GOAL2_LIMIT:-420}" python3 benchmarks/gpu_vs_mitsuba.py $SCENES --size 512 --spp 16 64 256 \
    --ref-spp 4096 --patterns SOBOL_BURLEY --json "$OUT/gpu_vs_mitsuba.json" 2>&1 | tee "$OUT/goal2.log" | tail -n 40
  ;;
builders)
  for s in $SCENES; do
    # shellcheck disable=SC2086
    timeout "${RENDER_LIMIT:-150}" python3 tools/render_npz.py "$s" --device cuda:0 --samples 256 --size 1024 \
      --builder ${BUILDERS:-lbvh cubql} --json "$OUT/builders.jsonl" 2>&1 | grep -E "samples/s|Error"
  done
  ;;
launch)
  for s in $SCENES; do
    python3 tools/render_npz.py "$s" --device cuda:0 --samples 256 --size 1024 \
      --launch ${LAUNCHES:-256 128 256x2 128x5 128x6} --json "$OUT/launch.jsonl"
  done
  ;;
traversal)
  for s in $SCENES; do
    python3 experiments/traversal_vs_warp.py "$s" --device cuda:0 --trees own sah lbvh cubql --leaf-size 1 2 4 \
      --json "$OUT/traversal.jsonl"
  done
  ;;
esac
