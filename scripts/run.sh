#!/usr/bin/env bash
# Install what is missing, build, and run the main job on the bundled default object.
# Extra arguments go to `gpis demo` (see `build/apps/gpis demo --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh > build.log 2>&1 || { tail -50 build.log; exit 1; }
./build/apps/gpis demo "$@"
