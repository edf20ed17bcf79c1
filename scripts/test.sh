#!/usr/bin/env bash
# Install what is missing, build (warnings are errors), run the default tests,
# and prove the installed package works from a separate CMake project.
# `GPIS_TEST_LABEL=slow scripts/test.sh` runs the long suites instead.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
stage_start=$(date +%s)
# Prints how long the stage since the last call took (the CI breakdown in docs/benchmarks.md).
stage_done() { local now; now=$(date +%s); echo "== $1 took $((now - stage_start)) s"; stage_start=$now; }
export GPIS_BUILD_DIR=${GPIS_BUILD_DIR:-build}
echo "== build ($GPIS_BUILD_DIR, Release, -Werror)"
bash scripts/build.sh -DGPIS_WERROR=ON -DGPIS_REQUIRE_MPI=ON -DGPIS_BUILD_TESTS=ON -DGPIS_BUILD_BENCHMARKS=ON \
  -DGPIS_PYTHON=ON > "$GPIS_BUILD_DIR.build.log" 2>&1 || { tail -80 "$GPIS_BUILD_DIR.build.log"; exit 1; }
stage_done build

echo "== tests"
if [[ "${GPIS_TEST_LABEL:-}" == "slow" ]]; then
  (cd "$GPIS_BUILD_DIR" && ctest -L slow --output-on-failure -j1)
else
  (cd "$GPIS_BUILD_DIR" && ctest -LE slow --output-on-failure -j2 --timeout 900)
fi

stage_done ctest
echo "== python (pytest)"
# The module built in $GPIS_BUILD_DIR/python (docs/python.md), with Debian's interpreter (the one
# with numpy); GPIS_EXE is the CLI the agreement tests compare with. pytest's exit code 5 (no
# tests collected) is a failure here.
if [[ -d "$GPIS_BUILD_DIR/python/gpis" ]]; then
  status=0
  build_abs=$(cd "$GPIS_BUILD_DIR" && pwd)
  PYTHONPATH="$build_abs/python" GPIS_EXE="$build_abs/apps/gpis" \
    /usr/bin/python3 -m pytest -q -p no:cacheprovider python/tests || status=$?
  if [[ $status -eq 5 ]]; then echo "pytest: no tests were collected"; exit 1; fi
  if [[ $status -ne 0 ]]; then exit "$status"; fi
else
  echo "python: the module was not built (pybind11-dev/python3-dev missing?)"; exit 1
fi

stage_done pytest
echo "== install and consume"
prefix=$(mktemp -d)
trap 'rm -rf "$prefix"' EXIT
cmake --install "$GPIS_BUILD_DIR" --prefix "$prefix/usr" > /dev/null
cmake -S tests/consumer -B "$prefix/consumer" -DCMAKE_PREFIX_PATH="$prefix/usr" > "$prefix/consumer.log" 2>&1 \
  || { cat "$prefix/consumer.log"; exit 1; }
cmake --build "$prefix/consumer" > /dev/null
"$prefix/consumer/consumer"
echo "consumer: find_package(gpis) project built and ran OK"
stage_done "install and consume"
# The installed Python package (<prefix>/lib/python3/dist-packages/gpis) imports and works.
(cd "$prefix" && PYTHONPATH="$prefix/usr/lib/python3/dist-packages" /usr/bin/python3 -c \
  "import gpis; assert gpis.__file__.startswith('$prefix'); print('python: installed package', gpis.__file__, 'imports OK')")
