#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer (+ LeakSanitizer) run of the default test suite:
# the sanitizer build of scripts/sanitizer_build.sh (clang-14, Debug -O1 -g1, the build the fuzz
# targets share), then ctest -LE "slow|heavy" (the [heavy] tests run in the default Release run only). Any sanitizer report aborts the test that triggered it, so
# ctest fails. Works in a fresh clone: installs what is missing first (idempotent).
# Usage: scripts/sanitize.sh [extra ctest arguments]
#   GPIS_ASAN_BUILD  build directory             (default build-asan)
#   GPIS_JOBS        parallel build and test jobs (default nproc)
#   GPIS_ASAN_SNAPSHOT=1  test the committed tree (HEAD checked out into <build>/src), not the
#                    working tree (while uncommitted work elsewhere in the tree does not build)
# The build and the test times are printed separately on the last line.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${GPIS_JOBS:-$(nproc)}
start=$(date +%s)
echo "== sanitize: build (clang-14, Debug -O1 -g1, ASan + UBSan + fuzzer coverage, -j$jobs)"
build=$(bash scripts/sanitizer_build.sh | tail -n 1)
built=$(date +%s)
echo "== sanitize: tests ($build, ctest -LE 'slow|heavy', -j$jobs)"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
status=0
(cd "$build" && ctest -LE "slow|heavy" --output-on-failure -j"$jobs" --timeout 1800 "$@") || status=$?
end=$(date +%s)
echo "sanitize: build $((built - start)) s, tests $((end - built)) s, total $((end - start)) s, status $status"
exit "$status"
