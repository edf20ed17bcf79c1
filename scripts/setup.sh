#!/usr/bin/env bash
# Install the Debian 12 packages gpis needs to build and test.
# Idempotent: installs nothing when every package is present; runs
# `apt-get update` first only when something must be installed.
# Usage: scripts/setup.sh [--tool] [--bench] [--fuzz]
#   --tool   only what the gpis tool needs (scripts/run.sh): no Catch2, MPI or Python
#   --bench  the benchmark-only references (python3-sklearn, python3-numpy: in the default list)
#   --fuzz   clang and its libFuzzer/sanitizer runtimes for scripts/fuzz.sh
set -euo pipefail

# The gpis tool and its libraries (CHOLMOD for the sparse back end, gnuplot for --plot).
tool_packages=(
  build-essential cmake pkg-config
  libeigen3-dev libopenblas-dev liblapacke-dev
  libsuitesparse-dev libnlopt-cxx-dev
  libqhull-dev libcli11-dev nlohmann-json3-dev libnanoflann-dev
  gnuplot-nox
)
# The tests, `gpis batch` over MPI, and the Python module with its tests.
test_packages=(
  catch2
  libopenmpi-dev openmpi-bin
  pybind11-dev python3-dev python3-numpy python3-pytest python3-sklearn
)
packages=("${tool_packages[@]}" "${test_packages[@]}")
for flag in "$@"; do
  case "$flag" in
    --tool) packages=("${tool_packages[@]}") ;;
    --bench) ;;
    --fuzz) packages+=(clang-14 libclang-rt-14-dev libomp-14-dev python3) ;;
    *) echo "setup: unknown flag $flag (expected --tool, --bench or --fuzz)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
echo "setup: installing ${missing[*]}"
$SUDO apt-get update -q
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
