#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer (+ LeakSanitizer) run of the
# default test suite: Debug build (assertions on; -O1 so Eigen code finishes in
# reasonable time; -g1, line tables only: file:line in the sanitizer's stack traces at a
# fraction of full debug information's compile and link time) with GPIS_SANITIZE=ON in build-asan, then ctest -LE slow.
# Any sanitizer report aborts the test that triggered it, so ctest fails.
# Works in a fresh clone: installs what is missing first (scripts/setup.sh, idempotent).
# Usage: scripts/sanitize.sh [extra ctest arguments]
#   GPIS_ASAN_BUILD  build directory             (default build-asan)
#   GPIS_JOBS        parallel build and test jobs (default nproc)
#   GPIS_ASAN_SNAPSHOT=1  test the committed tree (HEAD checked out into <build>/src), not the
#                    working tree (while uncommitted work elsewhere in the tree does not build)
# The build and the test times are printed separately on the last line.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)
bash scripts/setup.sh
build=${GPIS_ASAN_BUILD:-build-asan}
jobs=${GPIS_JOBS:-$(nproc)}
mkdir -p "$build"
build=$(cd "$build" && pwd)
source_dir=$repo
if [[ "${GPIS_ASAN_SNAPSHOT:-0}" == 1 ]]; then
  source_dir=$build/src
  # HEAD's files through a private index: only the files that changed since the last snapshot are
  # rewritten (git archive would give every file a new time stamp and force a full rebuild)
  mkdir -p "$source_dir"
  GIT_INDEX_FILE="$build/src.index" git -C "$repo" --work-tree="$source_dir" read-tree --reset -u HEAD
  # the tests read optional seed data from <source>/../shared; point it at the repository's
  if [[ -d "$repo/../shared" ]]; then ln -sfn "$(cd "$repo/../shared" && pwd)" "$build/shared"; fi
  echo "== sanitize: testing the committed tree $(git -C "$repo" rev-parse --short HEAD)"
fi
# a cache made from another source folder (snapshot vs working tree) cannot be reused
if [[ -f "$build/CMakeCache.txt" ]] && ! grep -qx "CMAKE_HOME_DIRECTORY:INTERNAL=$source_dir" "$build/CMakeCache.txt"; then
  rm -rf "$build/CMakeCache.txt" "$build/CMakeFiles"
fi
start=$(date +%s)
echo "== sanitize: build ($build, Debug -O1, GPIS_SANITIZE=ON, -j$jobs)"
cmake -S "$source_dir" -B "$build" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-g1 -O1" \
  -DGPIS_SANITIZE=ON -DGPIS_BUILD_BENCHMARKS=OFF > "$build/sanitize.configure.log" 2>&1 \
  || { cat "$build/sanitize.configure.log"; exit 1; }
cmake --build "$build" -j"$jobs" > "$build/sanitize.build.log" 2>&1 || { tail -80 "$build/sanitize.build.log"; exit 1; }
built=$(date +%s)
echo "== sanitize: tests (ctest -LE slow, -j$jobs)"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
status=0
(cd "$build" && ctest -LE slow --output-on-failure -j"$jobs" --timeout 1800 "$@") || status=$?
end=$(date +%s)
echo "sanitize: build $((built - start)) s, tests $((end - built)) s, total $((end - start)) s, status $status"
exit "$status"
