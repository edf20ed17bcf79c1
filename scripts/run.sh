#!/usr/bin/env bash
# Install what is missing, build the gpis tool (only it: no tests, no benchmarks), and run the
# main job on the bundled default object: `gpis grasp` on the marker with its default antipodal
# grasp. It fits the GPIS, computes the contact and normal distributions, the centre of mass,
# Q(g-bar), the bounds b and b_loc and 1000 Monte Carlo shapes, prints the summary, and writes
# out/marker_grasp.json (the report) and out/marker_grasp.png (the picture).
# Extra arguments go to `gpis grasp` (see `build/apps/gpis grasp --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
bash scripts/setup.sh --tool
export GPIS_BUILD_DIR=${GPIS_BUILD_DIR:-build}
echo "== build the gpis tool ($GPIS_BUILD_DIR/apps/gpis; log in $GPIS_BUILD_DIR.build.log)"
# Tests, benchmarks and the Python module are off here (their packages may not be installed yet);
# scripts/test.sh turns them on in the same build folder and reuses what was compiled.
bash scripts/build.sh -DGPIS_BUILD_TESTS=OFF -DGPIS_BUILD_BENCHMARKS=OFF -DGPIS_PYTHON=OFF --target gpis > "$GPIS_BUILD_DIR.build.log" 2>&1 || { tail -50 "$GPIS_BUILD_DIR.build.log"; exit 1; }
mkdir -p out
echo "== gpis grasp --object marker --out out/marker_grasp.json --plot out/marker_grasp.png $*"
"./$GPIS_BUILD_DIR/apps/gpis" grasp --object marker --out out/marker_grasp.json --plot out/marker_grasp.png "$@"
echo "== done in $(( $(date +%s) - start )) s"
