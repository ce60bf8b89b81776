#!/usr/bin/env bash
# Decodes the full-size Bonn corduroy from the shared data (6561 PNGs of 256x256, ~600 MB) and
# measures building its level store with bench_ingest: time and peak resident memory per setting.
#   bench/ingest_corduroy.sh [BUILD_DIR] [WORK_DIR]
# Needs BTF_SHARED_DATA (default ../shared/data), Debian's python3 with numpy and Pillow, ~11 GB of
# free disk in WORK_DIR (the decoded images plus one store at a time).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
work=${2:-$(mktemp -d)}
shared=${BTF_SHARED_DATA:-$root/../shared/data}
tools=${BTF_SHARED_TOOLS:-$root/../shared/tools}
python=${BTF_PYTHON:-/usr/bin/python3}
[ -d "$shared/ubo2003-pca/corduroy" ] || { echo "no $shared/ubo2003-pca/corduroy (set BTF_SHARED_DATA)" >&2; exit 1; }
if [ ! -d "$work/corduroy" ]; then
  echo "decoding corduroy into $work/corduroy ..."
  "$python" "$tools/ubo2003_pca_decode.py" "$shared/ubo2003-pca/corduroy" --out "$work/corduroy"
fi
"$build/bench/bench_ingest" "$work/corduroy" --work "$work/bench"
echo "(decoded images kept in $work/corduroy)"
