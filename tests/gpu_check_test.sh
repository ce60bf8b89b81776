#!/usr/bin/env bash
# bench/gpu-check.sh in its quick mode on whatever device this machine has (lavapipe here): every step
# runs and the report has each of its tables, so the script is known to work before a GPU is at hand.
set -euo pipefail
script="$1"; build="$2"; out="$3"
rm -f "$out" "$out.log"
"$script" --quick --build "$build" --out "$out" > /dev/null
fail() { echo "gpu_check_test: $1 (report: $out, log: $out.log)" >&2; exit 1; }
grep -q '^- Vulkan device used: .\+' "$out" || fail "no device line"
grep -q '^ratio vulkan/native' "$out" || fail "no objective ratio"
grep -q '^vulkan chunks (wall)' "$out" || fail "the chunks layout did not run"
grep -q '^| 16x16 | [0-9.]* | [0-9.]* | L[0-9]' "$out" || fail "no 16x16 fit row"
grep -q '^| 32x32 | [0-9.]* | [0-9.]* | L[0-9]' "$out" || fail "no 32x32 fit row"
grep -q '^| plane (800) | 512x512 | 10 | 3 | [0-9.]* | [0-9.]* |' "$out" || fail "no viewer row"
grep -q '^synthesis   128x128   vulkan .* map equal to the cpu' "$out" || fail "no synthesis row of the kernel equal to the CPU's"
echo "gpu_check_test: every step ran; $out"
