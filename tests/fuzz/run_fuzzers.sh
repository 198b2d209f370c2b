#!/usr/bin/env bash
# Build the libFuzzer targets with clang in build/fuzz and run each for SECONDS (default 60).
#   tests/fuzz/run_fuzzers.sh 60
# Seeds: tests/fuzz/corpus/<target>/ (read only); inputs found while fuzzing go to
# build/fuzz/corpus/<target>/, crashing inputs to build/fuzz/artifacts/. Exits non-zero on the
# first crash, sanitizer report, leak or timeout.
set -euo pipefail
seconds="${1:-60}"
root="$(cd "$(dirname "$0")/../.." && pwd)"
build="$root/build/fuzz"
if ! command -v clang++ > /dev/null; then
  echo "run_fuzzers.sh: clang++ not found (apt-get install -y clang libclang-rt-14-dev)" >&2
  exit 1
fi
cmake -S "$root/tests/fuzz" -B "$build" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
cmake --build "$build" -j2
rm -rf "$build/artifacts"
mkdir -p "$build/artifacts"
for target in state_reader fields_csv; do
  mkdir -p "$build/corpus/$target"
  log="$build/fuzz_$target.log"
  echo "== fuzz_$target for $seconds s (log: $log)"
  status=0
  "$build/fuzz_$target" -max_total_time="$seconds" -max_len=8192 -timeout=10 -rss_limit_mb=2048 \
    -dict="$root/tests/fuzz/$target.dict" -print_final_stats=1 \
    -artifact_prefix="$build/artifacts/$target-" "$build/corpus/$target" "$root/tests/fuzz/corpus/$target" \
    > "$log" 2>&1 || status=$?
  grep -E "^(#[0-9]+[[:space:]]+(INITED|DONE)|stat::number_of_executed_units|stat::peak_rss_mb)" "$log" || true
  if [ "$status" -ne 0 ]; then
    tail -n 60 "$log" >&2
    echo "run_fuzzers.sh: fuzz_$target failed (exit $status); crashing input in $build/artifacts/" >&2
    exit 1
  fi
done
