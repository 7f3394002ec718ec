#!/usr/bin/env bash
# A true command-line render's wall time (Debian's Blender 3.4, blender -b FILE -E WARPTRACE -f 1), each in a
# fresh Blender: an empty kernel cache with the package's portable kernels (make kernels), that cache again,
# an empty cache with none shipped, that cache again; then Cycles on the same file. Prints one line each.
#     bash benchmarks/first_render_cli.sh [FILE.blend]    (default: blend_scenes/cornell_box.blend)
set -u
cd "$(dirname "$0")/.."
blend=${1:-blend_scenes/cornell_box.blend}
tmp=$(mktemp -d)
mkdir -p "$tmp/scripts/addons" && ln -s "$PWD/addon" "$tmp/scripts/addons/warptrace"
export BLENDER_USER_SCRIPTS=$tmp/scripts PYTHONPATH=${WARPTRACE_BLENDER_PYTHONPATH:-$PWD/.blender-py} PYTHONUNBUFFERED=1
render() {  # label, kernel cache, then any VAR=value for the environment
  local label=$1 cache=$2 start end
  shift 2
  start=$(date +%s.%N)
  env "$@" WARP_CACHE_PATH="$cache" blender -b "$blend" --addons warptrace -E WARPTRACE -o "$tmp/out_" -f 1 \
    > "$tmp/log.txt" 2>&1
  end=$(date +%s.%N)
  printf '%-36s %6.2f s   %s\n' "$label" "$(echo "$end - $start" | bc)" \
    "$(grep -o 'Warp Trace: [0-9]* samples[^|]*' "$tmp/log.txt" | head -1)"
}
render "cold, portable kernels shipped" "$tmp/c1"
render "again (native compiled by the first)" "$tmp/c1"
render "cold, none shipped" "$tmp/c2" WARPTRACE_PORTABLE_KERNELS=
render "again (warm)" "$tmp/c2"
start=$(date +%s.%N)
blender -b "$blend" -E CYCLES -o "$tmp/cycles_" -f 1 > /dev/null 2>&1
printf '%-36s %6.2f s\n' "Cycles" "$(echo "$(date +%s.%N) - $start" | bc)"
rm -rf "$tmp"
