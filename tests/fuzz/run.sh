#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz_dataset.cpp (the dataset readers: zip, manifest, .btf; the
# digest header) and
# fuzz_http.cpp (the HTTP request handling) with clang (address sanitizer) and runs each over
# its seed corpus (tests/fuzz/corpus/<target>; new inputs go to a fresh scratch corpus in the build
# folder, the repository's seeds stay as they are). In the test suite the runs are deterministic: a
# fixed seed and a fixed number of inputs per target (~30 s each on the development machine), so
# that every machine tries the same inputs and CI cannot fail on a new random find; SECONDS (> 0)
# fuzzes each target for that long with a random seed instead, to explore. A crash, an uncaught
# exception, an ASan report, a timeout or a memory limit breached fails the run and leaves the input
# under OUT/artifacts (add it to the corpus with the fix). Exits 77 (ctest: skipped) with a message
# where clang's libFuzzer is absent.
#
#   tests/fuzz/run.sh SOURCE_DIR OUT_DIR [SECONDS]
set -euo pipefail
src=$1 out=$2 seconds=${3:-0}
cxx=""
for c in clang++-14 clang++; do
  if command -v "$c" >/dev/null; then cxx=$c; break; fi
done
if [ -z "$cxx" ]; then
  echo "fuzz: skipped: no clang++ (Debian: clang-14 libclang-rt-14-dev, scripts/install-deps.sh)"; exit 77
fi
if ! echo 'extern "C" int LLVMFuzzerTestOneInput(const char*, unsigned long) { return 0; }' |
    "$cxx" -x c++ - -fsanitize=fuzzer -o /dev/null 2>/dev/null; then
  echo "fuzz: skipped: $cxx has no libFuzzer runtime (Debian: libclang-rt-14-dev)"; exit 77
fi
rm -rf "$out/artifacts" && mkdir -p "$out/obj" "$out/artifacts"
flags=(-std=c++20 -O1 -g -fno-omit-frame-pointer -DGLM_FORCE_XYZW_ONLY -I"$src/compute" -I"$src/shaders" -I"$src/server"
       $(pkg-config --cflags OpenImageIO libzip eigen3 Imath))
libs=($(pkg-config --libs OpenImageIO libzip Imath) -lcrypto)
library=("$src/compute/data/dataset.cpp" "$src/compute/data/ubo2014_btf.cpp" "$src/compute/base/parallel.cpp" "$src/compute/image/image.cpp" "$src/compute/base/durable_file.cpp" "$src/compute/data/bonn_layout.cpp" "$src/compute/model/directions.cpp"
         "$src/server/digest.cpp")
objects=()
for f in "${library[@]}"; do
  o="$out/obj/$(basename "$f" .cpp).o"
  "$cxx" "${flags[@]}" -fsanitize=fuzzer-no-link,address -c "$f" -o "$o"
  objects+=("$o")
done
# The HTTP layer (fuzz_http.cpp) over Debian's cpp-httplib, whose build defines change its classes' layout.
http_flags=($(pkg-config --cflags cpp-httplib))
http_objects=()
for f in "$src/server/http.cpp" "$src/server/http_connections.cpp"; do
  o="$out/obj/$(basename "$f" .cpp).o"
  "$cxx" "${flags[@]}" "${http_flags[@]}" -fsanitize=fuzzer-no-link,address -c "$f" -o "$o"
  http_objects+=("$o")
done
status=0
declare -A runs=([zip]=30000 [manifest]=60000 [btf]=30000 [digest]=1500000 [http]=12000)
for target in zip manifest btf digest http; do
  binary="$out/fuzz_$target"
  if [ "$target" = http ]; then
    "$cxx" "${flags[@]}" "${http_flags[@]}" -fsanitize=fuzzer,address "$src/tests/fuzz/fuzz_http.cpp" "${http_objects[@]}" \
      $(pkg-config --libs cpp-httplib) -o "$binary"
  else
    "$cxx" "${flags[@]}" -D"FUZZ_$(echo "$target" | tr a-z A-Z)" -fsanitize=fuzzer,address "$src/tests/fuzz/fuzz_dataset.cpp" \
      "${objects[@]}" "${libs[@]}" -o "$binary"
  fi
  scratch="$out/corpus-$target"
  rm -rf "$scratch" && mkdir -p "$scratch"
  if [ "$seconds" -gt 0 ]; then
    budget=(-max_total_time="$seconds"); echo "fuzz: $target for $seconds s"
  else
    budget=(-seed=1 -runs="${runs[$target]}"); echo "fuzz: $target, ${runs[$target]} inputs from seed 1"
  fi
  # Leaks are not checked: OpenImageIO keeps its plugin registry for the life of the process.
  if ! ASAN_OPTIONS=detect_leaks=0 "$binary" "$scratch" "$src/tests/fuzz/corpus/$target" "${budget[@]}" \
      -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=256 -artifact_prefix="$out/artifacts/$target-" -print_final_stats=1 \
      > "$out/$target.log" 2>&1; then
    echo "fuzz: $target FAILED (log: $out/$target.log, input: $out/artifacts/)"; tail -40 "$out/$target.log"; status=1
  else
    grep -E "^stat::number_of_executed_units|^Done" "$out/$target.log" || true
  fi
done
exit $status
