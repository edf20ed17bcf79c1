#!/usr/bin/env bash
# Install what is missing, build, and run the main job on the bundled default object:
# `gpis grasp` on the marker with its default antipodal grasp. It fits the GPIS,
# computes the contact and normal distributions, the centre of mass, Q(g-bar), the
# bounds b and b_loc and 1000 Monte Carlo shapes, and writes out/marker_grasp.{json,png}.
# Extra arguments go to `gpis grasp` (see `build/apps/gpis grasp --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh > build.log 2>&1 || { tail -50 build.log; exit 1; }
mkdir -p out
./build/apps/gpis grasp --object marker --out out/marker_grasp.json --plot out/marker_grasp.png "$@"
