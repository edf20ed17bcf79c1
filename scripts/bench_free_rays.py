#!/usr/bin/env python3
"""False "inside" on the free space a depth camera saw.

For a CSV written by `gpis render --source depth --views 1` (its first line names the camera),
the GPIS is fitted as `gpis grasp --data CSV` fits it (gpis.fit_object), and for about 400 of
its surface hits the points --distances in front of the hit, towards the camera, are predicted.
The camera saw through them, so they are outside; the JSON gives, per distance, the share whose
posterior mean is negative ("inside") and the share below -2 sd (a confident false inside).

  PYTHONPATH=build/python python3 scripts/bench_free_rays.py CSV [CSV ...] [--distances 0.03,0.05,0.08]
"""
import argparse
import json
import re
import sys

import numpy as np

import gpis


def camera_of(path):
    with open(path) as f:
        head = f.readline()
    m = re.search(r"camera\s+(\S+)\s+(\S+)\s+(\S+)", head)
    if not m:
        sys.exit(f"{path}: line 1 names no camera (expected a `gpis render --source depth` CSV)")
    return np.array([float(v) for v in m.groups()])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv", nargs="+")
    ap.add_argument("--distances", default="0.03,0.05,0.08", help="metres in front of each hit, comma-separated")
    ap.add_argument("--hits", type=int, default=400, help="surface hits used, evenly spaced in the file")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    distances = [float(v) for v in args.distances.split(",")]
    out = []
    for path in args.csv:
        cam = camera_of(path)
        data = gpis.read_training_csv(path)
        X, y = np.asarray(data["X"]), np.asarray(data["y"])
        gp = gpis.fit_object(data=path, seed=args.seed)
        lo, hi = np.asarray(gp.workspace["lower"]), np.asarray(gp.workspace["upper"])
        surface = X[y == 0]
        hits = surface[:: max(1, len(surface) // args.hits)]
        rows = []
        for back in distances:
            u = cam - hits
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            Q = hits + back * u
            Q = Q[np.all((Q >= lo) & (Q <= hi), axis=1)]
            p = gp.predict(Q)
            mu, var = (p["mean"], p["variance"]) if isinstance(p, dict) else p
            sd = np.sqrt(np.maximum(var, 0.0))
            rows.append({"distance": back, "points": int(len(Q)), "mean_negative": float(np.mean(mu < 0)),
                         "below_minus_2sd": float(np.mean(mu < -2.0 * sd))})
        out.append({"csv": path, "observations": int(len(y)), "support_cap": gp.support_cap, "rays": rows})
        print(json.dumps(out[-1]), file=sys.stderr, flush=True)
    json.dump(out, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
