#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer (+ LeakSanitizer) run of the
# default test suite: Debug build (assertions on; -O1 so Eigen code finishes in
# reasonable time) with GPIS_SANITIZE=ON in build-asan, then ctest -LE slow.
# Any sanitizer report aborts the test that triggered it, so ctest fails.
# Usage: scripts/sanitize.sh [extra ctest arguments]   (GPIS_ASAN_BUILD overrides the directory)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${GPIS_ASAN_BUILD:-build-asan}
start=$(date +%s)
echo "== sanitize: build ($build, Debug -O1, GPIS_SANITIZE=ON)"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-g -O1" \
  -DGPIS_SANITIZE=ON -DGPIS_BUILD_BENCHMARKS=OFF > "$build.configure.log" 2>&1 \
  || { cat "$build.configure.log"; exit 1; }
cmake --build "$build" -j"$(nproc)" > "$build.build.log" 2>&1 || { tail -80 "$build.build.log"; exit 1; }
built=$(date +%s)
echo "== sanitize: tests (ctest -LE slow)"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
status=0
(cd "$build" && ctest -LE slow --output-on-failure -j"$(nproc)" --timeout 1800 "$@") || status=$?
end=$(date +%s)
echo "sanitize: build $((built - start)) s, tests $((end - built)) s, total $((end - start)) s, status $status"
exit "$status"
