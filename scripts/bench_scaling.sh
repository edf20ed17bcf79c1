#!/usr/bin/env bash
# Scaling of the training back ends (issue 3, docs/benchmarks.md "Issue 3"): runs
# build/libgp/bench/bench_scaling once per (back end, n), one process each so the peak
# memory is that run's own, then fits the cost-growth exponent of each back end
# (least squares of log fit time on log n over the sizes >= ~1e4) and draws the
# log-log plot. Writes docs/bench/scaling.jsonl, docs/bench/scaling.json and
# docs/bench/scaling.svg. Run on a quiet machine:
#   scripts/bench_scaling.sh [build dir]      GPIS_SCALING_MAX=1000000 caps n;
#   GPIS_SCALING_REPORT_ONLY=1 redoes the fits and the plot from docs/bench/scaling.jsonl
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
bench="$PWD/$build/libgp/bench/bench_scaling"
max=${GPIS_SCALING_MAX:-1000000}
out=docs/bench/scaling.jsonl
tmp=$(mktemp)
trap 'rm -f "$tmp"' EXIT
only=${GPIS_SCALING_ONLY:-}  # e.g. "dense cg": rerun these back ends, keep the other rows
run() {  # backend n [key=value ...]
  local n=$2
  (( n <= max )) || return 0
  [[ -z $only || " $only " == *" $1 "* ]] || return 0
  echo "== bench_scaling $*" >&2
  "$bench" "$@" | tee -a "$tmp" >&2 || true
}
if [[ -z "${GPIS_SCALING_REPORT_ONLY:-}" ]]; then
# dense: O(n^3) up to 2e4 (3.2 GB); the error of the others against it where it fits.
for n in 1000 3000 10000 20000; do run dense $n; done
# cg (SE kernel, pivoted-Cholesky preconditioner, relative residual 1e-6): explicit matrix;
# n = 20000 is the must-reach comparison with dense in one run (rank 800: the fastest of
# 400/600/800 there). Each run also fits with none / jacobi / pivchol for the iteration counts.
for n in 1000 3000; do run cg $n compare_dense=1; done
run cg 10000 compare_dense=1 rank=800 sweep_max_iter=300
run cg 20000 compare_dense=1 rank=800 sweep_max_iter=200 queries=1000
# sor (m = 1000, farthest-point inducing set); n = 1e5 with 1e5 queries is the must-reach.
for n in 1000 3000; do run sor $n inducing=300 compare_dense=1; done
run sor 10000 compare_dense=1
run sor 100000 queries=100000 variance_queries=1000
run sor 300000 variance_queries=100
# sod (active set of 1000 points)
run sod 10000 compare_dense=1
run sod 100000
# sparse (Wendland C2, about 40 neighbours per row, AMD), 1e3 .. 1e6.
for n in 1000 3000; do run sparse $n compare_dense=1; done
run sparse 10000 compare_dense=1
run sparse 30000
run sparse 100000
run sparse 300000 variance_queries=100
run sparse 1000000 queries=1000 variance_queries=10
if [[ -n $only && -f $out ]]; then  # keep the rows of the other back ends
  python3 - "$out" "$tmp" "$only" <<'PY'
import json, sys
out, new, only = sys.argv[1], sys.argv[2], sys.argv[3].split()
keep = [l for l in open(out) if l.strip() and json.loads(l)["backend"] not in only]
open(new, "a").writelines(keep)
PY
fi
mv "$tmp" "$out"
fi
rm -f "$tmp"
trap - EXIT
python3 - "$out" docs/bench/scaling.json <<'PY'
import json, math, platform, subprocess, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
fits = {}
for b in sorted({r["backend"] for r in rows}):
    pts = [(math.log(r["n"]), math.log(r["fit_s"])) for r in rows
           if r["backend"] == b and r.get("status") == "SUCCESS" and r["n"] >= 9000 and r.get("fit_s", 0) > 0]
    if len(pts) < 2:
        continue
    mx = sum(x for x, _ in pts) / len(pts); my = sum(y for _, y in pts) / len(pts)
    slope = sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x, _ in pts)
    fits[b] = {"exponent": round(slope, 2), "sizes": len(pts)}
cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True, text=True).stdout.strip()
json.dump({"machine": {"cpu": cpu, "cores": subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip(),
                       "kernel": platform.release()},
           "fit_time_exponents_n_ge_9000": fits, "runs": rows}, open(sys.argv[2], "w"), indent=1)
print(json.dumps(fits))
# Data files for the plot: n, fit_s, peak_memory_gb per back end.
for b in {r["backend"] for r in rows}:
    with open("/tmp/gpis_scaling_%s.dat" % b, "w") as f:
        for r in sorted((r for r in rows if r["backend"] == b and r.get("status") == "SUCCESS"), key=lambda r: r["n"]):
            f.write("%d %g %g %g\n" % (r["n"], r["fit_s"], r["predict_mean_s"] / r["predict_mean_queries"] * 1e4, r["peak_memory_gb"]))
PY
if command -v gnuplot > /dev/null; then
  plots=""
  mem=""
  for b in dense cg sor sod sparse; do
    f=/tmp/gpis_scaling_$b.dat
    [[ -s $f ]] || continue
    plots+="${plots:+, }'$f' using 1:2 with linespoints lw 2 title '$b'"
    mem+="${mem:+, }'$f' using 1:4 with linespoints lw 2 title '$b'"
  done
  gnuplot <<GP
set terminal svg enhanced font 'Sans,11' size 1000,420
set output 'docs/bench/scaling.svg.tmp'
set multiplot layout 1,2 title 'gpis training back ends on torus surface data (bench\_scaling)'
set logscale xy
set grid
set key top left
set xlabel 'n (observations)'
set ylabel 'fit time (s)'
plot $plots
set ylabel 'peak memory (GB)'
plot $mem
unset multiplot
GP
  mv docs/bench/scaling.svg.tmp docs/bench/scaling.svg
fi
rm -f /tmp/gpis_scaling_*.dat
echo "wrote $out, docs/bench/scaling.json, docs/bench/scaling.svg"
