#!/usr/bin/env bash
# Build the libFuzzer targets with clang (build-fuzz) and run each for N
# seconds (default 60), one job each, GPIS_FUZZ_JOBS (default nproc) targets at a time.
# Usage: scripts/fuzz.sh [seconds] [target ...]
#   GPIS_FUZZ_BUILD   build directory        (default <repo>/build-fuzz)
#   GPIS_FUZZ_CORPUS  working corpora root   (default <build>/corpus; seeds from tests/fuzz/make_seeds.py)
#   GPIS_FUZZ_SNAPSHOT=1  fuzz the committed tree (HEAD checked out into <build>/src), not the
#                     working tree (useful while uncommitted work elsewhere does not build)
#   GPIS_FUZZ_NO_BUILD=1  run the targets already built in <build> (several runs side by side)
# A crash stops the script with a non-zero status; the crash input is left in
# <build>/artifacts/<target>/ (copy it to tests/fuzz/regressions/<target>/).
# Needs clang-14 and libclang-rt-14-dev: runs scripts/setup.sh --fuzz first (idempotent), and python3.
# CI: scripts/fuzz.sh 60 (every target 60 s).
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)
seconds=${1:-60}
shift || true
build=${GPIS_FUZZ_BUILD:-$repo/build-fuzz}
mkdir -p "$build"
build=$(cd "$build" && pwd)
corpus_root=${GPIS_FUZZ_CORPUS:-$build/corpus}
all_targets=(fuzz_csv_training fuzz_csv_points fuzz_model_json fuzz_text_grid fuzz_npy fuzz_point_cloud fuzz_mesh
             fuzz_grasp_json fuzz_manifest fuzz_batch_results fuzz_wrench_set)
targets=("$@")
if [[ ${#targets[@]} -eq 0 ]]; then targets=("${all_targets[@]}"); fi

source_dir=$repo
if [[ "${GPIS_FUZZ_NO_BUILD:-0}" == 1 ]]; then
  :
elif [[ "${GPIS_FUZZ_SNAPSHOT:-0}" == 1 ]]; then
  source_dir=$build/src
  # HEAD's files through a private index: only the files that changed since the last snapshot are
  # rewritten (git archive would give every file a new time stamp and force a full rebuild)
  mkdir -p "$source_dir"
  GIT_INDEX_FILE="$build/src.index" git -C "$repo" --work-tree="$source_dir" read-tree --reset -u HEAD
  echo "fuzz: building the committed tree $(git -C "$repo" rev-parse --short HEAD)"
fi

if [[ "${GPIS_FUZZ_NO_BUILD:-0}" != 1 ]]; then
  bash "$repo/scripts/setup.sh" --fuzz   # idempotent: installs only what is missing
  command -v python3 >/dev/null || { echo "fuzz: python3 is needed for tests/fuzz/make_seeds.py" >&2; exit 1; }
  # a cache made from another source folder (snapshot vs working tree) cannot be reused
  if [[ -f "$build/CMakeCache.txt" ]] && ! grep -qx "CMAKE_HOME_DIRECTORY:INTERNAL=$source_dir" "$build/CMakeCache.txt"; then
    rm -rf "$build/CMakeCache.txt" "$build/CMakeFiles"
  fi
  CXX=${CXX:-clang++-14}
  CC=${CC:-clang-14}
  cmake -S "$source_dir" -B "$build" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-g1 -O1" \
    -DCMAKE_C_COMPILER="$CC" -DCMAKE_CXX_COMPILER="$CXX" \
    -DGPIS_FUZZ=ON -DGPIS_BUILD_TESTS=OFF -DGPIS_BUILD_BENCHMARKS=OFF >/dev/null
  cmake --build "$build" --target "${targets[@]}" -j"$(nproc)"
  python3 "$source_dir/tests/fuzz/make_seeds.py" "$build/seeds"
fi

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
# The targets run side by side, GPIS_FUZZ_JOBS at a time (default: one per core); each still gets
# its full N seconds on a core of its own. A crash in any of them fails the script. (Counted before
# OMP_NUM_THREADS=1 below: GNU nproc honours OMP_NUM_THREADS and would say 1.)
jobs=${GPIS_FUZZ_JOBS:-$(nproc)}
export OMP_NUM_THREADS=1
run_target() {
  local t=$1 corpus="$corpus_root/$1" artifacts="$build/artifacts/$1" status
  mkdir -p "$corpus" "$artifacts"
  set +e  # keep the fuzzer's status
  "$build/tests/fuzz/$t" -max_total_time="$seconds" -max_len=8192 \
    -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 -print_final_stats=1 \
    -artifact_prefix="$artifacts/" "$corpus" "$build/seeds/$t" > "$build/$t.log" 2>&1
  status=$?
  set -e
  { echo "fuzz: $t for ${seconds}s (corpus $corpus): status $status"
    grep -E "^#|stat::|ERROR|SUMMARY|Done" "$build/$t.log" | tail -n 12; } > "$build/$t.summary"
  return "$status"
}
declare -A pid_of=()
failed=()
reap() {  # waits for one finished target; prints its summary
  local done_pid t status=0
  wait -n -p done_pid || status=$?
  for t in "${!pid_of[@]}"; do
    if [[ ${pid_of[$t]} == "$done_pid" ]]; then
      cat "$build/$t.summary"
      [[ $status -ne 0 ]] && failed+=("$t (status $status; inputs in $build/artifacts/$t)")
      unset "pid_of[$t]"
    fi
  done
}
for t in "${targets[@]}"; do
  while [[ ${#pid_of[@]} -ge $jobs ]]; do reap; done
  run_target "$t" &
  pid_of[$t]=$!
done
while [[ ${#pid_of[@]} -gt 0 ]]; do reap; done
if [[ ${#failed[@]} -gt 0 ]]; then
  printf 'fuzz: FAILED: %s\n' "${failed[@]}" >&2
  exit 1
fi
echo "fuzz: all ${#targets[@]} targets ran ${seconds}s with no crash (${jobs} at a time)"
