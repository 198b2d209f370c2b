#!/usr/bin/env bash
# Build the threaded tests with clang's ThreadSanitizer in build/tsan and run them; exits
# non-zero on any data race report (or a failed test).
#   scripts/run_tsan.sh            # the threaded tests (about 3 minutes on two cores, and the build)
#   scripts/run_tsan.sh --quick    # without the 150 short two-thread runs (about 1.5 minutes less)
# OpenMP comes from LLVM's libomp, with its Archer tool (libarcher.so, package libomp-14-dev)
# telling TSan what OpenMP's barriers and joins order; without it libomp's own synchronisation
# shows up as races. The library's barriers and progress flags are C++ atomics, which TSan
# understands as they are. Needs: apt-get install -y clang libclang-rt-14-dev libomp-dev
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build/tsan"
cxx="$(command -v clang++ || command -v clang++-14 || true)"
if [ -z "$cxx" ]; then
  echo "run_tsan.sh: clang++ not found (apt-get install -y clang libclang-rt-14-dev libomp-dev)" >&2
  exit 2
fi
archer="$(ls /usr/lib/llvm-*/lib/libarcher.so 2> /dev/null | sort -V | tail -n 1 || true)"
if [ -z "$archer" ]; then
  echo "run_tsan.sh: libarcher.so not found (apt-get install -y libomp-dev)" >&2
  exit 2
fi
# -march=native: the threaded pass with the contact kernel in AVX-512 lanes where the machine has them
cmake -S "$root" -B "$build" -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" -DCMAKE_CXX_FLAGS="-fsanitize=thread -fno-omit-frame-pointer -march=native -Wno-pass-failed" \
  -DGRANULAR_BUILD_EXAMPLES=OFF -DGRANULAR_BUILD_BENCHMARKS=OFF > /dev/null
tests=(test_simulator test_threading test_neighbours)
cmake --build "$build" --target "${tests[@]}" -j2
export OMP_TOOL_LIBRARIES="$archer"
export TSAN_OPTIONS="halt_on_error=0 ignore_noninstrumented_modules=1 exitcode=66 history_size=4"
long="two threads give the serial bits in every one of many short runs"
run() {  # run NAME ARGS...: the test executable under TSan, its log in build/tsan/NAME.log
  local name="$1"
  shift
  local log="$build/$name.log"
  echo "== $name $* (log: $log)"
  local status=0
  local t0=$SECONDS
  "$build/tests/$name" "$@" > "$log" 2>&1 || status=$?
  local races
  races=$(grep -c "WARNING: ThreadSanitizer" "$log" || true)
  echo "   $((SECONDS - t0)) s, exit $status, $races report(s)"
  if [ "$status" -ne 0 ] || [ "$races" -ne 0 ]; then
    grep -A 40 -m 1 "WARNING: ThreadSanitizer" "$log" >&2 || tail -n 40 "$log" >&2
    echo "run_tsan.sh: $name failed (exit $status, $races ThreadSanitizer report(s)); full log: $log" >&2
    exit 1
  fi
}
if [ "${1:-}" = "--quick" ]; then
  run test_simulator "[threads]~$long"
else
  run test_simulator "[threads]"
fi
run test_threading
run test_neighbours
echo "run_tsan.sh: no data race reported"
