#!/usr/bin/env bash
# Run the benchmark programs of issue 2 and save their JSON under docs/bench/.
# Benchmarks are not tests: run them on a quiet machine. Usage: scripts/bench.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --bench
bash scripts/build.sh -DGPIS_BUILD_BENCHMARKS=ON -DGPIS_PYTHON=ON > build.log 2>&1 || { tail -50 build.log; exit 1; }
mkdir -p docs/bench
b=build/libgp/bench
"$b/bench_dense_fit" 4000 > docs/bench/dense_fit.json
"$b/bench_lml" /tmp/gpis_multistart_n1000.csv > docs/bench/lml_multistart.json
/usr/bin/python3 libgp/bench/sklearn_multistart.py /tmp/gpis_multistart_n1000.csv > docs/bench/sklearn_multistart.json
echo "wrote docs/bench/{dense_fit,lml_multistart,sklearn_multistart}.json"
