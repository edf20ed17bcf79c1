#!/usr/bin/env python3
"""Benchmark of the 3-D main job as a user runs it (issue 16): `gpis grasp` on each bundled 3-D
object and on a simulated depth view, end to end through the CLI, medians of --reps runs.

    scripts/bench_grasp_3d.py [--gpis BUILD/apps/gpis] [--reps 3] [--samples 0,1000] [--views 0]
                              [--depth-rays 200] [--depth-object mug] [--depth-min-rows 0]
                              [--depth-samples 0] [--depth-reps 3] [--out FILE.json]

--views 0,4 runs each bundled object as the occluded TSDF grid (0) and seen by 4 depth cameras.
--depth-object sphere,box,... renders one depth view of each (`gpis render --source depth`), its
image widened by 10 rays at a time until it has --depth-min-rows rows (the issue's 2e4), and runs
`gpis grasp --data` on it with each of --depth-samples.

Per run: wall seconds and peak RSS (from wait4), and from the report the fit, analytic and Monte
Carlo seconds, the fit's back end, and per line P(miss), c̄, E|c - c̄|, the points and the fine
step. Writes JSON (stdout, or --out)."""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

OBJECTS = ["sphere", "box", "cylinder", "mug", "dumbbell"]
# x of the exact first contacts of the default jaw (along x through (0.5, 0.5, 0.5), from both
# sides), from `gpis objects` closed forms; the mug's handle side (0.715) by bisection on its SDF.
TRUE_CONTACT_X = {"sphere": (0.3, 0.7), "box": (0.3, 0.7), "cylinder": (0.38, 0.62), "dumbbell": (0.16, 0.84),
                  "mug": (0.38, 0.715)}


def run(cmd):
    """Wall seconds and peak RSS (MB) of one child process."""
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.monotonic() - t0
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"bench_grasp_3d: {' '.join(cmd)} failed: {err.strip()}")
    return wall, usage.ru_maxrss / 1024.0


def grasp_row(gpis, source, samples, reps, tmp, truth_of=None):
    runs = []
    for r in range(reps):
        report = os.path.join(tmp, f"report_{r}.json")
        wall, rss = run([gpis, "grasp", *source, "--samples", str(samples), "--out", report])
        with open(report) as f:
            j = json.load(f)
        runs.append((wall, rss, j))
    med = lambda xs: statistics.median(xs)
    j = runs[0][2]
    lines = []
    for l in j["lines"]:
        rf = l.get("refinement") or {}
        lines.append({"p_miss": l["p_miss"], "expected_contact": l.get("expected_contact"),
                      "contact_deviation": l.get("contact_deviation"), "points": len(l["t"]),
                      "fine_step": rf.get("fine_step")})
    row = {"source": " ".join(source), "samples": samples, "reps": reps,
           "wall_seconds": med([w for w, _, _ in runs]), "wall_runs": [w for w, _, _ in runs],
           "peak_rss_mb": max(m for _, m, _ in runs),
           "fit_seconds": med([x["fit_seconds"] for _, _, x in runs]),
           "analytic_seconds": med([x["analytic_seconds"] for _, _, x in runs]),
           "monte_carlo_seconds": med([x.get("monte_carlo_seconds", 0.0) for _, _, x in runs]),
           "solver": j["fit"]["solver"], "kernel": j["fit"]["kernel"], "observations": j["fit"]["observations"],
           "observed_as": j["fit"].get("observed_as"), "prior_mean": j["fit"].get("prior_mean"),
           "status": j["status"], "expected_quality": j["expected_quality"],
           "force_closure": j.get("force_closure"), "lines": lines}
    truth = TRUE_CONTACT_X.get(truth_of or (source[1] if source[0] == "--object" else None))
    if truth:
        for l, x in zip(lines, truth):
            if x is None:
                continue
            l["true_contact_x"] = x
            if l["expected_contact"] is not None:
                l["error_mm"] = 1000.0 * abs(l["expected_contact"][0] - x)
    if "monte_carlo" in j:
        row["p_force_closure"] = j["monte_carlo"]["p_force_closure"]
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--gpis", default="build/apps/gpis")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--samples", default="0,1000")
    ap.add_argument("--objects", default=",".join(OBJECTS))
    ap.add_argument("--views", default="0", help="comma-separated --views values per object (0: the TSDF grid)")
    ap.add_argument("--depth-rays", type=int, default=200, help="image width of the depth view (0: none)")
    ap.add_argument("--depth-object", default="mug", help="comma-separated bundled objects")
    ap.add_argument("--depth-min-rows", type=int, default=0)
    ap.add_argument("--depth-samples", default="0")
    ap.add_argument("--depth-reps", type=int, default=3)
    ap.add_argument("--out")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.objects.split(","):
            for v in (int(x) for x in a.views.split(",")):
                for s in (int(x) for x in a.samples.split(",")):
                    source = ["--object", name] + (["--views", str(v)] if v > 0 else [])
                    rows.append(grasp_row(a.gpis, source, s, a.reps, tmp))
                    print(f"{name} views {v} samples {s}: {rows[-1]['wall_seconds']:.2f} s", file=sys.stderr)
        if a.depth_rays > 0:
            for name in a.depth_object.split(","):
                csv = os.path.join(tmp, f"depth_{name}.csv")
                rays = a.depth_rays
                while True:
                    subprocess.run([a.gpis, "render", "--object", name, "--source", "depth", "--rays", str(rays),
                                    "--out", csv], check=True, stdout=subprocess.DEVNULL)
                    with open(csv) as f:
                        rows_in = sum(1 for line in f if line[:1] not in "#x")
                    if rows_in >= a.depth_min_rows:
                        break
                    rays += 10
                for s in (int(x) for x in a.depth_samples.split(",")):
                    rows.append(grasp_row(a.gpis, ["--data", csv], s, a.depth_reps, tmp, truth_of=name))
                    rows[-1]["source"] = f"depth view of {name}, --rays {rays} ({rows_in} rows)"
                    print(f"depth view of {name} samples {s}: {rows[-1]['wall_seconds']:.2f} s", file=sys.stderr)
    out = {"command": " ".join(sys.argv), "gpis": a.gpis, "nproc": os.cpu_count(),
           "load_average_at_end": os.getloadavg(), "rows": rows}
    text = json.dumps(out, indent=1)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")
    else:
        print(text)


if __name__ == "__main__":
    main()
