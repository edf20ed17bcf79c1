#!/usr/bin/env bash
# Throughput of `gpis batch` with 1 and 2 threads and 1 and 2 MPI ranks, per-item costs, and the
# model of a Dex-Net-scale run built from them (docs/benchmarks.md, "Batch"). Writes
# docs/bench/batch.json. Run on a quiet machine: scripts/bench_batch.sh [build dir]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
gpis="$PWD/$build/apps/gpis"
manifest="$PWD/libpipeline/bench/batch_manifest.json"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
reps=${GPIS_BENCH_REPEATS:-3}
run() {  # name, rep, command...: the summary JSON of one run
  local name=$1 rep=$2; shift 2
  echo "== $name (run $rep of $reps)" >&2
  "$@" "$manifest" --out "$work/$name.jsonl" --overwrite --quiet --json > "$work/$name.$rep.summary.json"
}
mpi=(mpirun --allow-run-as-root --oversubscribe)
for rep in $(seq 1 "$reps"); do  # interleaved, so a slow spell of the machine hits every variant
  run threads1 "$rep" "$gpis" batch --threads 1
  run threads2 "$rep" "$gpis" batch --threads 2
  run ranks1 "$rep" "${mpi[@]}" -np 1 "$gpis" batch
  run ranks2 "$rep" "${mpi[@]}" -np 2 "$gpis" batch
done
python3 - "$work" docs/bench/batch.json "$reps" <<'PY'
import json, os, platform, sys
work, out, reps = sys.argv[1], sys.argv[2], int(sys.argv[3])
def summary(n):  # the fastest of the repeats (the least disturbed)
    runs = [json.load(open(os.path.join(work, "%s.%d.summary.json" % (n, r)))) for r in range(1, reps + 1)]
    best = min(runs, key=lambda r: r["seconds"])
    best["all_seconds"] = [r["seconds"] for r in runs]
    return best
def lines(n): return [json.loads(l) for l in open(os.path.join(work, n + ".jsonl"))]
def strip(o):
    if isinstance(o, dict): return {k: strip(v) for k, v in o.items() if not k.endswith("_seconds")}
    if isinstance(o, list): return [strip(v) for v in o]
    return o
runs = {n: summary(n) for n in ["threads1", "threads2", "ranks1", "ranks2"]}
reference = [strip(l) for l in lines("threads1")]
identical = {n: [strip(l) for l in lines(n)] == reference for n in runs}
# Per-item costs from the last single-thread run (each object's fit is reported on each of its lines).
one = lines("threads1")
fits = {l["object_id"]: l["fit_seconds"] for l in one if l["outcome"] == "done"}
grasp_costs = [l["analytic_seconds"] + l["monte_carlo_seconds"] for l in one if l["outcome"] == "done"]
fit_mean = sum(fits.values()) / len(fits)
grasp_mean = sum(grasp_costs) / len(grasp_costs)
wall1 = json.load(open(os.path.join(work, "threads1.%d.summary.json" % reps)))["seconds"]  # the run the lines are from
overhead = (wall1 - sum(fits.values()) - sum(grasp_costs)) / len(one)
# Dex-Net 1.0 scale: 10^4 objects x 250 grasps, each object fitted once.
objects, grasps = 10_000, 250
cpu_seconds = objects * (fit_mean + grasps * (grasp_mean + overhead))
efficiency = runs["threads2"]["items_per_second"] / (2 * runs["threads1"]["items_per_second"])
model = {"objects": objects, "grasps_per_object": grasps, "cpu_core_seconds": cpu_seconds,
         "parallel_efficiency_measured_at_2": efficiency,
         "hours_on_2_cores": cpu_seconds / (2 * efficiency) / 3600,
         "hours_on_1500_cores": cpu_seconds / (1500 * efficiency) / 3600}
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
result = {"machine": {"cpu": cpu, "cores": os.cpu_count(), "kernel": platform.release()},
          "manifest": "libpipeline/bench/batch_manifest.json", "items": runs["threads1"]["items"],
          "repeats": reps, "runs": {n: {"seconds": r["seconds"], "all_seconds": r["all_seconds"], "items_per_second": r["items_per_second"], "threads": r["threads"],
                       "ranks": r["ranks"], "identical_to_threads1": identical[n]} for n, r in runs.items()},
          "speedup_threads2": runs["threads2"]["items_per_second"] / runs["threads1"]["items_per_second"],
          "speedup_ranks2": runs["ranks2"]["items_per_second"] / runs["ranks1"]["items_per_second"],
          "per_item": {"fit_seconds_per_object": fit_mean, "grasp_seconds": grasp_mean, "overhead_seconds": overhead},
          "dexnet_model": model}
tmp = out + ".tmp"
json.dump(result, open(tmp, "w"), indent=2)
os.replace(tmp, out)
print(json.dumps(result, indent=2))
PY
