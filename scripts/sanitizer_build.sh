#!/usr/bin/env bash
# The one sanitizer build that scripts/sanitize.sh (the test suite) and scripts/fuzz.sh (the
# libFuzzer targets) share: clang-14, Debug with -O1 -g1 (assertions on; -O1 so Eigen code
# finishes in reasonable time; -g1, line tables only: file:line in the sanitizer's stack traces),
# GPIS_SANITIZE=ON and GPIS_FUZZ=ON (every target compiled with
# -fsanitize=fuzzer-no-link,address,undefined; the fuzz targets link -fsanitize=fuzzer). The
# libraries are compiled once for both, which is most of the build (docs/benchmarks.md, issue 19).
# Usage: scripts/sanitizer_build.sh [target ...]   (no target: everything, tests and fuzzers)
#   GPIS_ASAN_BUILD     build directory              (default <repo>/build-asan)
#   GPIS_JOBS           parallel build jobs          (default nproc)
#   GPIS_ASAN_SNAPSHOT=1  build the committed tree (HEAD checked out into <build>/src), not the
#                       working tree (while uncommitted work elsewhere in the tree does not build)
# Installs what is missing first (scripts/setup.sh --fuzz: clang-14 and its sanitizer runtimes).
# Prints the build directory's absolute path as its last line.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)
bash scripts/setup.sh --fuzz >&2
build=${GPIS_ASAN_BUILD:-$repo/build-asan}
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
  echo "== sanitizer build: the committed tree $(git -C "$repo" rev-parse --short HEAD)" >&2
fi
# A cache made from another source folder (snapshot vs working tree), or by another compiler (an
# older gcc sanitizer build), cannot be reused.
if [[ -f "$build/CMakeCache.txt" ]] && { ! grep -qx "CMAKE_HOME_DIRECTORY:INTERNAL=$source_dir" "$build/CMakeCache.txt" ||
                                          ! grep -q "^CMAKE_CXX_COMPILER:.*clang" "$build/CMakeCache.txt"; }; then
  rm -rf "$build/CMakeCache.txt" "$build/CMakeFiles"
fi
cmake -S "$source_dir" -B "$build" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-g1 -O1" \
  -DCMAKE_C_COMPILER="${CC:-clang-14}" -DCMAKE_CXX_COMPILER="${CXX:-clang++-14}" \
  -DGPIS_SANITIZE=ON -DGPIS_FUZZ=ON -DGPIS_BUILD_BENCHMARKS=OFF > "$build/sanitize.configure.log" 2>&1 \
  || { cat "$build/sanitize.configure.log" >&2; exit 1; }
targets=()
for t in "$@"; do targets+=(--target "$t"); done
cmake --build "$build" -j"$jobs" "${targets[@]}" > "$build/sanitize.build.log" 2>&1 \
  || { tail -80 "$build/sanitize.build.log" >&2; exit 1; }
echo "$build"
