#!/usr/bin/env python3
"""Are the top-ranked jaws good on the true object? `gpis rank --data CSV` on depth views of bundled
3-D objects (or `gpis rank --object OBJECT`, its default views, for a bare OBJECT), and each of the top K jaws judged on the object's exact signed distance (the gpis
Python module's signed_distance): both jaw lines reach the object from outside (the opening starts
outside it), and the jaw axis lies inside both true friction cones (the angle between the closing
direction and the inward normal at each exact first contact <= atan(friction)): two soft-finger
contacts on an antipodal pair, in force closure (Dex-Net's antipodal test, on the truth instead of
the model).

    PYTHONPATH=BUILD/python python3 scripts/bench_rank_truth.py --gpis BUILD/apps/gpis \\
        OBJECT[=CSV] [OBJECT[=CSV] ...] [--candidates 100] [--top 10] [--by pfc]
        [--rank-args "--jaw-width 0.24"] [--out FILE.json]

Writes JSON (stdout, or --out): per CSV the top K with their score, P(force closure) on the model's
shapes, whether each is antipodal on the truth and its two cone angles (degrees)."""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_grasp_3d  # noqa: E402  (exact_contacts: the jaw lines' exact first contacts)

import gpis  # noqa: E402

bench_grasp_3d.gpis_module = gpis


def outward_normal(name, p, h=1e-5):
    g = np.array([(gpis.signed_distance(name, (p + h * e)[None, :])[0] -
                   gpis.signed_distance(name, (p - h * e)[None, :])[0]) / (2 * h) for e in np.eye(3)])
    return g / np.linalg.norm(g)


def judge(name, jaw, friction):
    """(antipodal on the truth, [angle 1, angle 2] in degrees or None where a line starts inside or misses)."""
    contacts = bench_grasp_3d.exact_contacts(name, jaw)
    u = np.array(jaw["axis"], dtype=float)
    u /= np.linalg.norm(u)
    angles = []
    for c, closing in zip(contacts, (u, -u)):
        if c is None:
            angles.append(None)
            continue
        inward = -outward_normal(name, np.array(c))
        angles.append(math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(closing, inward)))))))
    limit = math.degrees(math.atan(friction))
    return all(a is not None and a <= limit for a in angles), angles


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("views", nargs="+",
                    help="OBJECT=CSV: a bundled 3-D object and a CSV of its depth view; OBJECT: the object as gpis rank --object sees it")
    ap.add_argument("--gpis", default="build/apps/gpis")
    ap.add_argument("--candidates", type=int, default=100)
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--by", default="pfc")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rank-args", default="", help="more options for every `gpis rank` (one string, split on spaces)")
    ap.add_argument("--out")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for item in a.views:
            name, csv, source = bench_grasp_3d.rank_source(item)
            out = os.path.join(tmp, "rank.json")
            subprocess.run([a.gpis, "rank", *source, "--candidates", str(a.candidates), "--by", a.by,
                            "--seed", str(a.seed), "--out", out, *a.rank_args.split()], check=True, stdout=subprocess.DEVNULL)
            with open(out) as f:
                ranking = json.load(f)
            top = []
            for entry in [e for e in ranking["ranking"] if not e.get("failed") and not e.get("screened_out")][:a.top]:
                ok, angles = judge(name, entry["grasp"]["jaw"], entry["grasp"]["friction"])
                top.append({"index": entry["index"], "score": entry["score"],
                            "mc_p_force_closure": entry.get("mc_p_force_closure"), "antipodal_on_truth": ok,
                            "cone_angles_deg": angles})
            good = sum(t["antipodal_on_truth"] for t in top)
            rows.append({"object": name, "csv": csv or None, "candidates": len(ranking["ranking"]),
                         "prior_mean": ranking["fit"].get("prior_mean"), "top": top,
                         "antipodal_on_truth": good})
            print(f"{name} {csv or '(bundled views)'}: {good} of the top {len(top)} antipodal on the true object", file=sys.stderr)
    bench_grasp_3d.write_json({"command": " ".join(sys.argv), "gpis": a.gpis, "rows": rows}, a.out)


if __name__ == "__main__":
    main()
