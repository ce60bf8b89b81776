#!/usr/bin/env bash
# One run on a machine with a GPU (issue 20), in about 8 minutes, that answers what no measurement here
# has yet: the objective kernel against native C++ in both layouts, full fits of a 64x64 and a 256x256
# synthetic set to level 0 with the time and RMS per level, the viewer's frame rate at 1920x1080 and
# texture synthesis with its correction passes on the CPU and in the kernel (1024^2 and 4096^2),
# each on the chosen Vulkan device, written as one Markdown report (with the CPU and the device).
#
#   bench/gpu-check.sh [--quick] [--build DIR] [--out FILE.md] [--device D]
#
#   --build DIR   the build folder (default build/); what is missing there is built first (Release,
#                 only the programs this needs), so that a bare checkout on a machine with the
#                 packages (scripts/install-deps.sh) runs too
#   --out FILE    the report (default gpu-check.md); the programs' own output goes beside it, FILE.log
#   --device D    the Vulkan device (default: $BTF_DEVICE, else the best: a discrete GPU first)
#   --quick       small sizes (16x16 and 32x32 sets, 256 texels, the viewer at 512x512 on the plane):
#                 every step in a minute or two on lavapipe; ctest GpuCheck.QuickModeRunsEveryStep
#                 runs it so, so that the script is known to work before a GPU is at hand
set -euo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
build="$here/build"
out="gpu-check.md"
quick=0
device="${BTF_DEVICE:-}"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --device) device="$2"; shift 2 ;;
    --quick) quick=1; shift ;;
    -h|--help) sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "gpu-check: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
log="$out.log"
: > "$log"
work="$(mktemp -d "${TMPDIR:-/tmp}/btf-gpu-check-XXXXXX")"
trap 'rm -rf "$work"' EXIT
export BTF_CACHE_DIR="$work/stores"
[[ -n "$device" ]] && export BTF_DEVICE="$device"

step() { echo "gpu-check: $*" >&2; }
run() { echo "\$ $*" >> "$log"; "$@" 2>&1 | tee -a "$log"; }

programs=(cli/btf-devices cli/btf-synth cli/btf-fit bench/bench_objective bench/bench_viewer bench/bench_texture)
missing=()
for p in "${programs[@]}"; do [[ -x "$build/$p" ]] || missing+=("$(basename "$p")"); done
if [[ ${#missing[@]} -gt 0 ]]; then
  step "building ${missing[*]} in $build"
  command -v cmake > /dev/null || { echo "gpu-check: cmake is missing (scripts/install-deps.sh installs what the build needs)" >&2; exit 1; }
  cmake -S "$here" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >> "$log" 2>&1
  cmake --build "$build" --target "${missing[@]}" >> "$log" 2>&1 || { echo "gpu-check: the build failed (see $log)" >&2; exit 1; }
fi

if [[ $quick -eq 1 ]]; then
  sizes=(16 32); texels=256; viewer=(--quick --mesh plane --lobes 10); iterations=(--iterations 4 --coarsest-iterations 200)
  texture=(--exemplar 32 --sizes 64,128)
else
  sizes=(64 256); texels=1024; viewer=(--hd); iterations=()
  texture=(--sizes 1024,4096)
fi

step "devices"
devices="$(run "$build/cli/btf-devices")"
cpu="$(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //' || true)"
gpu="$(command -v nvidia-smi > /dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null | head -1 || true)"
chosen="$(grep '^\*' <<< "$devices" | sed 's/^\* [0-9]*: //')"

step "bench_objective ($texels texels, both layouts, against native C++)"
objective="$(run "$build/bench/bench_objective" --texels "$texels" --repeat 3)"

declare -a fit_rows=()
for n in "${sizes[@]}"; do
  step "btf-synth ${n}x${n} and btf-fit to level 0"
  run "$build/cli/btf-synth" --preset weave --size "$n" -o "$work/weave-$n" > /dev/null
  start=$(date +%s.%N)
  run "$build/cli/btf-fit" "$work/weave-$n" -o "$work/weave-$n.btfm" "${iterations[@]}" > "$work/fit-$n.txt"
  end=$(date +%s.%N)
  report="$work/weave-$n.btfm.report.json"
  fit_rows+=("$(python3 - "$report" "$n" "$start" "$end" <<'EOF'
import json, sys
report, n, start, end = json.load(open(sys.argv[1])), sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
levels = " ".join(f"L{l['level']} {l['seconds']:.1f} s" for l in report["levels"])
finest = min(report["levels"], key=lambda l: l["level"])
print(f"| {n}x{n} | {end - start:.1f} | {finest['rms']:.5f} | {levels} |")
EOF
)")
done

step "bench_viewer ${viewer[*]}"
viewer_out="$(run "$build/bench/bench_viewer" "${viewer[@]}")"

step "bench_texture ${texture[*]} (synthesis: correction passes on the CPU and in the kernel)"
texture_out="$(run "$build/bench/bench_texture" "${texture[@]}")"

{
  echo "# GPU check ($(date -u +%Y-%m-%d), commit $(git -C "$here" describe --always --dirty 2>/dev/null || echo unknown)$([[ $quick -eq 1 ]] && echo ', quick mode'))"
  echo
  echo "- CPU: ${cpu:-unknown} ($(nproc) cores)"
  echo "- GPU: ${gpu:-none reported by nvidia-smi}"
  echo "- Vulkan device used: ${chosen:-unknown}"
  echo
  echo "## Objective and gradient (bench_objective, $texels texels x 6561 pairs, J=20 K=3)"
  echo
  echo '```'
  grep -E '^(vulkan|native|ratio)' <<< "$objective" || echo "$objective"
  echo '```'
  echo
  echo "## Full fits (btf-synth weave, btf-fit at every default but those given: ${iterations[*]:-none})"
  echo
  echo "| set | wall s | level-0 RMS | seconds per level |"
  echo "|---|---|---|---|"
  printf '%s\n' "${fit_rows[@]}"
  echo
  echo "## Viewer (bench_viewer ${viewer[*]})"
  echo
  grep -E '^\|' <<< "$viewer_out" || echo "(no table: see $log)"
  echo
  echo "## Texture synthesis (bench_texture ${texture[*]})"
  echo
  echo '```'
  grep -E '^(appearance|synthesis)' <<< "$texture_out" || echo "$texture_out"
  echo '```'
} > "$out"
step "wrote $out (the programs' output: $log)"
cat "$out"
