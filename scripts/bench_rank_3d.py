#!/usr/bin/env python3
"""Benchmark of the 3-D ranking as a user runs it (issue 17): `gpis rank --by pfc` of generated
parallel-jaw candidates, end to end through the CLI (fit, candidate generation, screen, full
evaluation, the best one's report), medians of --reps runs.

    scripts/bench_rank_3d.py [--gpis BUILD/apps/gpis] [--reps 3] [--candidates 1000]
                             [--rank-args "--screen 0"] [--out FILE.json]
                             OBJECT[=CSV] [OBJECT[=CSV] ...]

A bare OBJECT is `gpis rank --object OBJECT` (its default 4 depth views); OBJECT=CSV is
`gpis rank --data CSV` (e.g. one depth view from `gpis render --source depth --views 1`).

Per run: wall seconds and peak RSS (from wait4), and from the JSON the fit and ranking seconds,
the observations, how many candidates were evaluated fully, and the best candidate's P(force
closure) on the ranking's draws and in its own report (--reports 1). Writes JSON (stdout, or
--out)."""
import argparse
import json
import os
import statistics
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_grasp_3d  # noqa: E402  (run: wall seconds and peak RSS; write_json)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sources", nargs="+", help="OBJECT (bundled views) or OBJECT=CSV (gpis rank --data)")
    ap.add_argument("--gpis", default="build/apps/gpis")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--candidates", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rank-args", default="", help="more options for every `gpis rank` (one string, split on spaces)")
    ap.add_argument("--out")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for item in a.sources:
            source = bench_grasp_3d.rank_source(item)[2]
            out = os.path.join(tmp, "rank.json")
            runs = []
            for _ in range(a.reps):
                cmd = [a.gpis, "rank", *source, "--candidates", str(a.candidates), "--by", "pfc", "--reports", "1",
                       "--seed", str(a.seed), "--out", out, *a.rank_args.split()]
                wall, peak_mb = bench_grasp_3d.run(cmd)
                with open(out) as f:
                    j = json.load(f)
                best = j["ranking"][0] if j["ranking"] else None
                runs.append({"wall_seconds": wall, "peak_mb": peak_mb, "fit_seconds": j.get("fit_seconds"),
                             "rank_seconds": j.get("rank_seconds"), "observations": j["fit"]["observations"],
                             "candidates": j["candidates"], "failed": j.get("failed"),
                             "fully_evaluated": j.get("screen", {}).get("fully_evaluated", j["candidates"]),
                             "best": None if best is None else {
                                 "index": best["index"], "p_force_closure_ranking": best.get("mc_p_force_closure"),
                                 "screen_p_force_closure": best.get("screen_p_force_closure"),
                                 "p_force_closure_report": j["reports"][0]["monte_carlo"]["p_force_closure"]
                                 if j.get("reports") else None}})
                print(f"{item}: {wall:.1f} s, {peak_mb:.0f} MB, best {runs[-1]['best']}", file=sys.stderr)
            rows.append({"source": item, "runs": runs,
                         "median_wall_seconds": statistics.median(r["wall_seconds"] for r in runs),
                         "median_rank_seconds": statistics.median(r["rank_seconds"] for r in runs),
                         "max_peak_mb": max(r["peak_mb"] for r in runs)})
    bench_grasp_3d.write_json({"command": " ".join(sys.argv), "gpis": a.gpis, "rows": rows}, a.out)


if __name__ == "__main__":
    main()
