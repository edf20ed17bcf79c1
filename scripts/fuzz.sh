#!/usr/bin/env bash
# Build the libFuzzer targets in the shared sanitizer build (scripts/sanitizer_build.sh: clang,
# build-asan, the build scripts/sanitize.sh tests; already built there, nothing is rebuilt) and
# run each for N seconds (default 60), one job each, GPIS_FUZZ_JOBS (default nproc) targets at a time.
# Usage: scripts/fuzz.sh [seconds] [target ...]
#   GPIS_ASAN_BUILD   build directory        (default <repo>/build-asan; GPIS_FUZZ_BUILD, the older name, too)
#   GPIS_FUZZ_CORPUS  working corpora root   (default <build>/corpus; seeds from tests/fuzz/make_seeds.py)
#   GPIS_ASAN_SNAPSHOT=1  fuzz the committed tree (HEAD checked out into <build>/src), not the
#                     working tree (useful while uncommitted work elsewhere does not build)
#   GPIS_FUZZ_NO_BUILD=1  run the targets already built in <build> (several runs side by side)
# A crash stops the script with a non-zero status; the crash input is left in
# <build>/artifacts/<target>/ (copy it to tests/fuzz/regressions/<target>/).
# Needs clang-14 and libclang-rt-14-dev (scripts/setup.sh --fuzz, run by the build), and python3.
# CI: scripts/fuzz.sh 40 (every target 40 s).
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)
seconds=${1:-60}
shift || true
build=${GPIS_ASAN_BUILD:-${GPIS_FUZZ_BUILD:-$repo/build-asan}}
mkdir -p "$build"
build=$(cd "$build" && pwd)
corpus_root=${GPIS_FUZZ_CORPUS:-$build/corpus}
all_targets=(fuzz_csv_training fuzz_csv_points fuzz_model_json fuzz_text_grid fuzz_npy fuzz_point_cloud fuzz_mesh
             fuzz_grasp_json fuzz_manifest fuzz_batch_results fuzz_wrench_set)
targets=("$@")
if [[ ${#targets[@]} -eq 0 ]]; then targets=("${all_targets[@]}"); fi

source_dir=$repo
if [[ "${GPIS_FUZZ_SNAPSHOT:-0}" == 1 ]]; then export GPIS_ASAN_SNAPSHOT=1; fi  # the older name
if [[ "${GPIS_ASAN_SNAPSHOT:-0}" == 1 ]]; then source_dir=$build/src; fi
if [[ "${GPIS_FUZZ_NO_BUILD:-0}" != 1 ]]; then
  GPIS_ASAN_BUILD=$build bash "$repo/scripts/sanitizer_build.sh" "${targets[@]}" > /dev/null
fi
command -v python3 >/dev/null || { echo "fuzz: python3 is needed for tests/fuzz/make_seeds.py" >&2; exit 1; }
python3 "$source_dir/tests/fuzz/make_seeds.py" "$build/seeds"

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
