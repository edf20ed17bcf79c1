#!/usr/bin/env bash
# Configure and build gpis (Release by default) into ./build (or $GPIS_BUILD_DIR).
# Usage: scripts/build.sh [extra cmake -D options] [--target NAME ...]
#   --target NAME builds only that target (and what it needs); -D options go to the configure step.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${GPIS_BUILD_DIR:-build}
build_type=${GPIS_BUILD_TYPE:-Release}
configure=() targets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --target) targets+=(--target "$2"); shift 2 ;;
    *) configure+=("$1"); shift ;;
  esac
done
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE="$build_type" "${configure[@]}" > "$build_dir.configure.log" 2>&1 \
  || { cat "$build_dir.configure.log"; exit 1; }
cmake --build "$build_dir" -j"$(nproc)" "${targets[@]}"
