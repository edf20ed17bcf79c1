#!/usr/bin/env python3
"""Benchmark of the 3-D main job as a user runs it (issue 16): `gpis grasp` on each bundled 3-D
object and on a simulated depth view, end to end through the CLI, medians of --reps runs.

    scripts/bench_grasp_3d.py [--gpis BUILD/apps/gpis] [--reps 3] [--samples 0,1000] [--views 0]
                              [--depth-rays 200] [--depth-object mug] [--depth-min-rows 0]
                              [--depth-samples 0] [--depth-reps 3] [--depth-interior-samples 0]
                              [--grasp-args "--bin 0.005"] [--python-path DIR] [--out FILE.json]

--views 0,4 runs each bundled object as the occluded TSDF grid (0) and seen by 4 depth cameras.
--depth-object sphere,box,... renders one depth view of each (`gpis render --source depth`), its
image widened by 10 rays at a time until it has --depth-min-rows rows (the issue's 2e4), and runs
`gpis grasp --data` on it with each of --depth-samples (--depth-interior-samples 1: with the 1 cm
interior band behind each hit, as `gpis grasp --views N` renders).

The c̄ error of each line is |c̄ - c| to the exact first contact c on the object's SDF along the
line actually used (the jaw in the report: a --data workspace is the data's bounding box, so its
lines do not pass through the object's centre), from the gpis Python module beside --gpis.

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
def exact_contacts(name, jaw):
    """The exact first contacts of a jaw's two lines (closing along the axis from both ends of its
    opening) on a bundled object's SDF (the Python module's signed_distance): a march at 0.1 mm,
    then bisection. The line through the jaw's centre, not (0.5, 0.5, 0.5): a --data workspace is
    the data's bounding box, whose centre is elsewhere."""
    if gpis_module is None:
        return None
    import numpy as np
    c, u, w = np.array(jaw["center"]), np.array(jaw["axis"]), jaw["width"]
    u = u / np.linalg.norm(u)
    out = []
    for a, d in ((c - 0.5 * w * u, u), (c + 0.5 * w * u, -u)):
        t = np.arange(0.0, w, 1e-4)
        f = gpis_module.signed_distance(name, a + t[:, None] * d)
        inside = np.nonzero(f <= 0.0)[0]
        if len(inside) == 0 or inside[0] == 0:
            out.append(None)
            continue
        lo, hi = t[inside[0] - 1], t[inside[0]]
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if gpis_module.signed_distance(name, (a + mid * d)[None, :])[0] > 0.0:
                lo = mid
            else:
                hi = mid
        out.append([float(x) for x in a + 0.5 * (lo + hi) * d])
    return out


gpis_module = None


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


def grasp_row(gpis, source, samples, reps, tmp, truth_of=None, extra=()):
    runs = []
    for r in range(reps):
        report = os.path.join(tmp, f"report_{r}.json")
        wall, rss = run([gpis, "grasp", *source, *extra, "--samples", str(samples), "--out", report])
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
    name = truth_of or (source[1] if source[0] == "--object" else None)
    truth = exact_contacts(name, j["grasp"]["jaw"]) if name and "jaw" in j.get("grasp", {}) else None
    if truth:
        for l, c in zip(lines, truth):
            if c is None:
                continue
            l["true_contact"] = c
            if l["expected_contact"] is not None:
                l["error_mm"] = 1000.0 * sum((a - b) ** 2 for a, b in zip(l["expected_contact"], c)) ** 0.5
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
    ap.add_argument("--depth-interior-samples", type=int, default=0,
                    help="gpis render --interior-samples of the depth views (0: none, the render's default)")
    ap.add_argument("--grasp-args", default="", help="more options for every `gpis grasp` (one string, split on spaces)")
    ap.add_argument("--python-path", help="where the gpis Python module is (default: BUILD/python beside --gpis)")
    ap.add_argument("--out")
    a = ap.parse_args()
    global gpis_module
    sys.path.insert(0, a.python_path or os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(a.gpis))), "python"))
    try:
        import gpis as gpis_module
    except ImportError as e:
        print(f"bench_grasp_3d: no gpis Python module ({e}): no exact contacts, no c-bar errors", file=sys.stderr)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.objects.split(","):
            for v in (int(x) for x in a.views.split(",")):
                for s in (int(x) for x in a.samples.split(",")):
                    source = ["--object", name] + (["--views", str(v)] if v > 0 else [])
                    rows.append(grasp_row(a.gpis, source, s, a.reps, tmp, extra=a.grasp_args.split()))
                    print(f"{name} views {v} samples {s}: {rows[-1]['wall_seconds']:.2f} s", file=sys.stderr)
        if a.depth_rays > 0:
            for name in a.depth_object.split(","):
                csv = os.path.join(tmp, f"depth_{name}.csv")
                rays = a.depth_rays
                while True:
                    subprocess.run([a.gpis, "render", "--object", name, "--source", "depth", "--rays", str(rays),
                                    "--interior-samples", str(a.depth_interior_samples), "--out", csv],
                                   check=True, stdout=subprocess.DEVNULL)
                    with open(csv) as f:
                        rows_in = sum(1 for line in f if line[:1] not in "#x")
                    if rows_in >= a.depth_min_rows:
                        break
                    rays += 10
                for s in (int(x) for x in a.depth_samples.split(",")):
                    rows.append(grasp_row(a.gpis, ["--data", csv], s, a.depth_reps, tmp, truth_of=name,
                                          extra=a.grasp_args.split()))
                    band = f", --interior-samples {a.depth_interior_samples}" if a.depth_interior_samples else ""
                    rows[-1]["source"] = f"depth view of {name}, --rays {rays}{band} ({rows_in} rows)"
                    print(f"depth view of {name} samples {s}: {rows[-1]['wall_seconds']:.2f} s", file=sys.stderr)
    write_json({"command": " ".join(sys.argv), "gpis": a.gpis, "nproc": os.cpu_count(),
                "load_average_at_end": os.getloadavg(), "rows": rows}, a.out)


def rank_source(item):
    """OBJECT=CSV -> (OBJECT, CSV, ["--data", CSV]); a bare OBJECT -> (OBJECT, "", ["--object", OBJECT])
    (its default views): the scripts' way of naming what `gpis rank` sees."""
    name, _, csv = item.partition("=")
    return name, csv, (["--data", csv] if csv else ["--object", name])


def write_json(result, path):
    """The benchmark's JSON to `path`, or to stdout when it is empty."""
    text = json.dumps(result, indent=1)
    if path:
        with open(path, "w") as f:
            f.write(text + "\n")
    else:
        print(text)


if __name__ == "__main__":
    main()
